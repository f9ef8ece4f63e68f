# A three-tube nitinol design for the bronchi, deployed from the working channel of a
# bronchoscope. A DESIGN STUDY, not a measured robot: the numbers below were chosen as explained
# here and in bench/README.md ("Planning: the robot design"). E = 58 GPa and nu = 0.35 are the
# nitinol values of three_tube.yaml (assumptions).
#
# Why: the seed prototype and three_tube.yaml bend with radii of 50 to 125 mm (curvatures 8 to
# 20 1/m) and have outer diameters of 2.4 mm: over the 19 mm of a generation-2 bronchus they
# turn by less than 22 degrees, while Weibel's tree (environments/airways/README.md) turns by
# 25-40 degrees at every branching. Here a straight sheath (outer tube) carries two pre-curved
# tubes with radii of 30 mm (middle) and 15 mm (inner): straight - arc - arc shapes that turn
# by 35 degrees within 18 mm (middle) or 9 mm (inner) of arc, in two independent planes once
# the inner tube's curved part has left the middle tube.
#
# Why the outer tube is straight: with transmissions through a bronchoscope (below) two curved
# tubes whose curved parts overlap are nearly locked in rotation (lambda >> 1), so they cannot
# cancel each other's curvature. A first version with a curved outer tube (radius 50 mm over
# its distal 30 mm) could therefore hardly be straighter than a 40 mm radius over its first
# 25 mm and could not reach a generation-2 target 23 mm away (IK: closest tip 1.7 mm off, and no
# collision-free goal state for 7 of the 10 tasks of a first task set). A straight sheath lets
# the robot first run straight along the bronchus and then turn.
#
# Base frame: the tip of the bronchoscope's working channel, z along the channel. Each tube's
# `length` below is its length beyond the base when fully extended (translation 0), so the
# tubes reach 60, 80 and 100 mm past the scope; the parts that run back through the scope are
# not modelled geometrically, only torsionally (transmission_length).
#
# Diameters: outer tube 1.8 mm OD (radius 0.9 mm; with the planner's 0.2 mm clearance it needs a
# lumen of 1.1 mm radius: every generation 0-4 bronchus of the synthetic tree, 2.25-9 mm in
# radius); the innermost tube 0.8 mm OD (needs 0.6 mm of lumen radius: it fits into the
# Med-MPD airways' narrow ends, 0.9-2.2 mm in radius). Walls of 0.15, 0.125 and 0.125 mm and
# nesting gaps of 0.2-0.25 mm on the diameter (OD of tube i+1 <= ID of tube i).
#
# Recoverable strain of each pre-curved tube, kappa * OD / 2 (nitinol recovers about 6-8 %;
# 5 % is the design limit used here):
#   outer   1.80 mm OD, straight:                      0
#   middle  1.30 mm OD, radius 30 mm (kappa 33.3 1/m): 0.65 / 30 = 2.2 %
#   inner   0.80 mm OD, radius 15 mm (kappa 66.7 1/m): 0.40 / 15 = 2.7 %
#
# Transmissions: each tube runs straight through a 600 mm bronchoscope (the working length of a
# thin scope) to its carriage behind it; the carriages are 50 mm apart, so the transmission
# lengths are 650, 700 and 750 mm, 3-8 times the seed's: c_i = G_i J_i / L_i is small.
# Snapping (two-tube closed forms, docs/model.md section 5; `cannula bifurcation` on the tube pairs
# gives these numbers): only the middle/inner pair has two curved parts, with
#   lambda = l kappa_m kappa_i (1 + nu) (k_i L_m + k_m L_i) / (k_m + k_i) = 2226 per metre of
#   curved overlap l: bistable (lambda > 1) beyond 0.45 mm of overlap, lambda = 22.3 at 10 mm
#   and 44.5 at the full 20 mm.
# The snap comes at a relative rotation D_alpha* = acos(-1/lambda) + sqrt(lambda^2 - 1), always
# beyond 180 degrees. With the rotation limits below (+-180 degrees per tube, relative rotations
# up to 360 degrees) it lies inside the range only where 1 < lambda < 4.6, i.e. for curved
# overlaps of 0.45-2.1 mm, and there only beyond 180 degrees of relative rotation (for instance
# lambda 4.45 at 2 mm: snap at 351.5 degrees). The planner's validity checks (planning/validity.hpp)
# reject those states and motions; everywhere else in the range the robot cannot snap. The
# outer tube is straight, so it never snaps with the others.
name: bronchial
length_unit: mm
torsion: transmission
tubes:                          # outermost first
  - name: outer
    outer_diameter: 1.80
    inner_diameter: 1.50
    youngs_modulus: 58.0e9      # Pa (assumed, nitinol)
    poisson_ratio: 0.35         # assumed
    transmission_length: 650.0  # through a 600 mm scope to the first carriage
    rotation_limits_deg: [-180, 180]
    sections:                   # proximal to distal
      - {length: 60.0, curvature: 0.0}       # straight sheath
  - name: middle
    outer_diameter: 1.30
    inner_diameter: 1.05
    youngs_modulus: 58.0e9
    poisson_ratio: 0.35
    transmission_length: 700.0
    rotation_limits_deg: [-180, 180]
    sections:
      - {length: 50.0, curvature: 0.0}
      - {length: 30.0, curvature: 0.0333333333333}   # radius 30 mm, 57 degrees of arc
  - name: inner
    outer_diameter: 0.80
    inner_diameter: 0.55
    youngs_modulus: 58.0e9
    poisson_ratio: 0.35
    transmission_length: 750.0
    rotation_limits_deg: [-180, 180]
    sections:
      - {length: 80.0, curvature: 0.0}
      - {length: 20.0, curvature: 0.0666666666667}   # radius 15 mm, 76 degrees of arc

# The default design space of `cannula design`: three nitinol tubes deployed from the working
# channel of a bronchoscope. A DESIGN SPACE, not a robot: the search picks one robot out of it
# (src/design, README "cannula design"). Units: lengths and diameters in mm, curvatures in 1/m,
# angles in degrees, moduli in Pa (include/cannula/io/design_space_file.hpp).
#
# Base frame: the tip of the working channel, z along it (as environments/robots/bronchial.yaml).
# A tube's `length` is its length beyond that base when fully extended; what runs back through
# the scope is modelled only torsionally (transmission_length).
#
# Material: superelastic nitinol, E = 58 GPa and nu = 0.35 (the values of the shipped robots;
# assumptions, not measurements). Recoverable strain: nitinol recovers about 6-8 %; 6 % is the
# limit here, kappa * OD / 2 <= 0.06: a 1.0 mm tube may bend to 120 1/m (radius 8.3 mm), a
# 0.5 mm tube to 240 1/m. The search clamps a curvature to the limit of the size it chose.
#
# Catalogue: typical catalogue sizes of superelastic nitinol hypotubes (OD/ID in mm, walls of
# 0.05-0.125 mm), as the common sizes offered by tube makers; not one vendor's list. Check the
# sizes against the supplier's before building a robot. The largest OD, 2.0 mm, is the working
# channel of a standard bronchoscope. The nesting gap of 0.1 mm on the diameter (0.05 mm radial)
# is the sliding clearance between neighbouring tubes.
#
# Why these bounds:
# - outer: a pre-curved sheath, 2-60 1/m over 5-80 mm (60 1/m is the strain limit of the
#   catalogue's largest size, 2.0 mm, so no size narrows the range). This space's sheath was
#   straight before: in the real-airway tasks its designs left unsolved, the least wall contact
#   of every goal configuration found was often the sheath's own axis crossing the wall (for one
#   patient's design, 4 of its 5 unsolved tasks, 12-31 mm from the scope), where the bronchus
#   turns and a straight tube goes on. A curved sheath follows that first turn; it is the
#   stiffest tube, so where the thinner tubes run inside it the backbone bends as it does, and
#   past its end they turn on their own. (Curved tubes whose curved parts overlap are nearly
#   locked in rotation by transmissions through a bronchoscope, see
#   environments/robots/bronchial.yaml; the planner's snap check keeps the plans stable.)
#   Measured: bench/README.md, "Real airways, a sixth time".
# - middle and inner: pre-curved distal sections (straight - arc shapes). The curvature bounds
#   span the turns of real bronchi: radii of 100 mm down to about 7 mm (5-150 1/m for the middle
#   tube, 10-200 1/m for the inner one, where the strain limit allows it: 150 1/m needs an OD of
#   0.8 mm or less, 200 1/m 0.6 mm). Med-MPD targets 30 mm of centreline from the scope lie up
#   to 125 degrees round from its axis; where the middle tube carries the inner one the backbone
#   bends less than the tube's own curvature, and with the middle tube at most 100 1/m a search
#   left three of one patient's five such tasks unsolved, with 150 1/m none. Curved lengths may
#   reach the tube's whole length beyond the scope (middle up to 100 mm, inner up to 120 mm), so
#   the search may also bend a tube gently along all of it. (The earlier bounds, 5-100 1/m over
#   5-40 mm and 10-150 1/m over 3-30 mm, left that patient at 5 of 15 tasks where these give 8;
#   bench/README.md, "Real airways, a third time".)
# - lengths: the Med-MPD style tasks place the base 30, 60 or 90 mm (along the centreline)
#   before the target; 20-80 mm beyond the scope for the sheath and up to 120 mm for the inner
#   tube cover them with room for the telescoping order (each inner tube at least as long as its
#   outer).
# - transmissions: a 600 mm scope and carriages 50 mm apart behind it (650, 700, 750 mm), and
#   rotations of +-180 degrees per tube, as in bronchial.yaml.
name: bronchoscope-3tube
youngs_modulus: 58.0e9
poisson_ratio: 0.35
strain_limit: 0.06
nesting_gap: 0.1
catalogue:          # [OD, ID], mm
  - [0.25, 0.15]
  - [0.30, 0.20]
  - [0.36, 0.25]
  - [0.41, 0.30]
  - [0.46, 0.33]
  - [0.51, 0.38]
  - [0.56, 0.43]
  - [0.64, 0.48]
  - [0.71, 0.56]
  - [0.81, 0.64]
  - [0.89, 0.71]
  - [0.97, 0.79]
  - [1.07, 0.89]
  - [1.17, 0.97]
  - [1.27, 1.07]
  - [1.37, 1.17]
  - [1.50, 1.30]
  - [1.65, 1.45]
  - [1.80, 1.55]
  - [2.00, 1.75]
tubes:              # outermost first
  - name: outer
    curved: true
    curvature: [2, 60]
    curved_length: [5, 80]
    length: [20, 80]
    transmission_length: 650
    rotation_limits_deg: [-180, 180]
  - name: middle
    curved: true
    curvature: [5, 150]
    curved_length: [5, 100]
    length: [30, 100]
    transmission_length: 700
    rotation_limits_deg: [-180, 180]
  - name: inner
    curved: true
    curvature: [10, 200]
    curved_length: [3, 120]
    length: [40, 120]
    transmission_length: 750
    rotation_limits_deg: [-180, 180]

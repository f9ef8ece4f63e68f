# The reference robot: the two-tube prototype of Webster, Kim, Cowan, Chirikjian and Okamura,
# "Kinematics and Calibration of Active Cannulas", ICRA 2008 (docs/model.md section 7).
#
# Dimensions, lengths and curvatures are the paper's. The material constants are assumptions,
# not measurements of this robot: E = 58 GPa is the middle of the 41-75 GPa range the paper gives
# for nitinol, and nu = 0.35 is the value commonly assumed within its 0.30-0.55 range.
# The transmission lengths are left to their default, the straight section of each tube.
#
# The per-tube tolerances (2-sigma bounds, for `cannula parameters`) are assumptions too, not
# measured tolerances of this robot: +-0.001 in (0.0254 mm) on the drawn diameters, a typical
# tube-drawing tolerance; half the paper's nitinol ranges for E (17 GPa of 41-75 GPa) and nu
# (0.125 of 0.30-0.55); 1 mm on the transmission length; 10 % on the precurvature.
name: seed-prototype
length_unit: mm
torsion: transmission
tubes:                          # outermost first
  - name: tube
    outer_diameter: 2.39
    inner_diameter: 2.01
    youngs_modulus: 58.0e9      # Pa (assumed, mid-range)
    poisson_ratio: 0.35         # assumed
    rotation_limits_deg: [-1080, 1080]  # actuator windup range (an assumption)
    tolerances: {outer_diameter: 0.0254, inner_diameter: 0.0254, youngs_modulus: 17.0e9, poisson_ratio: 0.125, transmission_length: 1.0, curvature: 0.00099}
    sections:                   # proximal to distal
      - {length: 93.5, curvature: 0.0}
      - {length: 92.3, curvature: 0.0099}
  - name: wire
    outer_diameter: 1.60
    inner_diameter: 0.0         # solid wire
    youngs_modulus: 58.0e9      # Pa (assumed, mid-range)
    poisson_ratio: 0.35         # assumed
    rotation_limits_deg: [-1080, 1080]  # actuator windup range (an assumption)
    tolerances: {outer_diameter: 0.0254, youngs_modulus: 17.0e9, poisson_ratio: 0.125, transmission_length: 1.0, curvature: 0.00138}
    sections:
      - {length: 218.5, curvature: 0.0}
      - {length: 85.0, curvature: 0.0138}

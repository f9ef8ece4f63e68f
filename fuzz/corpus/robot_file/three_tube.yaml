# An illustrative three-tube nitinol robot, NOT a measured robot: the dimensions were chosen so
# that the tubes nest (each inner OD <= the ID around it) and each inner tube is at least as long
# as the tube around it. Use it to exercise code paths with more than two tubes.
# E = 58 GPa and nu = 0.35 are typical nitinol values (assumptions).
name: three-tube
length_unit: mm
torsion: transmission
tubes:                          # outermost first
  - name: outer
    outer_diameter: 2.39
    inner_diameter: 2.01
    youngs_modulus: 58.0e9      # Pa
    poisson_ratio: 0.35
    rotation_limits_deg: [-1080, 1080]  # actuator windup range (an assumption)
    sections:                   # proximal to distal
      - {length: 100.0, curvature: 0.0}
      - {length: 60.0, curvature: 0.008}
  - name: middle
    outer_diameter: 1.80
    inner_diameter: 1.50
    youngs_modulus: 58.0e9
    poisson_ratio: 0.35
    rotation_limits_deg: [-1080, 1080]
    sections:
      - {length: 170.0, curvature: 0.0}
      - {length: 70.0, curvature: 0.012}
  - name: inner
    outer_diameter: 1.20
    inner_diameter: 0.90
    youngs_modulus: 58.0e9
    poisson_ratio: 0.35
    rotation_limits_deg: [-1080, 1080]
    sections:
      - {length: 260.0, curvature: 0.0}
      - {length: 50.0, curvature: 0.02}

# The seed's prototype (seed_prototype.yaml: the same tubes, the same assumptions) under the
# Cosserat-rod model: the tubes twist along their whole length, curved parts included
# (docs/model.md section 8, include/cannula/kinematics/cosserat.hpp).
name: seed-prototype-cosserat
length_unit: mm
torsion: cosserat
cosserat: {steps_per_radian: 15, max_step: 10}  # the defaults: < 1 um tip error (bench/README.md)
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

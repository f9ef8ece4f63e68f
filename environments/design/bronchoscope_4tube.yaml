# A second design space for `cannula design --space`: four nitinol tubes deployed from the
# working channel of a bronchoscope, a straight sheath and three pre-curved tubes. Units, base
# frame, material, strain limit, catalogue and nesting gap are those of the default space
# (environments/design/bronchoscope_3tube.yaml, where each is explained); only the tubes differ.
#
# Why a fourth tube: the real-airway tasks a 3-tube design leaves unsolved are those whose path
# strays far from the straight line between the base and the target (bench/README.md, "Real
# airways"): a straight sheath and two tubes of one curvature each bend at most twice on the
# way. A third curved tube, telescoping out of the second, adds a third bend, and the catalogue
# nests six sizes deep inside the 2.0 mm channel with the gap (2.0 > 1.65 > 1.27 > 0.97 > 0.64 >
# 0.36 mm OD). The sheath is straight (as the default space's sheath was when this space was
# measured), the middle and third tubes have the default space's bounds; the inner one may bend
# more (up to 240 1/m, where the strain limit allows: an OD of 0.5 mm or less) and reach 130 mm
# beyond the scope, with its carriage 50 mm behind the third's (transmission 800 mm). The cost:
# a joint space of 8 dimensions instead of 6 (planning and IK per task take longer) and a design
# vector of 16 numbers instead of 12.
name: bronchoscope-4tube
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
    curved: false
    length: [20, 80]
    transmission_length: 650
    rotation_limits_deg: [-180, 180]
  - name: second
    curved: true
    curvature: [5, 150]
    curved_length: [5, 100]
    length: [30, 100]
    transmission_length: 700
    rotation_limits_deg: [-180, 180]
  - name: third
    curved: true
    curvature: [10, 200]
    curved_length: [3, 120]
    length: [40, 120]
    transmission_length: 750
    rotation_limits_deg: [-180, 180]
  - name: inner
    curved: true
    curvature: [10, 240]
    curved_length: [3, 130]
    length: [50, 130]
    transmission_length: 800
    rotation_limits_deg: [-180, 180]

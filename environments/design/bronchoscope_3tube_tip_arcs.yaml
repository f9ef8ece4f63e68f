# A third design space for `cannula design --space`: the default space's three tubes
# (environments/design/bronchoscope_3tube.yaml, where units, base frame, material, strain limit,
# catalogue, nesting gap and every bound below but the tip arcs are explained), with a tip arc
# on the middle and the inner tube: a second pre-curved section at the tube's distal end, in the
# plane of the first (io/design_space_file.hpp). Each of those tubes is straight - arc - tip arc.
#
# Why: in the real-airway targets a default design leaves unsolved, the least wall contact of
# every goal configuration found is mostly a tube's axis crossing the wall 10-50 mm from the
# scope, where the path turns a second time and a tube of one arc goes on (bench/README.md,
# "Real airways, a seventh time"). A tip arc of the other sign makes a tube an S (turn into a
# branch, then back along the next one); of the same sign with more curvature, a hook. The
# curvature bounds are the first arc's, of either sign (the strain limit still clamps each arc
# to the size chosen), over the last 3-40 mm of the tube.
#
# The cost: a design vector of 16 numbers instead of 12 (the joint space stays 6-dimensional:
# a tip arc turns and slides with its tube).
name: bronchoscope-3tube-tip-arcs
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
    tip_arc:
      curvature: [-150, 150]
      length: [3, 40]
  - name: inner
    curved: true
    curvature: [10, 200]
    curved_length: [3, 120]
    length: [40, 120]
    transmission_length: 750
    rotation_limits_deg: [-180, 180]
    tip_arc:
      curvature: [-200, 200]
      length: [3, 40]

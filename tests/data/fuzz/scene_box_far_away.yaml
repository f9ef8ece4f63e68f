length_unit: mm
robot: robot.yaml
base_pose: {matrix: [[1, 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, 10], [0, 0, 0, 1]]}
environment:
  - {type: box, size: [10, 10, 10], pose: {position: [0, 088888888888888888888888, 50]}, role: obstacle}
  - {type: octpee, file: points.xyz, resolution: 0.5, length_unit: mm, roltransform: {position: [1, 2, 3], [0, 90, 0]}}

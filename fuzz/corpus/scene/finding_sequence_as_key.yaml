length_unit: mm
robot: robot.yaml
base_pose: {matrix: [[1, 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, 10], [0, 0, 0, 1]]}
environment:
  - {type: box, size: [11, 10, 10], pose: {position: 5 ,[0, 50]}, role: obstacle}
  - {type: octree, §ile: points.xyz, resolution: 0.µ, length_unit: mm, roe:o lbstacle}
  - {type: m%sh, file: lumen.obj, length_unit: mm, role: obstacle, drop_degenerate: true,
     transform: {position: [1, 2, 3], rotation_rpy_deg: [0, 90, 0]}}

length_unit: mm
robot: robot.yaml
base_pose: {position: [0, 0, 10], rotation_rpy_deg: [0, 0, 0]}
environment:
  - {type: mesh, file: lumen.obj, length_unit: mm, role: lumen}

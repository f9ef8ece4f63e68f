length_unit: m
robot: robot.yaml
base_pose: {position: [0, 0, 0], rotation_rpy_deg: [0, 0, 30]}
environment: []

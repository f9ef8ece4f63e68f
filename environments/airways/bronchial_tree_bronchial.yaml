# Synthetic bronchial tree (environments/airways/README.md) with the bronchial robot
# (../robots/bronchial.yaml, a three-tube design for the bronchi). The base is the bronchoscope's
# working-channel tip on the centreline of the right main bronchus, 15 mm before its branching
# into generation 2, z along the bronchus: the base pose of the first task of
# bronchial_tree_tasks.json (id tree_right_main_gen2_s2), whose other tasks give their own base poses.
# The target of that task is [-23.546, -4.941, 170.494] mm (world frame).
length_unit: mm
robot: ../robots/bronchial.yaml
base_pose:
  matrix:
    - [0.906307788, 0, -0.42261826, -13.777355]
    - [0, 1, 0, 0]
    - [0.42261826, 0, 0.906307788, 149.545634]
    - [0, 0, 0, 1]
environment:
  - {type: mesh, file: bronchial_tree.stl, length_unit: mm, role: lumen}

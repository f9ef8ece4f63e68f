#pragma once
/// \file
/// Warnings about values a file accepts but that make no physical sense: most often a unit
/// mistake (a modulus written in GPa as Pa, a curvature in 1/mm in a file of 1/m, a mesh in mm
/// declared in m). They are warnings, not refusals: the values are valid input, only implausible.
///
/// Thresholds (documented in README, "Robot files" and "Scenes"): a Young's modulus below 1 GPa
/// (superelastic nitinol is 30-80 GPa, steel 200 GPa, polymers 1-4 GPa); a bending strain
/// kappa * OD / 2 above 10 % in any section (nitinol's recoverable strain is 6-8 %); a lumen mesh
/// whose extent (the diagonal of its bounding box) is 100 times the robot's longest tube or more,
/// or a hundredth of it or less; an octree whose voxel edge is below a tenth of the thinnest
/// tube's outer diameter or above the longest tube's length (an OctoMap file in metres, as
/// OctoMap and ROS write them, read in a scene of mm gives voxels a thousand times too small).

#include <string>
#include <vector>

#include "cannula/environment/scene.hpp"
#include "cannula/kinematics/robot_model.hpp"

namespace cannula::environment {

/// One sentence per implausible value of `model`: the tube (1-based number and name), the value
/// and why it is implausible; `unit` / `metres_per_unit` give lengths in the reader's unit.
/// Each begins with "`source`: " when `source` (the robot file) is given. Empty when every
/// value is plausible.
std::vector<std::string> robotWarnings(const kinematics::RobotModel& model,
                                       const std::string& unit = "m", double metres_per_unit = 1.0,
                                       const std::string& source = "");

/// robotWarnings of the scene's robot (naming its robot file, when it was read from one), then one
/// sentence per lumen mesh out of scale with the robot (its extent and the robot's longest tube, in
/// `unit`), then one per octree whose voxel edge is out of scale with the tubes (its file, its
/// voxel edge and the bound, in `unit`). Obstacle meshes are not compared: they may be small.
std::vector<std::string> sceneWarnings(const Scene& scene, const std::string& unit = "m",
                                       double metres_per_unit = 1.0);

}  // namespace cannula::environment

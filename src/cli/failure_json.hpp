#pragma once
/// \file
/// The "failure" object of the commands' JSON output: a planning::FailureDiagnosis
/// (planning/planner.hpp) in SI units.

#include <nlohmann/json.hpp>

#include "cannula/kinematics/robot_model.hpp"
#include "cannula/planning/planner.hpp"

namespace cannula::cli {

/// {"reason": toString(reason), "explanation": text in the scene's unit,
///  "target_wall_distance_m", "target_inside" (TargetOutsideLumen, TargetNearWall and
///  TargetInObstacle only, else null), "target_obstacle" (TargetInObstacle: the obstacle's
///  name, else null),
///  "closest_tip_m": [x, y, z] (world frame), "closest_tip_distance_m",
///  "min_penetration_m", "penetration_arc_length_m" (from the base), "penetration_tube"
///  (1-based, outermost first, as the tubes are numbered everywhere a user reads),
///  "penetration_tube_name" (the robot file's name of that tube), "penetration_point_m": [x, y, z]
///  (world frame), "penetration_obstacle" (the scene entry's name of the wall, obstacle or
///  octree that point lies on), "penetration_axis_crosses_wall" (null without a penetration),
///  "goal_candidates", "valid_goals", "wall_goals", "unstable_goals", "ik_queries", "deployments":
///  [{"status" (toString(MotionStatus): "valid", "snap", "branch_jump", "in_collision",
///  "too_close", ...), "segment" (0-based motion of the deployment path; null when valid),
///  "extending_tube" (1-based; null for a turn or when valid), "extending_tube_name"}, one per goal
///  state (NoPathInTime after the planner's budget; otherwise empty)]}.
/// Lengths in m, points in the scene's world frame; a field that does not apply is null.
/// `robot` is the robot planned for (it names the tubes).
nlohmann::json failureJson(const planning::FailureDiagnosis& failure,
                           const kinematics::RobotModel& robot);

}  // namespace cannula::cli

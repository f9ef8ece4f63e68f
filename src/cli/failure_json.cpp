/// \file
/// The "failure" object of the JSON output (see failure_json.hpp).

#include "failure_json.hpp"

#include <cmath>

namespace cannula::cli {

namespace {

using json = nlohmann::json;

json finite(double v) { return std::isfinite(v) ? json(v) : json(nullptr); }

json point(const Eigen::Vector3d& p) {
  if (!p.allFinite()) return nullptr;
  return json::array({p.x(), p.y(), p.z()});
}

}  // namespace

json failureJson(const planning::FailureDiagnosis& f, const kinematics::RobotModel& robot) {
  const bool penetration = std::isfinite(f.min_penetration);
  const bool tube = f.penetration_tube >= 0 && f.penetration_tube < robot.tubeCount();
  json deployments = json::array();
  for (const planning::DeploymentBlock& b : f.deployments) {
    const bool extends = b.tube >= 0 && b.tube < robot.tubeCount();
    deployments.push_back(
        {{"status", planning::toString(b.status)},
         {"segment", b.segment >= 0 ? json(b.segment) : json(nullptr)},
         {"extending_tube", extends ? json(b.tube + 1) : json(nullptr)},
         {"extending_tube_name", extends ? json(robot.tube(b.tube).spec.name) : json(nullptr)}});
  }
  return {
      {"reason", planning::toString(f.reason)},
      {"explanation", f.explanation},
      {"target_wall_distance_m", finite(f.target_wall_distance)},
      {"target_inside", f.reason == planning::FailureReason::TargetOutsideLumen ||
                                f.reason == planning::FailureReason::TargetNearWall ||
                                f.reason == planning::FailureReason::TargetInObstacle
                            ? json(f.target_inside)
                            : json(nullptr)},
      {"target_obstacle", f.target_obstacle.empty() ? json(nullptr) : json(f.target_obstacle)},
      {"closest_tip_m", point(f.closest_tip)},
      {"closest_tip_distance_m", finite(f.closest_tip_distance)},
      {"closest_tip_direction_error_rad", finite(f.closest_tip_direction_error)},
      {"min_penetration_m", finite(f.min_penetration)},
      {"penetration_arc_length_m", finite(f.penetration_arc_length)},
      {"penetration_tube", tube ? json(f.penetration_tube + 1) : json(nullptr)},
      {"penetration_tube_name",
       tube ? json(robot.tube(f.penetration_tube).spec.name) : json(nullptr)},
      {"penetration_point_m", point(f.penetration_point)},
      {"penetration_obstacle",
       f.penetration_obstacle.empty() ? json(nullptr) : json(f.penetration_obstacle)},
      {"penetration_axis_crosses_wall",
       penetration ? json(f.penetration_axis_crosses_wall) : json(nullptr)},
      {"goal_candidates", f.goal_candidates},
      {"valid_goals", f.valid_goals},
      {"wall_goals", f.wall_goals},
      {"unstable_goals", f.unstable_goals},
      {"ik_queries", f.ik_queries},
      {"deployments", deployments},
  };
}

}  // namespace cannula::cli

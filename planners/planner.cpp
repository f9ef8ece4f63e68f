#include "cannula/planning/planner.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <optional>
#include <string>

#include "cannula/constants.hpp"
#include "cannula/error.hpp"
#include "cannula/planning/diagnosis.hpp"
#include "cannula/planning/planning_context.hpp"

namespace cannula::planning {

using kinematics::Configuration;
using Clock = std::chrono::steady_clock;

const char* toString(PlanStatus s) {
  switch (s) {
    case PlanStatus::Solved:
      return "solved";
    case PlanStatus::InvalidInput:
      return "invalid_input";
    case PlanStatus::StartInvalid:
      return "start_invalid";
    case PlanStatus::GoalInvalid:
      return "goal_invalid";
    case PlanStatus::Unreachable:
      return "unreachable";
    case PlanStatus::NoPath:
      return "no_path";
    case PlanStatus::ValidationFailed:
      return "validation_failed";
    case PlanStatus::Interrupted:
      return "interrupted";
  }
  return "unknown";
}

const char* toString(FailureReason r) {
  switch (r) {
    case FailureReason::None:
      return "none";
    case FailureReason::InvalidInput:
      return "invalid_input";
    case FailureReason::StartInvalid:
      return "start_invalid";
    case FailureReason::GoalInvalid:
      return "goal_invalid";
    case FailureReason::TargetOutsideLumen:
      return "target_outside_lumen";
    case FailureReason::TargetNearWall:
      return "target_near_wall";
    case FailureReason::TargetInObstacle:
      return "target_in_obstacle";
    case FailureReason::OutOfReach:
      return "out_of_reach";
    case FailureReason::GoalsTouchWall:
      return "goals_touch_wall";
    case FailureReason::NoPathInTime:
      return "no_path_in_time";
    case FailureReason::ValidationFailed:
      return "validation_failed";
    case FailureReason::Interrupted:
      return "interrupted";
    case FailureReason::Undecided:
      return "undecided";
  }
  return "unknown";
}

Configuration retractedConfiguration(const kinematics::RobotModel& model) {
  kinematics::TubeVector ends = kinematics::TubeVector::Zero(model.tubeCount());
  return model.configurationFromExtensions(ends);
}

TipTargetError tipTargetError(const TipTarget& target, const Eigen::Isometry3d& tip) {
  TipTargetError e;
  e.position = (tip.translation() - target.position).norm();
  if (target.direction) {
    const double norm = target.direction->norm();
    if (!(norm > 0.0) || !std::isfinite(norm))
      throw Error("target direction: expected a finite non-zero vector");
    const double cosine = std::clamp(tip.linear().col(2).dot(*target.direction / norm), -1.0, 1.0);
    e.angle = std::acos(cosine);
  }
  return e;
}

void requireValid(const TipTarget& t) {
  if (!t.position.allFinite()) throw Error("target position: expected finite coordinates");
  if (!(t.tolerance > 0.0) || !std::isfinite(t.tolerance))
    throw Error("target tolerance: expected a positive length, got " +
                cannula::numberText(t.tolerance));
  if (t.direction) {
    if (!t.direction->allFinite() || !(t.direction->norm() > 0.0))
      throw Error("target direction: expected a non-zero finite vector");
    if (!(t.angular_tolerance > 0.0 && t.angular_tolerance <= kPi))
      throw Error("target angular tolerance: expected an angle in (0, pi] rad, got " +
                  cannula::numberText(t.angular_tolerance));
  }
}

void requireValid(const PlanRequest& request, const kinematics::RobotModel& model) {
  model.requireConfiguration(request.start, "start");
  if (request.start_psi &&
      (request.start_psi->size() != model.tubeCount() || !request.start_psi->allFinite()))
    throw Error("start_psi: expected " + std::to_string(model.tubeCount()) + " finite angles");
  if (request.joint_goal) model.requireConfiguration(*request.joint_goal, "joint goal");
  if (!(request.time > 0.0) || !std::isfinite(request.time))
    throw Error("time: expected a positive number of seconds, got " +
                cannula::numberText(request.time));
  if (!(request.range >= 0.0) || !std::isfinite(request.range))
    throw Error("range: expected a non-negative length, got " + cannula::numberText(request.range));
  if (request.goal_samples < 1)
    throw Error("goal_samples: expected at least 1, got " + std::to_string(request.goal_samples));
  if (!(request.goal_time_fraction > 0.0 && request.goal_time_fraction < 1.0))
    throw Error("goal_time_fraction: expected a number in (0, 1)");
  if (!(request.progress_interval > 0.0) || !std::isfinite(request.progress_interval))
    throw Error("progress_interval: expected a positive number of seconds");
  if (request.max_iterations < 0)
    throw Error("max_iterations: expected 0 (timed) or a positive count, got " +
                std::to_string(request.max_iterations));
  if (request.goal_attempts < 1)
    throw Error("goal_attempts: expected at least 1, got " + std::to_string(request.goal_attempts));
  requireValid(request.validity);
  if (!request.joint_goal) requireValid(request.target);
}

PlanResult plan(const environment::Scene& scene, const PlanRequest& request,
                const ProgressFn& progress) {
  const Clock::time_point t0 = Clock::now();
  const auto fail = [&](PlanStatus status, std::string message) {
    PlanResult result;
    result.planner = request.planner;
    result.status = status;
    result.message = std::move(message);
    result.failure = defaultDiagnosis(status, result.message, 0, request.time);
    result.total_time = std::chrono::duration<double>(Clock::now() - t0).count();
    return result;
  };
  try {
    requireValid(request, scene.robot());
  } catch (const Error& e) {
    return fail(PlanStatus::InvalidInput, e.what());
  }
  if (request.should_stop && request.should_stop())
    return fail(PlanStatus::Interrupted, "stopped on request before planning");
  std::optional<PlanningContext> context;
  try {
    context.emplace(scene, request, progress);  // the planner name is checked here
  } catch (const Error& e) {
    return fail(PlanStatus::InvalidInput, e.what());
  }
  return context->run();
}

}  // namespace cannula::planning

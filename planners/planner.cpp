#include "cannula/planning/planner.hpp"

#include <ompl/base/ScopedState.h>
#include <ompl/base/goals/GoalState.h>
#include <ompl/base/objectives/PathLengthOptimizationObjective.h>
#include <ompl/base/terminationconditions/IterationTerminationCondition.h>
#include <ompl/geometric/PathSimplifier.h>
#include <ompl/geometric/SimpleSetup.h>
#include <ompl/util/Console.h>

#include <chrono>
#include <cmath>
#include <limits>
#include <sstream>

#include "cannula/error.hpp"
#include "cannula/planning/ompl_setup.hpp"

namespace cannula::planning {

namespace ob = ompl::base;
namespace og = ompl::geometric;
using kinematics::Configuration;
using Clock = std::chrono::steady_clock;

namespace {

double seconds(Clock::time_point since) {
  return std::chrono::duration<double>(Clock::now() - since).count();
}

/// OMPL's console output would print from inside the library: it is silenced once.
void silenceOmpl() {
  static const bool done = [] {
    ompl::msg::setLogLevel(ompl::msg::LOG_NONE);
    return true;
  }();
  (void)done;
}

/// Rounds of OMPL's simplifier (vertex reduction, shortcutting, smoothing) per query.
constexpr unsigned kSimplifyRounds = 5;

/// OMPL's path simplifier with its random numbers seeded locally.
class SeededSimplifier : public og::PathSimplifier {
 public:
  SeededSimplifier(const ob::SpaceInformationPtr& si, const ob::GoalPtr& goal, std::uint64_t seed)
      : og::PathSimplifier(si, goal) {
    rng_.setLocalSeed(static_cast<std::uint_fast32_t>((seed * 0x9e3779b97f4a7c15ull) | 1u));
  }
};

std::vector<Configuration> toConfigurations(const JointStateSpace& space,
                                            const og::PathGeometric& path) {
  std::vector<Configuration> out;
  for (std::size_t i = 0; i < path.getStateCount(); ++i)
    out.push_back(space.toConfiguration(path.getState(i)));
  return out;
}

}  // namespace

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

Configuration retractedConfiguration(const kinematics::RobotModel& model) {
  kinematics::TubeVector ends = kinematics::TubeVector::Zero(model.tubeCount());
  return model.configurationFromExtensions(ends);
}

PlanResult plan(const environment::Scene& scene, const PlanRequest& request,
                const ProgressFn& progress) {
  silenceOmpl();
  const Clock::time_point t0 = Clock::now();
  const kinematics::RobotModel& model = scene.robot();
  PlanResult result;
  result.planner = request.planner;
  auto say = [&](const std::string& line) {
    if (progress) progress(line);
  };
  auto fail = [&](PlanStatus status, std::string message) {
    result.status = status;
    result.message = std::move(message);
    result.total_time = seconds(t0);
    return result;
  };
  const auto stopped = [&] { return request.should_stop && request.should_stop(); };
  const auto interrupted = [&](const char* phase) {
    return fail(PlanStatus::Interrupted, std::string("stopped on request ") + phase);
  };

  // --- the request ---
  try {
    model.requireConfiguration(request.start, "start");
    if (request.start_psi &&
        (request.start_psi->size() != model.tubeCount() || !request.start_psi->allFinite()))
      throw Error("start_psi: expected " + std::to_string(model.tubeCount()) + " finite angles");
    if (request.joint_goal) model.requireConfiguration(*request.joint_goal, "joint goal");
    if (!(request.time > 0.0) || !std::isfinite(request.time))
      throw Error("time: expected a positive number of seconds, got " +
                  std::to_string(request.time));
    if (!(request.range >= 0.0) || !std::isfinite(request.range))
      throw Error("range: expected a non-negative length, got " + std::to_string(request.range));
    if (request.goal_samples < 1)
      throw Error("goal_samples: expected at least 1, got " + std::to_string(request.goal_samples));
    if (!(request.goal_time_fraction > 0.0 && request.goal_time_fraction < 1.0))
      throw Error("goal_time_fraction: expected a number in (0, 1)");
    requireValid(request.validity);
    if (!request.joint_goal) {
      TipTarget t{request.target, request.tolerance, request.direction, request.angular_tolerance};
      requireValid(t);
    }
  } catch (const Error& e) {
    return fail(PlanStatus::InvalidInput, e.what());
  }
  if (stopped()) return interrupted("before planning");

  auto space = std::make_shared<JointStateSpace>(model);
  og::SimpleSetup setup(space);
  const ob::SpaceInformationPtr& si = setup.getSpaceInformation();
  auto pool = std::make_shared<const CheckerPool>(scene, request.validity);
  setup.setStateValidityChecker(std::make_shared<ValidityChecker>(si, pool));
  si->setMotionValidator(std::make_shared<SnapFreeMotionValidator>(si, pool));
  // Seeds local to this query (OMPL's global generator would make concurrent queries depend on
  // each other): the state samplers, the planner and the simplifier.
  const std::uint64_t seed = request.seed != 0 ? request.seed : 1;
  space->setSamplerSeed(seed);
  ob::PlannerPtr planner;
  try {
    planner = allocatePlanner(request.planner, si, request.range, seed);
  } catch (const Error& e) {
    return fail(PlanStatus::InvalidInput, e.what());
  }
  setup.setPlanner(planner);

  // --- the start ---
  {
    const PathCheck start = pool->acquire()->checkPath({request.start}, request.start_psi, false);
    if (!start.valid()) return fail(PlanStatus::StartInvalid, "start: " + start.message);
  }
  ob::ScopedState<> start_state(space);
  space->fromConfiguration(request.start, start_state.get());
  setup.setStartState(start_state);

  // --- the goal ---
  std::unique_ptr<kinematics::IkSolver> solver;
  if (request.joint_goal) {
    const StateCheck g = pool->acquire()->checkState(*request.joint_goal);
    if (!g.valid())
      return fail(PlanStatus::GoalInvalid, std::string("joint goal: ") + toString(g.status) +
                                               (g.message.empty() ? "" : ": " + g.message));
    ob::ScopedState<> goal_state(space);
    space->fromConfiguration(*request.joint_goal, goal_state.get());
    setup.setGoalState(goal_state, 1e-6);
  } else {
    say("sampling goal configurations through the IK");
    const Clock::time_point g0 = Clock::now();
    kinematics::IkOptions ik;
    ik.position_tolerance = std::min(1e-5, 0.1 * request.tolerance);
    // The restart count ends a query (repeatable); the time only caps it.
    ik.time_budget = std::max(0.02, request.goal_time_fraction * request.time);
    ik.max_restarts = 20;
    ik.seed = request.seed;
    ik.min_margin = request.validity.min_margin;
    solver = std::make_unique<kinematics::IkSolver>(model, ik, 512);
    TipTarget target{request.target, request.tolerance, request.direction,
                     request.angular_tolerance};
    auto goal = std::make_shared<TipGoal>(si, pool, *solver, target, request.seed);
    const double goal_budget = request.goal_time_fraction * request.time;
    // The time ends the search, not a count: in narrow airways most IK solutions from random
    // seeds touch the wall.
    goal->addSamples(request.goal_samples, std::numeric_limits<int>::max(),
                     goal_budget - seconds(t0), request.should_stop);
    // Without a goal there is nothing to plan to: keep searching for one, up to 80 % of the time.
    if (goal->maxSampleCount() == 0 && !stopped())
      goal->addSamples(1, std::numeric_limits<int>::max(), 0.8 * request.time - seconds(t0),
                       request.should_stop);
    result.goal_states = static_cast<int>(goal->maxSampleCount());
    result.goal_time = seconds(g0);
    if (stopped()) return interrupted("while sampling goal states");
    if (result.goal_states == 0) {
      std::ostringstream s;
      s << "no valid configuration reaches the target within " << request.tolerance * 1e3 << " mm ("
        << goal->attempts() << " IK queries in " << result.goal_time << " s)";
      return fail(PlanStatus::Unreachable, s.str());
    }
    setup.setGoal(goal);
  }
  auto objective = std::make_shared<ob::PathLengthOptimizationObjective>(si);
  if (!request.optimize)
    objective->setCostThreshold(ob::Cost(std::numeric_limits<double>::infinity()));
  setup.getProblemDefinition()->setOptimizationObjective(objective);

  // --- plan ---
  const double budget = request.time - seconds(t0);
  {
    std::ostringstream s;
    s << "planning with " << request.planner << " (" << std::max(budget, 0.0) << " s left)";
    say(s.str());
  }
  const Clock::time_point p0 = Clock::now();
  // The time budget, or sooner should_stop (OMPL polls the condition in its planning loop).
  ob::PlannerStatus solved(ob::PlannerStatus::TIMEOUT);
  if (budget > 0.0 && request.should_stop) {
    solved = setup.solve(
        ob::plannerOrTerminationCondition(ob::timedPlannerTerminationCondition(budget),
                                          ob::PlannerTerminationCondition(request.should_stop)));
  } else if (budget > 0.0) {
    solved = setup.solve(budget);
  }
  result.planning_time = seconds(p0);
  if (stopped()) return interrupted("while planning");
  if (solved != ob::PlannerStatus::EXACT_SOLUTION) {
    std::ostringstream s;
    s << "no path found in the time budget (" << request.time
      << " s; planner status: " << solved.asString() << ")";
    result.collision_checks = pool->collisionChecks();
    return fail(PlanStatus::NoPath, s.str());
  }
  const std::vector<Configuration> raw = toConfigurations(*space, setup.getSolutionPath());

  // --- simplify, then validate start to end ---
  std::vector<Configuration> candidate = raw;
  if (request.simplify) {
    say("simplifying the path");
    const Clock::time_point s0 = Clock::now();
    og::PathGeometric path = setup.getSolutionPath();
    SeededSimplifier simplifier(si, setup.getGoal(), seed);
    // At most kSimplifyRounds rounds (a count, so the result does not depend on the machine's
    // speed), and never longer than a tenth of the budget.
    ob::PlannerTerminationCondition stop = ob::plannerOrTerminationCondition(
        ob::timedPlannerTerminationCondition(std::max(0.1 * request.time, 0.05)),
        ob::IterationTerminationCondition(kSimplifyRounds));
    if (request.should_stop)
      stop = ob::plannerOrTerminationCondition(
          stop, ob::PlannerTerminationCondition(request.should_stop));
    simplifier.simplify(path, stop);
    candidate = toConfigurations(*space, path);
    result.simplify_time = seconds(s0);
    if (stopped()) return interrupted("while simplifying the path");
  }
  say("validating the path from the start");
  const Clock::time_point v0 = Clock::now();
  const CheckerPool::Lease lease = pool->acquire();
  MotionChecker& checker = *lease;
  result.check = checker.checkPath(candidate, request.start_psi, true);
  result.simplified = request.simplify;
  if (!result.check.valid() && request.simplify) {
    result.check = checker.checkPath(raw, request.start_psi, true);
    candidate = raw;
    result.simplified = false;
  }
  result.validation_time = seconds(v0);
  result.collision_checks = pool->collisionChecks();
  if (stopped()) {
    result.check = PathCheck();
    return interrupted("while validating the path");
  }
  if (!result.check.valid())
    return fail(PlanStatus::ValidationFailed,
                "the path failed the final validation: " + result.check.message);
  result.path = candidate;
  og::PathGeometric length_path(si);
  for (const Configuration& q : candidate) {
    ob::ScopedState<> s(space);
    space->fromConfiguration(q, s.get());
    length_path.append(s.get());
  }
  result.path_length = length_path.length();
  result.status = PlanStatus::Solved;
  result.total_time = seconds(t0);
  return result;
}

}  // namespace cannula::planning

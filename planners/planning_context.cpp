#include "cannula/planning/planning_context.hpp"

#include <ompl/base/ScopedState.h>
#include <ompl/base/objectives/PathLengthOptimizationObjective.h>
#include <ompl/base/terminationconditions/IterationTerminationCondition.h>
#include <ompl/geometric/PathSimplifier.h>
#include <ompl/util/Console.h>

#include <atomic>
#include <chrono>
#include <cmath>
#include <limits>
#include <memory>
#include <optional>
#include <sstream>

#include "cannula/error.hpp"
#include "cannula/planning/diagnosis.hpp"
#include "cannula/planning/ompl_context.hpp"

namespace cannula::planning {

namespace ob = ompl::base;
namespace og = ompl::geometric;
using kinematics::Configuration;
using Clock = std::chrono::steady_clock;

namespace {

double seconds(Clock::time_point since) {
  return std::chrono::duration<double>(Clock::now() - since).count();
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

struct PlanningContext::Impl {
  Impl(const environment::Scene& scene_, const PlanRequest& request_, ProgressFn progress_)
      : scene(scene_),
        request((requireValid(request_, scene_.robot()), request_)),
        progress(std::move(progress_)),
        t0(Clock::now()),
        space(std::make_shared<JointStateSpace>(scene_.robot())),
        setup(space),
        si(setup.getSpaceInformation()),
        pool(std::make_shared<const CheckerPool>(scene_, request_.validity)) {
    setup.setStateValidityChecker(std::make_shared<ValidityChecker>(si, pool));
    si->setMotionValidator(std::make_shared<SnapFreeMotionValidator>(si, pool));
    // Seeds local to this query (OMPL's global generator would make concurrent queries depend
    // on each other): the state samplers, the planner and the simplifier.
    seed = request.seed != 0 ? request.seed : 1;
    space->setSamplerSeed(seed);
    setup.setPlanner(allocatePlanner(request.planner, si, request.range, seed));
    auto objective = std::make_shared<ob::PathLengthOptimizationObjective>(si);
    if (!request.optimize)
      objective->setCostThreshold(ob::Cost(std::numeric_limits<double>::infinity()));
    setup.getProblemDefinition()->setOptimizationObjective(objective);
    result.planner = request.planner;
  }

  void say(const std::string& line) const {
    if (progress) progress(line);
  }
  bool stopped() const { return request.should_stop && request.should_stop(); }
  /// Ends the query with `status`: always false (the step's return value).
  bool fail(PlanStatus status, std::string message) {
    result.status = status;
    result.message = std::move(message);
    // Why, where no step set a finer reason (diagnosis.hpp); the IK queries of the goal search.
    if (result.failure.reason == FailureReason::None)
      result.failure =
          defaultDiagnosis(status, result.message, request.joint_goal ? 1 : result.goal_states,
                           request.time, request.max_iterations);
    if (goal) result.failure.ik_queries += goal->attempts();
    result.total_time = seconds(t0);
    ended = true;
    return false;
  }
  bool interrupted(const char* phase) {
    return fail(PlanStatus::Interrupted, std::string("stopped on request ") + phase);
  }
  /// The cheap check before goal sampling (diagnosis.hpp): false, with Unreachable and reason
  /// TargetOutsideLumen, TargetNearWall or TargetInObstacle, when no valid tip can be within
  /// the tolerance of the target.
  bool targetInLumen() {
    const TargetLumenCheck t = checkTargetInLumen(scene, request.target, request.validity);
    if (t.reachable) return true;
    result.failure = targetOutsideLumen(scene, t);
    return fail(PlanStatus::Unreachable, result.failure.explanation);
  }
  /// Why no valid goal configuration was found: the bounded IK diagnosis, at most 200 queries
  /// and 1 s (DiagnosisOptions' defaults, beyond the query's budget: a diagnosis cut short by
  /// the budget's remainder would call reachable targets out of reach); false when interrupted.
  bool diagnoseUnreachable() {
    say("diagnosing why no valid goal configuration was found");
    DiagnosisOptions o;
    o.seed = seed;
    // The deterministic mode: the query count alone (200 queries, about 0.2 s).
    if (request.max_iterations > 0) o.max_time = std::numeric_limits<double>::infinity();
    result.failure = planning::diagnoseUnreachable(scene, request.target, request.validity, o,
                                                   request.should_stop);
    if (result.failure.reason != FailureReason::Interrupted) return true;
    result.failure = FailureDiagnosis();
    return false;
  }
  /// After the planner's time ran out: where the insertion-ordered deployment of each goal state
  /// (at most 16) fails, into result.failure (deployments and the explanation's last clause).
  void diagnoseDeployments() {
    std::vector<kinematics::Configuration> goals;
    if (request.joint_goal)
      goals.push_back(*request.joint_goal);
    else if (goal)
      goals = goal->configurations(16);
    if (goals.empty()) return;
    result.failure.deployments =
        planning::diagnoseDeployments(*pool->acquire(), request.start, request.start_psi, goals);
    result.failure.explanation +=
        "; " + describeDeployments(scene.robot(), result.failure.deployments);
    result.total_time = seconds(t0);
  }
  void requireSolution(const char* step) const {
    if (!raw_path)
      throw Error(std::string("PlanningContext::") + step +
                  ": expected an accepted solution (solve() or acceptSolution() first)");
  }

  const environment::Scene& scene;
  const PlanRequest request;
  const ProgressFn progress;
  const Clock::time_point t0;
  std::shared_ptr<JointStateSpace> space;
  /// The goal sampler's IK solver; declared before `setup`, whose goal refers to it.
  std::unique_ptr<kinematics::IkSolver> solver;
  og::SimpleSetup setup;
  ob::SpaceInformationPtr si;
  std::shared_ptr<const CheckerPool> pool;
  std::uint64_t seed = 1;
  std::shared_ptr<TipGoal> goal;

  PlanResult result;
  bool ended = false;                         ///< a step ended the query (result.status is final)
  std::optional<og::PathGeometric> raw_path;  ///< the accepted solution
  std::vector<Configuration> raw, candidate;
  bool simplified = false;  ///< `candidate` is the simplified path
};

/// Reaches the Impl for the OMPL accessors of ompl_context.hpp.
struct PlanningContextAccess {
  static PlanningContext::Impl& of(const PlanningContext& c) {
    if (!c.impl_) throw Error("PlanningContext: used after being moved from");
    return *c.impl_;
  }
};

void silenceOmplConsole() {
  static const bool done = [] {
    ompl::msg::setLogLevel(ompl::msg::LOG_NONE);
    return true;
  }();
  (void)done;
}

PlanningContext::PlanningContext(const environment::Scene& scene, const PlanRequest& request,
                                 ProgressFn progress)
    : impl_((silenceOmplConsole(), std::make_unique<Impl>(scene, request, std::move(progress)))) {}
PlanningContext::~PlanningContext() = default;
PlanningContext::PlanningContext(PlanningContext&&) noexcept = default;
PlanningContext& PlanningContext::operator=(PlanningContext&&) noexcept = default;

const environment::Scene& PlanningContext::scene() const {
  return PlanningContextAccess::of(*this).scene;
}
const PlanRequest& PlanningContext::request() const {
  return PlanningContextAccess::of(*this).request;
}

bool PlanningContext::checkStart() {
  Impl& m = PlanningContextAccess::of(*this);
  const PathCheck start =
      m.pool->acquire()->checkPath({m.request.start}, m.request.start_psi, false);
  if (!start.valid()) {
    m.result.failure = stateFailure(m.scene, FailureReason::StartInvalid, "start: " + start.message,
                                    m.request.start, m.request.start_psi, m.request.validity);
    return m.fail(PlanStatus::StartInvalid, "start: " + start.message);
  }
  ob::ScopedState<> start_state(m.space);
  m.space->fromConfiguration(m.request.start, start_state.get());
  m.setup.setStartState(start_state);
  return true;
}

bool PlanningContext::sampleGoals() {
  Impl& m = PlanningContextAccess::of(*this);
  if (!m.request.joint_goal && !m.targetInLumen()) return false;
  const PlanRequest& request = m.request;
  if (request.joint_goal) {
    const StateCheck g = m.pool->acquire()->checkState(*request.joint_goal);
    if (!g.valid()) {
      const std::string why = std::string("joint goal: ") + toString(g.status) +
                              (g.message.empty() ? "" : ": " + g.message);
      m.result.failure = stateFailure(m.scene, FailureReason::GoalInvalid, why, *request.joint_goal,
                                      std::nullopt, request.validity);
      return m.fail(PlanStatus::GoalInvalid, why);
    }
    ob::ScopedState<> goal_state(m.space);
    m.space->fromConfiguration(*request.joint_goal, goal_state.get());
    m.setup.setGoalState(goal_state, 1e-6);
    return true;
  }
  m.say("sampling goal configurations through the IK");
  const Clock::time_point g0 = Clock::now();
  kinematics::IkOptions ik;
  ik.position_tolerance = std::min(1e-5, 0.1 * request.target.tolerance);
  // The restart count ends a query (repeatable); the time only caps it (not at all in the
  // deterministic mode).
  const bool counted = request.max_iterations > 0;
  const double kNever = std::numeric_limits<double>::infinity();
  ik.time_budget = counted ? kNever : std::max(0.02, request.goal_time_fraction * request.time);
  ik.max_restarts = 20;
  ik.seed = request.seed;
  ik.min_margin = request.validity.min_margin;
  // The start table (512 drawn configurations, about 10 ms with the analytic models) takes
  // at most a quarter of the goal search's share of the time: a slow model (a fine Cosserat
  // resolution) would otherwise spend seconds on it before the first query. Not bounded in the
  // deterministic mode, whose table is the same on any machine.
  const double table_time = counted ? kNever : 0.25 * request.goal_time_fraction * request.time;
  m.solver = std::make_unique<kinematics::IkSolver>(m.scene.robot(), ik, 512, table_time);
  m.goal = std::make_shared<TipGoal>(m.si, m.pool, *m.solver, request.target, request.seed);
  m.setup.setGoal(m.goal);
  if (counted) {
    // The deterministic mode: a count of IK queries, the whole budget as a safety net.
    m.goal->addSamples(request.goal_samples, request.goal_attempts, request.time - seconds(m.t0),
                       request.should_stop);
  } else {
    const double goal_budget = request.goal_time_fraction * request.time;
    // The time ends the search, not a count: in narrow airways most IK solutions from random
    // seeds touch the wall.
    m.goal->addSamples(request.goal_samples, std::numeric_limits<int>::max(),
                       goal_budget - seconds(m.t0), request.should_stop);
    // Without a goal there is nothing to plan to: keep searching for one, up to 80 % of the
    // time.
    if (m.goal->maxSampleCount() == 0 && !m.stopped())
      m.goal->addSamples(1, std::numeric_limits<int>::max(), 0.8 * request.time - seconds(m.t0),
                         request.should_stop);
  }
  m.result.goal_states = static_cast<int>(m.goal->maxSampleCount());
  m.result.goal_time = seconds(g0);
  if (m.stopped()) return m.interrupted("while sampling goal states");
  if (m.result.goal_states == 0) {
    std::ostringstream s;
    s << "no valid configuration reaches the target within "
      << formatLength(m.scene, request.target.tolerance) << " (the goal search's "
      << m.goal->attempts() << " IK queries in " << m.result.goal_time << " s)";
    if (!m.diagnoseUnreachable()) return m.interrupted("while diagnosing the target");
    // The diagnosis found valid goals the goal search had no time to find: the target is
    // reachable, and what ran out is the time (NoPath, as for a goal with no path in time).
    if (m.result.failure.reason == FailureReason::NoPathInTime) {
      s << "; the diagnosis found " << m.result.failure.valid_goals
        << " valid goal configurations: a longer time budget should find them";
      return m.fail(PlanStatus::NoPath, s.str());
    }
    return m.fail(PlanStatus::Unreachable, s.str());
  }
  return true;
}

bool PlanningContext::solve() {
  Impl& m = PlanningContextAccess::of(*this);
  const PlanRequest& request = m.request;
  const double budget = request.time - seconds(m.t0);
  {
    std::ostringstream s;
    s << "planning with " << request.planner << " (" << std::max(budget, 0.0) << " s left)";
    m.say(s.str());
  }
  const Clock::time_point p0 = Clock::now();
  const ob::ProblemDefinitionPtr& pdef = m.setup.getProblemDefinition();
  // Progress: the anytime planners report each better path; the report is made from the
  // termination condition, which OMPL polls in its planning loop (possibly from several
  // threads: one of them reports per interval).
  struct Progress {
    std::atomic<int> improvements{0};
    std::atomic<double> best{std::nan("")};
    std::atomic<double> next_report{0.0};
  };
  const auto progress = std::make_shared<Progress>();
  progress->next_report = request.progress_interval;
  if (request.on_progress) {
    pdef->setIntermediateSolutionCallback(
        [progress](const ob::Planner*, const std::vector<const ob::State*>&, const ob::Cost& c) {
          progress->improvements.fetch_add(1);
          progress->best.store(c.value());
        });
  }
  const auto report = [&m, &request, &pdef, progress, p0] {
    const double at = seconds(p0);
    double due = progress->next_report.load();
    if (at < due ||
        !progress->next_report.compare_exchange_strong(due, at + request.progress_interval))
      return;
    PlanProgress p;
    p.elapsed = seconds(m.t0);
    p.budget = request.time;
    p.goal_states = m.result.goal_states;
    p.solutions =
        std::max(progress->improvements.load(), static_cast<int>(pdef->getSolutionCount()));
    p.best_cost = progress->best.load();
    if (pdef->hasExactSolution()) {
      const double found = pdef->getSolutions().front().cost_.value();
      if (!(p.best_cost <= found)) p.best_cost = found;
    }
    request.on_progress(p);
  };
  // The time budget (or, deterministic, the iteration count with the time as a safety net), or
  // sooner should_stop (OMPL polls the condition in its planning loop).
  ob::PlannerStatus solved(ob::PlannerStatus::TIMEOUT);
  ob::PlannerTerminationCondition limit = ob::timedPlannerTerminationCondition(budget);
  std::optional<ob::IterationTerminationCondition> iterations;
  if (request.max_iterations > 0) {
    iterations.emplace(static_cast<unsigned int>(request.max_iterations));
    limit = ob::plannerOrTerminationCondition(ob::PlannerTerminationCondition(*iterations), limit);
  }
  if (budget > 0.0 && (request.should_stop || request.on_progress)) {
    solved =
        m.setup.solve(ob::plannerOrTerminationCondition(limit, ob::PlannerTerminationCondition([&] {
                                                          if (request.on_progress) report();
                                                          return m.stopped();
                                                        })));
  } else if (budget > 0.0) {
    solved = m.setup.solve(limit);
  }
  pdef->setIntermediateSolutionCallback({});
  m.result.planning_time = seconds(p0);
  if (m.stopped()) {
    if (!request.keep_path_on_stop || solved != ob::PlannerStatus::EXACT_SOLUTION)
      return m.interrupted("while planning");
    m.say("stopped on request: keeping the best path found so far");
    if (!acceptSolution()) return false;
    m.result.interrupted = true;
    return true;
  }
  if (solved != ob::PlannerStatus::EXACT_SOLUTION) {
    std::ostringstream s;
    if (request.max_iterations > 0 && seconds(m.t0) < request.time)
      s << "no path found in " << request.max_iterations
        << " iterations (planner status: " << solved.asString() << ")";
    else
      s << "no path found in the time budget (" << request.time
        << " s; planner status: " << solved.asString() << ")"
        << (request.max_iterations > 0
                ? "; the safety net ended the deterministic mode: not reproducible"
                : "");
    m.result.collision_checks = m.pool->collisionChecks();
    m.fail(PlanStatus::NoPath, s.str());
    m.diagnoseDeployments();
    return false;
  }
  return acceptSolution();
}

bool PlanningContext::acceptSolution() {
  Impl& m = PlanningContextAccess::of(*this);
  m.raw_path.reset();
  m.raw.clear();
  m.candidate.clear();
  m.simplified = false;
  m.result.path.clear();
  m.result.check = PathCheck();
  m.result.simplified = false;
  m.result.path_length = 0.0;
  m.result.simplify_time = m.result.validation_time = 0.0;
  m.result.status = PlanStatus::InvalidInput;
  m.result.message.clear();
  m.result.failure = FailureDiagnosis();
  m.ended = false;
  const ob::ProblemDefinitionPtr& pdef = m.setup.getProblemDefinition();
  if (!pdef->hasExactSolution()) {
    m.result.collision_checks = m.pool->collisionChecks();
    return m.fail(PlanStatus::NoPath, "no exact solution in the problem definition");
  }
  m.raw_path.emplace(m.setup.getSolutionPath());
  m.raw = toConfigurations(*m.space, *m.raw_path);
  m.candidate = m.raw;
  return true;
}

bool PlanningContext::simplify() {
  Impl& m = PlanningContextAccess::of(*this);
  m.requireSolution("simplify");
  const PlanRequest& request = m.request;
  if (!request.simplify || m.result.interrupted) return true;
  m.say("simplifying the path");
  const Clock::time_point s0 = Clock::now();
  og::PathGeometric path = *m.raw_path;
  SeededSimplifier simplifier(m.si, m.setup.getGoal(), m.seed);
  // At most kSimplifyRounds rounds of vertex reduction and shortcutting (counts, so the result
  // does not depend on the machine's speed when the rounds end first), each operation limited to
  // as many attempts as the path has states, and the time checked between operations: never
  // much longer than a tenth of the budget. (OMPL's PathSimplifier::simplify checks its
  // condition only between whole passes that also smooth the path and re-sample goals, and one
  // such pass through a narrow lumen, every shortcut a motion check at the backbone resolution,
  // took seconds.)
  const double cap = request.max_iterations > 0 ? std::numeric_limits<double>::infinity()
                                                : std::max(0.1 * request.time, 0.05);
  const auto over = [&] {
    return seconds(s0) >= cap || (request.should_stop && request.should_stop());
  };
  for (unsigned round = 0; round < kSimplifyRounds && !over(); ++round) {
    const auto steps = static_cast<unsigned>(std::max<std::size_t>(path.getStateCount(), 4));
    bool changed = simplifier.reduceVertices(path, steps, steps);
    if (over()) break;
    changed = simplifier.shortcutPath(path, steps, steps) || changed;
    if (!changed) break;
  }
  m.candidate = toConfigurations(*m.space, path);
  m.simplified = true;
  m.result.simplify_time = seconds(s0);
  if (m.stopped()) {
    if (!request.keep_path_on_stop) return m.interrupted("while simplifying the path");
    m.say("stopped on request: keeping the path as far as it was simplified");
    m.result.interrupted = true;
  }
  return true;
}

bool PlanningContext::finalCheck() {
  Impl& m = PlanningContextAccess::of(*this);
  m.requireSolution("finalCheck");
  PlanResult& result = m.result;
  m.say("validating the path from the start");
  const Clock::time_point v0 = Clock::now();
  std::vector<Configuration> candidate = m.candidate;
  {
    const CheckerPool::Lease lease = m.pool->acquire();
    MotionChecker& checker = *lease;
    result.check = checker.checkPath(candidate, m.request.start_psi, true);
    result.simplified = m.simplified;
    if (!result.check.valid() && m.simplified) {
      result.check = checker.checkPath(m.raw, m.request.start_psi, true);
      candidate = m.raw;
      result.simplified = false;
    }
    if (result.check.valid() && m.request.mark_canonical) checker.markCanonical(result.check);
  }
  result.validation_time = seconds(v0);
  result.collision_checks = m.pool->collisionChecks();
  if (m.stopped() && !m.request.keep_path_on_stop) {
    result.check = PathCheck();
    return m.interrupted("while validating the path");
  }
  result.interrupted = result.interrupted || m.stopped();
  if (!result.check.valid())
    return m.fail(PlanStatus::ValidationFailed,
                  "the path failed the final validation: " + result.check.message);
  og::PathGeometric length_path(m.si);
  for (const Configuration& q : candidate) {
    ob::ScopedState<> s(m.space);
    m.space->fromConfiguration(q, s.get());
    length_path.append(s.get());
  }
  result.path = std::move(candidate);
  result.path_length = length_path.length();
  result.status = PlanStatus::Solved;
  if (result.interrupted) result.message = "stopped on request: the best path found by then";
  result.total_time = seconds(m.t0);
  m.ended = true;
  return true;
}

PlanResult PlanningContext::run() {
  if (checkStart() && sampleGoals() && solve() && simplify()) finalCheck();
  return result();
}

PlanResult PlanningContext::result() const {
  const Impl& m = PlanningContextAccess::of(*this);
  PlanResult out = m.result;
  if (!m.ended) out.total_time = seconds(m.t0);
  return out;
}

// --- OMPL accessors (ompl_context.hpp) ------------------------------------------------------

og::SimpleSetup& simpleSetup(PlanningContext& context) {
  return PlanningContextAccess::of(context).setup;
}
ob::SpaceInformationPtr spaceInformation(const PlanningContext& context) {
  return PlanningContextAccess::of(context).si;
}
ob::ProblemDefinitionPtr problemDefinition(const PlanningContext& context) {
  return PlanningContextAccess::of(context).setup.getProblemDefinition();
}
std::shared_ptr<JointStateSpace> jointStateSpace(const PlanningContext& context) {
  return PlanningContextAccess::of(context).space;
}
std::shared_ptr<const CheckerPool> checkerPool(const PlanningContext& context) {
  return PlanningContextAccess::of(context).pool;
}
std::shared_ptr<TipGoal> tipGoal(const PlanningContext& context) {
  return PlanningContextAccess::of(context).goal;
}
const kinematics::IkSolver* goalSolver(const PlanningContext& context) {
  return PlanningContextAccess::of(context).solver.get();
}

}  // namespace cannula::planning

/// \file
/// The objective of cannula::design: tasks solved by the planner for one design, staged cheapest
/// first, bounded by counts (design.hpp).

#include <ompl/base/terminationconditions/IterationTerminationCondition.h>

#include <algorithm>
#include <atomic>
#include <cmath>
#include <exception>
#include <functional>
#include <limits>
#include <map>
#include <mutex>
#include <thread>

#include "cannula/design/design.hpp"
#include "cannula/environment/mesh.hpp"
#include "cannula/error.hpp"
#include "cannula/kinematics/inverse_kinematics.hpp"
#include "cannula/planning/diagnosis.hpp"
#include "cannula/planning/ompl_context.hpp"
#include "cannula/planning/planner.hpp"
#include "cannula/planning/planning_context.hpp"

namespace cannula::design {

namespace ob = ompl::base;
using kinematics::RobotModel;

namespace {

/// Stage progress of one task in [0, 1) for the search's last tie-break.
double progressOf(const TaskOutcome& o) {
  switch (o.stage) {
    case TaskStage::Skipped:
    case TaskStage::BaseOutsideLumen:
    case TaskStage::TargetOutsideLumen:
    case TaskStage::TargetNearWall:
      return 0.0;
    case TaskStage::OutOfReach:  // closer is better: 1 mm off scores 0.2, 20 mm off 0.05
      return 0.25 * (1.0 / (1.0 + o.closest_tip_distance / 3e-3));
    case TaskStage::Reached:
    case TaskStage::StartInvalid:
    case TaskStage::NoGoal:
      return 0.4;
    case TaskStage::GoalsFound:
    case TaskStage::NoPath:
    case TaskStage::ValidationFailed:
      return 0.6;
    case TaskStage::Solved:
      return 0.8;
  }
  return 0.0;
}

}  // namespace

const char* toString(TaskStage s) {
  switch (s) {
    case TaskStage::Skipped:
      return "skipped";
    case TaskStage::BaseOutsideLumen:
      return "base_outside_lumen";
    case TaskStage::TargetOutsideLumen:
      return "target_outside_lumen";
    case TaskStage::TargetNearWall:
      return "target_near_wall";
    case TaskStage::OutOfReach:
      return "out_of_reach";
    case TaskStage::Reached:
      return "reached";
    case TaskStage::StartInvalid:
      return "start_invalid";
    case TaskStage::NoGoal:
      return "no_goal";
    case TaskStage::GoalsFound:
      return "goals_found";
    case TaskStage::NoPath:
      return "no_path";
    case TaskStage::ValidationFailed:
      return "validation_failed";
    case TaskStage::Solved:
      return "solved";
  }
  return "unknown";
}

void requireValid(const ObjectiveOptions& o) {
  if (!(o.tolerance > 0.0) || !std::isfinite(o.tolerance))
    throw Error("objective options: tolerance: expected a positive length (m)");
  if (o.reach_restarts < 0) throw Error("objective options: reach_restarts: expected >= 0");
  if (o.goal_restarts < 0) throw Error("objective options: goal_restarts: expected >= 0");
  if (o.goal_samples < 1) throw Error("objective options: goal_samples: expected >= 1");
  if (o.goal_attempts < 1) throw Error("objective options: goal_attempts: expected >= 1");
  if (o.plan_iterations < 1) throw Error("objective options: plan_iterations: expected >= 1");
  if (o.jobs < 1) throw Error("objective options: jobs: expected >= 1");
  planning::requireValid(o.validity);
}

struct Objective::Impl {
  environment::Scene scene;
  std::vector<io::PlanningTask> primary;    ///< Objective::tasks()
  std::vector<io::PlanningTask> secondary;  ///< Objective::secondaryTasks()
  DesignSpace space;
  ObjectiveOptions options;
  std::vector<environment::Scene> task_scenes;  ///< the scene with each task's base
  std::vector<TaskOutcome> screened;            ///< per task: excluded (stage set) or not
  std::vector<bool> excluded;
  std::map<std::vector<long long>, Evaluation> cache;
  int evaluations = 0, hits = 0, pruned = 0;
  std::vector<TaskOutcome> furthest;  ///< Objective::furthestOutcomes()

  /// Whether outcome `b` got further than `a` (furthestOutcomes' order).
  static bool further(const TaskOutcome& b, const TaskOutcome& a) {
    if (b.stage != a.stage) return static_cast<int>(b.stage) > static_cast<int>(a.stage);
    if (b.stage == TaskStage::OutOfReach) return b.closest_tip_distance < a.closest_tip_distance;
    if (b.stage == TaskStage::Solved) return b.min_clearance > a.min_clearance;
    return false;
  }
  void record(const Evaluation& e) {
    for (std::size_t i = 0; i < furthest.size(); ++i) {
      const TaskOutcome& o = i < e.tasks.size() ? e.tasks[i] : e.secondary[i - e.tasks.size()];
      if (further(o, furthest[i])) furthest[i] = o;
    }
  }

  Impl(const environment::Scene& s, std::vector<io::PlanningTask> t,
       std::vector<io::PlanningTask> sec, DesignSpace sp, ObjectiveOptions o)
      : scene(s),
        primary(std::move(t)),
        secondary(std::move(sec)),
        space(std::move(sp)),
        options(o) {}

  /// Tasks by index: the primary ones, then the secondary ones.
  std::size_t count() const { return primary.size() + secondary.size(); }
  const io::PlanningTask& task(std::size_t i) const {
    return i < primary.size() ? primary[i] : secondary[i - primary.size()];
  }

  /// One task's query between the stages of one evaluation (the stages of runTask).
  struct TaskRun {
    TaskOutcome outcome;
    bool open = false;                          ///< decided nothing yet: goes on to the next stage
    std::unique_ptr<environment::Scene> scene;  ///< outlives the context (its checkers)
    std::unique_ptr<kinematics::IkSolver> goal_solver;  ///< outlives the goal
    std::unique_ptr<planning::PlanningContext> context;
    std::shared_ptr<planning::TipGoal> goal;
    /// The evaluation's stop request (Objective::evaluate's should_stop; null or empty: none).
    const std::function<bool()>* stop = nullptr;
    bool stopped() const { return stop != nullptr && *stop && (*stop)(); }
  };

  std::uint64_t taskSeed(std::size_t i) const {
    return options.seed + 7919u * static_cast<std::uint64_t>(i);
  }
  kinematics::IkOptions ikOptions(std::size_t i) const {
    kinematics::IkOptions ik;
    ik.position_tolerance = std::min(1e-5, 0.1 * options.tolerance);
    ik.time_budget = 60.0;  // a cap only: the restart count ends the query (repeatable)
    ik.seed = taskSeed(i);
    ik.min_margin = options.validity.min_margin;
    return ik;
  }

  /// Stage (b): the screening's outcome, then reach with the walls ignored (one IK query with a
  /// bounded number of restarts). Leaves the run open when the target is reached.
  void reach(std::size_t i, const std::shared_ptr<const RobotModel>& robot, TaskRun& run) const {
    if (run.stopped()) return;  // the evaluation is abandoned (evaluateRobot)
    run.outcome = screened[i];
    run.open = false;
    if (excluded[i]) return;
    const io::PlanningTask& task = this->task(i);
    run.scene = std::make_unique<environment::Scene>(task_scenes[i].withRobot(robot));
    kinematics::IkOptions ik = ikOptions(i);
    ik.max_restarts = options.reach_restarts;
    kinematics::IkTarget target;
    target.position = run.scene->worldFromBase().inverse() * task.target;
    const kinematics::IkSolver solver(*robot, ik, 512);
    const kinematics::IkResult r = solver.solve(target, planning::retractedConfiguration(*robot));
    const bool reached =
        r.status == kinematics::IkStatus::Converged || r.position_error <= options.tolerance;
    run.outcome.closest_tip_distance = reached ? 0.0 : r.position_error;
    if (!reached) {
      run.outcome.stage = TaskStage::OutOfReach;
      run.scene.reset();
      return;
    }
    run.outcome.stage = TaskStage::Reached;  // until a later stage decides
    run.open = true;
  }

  /// Stage (c): collision-free, snap-free goal configurations, by attempt count. Leaves the run
  /// open (its context and goal kept for planning) when some were found.
  void goals(std::size_t i, TaskRun& run) const {
    if (!run.open || run.stopped()) return;
    run.open = false;
    const io::PlanningTask& task = this->task(i);
    const std::uint64_t seed = taskSeed(i);
    const RobotModel& model = run.scene->robot();
    kinematics::IkOptions ik = ikOptions(i);
    ik.max_restarts = options.goal_restarts;
    run.goal_solver = std::make_unique<kinematics::IkSolver>(model, ik, 512);
    planning::PlanRequest request;
    request.start = planning::retractedConfiguration(model);
    request.target.position = task.target;
    request.target.tolerance = options.tolerance;
    request.time = 3600.0;  // unused: every step below is bounded by counts
    request.seed = seed;
    request.simplify = false;
    request.mark_canonical = false;  // no trajectory is written
    request.validity = options.validity;
    run.context = std::make_unique<planning::PlanningContext>(*run.scene, request);
    if (!run.context->checkStart()) {
      run.outcome.stage = TaskStage::StartInvalid;
      release(run);
      return;
    }
    run.goal = std::make_shared<planning::TipGoal>(planning::spaceInformation(*run.context),
                                                   planning::checkerPool(*run.context),
                                                   *run.goal_solver, request.target, seed);
    run.goal->addSamples(options.goal_samples, options.goal_attempts,
                         std::numeric_limits<double>::infinity(),
                         run.stop != nullptr ? *run.stop : std::function<bool()>());
    run.outcome.goal_states = static_cast<int>(run.goal->maxSampleCount());
    if (run.outcome.goal_states == 0) {
      run.outcome.stage = TaskStage::NoGoal;
      release(run);
      return;
    }
    run.outcome.stage = TaskStage::GoalsFound;  // until planning decides
    run.open = true;
  }

  /// Stage (d): planning, bounded by iterations, then the final start-to-end validation.
  void plan(TaskRun& run) const {
    if (!run.open || run.stopped()) return;
    run.open = false;
    planning::PlanningContext& context = *run.context;
    ompl::geometric::SimpleSetup& setup = planning::simpleSetup(context);
    setup.setGoal(run.goal);
    ob::IterationTerminationCondition iterations(
        static_cast<unsigned int>(options.plan_iterations));
    // The iteration count first: it counts every poll, as without a stop request.
    const ob::PlannerTerminationCondition ptc =
        run.stop != nullptr && *run.stop
            ? ob::plannerOrTerminationCondition(ob::PlannerTerminationCondition(iterations),
                                                ob::PlannerTerminationCondition(*run.stop))
            : ob::PlannerTerminationCondition(iterations);
    const ob::PlannerStatus status = setup.solve(ptc);
    if (status != ob::PlannerStatus::EXACT_SOLUTION || !context.acceptSolution()) {
      run.outcome.stage = TaskStage::NoPath;
    } else if (!context.finalCheck()) {
      run.outcome.stage = TaskStage::ValidationFailed;
    } else {
      const planning::PlanResult r = context.result();
      run.outcome.stage = TaskStage::Solved;
      run.outcome.min_clearance = r.check.min_clearance;
      run.outcome.min_margin = r.check.min_margin;
    }
    release(run);
  }

  /// Frees a decided run's query (the goal before the solver and context it uses).
  static void release(TaskRun& run) {
    run.goal.reset();
    run.context.reset();
    run.goal_solver.reset();
    run.scene.reset();
  }

  /// Every stage of task i, in order.
  void runTask(std::size_t i, const std::shared_ptr<const RobotModel>& robot, TaskRun& run) const {
    reach(i, robot, run);
    goals(i, run);
    plan(run);
  }

  /// Runs `step(i)` for each index on options.jobs threads; rethrows the first index's error
  /// (whatever the thread count).
  void forEach(const std::vector<std::size_t>& indices,
               const std::function<void(std::size_t)>& step) const {
    std::vector<std::exception_ptr> errors(indices.size());
    std::atomic<std::size_t> next{0};
    auto worker = [&] {
      for (std::size_t k = next++; k < indices.size(); k = next++) {
        try {
          step(indices[k]);
        } catch (...) {
          errors[k] = std::current_exception();
        }
      }
    };
    const int threads = std::min<int>(options.jobs, static_cast<int>(indices.size()));
    std::vector<std::thread> pool;
    for (int k = 1; k < threads; ++k) pool.emplace_back(worker);
    worker();
    for (std::thread& t : pool) t.join();
    for (const std::exception_ptr& err : errors)
      if (err) std::rethrow_exception(err);
  }

  Evaluation evaluateRobot(const std::shared_ptr<const RobotModel>& robot, int must_solve = 0,
                           const std::function<bool()>& should_stop = {}) const {
    std::vector<TaskRun> runs(count());
    for (TaskRun& run : runs) run.stop = &should_stop;
    std::vector<std::size_t> primary_indices(primary.size()), all(count());
    for (std::size_t i = 0; i < all.size(); ++i) all[i] = i;
    std::copy_n(all.begin(), primary.size(), primary_indices.begin());
    // The primary tasks still open or solved: an upper bound on the tasks solved.
    auto possible = [&] {
      int n = 0;
      for (std::size_t i = 0; i < primary.size(); ++i)
        n += runs[i].open || runs[i].outcome.stage == TaskStage::Solved;
      return n;
    };
    Evaluation e;
    bool pruned = false;
    if (must_solve > 0) {
      // Stage by stage over the primary tasks, stopping once must_solve is out of reach.
      forEach(primary_indices, [&](std::size_t i) { reach(i, robot, runs[i]); });
      pruned = possible() < must_solve;
      if (!pruned) {
        forEach(primary_indices, [&](std::size_t i) { goals(i, runs[i]); });
        pruned = possible() < must_solve;
      }
      if (!pruned) {
        forEach(primary_indices, [&](std::size_t i) { plan(runs[i]); });
        pruned = possible() < must_solve;
      }
      if (!pruned) {
        std::vector<std::size_t> rest(all.begin() + static_cast<std::ptrdiff_t>(primary.size()),
                                      all.end());
        forEach(rest, [&](std::size_t i) { runTask(i, robot, runs[i]); });
      }
    } else {
      forEach(all, [&](std::size_t i) { runTask(i, robot, runs[i]); });
    }
    for (TaskRun& run : runs) release(run);  // an undecided task keeps its Reached/GoalsFound
    // A stop request may have cut any stage short: nothing of this evaluation is a result.
    if (should_stop && should_stop()) {
      e.interrupted = true;
      return e;
    }
    e.solved_upper_bound = possible();
    for (std::size_t i = primary.size(); i < count() && pruned; ++i) {
      runs[i].outcome = screened[i];
      runs[i].outcome.stage = TaskStage::Skipped;
    }
    for (std::size_t i = 0; i < count(); ++i)
      (i < primary.size() ? e.tasks : e.secondary).push_back(runs[i].outcome);

    double progress = 0.0;
    bool any = false;
    for (const TaskOutcome& o : e.tasks) {
      progress += progressOf(o);
      if (o.stage != TaskStage::Solved) continue;
      ++e.solved;
      e.min_clearance = any ? std::min(e.min_clearance, o.min_clearance) : o.min_clearance;
      any = true;
    }
    if (pruned) {
      e.pruned = true;
      e.score = e.solved;  // < must_solve: below every design that solves must_solve tasks
      return e;
    }
    progress /= static_cast<double>(e.tasks.size());
    for (const TaskOutcome& o : e.secondary) e.secondary_solved += o.stage == TaskStage::Solved;
    const double c = std::max(e.min_clearance, 0.0);
    // The fraction stays below 1 (0.5 c / (c + 1 mm) + 0.001 p < 1): lexicographic.
    e.score = e.solved + (e.secondary_solved + 0.5 * c / (c + 1e-3) + 1e-3 * progress) /
                             static_cast<double>(e.secondary.size() + 1);
    return e;
  }
};

Objective::Objective(const environment::Scene& scene, std::vector<io::PlanningTask> tasks,
                     DesignSpace space, ObjectiveOptions options,
                     std::vector<io::PlanningTask> secondary) {
  requireValid(options);
  (void)checkSpaceRobots(space);  // io::requireValid, and robots a robot file holds
  if (tasks.empty()) throw Error("design objective: expected at least one task");
  if (!scene.hasLumen()) throw Error("design objective: the scene has no lumen mesh");
  impl_ = std::make_unique<Impl>(scene, std::move(tasks), std::move(secondary), std::move(space),
                                 options);
  Impl& m = *impl_;
  double thinnest = std::numeric_limits<double>::infinity();
  for (const io::TubeSize& s : m.space.catalogue) thinnest = std::min(thinnest, s.outer_diameter);
  const double room = 0.5 * thinnest + m.options.validity.clearance;
  for (std::size_t i = 0; i < m.count(); ++i) {
    const io::PlanningTask& t = m.task(i);
    m.task_scenes.push_back(m.scene.withBase(t.world_from_base));
    TaskOutcome o;
    o.id = t.id;
    // The planner's own check (planning/diagnosis.hpp): the signed depth of the target in the
    // lumen, positive inside.
    planning::TipTarget target;
    target.position = t.target;
    target.tolerance = m.options.tolerance;
    const planning::TargetLumenCheck check =
        planning::checkTargetInLumen(m.scene, target, m.options.validity);
    o.target_wall_distance = check.depth();
    bool out = false;
    if (!m.task_scenes.back().baseInsideLumen()) {
      o.stage = TaskStage::BaseOutsideLumen;
      out = true;
    } else if (!(o.target_wall_distance >= room)) {
      // The side as the planner decides it (a point on the wall is outside, whatever the sign
      // of its zero depth).
      o.stage = check.inside ? TaskStage::TargetNearWall : TaskStage::TargetOutsideLumen;
      out = true;
    }
    m.screened.push_back(o);
    m.excluded.push_back(out);
    if (!out) o.closest_tip_distance = std::numeric_limits<double>::infinity();
    m.furthest.push_back(o);
  }
}

Objective::~Objective() = default;

Evaluation Objective::evaluate(const Design& design, int must_solve,
                               const std::function<bool()>& should_stop) {
  if (must_solve < 0)
    throw Error("design objective: must_solve: expected >= 0, got " + std::to_string(must_solve));
  Impl& m = *impl_;
  const std::vector<long long> key = design.key();
  const auto it = m.cache.find(key);
  // A pruned entry stands while the bound is still out of its reach.
  if (it != m.cache.end() && (!it->second.pruned || it->second.solved_upper_bound < must_solve)) {
    ++m.hits;
    return it->second;
  }
  auto robot = std::make_shared<const RobotModel>(robotSpec(m.space, design));
  Evaluation e = m.evaluateRobot(robot, must_solve, should_stop);
  if (e.interrupted) return e;  // not a score: neither counted nor cached
  ++m.evaluations;
  m.pruned += e.pruned;
  m.record(e);
  m.cache[key] = e;
  return e;
}

Evaluation Objective::evaluate(std::shared_ptr<const RobotModel> robot) {
  if (!robot) throw Error("design objective: expected a robot, got null");
  return impl_->evaluateRobot(robot);
}

const DesignSpace& Objective::space() const { return impl_->space; }
const std::vector<io::PlanningTask>& Objective::tasks() const { return impl_->primary; }
const std::vector<io::PlanningTask>& Objective::secondaryTasks() const { return impl_->secondary; }
const ObjectiveOptions& Objective::options() const { return impl_->options; }
std::vector<int> Objective::excludedTasks() const {
  std::vector<int> out;
  for (std::size_t i = 0; i < impl_->excluded.size(); ++i)
    if (impl_->excluded[i]) out.push_back(static_cast<int>(i));
  return out;
}
bool Objective::everyTaskExcluded() const {
  const std::size_t primary = impl_->primary.size();
  if (primary == 0) return false;
  for (std::size_t i = 0; i < primary; ++i)
    if (i >= impl_->excluded.size() || !impl_->excluded[i]) return false;
  return true;
}
int Objective::evaluations() const { return impl_->evaluations; }
std::vector<TaskOutcome> Objective::furthestOutcomes() const { return impl_->furthest; }
int Objective::cacheHits() const { return impl_->hits; }
int Objective::prunedEvaluations() const { return impl_->pruned; }

}  // namespace cannula::design

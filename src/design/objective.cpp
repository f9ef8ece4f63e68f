/// \file
/// The objective of cannula::design: tasks solved by the planner for one design, staged cheapest
/// first, bounded by counts (design.hpp).

#include <ompl/base/terminationconditions/IterationTerminationCondition.h>
#include <ompl/util/Console.h>

#include <algorithm>
#include <atomic>
#include <cmath>
#include <exception>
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

void silenceOmpl() {
  static const bool done = [] {
    ompl::msg::setLogLevel(ompl::msg::LOG_NONE);
    return true;
  }();
  (void)done;
}

/// Stage progress of one task in [0, 1) for the search's last tie-break.
double progressOf(const TaskOutcome& o) {
  switch (o.stage) {
    case TaskStage::BaseOutsideLumen:
    case TaskStage::TargetOutsideLumen:
      return 0.0;
    case TaskStage::OutOfReach:  // closer is better: 1 mm off scores 0.2, 20 mm off 0.05
      return 0.25 * (1.0 / (1.0 + o.closest_tip_distance / 3e-3));
    case TaskStage::StartInvalid:
    case TaskStage::NoGoal:
      return 0.4;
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
    case TaskStage::BaseOutsideLumen:
      return "base_outside_lumen";
    case TaskStage::TargetOutsideLumen:
      return "target_outside_lumen";
    case TaskStage::OutOfReach:
      return "out_of_reach";
    case TaskStage::StartInvalid:
      return "start_invalid";
    case TaskStage::NoGoal:
      return "no_goal";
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
  int evaluations = 0, hits = 0;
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

  TaskOutcome runTask(std::size_t i, const std::shared_ptr<const RobotModel>& robot) const {
    TaskOutcome o = screened[i];
    if (excluded[i]) return o;
    const io::PlanningTask& task = this->task(i);
    const environment::Scene s = task_scenes[i].withRobot(robot);
    const RobotModel& model = *robot;
    const std::uint64_t seed = options.seed + 7919u * static_cast<std::uint64_t>(i);
    const kinematics::Configuration start = planning::retractedConfiguration(model);

    // (b) reach with the walls ignored: one IK query with a bounded number of restarts.
    kinematics::IkOptions ik;
    ik.position_tolerance = std::min(1e-5, 0.1 * options.tolerance);
    ik.time_budget = 60.0;  // a cap only: the restart count ends the query (repeatable)
    ik.seed = seed;
    ik.min_margin = options.validity.min_margin;
    ik.max_restarts = options.reach_restarts;
    kinematics::IkTarget target;
    target.position = s.worldFromBase().inverse() * task.target;
    {
      const kinematics::IkSolver reach(model, ik, 512);
      const kinematics::IkResult r = reach.solve(target, start);
      const bool reached =
          r.status == kinematics::IkStatus::Converged || r.position_error <= options.tolerance;
      o.closest_tip_distance = reached ? 0.0 : r.position_error;
      if (!reached) {
        o.stage = TaskStage::OutOfReach;
        return o;
      }
    }

    // (c) collision-free, snap-free goal configurations, by attempt count.
    ik.max_restarts = options.goal_restarts;
    const kinematics::IkSolver goal_solver(model, ik, 512);  // outlives the context's goal
    planning::PlanRequest request;
    request.start = start;
    request.target.position = task.target;
    request.target.tolerance = options.tolerance;
    request.time = 3600.0;  // unused: every step below is bounded by counts
    request.seed = seed;
    request.simplify = false;
    request.mark_canonical = false;  // no trajectory is written
    request.validity = options.validity;
    planning::PlanningContext context(s, request);
    if (!context.checkStart()) {
      o.stage = TaskStage::StartInvalid;
      return o;
    }
    auto goal = std::make_shared<planning::TipGoal>(planning::spaceInformation(context),
                                                    planning::checkerPool(context), goal_solver,
                                                    request.target, seed);
    goal->addSamples(options.goal_samples, options.goal_attempts,
                     std::numeric_limits<double>::infinity());
    o.goal_states = static_cast<int>(goal->maxSampleCount());
    if (o.goal_states == 0) {
      o.stage = TaskStage::NoGoal;
      return o;
    }
    ompl::geometric::SimpleSetup& setup = planning::simpleSetup(context);
    setup.setGoal(goal);

    // (d) planning, bounded by iterations, then the final start-to-end validation.
    ob::IterationTerminationCondition iterations(
        static_cast<unsigned int>(options.plan_iterations));
    const ob::PlannerStatus status = setup.solve(ob::PlannerTerminationCondition(iterations));
    if (status != ob::PlannerStatus::EXACT_SOLUTION || !context.acceptSolution()) {
      o.stage = TaskStage::NoPath;
      return o;
    }
    if (!context.finalCheck()) {
      o.stage = TaskStage::ValidationFailed;
      return o;
    }
    const planning::PlanResult r = context.result();
    o.stage = TaskStage::Solved;
    o.min_clearance = r.check.min_clearance;
    o.min_margin = r.check.min_margin;
    return o;
  }

  Evaluation evaluateRobot(const std::shared_ptr<const RobotModel>& robot) const {
    Evaluation e;
    std::vector<TaskOutcome> outcomes(count());
    std::vector<std::exception_ptr> errors(count());
    std::atomic<std::size_t> next{0};
    auto worker = [&] {
      for (std::size_t i = next++; i < count(); i = next++) {
        try {
          outcomes[i] = runTask(i, robot);
        } catch (...) {
          errors[i] = std::current_exception();
        }
      }
    };
    const int threads = std::min<int>(options.jobs, static_cast<int>(count()));
    std::vector<std::thread> pool;
    for (int k = 1; k < threads; ++k) pool.emplace_back(worker);
    worker();
    for (std::thread& t : pool) t.join();
    for (const std::exception_ptr& err : errors)
      if (err) std::rethrow_exception(err);  // the first task's, whatever the thread count
    const auto split = outcomes.begin() + static_cast<std::ptrdiff_t>(primary.size());
    e.tasks.assign(outcomes.begin(), split);
    e.secondary.assign(split, outcomes.end());

    double progress = 0.0;
    bool any = false;
    for (const TaskOutcome& o : e.tasks) {
      progress += progressOf(o);
      if (o.stage != TaskStage::Solved) continue;
      ++e.solved;
      e.min_clearance = any ? std::min(e.min_clearance, o.min_clearance) : o.min_clearance;
      any = true;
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
  silenceOmpl();
  requireValid(options);
  io::requireValid(space);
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
    o.target_wall_distance =
        planning::checkTargetInLumen(m.scene, target, m.options.validity).depth();
    bool out = false;
    if (!m.task_scenes.back().baseInsideLumen()) {
      o.stage = TaskStage::BaseOutsideLumen;
      out = true;
    } else if (!(o.target_wall_distance >= room)) {
      o.stage = TaskStage::TargetOutsideLumen;
      out = true;
    }
    m.screened.push_back(o);
    m.excluded.push_back(out);
    if (!out) o.closest_tip_distance = std::numeric_limits<double>::infinity();
    m.furthest.push_back(o);
  }
}

Objective::~Objective() = default;

Evaluation Objective::evaluate(const Design& design) {
  Impl& m = *impl_;
  const std::vector<long long> key = design.key();
  if (const auto it = m.cache.find(key); it != m.cache.end()) {
    ++m.hits;
    return it->second;
  }
  auto robot = std::make_shared<const RobotModel>(robotSpec(m.space, design));
  Evaluation e = m.evaluateRobot(robot);
  ++m.evaluations;
  m.record(e);
  m.cache.emplace(key, e);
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
int Objective::evaluations() const { return impl_->evaluations; }
std::vector<TaskOutcome> Objective::furthestOutcomes() const { return impl_->furthest; }
int Objective::cacheHits() const { return impl_->hits; }

}  // namespace cannula::design

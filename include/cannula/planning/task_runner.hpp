#pragma once
/// \file
/// Running a list of planning tasks (io::PlanningTask, read by io::loadTaskFile) in one airway:
/// what the `cannula tasks` command and the benchmarks use to plan many base/target pairs with
/// one loaded mesh.
///
/// Each task is one plan() query (planner.hpp) on scene.withBase(task.world_from_base) (the
/// walls are shared, not reloaded), from the robot's fully retracted configuration
/// (retractedConfiguration) to the tip target task.target, with everything else taken from
/// TaskRunOptions::request_template. The tasks run in parallel on TaskRunOptions::jobs threads,
/// each thread taking the next task not yet started. Each task's random seed is taskSeed(seed,
/// task id): it does not depend on the thread that runs the task, on the number of threads or on
/// the task's position in the list, so a run is reproducible (up to the effects of the wall-clock
/// budget: a planner that is given less CPU finds less in the same time) and a task gives the same
/// answer when it is run alone with `cannula plan --seed <its seed>`.
///
/// Frames and units: SI (m, rad, s); positions in the scene's world frame (the mesh's frame).
///
/// Thread safety: runTasks may be called concurrently on one const Scene; the progress function
/// is called under a lock (one call at a time), from the worker threads.
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <functional>
#include <string>
#include <vector>

#include "cannula/environment/scene.hpp"
#include "cannula/io/task_file.hpp"
#include "cannula/planning/planner.hpp"

namespace cannula::planning {

/// How to run the tasks.
struct TaskRunOptions {
  /// The query every task makes, except for `start` (the retracted configuration), `start_psi`
  /// (reset: the canonical state), `target.position` (the task's target), `joint_goal` (reset)
  /// and `seed` (taskSeed(request_template.seed, id)). Its `target.tolerance` (m), `time` (s,
  /// per task), `planner`, `validity` and the rest apply to every task. Its `should_stop`, when
  /// set, cancels the run: tasks under way stop (PlanStatus::Interrupted) and tasks not yet
  /// started are not run.
  PlanRequest request_template;
  /// Worker threads; 0: std::thread::hardware_concurrency() (at least 1). Never more than there
  /// are tasks.
  int jobs = 0;
};

/// The query runTasks makes for `task`: `base` (TaskRunOptions::request_template) from the
/// retracted configuration of `model` to the task's target, with its seed taskSeed(base.seed,
/// task.id) (what a trajectory's record says it solved).
PlanRequest taskRequest(const PlanRequest& base, const kinematics::RobotModel& model,
                        const io::PlanningTask& task);

/// The outcome of one task.
struct TaskOutcome {
  std::string id;          ///< the task's id
  std::size_t index = 0;   ///< its position in the task list
  std::uint64_t seed = 0;  ///< the seed its query used (taskSeed)
  /// False when the run was stopped before the task started: `result` is then Interrupted with
  /// FailureReason::Interrupted and no times.
  bool ran = false;
  PlanResult result;
  /// Solved only (NaN otherwise): the distance from the final tip position of the path
  /// (result.check's last checked point, world frame) to the task's target (m); the smallest
  /// clearance (m) and the smallest stability margin over the validated path
  /// (result.check.min_clearance, result.check.min_margin: the figures `cannula plan` reports).
  double target_error = std::nan("");
  double min_clearance = std::nan("");
  double min_margin = std::nan("");
  bool solved() const { return result.status == PlanStatus::Solved; }
};

/// Told of each finished task (and each task skipped after a stop): the outcome, how many tasks
/// have finished so far (this one included) and how many there are. Called under a lock from the
/// worker threads; it must not call runTasks. An exception it throws stops the run and is
/// rethrown by runTasks.
using TaskProgressFn =
    std::function<void(const TaskOutcome& outcome, std::size_t finished, std::size_t total)>;

/// The seed of the task `id` in a run seeded `seed`: a 64-bit mix (splitmix64) of `seed` and the
/// FNV-1a hash of `id`'s bytes, never 0. Deterministic across platforms and runs.
std::uint64_t taskSeed(std::uint64_t seed, const std::string& id);

/// Runs every task as the file comment says and returns one outcome per task, in task order.
/// `scene` supplies the airway and the robot; its base pose is ignored. Never throws for
/// expected outcomes (an unsolved task is a status in its outcome). Throws cannula::Error before
/// running anything when `tasks` is empty, a task's id is empty or repeats an earlier one's (as
/// io::readTaskFile refuses), jobs is negative, or the request template is not a
/// valid query for the scene's robot (requireValid, for the first task's target; an unknown
/// planner name). An exception from a worker (a bug) or from `progress` stops the run and is
/// rethrown after every thread has finished.
std::vector<TaskOutcome> runTasks(const environment::Scene& scene,
                                  const std::vector<io::PlanningTask>& tasks,
                                  const TaskRunOptions& options,
                                  const TaskProgressFn& progress = {});

}  // namespace cannula::planning

#include "cannula/planning/task_runner.hpp"

#include <algorithm>
#include <atomic>
#include <exception>
#include <mutex>
#include <set>
#include <string>
#include <thread>
#include <utility>

#include "cannula/error.hpp"
#include "cannula/planning/ompl_setup.hpp"

namespace cannula::planning {

std::uint64_t taskSeed(std::uint64_t seed, const std::string& id) {
  std::uint64_t h = 0xcbf29ce484222325ull;  // FNV-1a, 64 bit
  for (const char c : id) {
    h ^= static_cast<unsigned char>(c);
    h *= 0x100000001b3ull;
  }
  // splitmix64 of the combination.
  std::uint64_t z = seed + 0x9e3779b97f4a7c15ull * (h | 1u);
  z = (z ^ (z >> 30)) * 0xbf58476d1ce4e5b9ull;
  z = (z ^ (z >> 27)) * 0x94d049bb133111ebull;
  z ^= z >> 31;
  return z != 0 ? z : 1;
}

PlanRequest taskRequest(const PlanRequest& base, const kinematics::RobotModel& model,
                        const io::PlanningTask& task) {
  PlanRequest r = base;
  r.start = retractedConfiguration(model);
  r.start_psi.reset();
  r.joint_goal.reset();
  r.target.position = task.target;
  r.seed = taskSeed(base.seed, task.id);
  return r;
}

std::vector<TaskOutcome> runTasks(const environment::Scene& scene,
                                  const std::vector<io::PlanningTask>& tasks,
                                  const TaskRunOptions& options, const TaskProgressFn& progress) {
  if (tasks.empty()) throw Error("runTasks: expected at least one task, got none");
  // Ids name the outputs and seed each task: unique and non-empty, as the task-file reader
  // requires.
  std::set<std::string> ids;
  for (std::size_t i = 0; i < tasks.size(); ++i) {
    const std::string where = "runTasks: tasks[" + std::to_string(i) + "].id";
    if (tasks[i].id.empty()) throw Error(where + ": expected a non-empty string");
    if (!ids.insert(tasks[i].id).second)
      throw Error(where + ": '" + tasks[i].id + "' is used by an earlier task");
  }
  if (options.jobs < 0)
    throw Error("runTasks: jobs: expected 0 (every hardware thread) or more, got " +
                std::to_string(options.jobs));
  const kinematics::RobotModel& model = scene.robot();
  requireValid(taskRequest(options.request_template, model, tasks.front()), model);
  requirePlannerName(options.request_template.planner, "runTasks: planner");

  std::size_t jobs = options.jobs > 0 ? static_cast<std::size_t>(options.jobs)
                                      : std::max(1u, std::thread::hardware_concurrency());
  jobs = std::min(jobs, tasks.size());

  std::vector<TaskOutcome> outcomes(tasks.size());
  for (std::size_t i = 0; i < tasks.size(); ++i) {
    outcomes[i].id = tasks[i].id;
    outcomes[i].index = i;
    outcomes[i].seed = taskSeed(options.request_template.seed, tasks[i].id);
  }
  const std::function<bool()>& user_stop = options.request_template.should_stop;
  std::atomic<std::size_t> next{0};
  std::atomic<bool> failed{false};  // a worker or the progress function threw
  std::mutex lock;                  // guards finished, error and the progress calls
  std::size_t finished = 0;
  std::exception_ptr error;

  const auto stopRequested = [&] { return failed.load() || (user_stop && user_stop()); };
  const auto report = [&](const TaskOutcome& o) {
    std::lock_guard<std::mutex> guard(lock);
    ++finished;
    if (progress && !failed.load()) progress(o, finished, tasks.size());
  };
  const auto worker = [&] {
    for (std::size_t i; (i = next++) < tasks.size();) {
      TaskOutcome& o = outcomes[i];
      try {
        if (stopRequested()) {
          o.result.status = PlanStatus::Interrupted;
          o.result.planner = options.request_template.planner;
          o.result.message = "not run: the run was stopped before this task started";
          o.result.failure.reason = FailureReason::Interrupted;
          o.result.failure.explanation = o.result.message;
        } else {
          const environment::Scene task_scene = scene.withBase(tasks[i].world_from_base);
          PlanRequest request = taskRequest(options.request_template, model, tasks[i]);
          // A failure elsewhere stops this query too.
          request.should_stop = stopRequested;
          o.ran = true;
          o.result = plan(task_scene, request);
          if (o.solved() && !o.result.check.checked.empty()) {
            o.target_error =
                (o.result.check.checked.back().tip.translation() - tasks[i].target).norm();
            o.min_clearance = o.result.check.min_clearance;
            o.min_margin = o.result.check.min_margin;
          }
        }
        report(o);
      } catch (...) {
        std::lock_guard<std::mutex> guard(lock);
        if (!error) error = std::current_exception();
        failed.store(true);
      }
    }
  };

  std::vector<std::thread> threads;
  threads.reserve(jobs - 1);
  try {
    for (std::size_t k = 1; k < jobs; ++k) threads.emplace_back(worker);
  } catch (...) {  // no more threads: the ones started (and this one) do the work
  }
  worker();  // the calling thread is one of the workers
  for (std::thread& t : threads) t.join();
  if (error) std::rethrow_exception(error);
  return outcomes;
}

}  // namespace cannula::planning

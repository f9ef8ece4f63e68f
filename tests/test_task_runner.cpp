// planning::runTasks on the shipped synthetic task file (environments/airways): one outcome per
// task in order, solved paths that start retracted and end on the target (checked with the
// forward kinematics, independently of the planner), seeds independent of the threads, and
// cancellation.
#include <gtest/gtest.h>

#include <atomic>
#include <cmath>
#include <memory>
#include <set>
#include <string>
#include <vector>

#include "cannula/environment/scene.hpp"
#include "cannula/error.hpp"
#include "cannula/io/scene_file.hpp"
#include "cannula/io/task_file.hpp"
#include "cannula/kinematics/forward_kinematics.hpp"
#include "cannula/kinematics/stability.hpp"
#include "cannula/planning/task_runner.hpp"

namespace {

using namespace cannula;
using planning::PlanStatus;
using planning::TaskOutcome;

const std::string kAirways = std::string(CANNULA_SOURCE_DIR) + "/environments/airways";

/// The airway of the synthetic tasks with the bronchial robot, loaded once for every test.
class TaskRunner : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    file_ =
        std::make_unique<io::TaskFile>(io::loadTaskFile(kAirways + "/bronchial_tree_tasks.json"));
    io::SceneSpec spec;
    spec.source = "synthetic tasks";
    spec.length_unit = "mm";
    spec.metres_per_unit = 1e-3;
    spec.robot_file = std::string(CANNULA_SOURCE_DIR) + "/environments/robots/bronchial.yaml";
    io::SceneEntry mesh;
    mesh.type = io::SceneEntry::Type::Mesh;
    mesh.role = io::SceneRole::Lumen;
    mesh.name = "environment[0]";
    mesh.file = file_->mesh;
    mesh.length_unit = "mm";
    mesh.metres_per_unit = 1e-3;
    spec.environment.push_back(mesh);
    scene_ = std::make_unique<environment::Scene>(spec);
  }
  static void TearDownTestSuite() {
    scene_.reset();
    file_.reset();
  }

  static planning::TaskRunOptions options(double time, int jobs) {
    planning::TaskRunOptions o;
    o.request_template.time = time;
    o.request_template.seed = 7;
    o.jobs = jobs;
    return o;
  }

  static std::unique_ptr<io::TaskFile> file_;
  static std::unique_ptr<environment::Scene> scene_;
};
std::unique_ptr<io::TaskFile> TaskRunner::file_;
std::unique_ptr<environment::Scene> TaskRunner::scene_;

TEST_F(TaskRunner, SolvedPathsStartRetractedAndEndOnTheTarget) {
  const std::vector<io::PlanningTask>& tasks = file_->tasks;
  const planning::TaskRunOptions opt = options(1.0, 2);
  std::vector<std::size_t> reported;
  const std::vector<TaskOutcome> out = planning::runTasks(
      *scene_, tasks, opt, [&](const TaskOutcome& o, std::size_t finished, std::size_t total) {
        EXPECT_EQ(total, tasks.size());
        EXPECT_EQ(finished, reported.size() + 1);
        reported.push_back(o.index);
      });
  ASSERT_EQ(out.size(), tasks.size());
  // Every task reported once.
  EXPECT_EQ(std::set<std::size_t>(reported.begin(), reported.end()).size(), tasks.size());

  const kinematics::RobotModel& model = scene_->robot();
  const kinematics::Configuration retracted = planning::retractedConfiguration(model);
  const double tolerance = opt.request_template.target.tolerance;
  int solved = 0;
  for (std::size_t i = 0; i < out.size(); ++i) {
    const TaskOutcome& o = out[i];
    EXPECT_EQ(o.id, tasks[i].id);
    EXPECT_EQ(o.index, i);
    EXPECT_TRUE(o.ran) << o.id;
    EXPECT_EQ(o.seed, planning::taskSeed(7, tasks[i].id));
    if (!o.solved()) {
      EXPECT_TRUE(std::isnan(o.target_error)) << o.id;
      EXPECT_TRUE(o.result.path.empty()) << o.id;
      continue;
    }
    ++solved;
    const std::vector<kinematics::Configuration>& path = o.result.path;
    ASSERT_GE(path.size(), 2u) << o.id;
    EXPECT_EQ(path.front().translation, retracted.translation) << o.id;
    EXPECT_EQ(path.front().rotation, retracted.rotation) << o.id;
    // The final tip, recomputed: the canonical state of the last vertex (turned from rest,
    // which the validated path arrives in), its forward kinematics, placed at the task's base.
    const kinematics::PathResult rest = kinematics::turnFromRest(model, path.back());
    ASSERT_EQ(rest.status, kinematics::PathStatus::Completed) << o.id;
    kinematics::KinematicsData data(model);
    data.psi = rest.final_psi;
    data.has_solution = true;
    const kinematics::FkResult fk = kinematics::forwardKinematics(model, data, path.back());
    ASSERT_EQ(fk.status, kinematics::FkStatus::Ok) << o.id;
    const Eigen::Vector3d tip = tasks[i].world_from_base * fk.tip.translation();
    const double error = (tip - tasks[i].target).norm();
    EXPECT_LE(error, tolerance + 1e-9) << o.id;
    EXPECT_NEAR(o.target_error, error, 1e-6) << o.id;
    EXPECT_GT(o.min_clearance, 0.0) << o.id;
    EXPECT_GE(o.min_clearance, opt.request_template.validity.clearance) << o.id;
    EXPECT_GE(o.min_margin, opt.request_template.validity.min_margin) << o.id;
    EXPECT_EQ(o.min_clearance, o.result.check.min_clearance);
  }
  // The bronchial robot solves most of the synthetic tree (README): not none of it.
  EXPECT_GE(solved, static_cast<int>(tasks.size()) / 2);
}

TEST_F(TaskRunner, OneOrTwoThreadsGiveTheSameStatusesAndSeeds) {
  // The tasks that solve quickly (main bronchi, generation 2): their result does not hang on
  // the time budget, so it must not hang on the threads either.
  std::vector<io::PlanningTask> tasks;
  for (const io::PlanningTask& t : file_->tasks)
    if (t.id.find("_main_gen2_") != std::string::npos) tasks.push_back(t);
  ASSERT_GE(tasks.size(), 3u);
  const std::vector<TaskOutcome> one = planning::runTasks(*scene_, tasks, options(2.0, 1));
  const std::vector<TaskOutcome> two = planning::runTasks(*scene_, tasks, options(2.0, 2));
  ASSERT_EQ(one.size(), tasks.size());
  ASSERT_EQ(two.size(), tasks.size());
  for (std::size_t i = 0; i < tasks.size(); ++i) {
    EXPECT_EQ(one[i].id, tasks[i].id);
    EXPECT_EQ(two[i].id, tasks[i].id);
    EXPECT_EQ(one[i].seed, two[i].seed);
    EXPECT_EQ(one[i].result.status, two[i].result.status) << tasks[i].id;
  }
  // The seed follows the id, not the position: the same task alone has the same seed.
  const std::vector<TaskOutcome> alone =
      planning::runTasks(*scene_, {tasks.back()}, options(2.0, 3));
  ASSERT_EQ(alone.size(), 1u);
  EXPECT_EQ(alone[0].seed, one.back().seed);
  EXPECT_EQ(alone[0].result.status, one.back().result.status);
}

TEST_F(TaskRunner, ShouldStopStopsEveryTask) {
  const std::vector<io::PlanningTask>& tasks = file_->tasks;
  {
    planning::TaskRunOptions opt = options(30.0, 2);
    opt.request_template.should_stop = [] { return true; };
    const std::vector<TaskOutcome> out = planning::runTasks(*scene_, tasks, opt);
    ASSERT_EQ(out.size(), tasks.size());
    for (std::size_t i = 0; i < out.size(); ++i) {
      EXPECT_EQ(out[i].id, tasks[i].id);
      EXPECT_FALSE(out[i].ran);
      EXPECT_EQ(out[i].result.status, PlanStatus::Interrupted);
      EXPECT_EQ(out[i].result.failure.reason, planning::FailureReason::Interrupted);
    }
  }
  {
    // A stop after the first finished task: with a budget of 30 s per task the run would take
    // minutes; stopped, the tasks under way end Interrupted and the rest never start.
    std::atomic<bool> stop{false};
    planning::TaskRunOptions opt = options(30.0, 2);
    opt.request_template.should_stop = [&] { return stop.load(); };
    const std::vector<TaskOutcome> out = planning::runTasks(
        *scene_, tasks, opt, [&](const TaskOutcome&, std::size_t, std::size_t) { stop = true; });
    ASSERT_EQ(out.size(), tasks.size());
    int finished = 0, interrupted = 0;
    for (const TaskOutcome& o : out) {
      if (o.result.status == PlanStatus::Interrupted) {
        ++interrupted;
        EXPECT_TRUE(o.result.path.empty());
      } else {
        ++finished;
      }
    }
    EXPECT_GE(finished, 1);
    EXPECT_LE(finished, 2);  // at most one per thread was past its last stop check
    EXPECT_EQ(finished + interrupted, static_cast<int>(tasks.size()));
  }
}

TEST_F(TaskRunner, InvalidOptionsAreRefusedBeforeAnythingRuns) {
  const std::vector<io::PlanningTask>& tasks = file_->tasks;
  int calls = 0;
  const planning::TaskProgressFn count = [&](const TaskOutcome&, std::size_t, std::size_t) {
    ++calls;
  };
  planning::TaskRunOptions opt = options(1.0, 1);
  opt.request_template.planner = "no_such_planner";
  EXPECT_THROW(planning::runTasks(*scene_, tasks, opt, count), Error);
  opt = options(-1.0, 1);
  EXPECT_THROW(planning::runTasks(*scene_, tasks, opt, count), Error);
  opt = options(1.0, -1);
  EXPECT_THROW(planning::runTasks(*scene_, tasks, opt, count), Error);
  EXPECT_THROW(planning::runTasks(*scene_, {}, options(1.0, 1), count), Error);
  // Ids as the task-file reader requires them: non-empty, each once.
  std::vector<io::PlanningTask> twice = {tasks.front(), tasks.front()};
  try {
    planning::runTasks(*scene_, twice, options(1.0, 1), count);
    ADD_FAILURE() << "a repeated id was accepted";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("tasks[1].id: '" + tasks.front().id +
                                         "' is used by an earlier task"),
              std::string::npos)
        << e.what();
  }
  std::vector<io::PlanningTask> unnamed = {tasks.front()};
  unnamed[0].id.clear();
  EXPECT_THROW(planning::runTasks(*scene_, unnamed, options(1.0, 1), count), Error);
  EXPECT_EQ(calls, 0);
}

TEST(TaskSeed, DependsOnTheSeedAndTheIdOnly) {
  EXPECT_EQ(planning::taskSeed(1, "a"), planning::taskSeed(1, "a"));
  EXPECT_NE(planning::taskSeed(1, "a"), planning::taskSeed(2, "a"));
  EXPECT_NE(planning::taskSeed(1, "a"), planning::taskSeed(1, "b"));
  EXPECT_NE(planning::taskSeed(0, ""), 0u);
}

}  // namespace

// Snap-free planning (planning/planner.hpp): known free, blocked and snapping problems; every
// returned path is re-checked independently of the planner.
#include <gtest/gtest.h>
#include <ompl/geometric/planners/informedtrees/BITstar.h>

#include <atomic>
#include <chrono>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <mutex>
#include <random>
#include <thread>
#include <vector>

#include "cannula/error.hpp"
#include "cannula/io/task_file.hpp"
#include "cannula/kinematics/forward_kinematics.hpp"
#include "cannula/kinematics/inverse_kinematics.hpp"
#include "cannula/kinematics/sampling.hpp"
#include "cannula/planning/ompl_context.hpp"
#include "cannula/planning/ompl_setup.hpp"
#include "cannula/planning/planner.hpp"
#include "cannula/planning/planning_context.hpp"
#include "cannula/planning/tip_target.hpp"
#include "planning_helpers.hpp"
#include "test_helpers.hpp"

namespace cannula::test {
namespace {

using kinematics::Configuration;
using planning::PlanRequest;
using planning::PlanResult;
using planning::PlanStatus;

/// Follows the equilibrium along the path from the start's state turned from rest, segment by
/// segment, with the kinematics alone (not the planner's checker): no snap anywhere, margins
/// positive, and every vertex reached in its state turned from rest.
::testing::AssertionResult snapFree(const kinematics::RobotModel& model,
                                    const std::vector<Configuration>& path) {
  if (path.empty()) return ::testing::AssertionFailure() << "empty path";
  kinematics::PathResult rest = kinematics::turnFromRest(model, path.front());
  if (!rest.snaps.empty()) return ::testing::AssertionFailure() << "the start snaps from rest";
  kinematics::TubeVector psi = rest.final_psi;
  for (std::size_t i = 0; i + 1 < path.size(); ++i) {
    kinematics::PathFollowOptions o;
    o.samples = 200;
    const kinematics::PathResult r = kinematics::followPath(model, path[i], psi, path[i + 1], o);
    if (r.status != kinematics::PathStatus::Completed || !r.snaps.empty())
      return ::testing::AssertionFailure() << "segment " << i << " snaps or fails";
    for (const kinematics::PathSample& s : r.samples)
      if (!(s.stability_margin > 0.0))
        return ::testing::AssertionFailure() << "segment " << i << " loses stability";
    psi = r.final_psi;
  }
  return ::testing::AssertionSuccess();
}

/// The two paths have the same vertices, bit for bit.
void expectSamePath(const PlanResult& a, const PlanResult& b) {
  ASSERT_EQ(a.path.size(), b.path.size());
  for (std::size_t i = 0; i < a.path.size(); ++i)
    EXPECT_EQ(a.path[i].toVector(), b.path[i].toVector()) << "vertex " << i;
}

using Planner = SceneFolder;

TEST_F(Planner, FindsAJointGoalInAFreeSceneWithEveryPlanner) {
  const environment::Scene s = scene("seed_prototype");
  for (const std::string& name : planning::plannerNames()) {
    PlanRequest r;
    r.start = planning::retractedConfiguration(s.robot());
    r.joint_goal = turned(fullOverlap(), 100.0);
    r.planner = name;
    // Stop at the first solution, with a budget that a loaded machine cannot exhaust.
    r.optimize = false;
    r.time = 20.0;
    const PlanResult p = planning::plan(s, r);
    ASSERT_EQ(p.status, PlanStatus::Solved) << name << ": " << p.message;
    EXPECT_EQ(p.planner, name);
    EXPECT_LT((p.path.front().toVector() - r.start.toVector()).norm(), 1e-12);
    EXPECT_LT((p.path.back().toVector() - r.joint_goal->toVector()).norm(), 1e-6);
    EXPECT_TRUE(p.check.valid());
    EXPECT_TRUE(snapFree(s.robot(), p.path)) << name;
    EXPECT_EQ(p.collision_checks, 0u) << "a scene without obstacles makes no collision query";
  }
}

TEST_F(Planner, AvoidsAStraightMotionThatSnaps) {
  // Under both torsion models (the Cosserat robot snaps at a larger relative rotation).
  for (const auto& [robot, goal_deg] :
       {std::pair{"seed_prototype", 300.0}, std::pair{"seed_prototype_cosserat", 330.0}}) {
    const environment::Scene s = scene(robot);
    const Configuration start = fullOverlap();                                // lambda 2.8
    const Configuration goal = turned(seedPose(60.0, 20.0, 65.0), goal_deg);  // lambda 0.67
    // The straight joint motion snaps: the relative rotation grows past the snap angle while
    // the curved overlap is still long.
    const kinematics::PathResult straight =
        kinematics::followPath(s.robot(), start, std::nullopt, goal);
    ASSERT_EQ(straight.status, kinematics::PathStatus::Completed) << robot;
    ASSERT_FALSE(straight.snaps.empty()) << robot;
    PlanRequest r;
    r.start = start;
    r.joint_goal = goal;
    r.time = 20.0;
    r.optimize = false;
    const PlanResult p = planning::plan(s, r);
    // A snapping path is never returned; this problem has a snap-free one (shorten the
    // overlap, then turn), which the planner finds.
    ASSERT_EQ(p.status, PlanStatus::Solved) << robot << ": " << p.message;
    EXPECT_GT(p.path.size(), 2u) << robot;
    EXPECT_TRUE(snapFree(s.robot(), p.path)) << robot;
    EXPECT_GE(p.check.min_margin, r.validity.min_margin) << robot;
  }
}

TEST_F(Planner, ReportsNoPathWhenTheTimeBudgetIsTooShort) {
  const environment::Scene s = scene("seed_prototype");
  PlanRequest r;
  r.start = fullOverlap();
  r.joint_goal = turned(seedPose(60.0, 20.0, 65.0), 300.0);  // needs a detour (test above)
  r.time = 1e-7;  // spent before the planner starts (checking the goal takes longer)
  const PlanResult p = planning::plan(s, r);
  EXPECT_EQ(p.status, PlanStatus::NoPath) << p.message;
  EXPECT_TRUE(p.path.empty());
}

TEST_F(Planner, RefusesAGoalPastTheSnapAngle) {
  const environment::Scene s = scene("seed_prototype");
  PlanRequest r;
  r.start = fullOverlap();
  r.joint_goal = turned(fullOverlap(), 300.0);  // only reachable through a snap
  const PlanResult p = planning::plan(s, r);
  EXPECT_EQ(p.status, PlanStatus::GoalInvalid) << p.message;
  EXPECT_NE(p.message.find("snaps_from_rest"), std::string::npos) << p.message;
  EXPECT_TRUE(p.path.empty());
}

/// The shipped tortuous tube (environments/airways/tortuous_tube.yaml), and a query from the
/// retracted robot to the tip target at its far end, (0, 0, 22) mm in the world frame.
environment::Scene tortuousTube() {
  return environment::Scene::load(std::string(CANNULA_SOURCE_DIR) +
                                  "/environments/airways/tortuous_tube.yaml");
}
PlanRequest toTheTubesEnd(const environment::Scene& s) {
  PlanRequest r;
  r.start = planning::retractedConfiguration(s.robot());
  r.target.position = Eigen::Vector3d(0.0, 0.0, 0.022);
  return r;
}

TEST_F(Planner, ReachesATipTargetInTheTortuousTube) {
  const environment::Scene s = tortuousTube();
  PlanRequest r = toTheTubesEnd(s);
  r.target.tolerance = 0.5e-3;
  r.time = 5.0;
  const PlanResult p = planning::plan(s, r);
  ASSERT_EQ(p.status, PlanStatus::Solved) << p.message;
  // The tip of the last vertex, recomputed: in its state turned from rest, within tolerance.
  const kinematics::PathResult rest = kinematics::turnFromRest(s.robot(), p.path.back());
  ASSERT_TRUE(rest.snaps.empty());
  kinematics::KinematicsData data(s.robot());
  data.psi = rest.final_psi;
  data.has_solution = true;
  const kinematics::FkResult fk = kinematics::forwardKinematics(s.robot(), data, p.path.back());
  const Eigen::Vector3d tip = s.worldFromBase() * fk.tip.translation();
  EXPECT_LE((tip - r.target.position).norm(), r.target.tolerance);
  // An independent checker re-validates the path, and it keeps its clearance.
  planning::MotionChecker fresh(s);
  const planning::PathCheck again = fresh.checkPath(p.path);
  EXPECT_TRUE(again.valid()) << again.message;
  EXPECT_GT(p.check.min_clearance, r.validity.clearance);
  EXPECT_TRUE(snapFree(s.robot(), p.path));
}

TEST_F(Planner, ReportsBlockedStartsGoalsAndTargets) {
  // A plate across the tortuous tube's straight entrance, 20 mm from the base.
  const std::string airway = std::string(CANNULA_SOURCE_DIR) + "/environments/airways/";
  const std::filesystem::path path = dir_ / "plugged.yaml";
  {
    std::ofstream out(path);
    out << "length_unit: mm\nrobot: " << airway << "../robots/three_tube.yaml\n"
        << "base_pose: {position: [0, 0, 10], rotation_rpy_deg: [0, 0, 0]}\n"
        << "environment:\n"
        << "  - {type: mesh, file: " << airway
        << "tortuous_tube.stl, length_unit: mm, role: lumen}\n"
        << "  - {type: box, size: [30, 30, 2], pose: {position: [0, 0, 30]}, role: obstacle}\n";
  }
  const environment::Scene s = environment::Scene::load(path.string());
  const kinematics::RobotModel& m = s.robot();
  PlanRequest r;
  r.start = planning::retractedConfiguration(m);
  r.time = 1.0;
  // Beyond the plate, on the lumen's centreline: no valid configuration reaches it.
  r.target.position = Eigen::Vector3d(0.00319, 0.0, 0.03754);
  PlanResult p = planning::plan(s, r);
  EXPECT_EQ(p.status, PlanStatus::Unreachable) << p.message;
  EXPECT_EQ(p.failure.reason, planning::FailureReason::GoalsTouchWall) << p.failure.explanation;
  // A start through the plate.
  kinematics::TubeVector ends(3);
  ends << 0.03, 0.035, 0.04;
  r.start = m.configurationFromExtensions(ends);
  r.target.position = Eigen::Vector3d(0.0, 0.0, 0.015);
  p = planning::plan(s, r);
  EXPECT_EQ(p.status, PlanStatus::StartInvalid) << p.message;
  // A joint goal through the plate.
  r.start = planning::retractedConfiguration(m);
  r.joint_goal = m.configurationFromExtensions(ends);
  p = planning::plan(s, r);
  EXPECT_EQ(p.status, PlanStatus::GoalInvalid) << p.message;
}

TEST_F(Planner, RefusesInvalidRequestsWithAMessageNamingTheField) {
  const environment::Scene s = scene("seed_prototype");
  PlanRequest r;
  r.start = planning::retractedConfiguration(s.robot());
  r.target.position = Eigen::Vector3d(0, 0, 0.1);
  auto expect = [&](PlanRequest bad, const char* field) {
    const PlanResult p = planning::plan(s, bad);
    EXPECT_EQ(p.status, PlanStatus::InvalidInput) << field;
    EXPECT_NE(p.message.find(field), std::string::npos) << p.message;
  };
  PlanRequest b = r;
  b.planner = "dijkstra";
  expect(b, "planner");
  b = r;
  b.time = 0.0;
  expect(b, "time");
  b = r;
  b.target.position.x() = std::nan("");
  expect(b, "target");
  b = r;
  b.target.tolerance = -1.0;
  expect(b, "tolerance");
  b = r;
  b.start.rotation[0] = std::nan("");
  expect(b, "start");
  b = r;
  b.validity.clearance = -1.0;
  expect(b, "clearance");
  b = r;
  b.progress_interval = 0.0;
  expect(b, "progress_interval");
}

TEST_F(Planner, OnePlannerNameCheckForEveryCaller) {
  for (const std::string& name : planning::plannerNames())
    EXPECT_NO_THROW(planning::requirePlannerName(name)) << name;
  try {
    planning::requirePlannerName("dijkstra", "--planner");
    ADD_FAILURE() << "dijkstra accepted";
  } catch (const Error& e) {
    const std::string what = e.what();
    EXPECT_EQ(what.rfind("--planner: expected one of ", 0), 0u) << what;
    EXPECT_NE(what.find("got 'dijkstra'"), std::string::npos) << what;
    for (const std::string& name : planning::plannerNames())
      EXPECT_NE(what.find(name), std::string::npos) << name;
  }
  // plan() refuses it with the same words (allocatePlanner uses the same check).
  const environment::Scene s = scene("seed_prototype");
  PlanRequest r;
  r.start = planning::retractedConfiguration(s.robot());
  r.target.position = Eigen::Vector3d(0, 0, 0.1);
  r.planner = "dijkstra";
  const PlanResult p = planning::plan(s, r);
  EXPECT_EQ(p.status, PlanStatus::InvalidInput);
  EXPECT_NE(p.message.find("planner: expected one of "), std::string::npos) << p.message;
}

TEST_F(Planner, TheDeterministicModeDoesNotDependOnTheMachinesSpeed) {
  const environment::Scene s = tortuousTube();
  PlanRequest r = toTheTubesEnd(s);
  r.planner = "rrtconnect";
  r.seed = 5;
  r.max_iterations = 5000;
  r.goal_attempts = 40;
  r.time = 600.0;  // the safety net, never reached here
  const PlanResult fast = planning::plan(s, r);
  ASSERT_EQ(fast.status, PlanStatus::Solved) << fast.message;
  // The same query on a machine a hundred times slower: every poll of the stop condition (before
  // each IK query, at each planner iteration, in the simplifier) sleeps.
  PlanRequest slow = r;
  slow.should_stop = [] {
    std::this_thread::sleep_for(std::chrono::microseconds(300));
    return false;
  };
  const PlanResult again = planning::plan(s, slow);
  ASSERT_EQ(again.status, PlanStatus::Solved) << again.message;
  EXPECT_EQ(again.goal_states, fast.goal_states);
  ASSERT_EQ(again.path.size(), fast.path.size());
  for (std::size_t i = 0; i < fast.path.size(); ++i) {
    EXPECT_EQ(again.path[i].translation, fast.path[i].translation) << i;
    EXPECT_EQ(again.path[i].rotation, fast.path[i].rotation) << i;
  }
  EXPECT_EQ(again.path_length, fast.path_length);

  // Where the timed mode depends on the speed: a target no valid configuration reaches (the end
  // of the tube's centreline, past its bends) keeps the goal search busy until its time ends,
  // so a slower machine makes fewer IK queries and reports other evidence.
  const auto slowed = [](PlanRequest q, int micros) {
    q.should_stop = [micros] {
      std::this_thread::sleep_for(std::chrono::microseconds(micros));
      return false;
    };
    return q;
  };
  PlanRequest far = r;
  far.target.position = Eigen::Vector3d(0.0613596281, 0.0540305082, 0.0927254412);
  far.max_iterations = 0;
  far.time = 0.6;
  const PlanResult timed_fast = planning::plan(s, far);
  const PlanResult timed_slow = planning::plan(s, slowed(far, 3000));
  ASSERT_EQ(timed_fast.status, PlanStatus::Unreachable) << timed_fast.message;
  ASSERT_EQ(timed_slow.status, PlanStatus::Unreachable) << timed_slow.message;
  EXPECT_NE(timed_fast.failure.ik_queries, timed_slow.failure.ik_queries);
  // Deterministic: the same queries and the same evidence at either speed.
  far.max_iterations = 5000;
  far.time = 600.0;
  const PlanResult counted_fast = planning::plan(s, far);
  const PlanResult counted_slow = planning::plan(s, slowed(far, 3000));
  ASSERT_EQ(counted_fast.status, PlanStatus::Unreachable) << counted_fast.message;
  ASSERT_EQ(counted_slow.status, PlanStatus::Unreachable) << counted_slow.message;
  EXPECT_EQ(counted_fast.failure.reason, counted_slow.failure.reason);
  EXPECT_EQ(counted_fast.failure.ik_queries, counted_slow.failure.ik_queries);
  EXPECT_EQ(counted_fast.failure.ik_queries, far.goal_attempts + 200);  // goal search + diagnosis
  // The explanation carries the evidence's numbers (closest tip, penetration, counts).
  EXPECT_EQ(counted_fast.failure.explanation, counted_slow.failure.explanation);
}

TEST_F(Planner, AStopKeepsTheBestPathOnlyOnceOneWasFound) {
  const environment::Scene s = tortuousTube();
  PlanRequest r = toTheTubesEnd(s);
  r.planner = "rrtstar";  // anytime: it keeps improving until stopped
  r.time = 600.0;
  r.keep_path_on_stop = true;
  r.progress_interval = 1e-6;  // a report at (nearly) every poll of the termination condition
  // The stop comes at the first report: before RRT* has sampled anything, so without a path.
  {
    std::atomic<bool> stop{false};
    std::vector<planning::PlanProgress> seen;
    std::mutex lock;
    PlanRequest q = r;
    q.should_stop = [&] { return stop.load(); };
    q.on_progress = [&](const planning::PlanProgress& p) {
      const std::lock_guard<std::mutex> guard(lock);
      seen.push_back(p);
      stop = true;
    };
    const PlanResult p = planning::plan(s, q);
    EXPECT_EQ(p.status, PlanStatus::Interrupted) << p.message;
    EXPECT_TRUE(p.path.empty());
    EXPECT_FALSE(p.interrupted);
    ASSERT_FALSE(seen.empty());
    EXPECT_EQ(seen.front().solutions, 0);
    EXPECT_TRUE(std::isnan(seen.front().best_cost));
    EXPECT_EQ(seen.front().goal_states, p.goal_states);
    EXPECT_EQ(seen.front().budget, 600.0);
  }
  // The stop comes once a report counts a path: Solved with the best path, validated.
  std::atomic<bool> stop{false};
  std::atomic<double> best{std::nan("")};
  PlanRequest q = r;
  q.should_stop = [&] { return stop.load(); };
  q.on_progress = [&](const planning::PlanProgress& p) {
    if (p.solutions > 0 && !stop) {
      EXPECT_TRUE(std::isfinite(p.best_cost));
      best = p.best_cost;
      stop = true;
    }
  };
  const PlanResult p = planning::plan(s, q);
  ASSERT_EQ(p.status, PlanStatus::Solved) << p.message;
  EXPECT_TRUE(p.interrupted);
  EXPECT_LT(p.planning_time, 60.0);
  EXPECT_TRUE(p.check.valid());
  planning::MotionChecker fresh(s);
  EXPECT_TRUE(fresh.checkPath(p.path).valid());
  // Not simplified after the stop: the path is the planner's, as long as the best reported.
  EXPECT_FALSE(p.simplified);
  EXPECT_LE(p.path_length, best.load() + 1e-9);
  // Without keep_path_on_stop the same stop discards it.
  stop = false;
  q.keep_path_on_stop = false;
  const PlanResult d = planning::plan(s, q);
  EXPECT_EQ(d.status, PlanStatus::Interrupted);
  EXPECT_TRUE(d.path.empty());
}

TEST_F(Planner, TheSameSeedGivesTheSamePath) {
  const environment::Scene s = scene("seed_prototype");
  PlanRequest r;
  r.start = fullOverlap();
  r.joint_goal = turned(seedPose(60.0, 20.0, 65.0), 300.0);
  r.time = 600.0;  // ends at the first path; the simplifier's rounds end before its time cap
  r.seed = 42;
  const PlanResult a = planning::plan(s, r);
  const PlanResult b = planning::plan(s, r);
  ASSERT_EQ(a.status, PlanStatus::Solved);
  ASSERT_EQ(b.status, PlanStatus::Solved);
  expectSamePath(a, b);
}

// The steps of a PlanningContext, run one by one, are plan(): the same seed gives the same path.
TEST_F(Planner, TheContextsStepsArePlansPipeline) {
  const environment::Scene s = scene("seed_prototype");
  PlanRequest r;
  r.start = fullOverlap();
  r.joint_goal = turned(seedPose(60.0, 20.0, 65.0), 300.0);
  // The query ends at its first path; a budget this large keeps the simplifier's time cap (a
  // tenth of it) from ending it before its rounds do, even in a sanitizer build on a loaded
  // machine, so the two runs simplify alike.
  r.time = 600.0;
  r.seed = 42;
  const PlanResult a = planning::plan(s, r);
  planning::PlanningContext context(s, r);
  ASSERT_NE(planning::spaceInformation(context), nullptr);
  ASSERT_NE(planning::problemDefinition(context), nullptr);
  EXPECT_EQ(planning::problemDefinition(context)->getStartStateCount(), 0u);
  ASSERT_TRUE(context.checkStart());
  EXPECT_EQ(planning::problemDefinition(context)->getStartStateCount(), 1u);
  ASSERT_TRUE(context.sampleGoals());
  EXPECT_NE(planning::problemDefinition(context)->getGoal(), nullptr);
  EXPECT_EQ(planning::tipGoal(context), nullptr);  // a joint-space goal
  ASSERT_TRUE(context.solve());
  ASSERT_TRUE(context.simplify());
  ASSERT_TRUE(context.finalCheck());
  const PlanResult b = context.result();
  ASSERT_EQ(a.status, PlanStatus::Solved);
  ASSERT_EQ(b.status, PlanStatus::Solved);
  EXPECT_EQ(a.simplified, b.simplified);
  EXPECT_EQ(a.path_length, b.path_length);
  expectSamePath(a, b);
}

// A solution found through the context's SimpleSetup (as ompl::tools::Benchmark does) goes
// through the same exact-solution check, simplification and final check.
TEST_F(Planner, TheContextChecksASolutionFoundThroughItsSimpleSetup) {
  const environment::Scene s = scene("seed_prototype");
  PlanRequest r;
  r.start = planning::retractedConfiguration(s.robot());
  r.joint_goal = turned(fullOverlap(), 100.0);
  r.optimize = false;
  r.time = 20.0;
  planning::PlanningContext context(s, r);
  ASSERT_TRUE(context.checkStart());
  ASSERT_TRUE(context.sampleGoals());
  ASSERT_EQ(planning::simpleSetup(context).solve(20.0), ompl::base::PlannerStatus::EXACT_SOLUTION);
  ASSERT_TRUE(context.acceptSolution());
  ASSERT_TRUE(context.simplify());
  ASSERT_TRUE(context.finalCheck());
  const PlanResult p = context.result();
  ASSERT_EQ(p.status, PlanStatus::Solved) << p.message;
  EXPECT_TRUE(snapFree(s.robot(), p.path));
  planning::MotionChecker fresh(s);
  EXPECT_TRUE(fresh.checkPath(p.path).valid());
  EXPECT_GT(p.path_length, 0.0);
}

TEST_F(Planner, TheContextSamplesTipGoalsAndRefusesStepsOutOfOrder) {
  const environment::Scene s = tortuousTube();
  PlanRequest r = toTheTubesEnd(s);
  r.target.tolerance = 0.5e-3;
  r.time = 5.0;
  planning::PlanningContext context(s, r);
  // No solution yet: the later steps refuse, the exact-solution check says why.
  EXPECT_THROW(context.simplify(), Error);
  EXPECT_THROW(context.finalCheck(), Error);
  EXPECT_FALSE(context.acceptSolution());
  EXPECT_EQ(context.result().status, PlanStatus::NoPath);
  ASSERT_TRUE(context.checkStart());
  ASSERT_TRUE(context.sampleGoals());
  const std::shared_ptr<planning::TipGoal> goal = planning::tipGoal(context);
  ASSERT_NE(goal, nullptr);
  ASSERT_NE(planning::goalSolver(context), nullptr);
  EXPECT_GE(goal->maxSampleCount(), 1u);
  EXPECT_EQ(context.result().goal_states, static_cast<int>(goal->maxSampleCount()));
  EXPECT_EQ((goal->target().position - r.target.position).norm(), 0.0);
}

// The goal search's IK start table keeps to the query's time: with a budget no configuration
// fits in, the table stops after its first draw (a slow model spent seconds on it before any
// query); in the deterministic mode it is the full table of the request's seed, on any machine.
TEST_F(Planner, TheGoalSearchsStartTableKeepsToTheTimeExceptInTheDeterministicMode) {
  const environment::Scene s = scene("seed_prototype");
  PlanRequest r;
  r.start = planning::retractedConfiguration(s.robot());
  r.target.position = Eigen::Vector3d(0.0, 0.02, 0.15);
  r.seed = 3;
  r.time = 1e-5;
  {
    planning::PlanningContext context(s, r);
    context.sampleGoals();
    ASSERT_NE(planning::goalSolver(context), nullptr);
    EXPECT_LE(planning::goalSolver(context)->table().configurations.size(), 1u);
  }
  r.time = 600.0;
  r.max_iterations = 100;
  r.goal_attempts = 1;
  planning::PlanningContext context(s, r);
  context.sampleGoals();
  ASSERT_NE(planning::goalSolver(context), nullptr);
  kinematics::IkOptions o;
  o.seed = r.seed;
  const kinematics::IkSolver reference(s.robot(), o, 512);
  ASSERT_GT(reference.table().configurations.size(), 100u);
  EXPECT_EQ(planning::goalSolver(context)->table().tips, reference.table().tips);
}

// The step-by-step context prints nothing, also as the first query of a process (ctest runs
// each test in a process of its own): OMPL's "Info: Solution found ..." went to stdout when
// only plan() silenced OMPL.
TEST_F(Planner, TheContextPrintsNothing) {
  const environment::Scene s = tortuousTube();
  PlanRequest r = toTheTubesEnd(s);
  r.max_iterations = 3000;
  r.goal_attempts = 200;
  r.time = 120.0;
  ::testing::internal::CaptureStdout();
  ::testing::internal::CaptureStderr();
  planning::PlanningContext context(s, r);
  const PlanResult result = context.run();
  const std::string out = ::testing::internal::GetCapturedStdout();
  const std::string err = ::testing::internal::GetCapturedStderr();
  EXPECT_EQ(result.status, PlanStatus::Solved) << result.message;
  EXPECT_EQ(out, "");
  EXPECT_EQ(err, "");
}

TEST(TipTarget, TheErrorIsTheDistanceAndTheTangentsAngleAndRefusesAZeroDirection) {
  planning::TipTarget t;
  t.position = Eigen::Vector3d(0.01, 0.0, 0.1);
  Eigen::Isometry3d tip = Eigen::Isometry3d::Identity();
  tip.translation() = Eigen::Vector3d(0.01, 0.003, 0.1 + 0.004);
  EXPECT_NEAR(planning::tipTargetError(t, tip).position, 0.005, 1e-15);  // a 3-4-5 triangle
  t.direction = Eigen::Vector3d(0.0, 2.0, 2.0);  // 45 degrees from the tip's z axis
  EXPECT_NEAR(planning::tipTargetError(t, tip).angle, kPi / 4, 1e-12);
  t.direction = Eigen::Vector3d::Zero();
  EXPECT_THROW(planning::tipTargetError(t, tip), Error);
}

TEST_F(Planner, TheContextRefusesAnInvalidRequestNamingTheField) {
  const environment::Scene s = scene("seed_prototype");
  PlanRequest r;
  r.start = fullOverlap();
  r.target.tolerance = 0.0;
  try {
    planning::PlanningContext context(s, r);
    FAIL() << "expected cannula::Error";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("tolerance"), std::string::npos) << e.what();
  }
  r.target.tolerance = 1e-3;
  r.planner = "dijkstra";
  EXPECT_THROW(planning::PlanningContext(s, r), Error);
}

// A target at the edge of the workspace, which the IK brings within the target's tolerance
// (1 mm) but never within its own, tighter one (planning_context.cpp: 0.1 of the tolerance, at
// most 10 um): its closest answers are goal states all the same. The premise is checked first
// (no IK query converges, some reach within the tolerance), then the query is planned in the
// deterministic mode and its last vertex checked by forward kinematics alone.
TEST_F(Planner, GoalsWithinTheTargetsToleranceCountWhereTheIkCannotConverge) {
  const environment::Scene s = environment::Scene::load(
      std::string(CANNULA_SOURCE_DIR) + "/environments/airways/bronchial_tree_bronchial.yaml");
  const Eigen::Vector3d target(-13.777e-3, 0.0, 160e-3);  // world frame, m
  const double tolerance = 1e-3;
  kinematics::IkOptions ik;
  ik.position_tolerance = std::min(1e-5, 0.1 * tolerance);
  const kinematics::IkSolver solver(s.robot(), ik);
  kinematics::IkTarget base_target;
  base_target.position = s.worldFromBase().inverse() * target;
  std::mt19937_64 rng(7);
  int within = 0;
  for (int k = 0; k < 40; ++k) {
    const kinematics::IkResult q =
        solver.solve(base_target, kinematics::randomConfiguration(s.robot(), rng, kPi));
    ASSERT_NE(q.status, kinematics::IkStatus::Converged) << "query " << k;
    within += q.position_error <= tolerance ? 1 : 0;
  }
  ASSERT_GT(within, 0) << "no IK answer within the tolerance: the premise does not hold";

  PlanRequest r;
  r.start = planning::retractedConfiguration(s.robot());
  r.target.position = target;
  r.target.tolerance = tolerance;
  r.time = 120.0;  // a safety net only: the counts below end the query
  r.max_iterations = 1000;
  r.goal_attempts = 200;
  const PlanResult p = planning::plan(s, r);
  ASSERT_EQ(p.status, PlanStatus::Solved) << p.message << " " << p.failure.explanation;
  EXPECT_GE(p.goal_states, 1);
  kinematics::KinematicsData data(s.robot());
  const kinematics::FkResult fk = kinematics::forwardKinematics(s.robot(), data, p.path.back());
  ASSERT_EQ(fk.status, kinematics::FkStatus::Ok);
  const double error = (s.worldFromBase() * fk.tip.translation() - target).norm();
  EXPECT_LE(error, tolerance);
  EXPECT_GT(error, ik.position_tolerance);  // a goal the IK did not converge to
  EXPECT_TRUE(snapFree(s.robot(), p.path));
}

// A loose direction widens the goal region: the same target, asked 90 degrees around a
// direction no goal points along, is reached (the IK used to chase the exact direction and give
// up on the position, so the plan reported the target out of reach); a tight one around the
// same direction is still missed, and the plan's tip keeps within the loose cone.
TEST_F(Planner, ALooseAngularToleranceWidensTheGoalRegion) {
  const environment::Scene s = environment::Scene::load(
      std::string(CANNULA_SOURCE_DIR) + "/environments/airways/bronchial_tree_bronchial.yaml");
  PlanRequest r;
  r.start = planning::retractedConfiguration(s.robot());
  r.target.position = Eigen::Vector3d(-23.546e-3, -4.941e-3, 170.494e-3);
  r.target.direction = Eigen::Vector3d::UnitZ();
  r.time = 120.0;  // a safety net only: the counts below end the query
  r.max_iterations = 1000;
  r.goal_attempts = 400;
  r.target.angular_tolerance = kPi / 2;
  const PlanResult loose = planning::plan(s, r);
  ASSERT_EQ(loose.status, PlanStatus::Solved) << loose.message << " " << loose.failure.explanation;
  kinematics::KinematicsData data(s.robot());
  const kinematics::FkResult fk = kinematics::forwardKinematics(s.robot(), data, loose.path.back());
  ASSERT_EQ(fk.status, kinematics::FkStatus::Ok);
  const Eigen::Isometry3d tip = s.worldFromBase() * fk.tip;
  EXPECT_TRUE(planning::tipTargetError(r.target, tip).within(r.target, 1e-9, 1e-9));
  EXPECT_TRUE(snapFree(s.robot(), loose.path));
  r.target.angular_tolerance = 0.02;
  EXPECT_NE(planning::plan(s, r).status, PlanStatus::Solved);
  // Beyond pi no cone is wider: refused, as the CLI refuses --angle-tolerance above 180.
  r.target.angular_tolerance = 3.2;
  const PlanResult wide = planning::plan(s, r);
  EXPECT_EQ(wide.status, PlanStatus::InvalidInput);
  EXPECT_NE(wide.message.find("angular tolerance"), std::string::npos) << wide.message;
}

/// The hardest shipped synthetic task: a generation-4 target behind a turn into another plane,
/// whose goal states lie at the tubes' rotation limits close to the wall.
environment::Scene syntheticTask(const std::string& id, Eigen::Vector3d& target) {
  const std::string dir = std::string(CANNULA_SOURCE_DIR) + "/environments/airways/";
  const environment::Scene tree = environment::Scene::load(dir + "bronchial_tree_bronchial.yaml");
  for (const io::PlanningTask& t : io::loadTaskFile(dir + "bronchial_tree_tasks.json").tasks)
    if (t.id == id) {
      target = t.target;
      return tree.withBase(t.world_from_base);
    }
  throw Error("no task " + id);
}

// The deployment planner on the narrow synthetic passage: a path that passes the independent
// checks and, when the deployment path answered, is exactly the insertion-ordered deployment
// of its last vertex.
TEST_F(Planner, TheDeploymentPlannerEntersANarrowBranchInsertionOrdered) {
  Eigen::Vector3d target;
  const environment::Scene s = syntheticTask("tree_left_gen2_s24_gen4_s29", target);
  PlanRequest r;
  r.start = planning::retractedConfiguration(s.robot());
  r.target.position = target;
  r.planner = "deploy";
  // A budget a loaded machine cannot exhaust (the query ends at its first path), and whose
  // tenth, the simplifier's time cap, its rounds end before: the same path twice below.
  r.time = 600.0;
  r.seed = 3;
  planning::PlanningContext context(s, r);
  ASSERT_TRUE(context.checkStart());
  ASSERT_TRUE(context.sampleGoals()) << context.result().message;
  ASSERT_TRUE(context.solve()) << context.result().message;
  const auto planner = std::dynamic_pointer_cast<planning::DeploymentRRTConnect>(
      planning::simpleSetup(context).getPlanner());
  ASSERT_NE(planner, nullptr);
  const ompl::geometric::PathGeometric raw = planning::simpleSetup(context).getSolutionPath();
  if (planner->solvedByDeployment()) {
    const std::shared_ptr<planning::JointStateSpace> space = planning::jointStateSpace(context);
    const Configuration last = space->toConfiguration(raw.getState(raw.getStateCount() - 1));
    const std::vector<Configuration> deployment =
        planning::deploymentPath(s.robot(), r.start, last);
    ASSERT_EQ(raw.getStateCount(), deployment.size());
    for (std::size_t i = 0; i < deployment.size(); ++i)
      EXPECT_EQ(space->toConfiguration(raw.getState(i)).toVector(), deployment[i].toVector());
  }
  ASSERT_TRUE(context.simplify());
  ASSERT_TRUE(context.finalCheck()) << context.result().message;
  const PlanResult p = context.result();
  EXPECT_TRUE(snapFree(s.robot(), p.path));
  planning::MotionChecker fresh(s);
  const planning::PathCheck again = fresh.checkPath(p.path);
  EXPECT_TRUE(again.valid()) << again.message;
  EXPECT_GE(p.check.min_clearance, r.validity.clearance);
  // The same seed, the same path (the planner's and the sampler's random numbers are local).
  expectSamePath(p, planning::plan(s, r));
}

// Its parameters are OMPL parameters, checked on the way in; with the deployment paths off it
// solves through RRT-Connect (a joint-space goal is a goal state to deploy to, too).
TEST_F(Planner, TheDeploymentPlannersParametersAreChecked) {
  const environment::Scene s = scene("seed_prototype");
  PlanRequest r;
  r.start = planning::retractedConfiguration(s.robot());
  r.joint_goal = turned(fullOverlap(), 100.0);
  r.planner = "deploy";
  r.optimize = false;
  r.time = 20.0;
  planning::PlanningContext context(s, r);
  const auto planner = std::dynamic_pointer_cast<planning::DeploymentRRTConnect>(
      planning::simpleSetup(context).getPlanner());
  ASSERT_NE(planner, nullptr);
  EXPECT_TRUE(planner->params().setParam("deployment_bias", "0.8"));
  EXPECT_EQ(planner->deploymentBias(), 0.8);
  EXPECT_THROW(planner->setDeploymentBias(1.5), Error);
  EXPECT_THROW(planner->setDeploymentSpread(-1.0), Error);
  EXPECT_TRUE(planner->params().setParam("deployment_paths", "0"));
  EXPECT_FALSE(planner->tryDeploymentPaths());
  const PlanResult p = context.run();
  ASSERT_EQ(p.status, PlanStatus::Solved) << p.message;
  EXPECT_TRUE(snapFree(s.robot(), p.path));
  EXPECT_FALSE(planner->solvedByDeployment());
}

// The goal sampler's states are distinct goal configurations: each satisfies the region and the
// validity checks, and no two are the same IK solution (the solver's start table and restarts,
// the same for every query of one target, would otherwise give the same few again).
TEST_F(Planner, TheGoalSamplerFindsDistinctValidGoalStates) {
  Eigen::Vector3d target;
  const environment::Scene s = syntheticTask("tree_right_main_gen3_s3", target);
  PlanRequest r;
  r.start = planning::retractedConfiguration(s.robot());
  r.target.position = target;
  r.time = 30.0;
  planning::PlanningContext context(s, r);
  ASSERT_TRUE(context.checkStart());
  ASSERT_TRUE(context.sampleGoals()) << context.result().message;
  const std::shared_ptr<planning::TipGoal> goal = planning::tipGoal(context);
  goal->addSamples(8, 2000, 20.0);
  const unsigned n = goal->maxSampleCount();
  ASSERT_GE(n, 6u) << "goal states found in " << goal->attempts() << " IK queries";
  const ompl::base::SpaceInformationPtr si = planning::spaceInformation(context);
  std::vector<ompl::base::State*> states;
  for (unsigned k = 0; k < n; ++k) {
    states.push_back(si->allocState());
    goal->sampleGoal(states.back());
    EXPECT_TRUE(goal->isSatisfied(states.back()));
    EXPECT_TRUE(si->isValid(states.back()));
  }
  for (unsigned a = 0; a < n; ++a)
    for (unsigned b = a + 1; b < n; ++b)
      EXPECT_GE(si->distance(states[a], states[b]), 1e-4) << "goal states " << a << ", " << b;
  for (ompl::base::State* st : states) si->freeState(st);
}

// BIT* on a query whose goal region has several goal states and whose solution is direct (the
// synthetic task that made OMPL 1.5's BIT* dereference a pruned goal vertex in plan_bench):
// repeated short queries are all solved (none crashes), and the planner is set up
// without graph pruning. The queries run in the deterministic mode (a fixed count of IK queries
// for the goals and of planner iterations), so that a slow machine or a sanitizer build gets
// the same goal states as a fast one: with a 0.2 s wall-clock budget, an AddressSanitizer build
// found no goal in its share of the time and the query never reached BIT*.
TEST_F(Planner, BitStarSurvivesDirectSolutionsToSeveralGoals) {
  Eigen::Vector3d target;
  const environment::Scene s = syntheticTask("tree_right_main_gen3_s3", target);
  PlanRequest r;
  r.start = planning::retractedConfiguration(s.robot());
  r.target.position = target;
  r.planner = "bitstar";
  r.time = 120.0;  // a safety net only: the iteration counts end every query
  r.max_iterations = 300;
  r.goal_attempts = 60;
  for (std::uint64_t seed = 1; seed <= 12; ++seed) {
    r.seed = seed;
    const PlanResult p = planning::plan(s, r);
    ASSERT_EQ(p.status, PlanStatus::Solved) << "seed " << seed << ": " << p.message;
    EXPECT_GE(p.goal_states, 2) << "seed " << seed;
    EXPECT_TRUE(snapFree(s.robot(), p.path)) << "seed " << seed;
  }
  planning::PlanningContext context(s, r);
  const auto bit = std::dynamic_pointer_cast<ompl::geometric::BITstar>(
      planning::simpleSetup(context).getPlanner());
  ASSERT_NE(bit, nullptr);
  EXPECT_FALSE(bit->getPruning());
}

}  // namespace
}  // namespace cannula::test

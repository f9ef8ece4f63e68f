// Queries from several threads at once on one shared robot model and scene give the results of
// serial runs (the thread-safety contract of kinematics/inverse_kinematics.hpp and
// planning/planner.hpp).
#include <gtest/gtest.h>

#include <random>
#include <thread>

#include "cannula/kinematics/inverse_kinematics.hpp"
#include "cannula/kinematics/sampling.hpp"
#include "cannula/planning/planner.hpp"
#include "planning_helpers.hpp"
#include "test_helpers.hpp"

namespace cannula::test {
namespace {

using kinematics::Configuration;

constexpr int kThreads = 4;

/// Runs job(i) for i in [0, n) on kThreads threads, each taking every kThreads-th index.
template <class Job>
void inParallel(int n, const Job& job) {
  std::vector<std::thread> threads;
  for (int t = 0; t < kThreads; ++t)
    threads.emplace_back([&, t] {
      for (int i = t; i < n; i += kThreads) job(i);
    });
  for (std::thread& th : threads) th.join();
}

TEST(Concurrency, IkQueriesFromManyThreadsMatchSerialOnes) {
  const kinematics::RobotModel model(threeTubeSpec());
  kinematics::IkOptions options;
  options.time_budget = 60.0;  // never the limit: the restart count ends a query
  options.max_restarts = 50;
  const kinematics::IkSolver solver(model, options, 256);
  std::mt19937_64 rng(5);
  std::vector<kinematics::IkTarget> targets;
  kinematics::KinematicsData data(model);
  for (int k = 0; k < 32; ++k) {
    const Configuration q = kinematics::randomConfiguration(model, rng, 1.0);
    const kinematics::PathResult rest = kinematics::turnFromRest(model, q);
    data.psi = rest.final_psi;
    data.has_solution = true;
    kinematics::IkTarget t;
    t.position = kinematics::forwardKinematics(model, data, q).tip.translation();
    targets.push_back(t);
  }
  const Configuration seed = model.midConfiguration();
  std::vector<kinematics::IkResult> serial, parallel(targets.size());
  for (const kinematics::IkTarget& t : targets) serial.push_back(solver.solve(t, seed));
  inParallel(static_cast<int>(targets.size()),
             [&](int i) { parallel[i] = solver.solve(targets[i], seed); });
  int converged = 0;
  for (std::size_t i = 0; i < targets.size(); ++i) {
    EXPECT_EQ(parallel[i].status, serial[i].status) << "target " << i;
    EXPECT_EQ(parallel[i].q.toVector(), serial[i].q.toVector()) << "target " << i;
    EXPECT_EQ(parallel[i].psi, serial[i].psi) << "target " << i;
    converged += serial[i].status == kinematics::IkStatus::Converged;
  }
  EXPECT_GT(converged, 24);
}

using ConcurrentPlanning = SceneFolder;

TEST_F(ConcurrentPlanning, PlansFromManyThreadsMatchSerialOnes) {
  // One scene without obstacles (joint goals through the snap-avoiding detour) and one airway
  // (tip targets), each shared by every thread.
  const environment::Scene free = scene("seed_prototype");
  const environment::Scene tube = environment::Scene::load(
      std::string(CANNULA_SOURCE_DIR) + "/environments/airways/tortuous_tube.yaml");
  std::vector<std::pair<const environment::Scene*, planning::PlanRequest>> queries;
  for (int k = 0; k < 4; ++k) {
    planning::PlanRequest r;
    r.start = fullOverlap();
    r.joint_goal = turned(seedPose(60.0, 20.0, 65.0), 250.0 + 20.0 * k);
    r.seed = 10 + k;
    r.time = 20.0;  // never the limit: each query ends with its path
    queries.emplace_back(&free, r);
  }
  for (int k = 0; k < 4; ++k) {
    planning::PlanRequest r;
    r.start = planning::retractedConfiguration(tube.robot());
    r.target.position = Eigen::Vector3d(0.0, 0.0, 0.020 + 0.002 * k);
    r.seed = 20 + k;
    r.time = 20.0;
    r.goal_time_fraction = 0.05;  // 1 s for four goal states: the count ends the sampling
    queries.emplace_back(&tube, r);
  }
  std::vector<planning::PlanResult> serial, parallel(queries.size());
  for (const auto& [s, r] : queries) serial.push_back(planning::plan(*s, r));
  inParallel(static_cast<int>(queries.size()),
             [&](int i) { parallel[i] = planning::plan(*queries[i].first, queries[i].second); });
  for (std::size_t i = 0; i < queries.size(); ++i) {
    ASSERT_EQ(serial[i].status, planning::PlanStatus::Solved) << i << ": " << serial[i].message;
    ASSERT_EQ(parallel[i].status, serial[i].status) << i << ": " << parallel[i].message;
    ASSERT_EQ(parallel[i].path.size(), serial[i].path.size()) << "query " << i;
    for (std::size_t v = 0; v < serial[i].path.size(); ++v)
      EXPECT_EQ(parallel[i].path[v].toVector(), serial[i].path[v].toVector())
          << "query " << i << " vertex " << v;
    EXPECT_EQ(parallel[i].check.checked.size(), serial[i].check.checked.size()) << "query " << i;
  }
}

}  // namespace
}  // namespace cannula::test

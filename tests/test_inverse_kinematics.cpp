#include <limits>

#include "cannula/kinematics/inverse_kinematics.hpp"
#include "test_helpers.hpp"

namespace cannula::test {
namespace {

Configuration home(const RobotModel& model) { return model.midConfiguration(); }

// The tip and tool frame of a configuration reached from the seed along a straight motion.
FkResult reachedFrom(const RobotModel& model, const Configuration& seed, const TubeVector& psi,
                     const Configuration& q) {
  const PathResult path = followPath(model, seed, psi, q);
  KinematicsData data(model);
  data.psi = path.final_psi;
  data.has_solution = true;
  return forwardKinematics(model, data, q);
}

// Independent check of the branch guarantee: driving the robot from the seed along the straight
// motion to the solution ends in the solution's state without a snap.
void expectReachable(const RobotModel& model, const Configuration& seed, const TubeVector& psi,
                     const IkResult& r) {
  EXPECT_TRUE(model.checkLimits(r.q).ok) << model.checkLimits(r.q).message;
  const PathResult path = followPath(model, seed, psi, r.q);
  ASSERT_EQ(path.status, PathStatus::Completed);
  EXPECT_TRUE(path.snaps.empty());
  EXPECT_LT((path.final_psi - r.psi).cwiseAbs().maxCoeff(), 1e-6);
  KinematicsData data(model);
  data.psi = r.psi;
  data.has_solution = true;
  const FkResult fk = forwardKinematics(model, data, r.q);
  EXPECT_TRUE(fk.stable);
  EXPECT_LT((fk.tip.translation() - r.tip.translation()).norm(), 1e-9);
}

// Wall-clock budgets make results depend on the machine's load: the tests bound the work by
// restarts instead, so they pass or fail the same way everywhere.
IkOptions deterministic() {
  IkOptions o;
  o.time_budget = 10.0;
  o.max_restarts = 200;
  return o;
}

class IkOnRobot : public ::testing::TestWithParam<int> {
 protected:
  RobotModel model{GetParam() == 0 ? seedPrototypeSpec() : threeTubeSpec()};
};

TEST_P(IkOnRobot, ReachesTipsOfRandomConfigurationsOnTheSeedsBranch) {
  const Configuration seed = home(model);
  const TubeVector seed_psi = turnFromRest(model, seed).final_psi;
  const IkSolver solver(model, deterministic());
  std::mt19937_64 rng(31);
  int converged = 0;
  const int trials = 60;
  for (int k = 0; k < trials; ++k) {
    const Configuration q = randomConfiguration(model, rng);
    IkTarget target;
    target.position = reachedFrom(model, seed, seed_psi, q).tip.translation();
    const IkResult r = solver.solve(target, seed, seed_psi);
    if (r.status != IkStatus::Converged) continue;
    ++converged;
    EXPECT_LE(r.position_error, solver.options().position_tolerance);
    EXPECT_NEAR((r.tip.translation() - target.position).norm(), r.position_error, 1e-15);
    expectReachable(model, seed, seed_psi, r);
  }
  EXPECT_GE(converged, trials - 1);
}

TEST_P(IkOnRobot, PositionAndDirectionTargets) {
  const Configuration seed = home(model);
  const TubeVector seed_psi = turnFromRest(model, seed).final_psi;
  const IkSolver solver(model, deterministic());
  std::mt19937_64 rng(37);
  int converged = 0;
  for (int k = 0; k < 30; ++k) {
    const FkResult goal = reachedFrom(model, seed, seed_psi, randomConfiguration(model, rng));
    IkTarget target;
    target.position = goal.tip.translation();
    target.direction = 3.0 * goal.tip.linear().col(2);  // any length
    const IkResult r = solver.solve(target, seed, seed_psi);
    if (r.status != IkStatus::Converged) continue;
    ++converged;
    const Eigen::Vector3d z = r.tip.linear().col(2);
    const double angle = std::acos(std::clamp(z.dot(goal.tip.linear().col(2)), -1.0, 1.0));
    EXPECT_LE(angle, solver.options().orientation_tolerance + 1e-9);
    EXPECT_NEAR(r.direction_error, angle, 1e-7);
    expectReachable(model, seed, seed_psi, r);
  }
  EXPECT_GE(converged, 27);
}

// The two-tube robot has 4 joints: a position and a direction (5 numbers) are rarely reached
// together. With an angular tolerance the direction counts only beyond it, and the IK brings
// the position home inside the cone; without one it trades position for direction.
TEST(IkAngularTolerance, ALooseDirectionLeavesThePositionToConverge) {
  const RobotModel model(seedPrototypeSpec());
  const Configuration seed = home(model);
  const TubeVector seed_psi = turnFromRest(model, seed).final_psi;
  const IkSolver solver(model, deterministic());
  std::mt19937_64 rng(43);
  int exact = 0, loose = 0;
  const double tau = 30.0 * kPi / 180.0;
  for (int k = 0; k < 20; ++k) {
    const FkResult goal = reachedFrom(model, seed, seed_psi, randomConfiguration(model, rng));
    const Eigen::Vector3d z = goal.tip.linear().col(2);
    IkTarget target;
    target.position = goal.tip.translation();
    // 20 degrees off the goal's own tangent: inside a 30-degree cone.
    target.direction = Eigen::AngleAxisd(20.0 * kPi / 180.0, z.unitOrthogonal()) * z;
    exact += solver.solve(target, seed, seed_psi).status == IkStatus::Converged ? 1 : 0;
    target.angular_tolerance = tau;
    const IkResult r = solver.solve(target, seed, seed_psi);
    if (r.status != IkStatus::Converged) continue;
    ++loose;
    EXPECT_LE(r.position_error, solver.options().position_tolerance);
    EXPECT_LE(r.direction_error, tau + solver.options().orientation_tolerance);
    expectReachable(model, seed, seed_psi, r);
  }
  EXPECT_GE(loose, 18);
  EXPECT_LE(exact, 5);
  IkTarget bad;
  bad.direction = Eigen::Vector3d::UnitZ();
  for (double t : {-0.1, kPi, std::numeric_limits<double>::quiet_NaN()}) {
    bad.angular_tolerance = t;
    const IkResult r = solver.solve(bad, seed, seed_psi);
    EXPECT_EQ(r.status, IkStatus::InvalidInput);
    EXPECT_NE(r.message.find("angular_tolerance"), std::string::npos) << r.message;
  }
}

// A user's direction tolerance theta: the solver's threshold plus the target's dead band add up
// to theta exactly, the threshold never above theta, and every dead band one the solver accepts.
TEST(IkAngularTolerance, ADirectionToleranceSplitsIntoThresholdAndDeadBand) {
  const double threshold = IkOptions{}.orientation_tolerance;
  for (double theta : {1e-7, 0.5 * threshold, threshold, 2.0 * threshold, 0.3, 1.0, kPi}) {
    IkOptions o;
    const double band = applyDirectionTolerance(o, theta, "tolerance");
    EXPECT_EQ(o.orientation_tolerance, std::min(theta, threshold)) << theta;
    EXPECT_GE(band, 0.0) << theta;
    EXPECT_LT(band, kPi) << theta;  // IkTarget::angular_tolerance's range
    EXPECT_NEAR(band + o.orientation_tolerance, theta, 1e-15) << theta;
  }
  // A tighter threshold given beforehand is kept.
  IkOptions tight;
  tight.orientation_tolerance = 1e-6;
  EXPECT_DOUBLE_EQ(applyDirectionTolerance(tight, 0.2, "x"), 0.2 - 1e-6);
  EXPECT_EQ(tight.orientation_tolerance, 1e-6);
  for (double bad : {0.0, -0.1, kPi + 1e-9, std::numeric_limits<double>::quiet_NaN(),
                     std::numeric_limits<double>::infinity()}) {
    IkOptions o;
    try {
      applyDirectionTolerance(o, bad, "--my-option");
      ADD_FAILURE() << "accepted " << bad;
    } catch (const Error& e) {
      EXPECT_NE(std::string(e.what()).find("--my-option"), std::string::npos) << e.what();
    }
    EXPECT_EQ(o.orientation_tolerance, IkOptions{}.orientation_tolerance) << "changed on refusal";
  }
}

TEST_P(IkOnRobot, FullPoseTargets) {
  const Configuration seed = home(model);
  const TubeVector seed_psi = turnFromRest(model, seed).final_psi;
  const IkSolver solver(model, deterministic());
  std::mt19937_64 rng(41);
  int converged = 0;
  for (int k = 0; k < 20; ++k) {
    const FkResult goal = reachedFrom(model, seed, seed_psi, randomConfiguration(model, rng));
    IkTarget target;
    target.position = goal.tip.translation();
    target.rotation = goal.tip.linear();
    const IkResult r = solver.solve(target, seed, seed_psi);
    if (r.status != IkStatus::Converged) continue;
    ++converged;
    const Eigen::AngleAxisd err(goal.tip.linear() * r.tip.linear().transpose());
    EXPECT_LE(std::abs(err.angle()), solver.options().orientation_tolerance + 1e-9);
    expectReachable(model, seed, seed_psi, r);
  }
  EXPECT_GE(converged, 18);
}

TEST_P(IkOnRobot, FiniteDifferenceJacobianConvergesToo) {
  const Configuration seed = home(model);
  const TubeVector seed_psi = turnFromRest(model, seed).final_psi;
  IkOptions fd = deterministic();
  fd.jacobian = JacobianMethod::FiniteDifference;
  const IkSolver solver(model, fd);
  std::mt19937_64 rng(43);
  for (int k = 0; k < 10; ++k) {
    IkTarget target;
    target.position =
        reachedFrom(model, seed, seed_psi, randomConfiguration(model, rng)).tip.translation();
    const IkResult r = solver.solve(target, seed, seed_psi);
    EXPECT_EQ(r.status, IkStatus::Converged);
    EXPECT_LE(r.position_error, fd.position_tolerance);
  }
}

TEST_P(IkOnRobot, UnreachableTargetGivesTheClosestReachableTip) {
  const Configuration seed = home(model);
  IkOptions options = deterministic();
  options.max_restarts = 20;
  const IkSolver solver(model, options);
  IkTarget target;
  target.position = Eigen::Vector3d(0.0, 0.0, 1.0);  // 1 m ahead: longer than the robot
  const IkResult r = solver.solve(target, seed);
  EXPECT_EQ(r.status, IkStatus::NotConverged);
  EXPECT_FALSE(r.message.empty());
  EXPECT_TRUE(model.checkLimits(r.q).ok);
  // The closest tip is the straight, fully extended robot, on the axis.
  const int n = model.tubeCount();
  const double reach = r.q.translation[n - 1] + model.tube(n - 1).length;
  EXPECT_NEAR(r.position_error, (r.tip.translation() - target.position).norm(), 1e-12);
  EXPECT_GE(r.position_error, 1.0 - reach - 1e-9);
  const double max_reach = model.tube(n - 1).length;
  EXPECT_LT(r.position_error, 1.0 - 0.9 * max_reach);
  // A target whose distance overflows the plain norm (1e308 m): its distance still, not inf.
  IkTarget far;
  far.position = Eigen::Vector3d(1e308, 1e308, 0.0);
  IkOptions once;
  once.max_restarts = 0;
  once.time_budget = std::numeric_limits<double>::infinity();
  const IkResult f = solveIk(model, far, model.midConfiguration(), std::nullopt, once);
  EXPECT_EQ(f.status, IkStatus::NotConverged) << f.message;
  EXPECT_TRUE(std::isfinite(f.position_error)) << f.position_error;
  EXPECT_NEAR(f.position_error, std::sqrt(2.0) * 1e308, 1e-9 * 1e308);
}

INSTANTIATE_TEST_SUITE_P(ShippedRobots, IkOnRobot, ::testing::Values(0, 1));

TEST(Ik, BadInputGivesInvalidInputNeverAnException) {
  const RobotModel model(threeTubeSpec());
  const Configuration seed = home(model);
  IkTarget nan_target;
  nan_target.position = Eigen::Vector3d(std::nan(""), 0, 0);
  EXPECT_EQ(solveIk(model, nan_target, seed).status, IkStatus::InvalidInput);
  IkTarget zero_dir;
  zero_dir.position = Eigen::Vector3d(0, 0, 0.1);
  zero_dir.direction = Eigen::Vector3d::Zero();
  const IkResult z = solveIk(model, zero_dir, seed);
  EXPECT_EQ(z.status, IkStatus::InvalidInput);
  EXPECT_NE(z.message.find("direction"), std::string::npos);
  IkTarget bad_rot;
  bad_rot.position = Eigen::Vector3d(0, 0, 0.1);
  bad_rot.rotation = 2.0 * Eigen::Matrix3d::Identity();
  EXPECT_EQ(solveIk(model, bad_rot, seed).status, IkStatus::InvalidInput);
  IkTarget fine;
  fine.position = Eigen::Vector3d(0, 0, 0.1);
  Configuration outside = seed;
  outside.translation[0] = 0.01;
  const IkResult o = solveIk(model, fine, outside);
  EXPECT_EQ(o.status, IkStatus::InvalidInput);
  EXPECT_NE(o.message.find("seed"), std::string::npos);
  Configuration nan_seed = seed;
  nan_seed.rotation[2] = std::nan("");
  EXPECT_EQ(solveIk(model, fine, nan_seed).status, IkStatus::InvalidInput);
  EXPECT_EQ(solveIk(model, fine, Configuration{}).status, IkStatus::InvalidInput);
  IkOptions bad;
  bad.position_tolerance = -1.0;
  EXPECT_EQ(solveIk(model, fine, seed, std::nullopt, bad).status, IkStatus::InvalidInput);
}

// The start table's time bound only cuts the table short: the configurations it keeps are the
// first of those the unbounded table draws from the same seed, and a bound no configuration fits
// in leaves at most the first. Bad bounds are refused by name.
TEST(Ik, TheStartTablesTimeBoundTruncatesTheSameTable) {
  const RobotModel model(threeTubeSpec());
  IkOptions o;
  o.seed = 7;
  const IkSolver full(model, o, 64);
  const IkSolver hurried(model, o, 64, 1e-12);
  ASSERT_GT(full.table().configurations.size(), 1u);
  ASSERT_LE(hurried.table().configurations.size(), 1u);
  ASSERT_EQ(hurried.table().tips.size(), hurried.table().configurations.size());
  for (std::size_t k = 0; k < hurried.table().configurations.size(); ++k) {
    EXPECT_EQ(hurried.table().configurations[k].translation,
              full.table().configurations[k].translation);
    EXPECT_EQ(hurried.table().configurations[k].rotation, full.table().configurations[k].rotation);
    EXPECT_EQ(hurried.table().tips[k], full.table().tips[k]);
  }
  const IkSolver timed(model, o, 64, 3600.0);
  EXPECT_EQ(timed.table().configurations.size(), full.table().configurations.size());
  for (double bad : {0.0, -1.0, std::nan("")}) {
    try {
      const IkSolver refused(model, o, 64, bad);
      ADD_FAILURE() << "table_time " << bad << " accepted";
    } catch (const Error& e) {
      EXPECT_NE(std::string(e.what()).find("table_time"), std::string::npos) << e.what();
    }
  }
}

TEST(Ik, ProjectionAlwaysLandsInsideTheLimitsAndKeepsValidConfigurations) {
  const RobotModel model(threeTubeSpec());
  std::mt19937_64 rng(47);
  std::uniform_real_distribution<double> any(-0.5, 0.3);
  for (int k = 0; k < 1000; ++k) {
    Configuration q;
    q.translation.resize(3);
    q.rotation = TubeVector::Zero(3);
    for (int i = 0; i < 3; ++i) q.translation[i] = any(rng);
    const Configuration p = projectToLimits(model, q);
    EXPECT_TRUE(model.checkLimits(p).ok) << model.checkLimits(p).message;
    const Configuration valid = randomConfiguration(model, rng);
    EXPECT_TRUE(near(projectToLimits(model, valid).translation, valid.translation, 0.0));
  }
}

}  // namespace
}  // namespace cannula::test

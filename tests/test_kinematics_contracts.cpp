// Contract checks of the kinematics entry points: kinematics data of another robot, invalid
// solver and path-following options, and malformed vectors are refused with a cannula::Error
// whose message names the input, instead of being read out of bounds, looping or returning a
// result that looks like a solution. Each case also checks that the valid call next to it
// works, so a check that refused everything would fail.
#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <random>
#include <string>

#include "cannula/error.hpp"
#include "cannula/kinematics/sampling.hpp"
#include "cannula/kinematics/shape.hpp"
#include "test_helpers.hpp"

namespace cannula::test {
namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

/// Runs f, which must throw cannula::Error with `needle` in its message.
template <class F>
::testing::AssertionResult refuses(F&& f, const std::string& needle) {
  try {
    f();
  } catch (const Error& e) {
    if (std::string(e.what()).find(needle) != std::string::npos)
      return ::testing::AssertionSuccess();
    return ::testing::AssertionFailure() << "message without '" << needle << "': " << e.what();
  }
  return ::testing::AssertionFailure()
         << "no cannula::Error (expected one naming '" << needle << "')";
}

RobotSpec cosseratSpec() {
  RobotSpec s = threeTubeSpec();
  s.torsion = TorsionModel::Cosserat;
  return s;
}

TEST(KinematicsContracts, MessagesWriteSmallNumbersWithTheirDigits) {
  // std::to_string's six fixed decimals wrote these as "0.000000" and "-0.000000".
  EXPECT_EQ(numberText(1e-7), "1e-07");
  EXPECT_EQ(numberText(-2.5e-9), "-2.5e-09");
  EXPECT_EQ(numberText(93.5), "93.5");
  EXPECT_EQ(numberText(-1.0), "-1");
  EXPECT_EQ(numberText(kNaN), "nan");
  const RobotModel model(threeTubeSpec());
  std::mt19937_64 rng(1);
  EXPECT_TRUE(refuses([&] { randomConfiguration(model, rng, -1e-7); },
                      "rotation_half_range: expected a non-negative angle, got -1e-07"));
  EXPECT_NO_THROW(randomConfiguration(model, rng, 1e-7));
}

TEST(KinematicsContracts, DataOfAnotherRobotIsRefusedByEveryEntryPoint) {
  const RobotModel seed(threeTubeSpec());
  const RobotModel cosserat(cosseratSpec());
  const RobotModel two(seedPrototypeSpec());
  const Configuration q = seed.midConfiguration();
  KinematicsData seed_data(seed);
  KinematicsData two_data(two);
  // Data of the seed model given to the Cosserat model of the same tubes (its workspace is
  // missing), and data of a two-tube robot given to a three-tube one.
  EXPECT_TRUE(refuses([&] { forwardKinematics(cosserat, seed_data, q); }, "data: expected"));
  EXPECT_TRUE(refuses([&] { forwardKinematics(seed, two_data, q); }, "data: expected"));
  EXPECT_TRUE(refuses([&] { solveAt(cosserat, seed_data, q, q.rotation); }, "data: expected"));
  EXPECT_TRUE(refuses([&] { stabilityMargin(seed, two_data, q.rotation); }, "data: expected"));
  KinematicsData cosserat_data(cosserat);
  EXPECT_TRUE(refuses([&] { forwardKinematics(seed, cosserat_data, q); }, "seed torsion model"));

  // The same calls on their own data work, and then the Jacobians refuse the other data.
  ASSERT_EQ(forwardKinematics(seed, seed_data, q).status, FkStatus::Ok);
  ASSERT_EQ(forwardKinematics(two, two_data, two.midConfiguration()).status, FkStatus::Ok);
  Jacobian J;
  EXPECT_TRUE(tipJacobian(seed, seed_data, Frame::Base, J));
  EXPECT_TRUE(refuses([&] { tipJacobian(seed, two_data, Frame::Base, J); }, "data: expected"));
  EquilibriumJacobian dpsi;
  EXPECT_TRUE(refuses([&] { equilibriumJacobian(seed, two_data, dpsi); }, "data: expected"));
}

TEST(KinematicsContracts, TheEquilibriumJacobiansNeedASolvedStateAndSizedRates) {
  const RobotModel robot(threeTubeSpec());
  const Configuration q = robot.midConfiguration();
  KinematicsData fresh(robot);
  EquilibriumJacobian dpsi;
  EXPECT_TRUE(refuses([&] { equilibriumJacobian(robot, fresh, dpsi); }, "solveAt"));
  TubeVector tangent;
  const JointVector dq = JointVector::Ones(6);
  EXPECT_TRUE(refuses([&] { equilibriumTangent(robot, fresh, dq, tangent); }, "solveAt"));

  KinematicsData data(robot);
  ASSERT_EQ(forwardKinematics(robot, data, q).status, FkStatus::Ok);
  ASSERT_TRUE(equilibriumJacobian(robot, data, dpsi));
  ASSERT_TRUE(equilibriumTangent(robot, data, dq, tangent));
  // The tangent is the Jacobian times the rates (one linear solve against n).
  EXPECT_LT((tangent - dpsi * dq).cwiseAbs().maxCoeff(), 1e-9 * (1.0 + tangent.norm()));
  EXPECT_TRUE(refuses([&] { equilibriumTangent(robot, data, JointVector::Ones(2), tangent); },
                      "dq: expected 6"));
  JointVector bad = dq;
  bad[3] = kNaN;
  EXPECT_TRUE(refuses([&] { equilibriumTangent(robot, data, bad, tangent); }, "NaN"));
}

TEST(KinematicsContracts, SolveAtAndComputeShapeRefuseMalformedInput) {
  const RobotModel robot(threeTubeSpec());
  const Configuration q = robot.midConfiguration();
  KinematicsData data(robot);
  EXPECT_TRUE(refuses([&] { solveAt(robot, data, q, TubeVector::Zero(1)); }, "psi0: expected 3"));
  Configuration nan = q;
  nan.translation[0] = kNaN;
  EXPECT_TRUE(refuses([&] { solveAt(robot, data, nan, q.rotation); }, "q: expected finite"));
  const SolveResult ok = solveAt(robot, data, q, q.rotation);
  ASSERT_EQ(ok.status, SolveStatus::Converged);
  EXPECT_TRUE(refuses([&] { computeShape(robot, data, TubeVector::Zero(1)); }, "psi: expected"));
  EXPECT_TRUE(computeShape(robot, data, ok.psi).matrix().allFinite());

  // Outside the joint limits solveAt solves the tubes' positions as given (a finite-difference
  // probe at a limit steps across it) and stays within its arrays, while forwardKinematics
  // reports the limits.
  Configuration outside = q;
  outside.translation[0] = -2.0;
  outside.translation[2] = 1.0;
  ASSERT_FALSE(robot.checkLimits(outside).ok);
  const SolveResult far = solveAt(robot, data, outside, outside.rotation);
  EXPECT_EQ(far.psi.size(), 3);
  EXPECT_NO_THROW(computeShape(robot, data, far.psi));
  EXPECT_EQ(forwardKinematics(robot, data, outside).status, FkStatus::OutsideJointLimits);
}

TEST(KinematicsContracts, ArcTransformsRefuseANegativeOrNonFiniteArc) {
  const Eigen::Vector2d u(12.0, -3.0);
  EXPECT_TRUE(refuses([&] { arcTransform(u, -1e-7); },
                      "arc length: expected a finite length >= 0 (m), got -1e-07"));
  EXPECT_TRUE(refuses([&] { arcTransform(u, kNaN); }, "arc length"));
  EXPECT_TRUE(refuses([&] { arcTransformDerivatives(u, -0.01); }, "arc length"));
  EXPECT_TRUE(refuses([&] { arcTransform({kNaN, 0.0}, 0.01); }, "arc curvature"));
  EXPECT_TRUE(refuses(
      [&] {
        arcTransformDerivatives({std::numeric_limits<double>::infinity(), 0.0}, 0.01);
      },
      "arc curvature"));
  EXPECT_TRUE(arcTransform(u, 0.0).isApprox(Eigen::Isometry3d::Identity()));
  EXPECT_TRUE(arcTransformDerivatives(u, 0.02).transform.isApprox(arcTransform(u, 0.02)));
}

TEST(KinematicsContracts, InvalidSolverOptionsAreRefusedNamingTheField) {
  const RobotModel robot(threeTubeSpec());
  const Configuration q = robot.midConfiguration();
  KinematicsData data(robot);
  SolverOptions o;
  o.tolerance = kNaN;
  EXPECT_TRUE(refuses([&] { forwardKinematics(robot, data, q, o); }, "solver.tolerance"));
  o = {};
  o.max_iterations = -5;
  EXPECT_TRUE(refuses([&] { forwardKinematics(robot, data, q, o); }, "solver.max_iterations"));
  o = {};
  o.max_step = 0.0;
  EXPECT_TRUE(refuses([&] { forwardKinematics(robot, data, q, o); }, "solver.max_step"));
  EXPECT_EQ(forwardKinematics(robot, data, q, SolverOptions{}).status, FkStatus::Ok);
}

// Before the check, a NaN or negative corrector distance made every step a "snap" and the
// continuation crawled along t for ever; a motion without snaps must end Completed.
TEST(KinematicsContracts, InvalidPathFollowOptionsAreRefusedNotFollowed) {
  const RobotModel robot(threeTubeSpec());
  const Configuration q0 = robot.midConfiguration();
  Configuration q1 = q0;
  q1.rotation += TubeVector((TubeVector(3) << 0.5, -0.3, 1.0).finished());
  const TubeVector psi0 = q0.rotation;
  PathFollowOptions o;
  EXPECT_EQ(followPath(robot, q0, psi0, q1, o).status, PathStatus::Completed);
  o.max_corrector_distance = kNaN;
  EXPECT_TRUE(refuses([&] { followPath(robot, q0, psi0, q1, o); }, "max_corrector_distance"));
  o.max_corrector_distance = -1.0;
  EXPECT_TRUE(refuses([&] { followPath(robot, q0, psi0, q1, o); }, "max_corrector_distance"));
  o = {};
  o.solver.max_iterations = -1;
  EXPECT_TRUE(refuses([&] { followPath(robot, q0, psi0, q1, o); }, "solver.max_iterations"));
  o = {};
  o.min_step = 1.5;
  EXPECT_TRUE(refuses([&] { turnFromRest(robot, q1, o); }, "min_step"));
}

TEST(KinematicsContracts, ProjectToLimitsRefusesWhatItCannotProject) {
  const RobotModel robot(threeTubeSpec());
  Configuration q = robot.midConfiguration();
  q.translation[1] += 1.0;  // far outside: projected back inside
  EXPECT_TRUE(robot.checkLimits(projectToLimits(robot, q)).ok);
  q.translation[1] = kNaN;
  EXPECT_TRUE(refuses([&] { projectToLimits(robot, q); }, "q: expected finite"));
  Configuration small;
  small.translation = TubeVector::Zero(1);
  small.rotation = TubeVector::Zero(1);
  EXPECT_TRUE(refuses([&] { projectToLimits(robot, small); }, "q: expected 3"));
}

// The tip's arc length summed over the links can fall a few ulp short of the tubes' own: the
// tip itself must be a valid query, and the Jacobian there the tip Jacobian's linear rows but
// for the insertion of the innermost tube (the point at fixed s does not move with it).
TEST(KinematicsContracts, TheBackboneJacobianAcceptsTheTipsOwnArcLength) {
  RobotSpec spec = threeTubeSpec();
  const RobotModel robot(spec);
  const Configuration q =
      robot.configurationFromExtensions((TubeVector(3) << 0.045, 0.075, 0.105).finished());
  KinematicsData data(robot);
  ASSERT_EQ(forwardKinematics(robot, data, q).status, FkStatus::Ok);
  Jacobian tip, at_s;
  ASSERT_TRUE(tipJacobian(robot, data, Frame::Base, tip));
  ASSERT_TRUE(backboneJacobian(robot, data, 0.105, Frame::Base, at_s));
  for (int c = 0; c < 6; ++c) {
    if (c == 4) continue;  // the innermost tube's translation
    EXPECT_LT((tip.col(c).head<3>() - at_s.col(c).head<3>()).norm(), 1e-9) << "column " << c;
  }
  EXPECT_TRUE(refuses([&] { backboneJacobian(robot, data, 0.1051, Frame::Base, at_s); },
                      "s: expected an arc length"));
}

/// The three-tube robot at its mid configuration, solved.
class AtMid : public ::testing::Test {
 protected:
  void SetUp() override {
    fk = forwardKinematics(robot, data, q);
    ASSERT_EQ(fk.status, FkStatus::Ok);
  }
  const RobotModel robot{threeTubeSpec()};
  const Configuration q = robot.midConfiguration();
  KinematicsData data{robot};
  FkResult fk;
};

TEST_F(AtMid, FiniteDifferenceStepsMustBePositive) {
  FiniteDifferenceOptions o;
  EXPECT_TRUE(tipJacobianFiniteDifference(robot, q, fk.psi, Frame::Base, o).allFinite());
  o.translation_step = 0.0;
  EXPECT_TRUE(refuses([&] { tipJacobianFiniteDifference(robot, q, fk.psi, Frame::Base, o); },
                      "translation_step"));
  o = {};
  o.rotation_step = kNaN;
  EXPECT_TRUE(refuses([&] { tipJacobianFiniteDifference(robot, q, fk.psi, Frame::Base, o); },
                      "rotation_step"));
}

TEST_F(AtMid, IkGivesInvalidInputForAMarginItCanNeverMeet) {
  IkTarget target;
  target.position = fk.tip.translation();
  IkOptions o;
  o.time_budget = 1.0;
  EXPECT_EQ(solveIk(robot, target, q, std::nullopt, o).status, IkStatus::Converged);
  for (const double margin : {kNaN, 2.0, -0.5}) {
    o.min_margin = margin;
    const IkResult r = solveIk(robot, target, q, std::nullopt, o);
    EXPECT_EQ(r.status, IkStatus::InvalidInput) << margin;
    EXPECT_NE(r.message.find("min_margin"), std::string::npos) << r.message;
  }
}

}  // namespace
}  // namespace cannula::test

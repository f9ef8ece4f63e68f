// The stiff and extreme cases of the kinematics core: each gives a finite, continuous answer or
// a clear error; none hangs, none returns a saddle.
#include "test_helpers.hpp"

namespace cannula::test {
namespace {

RobotSpec scaledTorsion(RobotSpec s, double factor) {
  for (TubeSpec& t : s.tubes) t.shear_modulus *= factor;
  return s;
}

// Along a fine path the tip moves continuously, except across a reported snap.
void expectContinuousPath(const RobotModel& model, const Configuration& q0,
                          const Configuration& q1) {
  PathFollowOptions options;
  options.samples = 400;
  const PathResult path = followPath(model, q0, std::nullopt, q1, options);
  ASSERT_EQ(path.status, PathStatus::Completed) << path.message;
  KinematicsData data(model);
  Eigen::Vector3d previous = Eigen::Vector3d::Zero();
  std::size_t snap = 0;
  for (std::size_t k = 0; k < path.samples.size(); ++k) {
    const PathSample& s = path.samples[k];
    EXPECT_GT(s.stability_margin, 0.0);
    EXPECT_TRUE(s.psi.allFinite());
    data.psi = s.psi;
    data.has_solution = true;
    const FkResult fk = forwardKinematics(model, data, s.q);
    ASSERT_EQ(fk.status, FkStatus::Ok);
    EXPECT_LT((fk.psi - s.psi).cwiseAbs().maxCoeff(), 1e-8);  // the followed state is a fixed point
    const Eigen::Vector3d tip = fk.tip.translation();
    EXPECT_TRUE(tip.allFinite());
    bool snapped = false;
    while (snap < path.snaps.size() && path.snaps[snap].t < s.t) {
      snapped = true;
      ++snap;
    }
    if (k > 0 && !snapped) {
      EXPECT_LT((tip - previous).norm(), 0.02) << "t = " << s.t;
    }
    previous = tip;
  }
}

Configuration threeTubeOut() {
  Configuration q;
  q.translation.resize(3);
  q.translation << -100e-3, -160e-3, -220e-3;
  q.rotation = TubeVector::Zero(3);
  return q;
}

TEST(Extreme, TransmissionsAMillionTimesStifferAndSofter) {
  for (double factor : {1e6, 1e-6}) {
    const RobotModel model(scaledTorsion(threeTubeSpec(), factor));
    std::mt19937_64 rng(21);
    KinematicsData data(model);
    for (int trial = 0; trial < 200; ++trial) {
      const Configuration q = randomConfiguration(model, rng, 5.0);
      data.reset();
      const FkResult fk = forwardKinematics(model, data, q);
      ASSERT_EQ(fk.status, FkStatus::Ok) << "factor " << factor;
      EXPECT_TRUE(fk.stable);
      EXPECT_TRUE(fk.tip.matrix().allFinite());
      if (factor > 1) {
        EXPECT_LT((fk.psi - q.rotation).cwiseAbs().maxCoeff(), 1e-4);
      }
    }
    Configuration end = threeTubeOut();
    end.rotation << 0.5, -3.0, 2.0;
    expectContinuousPath(model, threeTubeOut(), end);
  }
}

TEST(Extreme, SoftTransmissionsAlignTheCurvedTubes) {
  // With almost no torsional stiffness the interaction wins: the overlapping curved tubes turn
  // into the same plane whatever the actuators do (relative angle close to 0).
  const RobotModel model(scaledTorsion(seedPrototypeSpec(), 1e-6));
  Configuration q = fullOverlap();
  q.rotation << 0.0, -2.0;
  const PathResult path = turnFromRest(model, q);
  ASSERT_EQ(path.status, PathStatus::Completed);
  EXPECT_LT(std::abs(path.final_psi[0] - path.final_psi[1]), 1e-4);
}

TEST(Extreme, CurvaturesFromZeroToOneOverTwoDiameters) {
  for (double fraction : {0.0, 1e-12, 0.1, 0.5, 1.0}) {
    RobotSpec s = threeTubeSpec();
    for (TubeSpec& t : s.tubes) t.sections[1].curvature = fraction / (2.0 * t.outer_diameter);
    const RobotModel model(s);
    std::mt19937_64 rng(13);
    KinematicsData data(model);
    for (int trial = 0; trial < 100; ++trial) {
      const Configuration q = randomConfiguration(model, rng);
      data.reset();
      const FkResult fk = forwardKinematics(model, data, q);
      ASSERT_EQ(fk.status, FkStatus::Ok) << fraction;
      EXPECT_GT(fk.stability_margin, 0.0);
      EXPECT_TRUE(fk.tip.matrix().allFinite());
      // The tip is never further from the base than the robot is long.
      EXPECT_LE(fk.tip.translation().norm(), q.translation[2] + model.tube(2).length + 1e-12);
    }
    if (fraction <= 0.1) {
      Configuration end = threeTubeOut();
      end.rotation << 1.0, -2.0, 3.0;
      expectContinuousPath(model, threeTubeOut(), end);
    }
  }
}

TEST(Extreme, RotationsOfPlusMinusAThousandRadians) {
  const RobotModel model(seedPrototypeSpec());
  for (double a : {1000.0, -1000.0}) {
    Configuration q = partialOverlap();
    q.rotation << a, 0.3 * a;
    // Cold: the solver finds a stable minimum near alpha.
    KinematicsData data(model);
    const FkResult fk = forwardKinematics(model, data, q);
    ASSERT_EQ(fk.status, FkStatus::Ok);
    EXPECT_TRUE(fk.stable);
    EXPECT_LT((fk.psi - q.rotation).cwiseAbs().maxCoeff(), 3.0);
    // Followed from rest: many snaps, each a fold, finite and stable at the end.
    const PathResult path = turnFromRest(model, q);
    ASSERT_EQ(path.status, PathStatus::Completed);
    EXPECT_GT(path.snaps.size(), 10u);
    for (const SnapEvent& s : path.snaps) EXPECT_LT(s.margin_before, 1e-3);
    EXPECT_TRUE(path.final_psi.allFinite());
    EXPECT_LT((path.final_psi - q.rotation).cwiseAbs().maxCoeff(), 3.0);
  }
}

TEST(Extreme, RotationsBeyondTheLargestAreRefusedWithoutLimits) {
  // The seed prototype has no rotation limits: up to kMaxRotation a state is followed from
  // rest (its work grows with the angle); beyond it the limit check refuses, naming the tube
  // and the bound, and so does everything that follows a state from rest.
  const RobotModel model(seedPrototypeSpec());
  ASSERT_TRUE(std::isinf(model.tube(1).spec.rotation_max));
  Configuration q = partialOverlap();
  q.rotation << 0.0, kMaxRotation;
  EXPECT_TRUE(model.checkLimits(q).ok) << model.checkLimits(q).message;
  for (double a : {std::nextafter(kMaxRotation, 1e300), -2 * kMaxRotation, 1e300}) {
    q.rotation << 0.0, a;
    const LimitCheck c = model.checkLimits(q);
    EXPECT_FALSE(c.ok) << a;
    EXPECT_NE(c.message.find("tube 1 ('wire') rotation"), std::string::npos) << c.message;
    EXPECT_NE(c.message.find("beyond the largest rotation the model follows from rest, 100000 rad"),
              std::string::npos)
        << c.message;
    const PathResult path = turnFromRest(model, q);
    EXPECT_EQ(path.status, PathStatus::OutsideJointLimits) << a;
    // Projected into the limits, the rotation stops at the bound (what the IK's restarts do).
    const Configuration p = projectToLimits(model, q);
    EXPECT_EQ(p.rotation[1], a > 0 ? kMaxRotation : -kMaxRotation);
    EXPECT_TRUE(model.checkLimits(p).ok) << model.checkLimits(p).message;
  }
  // A tube's own limits beyond the bound are refused when the model is built; within it, a
  // rotation beyond the tube's limits is told of those limits.
  RobotSpec wide = seedPrototypeSpec();
  wide.tubes[1].rotation_min = -2 * kMaxRotation;
  wide.tubes[1].rotation_max = 2 * kMaxRotation;
  try {
    const RobotModel refused(wide);
    ADD_FAILURE() << "limits beyond kMaxRotation were accepted";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("rotation limits: expected limits within the largest "
                                         "rotation the model follows from rest"),
              std::string::npos)
        << e.what();
  }
  RobotSpec tight = seedPrototypeSpec();
  tight.tubes[1].rotation_min = -10.0;
  tight.tubes[1].rotation_max = 10.0;
  q.rotation << 0.0, 2 * kMaxRotation;
  const LimitCheck own = RobotModel(tight).checkLimits(q);
  EXPECT_NE(own.message.find("outside its limits [-10, 10] rad"), std::string::npos) << own.message;
  // Just past a limit, the value and the limit it broke print apart; the other limit as ever.
  q.rotation << 0.0, std::nextafter(10.0, 11.0);
  const LimitCheck just = RobotModel(tight).checkLimits(q);
  ASSERT_FALSE(just.ok);
  EXPECT_NE(just.message.find("rotation 10.000000000000002 rad: outside its limits [-10, 10] rad"),
            std::string::npos)
      << just.message;
  q.rotation << 0.0, 0.0;
  const RobotModel seed(seedPrototypeSpec());
  q.translation[1] = -seed.tube(1).length * (1.0 + 1e-8);  // 3 nm beyond, past the 1e-9 m slack
  const LimitCheck behind = seed.checkLimits(q);
  ASSERT_FALSE(behind.ok);
  const std::size_t at = behind.message.find("translation ");
  const std::size_t bound = behind.message.find("(expected >= ");
  ASSERT_NE(at, std::string::npos) << behind.message;
  ASSERT_NE(bound, std::string::npos) << behind.message;
  EXPECT_NE(behind.message.substr(at + 12, behind.message.find(' ', at + 12) - at - 12),
            behind.message.substr(bound + 13, behind.message.find(' ', bound + 13) - bound - 13))
      << behind.message;
}

TEST(Extreme, ZeroLengthLinksAndRetractionAlongAPath) {
  // From fully retracted to fully extended: transitions cross and coincide along the way.
  const RobotModel model(threeTubeSpec());
  Configuration start;
  start.translation.resize(3);
  for (int i = 0; i < 3; ++i) start.translation[i] = -model.tube(i).length;
  start.rotation.resize(3);
  start.rotation << 0.0, 1.0, -1.0;
  Configuration end;
  end.translation = TubeVector::Zero(3);
  end.translation << 0.0, -model.tube(1).length + model.tube(0).length,
      -model.tube(2).length + model.tube(0).length;
  end.rotation = start.rotation;
  ASSERT_TRUE(model.checkLimits(start).ok);
  ASSERT_TRUE(model.checkLimits(end).ok) << model.checkLimits(end).message;
  expectContinuousPath(model, start, end);
}

TEST(Extreme, NanInputsAreRefusedNamingTheInput) {
  const RobotModel model(seedPrototypeSpec());
  Configuration q = fullOverlap();
  q.translation[0] = std::numeric_limits<double>::quiet_NaN();
  KinematicsData data(model);
  try {
    forwardKinematics(model, data, q);
    FAIL();
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("translation[0]"), std::string::npos);
  }
  EXPECT_THROW(followPath(model, q, std::nullopt, fullOverlap()), Error);
  EXPECT_THROW(followPath(model, fullOverlap(), std::nullopt, q), Error);
  Configuration inf = fullOverlap();
  inf.rotation[1] = std::numeric_limits<double>::infinity();
  EXPECT_THROW(turnFromRest(model, inf), Error);
  EXPECT_THROW(twoTubeBifurcation(model, inf), Error);
  TubeVector bad_psi(2);
  bad_psi << 0.0, std::nan("");
  EXPECT_THROW(followPath(model, fullOverlap(), bad_psi, fullOverlap()), Error);
}

}  // namespace
}  // namespace cannula::test

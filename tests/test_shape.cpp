#include "test_helpers.hpp"

namespace cannula::test {
namespace {

RobotSpec singleTube(double curvature) {
  RobotSpec s;
  s.name = "one";
  s.tubes = {makeTube("only", 1.0, 0.5, 50.0, 80.0, curvature)};
  return s;
}

// One tube: its exposed curved part is a circular arc of curvature kappa bending towards
// (cos alpha, sin alpha).
TEST(Shape, OneTubeIsACircularArc) {
  for (double kappa_per_mm : {0.0, 1e-9, 0.004, 0.02, 0.5}) {
    const RobotModel model(singleTube(kappa_per_mm));
    const double kappa = kappa_per_mm * 1e3;
    for (double alpha : {0.0, 0.7, -2.0, 40.0}) {
      Configuration q;
      q.translation.resize(1);
      q.rotation.resize(1);
      q.translation << -50e-3;  // straight part inside, 80 mm of arc outside
      q.rotation << alpha;
      KinematicsData data(model);
      const FkResult fk = forwardKinematics(model, data, q);
      ASSERT_EQ(fk.status, FkStatus::Ok);
      const double l = 80e-3, th = kappa * l;
      const double half = std::sin(0.5 * th);
      const double radial = kappa > 0 ? 2.0 * half * half / kappa : 0.0;
      const double axial = kappa > 0 ? std::sin(th) / kappa : l;
      const Eigen::Vector3d expected(radial * std::cos(alpha), radial * std::sin(alpha), axial);
      EXPECT_TRUE(near(fk.tip.translation(), expected, 1e-15));
      // The tangent is turned by kappa l in the bending plane.
      const Eigen::Vector3d tangent(std::sin(th) * std::cos(alpha), std::sin(th) * std::sin(alpha),
                                    std::cos(th));
      EXPECT_TRUE(near(fk.tip.linear().col(2), tangent, 1e-14));
      // The tool frame's x axis points where the tube's precurvature points.
      const Eigen::Vector3d x(std::cos(th) * std::cos(alpha), std::cos(th) * std::sin(alpha),
                              -std::sin(th));
      EXPECT_TRUE(near(fk.tip.linear().col(0), x, 1e-13));
    }
  }
}

TEST(Shape, ArcTransformIsAOneParameterSubgroupAndOrthonormal) {
  std::mt19937_64 rng(1);
  std::uniform_real_distribution<double> u(-60.0, 60.0), len(0.0, 0.1);
  for (int trial = 0; trial < 200; ++trial) {
    const Eigen::Vector2d v(u(rng), u(rng));
    const double a = len(rng), b = len(rng);
    const Eigen::Isometry3d ab = arcTransform(v, a + b);
    const Eigen::Isometry3d prod = arcTransform(v, a) * arcTransform(v, b);
    EXPECT_TRUE(near(ab.matrix(), prod.matrix(), 1e-14));
    EXPECT_TRUE(near(ab.linear() * ab.linear().transpose(), Eigen::Matrix3d::Identity(), 1e-14));
    EXPECT_NEAR(ab.linear().determinant(), 1.0, 1e-14);
    EXPECT_NEAR(ab.linear()(2, 2) - 1.0, std::cos(v.norm() * (a + b)) - 1.0, 1e-14);
  }
}

// The closed form switches to a series for small angles: both sides of the switch, and tiny and
// zero curvatures, agree with the closed form evaluated in extended precision.
TEST(Shape, ArcTransformIsSmoothThroughZeroCurvature) {
  const double l = 0.05;
  auto reference = [l](double kappa) {
    const long double th = static_cast<long double>(kappa) * l;
    Eigen::Matrix4d m = Eigen::Matrix4d::Identity();
    if (th == 0.0L) {
      m(2, 3) = l;
      return m;
    }
    const long double s = std::sin(th), c = std::cos(th), h = std::sin(th / 2);
    m(0, 0) = static_cast<double>(c);
    m(0, 2) = static_cast<double>(s);
    m(2, 0) = static_cast<double>(-s);
    m(2, 2) = static_cast<double>(c);
    m(0, 3) = static_cast<double>(2.0L * h * h / kappa);
    m(2, 3) = static_cast<double>(s / kappa);
    return m;
  };
  const double switch_kappa = 1e-3 / l;  // theta = 1e-3 is where the series takes over
  for (double kappa : {switch_kappa * (1 - 1e-9), switch_kappa, switch_kappa * (1 + 1e-9),
                       0.1 * switch_kappa, 10 * switch_kappa, 1e-7, 0.0}) {
    const Eigen::Isometry3d a = arcTransform({kappa, 0.0}, l);
    EXPECT_TRUE(near(a.matrix(), reference(kappa), 2e-16)) << kappa;
  }
  const Eigen::Isometry3d tiny = arcTransform({1e-12, 0.0}, l);
  EXPECT_NEAR(tiny.translation().x(), 1e-12 * l * l / 2, 1e-28);
}

// Two tubes with equal k kappa turned half a turn apart cancel exactly: the link is straight.
TEST(Shape, CurvaturesThatCancelGiveAStraightLink) {
  RobotSpec s;
  s.name = "cancel";
  TubeSpec outer = makeTube("outer", 2.0, 1.6, 50.0, 60.0, 0.01);
  TubeSpec inner = makeTube("inner", 1.5, 0.0, 100.0, 60.0, 0.01);
  RobotModel probe(RobotSpec{"p", TorsionModel::Transmission, {outer, inner}, {}});
  inner.sections[1].curvature =
      0.01e3 * probe.tube(0).bending_stiffness / probe.tube(1).bending_stiffness;
  s.tubes = {outer, inner};
  const RobotModel model(s);
  Configuration q;
  q.translation.resize(2);
  q.translation << -50e-3, -100e-3;  // both curved parts exactly overlapping, 60 mm
  q.rotation = TubeVector::Zero(2);
  KinematicsData data(model);
  computeLinks(model, q.translation, data.links);
  TubeVector psi(2);
  psi << 0.0, kPi;
  const Eigen::Isometry3d tip = computeShape(model, data, psi);
  EXPECT_TRUE(near(tip.translation(), Eigen::Vector3d(0, 0, 0.06), 1e-15));
  // The 60 mm overlap (links of zero length may follow where the two distal ends coincide).
  ASSERT_GE(data.links.size(), 1u);
  EXPECT_NEAR(data.links[0].length, 0.06, 1e-15);
  EXPECT_LT(data.link_curvature[0].norm(), 1e-12);
  EXPECT_TRUE(tip.matrix().allFinite());
}

TEST(Shape, BackboneSamplesAreDenseContinuousAndEndAtTheTip) {
  const RobotModel model(threeTubeSpec());
  std::mt19937_64 rng(4);
  KinematicsData data(model);
  for (int trial = 0; trial < 50; ++trial) {
    const Configuration q = randomConfiguration(model, rng);
    const FkResult fk = forwardKinematics(model, data, q);
    ASSERT_EQ(fk.status, FkStatus::Ok);
    const double spacing = 2e-3;
    const std::vector<BackbonePoint> pts = sampleBackbone(model, data, spacing);
    ASSERT_FALSE(pts.empty());
    EXPECT_TRUE(near(pts.front().frame.matrix(), Eigen::Matrix4d::Identity(), 0.0));
    EXPECT_TRUE(near(pts.back().frame.translation(), fk.tip.translation(), 1e-15));
    EXPECT_NEAR(pts.back().frame.linear().col(2).dot(fk.tip.linear().col(2)), 1.0, 1e-14);
    for (std::size_t k = 1; k < pts.size(); ++k) {
      const double ds = pts[k].s - pts[k - 1].s;
      EXPECT_GT(ds, 0.0);
      EXPECT_LE(ds, spacing + 1e-15);
      const double chord = (pts[k].frame.translation() - pts[k - 1].frame.translation()).norm();
      EXPECT_LE(chord, ds + 1e-15);       // a chord is never longer than its arc
      EXPECT_GE(chord, ds * (1 - 1e-3));  // and barely shorter at this curvature
    }
  }
  EXPECT_THROW(sampleBackbone(model, data, 0.0), Error);
}

TEST(Shape, BackboneSampleCountIsExactAndBoundsTinySpacings) {
  const RobotModel model(threeTubeSpec());
  std::mt19937_64 rng(5);
  KinematicsData data(model);
  for (int trial = 0; trial < 20; ++trial) {
    ASSERT_EQ(forwardKinematics(model, data, randomConfiguration(model, rng)).status, FkStatus::Ok);
    for (const double spacing : {1e-2, 2e-3, 3.7e-4})
      EXPECT_EQ(backboneSampleCount(model, data, spacing),
                static_cast<double>(sampleBackbone(model, data, spacing).size()));
  }
  // A spacing far below the backbone's length: the count grows as length / spacing (no int
  // overflow making it small), and sampling refuses before allocating.
  double length = 0.0;
  for (const Link& piece : backbonePieces(model, data)) length += piece.length;
  ASSERT_GT(length, 0.0);
  const double huge = backboneSampleCount(model, data, 1e-12);
  EXPECT_GE(huge, length / 1e-12);
  EXPECT_GT(huge, kMaxBackboneSamples);
  try {
    sampleBackbone(model, data, 1e-12);
    ADD_FAILURE() << "a spacing of 1e-12 m was sampled";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("more than the limit"), std::string::npos) << e.what();
  }
}

TEST(Shape, PlanarConfigurationsStayInTheXZPlane) {
  const RobotModel model(threeTubeSpec());
  std::mt19937_64 rng(8);
  KinematicsData data(model);
  int planar = 0;
  for (int trial = 0; trial < 100; ++trial) {
    Configuration q = randomConfiguration(model, rng);
    for (int i = 0; i < 3; ++i) q.rotation[i] = (trial + i) % 2 ? 0.0 : kPi;
    data.reset();
    const FkResult fk = forwardKinematics(model, data, q);
    // A planar state that is a saddle is left by the solver (the robot is not in it).
    if ((fk.psi - q.rotation).cwiseAbs().maxCoeff() > 1e-9) continue;
    ++planar;
    EXPECT_NEAR(fk.tip.translation().y(), 0.0, 1e-14);
  }
  EXPECT_GT(planar, 30);
}

}  // namespace
}  // namespace cannula::test

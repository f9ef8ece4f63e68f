// Conformance: the analytic Jacobians against central finite differences on every shipped
// robot, on random configurations, near snaps and at the extreme cases.
#include <filesystem>

#include "cannula/io/robot_file.hpp"
#include "test_helpers.hpp"

namespace cannula::test {
namespace {

std::vector<RobotModel> shippedRobots() {
  std::vector<RobotModel> robots;
  const std::filesystem::path dir =
      std::filesystem::path(CANNULA_SOURCE_DIR) / "environments" / "robots";
  for (const auto& entry : std::filesystem::directory_iterator(dir))
    if (entry.path().extension() == ".yaml") robots.push_back(io::loadRobot(entry.path().string()));
  return robots;
}

// Columns compared relative to the column's size (per metre and per radian differ by orders).
::testing::AssertionResult columnsAgree(const Jacobian& a, const Jacobian& b, double rel) {
  for (Eigen::Index k = 0; k < a.cols(); ++k) {
    // Columns that vanish are compared in absolute terms (finite-difference noise ~1e-10).
    const double scale = std::max(1e-3, b.col(k).norm());
    const double err = (a.col(k) - b.col(k)).norm();
    if (err > rel * scale)
      return ::testing::AssertionFailure()
             << "column " << k << ": error " << err << " > " << rel << " * " << scale << "\n"
             << a << "\nvs finite differences\n"
             << b;
  }
  return ::testing::AssertionSuccess();
}

void checkAt(const RobotModel& model, const Configuration& q, KinematicsData& data, double rel) {
  const FkResult fk = forwardKinematics(model, data, q);
  ASSERT_EQ(fk.status, FkStatus::Ok);
  for (Frame frame : {Frame::Base, Frame::Tip}) {
    Jacobian analytic;
    ASSERT_TRUE(tipJacobian(model, data, frame, analytic));
    // Richardson's extrapolation of two central differences (h and h/2) cancels their h^2
    // error term: robots whose equilibrium turns fast with a translation (long transmissions,
    // strong interaction: dpsi/dp ~ 1e3 rad/m) would otherwise leave a truncation error of
    // about (h dpsi/dp)^2 ~ 1e-6 relative.
    const Jacobian fd = tipJacobianFiniteDifference(model, q, fk.psi, frame);
    FiniteDifferenceOptions half;
    half.translation_step *= 0.5;
    half.rotation_step *= 0.5;
    const Jacobian fd_half = tipJacobianFiniteDifference(model, q, fk.psi, frame, half);
    const Jacobian extrapolated = (4.0 * fd_half - fd) / 3.0;
    EXPECT_TRUE(columnsAgree(analytic, extrapolated, rel));
  }
}

// Central differences with h = 1e-6 err by O(h^2) plus round-off O(eps / h): ~1e-9 relative.
constexpr double kRel = 1e-6;
// The Cosserat model's analytic Jacobian is the derivative of its ODE; finite differences
// differentiate the discrete solution: they differ by the integration error's derivative,
// a few 1e-6 relative at the default resolution (cosserat.hpp).
constexpr double kRelCosserat = 2e-5;

TEST(Jacobian, MatchesFiniteDifferencesOnEveryShippedRobot) {
  const std::vector<RobotModel> robots = shippedRobots();
  ASSERT_GE(robots.size(), 2u);
  for (const RobotModel& model : robots) {
    std::mt19937_64 rng(17);
    KinematicsData data(model);
    int checked = 0;
    for (int trial = 0; trial < 60; ++trial) {
      const Configuration q = randomConfiguration(model, rng);
      data.reset();
      // Keep 2 um away from transitions so the finite differences do not straddle a kink.
      std::vector<Link> links;
      computeLinks(model, q.translation, links);
      bool near_kink = false;
      for (const Link& l : links) near_kink |= l.length < 2e-6;
      if (near_kink) continue;
      SCOPED_TRACE(model.name() + " trial " + std::to_string(trial));
      checkAt(model, q, data, model.torsion() == TorsionModel::Cosserat ? kRelCosserat : kRel);
      ++checked;
    }
    EXPECT_GT(checked, 50);
  }
}

TEST(Jacobian, MatchesFiniteDifferencesNearASnap) {
  const RobotModel model(seedPrototypeSpec());
  Configuration pose = fullOverlap();
  pose.translation.array() += 1e-3;  // off the kink where the tube's curve starts at s = 0
  const double star = *twoTubeBifurcation(model, pose).snap_relative_rotation;
  for (double before_deg : {5.0, 1.0, 0.2}) {
    Configuration q = pose;
    q.rotation << 0.0, -(star - before_deg * kDeg);
    const PathResult path = turnFromRest(model, q);
    ASSERT_TRUE(path.snaps.empty());
    KinematicsData data(model);
    data.psi = path.final_psi;
    data.has_solution = true;
    // dpsi/dq grows like 1/sqrt(distance to the fold): the FD error grows too.
    checkAt(model, q, data, 1e-4);
  }
}

TEST(Jacobian, ExtremeCases) {
  // Curvature zero, 1/(2 OD), torsion a million times stiffer and softer, rigid model.
  std::vector<RobotSpec> specs;
  for (double fraction : {0.0, 1.0}) {
    RobotSpec s = threeTubeSpec();
    for (TubeSpec& t : s.tubes) t.sections[1].curvature = fraction / (2.0 * t.outer_diameter);
    specs.push_back(s);
  }
  for (double factor : {1e6, 1e-6}) {
    RobotSpec s = threeTubeSpec();
    for (TubeSpec& t : s.tubes) t.shear_modulus *= factor;
    specs.push_back(s);
  }
  RobotSpec rigid = threeTubeSpec();
  rigid.torsion = TorsionModel::Rigid;
  specs.push_back(rigid);
  for (const RobotSpec& spec : specs) {
    const RobotModel model(spec);
    KinematicsData data(model);
    Configuration q;
    q.translation.resize(3);
    q.translation << -99e-3, -160e-3, -220e-3;  // no transition at s = 0
    q.rotation.resize(3);
    q.rotation << 0.3, -0.4, 0.2;
    checkAt(model, q, data, 1e-5);
  }
}

// Very long windups: rotations of +-1000 rad.
TEST(Jacobian, RotationsOfAThousandRadians) {
  const RobotModel model(seedPrototypeSpec());
  for (double a : {1000.0, -1000.0}) {
    Configuration q = partialOverlap();
    q.translation.array() += 1e-3;  // off the kink at s = 0
    q.rotation << a, 0.3 * a;
    KinematicsData data(model);
    data.psi = turnFromRest(model, q).final_psi;
    data.has_solution = true;
    checkAt(model, q, data, 1e-5);
  }
}

// Curvatures that cancel exactly (kappa_j = 0): the Jacobian stays exact there.
TEST(Jacobian, ExactWhereCurvaturesCancel) {
  TubeSpec outer = makeTube("outer", 2.0, 1.6, 50.0, 60.0, 0.01);
  TubeSpec inner = makeTube("inner", 1.5, 0.0, 100.0, 61.0, 0.01);
  const RobotModel probe(RobotSpec{"p", TorsionModel::Rigid, {outer, inner}, {}});
  inner.sections[1].curvature =
      0.01e3 * probe.tube(0).bending_stiffness / probe.tube(1).bending_stiffness;
  const RobotModel model(RobotSpec{"cancel", TorsionModel::Rigid, {outer, inner}, {}});
  Configuration q;
  q.translation.resize(2);
  // Outer curve over [1, 61] mm, inner over [0.5, 61.5] mm: they cancel on [1, 61].
  q.translation << -49e-3, -99.5e-3;
  q.rotation.resize(2);
  q.rotation << 0.0, kPi;
  KinematicsData data(model);
  checkAt(model, q, data, 1e-6);
  ASSERT_EQ(data.links.size(), 4u);
  EXPECT_LT(data.link_curvature[2].norm(), 1e-12);
}

TEST(Jacobian, BackbonePointsMatchFiniteDifferences) {
  const RobotModel model(threeTubeSpec());
  std::mt19937_64 rng(23);
  KinematicsData data(model), probe(model);
  for (int trial = 0; trial < 20; ++trial) {
    const Configuration q = randomConfiguration(model, rng);
    const FkResult fk = forwardKinematics(model, data, q);
    ASSERT_EQ(fk.status, FkStatus::Ok);
    const Link& last = backbonePieces(model, data).back();
    const double tip_s = last.s_begin + last.length;
    for (double f : {0.0, 0.3, 0.77, 1.0}) {
      const double s = f * tip_s;
      Jacobian analytic;
      ASSERT_TRUE(backboneJacobian(model, data, s, Frame::Base, analytic));
      // Finite differences of the frame at fixed arc length s.
      auto frameAt = [&](const Configuration& qq) {
        const SolveResult r = solveAt(model, probe, qq, fk.psi, {1e-14, 100, 0.5});
        computeShape(model, probe, r.psi);
        const std::vector<Link>& pieces = backbonePieces(model, probe);
        const double ss = std::min(s, pieces.back().s_begin + pieces.back().length);
        for (const BackbonePoint& p : sampleBackbone(model, probe, 1.0))
          if (p.s == ss) return p.frame;
        std::size_t j = 0;
        while (pieces[j].s_begin + pieces[j].length < ss) ++j;
        return Eigen::Isometry3d(probe.link_frames[j] *
                                 arcTransform(probe.link_curvature[j], ss - pieces[j].s_begin));
      };
      Jacobian fd(6, 6);
      for (int k = 0; k < 6; ++k) {
        const double h = 1e-6;
        Configuration plus = q, minus = q;
        (k % 2 ? plus.rotation : plus.translation)[k / 2] += h;
        (k % 2 ? minus.rotation : minus.translation)[k / 2] -= h;
        const Eigen::Isometry3d tp = frameAt(plus), tm = frameAt(minus);
        fd.block<3, 1>(0, k) = (tp.translation() - tm.translation()) / (2 * h);
        const Eigen::AngleAxisd rot(tp.linear() * tm.linear().transpose());
        fd.block<3, 1>(3, k) = rot.axis() * rot.angle() / (2 * h);
      }
      if (f == 1.0) continue;  // the tip itself moves with the inner tube: not a fixed s
      EXPECT_TRUE(columnsAgree(analytic, fd, 1e-5)) << "s = " << s;
    }
  }
  Jacobian J;
  EXPECT_THROW(backboneJacobian(model, data, -1e-3, Frame::Base, J), Error);
}

TEST(Jacobian, RefusesDataWithoutAState) {
  const RobotModel model(seedPrototypeSpec());
  KinematicsData data(model);
  Jacobian J;
  EXPECT_THROW(tipJacobian(model, data, Frame::Base, J), Error);
}

}  // namespace
}  // namespace cannula::test

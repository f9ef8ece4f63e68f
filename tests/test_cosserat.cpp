// The Cosserat-rod model (cosserat.hpp): consistency with the seed model (planar states exactly;
// the limit of torsionally rigid curved parts, including the two-tube snap angle), its
// integrator's order, analytic Jacobians against finite differences, the stability margin, the
// rule at s = 0, and IK on top of it.

#include <gtest/gtest.h>

#include <Eigen/Eigenvalues>
#include <cmath>

#include "cannula/io/robot_file.hpp"
#include "cannula/kinematics.hpp"
#include "cannula/kinematics/inverse_kinematics.hpp"
#include "cosserat_detail.hpp"  // the workspace, to look at the shooting's internals
#include "test_helpers.hpp"

namespace cannula::test {
namespace {

using kinematics::detail::CosseratWorkspace;
using kinematics::detail::FreeMatrix;

RobotModel cosserat(RobotSpec spec, double scale = 1.0,
                    double steps = CosseratSettings{}.steps_per_radian,
                    double max_step = CosseratSettings{}.max_step) {
  spec.torsion = TorsionModel::Cosserat;
  spec.cosserat.curved_torsion_scale = scale;
  spec.cosserat.steps_per_radian = steps;
  spec.cosserat.max_step = max_step;
  return RobotModel(spec);
}

RobotModel transmission(RobotSpec spec) {
  spec.torsion = TorsionModel::Transmission;
  return RobotModel(spec);
}

FkResult fkFromRest(const RobotModel& model, const Configuration& q, KinematicsData& data) {
  const PathResult path = turnFromRest(model, q);
  EXPECT_EQ(path.status, PathStatus::Completed) << path.message;
  EXPECT_TRUE(path.snaps.empty());
  data.psi = path.final_psi;
  data.has_solution = true;
  return forwardKinematics(model, data, q);
}

/// The seed robot at full overlap turned towards its snap (the wire turned by -360 degrees),
/// stopping at the first snap.
PathResult turnTowardsTheSnap(const RobotModel& rod) {
  const Configuration q0 = fullOverlap();
  Configuration q1 = q0;
  q1.rotation << 0.0, -2.0 * kPi;
  PathFollowOptions o;
  o.samples = 400;
  o.stop_at_first_snap = true;
  return followPath(rod, q0, std::nullopt, q1, o);
}

Configuration threeTubePose(double e0_mm, double e1_mm, double e2_mm, double a0, double a1,
                            double a2) {
  const RobotModel m(threeTubeSpec());
  TubeVector ends(3);
  ends << e0_mm * 1e-3, e1_mm * 1e-3, e2_mm * 1e-3;
  Configuration q = m.configurationFromExtensions(ends);
  q.rotation << a0, a1, a2;
  return q;
}

TEST(Cosserat, PlanarStatesEqualTheSeedModel) {
  for (const RobotSpec& spec : {seedPrototypeSpec(), threeTubeSpec()}) {
    const RobotModel seed = transmission(spec);
    const RobotModel rod = cosserat(spec);
    const int n = seed.tubeCount();
    int compared = 0;
    for (int pattern = 0; pattern < (1 << n); ++pattern) {
      Configuration q = seed.midConfiguration();
      for (int i = 0; i < n; ++i) q.rotation[i] = ((pattern >> i) & 1) ? kPi : 0.0;
      KinematicsData ds(seed), dr(rod);
      const FkResult a = forwardKinematics(seed, ds, q);
      const FkResult b = forwardKinematics(rod, dr, q);
      ASSERT_EQ(b.status, FkStatus::Ok) << b.message;
      // Opposed tubes can make the planar state unstable: both models then leave it (to
      // different minima); the stable planar states are the ones to compare.
      if (!(a.stability_margin > 0.0) || (a.psi - q.rotation).cwiseAbs().maxCoeff() > 0.0) continue;
      ++compared;
      EXPECT_LT((a.tip.translation() - b.tip.translation()).norm(), 1e-12) << spec.name;
      EXPECT_LT((a.tip.linear() - b.tip.linear()).norm(), 1e-12) << spec.name;
      EXPECT_LT((a.psi - b.psi).cwiseAbs().maxCoeff(), 1e-12);
      EXPECT_GT(b.stability_margin, 0.0);
    }
    EXPECT_GE(compared, 2) << spec.name;
  }
}

TEST(Cosserat, ConvergesToTheSeedModelAsCurvedPartsStiffen) {
  const Configuration q = threeTubePose(150, 200, 240, 0.3, -1.2, 2.0);
  const RobotModel seed = transmission(threeTubeSpec());
  KinematicsData ds(seed);
  const FkResult ref = fkFromRest(seed, q, ds);
  double previous = std::numeric_limits<double>::infinity();
  for (double scale : {1.0, 10.0, 100.0, 1e3, 1e4, 1e5}) {
    const RobotModel rod = cosserat(threeTubeSpec(), scale);
    KinematicsData dr(rod);
    const FkResult r = fkFromRest(rod, q, dr);
    const double d = (r.tip.translation() - ref.tip.translation()).norm();
    const double dpsi = (r.psi - ref.psi).cwiseAbs().maxCoeff();
    // The difference is of order 1/scale: it falls by about 10 per decade.
    EXPECT_LT(d, previous) << scale;
    if (scale >= 10.0) {
      EXPECT_LT(d, 0.3 * previous) << scale;
    }
    if (scale == 1e5) {
      EXPECT_LT(d, 1e-6);
      EXPECT_LT(dpsi, 1e-5);
      EXPECT_NEAR(r.stability_margin, ref.stability_margin, 1e-4);
    }
    previous = d;
  }
  EXPECT_GT(previous, 0.0);
}

TEST(Cosserat, TwoTubeSnapAngleApproachesTheClosedForm) {
  const RobotModel seed = transmission(seedPrototypeSpec());
  const Configuration q0 = seedPose(10.0, 82.3, 2.7);
  const TwoTubeBifurcation bif = twoTubeBifurcation(seed, q0);
  ASSERT_TRUE(bif.snap_relative_rotation.has_value());
  const double expected = *bif.snap_relative_rotation;
  auto snapAngle = [&](double scale) {
    const RobotModel rod = cosserat(seedPrototypeSpec(), scale);
    Configuration q1 = q0;
    q1.rotation << 0.0, -2.0 * expected;  // D_alpha = alpha_1 - alpha_2 grows to 2x the snap
    PathFollowOptions o;
    o.samples = 400;
    o.stop_at_first_snap = true;
    const PathResult p = followPath(rod, q0, std::nullopt, q1, o);
    EXPECT_EQ(p.status, PathStatus::StoppedAtSnap);
    return p.snaps.empty() ? std::nan("") : 2.0 * expected * p.snaps.front().t;
  };
  const double soft = snapAngle(1.0);
  const double stiff = snapAngle(1e4);
  EXPECT_NEAR(stiff, expected, 2e-3);
  // Torsion in the curved parts adds compliance: the effective lambda grows, and with it the
  // input rotation at the snap (arccos(-1/lambda) + sqrt(lambda^2 - 1) increases with lambda).
  EXPECT_GT(soft, expected + 0.05);
  EXPECT_GT(std::abs(soft - expected), 100.0 * std::abs(stiff - expected));
}

TEST(Cosserat, IntegratorIsFourthOrder) {
  // The seed robot at full overlap, turned 200 degrees: a long interacting link.
  const Configuration q = turned(fullOverlap(), 200.0);
  const RobotModel reference = cosserat(seedPrototypeSpec(), 1.0, 800.0, 1.0);
  KinematicsData dref(reference);
  const FkResult ref = fkFromRest(reference, q, dref);
  std::vector<double> errors;
  for (double steps : {2.0, 4.0, 8.0, 16.0}) {
    const RobotModel rod = cosserat(seedPrototypeSpec(), 1.0, steps, 1.0);
    KinematicsData d(rod);
    d.psi = ref.psi;
    d.has_solution = true;
    SolverOptions tight;
    tight.tolerance = 1e-13;
    const FkResult r = forwardKinematics(rod, d, q, tight);
    errors.push_back((r.tip.translation() - ref.tip.translation()).norm());
    if (steps >= 8.0) {
      // In the asymptotic range the Richardson estimate is close to the true error.
      const double estimate = cosseratErrorEstimate(rod, q, ref.psi);
      EXPECT_GT(estimate, 0.5 * errors.back()) << steps;
      EXPECT_LT(estimate, 2.0 * errors.back()) << steps;
    }
  }
  for (std::size_t k = 2; k < errors.size(); ++k) {
    const double ratio = errors[k - 1] / errors[k];
    EXPECT_GT(ratio, 10.0) << "halving the step should divide the error by about 16";
    EXPECT_LT(ratio, 25.0);
  }
}

TEST(Cosserat, DefaultResolutionIsBelowAMicrometre) {
  for (const RobotSpec& spec : {seedPrototypeSpec(), threeTubeSpec()}) {
    const RobotModel rod = cosserat(spec);
    std::mt19937_64 rng(3);
    for (int k = 0; k < 10; ++k) {
      const Configuration q = randomConfiguration(rod, rng);
      const PathResult path = turnFromRest(rod, q);
      if (!path.snaps.empty() || path.status != PathStatus::Completed) continue;
      EXPECT_LT(cosseratErrorEstimate(rod, q, path.final_psi), 1e-6) << spec.name << " " << k;
    }
  }
}

double columnScale(const Jacobian& J, int c) { return std::max(1e-3, J.col(c).norm()); }

TEST(Cosserat, AnalyticJacobiansMatchFiniteDifferences) {
  for (const RobotSpec& spec : {seedPrototypeSpec(), threeTubeSpec()}) {
    const RobotModel rod = cosserat(spec);
    std::mt19937_64 rng(11);
    int checked = 0;
    for (int k = 0; k < 12; ++k) {
      const Configuration q = randomConfiguration(rod, rng);
      KinematicsData d(rod);
      const PathResult path = turnFromRest(rod, q);
      if (!path.snaps.empty() || path.status != PathStatus::Completed) continue;
      d.psi = path.final_psi;
      d.has_solution = true;
      const FkResult fk = forwardKinematics(rod, d, q);
      if (!fk.stable || fk.stability_margin < 0.05) continue;
      for (Frame frame : {Frame::Base, Frame::Tip}) {
        Jacobian J;
        ASSERT_TRUE(tipJacobian(rod, d, frame, J));
        const Jacobian F = tipJacobianFiniteDifference(rod, q, fk.psi, frame);
        for (int c = 0; c < J.cols(); ++c)
          EXPECT_LT((J.col(c) - F.col(c)).norm(), 1e-5 * columnScale(F, c))
              << spec.name << " sample " << k << " column " << c << "\n"
              << J.col(c).transpose() << "\n"
              << F.col(c).transpose();
      }
      // A backbone point half-way.
      const double s = 0.5 * (d.links.back().s_begin + d.links.back().length);
      Jacobian Jb;
      ASSERT_TRUE(backboneJacobian(rod, d, s, Frame::Base, Jb));
      const JointVector q0 = q.toVector();
      for (int c = 0; c < Jb.cols(); ++c) {
        const double h = 1e-6;
        Eigen::Vector3d pts[2];
        for (int side = 0; side < 2; ++side) {
          JointVector qq = q0;
          qq[c] += side == 0 ? h : -h;
          KinematicsData e(rod);
          e.psi = fk.psi;
          e.has_solution = true;
          SolverOptions tight;
          tight.tolerance = 1e-14;
          forwardKinematics(rod, e, Configuration::fromVector(qq), tight);
          Eigen::Isometry3d at;
          Jacobian unused;
          ASSERT_TRUE(cosseratFrameJacobian(rod, e, s, unused, &at));
          pts[side] = at.translation();
        }
        const Eigen::Vector3d fd = (pts[0] - pts[1]) / (2 * h);
        EXPECT_LT((Jb.block<3, 1>(0, c) - fd).norm(), 1e-5 * std::max(1e-3, fd.norm()))
            << spec.name << " backbone column " << c;
      }
      ++checked;
    }
    EXPECT_GE(checked, 4) << spec.name;
  }
}

TEST(Cosserat, EquilibriumJacobianMatchesFiniteDifferences) {
  const RobotModel rod = cosserat(threeTubeSpec());
  const Configuration q = threeTubePose(150, 200, 240, 0.3, -1.2, 2.0);
  KinematicsData d(rod);
  const FkResult fk = fkFromRest(rod, q, d);
  EquilibriumJacobian X;
  ASSERT_TRUE(equilibriumJacobian(rod, d, X));
  const JointVector q0 = q.toVector();
  for (int c = 0; c < q0.size(); ++c) {
    const double h = 1e-6;
    TubeVector psi[2];
    for (int side = 0; side < 2; ++side) {
      JointVector qq = q0;
      qq[c] += side == 0 ? h : -h;
      KinematicsData e(rod);
      SolverOptions tight;
      tight.tolerance = 1e-14;
      psi[side] = solveAt(rod, e, Configuration::fromVector(qq), fk.psi, tight).psi;
    }
    const TubeVector fd = (psi[0] - psi[1]) / (2 * h);
    // The analytic derivative is the ODE's; the discrete solution's differs by the integration
    // error's derivative.
    EXPECT_LT((X.col(c) - fd).cwiseAbs().maxCoeff(), 1e-5 * std::max(1.0, fd.norm())) << c;
  }
}

TEST(Cosserat, MarginIsOneWithoutInteractionAndZeroAtTheSnap) {
  // One curved tube: nothing to interact with.
  RobotSpec single = seedPrototypeSpec();
  single.tubes[0].sections = {{0.1855, 0.0}};  // the outer tube made straight
  const RobotModel lone = cosserat(single);
  Configuration q = seedPose(10.0, 82.3, 2.7);
  q.rotation << 0.4, 2.5;
  KinematicsData d(lone);
  EXPECT_NEAR(forwardKinematics(lone, d, q).stability_margin, 1.0, 1e-9);

  // The seed robot turned towards its snap: the margin falls to 0 where the path snaps.
  const RobotModel rod = cosserat(seedPrototypeSpec());
  const PathResult p = turnTowardsTheSnap(rod);
  ASSERT_EQ(p.status, PathStatus::StoppedAtSnap);
  EXPECT_LT(p.snaps.front().margin_before, 1e-3);
  EXPECT_GT(p.snaps.front().margin_before, -1e-9);
  double last = std::numeric_limits<double>::infinity();
  for (const PathSample& s : p.samples) {
    EXPECT_LE(s.stability_margin, last + 1e-9);  // falls monotonically towards the snap
    last = s.stability_margin;
  }
}

TEST(Cosserat, CopiedDataIsAnIndependentDeepCopy) {
  // KinematicsData copies its Cosserat workspace: the copy gives the same Jacobian and margin
  // as the original, and solving on the original afterwards leaves the copy as it was.
  const RobotModel rod = cosserat(threeTubeSpec());
  const Configuration q = threeTubePose(150, 200, 240, 0.3, -1.2, 2.0);
  KinematicsData d(rod);
  const FkResult fk = fkFromRest(rod, q, d);
  ASSERT_EQ(fk.status, FkStatus::Ok);
  KinematicsData copy = d;
  Jacobian j_original, j_copy;
  ASSERT_TRUE(tipJacobian(rod, d, Frame::Base, j_original));
  EXPECT_EQ(forwardKinematics(rod, d, threeTubePose(150, 200, 240, 0.1, 0.2, 0.3)).status,
            FkStatus::Ok);
  ASSERT_TRUE(tipJacobian(rod, copy, Frame::Base, j_copy));
  EXPECT_EQ(j_copy, j_original);
  EXPECT_NEAR(stabilityMargin(rod, copy, copy.psi), fk.stability_margin, 1e-12);
  KinematicsData moved = std::move(copy);
  EXPECT_NEAR(stabilityMargin(rod, moved, moved.psi), fk.stability_margin, 1e-12);
}

TEST(Cosserat, HessianInDistalAnglesIsSymmetric) {
  const RobotModel rod = cosserat(threeTubeSpec());
  const Configuration q = threeTubePose(150, 200, 240, 0.3, -1.2, 2.0);
  KinematicsData d(rod);
  fkFromRest(rod, q, d);
  const CosseratWorkspace& ws = *d.cosserat;
  const FreeMatrix H = ws.dr_dx * ws.dpsi_dx.inverse();
  EXPECT_LT((H - H.transpose()).norm(), 1e-6 * H.norm());
}

TEST(Cosserat, ContinuousWhereTheFirstCurveCrossesTheBase) {
  // Retract the wire so that its curve's start crosses s = 0 (the B_i rule switches branch).
  const RobotModel rod = cosserat(seedPrototypeSpec());
  // The wire's curve at s = 0 (p_1 = -218.5 mm, outer tube at e_0 = 80 mm), then the outer
  // tube's (p_0 = -93.5 mm, wire at p_1 = -150 mm).
  for (int tube = 0; tube < 2; ++tube) {
    Configuration q = rod.midConfiguration();
    q.rotation << 0.5, -0.7;
    const double crossing = tube == 1 ? -218.5e-3 : -93.5e-3;
    q.translation[1 - tube] = tube == 1 ? 80e-3 - 185.8e-3 : -150e-3;
    auto tipAt = [&](double dp) {
      Configuration qq = q;
      qq.translation[tube] = crossing + dp;
      EXPECT_TRUE(rod.checkLimits(qq).ok) << rod.checkLimits(qq).message;
      KinematicsData d(rod);
      return Eigen::Vector3d(fkFromRest(rod, qq, d).tip.translation());
    };
    const Eigen::Vector3d at = tipAt(0.0);
    for (double side : {-1.0, 1.0}) {
      // Continuous: the tip's change shrinks with the step (a jump would not).
      const double far = (tipAt(side * 1e-6) - at).norm();
      const double near = (tipAt(side * 1e-8) - at).norm();
      EXPECT_GT(far, 1e-8) << tube;
      EXPECT_LT(near, 0.02 * far) << tube << " side " << side;
    }
  }
}

TEST(Cosserat, ContinuousWhereATransitionCrossesAGridPoint) {
  const RobotModel rod = cosserat(threeTubeSpec());
  Configuration q = threeTubePose(150, 200, 240, 0.3, -1.2, 2.0);
  KinematicsData d(rod);
  const FkResult base = fkFromRest(rod, q, d);
  // Insert the inner tube 5 mm in 1 um steps: its first curve's start moves through the
  // interacting link's integration grid. Smooth motion has tiny second differences; a jump of
  // the integration error's size would stand out.
  Eigen::Vector3d last = base.tip.translation();
  Eigen::Vector3d last_step = Eigen::Vector3d::Zero();
  double worst = 0.0;
  for (int k = 1; k <= 5000; ++k) {
    Configuration qq = q;
    qq.translation[2] += 1e-6 * k;
    const FkResult r = forwardKinematics(rod, d, qq);
    ASSERT_EQ(r.status, FkStatus::Ok);
    const Eigen::Vector3d step = r.tip.translation() - last;
    if (k > 1) worst = std::max(worst, (step - last_step).norm());
    last_step = step;
    last = r.tip.translation();
  }
  // Kinks where a transition crosses a grid point change the slope by ~1e-4; a jump of 5 nm
  // (a twentieth of the default resolution's error bound) would fail this.
  EXPECT_LT(worst, 5e-9);
}

TEST(Cosserat, SolverFromFarAwayReachesAStableMinimum) {
  const RobotModel rod = cosserat(seedPrototypeSpec());
  Configuration q = seedPose(10.0, 82.3, 2.7);
  q.rotation << 0.0, kPi;  // the untwisted state is the top; minima are elsewhere
  KinematicsData d(rod);
  for (double start : {-2.0, -0.5, 0.0, 0.5, 2.0}) {
    TubeVector psi0(2);
    psi0 << start, kPi - start;
    SolverOptions o;
    o.max_iterations = 1000;
    const SolveResult r = solveAt(rod, d, q, psi0, o);
    ASSERT_EQ(r.status, SolveStatus::Converged) << start;
    EXPECT_GT(stabilityMargin(rod, d, r.psi), 0.0) << start;
  }
}

/// Two tubes of one curved section each, both from the base (s = 0) to s = `overlap`, with
/// transmissions of `transmission` (m) and curvatures `kappa` (1/m): turned half a turn apart,
/// their bending moments oppose and the untwisted state is an equilibrium (bent, the tubes'
/// stiffnesses being unequal, but not twisted).
RobotModel opposedPair(double overlap, double transmission, double kappa) {
  RobotSpec spec;
  spec.name = "opposed-pair";
  spec.torsion = TorsionModel::Cosserat;
  spec.tubes = {makeTube("outer", 2.39, 2.01, 0.0, overlap * 1e3, kappa * 1e-3),
                makeTube("inner", 1.60, 0.0, 0.0, overlap * 1e3, kappa * 1e-3)};
  for (TubeSpec& t : spec.tubes) {
    t.sections.erase(t.sections.begin());  // the curved section alone
    t.transmission_length = transmission;
  }
  return RobotModel(spec);
}

/// omega of the pair's relative twist about the untwisted state: theta'' = -omega^2 theta, with
/// omega^2 = k1 k2 kappa^2 / (k1 + k2) (1 / G1 + 1 / G2) (docs/model.md, section 10).
double opposedPairOmega(const RobotModel& m, double kappa) {
  const double k1 = m.tube(0).bending_stiffness, k2 = m.tube(1).bending_stiffness;
  const double g1 = m.tube(0).torsional_stiffness, g2 = m.tube(1).torsional_stiffness;
  return std::abs(kappa) * std::sqrt(k1 * k2 / (k1 + k2) * (1.0 / g1 + 1.0 / g2));
}

TEST(Cosserat, ConjugatePointsMakeTheUntwistedOpposedPairUnstable) {
  // The pair's untwisted state, a relative twist theta about it: theta is linear along the
  // transmissions (theta(0) = L theta'(0) at the base) and theta = A (L cos(omega s) +
  // sin(omega s) / omega) along the overlap. The state is stable while no truncation of the
  // rods is neutral: omega l < atan(1 / (omega L)) (where theta'(l) = 0). Beyond
  // omega l = pi - atan(omega L), theta vanishes inside the overlap (a conjugate point) and the
  // distal-angle Hessian alone turns positive again: a test on it says "stable" there.
  const double overlap = 0.1, transmission = 0.2;
  const RobotModel unit = opposedPair(overlap, transmission, 1.0);
  const double per_kappa = opposedPairOmega(unit, 1.0);  // omega per unit curvature
  Configuration q;
  q.translation = TubeVector::Zero(2);
  q.rotation = TubeVector::Zero(2);
  q.rotation[1] = kPi;
  int stable = 0, unstable = 0, beyond_conjugate = 0;
  for (double omega_l = 0.1; omega_l < 3.05; omega_l += 0.1) {
    const double omega = omega_l / overlap;
    const double focal = std::atan(1.0 / (omega * transmission));
    const double conjugate = kPi - std::atan(omega * transmission);
    if (std::abs(omega_l - focal) < 0.03) continue;  // too near the boundary to judge a sign
    const RobotModel pair = opposedPair(overlap, transmission, omega / per_kappa);
    ASSERT_NEAR(opposedPairOmega(pair, omega / per_kappa), omega, 1e-9 * omega);
    KinematicsData d(pair);
    solveAt(pair, d, q, q.rotation);
    const double margin = stabilityMargin(pair, d, q.rotation);
    if (omega_l < focal) {
      ++stable;
      EXPECT_GT(margin, 0.0) << "omega l = " << omega_l;
    } else {
      ++unstable;
      if (omega_l > conjugate) ++beyond_conjugate;
      EXPECT_LT(margin, 0.0) << "omega l = " << omega_l << " (conjugate point at " << conjugate
                             << ")";
    }
  }
  EXPECT_GE(stable, 5);
  EXPECT_GE(beyond_conjugate, 5);
}

TEST(Cosserat, AConjugatePointBetweenTheEndsOfALinearLinkIsFound) {
  // Where at most one curved tube is present a link has two nodes and P is linear in s between
  // them: det P can dip below zero and come back between the nodes. Workspaces made by hand:
  // P = I at the start of a linear link, P = C at its end, det((1 - t) I + t C) for
  // C = diag(-1, -2, 1, ...) is (1 - 2t)(1 - 3t): negative for t in (1/3, 1/2), positive at both
  // ends. C = diag(2, 3, 1, ...) never vanishes; C = diag(-1, -1, 1, ...) touches zero at t = 1/2
  // (a double conjugate point).
  RobotSpec four = threeTubeSpec();
  four.tubes.push_back(makeTube("wire", 0.6, 0.0, 320.0, 40.0, 0.03));
  for (const RobotSpec& spec : {seedPrototypeSpec(), threeTubeSpec(), four}) {
    const RobotModel rod = cosserat(spec);
    const auto& st = rod.cosseratConstants();
    const int nf = st.free_count;
    ASSERT_EQ(nf, static_cast<int>(spec.tubes.size()));
    const auto workspace = [&](std::vector<double> diagonal) {
      CosseratWorkspace ws;
      ws.links.resize(2);  // straight: P linear in s along each
      auto node = [&](int link, const TubeVector& d) {
        kinematics::detail::CosseratNode n;
        n.s = 0.01 * static_cast<double>(ws.nodes.size());
        n.link = link;
        n.S = kinematics::detail::CosseratSensitivity::Zero(2 * nf, nf);
        n.S.topLeftCorner(nf, nf) = d.asDiagonal();
        ws.nodes.push_back(n);
      };
      const TubeVector ones = TubeVector::Ones(nf);
      TubeVector end = ones;
      for (std::size_t i = 0; i < diagonal.size() && static_cast<int>(i) < nf; ++i)
        end[static_cast<Eigen::Index>(i)] = diagonal[i];
      node(0, 0.5 * ones);  // the base
      node(0, ones);
      node(1, ones);  // a link of two nodes
      node(1, end);
      return ws;
    };
    using kinematics::detail::hasConjugatePoint;
    EXPECT_EQ(hasConjugatePoint(st, workspace({-1.0, -2.0})), nf > 1) << nf;
    EXPECT_FALSE(hasConjugatePoint(st, workspace({2.0, 3.0}))) << nf;
    EXPECT_EQ(hasConjugatePoint(st, workspace({-1.0, -1.0})), nf > 1) << nf;
    EXPECT_TRUE(hasConjugatePoint(st, workspace({-1.0}))) << nf;  // the sign at the end
  }
}

TEST(Cosserat, ATransmissionEndingAtTheBaseByRoundingIsNoConjugatePoint) {
  // The outer tube's transmission, 0.3 m, ends where its straight sections of 0.1 and 0.2 m do:
  // 0.1 + 0.2 rounds to 0.30000000000000004, so with the tube fully deployed its compliance
  // behind the base came out -2e-16 / (G J) and det P negative at the base. Such a state is
  // stable (the same robot with 0.30000000000000004 says so) and must not be flagged.
  RobotSpec spec = seedPrototypeSpec();
  spec.tubes[0].sections = {{0.1, 0.0}, {0.2, 0.0}, {0.0923, 9.9}};
  spec.tubes[0].transmission_length = 0.3;
  spec.tubes[1].sections = {{0.4, 0.0}, {0.085, 13.8}};
  ASSERT_GT(0.1 + 0.2, 0.3);
  RobotSpec exact = spec;
  exact.tubes[0].transmission_length = 0.1 + 0.2;
  Configuration q;
  q.translation = TubeVector::Zero(2);
  q.translation[1] = -0.05;
  q.rotation = TubeVector::Zero(2);
  q.rotation[1] = 2.0;
  for (const RobotSpec& s : {spec, exact}) {
    const RobotModel rod = cosserat(s);
    KinematicsData d(rod);
    const FkResult fk = forwardKinematics(rod, d, q);
    ASSERT_EQ(fk.status, FkStatus::Ok);
    EXPECT_GT(fk.stability_margin, 0.0) << *s.tubes[0].transmission_length;
  }
}

TEST(Cosserat, FromAStateBeyondAConjugatePointTheSolverFindsTheStableOne) {
  // Beyond the conjugate point the untwisted state is a minimum of the shooting's energy in x,
  // so Newton's method started there stays. The solver must not report it: it restarts along
  // the Jacobi field that vanishes there and returns a stable state, the one that turning the
  // inner tube from rest to half a turn reaches by continuation (or its mirror image: the same
  // energy).
  const double overlap = 0.1, transmission = 0.2;
  const double per_kappa = opposedPairOmega(opposedPair(overlap, transmission, 1.0), 1.0);
  for (double omega_l : {2.0, 2.5, 3.0}) {
    const double omega = omega_l / overlap;
    ASSERT_GT(omega_l, kPi - std::atan(omega * transmission));  // beyond the conjugate point
    const RobotModel pair = opposedPair(overlap, transmission, omega / per_kappa);
    Configuration q;
    q.translation = TubeVector::Zero(2);
    q.rotation = TubeVector::Zero(2);
    q.rotation[1] = kPi;
    KinematicsData d(pair);
    const FkResult fk = forwardKinematics(pair, d, q);  // from the untwisted state
    ASSERT_EQ(fk.status, FkStatus::Ok) << omega_l;
    EXPECT_TRUE(fk.stable) << omega_l;
    EXPECT_GT(fk.stability_margin, 0.0) << omega_l;
    const double twist = std::remainder(fk.psi[1] - fk.psi[0], 2.0 * kPi);
    EXPECT_GT(std::abs(std::abs(twist) - kPi), 0.1) << "still untwisted at omega l = " << omega_l;
    EXPECT_LT(d.cosserat->residual.cwiseAbs().maxCoeff(), 1e-9);
    const double energy = d.cosserat->energy;

    const PathResult path = turnFromRest(pair, q);
    ASSERT_EQ(path.status, PathStatus::Completed) << path.message;
    EXPECT_TRUE(path.snaps.empty());
    KinematicsData e(pair);
    solveAt(pair, e, q, path.final_psi);
    EXPECT_GT(stabilityMargin(pair, e, path.final_psi), 0.0);
    EXPECT_NEAR(energy, e.cosserat->energy, 1e-9 * std::abs(energy)) << omega_l;
  }
  // Far longer overlaps (omega l of 9 to 35): the sensitivities grow like cosh(omega l) and the
  // restarts need not find the stable state, but the untwisted state is never called stable.
  for (const auto& [length, kappa] :
       {std::pair{0.2, 50.0}, std::pair{0.4, 20.0}, std::pair{0.4, 50.0}, std::pair{0.6, 50.0}}) {
    const RobotModel pair = opposedPair(length, transmission, kappa);
    Configuration q;
    q.translation = TubeVector::Zero(2);
    q.rotation = TubeVector::Zero(2);
    q.rotation[1] = kPi;
    KinematicsData d(pair);
    const FkResult fk = forwardKinematics(pair, d, q);
    const double twist = std::remainder(fk.psi[1] - fk.psi[0], 2.0 * kPi);
    if (fk.stable) {
      EXPECT_GT(std::abs(std::abs(twist) - kPi), 0.1) << length << " m at " << kappa << " 1/m";
    } else {
      EXPECT_EQ(fk.stability_margin, kinematics::detail::kConjugatePointMargin)
          << length << " m at " << kappa << " 1/m";
    }
  }
}

TEST(Cosserat, TheShootingJacobianIsSingularAtTheSnap) {
  const RobotModel rod = cosserat(seedPrototypeSpec());
  const Configuration q0 = fullOverlap();
  const PathResult p = turnTowardsTheSnap(rod);
  ASSERT_EQ(p.status, PathStatus::StoppedAtSnap);
  auto det = [&](const Configuration& q, const TubeVector& psi) {
    KinematicsData d(rod);
    solveAt(rod, d, q, psi);
    // Scaled by the transmission stiffnesses: 1 without interaction.
    return d.cosserat->dr_dx.determinant() /
           (rod.tube(0).transmission_stiffness * rod.tube(1).transmission_stiffness);
  };
  const double at_rest = det(q0, q0.rotation);
  const double at_snap = det(p.snaps.front().at, p.snaps.front().psi_before);
  EXPECT_GT(at_rest, 0.1);
  EXPECT_LT(std::abs(at_snap), 1e-3 * at_rest);
}

TEST(Cosserat, StiffCasesConvergeOrSayTheyDidNot) {
  // Long, very curved, torsionally soft tubes: a 1 m pair curved to a 5 cm radius over 60 cm,
  // with a shear modulus a hundred times too low. Every answer is a converged stable state or an
  // explicit NotConverged status, never NaN.
  RobotSpec spec;
  spec.name = "stiff";
  spec.torsion = TorsionModel::Cosserat;
  spec.tubes = {makeTube("outer", 2.39, 2.01, 400.0, 600.0, 0.02, 58e9, 0.35),
                makeTube("inner", 1.60, 0.0, 500.0, 600.0, 0.02, 58e9, 0.35)};
  for (TubeSpec& t : spec.tubes) t.shear_modulus /= 100.0;
  const RobotModel rod(spec);
  std::mt19937_64 rng(5);
  int converged = 0;
  for (int k = 0; k < 20; ++k) {
    const Configuration q = randomConfiguration(rod, rng);
    KinematicsData d(rod);
    const FkResult r = forwardKinematics(rod, d, q);
    ASSERT_TRUE(r.tip.translation().allFinite());
    ASSERT_TRUE(std::isfinite(r.stability_margin));
    if (r.status == FkStatus::Ok) {
      ++converged;
      EXPECT_LT(d.cosserat->residual.cwiseAbs().maxCoeff(), 1e-6);
    } else {
      EXPECT_EQ(r.status, FkStatus::NotConverged);
      EXPECT_FALSE(r.message.empty());
    }
  }
  EXPECT_GE(converged, 10);
}

TEST(Cosserat, RobotFileSelectsTheModel) {
  const std::string text = R"(name: rod
length_unit: mm
torsion: cosserat
tubes:
  - {name: a, outer_diameter: 2.39, inner_diameter: 2.01, youngs_modulus: 58e9,
     poisson_ratio: 0.35, sections: [{length: 93.5, curvature: 0}, {length: 92.3, curvature: 0.0099}]}
)";
  const RobotModel m(io::parseRobotSpec(text, "inline"));
  EXPECT_EQ(m.torsion(), TorsionModel::Cosserat);
  const RobotModel tuned(
      io::parseRobotSpec(text + "cosserat: {steps_per_radian: 20, max_step: 2.5}\n", "inline"));
  EXPECT_EQ(tuned.cosserat().steps_per_radian, 20.0);
  EXPECT_NEAR(tuned.cosserat().max_step, 2.5e-3, 1e-18);
  // Bounded above as well: 1e4 steps per radian, 1e5 steps of max_step over the longest tube
  // (185.8 mm here: 0.001858 mm), so that no accepted file exhausts the memory.
  EXPECT_NO_THROW(RobotModel(io::parseRobotSpec(
      text + "cosserat: {steps_per_radian: 1e4, max_step: 0.0019}\n", "inline")));
  for (const char* bad_key :
       {"cosserat: {steps_per_radian: 0.5}\n", "cosserat: {max_step: -1}\n",
        "cosserat: {order: 4}\n", "cosserat: 3\n", "cosserat: {steps_per_radian: 1.0001e4}\n",
        "cosserat: {max_step: 0.0018}\n", "cosserat: {max_step: 1e-9}\n"}) {
    try {
      RobotModel(io::parseRobotSpec(text + bad_key, "inline"));
      ADD_FAILURE() << "accepted " << bad_key;
    } catch (const Error& e) {
      EXPECT_NE(std::string(e.what()).find("cosserat"), std::string::npos) << e.what();
    }
  }
  std::string seed_text = text;
  seed_text.replace(seed_text.find("cosserat"), 8, "transmission");
  EXPECT_THROW(io::parseRobotSpec(seed_text + "cosserat: {steps_per_radian: 20}\n", "inline"),
               Error);
  RobotSpec bad = seedPrototypeSpec();
  bad.torsion = TorsionModel::Cosserat;
  bad.tubes[0].transmission_length = 0.05;  // shorter than its 93.5 mm straight section
  try {
    RobotModel r(bad);
    FAIL() << "a transmission shorter than the straight part was accepted";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("transmission_length"), std::string::npos) << e.what();
  }
  bad = seedPrototypeSpec();
  bad.torsion = TorsionModel::Cosserat;
  bad.cosserat.steps_per_radian = 0.5;
  EXPECT_THROW(RobotModel{bad}, Error);
}

TEST(Cosserat, InverseKinematicsReachesAnFkTarget) {
  const RobotModel rod = cosserat(threeTubeSpec());
  const Configuration q = threeTubePose(150, 200, 240, 0.3, -1.2, 2.0);
  KinematicsData d(rod);
  const FkResult target = fkFromRest(rod, q, d);
  IkOptions o;
  o.time_budget = 1.0;
  IkTarget t;
  t.position = target.tip.translation();
  const IkResult r = solveIk(rod, t, rod.midConfiguration(), std::nullopt, o);
  ASSERT_EQ(r.status, IkStatus::Converged) << toString(r.status) << " " << r.message;
  KinematicsData e(rod);
  const FkResult check = fkFromRest(rod, r.q, e);
  EXPECT_LT((check.tip.translation() - target.tip.translation()).norm(),
            2.0 * o.position_tolerance);
}

}  // namespace
}  // namespace cannula::test

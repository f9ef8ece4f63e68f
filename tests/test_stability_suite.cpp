// The stability suite: stiff and extreme cases, near-snap configurations, nearly
// singular Jacobians, targets on the workspace boundary, very long windups and scenes at the
// limits (a 1-voxel octree, a 1-triangle mesh, a mesh of a million triangles).
//
// Each case states the right behaviour and checks it against a closed form, a conservation law
// or a known answer (never a timing). It adds to test_extreme_cases.cpp, test_stability.cpp,
// test_jacobian.cpp, test_collision.cpp, test_octree.cpp and test_mesh.cpp what they do not
// check: those show that the answers are finite, stable and continuous; here the answers are
// compared with what the mechanics says they must be.
#include <cstdint>
#include <cstdio>
#include <filesystem>
#include <fstream>

#include "cannula/environment/capsules.hpp"
#include "cannula/environment/collision.hpp"
#include "cannula/environment/mesh.hpp"
#include "cannula/environment/octree.hpp"
#include "cannula/environment/primitives.hpp"
#include "cannula/kinematics/inverse_kinematics.hpp"
#include "cannula/kinematics/jacobian.hpp"
#include "test_helpers.hpp"

namespace cannula::test {
namespace {

namespace fs = std::filesystem;
namespace env = cannula::environment;
using Eigen::Vector3d;

constexpr double kMm = 1e-3;

RobotSpec scaledTorsion(RobotSpec s, double factor) {
  for (TubeSpec& t : s.tubes) t.shear_modulus *= factor;
  return s;
}

/// The seed's full-overlap pose, moved 1 mm off the kink where the tube's curve starts at s = 0.
Configuration seedFullOverlap() {
  Configuration q = fullOverlap();
  q.translation.array() += 1e-3;
  return q;
}

/// Residual of the seed's reduced equation D_alpha = D_psi + lambda sin(D_psi) (docs/model.md
/// section 5).
double reducedResidual(const Configuration& q, const TubeVector& psi, double lambda) {
  const double d_alpha = q.rotation(0) - q.rotation(1);
  const double d_psi = psi(0) - psi(1);
  return d_alpha - d_psi - lambda * std::sin(d_psi);
}

// ---------------------------------------------------------------------------------------------
// Stiff and extreme torsion.

// Right behaviour: the interaction torques between the tubes are internal (each pair's terms are
// antisymmetric), so at every equilibrium the transmission torques c_i (psi_i - alpha_i) add up
// to zero, for any stiffness; and the answer is a stable critical point (gradient 0 to the
// solver's tolerance on the scale of the Hessian). Checked from a million times softer to a
// million times stiffer transmissions, on both robots.
TEST(StabilitySuite, TransmissionTorquesBalanceFromStiffToSoft) {
  for (const RobotSpec& base : {seedPrototypeSpec(), threeTubeSpec()}) {
    for (double factor : {1e-6, 1e-3, 1.0, 1e3, 1e6}) {
      const RobotModel model(scaledTorsion(base, factor));
      KinematicsData data(model);
      std::mt19937_64 rng(606);
      int checked = 0;
      for (int trial = 0; trial < 100; ++trial) {
        const Configuration q = randomConfiguration(model, rng, 3.0);
        data.reset();
        const FkResult fk = forwardKinematics(model, data, q);
        if (fk.status != FkStatus::Ok) continue;  // reported as a status, never garbage
        ++checked;
        const TorsionProblem& p = data.problem;
        double sum = 0.0, scale = 0.0;
        for (int i = 0; i < p.c.size(); ++i) {
          const double torque = p.c(i) * (fk.psi(i) - q.rotation(i));
          sum += torque;
          scale += std::abs(torque) + p.c(i);
        }
        EXPECT_LE(std::abs(sum), 1e-9 * scale) << base.name << " x" << factor;
        const TubeMatrix H = hessian(p, fk.psi);
        EXPECT_LE(gradient(p, fk.psi).cwiseAbs().maxCoeff(), 1e-8 * H.cwiseAbs().maxCoeff())
            << base.name << " x" << factor;
        EXPECT_GT(fk.stability_margin, 0.0);
      }
      EXPECT_GT(checked, 90) << base.name << " x" << factor;
    }
  }
}

// Right behaviour: for the seed's two tubes the equilibrium satisfies the reduced equation
// D_alpha = D_psi + lambda sin(D_psi) exactly, with lambda from the closed form; with lambda from
// 1e-6 (stiff: psi = alpha to 1e-6 rad) to 1e6 (soft: the tubes lock, D_psi close to 0 mod 2 pi).
TEST(StabilitySuite, SeedEquilibriumSolvesTheReducedEquationForAnyLambda) {
  for (double factor : {1e6, 1e3, 1.0, 1e-3, 1e-6}) {
    const RobotModel model(scaledTorsion(seedPrototypeSpec(), factor));
    Configuration q = seedFullOverlap();
    const double lambda = twoTubeBifurcation(model, q).lambda;
    ASSERT_GT(lambda, 0.0);
    KinematicsData data(model);
    for (double rel_deg : {-170.0, -90.0, -10.0, 10.0, 90.0, 170.0}) {
      q.rotation << 0.2, 0.2 - rel_deg * kDeg;
      data.reset();  // cold: from psi = alpha, on the branch through D_psi in (-pi, pi)
      const FkResult fk = forwardKinematics(model, data, q);
      ASSERT_EQ(fk.status, FkStatus::Ok) << factor << " " << rel_deg;
      EXPECT_NEAR(reducedResidual(q, fk.psi, lambda), 0.0, 1e-9 * (1.0 + lambda))
          << "lambda " << lambda << " at " << rel_deg << " deg";
      const double d_psi = fk.psi(0) - fk.psi(1);
      if (lambda < 1e-3) {
        // Stiff: D_psi = D_alpha - lambda sin(D_alpha) + O(lambda^2).
        EXPECT_NEAR(d_psi, rel_deg * kDeg - lambda * std::sin(rel_deg * kDeg), 4 * lambda * lambda);
      }
      if (lambda > 1e3) {
        // Soft: |D_psi| mod 2 pi is at most |D_alpha| / lambda (a stable root near a multiple
        // of 2 pi, where 1 + lambda cos(D_psi) > 0).
        const double reduced = std::remainder(d_psi, 2.0 * kPi);
        EXPECT_LE(std::abs(reduced), 1.01 * (std::abs(rel_deg * kDeg) + 2 * kPi) / lambda);
      }
    }
  }
}

// Right behaviour: turning every tube by the same angle theta turns the whole robot rigidly
// about the base z axis: psi(q + theta) = psi(q) + theta and tip(q + theta) = Rz(theta) tip(q),
// also after thousands of radians of windup (the solver works on differences, so nothing is
// lost but the rounding of theta itself).
TEST(StabilitySuite, CommonWindupOfTenThousandRadiansIsARigidTurn) {
  for (const RobotSpec& spec : {seedPrototypeSpec(), threeTubeSpec()}) {
    const RobotModel model(spec);
    KinematicsData data(model);
    std::mt19937_64 rng(6060);
    for (int trial = 0; trial < 20; ++trial) {
      const Configuration q = randomConfiguration(model, rng, 2.0);
      data.reset();
      const FkResult a = forwardKinematics(model, data, q);
      ASSERT_EQ(a.status, FkStatus::Ok);
      for (double theta : {-1000.3, 1.0e4 + 0.7}) {
        Configuration qt = q;
        qt.rotation.array() += theta;
        data.reset();
        const FkResult b = forwardKinematics(model, data, qt);
        ASSERT_EQ(b.status, FkStatus::Ok);
        EXPECT_LT(((b.psi.array() - theta) - a.psi.array()).abs().maxCoeff(), 1e-9) << theta;
        const Vector3d expected = Eigen::AngleAxisd(theta, Vector3d::UnitZ()) * a.tip.translation();
        EXPECT_LT((b.tip.translation() - expected).norm(), 1e-9) << spec.name << " " << theta;
        EXPECT_NEAR(b.stability_margin, a.stability_margin, 1e-8);
      }
    }
  }
}

// Right behaviour: turning the wire of the seed at full overlap through 20 full turns relative
// to the tube, the robot snaps at every fold of the increasing branch, D_alpha* + 2 pi k
// (the branch structure of the reduced equation is 2 pi periodic), so it snaps
// floor((R - D_alpha*) / 2 pi) + 1 times over a relative rotation R, each snap at its closed-form
// angle; the final state is a stable root of the reduced equation.
TEST(StabilitySuite, TwentyTurnsOfWindupSnapAtEveryClosedFormFold) {
  const RobotModel model(seedPrototypeSpec());
  Configuration q0 = seedFullOverlap();
  const TwoTubeBifurcation b = twoTubeBifurcation(model, q0);
  ASSERT_TRUE(b.snap_relative_rotation.has_value());
  const double star = *b.snap_relative_rotation;
  const double R = 40.0 * kPi + 0.5;  // 20 turns, not on a fold
  const int expected = static_cast<int>(std::floor((R - star) / (2.0 * kPi))) + 1;
  ASSERT_GT(std::abs(std::remainder(R - star, 2.0 * kPi)), 0.1);
  Configuration q1 = q0;
  q1.rotation << 0.0, -R;
  PathFollowOptions options;
  options.samples = 2000;
  const PathResult path = followPath(model, q0, std::nullopt, q1, options);
  ASSERT_EQ(path.status, PathStatus::Completed) << path.message;
  ASSERT_EQ(static_cast<int>(path.snaps.size()), expected);
  for (std::size_t k = 0; k < path.snaps.size(); ++k) {
    const SnapEvent& s = path.snaps[k];
    const double d_alpha = s.at.rotation(0) - s.at.rotation(1);
    EXPECT_NEAR(d_alpha, star + 2.0 * kPi * static_cast<double>(k), 1e-6) << "snap " << k;
    EXPECT_LT(s.margin_before, 1e-3);
  }
  EXPECT_NEAR(reducedResidual(q1, path.final_psi, b.lambda), 0.0, 1e-8 * (1.0 + b.lambda));
  EXPECT_GT(1.0 + b.lambda * std::cos(path.final_psi(0) - path.final_psi(1)), 0.0);
  KinematicsData data(model);
  data.psi = path.final_psi;
  data.has_solution = true;
  const FkResult fk = forwardKinematics(model, data, q1);
  ASSERT_EQ(fk.status, FkStatus::Ok);
  EXPECT_GT(fk.stability_margin, 0.0);
}

// Right behaviour: three tubes with the same curvature kappa over every exposed point, their
// curves all starting at s = 0 (three transitions coincide there: zero-length links) and turned
// alike, bend as one circular arc: the tip is at radius (1 - cos kappa L) / kappa from the z axis
// and height sin(kappa L) / kappa, from kappa = 0 (straight) up to kappa = 1 / (2 OD) of the
// outer tube (about 3.3 turns over L = 100 mm), and the torsion leaves psi = alpha.
TEST(StabilitySuite, ExtremeCurvatureWithCoincidentTransitionsIsACircle) {
  for (double fraction : {0.0, 1e-6, 0.01, 0.3, 1.0}) {
    const double kappa = fraction / (2.0 * 2.39e-3);
    RobotSpec s;
    s.name = "one-circle";
    s.tubes = {makeTube("outer", 2.39, 2.01, 100.0, 60.0, kappa * 1e-3),
               makeTube("middle", 1.80, 1.50, 100.0, 80.0, kappa * 1e-3),
               makeTube("inner", 1.20, 0.90, 100.0, 100.0, kappa * 1e-3)};
    const RobotModel model(s);
    Configuration q;
    q.translation = TubeVector::Constant(3, -100e-3);  // every curve starts at s = 0
    q.rotation = TubeVector::Constant(3, 0.7);
    KinematicsData data(model);
    const FkResult fk = forwardKinematics(model, data, q);
    ASSERT_EQ(fk.status, FkStatus::Ok) << fk.message;
    EXPECT_LT((fk.psi.array() - 0.7).abs().maxCoeff(), 1e-12) << fraction;
    const double L = 100e-3;
    const double radial = kappa == 0.0 ? 0.0 : (1.0 - std::cos(kappa * L)) / kappa;
    const double height = kappa == 0.0 ? L : std::sin(kappa * L) / kappa;
    const Vector3d tip = fk.tip.translation();
    EXPECT_NEAR(tip.head<2>().norm(), radial, 1e-12) << fraction;
    EXPECT_NEAR(tip.z(), height, 1e-12) << fraction;
  }
}

// ---------------------------------------------------------------------------------------------
// Near a snap: the fold's normal form.

// Right behaviour: a snap is a saddle-node fold, so at a distance eps before it (in relative
// rotation) the stability margin vanishes like sqrt(eps) and the equilibrium's sensitivity
// dpsi/dalpha (the Jacobian's torsion part, nearly singular) grows like 1/sqrt(eps): two decades
// of eps change them by one decade each. The robot is still on its branch (no snap reported) at
// eps = 1e-7 rad, and snaps once at eps = -1e-7.
TEST(StabilitySuite, NearASnapTheMarginFollowsTheFoldsSquareRoot) {
  const RobotModel model(seedPrototypeSpec());
  const Configuration pose = seedFullOverlap();
  const double star = *twoTubeBifurcation(model, pose).snap_relative_rotation;
  std::vector<double> margins, sensitivities;
  for (double eps : {1e-3, 1e-5, 1e-7}) {
    Configuration q = pose;
    q.rotation << 0.0, -(star - eps);
    const PathResult path = turnFromRest(model, q);
    ASSERT_EQ(path.status, PathStatus::Completed) << path.message;
    ASSERT_TRUE(path.snaps.empty()) << eps;
    KinematicsData data(model);
    data.psi = path.final_psi;
    data.has_solution = true;
    const FkResult fk = forwardKinematics(model, data, q);
    ASSERT_EQ(fk.status, FkStatus::Ok);
    EXPECT_GT(fk.stability_margin, 0.0) << eps;
    margins.push_back(fk.stability_margin);
    Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, 0, kMaxTubes, 2 * kMaxTubes> dpsi;
    ASSERT_TRUE(equilibriumJacobian(model, data, dpsi));
    ASSERT_TRUE(dpsi.allFinite());
    sensitivities.push_back(dpsi.cwiseAbs().maxCoeff());
  }
  for (std::size_t k = 1; k < margins.size(); ++k) {
    EXPECT_NEAR(margins[k - 1] / margins[k], 10.0, 0.5) << k;
    EXPECT_NEAR(sensitivities[k] / sensitivities[k - 1], 10.0, 0.5) << k;
  }
  Configuration past = pose;
  past.rotation << 0.0, -(star + 1e-7);
  EXPECT_EQ(turnFromRest(model, past).snaps.size(), 1u);
}

// Right behaviour: just above the cessation overlap (lambda = 1.004: tube fully out, wire at
// -62.5 mm, 29.8 mm of curved overlap) the fold is shallow but still a snap: turning the wire
// from rest to a relative rotation of 250 degrees must report exactly one snap, at the closed
// form arccos(-1/lambda) + sqrt(lambda^2 - 1) = 180.013 degrees.
// (The continuation once stepped over this fold: the corrector landed in the other minimum
// close to its prediction. It now checks steps near a fold backwards.)
TEST(StabilitySuite, AShallowSnapNearTheCessationOverlapIsReported) {
  const RobotModel model(seedPrototypeSpec());
  Configuration q;
  q.translation.resize(2);
  q.translation << 0.0, -62.5e-3;
  q.rotation = TubeVector::Zero(2);
  const TwoTubeBifurcation b = twoTubeBifurcation(model, q);
  ASSERT_GT(b.lambda, 1.0);
  ASSERT_LT(b.lambda, 1.01);
  ASSERT_TRUE(b.snap_relative_rotation.has_value());
  const double star = *b.snap_relative_rotation;
  q.rotation << 0.0, -star + 1e-3;
  EXPECT_TRUE(turnFromRest(model, q).snaps.empty());
  q.rotation << 0.0, -250.0 * kDeg;
  const PathResult path = turnFromRest(model, q);
  ASSERT_EQ(path.status, PathStatus::Completed) << path.message;
  ASSERT_EQ(path.snaps.size(), 1u);
  const SnapEvent& s = path.snaps[0];
  EXPECT_NEAR(s.at.rotation(0) - s.at.rotation(1), star, 1e-6);
}

// Right behaviour: closer still to the cessation overlap (lambda = 1.0006: tube fully in at
// -93.5 mm, wire at -155.9 mm) the bistable window is about 0.0015 deg wide, far narrower than
// the samples of a coarse sweep (2.3 deg at 100 over 230 deg): only the old branch exists at one
// sample, only the new one at the next, so the reverse check alone never sees the fold. The
// continuation limits its steps as the margin falls towards a fold, and every sampling reports
// the one snap at the closed form.
TEST(StabilitySuite, AFoldNarrowerThanTheSampleSpacingIsReported) {
  const RobotModel model(seedPrototypeSpec());
  Configuration q;
  q.translation.resize(2);
  q.translation << -93.5e-3, -155.9e-3;
  q.rotation = TubeVector::Zero(2);
  const TwoTubeBifurcation b = twoTubeBifurcation(model, q);
  ASSERT_GT(b.lambda, 1.0);
  ASSERT_LT(b.lambda, 1.001);
  ASSERT_TRUE(b.snap_relative_rotation.has_value());
  Configuration end = q;
  end.rotation << 230.0 * kDeg, 0.0;
  for (int samples : {10, 100, 400, 1000}) {
    PathFollowOptions o;
    o.samples = samples;
    const PathResult path = followPath(model, q, TubeVector(TubeVector::Zero(2)), end, o);
    ASSERT_EQ(path.status, PathStatus::Completed) << samples << ": " << path.message;
    ASSERT_EQ(path.snaps.size(), 1u) << samples << " samples";
    const SnapEvent& s = path.snaps[0];
    EXPECT_NEAR(s.at.rotation(0) - s.at.rotation(1), *b.snap_relative_rotation, 1e-6) << samples;
  }
}

// ---------------------------------------------------------------------------------------------
// Singular Jacobians and the workspace boundary.

Configuration retracted(const RobotModel& model) {
  Configuration q;
  q.translation.resize(model.tubeCount());
  q.rotation = TubeVector::Zero(model.tubeCount());
  for (int i = 0; i < model.tubeCount(); ++i) q.translation(i) = -model.tube(i).length;
  return q;
}

// Right behaviour: fully retracted, no tube is outside, so turning a tube does not move the
// tip: the rotation columns of the tip Jacobian are zero and its position part has rank at most
// 1 (a translation can only move the tip along z). Damped least squares must still leave this
// singular seed and reach a target in front of it on the seed's branch, inside the joint limits.
TEST(StabilitySuite, IkLeavesTheSingularRetractedSeed) {
  const RobotModel model(threeTubeSpec());
  const Configuration seed = retracted(model);
  ASSERT_TRUE(model.checkLimits(seed).ok) << model.checkLimits(seed).message;
  KinematicsData data(model);
  ASSERT_EQ(forwardKinematics(model, data, seed).status, FkStatus::Ok);
  Jacobian J;
  ASSERT_TRUE(tipJacobian(model, data, Frame::Base, J));
  const Eigen::MatrixXd Jp = J.topRows(3);
  for (int i = 0; i < model.tubeCount(); ++i) {
    EXPECT_LT(Jp.col(2 * i + 1).norm(), 1e-12) << "rotation column of tube " << i;
  }
  Eigen::JacobiSVD<Eigen::MatrixXd> svd(Jp);
  // Rank at most 1 (0 when, as here, the tip sits at the base and nothing is out to push).
  EXPECT_LE(svd.singularValues()(1), 1e-12 * std::max(1.0, svd.singularValues()(0)));
  // A target reached from the seed by a straight, snap-free joint motion.
  Configuration goal = seed;
  goal.translation << -110e-3, -180e-3, -240e-3;
  goal.rotation << 0.4, -0.8, 1.2;
  const PathResult path = followPath(model, seed, std::nullopt, goal);
  ASSERT_EQ(path.status, PathStatus::Completed);
  ASSERT_TRUE(path.snaps.empty());
  data.psi = path.final_psi;
  data.has_solution = true;
  const Vector3d target = forwardKinematics(model, data, goal).tip.translation();
  IkTarget t;
  t.position = target;
  IkOptions options;
  options.time_budget = 1.0;  // a known answer, not a timing
  const IkResult r = solveIk(model, t, seed, std::nullopt, options);
  ASSERT_EQ(r.status, IkStatus::Converged) << r.message;
  EXPECT_LE(r.position_error, 1e-6);
  EXPECT_TRUE(model.checkLimits(r.q).ok);
  EXPECT_TRUE(r.q.translation.allFinite() && r.q.rotation.allFinite());
}

// Right behaviour: a target on the workspace boundary (the tip of the fully extended robot,
// where the translation limits are active) is reached to the tolerance inside the limits; a
// target beyond any reach (on the axis, further than the innermost tube's end can be) is
// reported NotConverged with the closest tip found, finite, inside the limits, and its position
// error at least the gap that no configuration can close.
TEST(StabilitySuite, TargetsOnAndBeyondTheWorkspaceBoundary) {
  const RobotModel model(threeTubeSpec());
  const IkSolver solver(model);
  Configuration mid = model.midConfiguration();
  const PathResult rest = turnFromRest(model, mid);
  ASSERT_TRUE(rest.snaps.empty());
  Configuration extended = mid;
  extended.translation.setZero();  // every tube fully pushed out: on the limits
  extended.rotation.setZero();
  ASSERT_TRUE(model.checkLimits(extended).ok);
  const PathResult out = followPath(model, mid, rest.final_psi, extended);
  ASSERT_TRUE(out.snaps.empty());
  KinematicsData data(model);
  data.psi = out.final_psi;
  data.has_solution = true;
  const Vector3d boundary = forwardKinematics(model, data, extended).tip.translation();
  IkTarget on_target;
  on_target.position = boundary;
  const IkResult on = solver.solve(on_target, mid, rest.final_psi);
  EXPECT_EQ(on.status, IkStatus::Converged) << on.message;
  EXPECT_LE(on.position_error, 1e-6);
  EXPECT_TRUE(model.checkLimits(on.q).ok);

  double reach = 0.0;  // the innermost end is at most at arc length max(p_i + length_i) = length
  for (int i = 0; i < model.tubeCount(); ++i) reach = std::max(reach, model.tube(i).length);
  const Vector3d far(0.0, 0.0, reach + 0.05);
  IkTarget far_target;
  far_target.position = far;
  const IkResult beyond = solver.solve(far_target, mid, rest.final_psi);
  EXPECT_EQ(beyond.status, IkStatus::NotConverged);
  EXPECT_TRUE(model.checkLimits(beyond.q).ok);
  EXPECT_TRUE(beyond.tip.translation().allFinite());
  EXPECT_GE(beyond.position_error, 0.05 - 1e-12);
  EXPECT_NEAR(beyond.position_error, (beyond.tip.translation() - far).norm(), 1e-12);
}

// ---------------------------------------------------------------------------------------------
// Scenes at the limits. A straight robot (the three-tube robot with its curvatures set to 0)
// lies on the base z axis, so its capsules are exact (no sagitta) and every clearance has a
// closed form: the distance to the axis minus the outer radius of the outermost tube there.

struct StraightRobot {
  RobotModel model;
  KinematicsData data;
  env::CapsuleChain chain;
  // Exposed: outer tube over [0, 50] mm (radius 1.195 mm), middle over [50, 70] (0.9 mm),
  // inner over [70, 90] (0.6 mm).
  StraightRobot() : model(spec()), data(model) {
    Configuration q;
    q.translation.resize(3);
    q.translation << -110e-3, -170e-3, -220e-3;
    q.rotation = TubeVector::Zero(3);
    EXPECT_EQ(forwardKinematics(model, data, q).status, FkStatus::Ok);
    chain = env::sweptBackbone(model, data, 2e-3);
  }
  static RobotSpec spec() {
    RobotSpec s = threeTubeSpec();
    for (TubeSpec& t : s.tubes) t.sections[1].curvature = 0.0;
    return s;
  }
};

// Right behaviour: against a single occupied voxel the clearance is the distance from the
// robot's axis to the voxel's cube minus the radius of the tube beside it; a voxel that cuts
// into the tube is a collision.
TEST(StabilitySuite, OneVoxelOctreeAgainstTheRobotsBackbone) {
  StraightRobot robot;
  ASSERT_NEAR(robot.chain.max_error, 0.0, 1e-15);
  const Eigen::Isometry3d I = Eigen::Isometry3d::Identity();
  env::OctreeLoadOptions options;
  options.resolution = 1e-3;
  struct Case {
    Vector3d point;
    double radius;  // of the tube beside the voxel
  };
  for (const Case& c :
       {Case{Vector3d(3.5e-3, 0, 25e-3), 1.195e-3}, Case{Vector3d(-2.5e-3, 0, 60.5e-3), 0.9e-3},
        Case{Vector3d(0, 4.5e-3, 80.5e-3), 0.6e-3}}) {
    const env::OctreeObstacle voxel = env::OctreeObstacle::fromPoints({c.point}, options);
    ASSERT_EQ(voxel.occupiedVoxels(), 1u);
    const Vector3d lo = voxel.occupiedMin(), hi = voxel.occupiedMax();
    // The cube's nearest face to the z axis (the voxel lies off the axis along x or y).
    const double dx = std::max({lo.x(), -hi.x(), 0.0}), dy = std::max({lo.y(), -hi.y(), 0.0});
    const double expected = std::hypot(dx, dy) - c.radius;
    env::CollisionChecker checker({}, {&voxel});
    EXPECT_FALSE(checker.collides(robot.chain, I));
    const env::ClearanceResult r = checker.clearance(robot.chain, I);
    EXPECT_FALSE(r.in_collision);
    EXPECT_NEAR(r.clearance, expected, 1e-9) << c.point.transpose();
    EXPECT_GE(r.closest_arc_length, lo.z() - 1e-9);
    EXPECT_LE(r.closest_arc_length, hi.z() + 1e-9);
  }
  const env::OctreeObstacle inside =
      env::OctreeObstacle::fromPoints({Vector3d(0.5e-3, 0.5e-3, 30.5e-3)}, options);
  env::CollisionChecker checker({}, {&inside});
  EXPECT_TRUE(checker.collides(robot.chain, I));
  EXPECT_TRUE(checker.clearance(robot.chain, I).in_collision);
}

// Right behaviour: a mesh of one triangle is a valid obstacle; facing the robot from a plane
// x = d it is at clearance d - r; moved through the tube it is a collision.
TEST(StabilitySuite, OneTriangleMesh) {
  StraightRobot robot;
  const Eigen::Isometry3d I = Eigen::Isometry3d::Identity();
  for (double d : {2e-3, 5e-3}) {
    env::TriangleMesh tri;
    tri.vertices = {Vector3d(d, -10e-3, 10e-3), Vector3d(d, 10e-3, 10e-3), Vector3d(d, 0.0, 40e-3)};
    tri.triangles = {{0, 1, 2}};
    const env::MeshObstacle obstacle(tri, "one triangle");
    env::CollisionChecker checker({&obstacle});
    EXPECT_FALSE(checker.collides(robot.chain, I));
    const env::ClearanceResult r = checker.clearance(robot.chain, I);
    EXPECT_NEAR(r.clearance, d - 1.195e-3, 1e-9) << d;
    EXPECT_NEAR(r.point_on_obstacle.x(), d, 1e-9);
  }
  env::TriangleMesh cut;
  cut.vertices = {Vector3d(-10e-3, 0.5e-3, 20e-3), Vector3d(10e-3, 0.5e-3, 20e-3),
                  Vector3d(0.0, 0.5e-3, 40e-3)};
  cut.triangles = {{0, 1, 2}};
  const env::MeshObstacle obstacle(cut, "one triangle through the tube");
  env::CollisionChecker checker({&obstacle});
  EXPECT_TRUE(checker.collides(robot.chain, I));
  const env::ClearanceResult r = checker.clearance(robot.chain, I);
  EXPECT_TRUE(r.in_collision);
  EXPECT_FALSE(r.contacts.empty());
}

void writeBinaryStl(const env::TriangleMesh& mesh, double unit, const fs::path& path) {
  std::ofstream out(path, std::ios::binary);
  ASSERT_TRUE(out) << path;
  char header[80] = "cannula stability suite";
  out.write(header, 80);
  const auto count = static_cast<std::uint32_t>(mesh.triangles.size());
  out.write(reinterpret_cast<const char*>(&count), 4);
  for (const std::array<int, 3>& t : mesh.triangles) {
    float values[12] = {0, 0, 0};  // normal left 0: readers recompute it
    for (int k = 0; k < 3; ++k) {
      for (int c = 0; c < 3; ++c) {
        values[3 + 3 * k + c] = static_cast<float>(mesh.vertices[t[k]](c) / unit);
      }
    }
    out.write(reinterpret_cast<const char*>(values), sizeof(values));
    const std::uint16_t attributes = 0;
    out.write(reinterpret_cast<const char*>(&attributes), 2);
  }
  ASSERT_TRUE(out.good());
}

// Right behaviour: a million-triangle lumen (a cylinder of radius 5 mm, 1000 vertices around,
// 500 rings, written as binary STL in millimetres and read back through loadMesh) loads whole,
// welded to its 1000 x 501 vertices, and the clearance of the robot inside it is the closed form
// of the inscribed polygon: apothem R cos(pi / 1000) minus the tube radius, minus the offset
// when the base is moved towards a face (float rounding of the STL: under 1e-9 m).
TEST(StabilitySuite, MillionTriangleMesh) {
  constexpr int kSegments = 1000, kRings = 500;
  constexpr double kRadius = 5e-3;
  const fs::path dir = fs::temp_directory_path() / "cannula_stability_suite";
  fs::create_directories(dir);
  const fs::path file = dir / "million.stl";
  writeBinaryStl(env::cylinderMesh(kRadius, 120e-3, kSegments, kRings, false), kMm, file);
  env::MeshLoadOptions options;
  options.metres_per_unit = kMm;
  env::MeshInfo info;
  env::TriangleMesh mesh = env::loadMesh(file.string(), options, &info);
  fs::remove_all(dir);
  EXPECT_EQ(info.triangles, 1000000u);
  EXPECT_EQ(mesh.triangles.size(), 1000000u);
  EXPECT_EQ(info.vertices, static_cast<std::size_t>(kSegments) * (kRings + 1));
  EXPECT_EQ(info.degenerate_dropped, 0u);
  const env::MeshObstacle lumen(std::move(mesh), "million");
  env::CollisionChecker checker({&lumen});
  StraightRobot robot;
  const double apothem = kRadius * std::cos(kPi / kSegments);
  // Face k's middle is at angle (2 k + 1) pi / N.
  const Vector3d face(std::cos(kPi / kSegments), std::sin(kPi / kSegments), 0.0);
  for (double offset : {0.0, 1e-3, 3e-3}) {
    Eigen::Isometry3d pose = Eigen::Isometry3d::Identity();
    pose.translation() = offset * face + Vector3d(0, 0, 5e-3);
    EXPECT_FALSE(checker.collides(robot.chain, pose)) << offset;
    const env::ClearanceResult r = checker.clearance(robot.chain, pose);
    EXPECT_FALSE(r.in_collision);
    EXPECT_NEAR(r.clearance, apothem - offset - 1.195e-3, 1e-9) << offset;
  }
  Eigen::Isometry3d touching = Eigen::Isometry3d::Identity();
  touching.translation() = 4e-3 * face + Vector3d(0, 0, 5e-3);  // 4 + 1.195 > 5 mm
  EXPECT_TRUE(checker.collides(robot.chain, touching));
}

}  // namespace
}  // namespace cannula::test

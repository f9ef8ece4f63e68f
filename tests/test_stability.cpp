#include <algorithm>
#include <cmath>

#include "test_helpers.hpp"

namespace cannula::test {
namespace {

double relative(const Configuration& q) { return q.rotation[0] - q.rotation[1]; }

// The numerical snap of a sweep lands on the closed-form snap angle (docs/model.md section 5).
TEST(Snapping, SweepFindsTheClosedFormSnapAngle) {
  const RobotModel model(seedPrototypeSpec());
  for (const Configuration& pose :
       {fullOverlap(), seedPose(20.0, 72.3, 12.7), seedPose(30.0, 62.3, 22.7)}) {
    const TwoTubeBifurcation b = twoTubeBifurcation(model, pose);
    ASSERT_TRUE(b.snap_relative_rotation.has_value()) << "lambda " << b.lambda;
    Configuration end = pose;
    end.rotation << 0.0, -2.0 * kPi;  // turn the wire a full turn
    const PathResult path = followPath(model, pose, std::nullopt, end);
    ASSERT_EQ(path.status, PathStatus::Completed);
    ASSERT_GE(path.snaps.size(), 1u);
    const SnapEvent& snap = path.snaps.front();
    EXPECT_NEAR(relative(snap.at), *b.snap_relative_rotation, 0.1 * kDeg);
    EXPECT_NEAR(relative(snap.at), *b.snap_relative_rotation, 1e-3 * kDeg);
    // The Hessian is singular there: c1 c2 + (c1 + c2) W cos(psi1 - psi2) = 0.
    const double c1 = model.tube(0).transmission_stiffness;
    const double c2 = model.tube(1).transmission_stiffness;
    const double dpsi = snap.psi_before[0] - snap.psi_before[1];
    EXPECT_NEAR((c1 * c2 + (c1 + c2) * b.interaction_weight * std::cos(dpsi)) / (c1 * c2), 0.0,
                1e-3);
    EXPECT_NEAR(dpsi, *b.snap_relative_angle, 0.02);
    EXPECT_LT(snap.margin_before, 1e-3);
    // It lands in a stable minimum far from where it was.
    Configuration after = snap.at;
    std::vector<Link> links;
    computeLinks(model, after.translation, links);
    TorsionProblem p;
    buildTorsionProblem(model, links, after.rotation, p);
    EXPECT_GT(stabilityMargin(p, snap.psi_after), 0.0);
    EXPECT_GT((snap.psi_after - snap.psi_before).cwiseAbs().maxCoeff(), 0.5);
  }
}

TEST(Snapping, SnapAngleIsBeyondHalfATurn) {
  for (double lambda : {1.0 + 1e-6, 1.5, 3.0, 30.0}) {
    const auto a = snapRelativeRotation(lambda);
    ASSERT_TRUE(a.has_value());
    EXPECT_GT(*a, kPi);
  }
  EXPECT_FALSE(snapRelativeRotation(1.0).has_value());
  EXPECT_FALSE(snapRelativeRotation(-1.0).has_value());
  EXPECT_FALSE(snapRelativeRotation(-0.5).has_value());
  // Opposite curvatures: the |lambda| case half a turn earlier.
  ASSERT_TRUE(snapRelativeRotation(-2.0).has_value());
  EXPECT_NEAR(*snapRelativeRotation(-2.0), *snapRelativeRotation(2.0) - kPi, 1e-15);
}

// Curvatures of opposite signs (lambda < -1): the robot snaps half a turn earlier in the
// direction its rest minimum folds, and half a turn later the other way; a sweep finds both.
TEST(Snapping, OppositeCurvaturesSnapHalfATurnFromTheClosedForm) {
  RobotSpec spec = seedPrototypeSpec();
  for (Section& c : spec.tubes[1].sections) c.curvature = -c.curvature;
  const RobotModel model(spec);
  const Configuration pose = fullOverlap();
  const TwoTubeBifurcation b = twoTubeBifurcation(model, pose);
  ASSERT_LT(b.lambda, -1.0);
  ASSERT_TRUE(b.snap_relative_rotation.has_value());
  const double c1 = model.tube(0).transmission_stiffness;
  const double c2 = model.tube(1).transmission_stiffness;
  std::vector<double> first;
  for (double turn : {-4.0 * kPi, 4.0 * kPi}) {  // the wire two turns either way
    Configuration end = pose;
    end.rotation << 0.0, turn;
    const PathResult path = followPath(model, pose, turnFromRest(model, pose).final_psi, end);
    ASSERT_EQ(path.status, PathStatus::Completed);
    ASSERT_GE(path.snaps.size(), 1u);
    const SnapEvent& snap = path.snaps.front();
    first.push_back(std::abs(relative(snap.at)));
    // The Hessian is singular there, and the fold's D_psi is the closed form's up to sign.
    const double dpsi = snap.psi_before[0] - snap.psi_before[1];
    EXPECT_NEAR((c1 * c2 + (c1 + c2) * b.interaction_weight * std::cos(dpsi)) / (c1 * c2), 0.0,
                1e-3);
    EXPECT_NEAR(std::abs(std::remainder(dpsi, 2.0 * kPi)), std::abs(*b.snap_relative_angle), 0.02);
  }
  std::sort(first.begin(), first.end());
  EXPECT_NEAR(first[0], *b.snap_relative_rotation, 1e-3 * kDeg);
  EXPECT_NEAR(first[1], *b.snap_relative_rotation + 2.0 * kPi, 1e-3 * kDeg);
}

TEST(Snapping, NoSnapBelowTheCessationOverlap) {
  const RobotModel model(seedPrototypeSpec());
  const TwoTubeBifurcation full = twoTubeBifurcation(model, fullOverlap());
  // The seed: bifurcation stops once the curved overlap is short enough (a few cm).
  EXPECT_GT(full.cessation_overlap, 0.01);
  EXPECT_LT(full.cessation_overlap, 0.05);
  // beta does not depend on the overlap; lambda = |beta| l.
  const TwoTubeBifurcation part = twoTubeBifurcation(model, partialOverlap());
  EXPECT_NEAR(part.beta, full.beta, 1e-9 * std::abs(full.beta));
  EXPECT_NEAR(part.lambda, std::abs(part.beta) * 44.3e-3, 1e-12);
  // An overlap 1 mm below the cessation overlap: lambda < 1, no snap in two full turns.
  const double l_mm = full.cessation_overlap * 1e3 - 1.0;
  const Configuration pose = seedPose(92.3 - l_mm, l_mm, 85.0 - l_mm);
  const TwoTubeBifurcation b = twoTubeBifurcation(model, pose);
  EXPECT_LT(b.lambda, 1.0);
  EXPECT_FALSE(b.snap_relative_rotation.has_value());
  Configuration end = pose;
  end.rotation << 0.0, -4.0 * kPi;
  const PathResult path = followPath(model, pose, std::nullopt, end);
  ASSERT_EQ(path.status, PathStatus::Completed);
  EXPECT_TRUE(path.snaps.empty());
  // Without a snap the branch is a monotonic function: D_psi grows with D_alpha.
  for (std::size_t k = 1; k < path.samples.size(); ++k) {
    EXPECT_GT(path.samples[k].stability_margin, 0.0);
    const TubeVector& a = path.samples[k - 1].psi;
    const TubeVector& c = path.samples[k].psi;
    EXPECT_GT(c[0] - c[1], a[0] - a[1]);
  }
}

// Direction matters: turning back, the robot snaps at the mirrored angle, not where it snapped
// on the way out (hysteresis), and the state after a full loop may differ from the start.
TEST(Snapping, SnapsDependOnTheDirectionOfMotion) {
  const RobotModel model(seedPrototypeSpec());
  const Configuration pose = fullOverlap();
  const double star = *twoTubeBifurcation(model, pose).snap_relative_rotation;
  Configuration out = pose;
  out.rotation << 0.0, -1.6 * kPi;
  const PathResult go = followPath(model, pose, std::nullopt, out);
  ASSERT_EQ(go.snaps.size(), 1u);
  const PathResult back = followPath(model, out, go.final_psi, pose);
  ASSERT_EQ(back.snaps.size(), 1u);
  // Returning from relative 288 deg, the branch reached after the snap ends at 360 - star.
  EXPECT_NEAR(relative(back.snaps.front().at), 2 * kPi - star, 1e-3 * kDeg);
}

// For any number of tubes: every reported snap is a fold (margin close to 0 before it) and
// every sample is a stable equilibrium.
TEST(Snapping, ThreeTubeSweepsReportFolds) {
  const RobotModel model(threeTubeSpec());
  Configuration q;
  q.translation.resize(3);
  q.translation << -100e-3, -160e-3, -220e-3;  // all curves out and overlapping
  q.rotation = TubeVector::Zero(3);
  ASSERT_TRUE(model.checkLimits(q).ok) << model.checkLimits(q).message;
  Configuration end = q;
  end.rotation << 0.0, -2 * kPi, 2 * kPi;
  const PathResult path = followPath(model, q, std::nullopt, end);
  ASSERT_EQ(path.status, PathStatus::Completed);
  EXPECT_GE(path.snaps.size(), 1u);
  for (const SnapEvent& s : path.snaps) EXPECT_LT(s.margin_before, 1e-3);
  for (const PathSample& s : path.samples) EXPECT_GT(s.stability_margin, 0.0);
}

// Landscape minima are exactly the stable roots of D_alpha = D_psi + lambda sin(D_psi).
TEST(Landscape, CountsTheStableEquilibriaOfTheReducedEquation) {
  const RobotModel model(seedPrototypeSpec());
  const Configuration pose = partialOverlap();
  const double lambda = twoTubeBifurcation(model, pose).lambda;
  for (double rel_deg : {120.0, 160.0, 180.0, 240.0}) {
    Configuration q = pose;
    q.rotation << 0.0, -rel_deg * kDeg;
    const EnergyLandscape land = energyLandscape(model, q, 181, kPi);
    EXPECT_EQ(land.energy.size(), 181u * 181u);
    int stable_roots = 0;
    const double da = rel_deg * kDeg;
    const int samples = 200000;
    auto f = [&](double x) { return x + lambda * std::sin(x) - da; };
    for (int k = 0; k < samples; ++k) {
      const double x0 = da - lambda - 1 + (2 * lambda + 2) * k / samples;
      const double x1 = da - lambda - 1 + (2 * lambda + 2) * (k + 1) / samples;
      if (f(x0) < 0 && f(x1) >= 0) ++stable_roots;  // increasing crossing: 1 + lambda cos > 0
    }
    EXPECT_EQ(static_cast<int>(land.minima.size()), stable_roots) << rel_deg << " deg";
    for (const LandscapeMinimum& m : land.minima) {
      EXPECT_GT(m.stability_margin, 0.0);
      const double dpsi = m.psi[0] - m.psi[1];
      EXPECT_NEAR(dpsi + lambda * std::sin(dpsi), da, 1e-9);
    }
  }
}

TEST(Landscape, RefusesBadArguments) {
  const RobotModel model(seedPrototypeSpec());
  EXPECT_THROW(energyLandscape(model, fullOverlap(), 2, 1.0), Error);
  EXPECT_THROW(energyLandscape(model, fullOverlap(), 10, -1.0), Error);
  // The widest window is 10 turns either side: its edge is taken and every energy on it is
  // finite; beyond it (and at 1e300 rad, where the energy overflowed to inf) it is refused.
  const EnergyLandscape widest = energyLandscape(model, fullOverlap(), 5, kMaxLandscapeHalfRange);
  for (double e : widest.energy) EXPECT_TRUE(std::isfinite(e));
  EXPECT_THROW(
      energyLandscape(model, fullOverlap(), 5, std::nextafter(kMaxLandscapeHalfRange, 1e9)), Error);
  EXPECT_THROW(energyLandscape(model, fullOverlap(), 5, 1e300), Error);
  EXPECT_THROW(energyLandscape(RobotModel(threeTubeSpec()), Configuration{}, 10, 1.0), Error);
}

}  // namespace
}  // namespace cannula::test

#include "test_helpers.hpp"

namespace cannula::test {
namespace {

TorsionProblem problemAt(const RobotModel& model, const Configuration& q) {
  std::vector<Link> links;
  computeLinks(model, q.translation, links);
  TorsionProblem p;
  buildTorsionProblem(model, links, q.rotation, p);
  return p;
}

// The interaction weight of docs/model.md section 3 computed directly from the tube data:
// W = l c3 with c3 = k1 k2 kappa1 kappa2 / (k1 + k2), l the curved overlap.
double seedInteractionWeight(const RobotModel& m, double overlap) {
  const double k1 = m.tube(0).bending_stiffness, k2 = m.tube(1).bending_stiffness;
  return overlap * k1 * k2 * 9.9 * 13.8 / (k1 + k2);
}

TEST(Energy, InteractionWeightMatchesTheSeedFormula) {
  const RobotModel model(seedPrototypeSpec());
  const TorsionProblem p = problemAt(model, fullOverlap());
  EXPECT_NEAR(p.W(0, 1), seedInteractionWeight(model, 82.3e-3), 1e-12 * p.W(0, 1));
  const double G = 58e9 / 2.7, I1 = kPi / 64 * (std::pow(2.39e-3, 4) - std::pow(2.01e-3, 4));
  EXPECT_NEAR(p.c[0], G * 2 * I1 / 93.5e-3, 1e-9 * p.c[0]);
}

TEST(Energy, GradientAndHessianMatchFiniteDifferences) {
  for (const RobotSpec& spec : {seedPrototypeSpec(), threeTubeSpec()}) {
    const RobotModel model(spec);
    std::mt19937_64 rng(11);
    std::uniform_real_distribution<double> angle(-4.0, 4.0);
    for (int trial = 0; trial < 100; ++trial) {
      const Configuration q = randomConfiguration(model, rng, 6.0);
      const TorsionProblem p = problemAt(model, q);
      TubeVector psi = q.rotation;
      for (int i = 0; i < psi.size(); ++i) psi[i] += angle(rng);
      const TubeVector g = gradient(p, psi);
      const TubeMatrix h = hessian(p, psi);
      const double h_step = 1e-6;
      TubeVector g_fd(psi.size());
      TubeMatrix h_fd(psi.size(), psi.size());
      for (int i = 0; i < psi.size(); ++i) {
        TubeVector e = TubeVector::Zero(psi.size());
        e[i] = h_step;
        // energyChange is cancellation-free, so central differences are accurate here.
        g_fd[i] = (energyChange(p, psi, e) - energyChange(p, psi, -e)) / (2 * h_step);
        h_fd.col(i) = (gradient(p, psi + e) - gradient(p, psi - e)) / (2 * h_step);
      }
      const double scale = p.c.maxCoeff() * 10.0;
      EXPECT_TRUE(near(g, g_fd, 1e-8 * scale));
      EXPECT_TRUE(near(h, h_fd, 1e-7 * scale));
      EXPECT_TRUE(near(h, h.transpose(), 0.0));
      // energyChange agrees with the difference of energies where no cancellation bites.
      const TubeVector step = TubeVector::Constant(psi.size(), 0.3);
      EXPECT_NEAR(energyChange(p, psi, step), energy(p, psi + step) - energy(p, psi),
                  1e-9 * std::abs(energy(p, psi)) + 1e-15);
    }
  }
}

TEST(Equilibrium, NewtonReturnsAStableCriticalPoint) {
  for (const RobotSpec& spec : {seedPrototypeSpec(), threeTubeSpec()}) {
    const RobotModel model(spec);
    std::mt19937_64 rng(3);
    for (int trial = 0; trial < 300; ++trial) {
      const Configuration q = randomConfiguration(model, rng, 10.0);
      const TorsionProblem p = problemAt(model, q);
      const SolveResult r = solveEquilibrium(p, q.rotation);
      ASSERT_EQ(r.status, SolveStatus::Converged);
      const TubeVector g = gradient(p, r.psi);
      EXPECT_LT(g.cwiseAbs().maxCoeff(), 1e-12 * p.c.maxCoeff());
      EXPECT_GT(stabilityMargin(p, r.psi), 0.0);
      EXPECT_LE(stabilityMargin(p, r.psi), 1.0);
    }
  }
}

// At alpha = (pi, 0) the symmetric state psi = (pi, 0) is a critical point; at full overlap
// (lambda > 1) it is a saddle. Started exactly there the solver must leave it for a minimum.
TEST(Equilibrium, NeverReturnsASaddle) {
  const RobotModel model(seedPrototypeSpec());
  Configuration q = fullOverlap();
  q.rotation << kPi, 0.0;
  const TorsionProblem p = problemAt(model, q);
  TubeVector saddle(2);
  saddle << kPi, 0.0;
  EXPECT_LT(gradient(p, saddle).cwiseAbs().maxCoeff(), 1e-12);
  EXPECT_LT(stabilityMargin(p, saddle), 0.0);
  const SolveResult r = solveEquilibrium(p, saddle);
  ASSERT_EQ(r.status, SolveStatus::Converged);
  EXPECT_GT(stabilityMargin(p, r.psi), 0.0);
  EXPECT_GT(std::abs(r.psi[0] - r.psi[1] - kPi), 0.1);
  // Same from the maximum-like point where every tube is turned half a turn against the other.
  TubeVector top(2);
  top << kPi, 0.0;
  const SolveResult r2 = solveEquilibrium(p, top + TubeVector::Constant(2, 1e-9));
  EXPECT_GT(stabilityMargin(p, r2.psi), 0.0);
}

// docs/model.md section 3: psi_1 - alpha_1 = l b1 sin(alpha_2 + b2 alpha_1 - (1 + b2) psi_1) and
// psi_2 = alpha_2 + b2 (alpha_1 - psi_1), with b1 = c3 / c1 and b2 = c1 / c2 from the tube data.
TEST(Equilibrium, TwoTubeSolutionSatisfiesTheReducedEquation) {
  const RobotModel model(seedPrototypeSpec());
  const double c1 = model.tube(0).torsional_stiffness / 93.5e-3;
  const double c2 = model.tube(1).torsional_stiffness / 218.5e-3;
  for (const Configuration& base : {fullOverlap(), partialOverlap()}) {
    std::vector<Link> links;
    computeLinks(model, base.translation, links);
    double overlap = 0.0;
    for (const Link& l : links)
      if (l.curvature[0] != 0.0 && l.curvature[1] != 0.0) overlap += l.length;
    const double lb1 = seedInteractionWeight(model, overlap) / c1;
    const double b2 = c1 / c2;
    for (double rel_deg : {0.0, 30.0, 90.0, 150.0, 200.0}) {
      Configuration q = base;
      q.rotation << 0.4, 0.4 - rel_deg * kDeg;
      KinematicsData data(model);
      const PathResult path = turnFromRest(model, q);
      ASSERT_EQ(path.status, PathStatus::Completed);
      const TubeVector& psi = path.final_psi;
      const double a1 = q.rotation[0], a2 = q.rotation[1];
      EXPECT_NEAR(psi[0] - a1, lb1 * std::sin(a2 + b2 * a1 - (1 + b2) * psi[0]), 1e-11);
      EXPECT_NEAR(psi[1], a2 + b2 * (a1 - psi[0]), 1e-11);
    }
  }
}

TEST(Equilibrium, DefaultToleranceGivesPsiErrorBelow1e10) {
  const RobotModel model(threeTubeSpec());
  std::mt19937_64 rng(5);
  SolverOptions tight;
  tight.tolerance = 1e-15;
  tight.max_iterations = 200;
  for (int trial = 0; trial < 200; ++trial) {
    const Configuration q = randomConfiguration(model, rng, 2.0);
    const TorsionProblem p = problemAt(model, q);
    const SolveResult r = solveEquilibrium(p, q.rotation);
    const SolveResult ref = solveEquilibrium(p, r.psi, tight);
    ASSERT_EQ(ref.status, SolveStatus::Converged);
    EXPECT_LT((r.psi - ref.psi).cwiseAbs().maxCoeff(), 1e-10);
  }
}

TEST(Equilibrium, WarmStartReturnsTheMinimumItStartsIn) {
  // Two minima exist at a relative rotation of 180 degrees at full overlap: warm starts from
  // either side return the minimum on that side, not the other.
  const RobotModel model(seedPrototypeSpec());
  Configuration q = fullOverlap();
  q.rotation << 0.0, -kPi;
  const TorsionProblem p = problemAt(model, q);
  TubeVector left(2), right(2);
  left << -0.3, -kPi + 0.6;
  right << 0.3, -kPi - 0.6;
  const SolveResult a = solveEquilibrium(p, left);
  const SolveResult b = solveEquilibrium(p, right);
  ASSERT_EQ(a.status, SolveStatus::Converged);
  ASSERT_EQ(b.status, SolveStatus::Converged);
  EXPECT_GT(std::abs(a.psi[0] - b.psi[0]), 0.1);
  EXPECT_LT(a.psi[0], 0.0);
  EXPECT_GT(b.psi[0], 0.0);
}

TEST(SeedTaylor, AgreesWithNewtonForSmallStepsAndDegradesWithLargeOnes) {
  const RobotModel model(seedPrototypeSpec());
  Configuration q = partialOverlap();
  const TorsionProblem p0 = problemAt(model, q);
  TubeVector psi = solveEquilibrium(p0, q.rotation).psi;
  double previous_error = 0.0;
  for (double step_deg : {0.1, 1.0, 10.0, 40.0}) {
    Configuration q1 = q;
    q1.rotation[1] -= step_deg * kDeg;
    const TorsionProblem p1 = problemAt(model, q1);
    const SolveResult newton = solveEquilibrium(p1, psi);
    const SolveResult taylor = solveSeedTaylor(p1, psi[0]);
    ASSERT_EQ(taylor.status, SolveStatus::Converged);
    const double err = std::abs(taylor.psi[0] - newton.psi[0]);
    EXPECT_GE(err + 1e-15, previous_error);
    if (step_deg <= 1.0) {
      EXPECT_LT(err, 1e-9);
    }
    previous_error = err;
  }
  EXPECT_GT(previous_error, 1e-8);  // the truncated series is not exact for large steps
  const RobotModel three(threeTubeSpec());
  Configuration q3;
  q3.translation = TubeVector::Constant(3, -0.05);
  q3.translation << -0.05, -0.12, -0.18;
  q3.rotation = TubeVector::Zero(3);
  ASSERT_TRUE(three.checkLimits(q3).ok) << three.checkLimits(q3).message;
  EXPECT_THROW(solveSeedTaylor(problemAt(three, q3), 0.0), Error);
}

TEST(Equilibrium, TorsionlessModelIsTheStiffLimit) {
  RobotSpec rigid = threeTubeSpec();
  rigid.torsion = TorsionModel::Rigid;
  const RobotModel rigid_model(rigid);
  std::mt19937_64 rng(9);
  for (double factor : {1e4, 1e8}) {
    RobotSpec stiff = threeTubeSpec();
    for (TubeSpec& t : stiff.tubes) t.shear_modulus *= factor;
    const RobotModel stiff_model(stiff);
    KinematicsData a(rigid_model), b(stiff_model);
    for (int trial = 0; trial < 50; ++trial) {
      const Configuration q = randomConfiguration(rigid_model, rng, 3.0);
      const FkResult r = forwardKinematics(rigid_model, a, q);
      const FkResult s = forwardKinematics(stiff_model, b, q);
      ASSERT_EQ(s.status, FkStatus::Ok);
      EXPECT_EQ(r.iterations, 0);
      EXPECT_TRUE(near(r.psi, q.rotation, 0.0));
      // psi - alpha = O(1 / c): the difference shrinks with the stiffness.
      EXPECT_LT((s.psi - r.psi).cwiseAbs().maxCoeff(), 2e-3 / factor * 1e4);
      EXPECT_LT((s.tip.translation() - r.tip.translation()).norm(), 1e-3 / factor * 1e4);
    }
  }
}

}  // namespace
}  // namespace cannula::test

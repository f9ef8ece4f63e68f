#include "cannula/kinematics/equilibrium.hpp"

#include <Eigen/Cholesky>
#include <cmath>
#include <string>
#include <unsupported/Eigen/Polynomials>

#include "cannula/error.hpp"
#include "numerics.hpp"

namespace cannula::kinematics {

namespace {

struct SinCos {
  TubeVector s, c;
};

SinCos sincos(const TubeVector& psi) {
  SinCos out;
  out.s.resize(psi.size());
  out.c.resize(psi.size());
  for (Eigen::Index i = 0; i < psi.size(); ++i) {
    out.s[i] = std::sin(psi[i]);
    out.c[i] = std::cos(psi[i]);
  }
  return out;
}

double infNorm(const TubeVector& v) { return v.size() ? v.cwiseAbs().maxCoeff() : 0.0; }

}  // namespace

void buildTorsionProblem(const RobotModel& model, const std::vector<Link>& links,
                         const TubeVector& alpha, TorsionProblem& problem) {
  const int n = model.tubeCount();
  problem.c.resize(n);
  problem.W.setZero(n, n);
  problem.alpha = alpha;
  for (int i = 0; i < n; ++i) problem.c[i] = model.tube(i).transmission_stiffness;
  if (model.torsion() == TorsionModel::Rigid) return;  // every tube held; W is irrelevant
  for (const Link& link : links) {
    if (link.length <= 0.0) continue;
    const double scale = link.length / link.stiffness_sum;
    for (int i = 0; i < n; ++i) {
      const double ki = model.tube(i).bending_stiffness * link.curvature[i];
      if (ki == 0.0) continue;
      for (int k = i + 1; k < n; ++k) {
        const double kk = model.tube(k).bending_stiffness * link.curvature[k];
        if (kk == 0.0) continue;
        problem.W(i, k) += scale * ki * kk;
      }
    }
  }
  for (int i = 0; i < n; ++i)
    for (int k = i + 1; k < n; ++k) problem.W(k, i) = problem.W(i, k);
}

double energy(const TorsionProblem& problem, const TubeVector& psi) {
  const int n = problem.size();
  const SinCos sc = sincos(psi);
  double u = 0.0;
  for (int i = 0; i < n; ++i) {
    if (!problem.held(i)) {
      const double d = psi[i] - problem.alpha[i];
      u += 0.5 * problem.c[i] * d * d;
    }
    for (int k = i + 1; k < n; ++k) {
      if (problem.W(i, k) == 0.0) continue;
      u -= problem.W(i, k) * (sc.c[i] * sc.c[k] + sc.s[i] * sc.s[k]);
    }
  }
  return u;
}

double energyChange(const TorsionProblem& problem, const TubeVector& psi, const TubeVector& step) {
  const int n = problem.size();
  double du = 0.0;
  for (int i = 0; i < n; ++i) {
    if (!problem.held(i))
      du += problem.c[i] * step[i] * (psi[i] - problem.alpha[i] + 0.5 * step[i]);
    for (int k = i + 1; k < n; ++k) {
      if (problem.W(i, k) == 0.0) continue;
      const double x = psi[i] - psi[k];
      const double d = step[i] - step[k];
      // cos(x + d) - cos(x) = -2 sin(x + d/2) sin(d/2)
      du += problem.W(i, k) * 2.0 * std::sin(x + 0.5 * d) * std::sin(0.5 * d);
    }
  }
  return du;
}

namespace {

void gradientAndHessian(const TorsionProblem& problem, const TubeVector& psi, TubeVector& g,
                        TubeMatrix* h) {
  const int n = problem.size();
  const SinCos sc = sincos(psi);
  g.setZero(n);
  if (h) h->setZero(n, n);
  for (int i = 0; i < n; ++i) {
    if (!problem.held(i)) {
      g[i] += problem.c[i] * (psi[i] - problem.alpha[i]);
      if (h) (*h)(i, i) += problem.c[i];
    }
    for (int k = i + 1; k < n; ++k) {
      const double w = problem.W(i, k);
      if (w == 0.0) continue;
      const double sin_ik = sc.s[i] * sc.c[k] - sc.c[i] * sc.s[k];
      const double cos_ik = sc.c[i] * sc.c[k] + sc.s[i] * sc.s[k];
      g[i] += w * sin_ik;
      g[k] -= w * sin_ik;
      if (h) {
        (*h)(i, i) += w * cos_ik;
        (*h)(k, k) += w * cos_ik;
        (*h)(i, k) -= w * cos_ik;
        (*h)(k, i) -= w * cos_ik;
      }
    }
  }
  for (int i = 0; i < n; ++i) {
    if (!problem.held(i)) continue;
    g[i] = 0.0;
    if (h) {
      h->row(i).setZero();
      h->col(i).setZero();
      (*h)(i, i) = 1.0;
    }
  }
}

}  // namespace

TubeVector gradient(const TorsionProblem& problem, const TubeVector& psi) {
  TubeVector g;
  gradientAndHessian(problem, psi, g, nullptr);
  return g;
}

TubeMatrix hessian(const TorsionProblem& problem, const TubeVector& psi) {
  TubeVector g;
  TubeMatrix h;
  gradientAndHessian(problem, psi, g, &h);
  return h;
}

double stabilityMargin(const TorsionProblem& problem, const TubeVector& psi) {
  TubeMatrix h = hessian(problem, psi);
  const int n = problem.size();
  for (int i = 0; i < n; ++i) {
    if (problem.held(i)) continue;
    const double s = 1.0 / std::sqrt(problem.c[i]);
    h.row(i) *= s;
    h.col(i) *= s;
  }
  return std::min(1.0, detail::smallestSymmetricEigenvalue(h));
}

void requireValid(const SolverOptions& options) {
  detail::requirePositive(options.tolerance, "solver.tolerance", "angle (rad)");
  detail::requirePositive(options.max_step, "solver.max_step", "angle (rad)");
  if (options.max_iterations < 1)
    throw Error("solver.max_iterations: expected at least 1, got " +
                std::to_string(options.max_iterations));
}

SolveResult solveEquilibrium(const TorsionProblem& problem, const TubeVector& psi0,
                             const SolverOptions& options) {
  requireValid(options);
  const int n = problem.size();
  SolveResult result;
  result.psi = psi0;
  for (int i = 0; i < n; ++i)
    if (problem.held(i)) result.psi[i] = problem.alpha[i];
  TubeVector g, d;
  TubeMatrix h;
  Eigen::LLT<TubeMatrix> llt(n);
  for (int it = 1; it <= options.max_iterations; ++it) {
    result.iterations = it;
    gradientAndHessian(problem, result.psi, g, &h);
    llt.compute(h);
    bool positive_definite = llt.info() == Eigen::Success;
    if (positive_definite) {
      d = -llt.solve(g);
    } else {
      // Not a convex neighbourhood: mirror and floor the eigenvalues (a descent direction),
      // and at a critical point that is not a minimum take the most negative curvature.
      TubeVector lambda;
      TubeMatrix vectors;
      detail::symmetricEigen(h, lambda, &vectors);
      d = -detail::mirroredNewtonDirection(lambda, vectors, g);
      if (infNorm(d) < options.tolerance) {
        d = vectors.col(0) * (0.25 * options.max_step);
        if (g.dot(d) > 0.0) d = -d;
      }
    }
    const double norm = infNorm(d);
    if (!std::isfinite(norm)) break;
    if (norm > options.max_step) d *= options.max_step / norm;
    // The tolerance cannot go below the spacing of doubles at the size of psi (large windups).
    const double reachable = std::max(options.tolerance, 4e-16 * infNorm(result.psi));
    if (positive_definite && norm < reachable) {
      result.psi += d;
      result.status = SolveStatus::Converged;
      return result;
    }
    // Quadratic regime: take the full Newton step (the energy change is then at round-off).
    if (positive_definite && norm < 1e-6) {
      result.psi += d;
      continue;
    }
    const double slope = g.dot(d);
    double t = 1.0;
    bool accepted = false;
    for (int k = 0; k < 40; ++k, t *= 0.5) {
      const double du = energyChange(problem, result.psi, t * d);
      if (slope < 0.0 ? du <= 1e-4 * t * slope : du < 0.0) {
        accepted = true;
        break;
      }
    }
    if (!accepted) break;  // no decrease to double precision: report what was reached
    result.psi += t * d;
  }
  return result;
}

SolveResult solveSeedTaylor(const TorsionProblem& problem, double psi1_previous) {
  if (problem.size() != 2 || problem.held(0) || problem.held(1))
    throw Error(
        "seed Taylor method: expected 2 tubes with finite transmission stiffness, got a "
        "different problem");
  const double c1 = problem.c[0], c2 = problem.c[1], w = problem.W(0, 1);
  const double a1 = problem.alpha[0], a2 = problem.alpha[1];
  const double b2 = c1 / c2;
  const double lb1 = w / c1;
  SolveResult result;
  result.iterations = 1;
  result.psi.resize(2);
  double x = 0.0;
  if (lb1 == 0.0) {
    x = a1 - psi1_previous;
  } else {
    const double m = 1.0 + b2;
    const double a0 = a2 + b2 * a1 - m * psi1_previous;
    const double s = std::sin(a0), c = std::cos(a0);
    const double derivs[6] = {s, c, -s, -c, s, c};
    Eigen::Matrix<double, 6, 1> coeff;
    double factorial = 1.0, power = 1.0;
    for (int k = 0; k < 6; ++k) {
      if (k > 0) {
        factorial *= k;
        power *= -m;
      }
      coeff[k] = -lb1 * derivs[k] * power / factorial;
    }
    coeff[0] += psi1_previous - a1;
    coeff[1] += 1.0;
    Eigen::PolynomialSolver<double, 5> solver(coeff);
    bool has_real = false;
    x = solver.absSmallestRealRoot(has_real, 1e-9);
    if (!has_real) {
      result.psi << psi1_previous, a2 + b2 * (a1 - psi1_previous);
      result.status = SolveStatus::NotConverged;
      return result;
    }
  }
  const double psi1 = psi1_previous + x;
  result.psi << psi1, a2 + b2 * (a1 - psi1);
  result.status = SolveStatus::Converged;
  return result;
}

}  // namespace cannula::kinematics

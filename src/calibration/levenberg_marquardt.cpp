/// \file
/// The calibration fits' Levenberg-Marquardt loop (levenberg_marquardt.hpp).

#include "levenberg_marquardt.hpp"

#include <Eigen/Cholesky>
#include <algorithm>

namespace cannula::calibration::detail {

namespace {

/// The damped step: (H + mu diag(H)) step = -g, diag(H) floored at 1e-300.
Eigen::VectorXd dampedStep(const Eigen::MatrixXd& H, const Eigen::VectorXd& g, double mu) {
  if (H.rows() == 1) return Eigen::VectorXd::Constant(1, -g[0] / (H(0, 0) * (1.0 + mu)));
  Eigen::MatrixXd A = H;
  A.diagonal() += mu * H.diagonal().cwiseMax(1e-300);
  return -A.ldlt().solve(g);
}

}  // namespace

LevenbergMarquardtResult levenbergMarquardt(const LeastSquaresProblem& problem, Eigen::VectorXd& x,
                                            double& cost,
                                            const LevenbergMarquardtOptions& options) {
  const Eigen::Index n = x.size();
  LevenbergMarquardtResult out;
  out.normal_matrix.resize(n, n);
  Eigen::VectorXd g(n), trial(n);
  double mu = options.mu;
  for (int it = 0; it < options.max_iterations && !out.converged; ++it) {
    out.iterations = it + 1;
    const Linearization state = problem.linearize(x, out.normal_matrix, g);
    if (state == Linearization::Degenerate) break;
    if (state == Linearization::Converged) {
      out.converged = true;
      break;
    }
    bool accepted = false;
    while (mu < options.mu_max) {
      const Eigen::VectorXd step = dampedStep(out.normal_matrix, g, mu);
      const std::optional<double> trial_cost = problem.evaluate(x, step, trial);
      if (trial_cost && (options.accept_equal_cost ? *trial_cost <= cost : *trial_cost < cost)) {
        out.converged = problem.converged(x, step, cost, *trial_cost);
        x = trial;
        cost = *trial_cost;
        if (problem.accept) problem.accept();
        mu = std::max(mu / options.factor, options.mu_min);
        accepted = true;
        break;
      }
      mu *= options.factor;
    }
    if (!accepted) out.converged = true;  // no step decreases the cost: a minimum to rounding
  }
  return out;
}

}  // namespace cannula::calibration::detail

#pragma once
/// \file
/// The Levenberg-Marquardt loop of the calibration fits (bifurcation_fit.cpp, shape_fit.cpp;
/// private header, not installed).
///
/// The problem supplies the normal equations at the current point (H = J^T W J and
/// g = J^T W r of its residuals r, Jacobian J and weights W: the routine never sees r or J), the
/// cost of a trial point and its convergence test. Each iteration solves the damped equations
/// with Marquardt's scaling of the diagonal,
///     (H + mu diag(H)) step = -g,
/// (diag(H) floored at 1e-300; with one coordinate in closed form, step = -g / (h (1 + mu))),
/// and tries x + step: a trial whose cost is lower (or, with accept_equal_cost, not higher) is
/// taken and mu divided by `factor` (down to mu_min); a trial that is worse, or whose cost cannot
/// be evaluated, is refused and mu multiplied by `factor`, until mu reaches mu_max: then no step
/// decreases the cost, a minimum to rounding, and the loop has converged.
///
/// The inverse kinematics (src/kinematics/inverse_kinematics.cpp) keeps a loop of its own, by
/// design: cannula::kinematics depends on Eigen alone (not on this library), and its iteration
/// is not this one: an active set on the joint-limit box, Nielsen's damping update, each
/// iterate warm-started from the predicted equilibrium and refused when it lands on another
/// branch (a snap).

#include <Eigen/Core>
#include <functional>
#include <optional>

namespace cannula::calibration::detail {

/// What the normal equations at the current point say.
enum class Linearization {
  Proceed,     ///< take a step
  Converged,   ///< the point is a solution already (e.g. zero gradient or zero residual)
  Degenerate,  ///< no step can be computed (e.g. a zero Jacobian): stop, not converged
};

struct LeastSquaresProblem {
  /// Fills H (n x n, symmetric positive semi-definite) and g (n) at `x`.
  std::function<Linearization(const Eigen::VectorXd& x, Eigen::MatrixXd& H, Eigen::VectorXd& g)>
      linearize;
  /// Forms the trial point from `x` and `step` (x + step, or a projection of it onto the
  /// feasible set) in `trial` and returns its cost, or nullopt when the cost cannot be
  /// evaluated there (the step is then refused like a worse one). The problem may keep what
  /// it computed for the trial until accept().
  std::function<std::optional<double>(const Eigen::VectorXd& x, const Eigen::VectorXd& step,
                                      Eigen::VectorXd& trial)>
      evaluate;
  /// Whether the accepted step from `x` (cost `cost`) to a trial of cost `trial_cost` ends the
  /// fit.
  std::function<bool(const Eigen::VectorXd& x, const Eigen::VectorXd& step, double cost,
                     double trial_cost)>
      converged;
  /// The last evaluated trial becomes the current point (optional).
  std::function<void()> accept;
};

struct LevenbergMarquardtOptions {
  int max_iterations = 100;        ///< linearizations at most (>= 1)
  double mu = 1e-3;                ///< initial damping
  double mu_min = 1e-12;           ///< floor of the damping after an accepted step
  double mu_max = 1e16;            ///< damping at which a point with no better trial is a minimum
  double factor = 10.0;            ///< damping divided / multiplied on acceptance / refusal
  bool accept_equal_cost = false;  ///< accept a trial whose cost equals the current one
};

struct LevenbergMarquardtResult {
  int iterations = 0;             ///< linearizations made
  bool converged = false;         ///< false: max_iterations reached, or a Degenerate linearization
  Eigen::MatrixXd normal_matrix;  ///< H of the last linearization
};

/// Minimises the problem's cost from `x` (updated in place; `cost` is the cost at `x` on entry,
/// the cost at the returned point on exit).
LevenbergMarquardtResult levenbergMarquardt(const LeastSquaresProblem& problem, Eigen::VectorXd& x,
                                            double& cost, const LevenbergMarquardtOptions& options);

}  // namespace cannula::calibration::detail

#pragma once
/// \file
/// The torsion equilibrium of the seed model (docs/model.md section 3).
///
/// For a fixed set of translations the energy depends on the tube angles psi (rad, the angle of
/// each tube at the end of its transmission, in the rotation-minimising backbone frame) only
/// through
///
///     U(psi) = sum_i c_i/2 (psi_i - alpha_i)^2 - 1/2 sum_{i != k} W_ik cos(psi_i - psi_k),
///     W_ik   = sum_j l_j / K_j k_i k_k kappa_ij kappa_kj          (N m / rad, symmetric),
///
/// (constants dropped), so a TorsionProblem stores c and W and every evaluation is O(n^2).
/// A tube with infinite transmission stiffness (a straight tube, or the rigid model) is held at
/// psi_i = alpha_i.
///
/// Stability margin (dimensionless, the same scale for every robot): the smallest eigenvalue of
/// D^{-1/2} H D^{-1/2}, D = diag(c_i). It is at most 1 (the interaction term only depends on
/// differences of angles, so it never stiffens the common rotation); 1 means no softening by the
/// tube interaction, 0 is the snap (the Hessian is singular), negative is unstable.

#include <vector>

#include "cannula/kinematics/links.hpp"
#include "cannula/kinematics/robot_model.hpp"

namespace cannula::kinematics {

/// The reduced energy for fixed translations and rotations. Thread safety: a value type.
struct TorsionProblem {
  TubeVector c;      ///< transmission stiffness c_i (N m / rad), +inf for a held tube
  TubeMatrix W;      ///< interaction weights W_ik (N m / rad), zero diagonal
  TubeVector alpha;  ///< actuator rotations (rad)

  int size() const { return static_cast<int>(c.size()); }
  bool held(int i) const { return !(c[i] < std::numeric_limits<double>::infinity()); }
};

/// Builds the problem for the given links (computeLinks) and rotations. Precondition: links
/// come from the same model; alpha has one finite entry per tube.
void buildTorsionProblem(const RobotModel& model, const std::vector<Link>& links,
                         const TubeVector& alpha, TorsionProblem& problem);

/// U(psi) without its constant terms (J). Precondition: psi.size() == problem.size().
double energy(const TorsionProblem& problem, const TubeVector& psi);
/// U(psi + step) - U(psi), computed without cancellation (J).
double energyChange(const TorsionProblem& problem, const TubeVector& psi, const TubeVector& step);
/// dU/dpsi (N m). Held tubes get 0.
TubeVector gradient(const TorsionProblem& problem, const TubeVector& psi);
/// d2U/dpsi2 (N m / rad). Rows and columns of held tubes are those of the identity.
TubeMatrix hessian(const TorsionProblem& problem, const TubeVector& psi);
/// The stability margin described in the file comment; 1 when every tube is held.
double stabilityMargin(const TorsionProblem& problem, const TubeVector& psi);

/// Options of the safeguarded Newton solver.
struct SolverOptions {
  /// Converged when the Newton step's largest entry is below this (rad), or below 4 ulp of the
  /// largest |psi| when that is larger (very long windups). Near a solution the iteration
  /// converges quadratically, so the error after the last step is far smaller.
  double tolerance = 1e-10;
  int max_iterations = 100;
  /// No iterate moves any angle by more than this (rad): keeps the descent in the basin it
  /// starts in, which is what continuation relies on.
  double max_step = 0.5;
};

/// Throws cannula::Error naming the field ("solver.tolerance: ...") unless tolerance and
/// max_step are positive and finite and max_iterations >= 1. Every solver of the library checks
/// its SolverOptions with it (forwardKinematics, solveAt, solveEquilibrium, followPath).
void requireValid(const SolverOptions& options);

enum class SolveStatus {
  Converged,     ///< a stable minimum (Hessian positive definite) to the tolerance
  NotConverged,  ///< iteration budget spent; psi is the lowest point found
};

struct SolveResult {
  SolveStatus status = SolveStatus::NotConverged;
  TubeVector psi;
  int iterations = 0;
};

/// Finds a local minimum of U by Newton's method safeguarded for minimisation: the Hessian is
/// replaced by |H| (eigenvalues mirrored and floored) where it is not positive definite, a
/// negative-curvature direction is taken at saddles and maxima, steps are capped at max_step and
/// backtracked until the energy decreases (Armijo). It therefore never converges to a saddle or
/// a maximum, and started from a stable minimum's neighbourhood it returns that minimum
/// (warm start). Precondition: psi0 has problem.size() finite entries. Throws cannula::Error on
/// invalid options (requireValid).
SolveResult solveEquilibrium(const TorsionProblem& problem, const TubeVector& psi0,
                             const SolverOptions& options = {});

/// The seed's method for two tubes (baseline): the reduced scalar equation
/// psi_1 - alpha_1 = l b1 sin(alpha_2 + b2 alpha_1 - (1 + b2) psi_1) with the sine replaced by its
/// 5th-order Taylor polynomial about psi1_previous, solved for the real root closest to
/// psi1_previous (one polynomial solve, no iteration). Throws cannula::Error unless the problem
/// has exactly 2 tubes, both with finite transmission stiffness. Returns NotConverged when the
/// polynomial has no real root.
SolveResult solveSeedTaylor(const TorsionProblem& problem, double psi1_previous);

}  // namespace cannula::kinematics

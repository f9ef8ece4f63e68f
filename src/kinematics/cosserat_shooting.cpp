/// The Cosserat model's shooting (cosserat.hpp): Newton's method on the shooting unknowns with
/// the energy safeguard, the stability margin, the integration error estimate, and the
/// workspace's ownership.

#include <Eigen/Cholesky>
#include <Eigen/Geometry>
#include <Eigen/LU>
#include <algorithm>
#include <array>
#include <cmath>
#include <limits>

#include "cannula/error.hpp"
#include "cannula/kinematics/cosserat.hpp"
#include "cannula/kinematics/forward_kinematics.hpp"
#include "cosserat_detail.hpp"
#include "numerics.hpp"

namespace cannula::kinematics {

using namespace detail;  // the workspace and the helpers shared by cosserat_*.cpp

namespace detail {

CosseratWorkspaceHandle::CosseratWorkspaceHandle() = default;
void CosseratWorkspaceHandle::allocate() { workspace_ = std::make_unique<CosseratWorkspace>(); }
CosseratWorkspaceHandle::~CosseratWorkspaceHandle() = default;
CosseratWorkspaceHandle::CosseratWorkspaceHandle(const CosseratWorkspaceHandle& other)
    : workspace_(other.workspace_ ? std::make_unique<CosseratWorkspace>(*other.workspace_)
                                  : nullptr) {}
CosseratWorkspaceHandle& CosseratWorkspaceHandle::operator=(const CosseratWorkspaceHandle& other) {
  if (this == &other) return *this;
  if (!other.workspace_) {
    workspace_.reset();
  } else if (workspace_) {
    *workspace_ = *other.workspace_;  // reuses this workspace's buffers where they suffice
  } else {
    workspace_ = std::make_unique<CosseratWorkspace>(*other.workspace_);
  }
  return *this;
}
CosseratWorkspaceHandle::CosseratWorkspaceHandle(CosseratWorkspaceHandle&& other) noexcept =
    default;
CosseratWorkspaceHandle& CosseratWorkspaceHandle::operator=(
    CosseratWorkspaceHandle&& other) noexcept = default;

}  // namespace detail

namespace {

/// The distal-angle Hessian (dr/dx) P^{-1}, symmetrised, and P^{-1}; false when P is singular.
bool distalHessian(const CosseratWorkspace& ws, FreeMatrix& H, FreeMatrix& p_inverse) {
  if (!invertSmall(ws.dpsi_dx, p_inverse)) return false;
  H = ws.dr_dx * p_inverse;
  H = 0.5 * (H + H.transpose()).eval();
  return true;
}

/// A Newton step below this (rad) is within the quadratic range: its error (about the square
/// of the step in relative terms) is below the solver tolerance's scale.
constexpr double kLinearAcceptance = 1e-6;
/// Newton steps below this (rad) are in the range where energy comparisons are at round-off.
constexpr double kQuadraticRange = 1e-4;

/// Moves the stored integration by the x step dx to first order (every node's state by S dx).
void applyLinearStep(const Setup& st, CosseratWorkspace& ws, const TubeVector& dx) {
  const int nf = st.free_count;
  for (CosseratNode& node : ws.nodes) {
    node.y += node.S.leftCols(nf) * dx;
    node.ydot += node.Sdot.leftCols(nf) * dx;
  }
  ws.final_state += ws.final_sensitivity.leftCols(nf) * dx;
  ws.residual = ws.final_state.tail(nf);
  ws.x += dx;
}

}  // namespace

namespace detail {

TubeVector freeOf(const Setup& st, const TubeVector& psi) {
  TubeVector x(st.free_count);
  for (int a = 0; a < st.free_count; ++a) x[a] = psi[st.free[static_cast<std::size_t>(a)].tube];
  return x;
}

TubeVector fullOf(const Setup& st, const TubeVector& x, const TubeVector& alpha) {
  TubeVector psi = alpha;
  for (int a = 0; a < st.free_count; ++a) psi[st.free[static_cast<std::size_t>(a)].tube] = x[a];
  return psi;
}

bool sameState(const CosseratWorkspace& ws, const TubeVector& x) {
  return ws.integrated && ws.x.size() == x.size() && (ws.x.size() == 0 || ws.x == x);
}

bool invertSmall(const FreeMatrix& A, FreeMatrix& inverse) {
  const Eigen::Index n = A.rows();
  double scale = 1.0;
  for (Eigen::Index i = 0; i < n; ++i) scale *= A.row(i).norm();
  if (!(scale > 0.0) || !std::isfinite(scale)) return false;
  double det = 0.0;
  switch (n) {
    case 1:
      det = A(0, 0);
      inverse = FreeMatrix::Constant(1, 1, 1.0 / det);
      break;
    case 2: {
      const Eigen::Matrix2d a = A;
      det = a.determinant();
      inverse = a.inverse();
      break;
    }
    case 3: {
      const Eigen::Matrix3d a = A;
      det = a.determinant();
      inverse = a.inverse();
      break;
    }
    default: {
      const Eigen::FullPivLU<FreeMatrix> lu(A);
      if (!lu.isInvertible()) return false;
      det = lu.determinant();
      inverse = lu.inverse();
    }
  }
  return std::abs(det) > 1e-13 * scale && inverse.allFinite();
}

double marginFrom(const Setup& st, const CosseratWorkspace& ws) {
  const int nf = st.free_count;
  if (nf == 0) return 1.0;
  FreeMatrix H, p_inverse;
  if (!distalHessian(ws, H, p_inverse)) return 0.0;
  for (int a = 0; a < nf; ++a)
    for (int b = 0; b < nf; ++b)
      H(a, b) /= std::sqrt(st.free[static_cast<std::size_t>(a)].total_stiffness *
                           st.free[static_cast<std::size_t>(b)].total_stiffness);
  if (nf == 1) return H(0, 0);
  TubeVector values;
  symmetricEigen(H, values, nullptr);
  return values[0];
}

const CosseratWorkspace& requireSolved(KinematicsData& data, const char* what) {
  if (!data.cosserat->has_links)
    throw Error(std::string(what) + ": expected a Cosserat solve in the kinematics data, got none");
  return *data.cosserat;
}

}  // namespace detail

SolveResult solveCosserat(const RobotModel& model, KinematicsData& data, const Configuration& q,
                          const TubeVector& psi0, const SolverOptions& options) {
  CosseratWorkspace& ws = *data.cosserat;
  const Setup& st = model.cosseratConstants();
  computeLinks(model, q.translation, ws.links);
  data.links = ws.links;  // within the reserved capacity: no allocation
  ws.translation = q.translation;
  ws.rotation = q.rotation;
  ws.has_links = true;
  ws.integrated = false;
  SolveResult result;
  result.status = SolveStatus::NotConverged;
  TubeVector x = freeOf(st, psi0);
  integrate(model, st, ws, x, false);
  const int nf = st.free_count;
  double previous_size = 0.0;  // the last Newton step's size (0: none yet)
  for (int it = 0; it <= options.max_iterations; ++it) {
    result.iterations = it;
    if (nf == 0) {
      result.status = SolveStatus::Converged;
      break;
    }
    // In the distal angles psi_e the energy's gradient is the residual r and its Hessian
    // (dr/dx) P^{-1}; x moves by P^{-1} d(psi_e).
    const TubeVector r = ws.residual;
    const double energy = ws.energy;
    FreeMatrix H, p_inverse, j_inverse;
    if (!distalHessian(ws, H, p_inverse)) break;
    // Positive definite (a Cholesky factorisation exists) and dr/dx invertible: Newton.
    bool positive_definite = invertSmall(ws.dr_dx, j_inverse);
    if (positive_definite) {
      if (nf <= 3) {
        Eigen::Matrix3d h3 = Eigen::Matrix3d::Identity();
        h3.topLeftCorner(nf, nf) = H;
        positive_definite = Eigen::LLT<Eigen::Matrix3d>(h3).info() == Eigen::Success;
      } else {
        positive_definite = Eigen::LLT<FreeMatrix>(H).info() == Eigen::Success;
      }
    }
    TubeVector lambda;
    FreeMatrix vectors;
    TubeVector step;
    if (positive_definite) {
      step = -j_inverse * r;  // Newton
    } else {
      // Not a convex neighbourhood: mirror and floor the eigenvalues (a descent direction);
      // at a critical point that is not a minimum, the most negative curvature.
      symmetricEigen(H, lambda, &vectors);
      step = -p_inverse * mirroredNewtonDirection(lambda, vectors, r);
      if (step.allFinite() && step.cwiseAbs().maxCoeff() < options.tolerance) {
        step = p_inverse * vectors.col(0);
        step *= 0.25 * options.max_step / step.cwiseAbs().maxCoeff();
        if (r.dot(ws.dpsi_dx * step) > 0.0) step = -step;
      }
    }
    const double size = step.cwiseAbs().maxCoeff();
    if (!std::isfinite(size)) break;
    const double tolerance = std::max(
        options.tolerance, 4.0 * std::numeric_limits<double>::epsilon() * x.cwiseAbs().maxCoeff());
    // The error left after this step, from the quadratic rate of the last two (|d_k| ~ C
    // |d_{k-1}|^2): C |d|^2.
    const double left =
        previous_size > 0.0 ? size / (previous_size * previous_size) * size * size : 1.0;
    previous_size = 0.0;  // set again below when the whole Newton step is taken
    if (positive_definite &&
        (size < kLinearAcceptance || (size < kQuadraticRange && left < options.tolerance))) {
      // Within the quadratic range the step's own error is of the order of its square (below
      // the tolerance by the rate just observed, or a step below 1e-6 rad): it is taken to first
      // order in the stored integration (its sensitivities) instead of integrating once more.
      if (size >= tolerance) {
        applyLinearStep(st, ws, step);
        x += step;
      }
      result.status = SolveStatus::Converged;
      break;
    }
    if (it == options.max_iterations) break;
    if (positive_definite && size < kQuadraticRange) {
      // Close to a minimum the energy changes at round-off level: a Newton step that halves
      // the residual is taken whole.
      integrate(model, st, ws, x + step, false);
      if (ws.residual.norm() <= 0.5 * r.norm()) {
        x += step;
        previous_size = size;
        continue;
      }
    }
    if (size > options.max_step) step *= options.max_step / size;
    const double slope = r.dot(ws.dpsi_dx * step);
    bool accepted = false;
    double t = 1.0;
    for (int k = 0; k < 40 && !accepted; ++k, t *= 0.5) {
      integrate(model, st, ws, x + t * step, false);
      accepted = slope < 0.0 ? ws.energy <= energy + 1e-4 * t * slope : ws.energy < energy;
      if (accepted) {
        x += t * step;
        if (t == 1.0 && positive_definite && size <= options.max_step) previous_size = size;
      }
    }
    if (!accepted) {  // no decrease to double precision: report what was reached
      integrate(model, st, ws, x, false);
      break;
    }
    if (2.0 * t < 0.125) {
      // The step had to be cut hard: the quadratic model is poor, as just past a fold, where
      // the energy is cubic along the softest mode and falls steeply in one of its senses.
      // Probe that mode in both senses and keep the lowest point.
      const double reached = ws.energy;
      if (vectors.size() == 0) symmetricEigen(H, lambda, &vectors);
      TubeVector soft = p_inverse * vectors.col(0);
      soft /= soft.cwiseAbs().maxCoeff();
      double best = reached;
      TubeVector best_x = x;
      for (double len = options.max_step; len > options.max_step / 64.0; len *= 0.5)
        for (double sense : {1.0, -1.0}) {
          integrate(model, st, ws, x + sense * len * soft, false);
          if (ws.energy < best) {
            best = ws.energy;
            best_x = x + sense * len * soft;
          }
        }
      x = best_x;
      integrate(model, st, ws, x, false);
    }
  }
  result.psi = fullOf(st, x, q.rotation);
  return result;
}

double cosseratMargin(const RobotModel& model, KinematicsData& data, const TubeVector& psi) {
  CosseratWorkspace& ws = *data.cosserat;
  requireSolved(data, "cosserat margin");
  const Setup& st = model.cosseratConstants();
  const TubeVector x = freeOf(st, psi);
  if (!sameState(ws, x)) integrate(model, st, ws, x, false);
  return marginFrom(st, ws);
}

double cosseratErrorEstimate(const RobotModel& model, const Configuration& q,
                             const TubeVector& psi) {
  model.requireConfiguration(q, "error estimate configuration");
  const LimitCheck check = model.checkLimits(q);
  if (!check.ok) throw Error("error estimate configuration: " + check.message);
  if (model.torsion() != TorsionModel::Cosserat) return 0.0;
  SolverOptions tight;
  tight.tolerance = 1e-13;
  tight.max_iterations = 200;
  KinematicsData coarse(model), fine(model);
  fine.cosserat->refine = 2.0;
  const SolveResult a = solveCosserat(model, coarse, q, psi, tight);
  const SolveResult b = solveCosserat(model, fine, q, a.psi, tight);
  if (a.status != SolveStatus::Converged || b.status != SolveStatus::Converged)
    return std::numeric_limits<double>::quiet_NaN();
  const Eigen::Vector3d pa = cosseratShape(model, coarse, a.psi).translation();
  const Eigen::Vector3d pb = cosseratShape(model, fine, b.psi).translation();
  return 16.0 / 15.0 * (pa - pb).norm();
}

}  // namespace cannula::kinematics

/// The Cosserat model's shooting (cosserat.hpp): Newton's method on the shooting unknowns with
/// the energy safeguard, the stability margin, the integration error estimate, and the
/// workspace's ownership.

#include <Eigen/Cholesky>
#include <Eigen/Eigenvalues>
#include <Eigen/Geometry>
#include <Eigen/LU>
#include <Eigen/SVD>
#include <algorithm>
#include <array>
#include <cmath>
#include <complex>
#include <limits>
#include <optional>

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

namespace {

/// The determinant of a small square matrix or block (closed forms up to 3 x 3, as invertSmall;
/// read in place, without a copy).
template <class M>
double smallDeterminant(const M& A) {
  switch (A.rows()) {
    case 1:
      return A(0, 0);
    case 2:
      return A(0, 0) * A(1, 1) - A(0, 1) * A(1, 0);
    case 3:
      return A(0, 0) * (A(1, 1) * A(2, 2) - A(1, 2) * A(2, 1)) -
             A(0, 1) * (A(1, 0) * A(2, 2) - A(1, 2) * A(2, 0)) +
             A(0, 2) * (A(1, 0) * A(2, 1) - A(1, 1) * A(2, 0));
    default:
      return FreeMatrix(A).partialPivLu().determinant();
  }
}

/// Whether det((1 - t) A + t C), positive at t = 0 (f0) and t = 1 (f1), vanishes for some t in
/// (0, 1), for 2 x 2 and 3 x 3 matrices: a polynomial of degree at most 3 in t, its coefficients
/// from its values at t = 0, 1, -1 and 1/2; positive at both ends, it vanishes in between only if
/// it does at a stationary point there.
template <class M>
bool vanishesBetween(const M& A, const M& C, double f0, double f1) {
  const M B = C - A;
  const double c0 = f0;
  double c1 = 0.0, c2 = 0.0, c3 = 0.0;
  if (A.rows() == 2) {
    c2 = B.determinant();
    c1 = f1 - c0 - c2;
  } else {
    const double fm = M(A - B).determinant(), fh = M(A + 0.5 * B).determinant();
    c2 = 0.5 * (f1 + fm) - c0;
    const double odd = 0.5 * (f1 - fm);       // c1 + c3
    const double half = fh - c0 - 0.25 * c2;  // c1 / 2 + c3 / 8
    c1 = (8.0 * half - odd) / 3.0;
    c3 = odd - c1;
  }
  const auto f = [&](double t) { return c0 + t * (c1 + t * (c2 + t * c3)); };
  // f'(t) = c1 + 2 c2 t + 3 c3 t^2.
  const double qa = 3.0 * c3, qb = 2.0 * c2, qc = c1;
  std::array<double, 2> roots{};
  int count = 0;
  if (qa == 0.0) {
    if (qb != 0.0) roots[count++] = -qc / qb;
  } else {
    const double disc = qb * qb - 4.0 * qa * qc;
    if (disc >= 0.0) {
      const double q = -0.5 * (qb + std::copysign(std::sqrt(disc), qb));
      if (q != 0.0) roots[count++] = qc / q;
      roots[count++] = q / qa;
    }
  }
  for (int k = 0; k < count; ++k) {
    const double t = roots[static_cast<std::size_t>(k)];
    if (t > 0.0 && t < 1.0 && f(t) <= 0.0) return true;
  }
  return false;
}

/// The same for any size: det(A + t B) = det(A) det(I + t A^{-1} B) vanishes where -1/t is a
/// real eigenvalue of A^{-1} B.
bool vanishesBetweenAnySize(const FreeMatrix& A, const FreeMatrix& C) {
  const Eigen::EigenSolver<FreeMatrix> eig(A.partialPivLu().solve(C - A), false);
  for (Eigen::Index i = 0; i < A.rows(); ++i) {
    const std::complex<double> mu = eig.eigenvalues()[i];
    if (std::abs(mu.imag()) <= 1e-12 * std::abs(mu) && mu.real() < -1.0) return true;
  }
  return false;
}

/// Whether at most one curved tube is present in `link`: then the moments are constant along it,
/// and P linear in s between its two nodes.
bool linearLink(const Link& link) {
  int curved = 0;
  for (const double kappa : link.curvature) curved += kappa != 0.0 ? 1 : 0;
  return curved <= 1;
}

/// The first node at or before which P = d psi / dx has become singular (a conjugate point lies
/// between it and the node before), or nodes.size() when there is none.
std::size_t scanConjugateNode(const Setup& st, const CosseratWorkspace& ws) {
  const int nf = st.free_count;
  const std::vector<CosseratNode>& nodes = ws.nodes;
  if (nf == 0 || nodes.empty()) return nodes.size();
  const auto P = [&](std::size_t k) { return nodes[k].S.topLeftCorner(nf, nf); };
  // At the base P is diagonal and non-negative by construction (zero without a transmission):
  // not judged. Beyond it P grows from there; a link with at most one curved tube that starts
  // at the base keeps it diagonal (no interaction precedes it).
  const double base = nodes.front().s;
  double previous_det = 0.0;  // det P at the node before, when that node is beyond the base
  for (std::size_t k = 1; k < nodes.size(); ++k) {
    if (!(nodes[k].s > base)) continue;
    const double det = smallDeterminant(P(k));
    if (det <= 0.0) return k;
    // Within a link with at most one curved tube P is linear in s between its two nodes
    // (its ends): checked exactly there. Within a link of interacting tubes every integration
    // step is a node, 1 / steps_per_radian of the link's torsional wave number at most: the
    // sign at the nodes decides.
    const int link = nodes[k].link;
    if (nodes[k - 1].s > base && nf > 1 && nodes[k - 1].link == link &&
        linearLink(ws.links[static_cast<std::size_t>(link)])) {
      bool vanishes = false;
      if (nf == 2) {
        vanishes = vanishesBetween<Eigen::Matrix2d>(P(k - 1), P(k), previous_det, det);
      } else if (nf == 3) {
        vanishes = vanishesBetween<Eigen::Matrix3d>(P(k - 1), P(k), previous_det, det);
      } else {
        vanishes = vanishesBetweenAnySize(P(k - 1), P(k));
      }
      if (vanishes) return k;
    }
    previous_det = det;
  }
  return nodes.size();
}

/// scanConjugateNode of the last integration, scanned once per integration.
std::size_t conjugateNode(const Setup& st, const CosseratWorkspace& ws) {
  if (ws.conjugate_node < 0)
    ws.conjugate_node = static_cast<std::ptrdiff_t>(scanConjugateNode(st, ws));
  return static_cast<std::size_t>(ws.conjugate_node);
}

}  // namespace

bool hasConjugatePoint(const Setup& st, const CosseratWorkspace& ws) {
  return conjugateNode(st, ws) < ws.nodes.size();
}

double marginFrom(const Setup& st, const CosseratWorkspace& ws) {
  const int nf = st.free_count;
  if (nf == 0) return 1.0;
  FreeMatrix H, p_inverse;
  if (!distalHessian(ws, H, p_inverse)) return 0.0;
  if (hasConjugatePoint(st, ws)) return kConjugatePointMargin;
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

namespace {

/// The shooting's answer from one start: its status, its iterations and the unknowns reached.
struct Shot {
  SolveStatus status = SolveStatus::NotConverged;
  int iterations = 0;
  TubeVector x;
};

/// Newton's method with the energy safeguard (cosserat.hpp) from the unknowns x, for the links
/// and joints in ws; ws ends holding the integration at the returned unknowns.
Shot shoot(const RobotModel& model, const Setup& st, CosseratWorkspace& ws, TubeVector x,
           const SolverOptions& options) {
  Shot result;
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
  result.x = x;
  return result;
}

/// Starting points of the search for a stable state beside an equilibrium with a conjugate
/// point: the unknowns moved along the Jacobi field that vanishes there, its largest entry made
/// these angles (rad). A small move returns to the same equilibrium (a minimum of the shooting's
/// energy in x); on the opposed pair of the tests one of 1 rad leaves it, and on longer overlaps,
/// where the sensitivities grow like cosh(omega l), the larger ones find stable states more often.
constexpr std::array<double, 10> kConjugateRestarts{1.0,  -1.0, 2.0,  -2.0, 3.0,
                                                    -3.0, 0.5,  -0.5, 4.0,  -4.0};

}  // namespace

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
  Shot shot = shoot(model, st, ws, freeOf(st, psi0), options);
  int iterations = shot.iterations;
  const int nf = st.free_count;
  if (shot.status == SolveStatus::Converged && nf > 0) {
    const std::size_t node = conjugateNode(st, ws);
    if (node < ws.nodes.size()) {
      // Converged in x to an equilibrium the rods leave (docs/model.md, section 10): look for a
      // stable one from starts along the Jacobi field that vanishes at the conjugate point, and
      // keep the lowest in energy. Without one, the first answer stands (margin
      // kConjugatePointMargin: unstable).
      const FreeMatrix P = ws.nodes[node].S.topLeftCorner(nf, nf);
      const Eigen::JacobiSVD<FreeMatrix> svd(P, Eigen::ComputeFullV);
      TubeVector v = svd.matrixV().col(nf - 1);
      v /= v.cwiseAbs().maxCoeff();
      const CosseratWorkspace first = ws;
      std::optional<CosseratWorkspace> best;
      Shot best_shot;
      for (const double a : kConjugateRestarts) {
        const Shot r = shoot(model, st, ws, shot.x + a * v, options);
        iterations += r.iterations;
        if (r.status != SolveStatus::Converged || !(marginFrom(st, ws) > 0.0)) continue;
        // Lower by more than round-off: of states equal in energy (mirror images) the first
        // found is kept, whatever the last bits of a build's arithmetic.
        if (!best || ws.energy < best->energy - 1e-12 * std::abs(best->energy)) {
          best = ws;
          best_shot = r;
        }
      }
      if (best) {
        ws = *best;
        shot = best_shot;
      } else {
        ws = first;
      }
    }
  }
  SolveResult result;
  result.status = shot.status;
  result.iterations = iterations;
  result.psi = fullOf(st, shot.x, q.rotation);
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

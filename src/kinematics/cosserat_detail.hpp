#pragma once
/// \file
/// The Cosserat model's per-call workspace (inside KinematicsData): implementation state of
/// cosserat_integrator.cpp, cosserat_shooting.cpp and cosserat_jacobian.cpp, with the helpers they
/// share; not installed. The equations and conventions are those of
/// include/cannula/kinematics/cosserat.hpp.

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <array>
#include <cmath>
#include <cstddef>
#include <vector>

#include "cannula/kinematics/links.hpp"
#include "cannula/kinematics/robot_model.hpp"

namespace cannula::kinematics {
struct KinematicsData;
}

namespace cannula::kinematics::detail {

/// State of the torsion ODE: (psi of the free tubes, m of the free tubes).
using CosseratState = Eigen::Matrix<double, Eigen::Dynamic, 1, 0, 2 * kMaxTubes, 1>;
/// Its sensitivities: columns x (free tubes), then alpha (free tubes), then p (all tubes).
using CosseratSensitivity =
    Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, 0, 2 * kMaxTubes, 3 * kMaxTubes>;
/// A square matrix over the free tubes.
using FreeMatrix = Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, 0, kMaxTubes, kMaxTubes>;

/// One integration node: the state at arc length s at the start of a link or the end of a step.
struct CosseratNode {
  double s = 0.0;  ///< m
  int link = 0;    ///< index into CosseratWorkspace::links
  CosseratState y, ydot;
  CosseratSensitivity S, Sdot;
};

/// Per-call workspace of the Cosserat model (inside KinematicsData).
struct CosseratWorkspace {
  std::vector<Link> links;  ///< the true links at `translation`
  TubeVector translation;   ///< m, of the last solve
  TubeVector rotation;      ///< rad, of the last solve
  bool has_links = false;
  // The last integration.
  bool integrated = false;
  bool full = false;  ///< its nodes carry the alpha and p columns
  TubeVector x;       ///< psi (see the file comment) it was made at, free tubes
  std::vector<CosseratNode> nodes;
  TubeVector residual;                    ///< distal moments r (N m), free tubes
  FreeMatrix dr_dx;                       ///< N m / rad
  FreeMatrix dpsi_dx;                     ///< P: distal angles per x
  double energy = 0.0;                    ///< J, up to a constant
  CosseratState final_state;              ///< (psi, m) at the distal ends
  CosseratSensitivity final_sensitivity;  ///< its sensitivities, transitions' motion included
  double tip_roll = 0.0;                  ///< rad, the innermost tube's angle at the tip
  /// The conjugate-point scan of these nodes (hasConjugatePoint), kept because the solver and
  /// the margin both ask for it: -1 not yet scanned, else the first node at or before which
  /// P has become singular (nodes.size() when none). Reset by every integration.
  mutable std::ptrdiff_t conjugate_node = -1;
  /// Resolution multiplier on the model's settings (cosseratErrorEstimate solves at 2).
  double refine = 1.0;
};

// ---- Shared by cosserat_integrator.cpp, cosserat_shooting.cpp and cosserat_jacobian.cpp ----
//
// Internal to the library: hidden, so that calls within a source file can be inlined as in one
// file (the library is built with -fPIC, where exported functions may be interposed) and calls
// between them need no PLT.
#pragma GCC visibility push(hidden)

/// The model's constants (computed once by RobotModel): the free tubes and the tube -> free map.
using Setup = CosseratConstants;
using FreeTube = CosseratTube;

/// Constants of the torsion ODE in one link.
struct LinkParams {
  double K = 1.0;
  std::array<double, kMaxTubes> kk{};    // k_a kappa_a, 0 where straight or absent
  std::array<double, kMaxTubes> w{};     // kk / K
  std::array<double, kMaxTubes> invG{};  // 1 / G_a where present, 0 where absent (frozen)
  int curved = 0;                        // free tubes present and curved
  double omega = 0.0;                    // torsional wave number (1/m)
  double kappa = 0.0;                    // bound on |u| (1/m)
};

/// The constants of the torsion ODE in `link` at the translations `translation` (m).
LinkParams linkParams(const Setup& st, const Link& link, const TubeVector& translation);

/// The common curvature u (1/m) of a link at the state y.
inline Eigen::Vector2d curvatureOf(const LinkParams& lp, int nf, const CosseratState& y) {
  Eigen::Vector2d u = Eigen::Vector2d::Zero();
  for (int a = 0; a < nf; ++a) {
    const double w = lp.w[static_cast<std::size_t>(a)];
    if (w == 0.0) continue;
    u.x() += w * std::cos(y[a]);
    u.y() += w * std::sin(y[a]);
  }
  return u;
}

/// Integrates the torsion ODE at x (free entries) for the links and joints in ws and keeps the
/// nodes. The sensitivities to x are always propagated (Newton needs them); `full` adds the alpha
/// and p columns and keeps S in the nodes. ws.refine multiplies the resolution (2 for the error
/// estimate). Fixed-size state and sensitivity types for 1 to 3 curved tubes.
void integrate(const RobotModel& model, const Setup& st, CosseratWorkspace& ws, const TubeVector& x,
               bool full);

/// The angular velocity per arc length, in the backbone frame, for the curvature u (1/m).
inline Eigen::Vector3d omegaOf(const Eigen::Vector2d& u) { return {-u.y(), u.x(), 0.0}; }

/// 4th-order Magnus (Simpson) step of length h with the curvatures at the start, middle, end.
Eigen::Isometry3d magnusStep(const Eigen::Vector2d& u0, const Eigen::Vector2d& um,
                             const Eigen::Vector2d& u1, double h);

/// The exact transform over length l of a link with one curved tube of weight w (u = w e(phi))
/// whose angle phi turns at rate tau (a helix; an arc for tau = 0; straight for w = 0).
Eigen::Isometry3d helix(double w, double tau, double phi, double l);

/// Cubic Hermite interpolation between two nodes at fraction t of the way.
template <class V>
V hermite(const V& y0, const V& d0, const V& y1, const V& d1, double h, double t) {
  const double t2 = t * t, t3 = t2 * t;
  return (2 * t3 - 3 * t2 + 1) * y0 + (t3 - 2 * t2 + t) * h * d0 + (-2 * t3 + 3 * t2) * y1 +
         (t3 - t2) * h * d1;
}

/// The free tubes' entries of a per-tube psi.
TubeVector freeOf(const Setup& st, const TubeVector& psi);
/// psi per tube from the free entries x (alpha for the straight tubes).
TubeVector fullOf(const Setup& st, const TubeVector& x, const TubeVector& alpha);
/// Whether ws holds an integration at x.
bool sameState(const CosseratWorkspace& ws, const TubeVector& x);

/// Inverse of a small square matrix (closed forms up to 3 x 3: the dynamic decompositions cost
/// more than the rest of a Newton iteration); false when it is singular to working precision.
bool invertSmall(const FreeMatrix& A, FreeMatrix& inverse);

/// The margin reported for an equilibrium with a conjugate point (cosserat.hpp): unstable
/// whatever the distal-angle Hessian says.
inline constexpr double kConjugatePointMargin = -1.0;

/// The stability margin (cosserat.hpp) of the integration in ws: kConjugatePointMargin where it
/// has a conjugate point.
double marginFrom(const Setup& st, const CosseratWorkspace& ws);

/// The workspace of data; throws cannula::Error naming `what` when no Cosserat solve filled it.
const CosseratWorkspace& requireSolved(KinematicsData& data, const char* what);

#pragma GCC visibility pop

/// Whether the integration in ws has a conjugate point: det P(s), P(s) = d psi(s) / dx along the
/// rods (the rows of tubes that have ended frozen at their ends), is not positive at some node
/// in front of the base, the distal end included, or vanishes between the two nodes of a link
/// with at most one curved tube (exactly: P is linear in s there). Nodes at the base (P
/// diagonal, non-negative) are not judged; within links of interacting tubes only the sign at
/// the integration steps is. Exported, unlike the helpers above: the tests call it on
/// workspaces they make.
bool hasConjugatePoint(const Setup& st, const CosseratWorkspace& ws);

}  // namespace cannula::kinematics::detail

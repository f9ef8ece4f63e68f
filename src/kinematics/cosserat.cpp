#include "cannula/kinematics/cosserat.hpp"

#include <Eigen/Cholesky>
#include <Eigen/Eigenvalues>
#include <Eigen/LU>
#include <algorithm>
#include <array>
#include <cmath>
#include <limits>

#include "cannula/error.hpp"
#include "cannula/kinematics/forward_kinematics.hpp"

namespace cannula::kinematics {

namespace {

constexpr double kLengthTolerance = 1e-12;  // m
/// A helix link is cut into pieces over which its bending plane turns by at most this (rad).
constexpr double kPieceTurn = 0.05;
/// Quadrature sub-pieces of the Jacobian in exact links: at most this much bending and turning
/// (rad) each (Simpson's error is then below 1e-6 of the integrand).
constexpr double kQuadratureTurn = 0.2;

struct FreeTube {
  int tube = 0;
  double k = 0.0;          // bending stiffness (N m^2)
  double gj = 0.0;         // torsional stiffness of the transmission part (N m^2)
  double gj_curved = 0.0;  // from the first curved section on
  double c = 0.0;          // G J / L (N m / rad)
  double L = 0.0;          // transmission length (m)
  double a = 0.0;          // first curved section's offset from the proximal end (m)
  double length = 0.0;     // tube length (m)
};

struct Setup {
  int n = 0;
  int nf = 0;
  std::array<FreeTube, kMaxTubes> f{};
  std::array<int, kMaxTubes> index{};  // tube -> free index, or -1
};

Setup makeSetup(const RobotModel& model) {
  Setup st;
  st.n = model.tubeCount();
  const double scale = model.cosserat().curved_torsion_scale;
  for (int i = 0; i < st.n; ++i) {
    const Tube& t = model.tube(i);
    st.index[static_cast<std::size_t>(i)] = -1;
    if (!t.curved) continue;
    FreeTube& ft = st.f[static_cast<std::size_t>(st.nf)];
    ft.tube = i;
    ft.k = t.bending_stiffness;
    ft.gj = t.torsional_stiffness;
    ft.gj_curved = scale * t.torsional_stiffness;
    ft.L = t.transmission_length;
    ft.c = t.torsional_stiffness / t.transmission_length;
    ft.a = t.first_curve_offset;
    ft.length = t.length;
    st.index[static_cast<std::size_t>(i)] = st.nf++;
  }
  return st;
}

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

LinkParams linkParams(const Setup& st, const Link& link, const TubeVector& translation) {
  LinkParams lp;
  lp.K = link.stiffness_sum > 0.0 ? link.stiffness_sum : 1.0;
  for (int a = 0; a < st.nf; ++a) {
    const FreeTube& ft = st.f[static_cast<std::size_t>(a)];
    const auto ua = static_cast<std::size_t>(a);
    if (((link.present >> ft.tube) & 1u) == 0u) continue;
    const double local = link.s_begin + 0.5 * link.length - translation[ft.tube];
    lp.invG[ua] = 1.0 / (local >= ft.a - kLengthTolerance ? ft.gj_curved : ft.gj);
    const double kappa = link.curvature[static_cast<std::size_t>(ft.tube)];
    if (kappa == 0.0) continue;
    lp.kk[ua] = ft.k * kappa;
    lp.w[ua] = lp.kk[ua] / lp.K;
    lp.kappa += std::abs(lp.w[ua]);
    ++lp.curved;
  }
  if (lp.curved >= 2) {
    double omega2 = 0.0;
    double total = 0.0;
    for (int a = 0; a < st.nf; ++a) total += std::abs(lp.kk[static_cast<std::size_t>(a)]);
    for (int a = 0; a < st.nf; ++a) {
      const auto ua = static_cast<std::size_t>(a);
      if (lp.kk[ua] == 0.0) continue;
      omega2 = std::max(omega2,
                        std::abs(lp.kk[ua]) / lp.K * lp.invG[ua] * (total - std::abs(lp.kk[ua])));
    }
    lp.omega = std::sqrt(omega2);
  }
  return lp;
}

Eigen::Vector2d curvatureOf(const LinkParams& lp, int nf, const CosseratState& y) {
  Eigen::Vector2d u = Eigen::Vector2d::Zero();
  for (int a = 0; a < nf; ++a) {
    const double w = lp.w[static_cast<std::size_t>(a)];
    if (w == 0.0) continue;
    u.x() += w * std::cos(y[a]);
    u.y() += w * std::sin(y[a]);
  }
  return u;
}

/// f(y), the energy rate, and (when S is given) A(y) S.
template <class State, class Sens>
void rhs(const LinkParams& lp, int nf, const State& y, State& f, double& energy_rate, const Sens* S,
         Sens* Sdot) {
  std::array<double, kMaxTubes> cs{}, sn{};
  Eigen::Vector2d u = Eigen::Vector2d::Zero();
  for (int a = 0; a < nf; ++a) {
    const auto ua = static_cast<std::size_t>(a);
    if (lp.w[ua] == 0.0) continue;
    cs[ua] = std::cos(y[a]);
    sn[ua] = std::sin(y[a]);
    u.x() += lp.w[ua] * cs[ua];
    u.y() += lp.w[ua] * sn[ua];
  }
  f.resize(2 * nf);
  energy_rate = -0.5 * lp.K * u.squaredNorm();
  for (int a = 0; a < nf; ++a) {
    const auto ua = static_cast<std::size_t>(a);
    const double m = y[nf + a];
    f[a] = m * lp.invG[ua];
    f[nf + a] = lp.kk[ua] * (sn[ua] * u.x() - cs[ua] * u.y());
    energy_rate += 0.5 * m * m * lp.invG[ua];
  }
  if (S == nullptr) return;
  const Eigen::Index nc = S->cols();
  Sdot->resize(2 * nf, nc);
  for (int a = 0; a < nf; ++a) Sdot->row(a) = lp.invG[static_cast<std::size_t>(a)] * S->row(nf + a);
  for (int a = 0; a < nf; ++a) {
    const auto ua = static_cast<std::size_t>(a);
    auto row = Sdot->row(nf + a);
    row.setZero();
    if (lp.kk[ua] == 0.0) continue;
    const double diag = cs[ua] * u.x() + sn[ua] * u.y();
    for (int b = 0; b < nf; ++b) {
      const auto ub = static_cast<std::size_t>(b);
      double q = -lp.w[ub] * (cs[ua] * cs[ub] + sn[ua] * sn[ub]);
      if (a == b) q += diag;
      if (q != 0.0) row += (lp.kk[ua] * q) * S->row(b);
    }
  }
}

double stepLength(const RobotModel& model, const LinkParams& lp) {
  const CosseratSettings& cs = model.cosserat();
  double h = cs.max_step;
  if (lp.omega > 0.0) h = std::min(h, 1.0 / (cs.steps_per_radian * lp.omega));
  if (lp.kappa > 0.0) h = std::min(h, 2.5 / (cs.steps_per_radian * lp.kappa));
  return h;
}

/// Integrates the torsion ODE at x (free entries) for the links and joints in ws and keeps the
/// nodes. The sensitivities to x are always propagated (Newton needs them); `full` adds the alpha
/// and p columns and keeps S in the nodes. ws.refine multiplies the resolution (2 for the error
/// estimate).
template <class State, class Sens>
void integrateT(const RobotModel& model, const Setup& st, CosseratWorkspace& ws,
                const TubeVector& x, bool full) {
  const int nf = st.nf;
  const int nc = full ? 2 * nf + st.n : nf;
  const TubeVector& alpha = ws.rotation;
  const TubeVector& p = ws.translation;
  State y(2 * nf);
  Sens S = Sens::Zero(2 * nf, nc);
  double energy = 0.0;
  for (int a = 0; a < nf; ++a) {
    const FreeTube& ft = st.f[static_cast<std::size_t>(a)];
    const double sigma = p[ft.tube] + ft.a;
    const double B = sigma > 0.0 ? (ft.L - sigma) / ft.gj : ft.L / ft.gj - sigma / ft.gj_curved;
    const double m0 = ft.c * (x[a] - alpha[ft.tube]);
    y[a] = alpha[ft.tube] + B * m0;
    y[nf + a] = m0;
    energy += 0.5 * B * m0 * m0;
    S(a, a) = B * ft.c;
    S(nf + a, a) = ft.c;
    if (full) {
      S(a, nf + a) = 1.0 - B * ft.c;
      S(nf + a, nf + a) = -ft.c;
      S(a, 2 * nf + ft.tube) = m0 * (sigma > 0.0 ? -1.0 / ft.gj : -1.0 / ft.gj_curved);
    }
  }
  ws.nodes.clear();
  ws.full = full;
  State f(2 * nf), k2(2 * nf), k3(2 * nf), k4(2 * nf), ytmp(2 * nf);
  Sens F(2 * nf, nc), K2(2 * nf, nc), K3(2 * nf, nc), K4(2 * nf, nc), Stmp(2 * nf, nc);
  auto push = [&](double s, std::size_t link) {
    ws.nodes.emplace_back();
    CosseratNode& node = ws.nodes.back();
    node.s = s;
    node.link = static_cast<int>(link);
    node.y = y;
    node.ydot = f;
    node.S = S;
    node.Sdot = F;
  };
  double e1 = 0.0, e2 = 0.0, e3 = 0.0, e4 = 0.0;
  LinkParams prev;
  for (std::size_t j = 0; j < ws.links.size(); ++j) {
    const Link& link = ws.links[j];
    const LinkParams lp = linkParams(st, link, p);
    if (j > 0 && full && link.begin_tube >= 0) {
      // Moving this transition switches the right-hand side from prev's (f holds it at y) to
      // lp's here.
      State fp(2 * nf);
      double ep = 0.0;
      rhs<State, Sens>(lp, nf, y, fp, ep, nullptr, nullptr);
      S.col(2 * nf + link.begin_tube) += f - fp;
    }
    rhs(lp, nf, y, f, e1, &S, &F);
    push(link.s_begin, j);
    const double end = link.s_begin + link.length;
    if (link.length > 0.0 && lp.curved >= 2) {
      const double h = stepLength(model, lp) / ws.refine;
      double s = link.s_begin;
      double node = std::floor(s / h) + 1.0;
      while (s < end) {
        const double s_next = std::min(node * h, end);
        node += 1.0;
        if (!(s_next > s)) continue;
        const double dt = s_next - s;
        ytmp = y + 0.5 * dt * f;
        Stmp = S + 0.5 * dt * F;
        rhs(lp, nf, ytmp, k2, e2, &Stmp, &K2);
        ytmp = y + 0.5 * dt * k2;
        Stmp = S + 0.5 * dt * K2;
        rhs(lp, nf, ytmp, k3, e3, &Stmp, &K3);
        ytmp = y + dt * k3;
        Stmp = S + dt * K3;
        rhs(lp, nf, ytmp, k4, e4, &Stmp, &K4);
        y += dt / 6.0 * (f + 2.0 * k2 + 2.0 * k3 + k4);
        S += dt / 6.0 * (F + 2.0 * K2 + 2.0 * K3 + K4);
        energy += dt / 6.0 * (e1 + 2.0 * e2 + 2.0 * e3 + e4);
        s = s_next;
        rhs(lp, nf, y, f, e1, &S, &F);
        push(s, j);
      }
    } else if (link.length > 0.0) {
      // At most one curved tube: the moments are constant, the angles linear in s (exact).
      const double l = link.length;
      energy += l * e1;
      y.head(nf) += l * f.head(nf);
      S.topRows(nf) += l * F.topRows(nf);
      rhs(lp, nf, y, f, e1, &S, &F);
      push(end, j);
    }
    prev = lp;
  }
  if (full && !ws.links.empty() && ws.links.back().end_tube >= 0) {
    // The tip's transition: beyond it nothing moves (f = 0 there); f holds the last link's
    // right-hand side at y.
    S.col(2 * nf + ws.links.back().end_tube) += f;
  }
  ws.x = x;
  ws.energy = energy;
  ws.residual = y.tail(nf);
  ws.dr_dx = S.block(nf, 0, nf, nf);
  ws.dpsi_dx = S.block(0, 0, nf, nf);
  ws.final_state = y;
  ws.final_sensitivity = S;
  ws.integrated = true;
}

template <int NF>
void integrateFixed(const RobotModel& model, const Setup& st, CosseratWorkspace& ws,
                    const TubeVector& x, bool full) {
  using State = Eigen::Matrix<double, 2 * NF, 1>;
  if (full) {
    integrateT<State, Eigen::Matrix<double, 2 * NF, Eigen::Dynamic, 0, 2 * NF, 3 * kMaxTubes>>(
        model, st, ws, x, full);
  } else {
    integrateT<State, Eigen::Matrix<double, 2 * NF, NF>>(model, st, ws, x, full);
  }
}

/// integrateT with fixed-size state and sensitivity types for 1 to 3 curved tubes (the
/// common robots; Eigen unrolls their small products), dynamic ones above.
void integrate(const RobotModel& model, const Setup& st, CosseratWorkspace& ws, const TubeVector& x,
               bool full) {
  switch (st.nf) {
    case 1:
      return integrateFixed<1>(model, st, ws, x, full);
    case 2:
      return integrateFixed<2>(model, st, ws, x, full);
    case 3:
      return integrateFixed<3>(model, st, ws, x, full);
    default:
      return integrateT<CosseratState, CosseratSensitivity>(model, st, ws, x, full);
  }
}

Eigen::Matrix3d hat(const Eigen::Vector3d& v) {
  Eigen::Matrix3d m;
  m << 0.0, -v.z(), v.y(), v.z(), 0.0, -v.x(), -v.y(), v.x(), 0.0;
  return m;
}

/// exp of the body twist (v, w) in SE(3), smooth at w = 0.
Eigen::Isometry3d expTwist(const Eigen::Vector3d& v, const Eigen::Vector3d& w) {
  const double t2 = w.squaredNorm();
  double A, B, C;
  if (t2 < 1e-6) {
    A = 1.0 - t2 / 6.0 * (1.0 - t2 / 20.0);
    B = 0.5 - t2 / 24.0 * (1.0 - t2 / 30.0);
    C = 1.0 / 6.0 - t2 / 120.0 * (1.0 - t2 / 42.0);
  } else {
    const double t = std::sqrt(t2);
    A = std::sin(t) / t;
    B = (1.0 - std::cos(t)) / t2;
    C = (t - std::sin(t)) / (t2 * t);
  }
  const Eigen::Matrix3d W = hat(w);
  const Eigen::Matrix3d W2 = W * W;
  Eigen::Isometry3d g = Eigen::Isometry3d::Identity();
  g.linear() = Eigen::Matrix3d::Identity() + A * W + B * W2;
  g.translation() = (Eigen::Matrix3d::Identity() + B * W + C * W2) * v;
  return g;
}

Eigen::Isometry3d rotZ(double angle) {
  Eigen::Isometry3d g = Eigen::Isometry3d::Identity();
  g.linear() = Eigen::AngleAxisd(angle, Eigen::Vector3d::UnitZ()).matrix();
  return g;
}

Eigen::Vector3d omegaOf(const Eigen::Vector2d& u) { return {-u.y(), u.x(), 0.0}; }

/// 4th-order Magnus (Simpson) step of length h with the curvatures at the start, middle, end.
Eigen::Isometry3d magnusStep(const Eigen::Vector2d& u0, const Eigen::Vector2d& um,
                             const Eigen::Vector2d& u1, double h) {
  const Eigen::Vector3d w0 = omegaOf(u0), wm = omegaOf(um), w1 = omegaOf(u1);
  const Eigen::Vector3d ez = Eigen::Vector3d::UnitZ();
  const Eigen::Vector3d w = h / 6.0 * (w0 + 4.0 * wm + w1) + h * h / 12.0 * w0.cross(w1);
  const Eigen::Vector3d v = h * ez + h * h / 12.0 * (w0 - w1).cross(ez);
  return expTwist(v, w);
}

/// The exact transform over length l of a link with one curved tube of weight w (u = w e(phi))
/// whose angle phi turns at rate tau (a helix; an arc for tau = 0; straight for w = 0).
Eigen::Isometry3d helix(double w, double tau, double phi, double l) {
  if (w == 0.0) {
    Eigen::Isometry3d g = Eigen::Isometry3d::Identity();
    g.translation().z() = l;
    return g;
  }
  return rotZ(phi) * expTwist(l * Eigen::Vector3d::UnitZ(), l * Eigen::Vector3d(0.0, w, tau)) *
         rotZ(-phi - tau * l);
}

/// Cubic Hermite interpolation between two nodes at fraction t of the way.
template <class V>
V hermite(const V& y0, const V& d0, const V& y1, const V& d1, double h, double t) {
  const double t2 = t * t, t3 = t2 * t;
  return (2 * t3 - 3 * t2 + 1) * y0 + (t3 - 2 * t2 + t) * h * d0 + (-2 * t3 + 3 * t2) * y1 +
         (t3 - t2) * h * d1;
}

TubeVector freeOf(const Setup& st, const TubeVector& psi) {
  TubeVector x(st.nf);
  for (int a = 0; a < st.nf; ++a) x[a] = psi[st.f[static_cast<std::size_t>(a)].tube];
  return x;
}

TubeVector fullOf(const Setup& st, const TubeVector& x, const TubeVector& alpha) {
  TubeVector psi = alpha;
  for (int a = 0; a < st.nf; ++a) psi[st.f[static_cast<std::size_t>(a)].tube] = x[a];
  return psi;
}

/// Total torsional stiffness of each free tube from its actuator to its distal end (N m / rad).
double totalStiffness(const FreeTube& ft) {
  return 1.0 / (ft.L / ft.gj + (ft.length - ft.a) / ft.gj_curved);
}

bool sameState(const CosseratWorkspace& ws, const TubeVector& x) {
  return ws.integrated && ws.x.size() == x.size() && (ws.x.size() == 0 || ws.x == x);
}

/// Inverse of a small square matrix (closed forms up to 3 x 3: the dynamic decompositions cost
/// more than the rest of a Newton iteration); false when it is singular to working precision.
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

/// Eigenvalues (ascending) of a small symmetric matrix, and the eigenvectors when asked.
void symmetricEigen(const FreeMatrix& H, TubeVector& values, FreeMatrix* vectors) {
  const Eigen::Index n = H.rows();
  if (n == 3) {
    Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> eig;
    eig.computeDirect(Eigen::Matrix3d(H),
                      vectors != nullptr ? Eigen::ComputeEigenvectors : Eigen::EigenvaluesOnly);
    values = eig.eigenvalues();
    if (vectors != nullptr) *vectors = eig.eigenvectors();
    return;
  }
  if (n == 2) {
    Eigen::SelfAdjointEigenSolver<Eigen::Matrix2d> eig;
    eig.computeDirect(Eigen::Matrix2d(H),
                      vectors != nullptr ? Eigen::ComputeEigenvectors : Eigen::EigenvaluesOnly);
    values = eig.eigenvalues();
    if (vectors != nullptr) *vectors = eig.eigenvectors();
    return;
  }
  const Eigen::SelfAdjointEigenSolver<FreeMatrix> eig(
      H, vectors != nullptr ? Eigen::ComputeEigenvectors : Eigen::EigenvaluesOnly);
  values = eig.eigenvalues();
  if (vectors != nullptr) *vectors = eig.eigenvectors();
}

/// The distal-angle Hessian (dr/dx) P^{-1}, symmetrised, and P^{-1}; false when P is singular.
bool distalHessian(const CosseratWorkspace& ws, FreeMatrix& H, FreeMatrix& p_inverse) {
  if (!invertSmall(ws.dpsi_dx, p_inverse)) return false;
  H = ws.dr_dx * p_inverse;
  H = 0.5 * (H + H.transpose()).eval();
  return true;
}

double marginFrom(const Setup& st, const CosseratWorkspace& ws) {
  const int nf = st.nf;
  if (nf == 0) return 1.0;
  FreeMatrix H, p_inverse;
  if (!distalHessian(ws, H, p_inverse)) return 0.0;
  for (int a = 0; a < nf; ++a)
    for (int b = 0; b < nf; ++b)
      H(a, b) /= std::sqrt(totalStiffness(st.f[static_cast<std::size_t>(a)]) *
                           totalStiffness(st.f[static_cast<std::size_t>(b)]));
  if (nf == 1) return H(0, 0);
  TubeVector values;
  symmetricEigen(H, values, nullptr);
  return values[0];
}

const CosseratWorkspace& requireSolved(const KinematicsData& data, const char* what) {
  if (!data.cosserat.has_links)
    throw Error(std::string(what) + ": expected a Cosserat solve in the kinematics data, got none");
  return data.cosserat;
}

using JointCols =
    Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, 0, 2 * kMaxTubes, 2 * kMaxTubes>;

/// The alpha and p columns of a full sensitivity in joint order (rows as S).
JointCols jointColumns(const Setup& st, const CosseratSensitivity& S) {
  const int nf = st.nf;
  JointCols out = JointCols::Zero(S.rows(), 2 * st.n);
  for (int a = 0; a < nf; ++a)
    out.col(2 * st.f[static_cast<std::size_t>(a)].tube + 1) = S.col(nf + a);
  for (int t = 0; t < st.n; ++t) out.col(2 * t) = S.col(2 * nf + t);
  return out;
}

/// Full integration at data.psi and dx/dq (nf x 2n); false at a singular or unstable state.
bool equilibriumDerivative(const RobotModel& model, const KinematicsData& data, const Setup& st,
                           JointCols& X) {
  CosseratWorkspace& ws = data.cosserat;
  const TubeVector x = freeOf(st, data.psi);
  if (!(sameState(ws, x) && ws.full)) integrate(model, st, ws, x, true);
  if (!(marginFrom(st, ws) > 0.0)) return false;
  const int nf = st.nf;
  if (nf == 0) {
    X.resize(0, 2 * st.n);
    return true;
  }
  FreeMatrix j_inverse;
  if (!invertSmall(ws.dr_dx, j_inverse)) return false;
  const JointCols rq = jointColumns(st, ws.final_sensitivity).bottomRows(nf);
  X = -j_inverse * rq;
  return true;
}

/// Total sensitivity (2nf x 2n) of a node's state: the joint columns plus x's through dx/dq.
JointCols totalSensitivity(const Setup& st, const CosseratSensitivity& S, const JointCols& X) {
  JointCols t = jointColumns(st, S);
  if (st.nf > 0) t += S.leftCols(st.nf) * X;
  return t;
}

using SpatialJacobian = Eigen::Matrix<double, 6, Eigen::Dynamic, 0, 6, 2 * kMaxTubes>;

/// Ad_g (0, d omega) for the curvature sensitivity of a state: the integrand of the frame's
/// variation.
SpatialJacobian integrand(const Setup& st, const LinkParams& lp, const Eigen::Isometry3d& g,
                          const CosseratState& y, const JointCols& T) {
  const int nf = st.nf;
  Eigen::Matrix<double, 3, Eigen::Dynamic, 0, 3, 2 * kMaxTubes> dw =
      Eigen::Matrix<double, 3, Eigen::Dynamic, 0, 3, 2 * kMaxTubes>::Zero(3, 2 * st.n);
  for (int a = 0; a < nf; ++a) {
    const double w = lp.w[static_cast<std::size_t>(a)];
    if (w == 0.0) continue;
    // du = w (-sin psi, cos psi) dpsi; d omega = (-du_y, du_x, 0).
    dw.row(0) -= (w * std::cos(y[a])) * T.row(a);
    dw.row(1) -= (w * std::sin(y[a])) * T.row(a);
  }
  SpatialJacobian out(6, 2 * st.n);
  const Eigen::Matrix<double, 3, Eigen::Dynamic, 0, 3, 2 * kMaxTubes> rw = g.linear() * dw;
  out.bottomRows<3>() = rw;
  out.topRows<3>() = hat(g.translation()) * rw;
  return out;
}

SpatialJacobian adjointOf(const Eigen::Isometry3d& g, const Eigen::Vector3d& v,
                          const Eigen::Vector3d& w) {
  SpatialJacobian out(6, 1);
  const Eigen::Vector3d rw = g.linear() * w;
  out.block<3, 1>(0, 0) = g.linear() * v + g.translation().cross(rw);
  out.block<3, 1>(3, 0) = rw;
  return out;
}

/// A Newton step below this (rad) is within the quadratic range: its error (about the square
/// of the step in relative terms) is below the solver tolerance's scale.
constexpr double kLinearAcceptance = 1e-6;
/// Newton steps below this (rad) are in the range where energy comparisons are at round-off.
constexpr double kQuadraticRange = 1e-4;

/// Moves the stored integration by the x step dx to first order (every node's state by S dx).
void applyLinearStep(const Setup& st, CosseratWorkspace& ws, const TubeVector& dx) {
  const int nf = st.nf;
  for (CosseratNode& node : ws.nodes) {
    node.y += node.S.leftCols(nf) * dx;
    node.ydot += node.Sdot.leftCols(nf) * dx;
  }
  ws.final_state += ws.final_sensitivity.leftCols(nf) * dx;
  ws.residual = ws.final_state.tail(nf);
  ws.x += dx;
}

}  // namespace

SolveResult solveCosserat(const RobotModel& model, KinematicsData& data, const Configuration& q,
                          const TubeVector& psi0, const SolverOptions& options) {
  CosseratWorkspace& ws = data.cosserat;
  const Setup st = makeSetup(model);
  computeLinks(model, q.translation, ws.links);
  ws.translation = q.translation;
  ws.rotation = q.rotation;
  ws.has_links = true;
  ws.integrated = false;
  SolveResult result;
  result.status = SolveStatus::NotConverged;
  TubeVector x = freeOf(st, psi0);
  integrate(model, st, ws, x, false);
  const int nf = st.nf;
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
      const double floor = 1e-10 * std::max(1.0, lambda.cwiseAbs().maxCoeff());
      TubeVector coeff = vectors.transpose() * r;
      for (int a = 0; a < nf; ++a) coeff[a] /= std::max(std::abs(lambda[a]), floor);
      step = -p_inverse * (vectors * coeff);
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

Eigen::Isometry3d cosseratShape(const RobotModel& model, KinematicsData& data,
                                const TubeVector& psi) {
  CosseratWorkspace& ws = data.cosserat;
  requireSolved(data, "cosserat shape");
  const Setup st = makeSetup(model);
  const TubeVector x = freeOf(st, psi);
  if (!sameState(ws, x)) integrate(model, st, ws, x, false);
  data.links.clear();
  data.link_curvature.clear();
  data.link_frames.clear();
  Eigen::Isometry3d g = Eigen::Isometry3d::Identity();
  data.link_frames.push_back(g);
  auto piece = [&](const Link& link, double s0, double length, bool first, bool last,
                   const Eigen::Vector2d& u, const Eigen::Isometry3d& end) {
    Link p = link;
    p.s_begin = s0;
    p.length = length;
    p.begin_tube = first ? link.begin_tube : -1;
    p.end_tube = last ? link.end_tube : -1;
    data.links.push_back(p);
    data.link_curvature.push_back(u);
    data.link_frames.push_back(end);
  };
  std::size_t k = 0;
  for (std::size_t j = 0; j < ws.links.size(); ++j) {
    const Link& link = ws.links[j];
    const LinkParams lp = linkParams(st, link, ws.translation);
    const std::size_t k0 = k;
    while (k < ws.nodes.size() && ws.nodes[k].link == static_cast<int>(j)) ++k;
    const CosseratNode& a = ws.nodes[k0];
    if (k - k0 < 2) {  // zero length
      piece(link, link.s_begin, 0.0, true, true, curvatureOf(lp, st.nf, a.y), g);
      continue;
    }
    if (lp.curved >= 2) {
      for (std::size_t m = k0; m + 1 < k; ++m) {
        const CosseratNode& b0 = ws.nodes[m];
        const CosseratNode& b1 = ws.nodes[m + 1];
        const double h = b1.s - b0.s;
        const Eigen::Vector2d um =
            curvatureOf(lp, st.nf, hermite(b0.y, b0.ydot, b1.y, b1.ydot, h, 0.5));
        g = g * magnusStep(curvatureOf(lp, st.nf, b0.y), um, curvatureOf(lp, st.nf, b1.y), h);
        piece(link, b0.s, h, m == k0, m + 2 == k, um, g);
      }
      continue;
    }
    double w = 0.0, tau = 0.0, phi = 0.0;
    for (int c = 0; c < st.nf; ++c)
      if (lp.w[static_cast<std::size_t>(c)] != 0.0) {
        w = lp.w[static_cast<std::size_t>(c)];
        phi = a.y[c];
        tau = a.ydot[c];
      }
    const double l = link.length;
    const int pieces =
        w == 0.0 ? 1 : std::max(1, static_cast<int>(std::ceil(std::abs(tau) * l / kPieceTurn)));
    const Eigen::Isometry3d start = g;
    for (int m = 0; m < pieces; ++m) {
      const double s0 = l * m / pieces, s1 = l * (m + 1) / pieces;
      g = start * helix(w, tau, phi, s1);
      const double mid = phi + tau * 0.5 * (s0 + s1);
      piece(link, link.s_begin + s0, s1 - s0, m == 0, m + 1 == pieces,
            Eigen::Vector2d(w * std::cos(mid), w * std::sin(mid)), g);
    }
  }
  const int inner = st.n - 1;
  const int fi = st.index[static_cast<std::size_t>(inner)];
  ws.tip_roll = fi >= 0 ? ws.final_state[fi] : ws.rotation[inner];
  Eigen::Isometry3d tip = g;
  tip.linear() = g.linear() * Eigen::AngleAxisd(ws.tip_roll, Eigen::Vector3d::UnitZ()).matrix();
  return tip;
}

double cosseratMargin(const RobotModel& model, const KinematicsData& data, const TubeVector& psi) {
  CosseratWorkspace& ws = data.cosserat;
  requireSolved(data, "cosserat margin");
  const Setup st = makeSetup(model);
  const TubeVector x = freeOf(st, psi);
  if (!sameState(ws, x)) integrate(model, st, ws, x, false);
  return marginFrom(st, ws);
}

bool cosseratEquilibriumJacobian(
    const RobotModel& model, const KinematicsData& data,
    Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, 0, kMaxTubes, 2 * kMaxTubes>& dpsi_dq) {
  requireSolved(data, "cosserat equilibrium Jacobian");
  const Setup st = makeSetup(model);
  JointCols X;
  if (!equilibriumDerivative(model, data, st, X)) return false;
  dpsi_dq.setZero(st.n, 2 * st.n);
  for (int i = 0; i < st.n; ++i) dpsi_dq(i, 2 * i + 1) = 1.0;
  for (int a = 0; a < st.nf; ++a) dpsi_dq.row(st.f[static_cast<std::size_t>(a)].tube) = X.row(a);
  return true;
}

bool cosseratFrameJacobian(const RobotModel& model, const KinematicsData& data, double s_query,
                           Eigen::Matrix<double, 6, Eigen::Dynamic, 0, 6, 2 * kMaxTubes>& J,
                           Eigen::Isometry3d* frame) {
  const CosseratWorkspace& ws = requireSolved(data, "cosserat Jacobian");
  const Setup st = makeSetup(model);
  JointCols X;
  if (!equilibriumDerivative(model, data, st, X)) return false;
  const int nf = st.nf;
  const bool tip = s_query < 0.0;
  SpatialJacobian V = SpatialJacobian::Zero(6, 2 * st.n);
  Eigen::Isometry3d g = Eigen::Isometry3d::Identity();
  bool reached = false;
  LinkParams prev;
  std::size_t k = 0;
  // Simpson over [s0, se] inside a piece: g0 at s0; frames, states and sensitivities at the
  // middle and the end from `at`.
  auto simpson = [&](const LinkParams& lp, double s0, double se, const Eigen::Isometry3d& g0,
                     auto&& at) {
    Eigen::Isometry3d gm, ge;
    CosseratState ym, ye, y0;
    JointCols Tm, Te, T0;
    at(s0, y0, T0, nullptr);
    at(0.5 * (s0 + se), ym, Tm, &gm);
    at(se, ye, Te, &ge);
    V += (se - s0) / 6.0 *
         (integrand(st, lp, g0, y0, T0) + 4.0 * integrand(st, lp, gm, ym, Tm) +
          integrand(st, lp, ge, ye, Te));
    return ge;
  };
  for (std::size_t j = 0; j < ws.links.size() && !reached; ++j) {
    const Link& link = ws.links[j];
    const LinkParams lp = linkParams(st, link, ws.translation);
    const std::size_t k0 = k;
    while (k < ws.nodes.size() && ws.nodes[k].link == static_cast<int>(j)) ++k;
    const CosseratNode& a = ws.nodes[k0];
    if (!tip && link.s_begin >= s_query && j > 0) {
      reached = true;
      break;
    }
    if (j > 0 && link.begin_tube >= 0) {
      const Eigen::Vector3d dw =
          omegaOf(curvatureOf(prev, nf, a.y)) - omegaOf(curvatureOf(lp, nf, a.y));
      V.col(2 * link.begin_tube) += adjointOf(g, Eigen::Vector3d::Zero(), dw);
    }
    prev = lp;
    if (k - k0 < 2) continue;
    if (lp.curved >= 2) {
      for (std::size_t m = k0; m + 1 < k && !reached; ++m) {
        const CosseratNode& b0 = ws.nodes[m];
        const CosseratNode& b1 = ws.nodes[m + 1];
        const double h = b1.s - b0.s;
        const double se = tip ? b1.s : std::min(b1.s, s_query);
        const JointCols T0 = totalSensitivity(st, b0.S, X), T1 = totalSensitivity(st, b1.S, X);
        const JointCols D0 = totalSensitivity(st, b0.Sdot, X);
        const JointCols D1 = totalSensitivity(st, b1.Sdot, X);
        const Eigen::Isometry3d g0 = g;
        const Eigen::Vector2d u0 = curvatureOf(lp, nf, b0.y);
        auto at = [&](double s, CosseratState& y, JointCols& T, Eigen::Isometry3d* gs) {
          const double t = (s - b0.s) / h;
          y = hermite(b0.y, b0.ydot, b1.y, b1.ydot, h, t);
          T = hermite(T0, D0, T1, D1, h, t);
          if (gs == nullptr) return;
          const Eigen::Vector2d um =
              curvatureOf(lp, nf, hermite(b0.y, b0.ydot, b1.y, b1.ydot, h, 0.5 * t));
          *gs = g0 * magnusStep(u0, um, curvatureOf(lp, nf, y), s - b0.s);
        };
        // At se = b1.s the Hermite values are b1's exactly: ge is the shape's step.
        g = simpson(lp, b0.s, se, g0, at);
        if (se < b1.s) reached = true;
      }
      continue;
    }
    double w = 0.0, tau = 0.0, phi = 0.0;
    for (int c = 0; c < nf; ++c)
      if (lp.w[static_cast<std::size_t>(c)] != 0.0) {
        w = lp.w[static_cast<std::size_t>(c)];
        phi = a.y[c];
        tau = a.ydot[c];
      }
    const double l = link.length;
    const double end = tip ? a.s + l : std::min(a.s + l, s_query);
    const Eigen::Isometry3d start = g;
    if (w != 0.0) {
      const JointCols Ta = totalSensitivity(st, a.S, X), Da = totalSensitivity(st, a.Sdot, X);
      auto at = [&](double s, CosseratState& y, JointCols& T, Eigen::Isometry3d* gs) {
        y = a.y + (s - a.s) * a.ydot;
        T = Ta + (s - a.s) * Da;
        if (gs != nullptr) *gs = start * helix(w, tau, phi, s - a.s);
      };
      const int pieces = std::max(
          1, static_cast<int>(std::ceil((std::abs(w) + std::abs(tau)) * l / kQuadratureTurn)));
      for (int m = 0; m < pieces; ++m) {
        const double s0 = a.s + l * m / pieces;
        const double s1 = std::min(a.s + l * (m + 1) / pieces, end);
        if (s1 <= s0) break;
        simpson(lp, s0, s1, start * helix(w, tau, phi, s0 - a.s), at);
      }
    }
    g = start * helix(w, tau, phi, end - a.s);
    if (end < a.s + l) reached = true;
  }
  const int n = st.n;
  if (tip && !ws.links.empty() && ws.links.back().end_tube >= 0)
    V.col(2 * ws.links.back().end_tube) +=
        adjointOf(g, Eigen::Vector3d::UnitZ(), omegaOf(curvatureOf(prev, nf, ws.nodes.back().y)));
  J.resize(6, 2 * n);
  const Eigen::Vector3d point = g.translation();
  for (int c = 0; c < 2 * n; ++c) {
    const Eigen::Vector3d v = V.block<3, 1>(0, c), w = V.block<3, 1>(3, c);
    J.block<3, 1>(0, c) = v + w.cross(point);
    J.block<3, 1>(3, c) = w;
  }
  Eigen::Isometry3d out = g;
  if (tip) {
    const int fi = st.index[static_cast<std::size_t>(n - 1)];
    Eigen::Matrix<double, 1, Eigen::Dynamic, Eigen::RowMajor, 1, 2 * kMaxTubes> droll =
        Eigen::Matrix<double, 1, Eigen::Dynamic, Eigen::RowMajor, 1, 2 * kMaxTubes>::Zero(1, 2 * n);
    if (fi >= 0) {
      droll = totalSensitivity(st, ws.final_sensitivity, X).row(fi);
    } else {
      droll(0, 2 * (n - 1) + 1) = 1.0;
    }
    J.bottomRows<3>() += g.linear().col(2) * droll;
    out.linear() = g.linear() * Eigen::AngleAxisd(ws.tip_roll, Eigen::Vector3d::UnitZ()).matrix();
  }
  if (frame != nullptr) *frame = out;
  return true;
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
  fine.cosserat.refine = 2.0;
  const SolveResult a = solveCosserat(model, coarse, q, psi, tight);
  const SolveResult b = solveCosserat(model, fine, q, a.psi, tight);
  if (a.status != SolveStatus::Converged || b.status != SolveStatus::Converged)
    return std::numeric_limits<double>::quiet_NaN();
  const Eigen::Vector3d pa = cosseratShape(model, coarse, a.psi).translation();
  const Eigen::Vector3d pb = cosseratShape(model, fine, b.psi).translation();
  return 16.0 / 15.0 * (pa - pb).norm();
}

}  // namespace cannula::kinematics

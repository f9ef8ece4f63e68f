/// The Cosserat model's integrator (cosserat.hpp): the torsion ODE with its sensitivities along
/// the links, the frame steps, and the shape drawn from an integration.

#include <Eigen/Geometry>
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

namespace {

constexpr double kLengthTolerance = 1e-12;  // m
/// A helix link is cut into pieces over which its bending plane turns by at most this (rad).
constexpr double kPieceTurn = 0.05;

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

template <class State, class Sens>
void integrateT(const RobotModel& model, const Setup& st, CosseratWorkspace& ws,
                const TubeVector& x, bool full) {
  const int nf = st.free_count;
  const int nc = full ? 2 * nf + st.tube_count : nf;
  const TubeVector& alpha = ws.rotation;
  const TubeVector& p = ws.translation;
  State y(2 * nf);
  Sens S = Sens::Zero(2 * nf, nc);
  double energy = 0.0;
  for (int a = 0; a < nf; ++a) {
    const FreeTube& ft = st.free[static_cast<std::size_t>(a)];
    const double sigma = p[ft.tube] + ft.first_curve_offset;
    // The compliance behind the base (>= 0: a transmission that ends within 1e-12 m of the
    // base may round to -1e-17).
    const double B =
        std::max(0.0, sigma > 0.0 ? (ft.transmission_length - sigma) / ft.torsional_stiffness
                                  : ft.transmission_length / ft.torsional_stiffness -
                                        sigma / ft.curved_torsional_stiffness);
    const double m0 = ft.transmission_stiffness * (x[a] - alpha[ft.tube]);
    y[a] = alpha[ft.tube] + B * m0;
    y[nf + a] = m0;
    energy += 0.5 * B * m0 * m0;
    S(a, a) = B * ft.transmission_stiffness;
    S(nf + a, a) = ft.transmission_stiffness;
    if (full) {
      S(a, nf + a) = 1.0 - B * ft.transmission_stiffness;
      S(nf + a, nf + a) = -ft.transmission_stiffness;
      S(a, 2 * nf + ft.tube) =
          m0 * (sigma > 0.0 ? -1.0 / ft.torsional_stiffness : -1.0 / ft.curved_torsional_stiffness);
    }
  }
  ws.nodes.clear();
  ws.conjugate_node = -1;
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

}  // namespace

namespace detail {

LinkParams linkParams(const Setup& st, const Link& link, const TubeVector& translation) {
  LinkParams lp;
  lp.K = link.stiffness_sum > 0.0 ? link.stiffness_sum : 1.0;
  for (int a = 0; a < st.free_count; ++a) {
    const FreeTube& ft = st.free[static_cast<std::size_t>(a)];
    const auto ua = static_cast<std::size_t>(a);
    if (((link.present >> ft.tube) & 1u) == 0u) continue;
    const double local = link.s_begin + 0.5 * link.length - translation[ft.tube];
    lp.invG[ua] =
        1.0 / (local >= ft.first_curve_offset - kLengthTolerance ? ft.curved_torsional_stiffness
                                                                 : ft.torsional_stiffness);
    const double kappa = link.curvature[static_cast<std::size_t>(ft.tube)];
    if (kappa == 0.0) continue;
    lp.kk[ua] = ft.bending_stiffness * kappa;
    lp.w[ua] = lp.kk[ua] / lp.K;
    lp.kappa += std::abs(lp.w[ua]);
    ++lp.curved;
  }
  if (lp.curved >= 2) {
    double omega2 = 0.0;
    double total = 0.0;
    for (int a = 0; a < st.free_count; ++a) total += std::abs(lp.kk[static_cast<std::size_t>(a)]);
    for (int a = 0; a < st.free_count; ++a) {
      const auto ua = static_cast<std::size_t>(a);
      if (lp.kk[ua] == 0.0) continue;
      omega2 = std::max(omega2,
                        std::abs(lp.kk[ua]) / lp.K * lp.invG[ua] * (total - std::abs(lp.kk[ua])));
    }
    lp.omega = std::sqrt(omega2);
  }
  return lp;
}

/// integrateT with fixed-size state and sensitivity types for 1 to 3 curved tubes (the
/// common robots; Eigen unrolls their small products), dynamic ones above.
void integrate(const RobotModel& model, const Setup& st, CosseratWorkspace& ws, const TubeVector& x,
               bool full) {
  switch (st.free_count) {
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

}  // namespace detail

Eigen::Isometry3d cosseratShape(const RobotModel& model, KinematicsData& data,
                                const TubeVector& psi) {
  CosseratWorkspace& ws = *data.cosserat;
  requireSolved(data, "cosserat shape");
  const Setup& st = model.cosseratConstants();
  const TubeVector x = freeOf(st, psi);
  if (!sameState(ws, x)) integrate(model, st, ws, x, false);
  data.pieces.clear();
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
    data.pieces.push_back(p);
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
      piece(link, link.s_begin, 0.0, true, true, curvatureOf(lp, st.free_count, a.y), g);
      continue;
    }
    if (lp.curved >= 2) {
      for (std::size_t m = k0; m + 1 < k; ++m) {
        const CosseratNode& b0 = ws.nodes[m];
        const CosseratNode& b1 = ws.nodes[m + 1];
        const double h = b1.s - b0.s;
        const Eigen::Vector2d um =
            curvatureOf(lp, st.free_count, hermite(b0.y, b0.ydot, b1.y, b1.ydot, h, 0.5));
        g = g * magnusStep(curvatureOf(lp, st.free_count, b0.y), um,
                           curvatureOf(lp, st.free_count, b1.y), h);
        piece(link, b0.s, h, m == k0, m + 2 == k, um, g);
      }
      continue;
    }
    double w = 0.0, tau = 0.0, phi = 0.0;
    for (int c = 0; c < st.free_count; ++c)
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
  const int inner = st.tube_count - 1;
  const int fi = st.free_index[static_cast<std::size_t>(inner)];
  ws.tip_roll = fi >= 0 ? ws.final_state[fi] : ws.rotation[inner];
  Eigen::Isometry3d tip = g;
  tip.linear() = g.linear() * Eigen::AngleAxisd(ws.tip_roll, Eigen::Vector3d::UnitZ()).matrix();
  return tip;
}

}  // namespace cannula::kinematics

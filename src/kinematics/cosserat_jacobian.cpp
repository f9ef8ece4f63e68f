/// The Cosserat model's Jacobians (cosserat.hpp, jacobian.hpp): dpsi/dq by implicit
/// differentiation of the shooting residual, and frame Jacobians by Simpson's rule on the
/// integration pieces.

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

/// Quadrature sub-pieces of the Jacobian in exact links: at most this much bending and turning
/// (rad) each (Simpson's error is then below 1e-6 of the integrand).
constexpr double kQuadratureTurn = 0.2;

/// Sensitivities of a state (2 nf rows) per joint (2n columns).
using JointCols = JointMatrix;

/// The alpha and p columns of a full sensitivity in joint order (rows as S).
JointCols jointColumns(const Setup& st, const CosseratSensitivity& S) {
  const int nf = st.free_count;
  JointCols out = JointCols::Zero(S.rows(), 2 * st.tube_count);
  for (int a = 0; a < nf; ++a)
    out.col(2 * st.free[static_cast<std::size_t>(a)].tube + 1) = S.col(nf + a);
  for (int t = 0; t < st.tube_count; ++t) out.col(2 * t) = S.col(2 * nf + t);
  return out;
}

/// Full integration at data.psi and dx/dq (nf x 2n); false at a singular or unstable state.
bool equilibriumDerivative(const RobotModel& model, KinematicsData& data, const Setup& st,
                           JointCols& X) {
  CosseratWorkspace& ws = *data.cosserat;
  const TubeVector x = freeOf(st, data.psi);
  if (!(sameState(ws, x) && ws.full)) integrate(model, st, ws, x, true);
  if (!(marginFrom(st, ws) > 0.0)) return false;
  const int nf = st.free_count;
  if (nf == 0) {
    X.resize(0, 2 * st.tube_count);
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
  if (st.free_count > 0) t += S.leftCols(st.free_count) * X;
  return t;
}

/// Columns of spatial twists (v, w) per joint, in the base frame.
using SpatialJacobian = Jacobian;

/// Ad_g (0, d omega) for the curvature sensitivity of a state: the integrand of the frame's
/// variation.
SpatialJacobian integrand(const Setup& st, const LinkParams& lp, const Eigen::Isometry3d& g,
                          const CosseratState& y, const JointCols& T) {
  const int nf = st.free_count;
  Eigen::Matrix<double, 3, Eigen::Dynamic, 0, 3, 2 * kMaxTubes> dw =
      Eigen::Matrix<double, 3, Eigen::Dynamic, 0, 3, 2 * kMaxTubes>::Zero(3, 2 * st.tube_count);
  for (int a = 0; a < nf; ++a) {
    const double w = lp.w[static_cast<std::size_t>(a)];
    if (w == 0.0) continue;
    // du = w (-sin psi, cos psi) dpsi; d omega = (-du_y, du_x, 0).
    dw.row(0) -= (w * std::cos(y[a])) * T.row(a);
    dw.row(1) -= (w * std::sin(y[a])) * T.row(a);
  }
  SpatialJacobian out(6, 2 * st.tube_count);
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

}  // namespace

bool cosseratEquilibriumJacobian(const RobotModel& model, KinematicsData& data,
                                 EquilibriumJacobian& dpsi_dq) {
  requireSolved(data, "cosserat equilibrium Jacobian");
  const Setup& st = model.cosseratConstants();
  JointCols X;
  if (!equilibriumDerivative(model, data, st, X)) return false;
  dpsi_dq.setZero(st.tube_count, 2 * st.tube_count);
  for (int i = 0; i < st.tube_count; ++i) dpsi_dq(i, 2 * i + 1) = 1.0;
  for (int a = 0; a < st.free_count; ++a)
    dpsi_dq.row(st.free[static_cast<std::size_t>(a)].tube) = X.row(a);
  return true;
}

bool cosseratFrameJacobian(const RobotModel& model, KinematicsData& data, double s_query,
                           Jacobian& J, Eigen::Isometry3d* frame) {
  const CosseratWorkspace& ws = requireSolved(data, "cosserat Jacobian");
  const Setup& st = model.cosseratConstants();
  JointCols X;
  if (!equilibriumDerivative(model, data, st, X)) return false;
  const int nf = st.free_count;
  const bool tip = s_query < 0.0;
  SpatialJacobian V = SpatialJacobian::Zero(6, 2 * st.tube_count);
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
  const int n = st.tube_count;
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
    const int fi = st.free_index[static_cast<std::size_t>(n - 1)];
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

}  // namespace cannula::kinematics

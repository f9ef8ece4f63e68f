#include "cannula/kinematics/shape.hpp"

#include <cmath>

#include "cannula/error.hpp"
#include "shape_detail.hpp"

namespace cannula::kinematics {

namespace {

// The smooth functions of t = theta^2 behind the SO(3)/SE(3) exponentials:
// a = sin(th)/th, b = (1 - cos th)/th^2, c = (th - sin th)/th^3 and the derivatives da/dt,
// db/dt. Below t = 1e-2 their power series (8 terms, truncation below 1e-30) replace the
// closed forms, which lose digits to cancellation there.
struct ArcFunctions {
  double a, b, c, da, db;
};

ArcFunctions arcFunctions(double t) {
  ArcFunctions f{};
  if (t < 1e-2) {
    // a = sum (-t)^k/(2k+1)!, b = sum (-t)^k/(2k+2)!, c = sum (-t)^k/(2k+3)!
    double power = 1.0;   // (-t)^k
    double dpower = 0.0;  // d/dt (-t)^k = -k (-t)^(k-1)
    double fact = 1.0;    // (2k+1)!
    for (int k = 0; k < 8; ++k) {
      if (k > 0) fact *= (2.0 * k) * (2.0 * k + 1.0);
      const double f1 = fact, f2 = fact * (2.0 * k + 2.0), f3 = f2 * (2.0 * k + 3.0);
      f.a += power / f1;
      f.b += power / f2;
      f.c += power / f3;
      f.da += dpower / f1;
      f.db += dpower / f2;
      dpower = -(k + 1.0) * power;
      power *= -t;
    }
    return f;
  }
  const double th = std::sqrt(t);
  const double s = std::sin(th), co = std::cos(th), h = std::sin(0.5 * th);
  const double one_minus_cos = 2.0 * h * h;
  f.a = s / th;
  f.b = one_minus_cos / t;
  f.c = (th - s) / (t * th);
  f.da = (th * co - s) / (2.0 * t * th);
  f.db = (th * s - 2.0 * one_minus_cos) / (2.0 * t * t);
  return f;
}

// The transform over an arc and the pieces its derivatives reuse.
struct ArcCore {
  ArcFunctions f;
  Eigen::Matrix3d w_hat, w_hat2;  // [w]x and [w]x^2 for w = length (-u_y, u_x, 0)
  Eigen::Isometry3d transform;
};

ArcCore arcCore(const Eigen::Vector2d& u, double length) {
  ArcCore core;
  const double wx = -u.y() * length;
  const double wy = u.x() * length;
  const double t = wx * wx + wy * wy;  // theta^2
  core.f = arcFunctions(t);
  core.w_hat << 0.0, 0.0, wy, 0.0, 0.0, -wx, -wy, wx, 0.0;
  core.w_hat2 << -wy * wy, wx * wy, 0.0, wx * wy, -wx * wx, 0.0, 0.0, 0.0, -t;
  core.transform = Eigen::Isometry3d::Identity();
  core.transform.linear() =
      Eigen::Matrix3d::Identity() + core.f.a * core.w_hat + core.f.b * core.w_hat2;
  // p = length (I + b [w] + c [w]^2) e3 = (b l^2 u_x, b l^2 u_y, a l)
  const double l2 = length * length;
  core.transform.translation() << core.f.b * l2 * u.x(), core.f.b * l2 * u.y(), core.f.a * length;
  return core;
}

void requireArc(const Eigen::Vector2d& u, double length) {
  if (!(length >= 0.0) || !std::isfinite(length))
    throw Error("arc length: expected a finite length >= 0 (m), got " + numberText(length));
  if (!u.allFinite())
    throw Error("arc curvature: expected a finite curvature vector (1/m), got (" +
                numberText(u.x()) + ", " + numberText(u.y()) + ")");
}

}  // namespace

Eigen::Isometry3d arcTransform(const Eigen::Vector2d& u, double length) {
  requireArc(u, length);
  return arcCore(u, length).transform;
}

ArcDerivatives arcTransformDerivatives(const Eigen::Vector2d& u, double length) {
  requireArc(u, length);
  return detail::arcTransformDerivativesUnchecked(u, length);
}

Eigen::Isometry3d detail::arcTransformUnchecked(const Eigen::Vector2d& u, double length) {
  return arcCore(u, length).transform;
}

ArcDerivatives detail::arcTransformDerivativesUnchecked(const Eigen::Vector2d& u, double length) {
  const double l = length, l2 = l * l;
  const ArcCore core = arcCore(u, length);
  const ArcFunctions& f = core.f;
  ArcDerivatives d;
  d.transform = core.transform;
  // Angular: dR R^T = [J_l(w) dw]x with the left Jacobian J_l(w) = I + b [w] + c [w]^2;
  // dw/dl = (-u_y, u_x, 0), dw/du_x = (0, l, 0), dw/du_y = (-l, 0, 0). J_l(w) w = w.
  const Eigen::Matrix3d jl = Eigen::Matrix3d::Identity() + f.b * core.w_hat + f.c * core.w_hat2;
  d.omega.col(0) << -u.y(), u.x(), 0.0;
  d.omega.col(1) = jl.col(1) * l;
  d.omega.col(2) = -jl.col(0) * l;
  // Linear: dp/dl is the end tangent; p = (b l^2 u_x, b l^2 u_y, a l) with t = l^2 |u|^2.
  d.dp.col(0) = d.transform.linear().col(2);
  const double l4 = l2 * l2;
  d.dp.col(1) << l2 * (f.b + 2.0 * f.db * l2 * u.x() * u.x()), 2.0 * f.db * l4 * u.x() * u.y(),
      2.0 * f.da * l2 * l * u.x();
  d.dp.col(2) << 2.0 * f.db * l4 * u.x() * u.y(), l2 * (f.b + 2.0 * f.db * l2 * u.y() * u.y()),
      2.0 * f.da * l2 * l * u.y();
  return d;
}

ArcParameters arcParameters(const Eigen::Vector2d& u, double length) {
  ArcParameters arc;
  arc.length = length;
  arc.curvature = u.norm();
  arc.bending_plane = arc.curvature > 0.0 ? std::atan2(u.y(), u.x()) : 0.0;
  return arc;
}

}  // namespace cannula::kinematics

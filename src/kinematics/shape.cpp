#include "cannula/kinematics/shape.hpp"

#include <cmath>

namespace cannula::kinematics {

Eigen::Isometry3d arcTransform(const Eigen::Vector2d& u, double length) {
  // omega * length = (-u_y, u_x, 0) * length; theta = |omega| length.
  const double wx = -u.y() * length;
  const double wy = u.x() * length;
  const double theta2 = wx * wx + wy * wy;
  double a, b, c;  // sin(t)/t, (1 - cos t)/t^2, (t - sin t)/t^3
  if (theta2 < 1e-6) {
    a = 1.0 - theta2 / 6.0 * (1.0 - theta2 / 20.0);
    b = 0.5 - theta2 / 24.0 * (1.0 - theta2 / 30.0);
    c = 1.0 / 6.0 - theta2 / 120.0 * (1.0 - theta2 / 42.0);
  } else {
    const double theta = std::sqrt(theta2);
    const double s = std::sin(theta);
    const double half = std::sin(0.5 * theta);
    a = s / theta;
    b = 2.0 * half * half / theta2;
    c = (theta - s) / (theta2 * theta);
  }
  // [w]x with w = (wx, wy, 0); [w]x^2 = w w^T - theta^2 I.
  Eigen::Matrix3d wx_hat;
  wx_hat << 0.0, 0.0, wy, 0.0, 0.0, -wx, -wy, wx, 0.0;
  Eigen::Matrix3d wx_hat2;
  wx_hat2 << -wy * wy, wx * wy, 0.0, wx * wy, -wx * wx, 0.0, 0.0, 0.0, -theta2;
  Eigen::Isometry3d t = Eigen::Isometry3d::Identity();
  t.linear() = Eigen::Matrix3d::Identity() + a * wx_hat + b * wx_hat2;
  // p = length (I + b [w] + c [w]^2) e3
  t.translation() = length * (Eigen::Vector3d::UnitZ() + b * wx_hat.col(2) + c * wx_hat2.col(2));
  return t;
}

ArcParameters arcParameters(const Eigen::Vector2d& u, double length) {
  ArcParameters arc;
  arc.length = length;
  arc.curvature = u.norm();
  arc.bending_plane = arc.curvature > 0.0 ? std::atan2(u.y(), u.x()) : 0.0;
  return arc;
}

}  // namespace cannula::kinematics

#pragma once
/// \file
/// Shape of the backbone: each link is a circular arc (docs/model.md section 4).
///
/// Link j's curvature vector, in the rotation-minimising frame at its start, is
/// u_j = (1/K_j) sum_i k_i kappa_ij (cos psi_i, sin psi_i) (1/m). The body twist over the link is
/// v = (0, 0, 1), omega = (-u_y, u_x, 0), so the backbone bends towards (u_x, u_y) and the frame
/// does not rotate about its own z axis. Every formula here stays smooth at u = 0 (straight
/// links, curvatures that cancel): none divides by the curvature.

#include <Eigen/Geometry>

namespace cannula::kinematics {

/// Arc parameters of one link.
struct ArcParameters {
  double length = 0.0;         ///< m
  double curvature = 0.0;      ///< |u| (1/m)
  double bending_plane = 0.0;  ///< phi = atan2(u_y, u_x) (rad); 0 for a straight link
};

/// The rigid transform from the frame at the start of an arc to the frame at arc length `length`
/// (m) along it, for the curvature vector u (1/m) expressed in the start frame.
/// Precondition: finite inputs, length >= 0; throws cannula::Error naming the input otherwise.
Eigen::Isometry3d arcTransform(const Eigen::Vector2d& u, double length);

/// An arc transform with its derivatives with respect to the arc's length and curvature vector,
/// all in the frame at the arc's start: dp.col(k) is the derivative of the end position and
/// omega.col(k) the angular velocity (dR R^T)^vee of the end frame, for k = 0: length (per m),
/// k = 1, 2: u_x, u_y (per 1/m). Exact and smooth at u = 0.
struct ArcDerivatives {
  Eigen::Isometry3d transform = Eigen::Isometry3d::Identity();
  Eigen::Matrix3d dp = Eigen::Matrix3d::Zero();
  Eigen::Matrix3d omega = Eigen::Matrix3d::Zero();
};

/// arcTransform(u, length) and its derivatives. Precondition: finite inputs, length >= 0; throws
/// cannula::Error naming the input otherwise.
ArcDerivatives arcTransformDerivatives(const Eigen::Vector2d& u, double length);

/// Arc parameters from a curvature vector and a length.
ArcParameters arcParameters(const Eigen::Vector2d& u, double length);

}  // namespace cannula::kinematics

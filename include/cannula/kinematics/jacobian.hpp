#pragma once
/// \file
/// Jacobians of the tip pose and of backbone points with respect to the joints.
///
/// Layout: 6 x 2n, columns in the order of Configuration::toVector() (p_0, alpha_0, p_1, ...),
/// in SI (a translation column is per metre, a rotation column per radian). Rows 0-2 are the
/// linear velocity of the point, rows 3-5 the angular velocity of the frame:
/// - Frame::Base: both expressed in the robot base frame (the point's velocity, not the
///   spatial twist's linear part);
/// - Frame::Tip: both expressed in the moving frame itself (R^T times the base-frame rows).
///
/// The analytic Jacobian differentiates the product of arc transforms exactly: link lengths move
/// with the translations of the tubes whose transition points bound them, link curvatures move
/// with psi, and psi moves with q through the equilibrium, dpsi/dq = -H^{-1} d(grad U)/dq
/// (implicit differentiation). Every term stays smooth at zero curvature. Where transition
/// points coincide (a zero-length link) the Jacobian is the one-sided derivative for the link
/// order computeLinks chose; translations that cross a transition are kinks of the kinematics.
/// At a snap (singular Hessian) dpsi/dq does not exist: the functions then report failure.
///
/// Under the Cosserat model (cosserat.hpp) the same functions propagate the sensitivities of the
/// torsion ODE alongside its state (RK4 on the variational equations; a moving transition adds
/// the jump of the right-hand side there), eliminate the shooting unknowns by implicit
/// differentiation of the distal-moment residual, and integrate the frame's variation
/// int Ad_g(s) d(xi)(s) ds by Simpson's rule on the integration pieces (exact links are
/// subdivided for it). This is the derivative of the ODE solution; it agrees with finite
/// differences of the discrete solution to the integration error's derivative (about 1e-6
/// relative at the default resolution).
///
/// Every function here takes the KinematicsData non-const: under the Cosserat model it may
/// integrate again (with the sensitivities) and refill the workspace of data; the shape, psi and
/// the links of data are left as they are.

#include <Eigen/Core>

#include "cannula/kinematics/forward_kinematics.hpp"
#include "cannula/kinematics/types.hpp"

namespace cannula::kinematics {

enum class Frame { Base, Tip };

/// dpsi/dq (n x 2n) at the equilibrium psi stored in data (after forwardKinematics at q).
/// Returns false when the Hessian there is not positive definite (at or past a snap). Throws
/// cannula::Error when data is not of this model (requireDataOf) or holds no solveAt /
/// forwardKinematics state.
bool equilibriumJacobian(const RobotModel& model, KinematicsData& data,
                         EquilibriumJacobian& dpsi_dq);

/// dpsi/dq times a joint direction dq (one linear solve): the tangent of the equilibrium branch
/// along dq (2n entries: translation (m/unit), rotation (rad/unit) of tube 1, then tube 2, ...;
/// any common unit of progress), at data.psi for the configuration of the last solveAt on data.
/// Returns false when the Hessian is not positive definite. Throws cannula::Error when dq is not
/// of 2n finite entries, or data is not of this model or holds no solveAt state.
bool equilibriumTangent(const RobotModel& model, KinematicsData& data, const JointVector& dq,
                        TubeVector& dpsi);

/// Analytic Jacobian of the tip pose (the tool frame of forward_kinematics.hpp) at the state of
/// the last successful forwardKinematics call in data. Returns false (J untouched) when that
/// state is not a stable equilibrium. Throws cannula::Error when data holds no shape.
bool tipJacobian(const RobotModel& model, KinematicsData& data, Frame frame, Jacobian& J);

/// tipJacobian that also returns dpsi/dq (computed on the way) in `dpsi_dq`.
bool tipJacobian(const RobotModel& model, KinematicsData& data, Frame frame, Jacobian& J,
                 EquilibriumJacobian& dpsi_dq);

/// Analytic Jacobian of the backbone frame at arc length s (m, 0 <= s <= tip arc length) at the
/// state in data: the point at fixed arc length s from the base. Same conventions and failure
/// cases as tipJacobian (the backbone frame has no roll about its tangent from psi). Throws
/// cannula::Error when s is outside the backbone by more than 1e-12 m (s within that of an end
/// is that end).
bool backboneJacobian(const RobotModel& model, KinematicsData& data, double s, Frame frame,
                      Jacobian& J);

/// Finite-difference steps: translations `translation_step` (m), rotations `rotation_step` (rad).
struct FiniteDifferenceOptions {
  double translation_step = 1e-6;  ///< m, > 0
  double rotation_step = 1e-6;     ///< rad, > 0
  SolverOptions solver = {1e-14, 100, 0.5};
};

/// Central finite differences of the tip pose at q, each perturbed equilibrium warm-started from
/// psi (the equilibrium at q, so the differences stay on its branch). Joint limits are not
/// checked at the perturbed points (the model is defined a step beyond them). Angular columns
/// come from the rotation log of R(q + h) R(q - h)^T. Throws cannula::Error on NaN input or a
/// step that is not positive and finite.
Jacobian tipJacobianFiniteDifference(const RobotModel& model, const Configuration& q,
                                     const TubeVector& psi, Frame frame,
                                     const FiniteDifferenceOptions& options = {});

}  // namespace cannula::kinematics

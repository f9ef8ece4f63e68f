#pragma once
/// \file
/// The fixed-capacity vector and matrix types of the kinematics, named once.
///
/// Every type has a run-time size (the robot's number of tubes n, or joints 2n) and a
/// compile-time maximum storage, so that kinematics calls never allocate. Joint-space columns
/// are in the order of Configuration::toVector(): (p_0, alpha_0, p_1, alpha_1, ...), metres and
/// radians.

#include <Eigen/Core>

namespace cannula::kinematics {

/// The largest number of tubes a robot may have. Vectors over tubes use fixed maximum storage so
/// that kinematics calls never allocate.
inline constexpr int kMaxTubes = 8;

/// A vector with one entry per tube (no heap allocation).
using TubeVector = Eigen::Matrix<double, Eigen::Dynamic, 1, 0, kMaxTubes, 1>;
/// A square matrix over tubes (no heap allocation).
using TubeMatrix = Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, 0, kMaxTubes, kMaxTubes>;
/// A joint vector q = (p_0, alpha_0, p_1, alpha_1, ...), metres and radians.
using JointVector = Eigen::Matrix<double, Eigen::Dynamic, 1, 0, 2 * kMaxTubes, 1>;
/// A matrix over joints, at most 2n x 2n (no heap allocation): e.g. J^T J of a Jacobian.
using JointMatrix =
    Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, 0, 2 * kMaxTubes, 2 * kMaxTubes>;
/// dpsi/dq, n x 2n (rad per joint unit): the equilibrium angles' derivative (jacobian.hpp).
using EquilibriumJacobian =
    Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, 0, kMaxTubes, 2 * kMaxTubes>;
/// A frame Jacobian, 6 x 2n: rows 0-2 the point's linear velocity, rows 3-5 the frame's angular
/// velocity, per joint unit (jacobian.hpp says in which frame).
using Jacobian = Eigen::Matrix<double, 6, Eigen::Dynamic, 0, 6, 2 * kMaxTubes>;

}  // namespace cannula::kinematics

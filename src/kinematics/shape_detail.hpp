#pragma once
/// \file
/// The arc transforms of shape.hpp without their input checks, for the kinematics' own inner
/// loops, whose link lengths and curvatures are computed (finite, lengths >= 0) rather than
/// given: the public functions check every call, and the forward kinematics makes several per
/// call.

#include "cannula/kinematics/shape.hpp"

namespace cannula::kinematics::detail {

Eigen::Isometry3d arcTransformUnchecked(const Eigen::Vector2d& u, double length);
ArcDerivatives arcTransformDerivativesUnchecked(const Eigen::Vector2d& u, double length);

}  // namespace cannula::kinematics::detail

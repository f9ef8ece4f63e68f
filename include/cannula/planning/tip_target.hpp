#pragma once
/// \file
/// A tip target of a planning query (no OMPL header here).
#include <Eigen/Core>
#include <optional>

namespace cannula::planning {

/// Where the tip should go: a point in the scene's world frame with a tolerance, and optionally
/// a tip direction with an angular tolerance. A state reaches it when its canonical tip (the
/// tip of the state turned from rest) is within `tolerance` of `position` and, with a
/// direction, its tip tangent (the z axis of the tip frame, world frame) within
/// `angular_tolerance` of `direction`.
struct TipTarget {
  Eigen::Vector3d position = Eigen::Vector3d::Zero();  ///< m, world frame
  double tolerance = 1e-3;                             ///< m, > 0
  /// Desired tip tangent (world frame; any non-zero length, normalised where used); nullopt:
  /// any direction.
  std::optional<Eigen::Vector3d> direction;
  double angular_tolerance = 0.1;  ///< rad, > 0; used with `direction`
};

/// Throws cannula::Error naming the field when a value is NaN, a tolerance is not positive or
/// the direction is zero.
void requireValid(const TipTarget& target);

}  // namespace cannula::planning

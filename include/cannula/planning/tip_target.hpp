#pragma once
/// \file
/// A tip target of a planning query (no OMPL header here).
#include <Eigen/Core>
#include <Eigen/Geometry>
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
  double angular_tolerance = 0.1;  ///< rad, in (0, pi]; used with `direction`
};

/// The share of a target's angular tolerance the goal searches hand the IK as its own
/// (IkTarget::angular_tolerance): the IK then aims inside the target's cone, and its answer
/// passes the target's own test with room for the recomputed tip.
inline constexpr double kIkAngularShare = 0.9;

/// Throws cannula::Error naming the field when a value is NaN, a tolerance is not positive (or
/// the angular one above pi) or the direction is zero.
void requireValid(const TipTarget& target);

/// How far a tip is from a target: the distance of its position (m) and, with a direction, the
/// angle between the tip's z axis and the direction (rad; 0 without a direction).
struct TipTargetError {
  double position = 0.0;
  double angle = 0.0;
  /// Whether the tip reaches `target` (as TipTarget says), each tolerance widened by a slack
  /// (m, rad) for recomputed states compared to rounding.
  bool within(const TipTarget& target, double position_slack = 0.0,
              double angle_slack = 0.0) const {
    return position <= target.tolerance + position_slack &&
           (!target.direction || angle <= target.angular_tolerance + angle_slack);
  }
};

/// The error of the tip pose `tip` (world frame, m) with respect to `target`: the distance from
/// the target point (m) and, with a direction, the angle between the tip's tangent (its z axis)
/// and it (rad). Throws cannula::Error when the direction is zero or not finite.
TipTargetError tipTargetError(const TipTarget& target, const Eigen::Isometry3d& tip);

}  // namespace cannula::planning

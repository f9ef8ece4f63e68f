#pragma once
/// \file
/// Links: the stretches of backbone between consecutive transition points (docs/model.md section
/// 2).

#include <array>
#include <cstdint>
#include <vector>

#include "cannula/kinematics/robot_model.hpp"

namespace cannula::kinematics {

/// One link of the backbone, at arc lengths [s_begin, s_begin + length] (m, base frame arc
/// length). Inside a link the set of tubes present and every tube's precurvature are constant.
struct Link {
  double s_begin = 0.0;        ///< m
  double length = 0.0;         ///< m, >= 0 (zero-length links occur where transitions coincide)
  std::uint32_t present = 0;   ///< bit i set when tube i is present
  double stiffness_sum = 0.0;  ///< K_j = sum of k_i over the tubes present (N m^2)
  std::array<double, kMaxTubes> curvature{};  ///< kappa_ij (1/m), 0 when absent or straight
  /// The tube whose transition point begins / ends the link (-1: the base frame at s = 0).
  /// A transition point of tube i moves with p_i, which is what the Jacobian needs.
  int begin_tube = -1;
  int end_tube = -1;
};

/// Fills `links` (cleared first; its capacity is reused, so steady-state calls do not allocate)
/// with the links from s = 0 to the distal end of the innermost tube, sorted by arc length.
/// Transition points are the base (s = 0) and each tube's section boundaries and distal end that
/// lie at s > 0 (a boundary exactly at s = 0 is the base point itself; the derivatives of
/// jacobian.hpp are then those for retracting that tube).
/// Precondition: `translation` has one finite entry per tube and satisfies the joint limits
/// (RobotModel::checkLimits); not checked here.
void computeLinks(const RobotModel& model, const TubeVector& translation, std::vector<Link>& links);

/// The largest number of links a robot can have (capacity to reserve).
std::size_t maxLinkCount(const RobotModel& model);

}  // namespace cannula::kinematics

#pragma once
/// \file
/// The robot's backbone swept as a chain of capsules (cannula::environment; Eigen only).
///
/// Each link of the backbone (a circular arc) is cut into pieces of arc length at most
/// `max_capsule_length`; each piece becomes the capsule around its chord whose radius is the
/// outer radius of the outermost tube present there plus the piece's sagitta
/// (1 - cos(kappa c / 2)) / kappa <= kappa c^2 / 8 for a piece of arc length c: every point of the
/// arc lies within the sagitta of the chord, so the capsule contains the true swept tube. The
/// capsule error (how far the capsules reach beyond the true tube) is at most that sagitta;
/// CapsuleChain::max_error reports the largest.

#include <Eigen/Core>
#include <vector>

#include "cannula/kinematics/forward_kinematics.hpp"

namespace cannula::environment {

struct Capsule {
  Eigen::Vector3d a = Eigen::Vector3d::Zero();  ///< segment start (m, robot base frame)
  Eigen::Vector3d b = Eigen::Vector3d::Zero();  ///< segment end (m, robot base frame)
  double radius = 0.0;                          ///< m
  double s_begin = 0.0, s_end = 0.0;            ///< arc lengths covered (m)
};

struct CapsuleChain {
  std::vector<Capsule> capsules;
  double max_error = 0.0;  ///< m, largest sagitta added (the geometric over-approximation)
};

/// The most capsules a chain may have (each is checked against every wall: a finer chain than
/// this costs memory and time without any gain in accuracy).
inline constexpr double kMaxCapsules = 1e5;

/// How many capsules sweptBackbone(model, data, max_capsule_length) makes: the sum over the
/// backbone pieces of positive length of ceil(length / max_capsule_length), in floating point
/// (a tiny length gives a huge count, never an overflow). Throws cannula::Error as
/// sweptBackbone for a length that is not positive and finite or data without a shape.
double capsuleCount(const kinematics::RobotModel& model, const kinematics::KinematicsData& data,
                    double max_capsule_length);

/// Capsules of the backbone in `data` (after a successful forwardKinematics call), proximal to
/// distal. Each backbone piece of positive length (kinematics::backbonePieces: the links under
/// the seed models) is cut into k = ceil(length / max_capsule_length) equal
/// pieces; a piece's segment joins the exact backbone points at its ends (the chain is
/// continuous and its s_begin/s_end cover [0, tip arc length] without gaps); its radius is the
/// outer radius of the outermost tube present in the link plus the piece's sagitta
/// 2 sin^2(kappa c / 4) / kappa (kappa = |u_j|, c the piece's arc length; the diameter 2 / kappa
/// for a piece longer than a whole circle). A fully retracted robot gives an empty chain.
/// Throws cannula::Error when max_capsule_length is not positive and finite, when the chain
/// would have more than kMaxCapsules capsules (checked before anything is allocated), or when
/// data holds no shape (data.link_frames.size() != backbonePieces(model, data).size() + 1).
CapsuleChain sweptBackbone(const kinematics::RobotModel& model,
                           const kinematics::KinematicsData& data, double max_capsule_length);

/// Largest capsule length c whose sagitta 2 sin^2(kappa c / 4) / kappa stays at or below
/// `max_error` (m) for curvature `kappa` (1/m): c = (4 / kappa) asin(sqrt(kappa max_error / 2))
/// (= sqrt(8 max_error / kappa) to first order); the whole circle 2 pi / kappa when
/// kappa max_error / 2 >= 1; +infinity for kappa = 0. Throws cannula::Error when max_error is not
/// positive and finite or kappa is negative or not finite.
double capsuleLengthForError(double kappa, double max_error);

}  // namespace cannula::environment

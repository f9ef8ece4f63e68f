#include "cannula/environment/capsules.hpp"

#include <cmath>
#include <limits>
#include <string>

#include "cannula/error.hpp"

namespace cannula::environment {

namespace {

constexpr double kTwoPi = 6.28318530717958647692;
// Largest distance from an arc of curvature kappa (>= 0) and arc length c to its chord segment:
// the sagitta (1 - cos(kappa c / 2)) / kappa, written 2 sin^2(kappa c / 4) / kappa (no
// cancellation). Below kappa c / 4 = 1e-8 the series kappa c^2 / 8 (an upper bound, relative
// error below 1e-16) replaces it so that tiny curvatures cannot underflow. Past a whole circle
// (kappa c >= 2 pi) the arc overlaps itself and the diameter 2 / kappa bounds every distance.
double sagitta(double kappa, double c) {
  const double x = 0.25 * kappa * c;
  if (x < 1e-8) return 0.125 * kappa * c * c;
  if (kappa * c >= kTwoPi) return 2.0 / kappa;
  const double s = std::sin(x);
  return 2.0 * s * s / kappa;
}

// Index of the outermost tube present (lowest bit set), -1 when none.
int outermostTube(std::uint32_t present) {
  for (int i = 0; i < 32; ++i)
    if (present & (std::uint32_t{1} << i)) return i;
  return -1;
}

}  // namespace

namespace {

/// The backbone pieces of a computed shape, after checking the capsule length and the shape.
const std::vector<kinematics::Link>& chainPieces(const kinematics::RobotModel& model,
                                                 const kinematics::KinematicsData& data,
                                                 double max_capsule_length) {
  if (!(max_capsule_length > 0.0) || !std::isfinite(max_capsule_length))
    throw Error("max_capsule_length: expected a positive finite length, got " +
                cannula::numberText(max_capsule_length));
  kinematics::requireDataOf(model, data);
  const std::vector<kinematics::Link>& backbone = kinematics::backbonePieces(model, data);
  if (data.link_frames.size() != backbone.size() + 1 ||
      data.link_curvature.size() < backbone.size())
    throw Error("backbone: expected a computed shape in the kinematics data, got none");
  return backbone;
}

}  // namespace

double capsuleCount(const kinematics::RobotModel& model, const kinematics::KinematicsData& data,
                    double max_capsule_length) {
  double count = 0.0;
  for (const kinematics::Link& link : chainPieces(model, data, max_capsule_length))
    if (link.length > 0.0) count += std::max(1.0, std::ceil(link.length / max_capsule_length));
  return count;
}

CapsuleChain sweptBackbone(const kinematics::RobotModel& model,
                           const kinematics::KinematicsData& data, double max_capsule_length) {
  const std::vector<kinematics::Link>& backbone = chainPieces(model, data, max_capsule_length);
  if (const double count = capsuleCount(model, data, max_capsule_length); !(count <= kMaxCapsules))
    throw Error("max_capsule_length: " + cannula::numberText(max_capsule_length) + " m gives " +
                cannula::numberText(count) + " capsules, more than the limit " +
                cannula::numberText(kMaxCapsules));

  CapsuleChain chain;
  const std::size_t n_links = backbone.size();
  for (std::size_t j = 0; j < n_links; ++j) {
    const kinematics::Link& link = backbone[j];
    if (!(link.length > 0.0)) continue;
    const int tube = outermostTube(link.present);
    if (tube < 0 || tube >= model.tubeCount())
      throw Error("backbone link " + std::to_string(j) +
                  ": expected a tube of the model present, got present mask " +
                  std::to_string(link.present));
    const double tube_radius = 0.5 * model.tube(tube).spec.outer_diameter;
    const Eigen::Vector2d& u = data.link_curvature[j];
    const double kappa = u.norm();
    const int pieces = std::max(1, static_cast<int>(std::ceil(link.length / max_capsule_length)));
    const double piece_length = link.length / pieces;
    const double sag = sagitta(kappa, piece_length);
    if (sag > chain.max_error) chain.max_error = sag;
    // The link ends where the next one begins: use that arc length so that the chain covers
    // the backbone without gaps from rounding.
    const double s_link_end =
        j + 1 < n_links ? backbone[j + 1].s_begin : link.s_begin + link.length;
    Eigen::Vector3d a = data.link_frames[j].translation();
    double s_a = link.s_begin;
    for (int k = 1; k <= pieces; ++k) {
      const double ds = link.length * k / pieces;
      Capsule capsule;
      capsule.a = a;
      capsule.b = k == pieces
                      ? Eigen::Vector3d(data.link_frames[j + 1].translation())
                      : Eigen::Vector3d(
                            (data.link_frames[j] * kinematics::arcTransform(u, ds)).translation());
      capsule.radius = tube_radius + sag;
      capsule.s_begin = s_a;
      capsule.s_end = k == pieces ? s_link_end : link.s_begin + ds;
      chain.capsules.push_back(capsule);
      a = capsule.b;
      s_a = capsule.s_end;
    }
  }
  return chain;
}

double capsuleLengthForError(double kappa, double max_error) {
  if (!(max_error > 0.0) || !std::isfinite(max_error))
    throw Error("max_error: expected a positive finite length, got " +
                cannula::numberText(max_error));
  if (!(kappa >= 0.0) || !std::isfinite(kappa))
    throw Error("kappa: expected a non-negative finite curvature, got " +
                cannula::numberText(kappa));
  if (kappa == 0.0) return std::numeric_limits<double>::infinity();
  const double y2 = 0.5 * kappa * max_error;  // sin^2(kappa c / 4)
  if (y2 >= 1.0) return kTwoPi / kappa;
  // c = (4 / kappa) asin(y) = sqrt(8 max_error / kappa) asin(y) / y, y = sqrt(kappa e / 2):
  // the second form does not overflow for tiny kappa.
  const double y = std::sqrt(y2);
  const double asin_ratio = y < 1e-8 ? 1.0 : std::asin(y) / y;
  return std::sqrt(8.0 * max_error / kappa) * asin_ratio;
}

}  // namespace cannula::environment

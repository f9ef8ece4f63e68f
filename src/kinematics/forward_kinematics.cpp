#include "cannula/kinematics/forward_kinematics.hpp"

#include <cmath>

#include "cannula/error.hpp"
#include "cosserat_detail.hpp"
#include "shape_detail.hpp"

namespace cannula::kinematics {

KinematicsData::KinematicsData(const RobotModel& model) {
  const std::size_t capacity = maxLinkCount(model);
  links.reserve(capacity);
  link_curvature.reserve(capacity);
  link_frames.reserve(capacity + 1);
  psi = TubeVector::Zero(model.tubeCount());
  if (model.torsion() == TorsionModel::Cosserat) {
    cosserat.allocate();
    cosserat->links.reserve(capacity);
    cosserat->nodes.reserve(4 * capacity + 64);
    pieces.reserve(4 * capacity + 64);
    link_curvature.reserve(4 * capacity + 64);
    link_frames.reserve(4 * capacity + 65);
  }
}

void requireDataOf(const RobotModel& model, const KinematicsData& data) {
  if (data.psi.size() != static_cast<Eigen::Index>(model.tubeCount()))
    throw Error("data: expected kinematics data of this robot (" +
                std::to_string(model.tubeCount()) + " tubes), got data for " +
                std::to_string(data.psi.size()));
  const bool cosserat = model.torsion() == TorsionModel::Cosserat;
  if (cosserat != data.cosserat.allocated())
    throw Error(std::string("data: expected kinematics data of this robot (") +
                (cosserat ? "the Cosserat model" : "a seed torsion model") +
                "), got data made for " +
                (cosserat ? "a seed torsion model" : "the Cosserat model") +
                ": construct it as KinematicsData(model)");
}

const char* toString(FkStatus status) {
  switch (status) {
    case FkStatus::Ok:
      return "ok";
    case FkStatus::OutsideJointLimits:
      return "outside_joint_limits";
    case FkStatus::NotConverged:
      return "not_converged";
  }
  return "unknown";
}

namespace {

// The work of solveAt, computeShape and stabilityMargin once their inputs are checked:
// forwardKinematics checks its own once and calls these (it is the hottest call of the library).

SolveResult solveUnchecked(const RobotModel& model, KinematicsData& data, const Configuration& q,
                           const TubeVector& psi0, const SolverOptions& options) {
  if (model.torsion() == TorsionModel::Cosserat)
    return solveCosserat(model, data, q, psi0, options);
  computeLinks(model, q.translation, data.links);
  buildTorsionProblem(model, data.links, q.rotation, data.problem);
  if (model.torsion() == TorsionModel::Rigid) {
    SolveResult r;
    r.status = SolveStatus::Converged;
    r.psi = q.rotation;
    return r;
  }
  return solveEquilibrium(data.problem, psi0, options);
}

Eigen::Isometry3d shapeUnchecked(const RobotModel& model, KinematicsData& data,
                                 const TubeVector& psi) {
  if (model.torsion() == TorsionModel::Cosserat) return cosseratShape(model, data, psi);
  const int n = model.tubeCount();
  TubeVector cs(n), sn(n);
  for (int i = 0; i < n; ++i) {
    cs[i] = std::cos(psi[i]);
    sn[i] = std::sin(psi[i]);
  }
  data.link_curvature.clear();
  data.link_frames.clear();
  Eigen::Isometry3d frame = Eigen::Isometry3d::Identity();
  data.link_frames.push_back(frame);
  for (const Link& link : data.links) {
    Eigen::Vector2d u = Eigen::Vector2d::Zero();
    for (int i = 0; i < n; ++i) {
      const double kappa = link.curvature[static_cast<std::size_t>(i)];
      if (kappa == 0.0) continue;
      const double w = model.tube(i).bending_stiffness * kappa;
      u.x() += w * cs[i];
      u.y() += w * sn[i];
    }
    u /= link.stiffness_sum;
    data.link_curvature.push_back(u);
    frame = frame * detail::arcTransformUnchecked(u, link.length);
    data.link_frames.push_back(frame);
  }
  Eigen::Isometry3d tip = frame;
  const double roll = psi[n - 1];
  tip.linear() = frame.linear() * Eigen::AngleAxisd(roll, Eigen::Vector3d::UnitZ()).matrix();
  return tip;
}

double marginUnchecked(const RobotModel& model, KinematicsData& data, const TubeVector& psi) {
  switch (model.torsion()) {
    case TorsionModel::Rigid:
      return 1.0;
    case TorsionModel::Cosserat:
      return cosseratMargin(model, data, psi);
    case TorsionModel::Transmission:
      break;
  }
  return stabilityMargin(data.problem, psi);
}

}  // namespace

SolveResult solveAt(const RobotModel& model, KinematicsData& data, const Configuration& q,
                    const TubeVector& psi0, const SolverOptions& options) {
  requireDataOf(model, data);
  model.requireConfiguration(q, "q");
  if (psi0.size() != static_cast<Eigen::Index>(model.tubeCount()) || !psi0.allFinite())
    throw Error("psi0: expected " + std::to_string(model.tubeCount()) +
                " finite equilibrium angles (rad), got " + std::to_string(psi0.size()) +
                (psi0.allFinite() ? "" : " with a NaN or infinity"));
  requireValid(options);
  return solveUnchecked(model, data, q, psi0, options);
}

Eigen::Isometry3d computeShape(const RobotModel& model, KinematicsData& data,
                               const TubeVector& psi) {
  requireDataOf(model, data);
  if (psi.size() != static_cast<Eigen::Index>(model.tubeCount()))
    throw Error("psi: expected one equilibrium angle per tube (" +
                std::to_string(model.tubeCount()) + "), got " + std::to_string(psi.size()));
  return shapeUnchecked(model, data, psi);
}

FkResult forwardKinematics(const RobotModel& model, KinematicsData& data, const Configuration& q,
                           const SolverOptions& options) {
  requireDataOf(model, data);
  FkResult result;
  const LimitCheck limits = model.checkLimits(q);  // throws on size or NaN
  if (!limits.ok) {
    result.status = FkStatus::OutsideJointLimits;
    result.message = limits.message;
    result.psi = q.rotation;
    result.stable = false;
    result.stability_margin = 0.0;
    return result;
  }
  if (data.has_solution && !data.psi.allFinite())
    throw Error("data.psi: expected finite warm-start angles (rad), got a NaN or infinity");
  requireValid(options);
  // requireDataOf gave data.psi one entry per tube.
  const TubeVector& start = data.has_solution ? data.psi : q.rotation;
  const SolveResult solve = solveUnchecked(model, data, q, start, options);
  result.psi = solve.psi;
  result.iterations = model.torsion() == TorsionModel::Rigid ? 0 : solve.iterations;
  result.stability_margin = marginUnchecked(model, data, solve.psi);
  result.stable = result.stability_margin > 0.0;
  if (solve.status != SolveStatus::Converged) {
    result.status = FkStatus::NotConverged;
    result.message = "torsion equilibrium did not converge within the iteration budget";
    data.has_solution = false;
  } else {
    data.psi = solve.psi;
    data.has_solution = true;
  }
  result.tip = shapeUnchecked(model, data, solve.psi);
  if (result.status == FkStatus::Ok &&
      !(result.tip.matrix().allFinite() && result.psi.allFinite() &&
        !std::isnan(result.stability_margin))) {
    // Never report a non-finite shape as a solution (extreme inputs can overflow).
    result.status = FkStatus::NotConverged;
    result.message = "the equilibrium or the shape is not finite (a result overflowed)";
    data.has_solution = false;
  }
  return result;
}

double stabilityMargin(const RobotModel& model, KinematicsData& data, const TubeVector& psi) {
  requireDataOf(model, data);
  return marginUnchecked(model, data, psi);
}

const std::vector<Link>& backbonePieces(const RobotModel& model, const KinematicsData& data) {
  return model.torsion() == TorsionModel::Cosserat ? data.pieces : data.links;
}

namespace {

/// The backbone pieces of a computed shape, after checking the spacing and the shape.
const std::vector<Link>& sampledPieces(const RobotModel& model, const KinematicsData& data,
                                       double max_spacing) {
  requireDataOf(model, data);
  if (!(max_spacing > 0.0) || !std::isfinite(max_spacing))
    throw Error("max_spacing: expected a positive finite length, got " +
                cannula::numberText(max_spacing));
  const std::vector<Link>& pieces = backbonePieces(model, data);
  if (data.link_frames.size() != pieces.size() + 1)
    throw Error("backbone: expected a computed shape in the kinematics data, got none");
  return pieces;
}

/// Samples after the first of one piece: ceil(length / spacing), at least 1 (in floating point).
double piecesOf(const Link& link, double max_spacing) {
  return std::max(1.0, std::ceil(link.length / max_spacing));
}

}  // namespace

double backboneSampleCount(const RobotModel& model, const KinematicsData& data,
                           double max_spacing) {
  double count = 1.0;
  for (const Link& link : sampledPieces(model, data, max_spacing))
    if (link.length > 0.0) count += piecesOf(link, max_spacing);
  return count;
}

std::vector<BackbonePoint> sampleBackbone(const RobotModel& model, const KinematicsData& data,
                                          double max_spacing) {
  const std::vector<Link>& pieces = sampledPieces(model, data, max_spacing);
  const double count = backboneSampleCount(model, data, max_spacing);
  if (!(count <= kMaxBackboneSamples))
    throw Error("max_spacing: " + cannula::numberText(max_spacing) + " m gives " +
                cannula::numberText(count) + " backbone samples, more than the limit " +
                cannula::numberText(kMaxBackboneSamples));
  std::vector<BackbonePoint> points;
  points.reserve(static_cast<std::size_t>(count));
  points.push_back({0.0, data.link_frames.front()});
  for (std::size_t j = 0; j < pieces.size(); ++j) {
    const Link& link = pieces[j];
    if (link.length <= 0.0) continue;
    const int pieces = static_cast<int>(piecesOf(link, max_spacing));
    for (int k = 1; k <= pieces; ++k) {
      const double ds = link.length * k / pieces;
      const Eigen::Isometry3d frame =
          k == pieces
              ? data.link_frames[j + 1]
              : data.link_frames[j] * detail::arcTransformUnchecked(data.link_curvature[j], ds);
      points.push_back({link.s_begin + ds, frame});
    }
  }
  return points;
}

std::vector<ArcParameters> arcParameters(const RobotModel& model, const KinematicsData& data) {
  requireDataOf(model, data);
  const std::vector<Link>& pieces = backbonePieces(model, data);
  std::vector<ArcParameters> arcs;
  arcs.reserve(pieces.size());
  for (std::size_t j = 0; j < pieces.size() && j < data.link_curvature.size(); ++j)
    arcs.push_back(arcParameters(data.link_curvature[j], pieces[j].length));
  return arcs;
}

}  // namespace cannula::kinematics

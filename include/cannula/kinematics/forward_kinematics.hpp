#pragma once
/// \file
/// Forward kinematics: configuration -> links -> torsion equilibrium -> shape -> tip pose.
///
/// Frames: every pose is in the robot base frame (see robot_model.hpp). Backbone frames are the
/// rotation-minimising frames of the backbone (z along the tangent; at s = 0 the base frame).
/// The tip pose is the material frame of the innermost tube at its distal end: the backbone
/// frame at the tip turned about its z axis by that tube's angle psi, so its x axis points where
/// the innermost tube's precurvature points and turning that tube rolls the tool.
///
/// Thread safety: functions are reentrant; each thread uses its own KinematicsData with a shared
/// const RobotModel.

#include <Eigen/Geometry>
#include <string>
#include <vector>

#include "cannula/kinematics/cosserat.hpp"
#include "cannula/kinematics/equilibrium.hpp"
#include "cannula/kinematics/links.hpp"
#include "cannula/kinematics/robot_model.hpp"
#include "cannula/kinematics/shape.hpp"

namespace cannula::kinematics {

/// Per-thread workspace and the results of the last call (Pinocchio's Model/Data split).
/// Construct it once per robot and thread and reuse it: calls then do not allocate, and the
/// last equilibrium is the warm start of the next call. Copying makes an independent deep copy
/// (the Cosserat workspace included; it allocates); moving does not allocate and leaves the
/// source usable only for assignment or destruction.
struct KinematicsData {
  explicit KinematicsData(const RobotModel& model);

  /// The links of links.hpp (one per span between consecutive transition points, computeLinks)
  /// at the configuration of the last solveAt / forwardKinematics on this data, under every
  /// model. (The shape is drawn from backbonePieces, which under the seed models are these.)
  std::vector<Link> links;
  /// Cosserat model only (empty under the seed models), after computeShape / forwardKinematics:
  /// the pieces of the backbone that cosseratShape draws the shape from (a link where curved
  /// tubes interact split at its integration steps, a helix link where its bending plane turns
  /// by 0.05 rad), each an arc to a good approximation, in order from s = 0 to the tip. Each
  /// piece carries the Link fields of the link it lies in (present tubes, curvatures,
  /// stiffness_sum), its own s_begin and length, and begin_tube / end_tube only where it starts
  /// or ends at that link's transition point (-1 inside a link). Read it through backbonePieces.
  std::vector<Link> pieces;
  TorsionProblem problem;  ///< seed models only
  /// Equilibrium angles of the last successful call (rad); the warm start of the next.
  TubeVector psi;
  bool has_solution = false;
  /// Curvature vector u_j (1/m) of the shape, one per backbone piece (backbonePieces), in the
  /// frame at the piece's start.
  std::vector<Eigen::Vector2d> link_curvature;
  /// Backbone frame at the start of each backbone piece (backbonePieces), plus the tip's at the
  /// end (size backbonePieces + 1).
  std::vector<Eigen::Isometry3d> link_frames;

  /// The Cosserat model's workspace (an opaque implementation type): a cache that the functions
  /// taking a non-const KinematicsData (margins and Jacobians included) may refill.
  detail::CosseratWorkspaceHandle cosserat;

  /// Forget the warm start: the next call starts from psi = alpha.
  void reset() { has_solution = false; }
};

/// Throws cannula::Error ("data: expected kinematics data of this robot ...") unless `data` was
/// made for a robot like `model` by KinematicsData(model): one equilibrium angle per tube of the
/// model, and a Cosserat workspace exactly when the model is under TorsionModel::Cosserat. Every
/// function of the library that takes a model and its data checks this first (data of another
/// robot would be read out of bounds); a cost of a few comparisons.
void requireDataOf(const RobotModel& model, const KinematicsData& data);

enum class FkStatus {
  Ok,                  ///< a converged equilibrium (see FkResult::stable)
  OutsideJointLimits,  ///< the configuration breaks a joint limit; nothing was computed
  NotConverged,        ///< the solver spent its budget (the shape is that of the best psi), or
                       ///< the result is not finite (message says so): never Ok with a NaN
};

/// "ok", "outside_joint_limits", "not_converged".
const char* toString(FkStatus status);

struct FkResult {
  FkStatus status = FkStatus::Ok;
  std::string message;  ///< the limit broken or the solver's complaint; empty when Ok
  TubeVector psi;       ///< rad, equilibrium angles (alpha for the rigid model)
  Eigen::Isometry3d tip = Eigen::Isometry3d::Identity();  ///< see the file comment
  double stability_margin = 1.0;  ///< see equilibrium.hpp; 1 for the rigid model
  bool stable = true;             ///< stability_margin > 0
  int iterations = 0;             ///< Newton iterations (0 for the rigid model)
};

/// Solves the forward kinematics at q. Warm start: data.psi when data.has_solution, else
/// psi = alpha (which, away from snapping, is in the basin of the untwisted branch). Throws
/// cannula::Error when q has the wrong size or a NaN/infinite entry, when data is not of this
/// model (requireDataOf), when the warm start data.psi is not finite, or on invalid options.
FkResult forwardKinematics(const RobotModel& model, KinematicsData& data, const Configuration& q,
                           const SolverOptions& options = {});

/// Solves only the equilibrium at q from the given start (no shape): what continuation needs.
/// Leaves data.links filled for q under every model, and data.problem (seed models) or
/// data.cosserat (Cosserat model). Throws cannula::Error as forwardKinematics does for a
/// malformed q, psi0 or data, or invalid options. A q outside the joint limits is solved as the
/// tubes' positions say (a finite-difference probe at a limit steps across it): the result is a
/// configuration of the robot only within the limits, which the caller checks (checkLimits);
/// forwardKinematics reports them as FkStatus::OutsideJointLimits.
SolveResult solveAt(const RobotModel& model, KinematicsData& data, const Configuration& q,
                    const TubeVector& psi0, const SolverOptions& options = {});

/// Recomputes the shape (backbonePieces, link_curvature, link_frames) and returns the tip pose
/// for the equilibrium psi and the links currently in data. Precondition: data.links filled for q
/// by solveAt or forwardKinematics (Cosserat: the last solveAt on data was at q).
Eigen::Isometry3d computeShape(const RobotModel& model, KinematicsData& data,
                               const TubeVector& psi);

/// The stability margin (equilibrium.hpp, cosserat.hpp) at psi for the configuration of the last
/// solveAt on data, under any model (1 for the rigid model). Under the Cosserat model it may
/// integrate again and so writes the Cosserat workspace of data.
double stabilityMargin(const RobotModel& model, KinematicsData& data, const TubeVector& psi);

/// The pieces the shape of the last computeShape / forwardKinematics on data is made of, in order
/// from s = 0 to the tip: piece j is drawn as an arc of curvature data.link_curvature[j] (1/m)
/// starting at the backbone frame data.link_frames[j] (base frame), s_begin and length in m.
/// Under the seed models (transmission, rigid) they are the links themselves (data.links, no
/// copy); under the Cosserat model data.pieces. The reference is into data and stays valid
/// until the next call that writes data. Consumers of the shape (capsules, sampling, arc
/// parameters, shape fitting, output) read the shape through this.
const std::vector<Link>& backbonePieces(const RobotModel& model, const KinematicsData& data);

/// A backbone frame at arc length s (m).
struct BackbonePoint {
  double s = 0.0;
  Eigen::Isometry3d frame = Eigen::Isometry3d::Identity();
};

/// The most frames sampleBackbone returns (about 0.1 GB of frames).
inline constexpr double kMaxBackboneSamples = 1e6;

/// How many frames sampleBackbone(model, data, max_spacing) returns: 1 + the sum over the
/// backbone pieces of ceil(length / max_spacing), computed in floating point (so that a tiny
/// spacing gives a huge count, never an overflow). Throws cannula::Error as sampleBackbone for a
/// spacing that is not positive and finite or no computed shape.
double backboneSampleCount(const RobotModel& model, const KinematicsData& data, double max_spacing);

/// Frames along the backbone of the last computeShape/forwardKinematics call, from s = 0 to the
/// tip, including every boundary of a backbone piece (backbonePieces), with no two consecutive
/// samples further apart than max_spacing (m). Throws cannula::Error when max_spacing is not
/// positive or no shape has been computed, and, before allocating anything, when
/// backboneSampleCount exceeds kMaxBackboneSamples ("max_spacing: ... gives N samples ...").
std::vector<BackbonePoint> sampleBackbone(const RobotModel& model, const KinematicsData& data,
                                          double max_spacing);

/// Arc parameters of every backbone piece (backbonePieces) of the last computed shape.
std::vector<ArcParameters> arcParameters(const RobotModel& model, const KinematicsData& data);

}  // namespace cannula::kinematics

#pragma once
/// \file
/// Stability and snapping (docs/model.md section 5): closed forms for two tubes, continuation along
/// a joint path for any number of tubes, and the energy landscape of a two-tube robot.

#include <optional>
#include <vector>

#include "cannula/constants.hpp"
#include "cannula/kinematics/forward_kinematics.hpp"

namespace cannula::kinematics {

/// The two-tube closed forms at given translations.
///
/// With W the interaction weight of the two tubes (equilibrium.hpp; for one pair of constant
/// curvatures W = l c3 with c3 = k_1 k_2 kappa_1 kappa_2 / (k_1 + k_2) and l the length where
/// both are curved), lambda = W (1/c_1 + 1/c_2) and the equilibria satisfy
/// D_alpha = D_psi + lambda sin(D_psi) (D = tube 1 minus tube 2, outer minus inner).
/// beta = -lambda / l (1/m) and the overlap below which no snap exists is 1/|beta|; when the
/// curved overlap is made of several sections, beta is the overlap-averaged value.
struct TwoTubeBifurcation {
  double interaction_weight = 0.0;  ///< W (N m / rad)
  double curved_overlap = 0.0;      ///< l: arc length where both tubes are curved (m)
  double lambda = 0.0;              ///< dimensionless
  /// 1/m; NaN when the tubes have no curved overlap (beta is then undefined).
  double beta = 0.0;
  /// m; the curved overlap below which |lambda| <= 1; +inf when beta is 0 or undefined.
  double cessation_overlap = 0.0;
  /// The relative input rotation D_alpha (rad) at which the robot, turned from D_alpha = 0,
  /// first snaps. lambda > 1: arccos(-1/lambda) + sqrt(lambda^2 - 1), in either direction
  /// (always more than pi). lambda < -1 (curvatures of opposite signs): the same expression of
  /// |lambda| less pi; the untwisted state is then unstable and at rest the robot holds one of
  /// two twisted minima; turned the way that minimum folds it snaps at this rotation, turned
  /// the other way at this plus 2 pi. Empty when |lambda| <= 1 (no snap).
  std::optional<double> snap_relative_rotation;
  /// D_psi just before that snap (rad): arccos(-1/lambda) for lambda > 1, -arccos(1/|lambda|)
  /// for lambda < -1 (its sign that of the minimum's branch: turning positively from the
  /// minimum whose fold lies ahead). Empty when there is no snap.
  std::optional<double> snap_relative_angle;
};

/// Throws cannula::Error unless the robot has 2 tubes under the transmission model and q is
/// within the joint limits (only the translations matter).
TwoTubeBifurcation twoTubeBifurcation(const RobotModel& model, const Configuration& q);

/// D_alpha* (rad) for a given lambda, as TwoTubeBifurcation::snap_relative_rotation; empty
/// when |lambda| <= 1.
std::optional<double> snapRelativeRotation(double lambda);

/// Options for following the equilibrium along a straight joint path q(t) = q0 + t (q1 - q0).
struct PathFollowOptions {
  SolverOptions solver;
  /// Predictor-corrector continuation: each step predicts psi along the branch's tangent
  /// (dpsi/dq from the equilibrium Jacobian) and corrects by Newton from there. A step is
  /// accepted when the corrected minimum is stable, within `max_corrector_distance` (rad) of
  /// the prediction and within `max_psi_change` (rad) of the previous point; otherwise it is
  /// halved. A step shorter than `min_step` that still fails marks a snap (the branch ends
  /// there). Where a step starts with a stability margin below 0.25 (near a fold), it is
  /// also checked backwards: descent from the new point at the old t must return to the old
  /// point, so a shallow fold (close to the cessation overlap, where the corrector could land
  /// in the other minimum close to the prediction) is not stepped over. And while the margin
  /// is below 0.25 and falling, a step covers at most a quarter of margin / |dmargin/dt| (about
  /// half the distance to a fold, where the margin falls like a square root; not below 1e-4 of
  /// the sample spacing), so that a fold whose bistable window is narrower than the spacing is
  /// reached inside that window, where the backward check sees it.
  double max_corrector_distance = 0.05;
  double max_psi_change = 0.5;
  /// Smallest step in the path parameter t in [0, 1]; the resolution of snap locations.
  double min_step = 1e-10;
  /// Number of equally spaced samples reported (t = 0, 1/samples, ..., 1); >= 1.
  int samples = 100;
  /// Stop at the first snap (status StoppedAtSnap, the snap listed without psi_after): for
  /// callers that only need to know whether a motion is snap-free.
  bool stop_at_first_snap = false;
};

/// A snap: the minimum the robot was in disappeared.
struct SnapEvent {
  double t = 0.0;            ///< path parameter of the last point on the old branch
  Configuration at;          ///< configuration there
  TubeVector psi_before;     ///< rad, on the old branch at t
  TubeVector psi_after;      ///< rad, where the robot lands (just past t)
  double margin_before = 0;  ///< stability margin at t (close to 0 at a fold)
};

struct PathSample {
  double t = 0.0;
  Configuration q;
  TubeVector psi;
  double stability_margin = 1.0;
};

enum class PathStatus {
  Completed,           ///< followed to t = 1 (snaps, if any, are listed)
  OutsideJointLimits,  ///< an end of the path breaks a limit; nothing was followed
  NotConverged,        ///< the solver failed at some t (message says where)
  StoppedAtSnap,       ///< PathFollowOptions::stop_at_first_snap and a snap was found
};

/// "completed", "outside_joint_limits", "not_converged".
const char* toString(PathStatus status);

struct PathResult {
  PathStatus status = PathStatus::Completed;
  std::string message;
  std::vector<PathSample> samples;
  std::vector<SnapEvent> snaps;
  TubeVector final_psi;  ///< rad, the state reached at t = 1
  int solves = 0;        ///< equilibrium solves spent
};

/// Throws cannula::Error naming the field unless the options are valid: samples >= 1,
/// max_corrector_distance and max_psi_change positive and finite, 0 < min_step < 1, and valid
/// solver options (equilibrium.hpp, requireValid). followPath and turnFromRest check with it.
void requireValid(const PathFollowOptions& options);

/// Follows the stable minimum by continuation (the seed's adiabatic assumption) from q0, where
/// the robot is in the minimum reached from psi0 (descent from psi0; pass nullopt for the
/// untwisted start psi0 = alpha at q0), to q1, and reports every snap: where the followed
/// minimum ceases to exist and where the robot lands. The joint limits form a convex set, so
/// checking both ends checks the whole path. Throws cannula::Error on NaN or wrongly sized
/// input or invalid options.
PathResult followPath(const RobotModel& model, const Configuration& q0,
                      const std::optional<TubeVector>& psi0, const Configuration& q1,
                      const PathFollowOptions& options = {});

/// The state of the robot turned from its untwisted state: follows the minimum from the same
/// translations with all rotations zero (psi = 0 there) to q. This is what `cannula fk` does
/// when no previous state is given.
PathResult turnFromRest(const RobotModel& model, const Configuration& q,
                        const PathFollowOptions& options = {});

/// The state `check`, `export` and `view` show for a configuration given alone: turnFromRest to
/// q, then forwardKinematics on `data` from the psi it reached (the shape, margin and tip at q).
/// Returns the FK result; status NotConverged, with the turn's message, when the turn does not
/// reach q. `snapped` (when not null) is set to whether the turn snapped on the way.
/// Precondition: q inside the joint limits (checkLimits); throws cannula::Error as turnFromRest
/// for a q that does not fit the model.
FkResult forwardKinematicsFromRest(const RobotModel& model, KinematicsData& data,
                                   const Configuration& q, bool* snapped = nullptr);

/// A local minimum of the two-tube energy found on a landscape.
struct LandscapeMinimum {
  Eigen::Vector2d psi;  ///< rad (refined by Newton)
  double energy = 0.0;  ///< J, relative to the landscape's constant-free energy
  double stability_margin = 0.0;
};

/// U on a grid over (psi_1, psi_2).
struct EnergyLandscape {
  std::vector<double> psi1, psi2;  ///< grid axes (rad)
  /// energy[a * psi2.size() + b] = U(psi1[a], psi2[b]) (J, constant terms dropped)
  std::vector<double> energy;
  std::vector<LandscapeMinimum> minima;  ///< distinct local minima inside the window
};

/// The widest window energyLandscape takes (rad): 10 turns either side. A real tube's torsion
/// stays far inside it (one turn over 100 mm of a 2 mm tube already shears its surface by 6 %,
/// the strain limit of nitinol); wider windows only spread the grid over angles no robot reaches,
/// and far enough out the energy overflows.
inline constexpr double kMaxLandscapeHalfRange = 3600.0 * kRadiansPerDegree;

/// Evaluates U on a grid x grid lattice over psi_i in [alpha_i - half_range, alpha_i +
/// half_range]; local minima are grid points lower than their 8 neighbours, refined by Newton
/// and kept when they stay inside the window, duplicates merged. Throws cannula::Error unless the
/// robot has 2 tubes under the transmission model, q is within the limits, grid >= 3 and
/// 0 < half_range <= kMaxLandscapeHalfRange.
EnergyLandscape energyLandscape(const RobotModel& model, const Configuration& q, int grid,
                                double half_range);

}  // namespace cannula::kinematics

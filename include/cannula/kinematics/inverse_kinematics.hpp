#pragma once
/// \file
/// Damped least-squares inverse kinematics from tip targets.
///
/// Method: Levenberg-Marquardt on the weighted tip error, with Marquardt's scaling
/// (damping mu * diag(J^T J)) and Nielsen's update of mu from the gain ratio. Marquardt's
/// scaling makes the step invariant to the units of the joints (metres against radians), and
/// the gain-ratio update moves smoothly between gradient descent far from the target or near a
/// singular Jacobian and Gauss-Newton (quadratic convergence) close to it; a manipulability
/// rule would need a threshold tuned per robot.
///
/// Every iterate is projected into the joint limits (translations clamped, then the telescoping
/// order enforced tube by tube, rotations clamped) and evaluated by forward kinematics
/// warm-started from the first-order prediction psi + (dpsi/dq) dq of the equilibrium; a trial
/// step whose equilibrium is not a converged stable minimum, or lands further than
/// IkOptions::max_psi_jump from that prediction (a snap between iterates), is refused and the
/// damping raised.
///
/// Branch guarantee: a converged candidate is accepted only after the equilibrium has been
/// followed by continuation (followPath) along the straight joint-space motion from the seed
/// (the robot's current configuration and state) to the candidate, without a snap, ending in
/// the candidate's psi (to 1e-6 rad) with the stability margin above IkOptions::min_margin. So
/// the returned state is the one the robot reaches when driven along that straight motion.
/// Candidates that fail it count as failed attempts.
///
/// Starts: the seed and (IkSolver) the IkOptions::table_candidates configurations of a
/// precomputed table of sampled configurations whose tips lie nearest the target, in order of
/// their tips' distance to the target (the seed first on ties); then random configurations
/// (randomConfiguration, fixed seed), until the time budget or the restart count is spent.
/// Every start counts as an attempt; `restarts` counts the starts other than the seed (at most
/// max_restarts + 1: all of them when the seed ranks beyond the starts made).
///
/// Thread safety: reentrant; no shared state.

#include <chrono>
#include <limits>
#include <optional>
#include <string>
#include <vector>

#include "cannula/kinematics/jacobian.hpp"
#include "cannula/kinematics/stability.hpp"

namespace cannula::kinematics {

/// A tip target in the robot base frame.
struct IkTarget {
  Eigen::Vector3d position = Eigen::Vector3d::Zero();  ///< m
  /// Desired tip tangent (the tool frame's z axis); any non-zero length, normalised.
  std::optional<Eigen::Vector3d> direction;
  /// With `direction`: the angle (rad) the tip tangent may be off it at no cost. The direction
  /// error counts only beyond it, so a loose direction leaves the IK free to bring the position
  /// home; the solution is within tolerance when the angle is at most angular_tolerance +
  /// IkOptions::orientation_tolerance. In [0, pi); 0 (the default) asks for the direction itself.
  double angular_tolerance = 0.0;
  /// Desired tool-frame orientation (orthonormal); when given, `direction` is ignored.
  std::optional<Eigen::Matrix3d> rotation;
  /// Weight of one radian of orientation error against one metre of position error (m/rad):
  /// the default counts 1 degree like 0.17 mm.
  double orientation_weight = 0.01;
};

enum class JacobianMethod { Analytic, FiniteDifference };

struct IkOptions {
  double position_tolerance = 1e-6;     ///< m
  double orientation_tolerance = 1e-4;  ///< rad
  int max_iterations = 60;              ///< per attempt
  /// Attempts after the first: at most max_restarts + 1 starts in all, taken in the order of the
  /// file comment (IkSolver: the seed and the table's nearest entries by their tips' distance to
  /// the target, then random ones), so with a start table the seed is among them only when it
  /// ranks within the first max_restarts + 1 (0 gives one start: the nearest of the seed and
  /// the table's entries).
  int max_restarts = 1000;
  double time_budget = 5e-3;  ///< s, wall clock for the whole query
  std::uint64_t seed = 1;     ///< random restarts
  JacobianMethod jacobian = JacobianMethod::Analytic;
  /// Caps on one iterate's change of any translation (m) and rotation (rad); a trust region:
  /// the caps halve after every refused step and grow back after accepted ones.
  double max_translation_step = 0.03;
  double max_rotation_step = 1.0;
  double max_psi_jump = 0.3;  ///< rad, see the file comment
  double min_margin = 0.0;    ///< required stability margin of the solution, in [0, 1]
  bool verify_branch = true;  ///< the continuation check of the file comment
  int table_candidates = 8;   ///< restarts from the start table first (IkSolver only), >= 0
};

/// A user's direction tolerance theta (rad, in (0, pi]: the tip tangent may be up to theta off a
/// target's direction) as the solver takes it. The solver's own threshold
/// (options.orientation_tolerance, 1e-4 rad by default) is lowered to theta when theta is
/// smaller; the rest, theta minus that threshold, is returned: the IkTarget::angular_tolerance
/// (dead band) to give each target's direction. Within the dead band the direction costs
/// nothing, so the position is brought home inside the cone, and an answer is accepted at
/// exactly theta. Throws cannula::Error naming `what` (the option or argument, in messages)
/// when theta is not in (0, pi].
double applyDirectionTolerance(IkOptions& options, double theta, const std::string& what);

enum class IkStatus {
  Converged,     ///< within both tolerances, on the branch reached from the seed
  NotConverged,  ///< the closest reachable configuration found is returned
  InvalidInput,  ///< bad target or seed; `message` says which; q is the seed
};

/// "converged", "not_converged", "invalid_input".
const char* toString(IkStatus status);

struct IkResult {
  IkStatus status = IkStatus::InvalidInput;
  std::string message;
  Configuration q;  ///< solution (or closest found, or the seed)
  TubeVector psi;   ///< its equilibrium (rad)
  /// The tip pose at q (robot base frame, m; the tool frame of forward_kinematics.hpp).
  Eigen::Isometry3d tip = Eigen::Isometry3d::Identity();
  double position_error = 0.0;     ///< m
  double direction_error = 0.0;    ///< rad, angle between tip tangent and target direction
  double orientation_error = 0.0;  ///< rad, full rotation error (when a rotation is targeted)
  int iterations = 0;              ///< over all attempts
  int restarts = 0;
  double time = 0.0;  ///< s
};

/// One query without a start table (restarts are random): for one-off use; IkSolver for many.
/// Solves for a configuration whose tip reaches the target, starting from the seed (the
/// robot's current configuration; its state is seed_psi when given, else the state turned from
/// rest, turnFromRest). Never throws for bad targets or seeds: NaN or zero vectors, a seed
/// outside the joint limits, or invalid options give InvalidInput with a message; a target out
/// of reach gives NotConverged with the closest reachable tip found.
IkResult solveIk(const RobotModel& model, const IkTarget& target, const Configuration& seed,
                 const std::optional<TubeVector>& seed_psi = std::nullopt,
                 const IkOptions& options = {});

/// Sampled configurations and their tips (base frame, m): restart points for IkSolver.
struct IkStartTable {
  std::vector<Eigen::Vector3d> tips;
  std::vector<Configuration> configurations;
};

/// An IK solver for repeated queries on one robot: holds a start table of the stable
/// configurations among `table_size` drawn ones (built once, a few milliseconds for the default
/// size with the default models).
/// Thread safety: solve() is const and may run concurrently from many threads; the model must
/// outlive the solver.
class IkSolver {
 public:
  /// `table_time` (s, wall clock) bounds the table's construction: checked before each drawn
  /// configuration after the first, it ends the table early, for a slow model (a fine Cosserat
  /// resolution takes milliseconds per configuration) where a time-bounded caller cannot spend
  /// seconds before its first query. +infinity (the default): all `table_size` drawn, the same
  /// table on any machine. Throws cannula::Error when table_size < 0 or table_time is not
  /// positive (NaN included).
  explicit IkSolver(const RobotModel& model, const IkOptions& options = {}, int table_size = 2048,
                    double table_time = std::numeric_limits<double>::infinity());
  /// See solveIk; the same contract.
  IkResult solve(const IkTarget& target, const Configuration& seed,
                 const std::optional<TubeVector>& seed_psi = std::nullopt) const;
  const IkOptions& options() const { return options_; }
  const IkStartTable& table() const { return table_; }

 private:
  const RobotModel& model_;
  IkOptions options_;
  IkStartTable table_;
};

/// Projects q into the joint limits: translations clamped to [-length_i, 0], then tube by tube
/// (outermost first) into [p_{i-1} + length_{i-1} - length_i, p_{i-1}], rotations clamped.
/// The result always satisfies RobotModel::checkLimits. Throws cannula::Error unless q has
/// tubeCount() finite translations (m) and rotations (rad) (RobotModel::requireConfiguration).
Configuration projectToLimits(const RobotModel& model, const Configuration& q);

}  // namespace cannula::kinematics

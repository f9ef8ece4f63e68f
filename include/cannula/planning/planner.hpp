#pragma once
/// \file
/// Snap-free motion planning through a scene: the main job of cannula (no OMPL header here).
///
/// plan() runs the pipeline of a PlanningContext (planning_context.hpp) on an OMPL set-up over
/// the tube joints (state_space.hpp), with the validity and snap-free motion checks of
/// validity.hpp: it checks the start, sets the goal (a tip target whose goal configurations are
/// sampled through the IK, or a joint-space configuration), runs the chosen planner for the time
/// budget, simplifies the path with OMPL's simplifier (every change re-checked by the same
/// motion validator) and finally re-validates the whole path start to end, each motion driven
/// from where the previous one arrived (some planners check motions in reverse, and snapping
/// depends on direction). Only a path that passes this last check is returned; when the
/// simplified path fails it, the path before simplification is tried.
///
/// Frames and units: configurations in SI (m, rad); the target in the scene's world frame (m).
///
/// Thread safety: plan() may run concurrently from several threads on one const Scene (each
/// query makes its own OMPL set-up and checkers; the Scene and RobotModel are only read).
#include <Eigen/Core>
#include <cmath>
#include <functional>
#include <optional>
#include <string>
#include <vector>

#include "cannula/planning/tip_target.hpp"
#include "cannula/planning/validity.hpp"

namespace cannula::planning {

/// The state of the planning phase, for PlanRequest::on_progress.
struct PlanProgress {
  double elapsed = 0.0;  ///< s since plan() began
  double budget = 0.0;   ///< s, PlanRequest::time
  int goal_states = 0;   ///< goal configurations sampled before planning
  /// Paths the planner has found so far (the anytime planners report each improvement).
  int solutions = 0;
  /// The length of the best path so far in the state space's metric (m); NaN before the first.
  double best_cost = std::nan("");
};

/// What to plan: from `start` to a tip target or to a joint-space goal.
struct PlanRequest {
  kinematics::Configuration start;
  /// The robot's state at `start` (rad); nullopt: its canonical state (turned from rest).
  std::optional<kinematics::TubeVector> start_psi;

  /// The tip target (position in the scene's world frame, m; tolerance, m; optional tip
  /// direction, world frame, with an angular tolerance, rad). Used when `joint_goal` is empty.
  TipTarget target;
  /// A joint-space goal instead of a tip target, reached to 1e-6 in the state space's metric (m).
  std::optional<kinematics::Configuration> joint_goal;

  /// See plannerNames() (ompl_setup.hpp); "deploy": RRT-Connect after trying the
  /// insertion-ordered deployment to each goal state (DeploymentRRTConnect).
  std::string planner = "deploy";
  /// s, wall clock for the whole query (goal sampling included); a query that ends Unreachable
  /// after its goal search adds the diagnosis of why, at most 1 s (diagnosis.hpp).
  double time = 1.0;
  std::uint64_t seed = 1;  ///< OMPL's and the goal sampler's random seeds
  /// Extension length of the planners that have one, in the state space's metric (m); 0: the
  /// planner's default (deploy: DeploymentRRTConnect::kDefaultRange; the others: OMPL's, a
  /// fifth of the space's extent).
  double range = 0.0;
  bool simplify = true;
  /// Whether the final check marks which of its points inside motions are in their canonical
  /// state (MotionChecker::markCanonical), which timeParametrize needs for a trajectory that
  /// re-validates. false saves one rest-turning solve per such point where no trajectory is
  /// written (the design objective).
  bool mark_canonical = true;
  /// The anytime planners (rrtstar, prmstar, bitstar) improve the path length until the time is
  /// spent; false stops them at their first solution.
  bool optimize = true;
  /// Goal states to sample through the IK before planning, and the share of `time` they may use
  /// (when none is found in that share, the search for one goes on up to 80 % of `time`). The
  /// IK's start table (512 drawn configurations) takes at most a quarter of that share, so that
  /// a slow model does not spend seconds on it before its first query (unbounded in the
  /// deterministic mode below). A slow model still overruns `time` by about one state check
  /// per step (a Cosserat model at 1e4 steps per radian: about 0.4 s each).
  int goal_samples = 4;
  double goal_time_fraction = 0.3;
  /// Deterministic mode (0: off, the default). With max_iterations > 0 nothing depends on the
  /// wall clock, so a query gives the same answer on any machine and under any load: goal
  /// sampling ends after `goal_attempts` IK queries (each bounded by its restart count, not by
  /// time), the planner after `max_iterations` checks of OMPL's termination condition (one per
  /// iteration of the tree planners), the simplification after its fixed rounds, the diagnosis
  /// of an unreachable target after its query count. `time` stays a safety net: a query that
  /// reaches it ends as in the timed mode and is no longer reproducible (its message says so).
  /// prmstar and lazyprm grow their roadmap in a thread of their own and are not deterministic
  /// in either mode.
  int max_iterations = 0;
  int goal_attempts = 200;  ///< IK queries for goal states in the deterministic mode (>= 1)
  ValidityOptions validity;
  /// Cancellation: when set, plan() polls it (from the calling thread and from the planner's,
  /// often: between IK queries while sampling goal states, at every check of OMPL's termination
  /// condition while planning and simplifying) and, once it returns true, stops and returns
  /// PlanStatus::Interrupted with no path. It must be cheap and thread-safe (e.g. read a
  /// std::atomic<bool> set by a signal handler). Empty: the query runs for its time budget.
  std::function<bool()> should_stop;
  /// What a stop (should_stop) does once the planner has found a path: true keeps the best path
  /// found so far (an anytime planner's current best; the path being simplified, as far as the
  /// simplification got), validates it as every path is validated and returns Solved with
  /// PlanResult::interrupted set (or ValidationFailed); false returns Interrupted with no path.
  /// Before a path exists a stop always gives Interrupted.
  bool keep_path_on_stop = false;
  /// Told of the planning phase (OMPL's solve) every `progress_interval` s, from the planner's
  /// thread (the caller's, or one of OMPL's: it must be thread-safe and quick). Empty: nothing.
  std::function<void(const PlanProgress&)> on_progress;
  double progress_interval = 1.0;  ///< s, > 0
};

enum class PlanStatus {
  Solved,        ///< `path` reaches the goal and passed the final validation
  InvalidInput,  ///< bad request (message says which field); nothing was planned
  StartInvalid,  ///< the start state fails the validity checks (message says which)
  GoalInvalid,   ///< the joint-space goal fails the validity checks
  Unreachable,   ///< no valid goal configuration exists for the tip target, as diagnosed
  NoPath,  ///< no path found within the time budget (nor, perhaps, a goal the diagnosis found)
  ValidationFailed,  ///< the planner's path failed the final start-to-end validation
  Interrupted,       ///< PlanRequest::should_stop returned true: stopped early, no path
};
/// "solved", "invalid_input", "start_invalid", "goal_invalid", "unreachable", "no_path",
/// "validation_failed", "interrupted".
const char* toString(PlanStatus status);

/// Why a query was not solved, in terms a user can act on (finer than PlanStatus).
enum class FailureReason {
  None,                ///< solved (or not yet known)
  InvalidInput,        ///< the request is invalid (message says which field)
  StartInvalid,        ///< the start state fails the validity checks
  GoalInvalid,         ///< the joint-space goal fails the validity checks
  TargetOutsideLumen,  ///< the target point is outside the lumen
  /// the target is inside the lumen, but so close to its wall that no tip within the tolerance
  /// can keep the thinnest tube's radius plus the clearance from it
  TargetNearWall,
  /// the target is inside a solid obstacle, or so near one that no tip within the tolerance
  /// can keep the thinnest tube's radius plus the clearance from it
  TargetInObstacle,
  OutOfReach,        ///< no configuration puts the tip on the target, walls ignored
  GoalsTouchWall,    ///< the target is reachable, but every goal configuration found is invalid
  NoPathInTime,      ///< valid goal configurations exist; no path was found in the budget
  ValidationFailed,  ///< the planner's path failed the final start-to-end validation
  Interrupted,       ///< stopped by PlanRequest::should_stop
  /// no valid goal configuration was found, and the diagnosis ran out of its time before a
  /// quarter of its IK queries, none of which found a goal candidate (a robot model too slow
  /// for the budget): too few queries to call the target out of reach
  Undecided,
};
/// "none", "invalid_input", "start_invalid", "goal_invalid", "target_outside_lumen",
/// "target_near_wall", "target_in_obstacle", "out_of_reach", "goals_touch_wall", "no_path_in_time",
/// "validation_failed", "interrupted", "undecided".
const char* toString(FailureReason reason);

/// The evidence behind a FailureReason (how each is measured: diagnosis.hpp). Lengths in m,
/// points in the scene's world frame; a field that does not apply to the reason is NaN
/// (numbers), -1 (indices), 0 (counts) or empty.
///
/// What fills it, per PlanStatus: Solved: reason None. InvalidInput, GoalInvalid,
/// ValidationFailed, Interrupted: the reason of that name, the message as explanation
/// (GoalInvalid: with the joint goal's wall contact when it touches a wall). StartInvalid: the
/// same, with the start's wall contact when it touches one (in collision or too close; base
/// outside the lumen, joint limits and instability have none). Unreachable: TargetOutsideLumen
/// or TargetNearWall or TargetInObstacle (found before goal sampling: target_wall_distance), else
/// diagnoseUnreachable's OutOfReach (closest_tip), GoalsTouchWall (the penetration fields) or
/// Undecided (closest_tip so far, ik_queries: the diagnosis's time ran out first).
/// NoPath: NoPathInTime, either because the goal search found no goal in its time while the
/// diagnosis found some (valid_goals: the diagnosis's; the target is reachable, the time ran out),
/// or with valid_goals the goal states sampled (1 for a joint goal) and, when the planner's time
/// ran out, `deployments`: where the insertion-ordered deployment of each goal state fails.

/// Where the insertion-ordered deployment (planning::deploymentPath: turn the tubes while
/// retracted, then extend them outermost first, each carrying the tubes inside it) of one goal
/// configuration first fails: what the deploy planner tries before its tree search, and the
/// way into a narrow airway. A snap or branch change while a tube extends says the overlapping
/// curved sections' relative rotation cannot be carried in that way (a design or rotation
/// matter); a wall contact says the goal is not reached by pushing the tubes out in order.
struct DeploymentBlock {
  /// The first invalid motion's status (MotionChecker::checkPath from the start); Valid when
  /// the whole deployment passes.
  MotionStatus status = MotionStatus::Valid;
  int segment = -1;  ///< its index among the deployment path's motions (-1 when valid)
  /// What that motion does: -1 turns the tubes (only rotations change); k >= 0 extends tube k
  /// (0-based, outermost first: the outermost tube that moves) and the tubes inside it.
  int tube = -1;
};

struct FailureDiagnosis {
  FailureReason reason = FailureReason::None;
  /// One sentence for a person, in the scene's length unit, e.g. "the target lies 0.42 mm
  /// outside the lumen"; tubes named 1-based ("tube 2 (middle)"). Empty when solved.
  std::string explanation;
  /// TargetOutsideLumen and TargetNearWall: the target's distance to the nearest lumen wall
  /// (m, >= 0; outside the lumen, or inside but so close to the wall that no tip within the
  /// tolerance can be clear of it: see checkTargetInLumen). `target_inside` is true exactly for
  /// TargetNearWall.
  double target_wall_distance = std::nan("");
  bool target_inside = false;
  /// TargetInObstacle: the obstacle's name (its scene entry's); target_wall_distance is the
  /// distance to its surface and target_inside whether the target lies inside it. Empty
  /// otherwise.
  std::string target_obstacle;
  /// OutOfReach: the closest tip position found with the walls ignored, and its distance to the
  /// target (m). With a target direction, "closest" is by the IK's own measure: the distance
  /// plus kinematics::IkTarget's default orientation_weight (0.01 m/rad) times the angle by
  /// which the tip tangent lies beyond the target's angular tolerance; that tip's angle to the
  /// direction (rad, in [0, pi]) is closest_tip_direction_error (NaN without a direction).
  Eigen::Vector3d closest_tip = Eigen::Vector3d::Constant(std::nan(""));
  double closest_tip_distance = std::nan("");
  double closest_tip_direction_error = std::nan("");
  /// GoalsTouchWall (and StartInvalid / GoalInvalid in contact): the wall contact
  /// (wallContact, diagnosis.hpp) of least shortfall over the goal configurations that failed
  /// for the walls: the penetration of the wall (m, >= 0; 0 for a configuration closer than
  /// the clearance but not touching; a lower bound when penetration_axis_crosses_wall), the
  /// arc length along the backbone where it is (m from the base), the tube forming the
  /// backbone there (0-based, outermost first; -1 when unknown) and the wall's point nearest
  /// the backbone's axis.
  double min_penetration = std::nan("");
  double penetration_arc_length = std::nan("");
  int penetration_tube = -1;
  Eigen::Vector3d penetration_point = Eigen::Vector3d::Constant(std::nan(""));
  /// The name (its scene entry's) of the wall, obstacle or octree penetration_point lies on;
  /// empty without a contact.
  std::string penetration_obstacle;
  /// The backbone's axis itself touches or crosses a wall there (leaves the lumen, or enters a
  /// solid obstacle): min_penetration is then the capsule's radius, a lower bound.
  bool penetration_axis_crosses_wall = false;
  /// The diagnosis's IK solutions reaching the target with the walls ignored (goal candidates);
  /// of them the valid ones, those failing for the walls (collision or clearance) and those
  /// failing for stability (snap from rest, margin below the minimum, canonical tip off the
  /// target: reachable only on another equilibrium branch). valid_goals is also the number of
  /// goal states sampled for NoPathInTime.
  int goal_candidates = 0;
  int valid_goals = 0;
  int wall_goals = 0;
  int unstable_goals = 0;
  int ik_queries = 0;  ///< IK queries made for the goal and the diagnosis
  /// NoPathInTime after the planner's budget ran out: one entry per goal state sampled (at
  /// most 16, in the goal sampler's order), see DeploymentBlock.
  std::vector<DeploymentBlock> deployments;
};

struct PlanResult {
  PlanStatus status = PlanStatus::InvalidInput;
  std::string message;
  /// Why the query was not solved (reason None when Solved).
  FailureDiagnosis failure;
  /// Path vertices from the start to the goal (joint space); empty unless Solved.
  std::vector<kinematics::Configuration> path;
  /// The final validation of `path`, with every checked point recorded (clearance included):
  /// what trajectory export interpolates.
  PathCheck check;
  std::string planner;
  double planning_time = 0.0;    ///< s, OMPL's solve
  double goal_time = 0.0;        ///< s, IK goal sampling
  double simplify_time = 0.0;    ///< s
  double validation_time = 0.0;  ///< s
  double total_time = 0.0;       ///< s
  int goal_states = 0;           ///< goal configurations sampled
  double path_length = 0.0;      ///< in the state space's metric (m)
  bool simplified = false;       ///< the returned path is the simplified one
  std::size_t collision_checks = 0;
  /// Solved after a stop (PlanRequest::keep_path_on_stop): `path` is the best found by then.
  bool interrupted = false;
};

/// Progress lines for long runs ("sampling goal states", "planning with deploy", ...).
using ProgressFn = std::function<void(const std::string&)>;

/// Throws cannula::Error naming the field when `request` is not a valid query on `model`: a
/// start (or joint goal) of the wrong size or not finite, a start_psi not of tubeCount() finite
/// angles, time not positive, range negative, goal_samples below 1, goal_time_fraction outside
/// (0, 1), progress_interval not positive, max_iterations negative, goal_attempts below 1,
/// invalid validity options or (without a joint goal) an invalid tip target. Joint
/// limits are not checked here (a start outside them is StartInvalid); the planner name is
/// checked by allocatePlanner (PlanningContext's constructor).
void requireValid(const PlanRequest& request, const kinematics::RobotModel& model);

/// Plans as described in the file comment. Never throws for expected outcomes: an invalid
/// request gives InvalidInput with a message naming the field.
PlanResult plan(const environment::Scene& scene, const PlanRequest& request,
                const ProgressFn& progress = {});

/// The robot's fully retracted configuration (every distal end at the base, rotations zero):
/// the default start of a robot deployed from a bronchoscope.
kinematics::Configuration retractedConfiguration(const kinematics::RobotModel& model);

}  // namespace cannula::planning

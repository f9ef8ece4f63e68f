#pragma once
/// \file
/// Time-parametrised trajectories from validated paths, their export (JSON, CSV), import and
/// independent re-validation.
///
/// A planned path (planner.hpp) is a list of joint-space vertices joined by straight segments,
/// each validated by the snap-free motion checker at the checked points recorded in its
/// PathCheck. timeParametrize() turns it into a trajectory that executes each straight segment
/// rest to rest with a synchronised trapezoidal (or, for short segments, triangular) velocity
/// profile: every joint moves in proportion along the segment, so the joint-space path is
/// exactly the validated one. It stops at every vertex on purpose: blending through a vertex
/// (parabolic blends, splines, time-optimal path following with non-zero vertex velocity) would
/// cut the corner, leaving the straight segments the motion validator checked, and the states
/// on the cut (snap, clearance, branch) would be unchecked.
///
/// Units: SI everywhere in this API and in the exported files (s, m, rad, m/s, rad/s, m/s^2,
/// rad/s^2). Every JSON field name carries its unit as a suffix (`time_s`, `translation_m`,
/// `rotation_rad`, ...) and the file repeats the units in `units`; `length_unit` records the
/// scene's display unit (what the CLI speaks), not the unit of the numbers. SI keeps the file
/// exact (doubles written with round-trip precision) and independent of the scene file.
///
/// Frames: tip poses and backbone points in the scene's world frame (m).
///
/// Thread safety: all functions are reentrant; validateTrajectory makes its own MotionChecker.
#include <Eigen/Geometry>
#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include "cannula/environment/scene.hpp"
#include "cannula/io/file_digest.hpp"
#include "cannula/kinematics/limit_messages.hpp"
#include "cannula/kinematics/robot_model.hpp"
#include "cannula/planning/planner.hpp"
#include "cannula/planning/tip_target.hpp"
#include "cannula/planning/validity.hpp"

namespace cannula::planning {

/// Actuator limits, the same for every tube: each tube's translation and rotation joint must
/// stay within these speeds and accelerations (absolute values). Defaults: 10 mm/s, 20 mm/s^2,
/// 90 deg/s, 180 deg/s^2 (a cautious bench-top actuation unit; an assumption, not a measured
/// robot).
struct JointLimits {
  double translation_speed = 10e-3;                  ///< m/s, > 0
  double translation_acceleration = 20e-3;           ///< m/s^2, > 0
  double rotation_speed = 1.5707963267948966;        ///< rad/s, > 0 (90 deg/s)
  double rotation_acceleration = 3.141592653589793;  ///< rad/s^2, > 0 (180 deg/s^2)
};

/// Throws cannula::Error naming the field unless every limit is finite and positive.
void requireValid(const JointLimits& limits);

/// The synchronised rest-to-rest profile of one straight joint-space segment, in terms of the
/// segment parameter s in [0, 1] (q(s) = q0 + s (q1 - q0)): s accelerates at `acceleration`
/// (1/s^2) up to `peak_rate` (1/s), cruises, and decelerates symmetrically. The rate and
/// acceleration bounds are the tightest over the joints: min_j v_j / |dq_j| and
/// min_j a_j / |dq_j|, so every joint stays within its limits and at least one reaches its
/// speed (trapezoid) or acceleration (triangle) limit: no shorter profile along the segment
/// exists. Duration: 1/V + V/A when V^2/A <= 1 (trapezoid), else 2/sqrt(A) (triangle); for a
/// single joint moving d this is d/v + v/a, resp. 2 sqrt(d/a).
struct SegmentProfile {
  double duration = 0.0;      ///< s; 0 for a zero-length segment
  double ramp_time = 0.0;     ///< s, the length of the acceleration phase
  double peak_rate = 0.0;     ///< 1/s, the largest ds/dt reached
  double acceleration = 0.0;  ///< 1/s^2, |d^2 s/dt^2| during the ramps

  /// The profile of the step `delta` = q1 - q0 (joint vector order of Configuration::toVector:
  /// p_0, alpha_0, p_1, ...). Throws cannula::Error on an odd size or a non-finite entry, or on
  /// invalid limits.
  static SegmentProfile forStep(const kinematics::JointVector& delta, const JointLimits& limits);
  /// The time (s, from the segment's start) at which the parameter reaches s (clamped to
  /// [0, 1]): the inverse of parameterAt.
  double timeAt(double s) const;
  /// The parameter s at `time` (s, clamped to [0, duration]).
  double parameterAt(double time) const;
};

/// Options of timeParametrize.
struct TrajectoryOptions {
  /// Spacing of the backbone points stored with each waypoint (m); 0: no backbone points.
  double backbone_spacing = 0.0;
  /// World <- robot base (Scene::worldFromBase() of the scene the path was checked in), which
  /// puts the backbone points in the world frame as the waypoints' tips are. Required (finite)
  /// when backbone_spacing > 0: no default, since the identity would silently give base-frame
  /// points beside world-frame tips.
  std::optional<Eigen::Isometry3d> world_from_base;
};

/// One waypoint of a trajectory.
struct Waypoint {
  double time = 0.0;  ///< s from the start
  /// True at a path vertex: the robot is at rest there.
  bool vertex = false;
  kinematics::Configuration q;  ///< m, rad; rotations continuous (not wrapped)
  kinematics::TubeVector psi;   ///< rad, the equilibrium angles
  Eigen::Isometry3d tip = Eigen::Isometry3d::Identity();  ///< world frame (m)
  /// m; +infinity in a scene without obstacles.
  double clearance = 0.0;
  double stability_margin = 1.0;  ///< dimensionless
  /// Backbone points from the base to the tip, world frame (m); empty unless asked.
  std::vector<Eigen::Vector3d> backbone;
};

/// What a planned trajectory was made for and how: enough to repeat the query (the same
/// settings, seed and files give the same path when the planner stopped for a reason other than
/// its wall-clock budget) and to see whether the files changed since.
struct PlanRecord {
  TipTarget target;          ///< world frame, m, rad
  std::uint64_t seed = 1;    ///< PlanRequest::seed
  std::string planner;       ///< the planner that solved (PlanResult::planner)
  double time = 0.0;         ///< s, PlanRequest::time (the wall-clock budget)
  bool simplify = true;      ///< PlanRequest::simplify
  int max_iterations = 0;    ///< PlanRequest::max_iterations (0: timed)
  int goal_attempts = 0;     ///< PlanRequest::goal_attempts (deterministic mode only, else 0)
  ValidityOptions validity;  ///< clearance, margin, capsule length planned with
  /// The scene, its robot and environment files (io::sceneFileDigests; may be empty).
  std::vector<io::FileDigest> files;
  std::string software;                   ///< "cannula <version()>"
  std::vector<std::string> command_line;  ///< the tool's arguments (empty from the API)
};

/// The record of a solved query: its target, seed, planner (the one that solved, else the one
/// asked for), time budget, simplification and validity options, software "cannula
/// <version()>"; no files and no command line (the caller adds them when it has them).
PlanRecord planRecord(const PlanRequest& request, const PlanResult& result);

/// A time-parametrised trajectory and what it was made for.
struct Trajectory {
  std::string robot_name;
  std::string scene;              ///< the scene file's path, as given (informative)
  std::string length_unit = "m";  ///< the scene's display unit (informative)
  std::string planner;            ///< may be empty
  /// `<tube>.translation`, `<tube>.rotation` per tube, outermost first (jointNames()).
  std::vector<std::string> joint_names;
  JointLimits limits;          ///< the limits it was timed with
  double duration = 0.0;       ///< s, the last waypoint's time
  double min_clearance = 0.0;  ///< m, over the waypoints (+infinity without obstacles)
  double min_margin = 1.0;     ///< over the waypoints
  /// m: the largest spacing of each waypoint's backbone points (TrajectoryOptions::
  /// backbone_spacing, kinematics::sampleBackbone); 0 when the waypoints carry none.
  double backbone_spacing = 0.0;
  std::vector<Waypoint> waypoints;
  /// The query it solves; nullopt in files written without one. validateTrajectory checks that
  /// the last waypoint reaches record->target.
  std::optional<PlanRecord> record;
};

/// `<name>.translation`, `<name>.rotation` for each tube, outermost first (a tube without a
/// name is called `tube<i>`).
std::vector<std::string> jointNames(const kinematics::RobotModel& model);

/// The state of a trajectory at a time.
struct TrajectoryState {
  kinematics::Configuration q;  ///< m, rad
  kinematics::TubeVector psi;   ///< rad: the start of the equilibrium solve at q
};

/// The state of `t` at `time` (s, from 0 to t.duration): the joints interpolated linearly
/// between the two waypoints around it (the motion is straight between them), psi likewise (a
/// start for forwardKinematics, which then solves the equilibrium at q); a waypoint's own time
/// gives that waypoint. Throws cannula::Error when t has no waypoint or time is outside [0,
/// duration] or not finite.
TrajectoryState trajectoryStateAt(const Trajectory& t, double time);

/// Throws cannula::Error "<source>: robot: expected '<model's name>' (the scene's) and its
/// joints, got '<t's robot>'" unless trajectory `t` is of `model`: its robot name and joint names
/// (jointNames) match. What showing or exporting a trajectory in a scene requires
/// (validateTrajectory reports the same as TrajectoryStatus::JointMismatch).
void requireTrajectoryOf(const Trajectory& t, const kinematics::RobotModel& model,
                         const std::string& source);

/// Times the path `vertices` (the path of a PlanResult) with the waypoints of its final
/// validation `check` (PlanResult::check: valid, recorded, vertex_index filled): the file
/// comment's rest-to-rest profile per segment, each checked point timed by the inverse of its
/// segment's profile at its motion parameter CheckedState::t. Checked points that would repeat
/// a time (a zero-length segment, a point at t = 0 of its segment) are dropped, and so are the
/// points inside a segment that are not their q's canonical state (CheckedState::canonical, as
/// MotionChecker::markCanonical sets it, which the planner's final check does: reached by
/// continuation on a minimum that turning from rest does not give), since
/// validateTrajectory re-checks every waypoint as a state reached from rest; the segment between
/// the points kept is the same straight motion. psi, tip,
/// clearance and margin are copied from the checked points; with options.backbone_spacing > 0
/// the backbone is recomputed from q and psi (forward kinematics warm-started at psi).
/// Throws cannula::Error when `check` is not valid or not recorded, backbone points are asked
/// for without a finite options.world_from_base, vertex_index does not match
/// `vertices`, sizes do not match the robot, or a motion parameter is outside [0, 1] or
/// decreasing within a segment.
Trajectory timeParametrize(const kinematics::RobotModel& model, const PathCheck& check,
                           const std::vector<kinematics::Configuration>& vertices,
                           const JointLimits& limits, const TrajectoryOptions& options = {});

/// The JSON document of a trajectory (format "cannula-trajectory", version 1; all numbers SI,
/// see the file comment; non-finite clearances are written as null). Layout:
///
///     {"format": "cannula-trajectory", "version": 1, "robot": name, "scene": path,
///      "length_unit": "mm", "planner": "rrtconnect",
///      "units": {"time": "s", "translation": "m", "rotation": "rad", ...},
///      "joint_names": ["outer.translation", "outer.rotation", ...],
///      "limits": {"translation_speed_m_per_s": .., "translation_acceleration_m_per_s2": ..,
///                 "rotation_speed_rad_per_s": .., "rotation_acceleration_rad_per_s2": ..},
///      "summary": {"duration_s": .., "min_clearance_m": .., "min_margin": .., "waypoints": ..,
///                  "vertices": ..},
///      "waypoints": [{"time_s": .., "vertex": true, "translation_m": [..], "rotation_rad": [..],
///                     "psi_rad": [..], "tip": {"position_m": [x, y, z],
///                     "quaternion_wxyz": [w, x, y, z]}, "clearance_m": .., "stability_margin": ..,
///                     "backbone_m": [[x, y, z], ...]   (only when the trajectory has them)}],
///      "backbone_spacing_m": ..   (only with backbone points: their sampling, which
///                                  validation repeats),
///      "plan": {"target": {"position_m": [x, y, z], "tolerance_m": .., "direction": [..] | null,
///                          "angular_tolerance_rad": .. | null},
///               "seed": 1, "planner": "deploy", "time_s": .., "simplify": true,
///               "max_iterations": 0, "goal_attempts": 0,
///               "clearance_m": .., "min_margin": .., "max_capsule_length_m": ..,
///               "files": [{"role": "scene", "path": .., "sha256": ..}, ...],
///               "software": "cannula 0.1.0", "command_line": ["plan", "--scene", ...]}
///               (only with a record; older files without it still read)}
std::string trajectoryJson(const Trajectory& trajectory);

/// The CSV text: a header row `time_s,<joint>_m|_rad...,tip_x_m,tip_y_m,tip_z_m,clearance_m,
/// stability_margin`, then one row per waypoint (SI, round-trip precision; an infinite
/// clearance is written `inf`).
std::string trajectoryCsv(const Trajectory& trajectory);

/// trajectoryJson / trajectoryCsv written with io::writeFileAtomically (throws as it does).
void writeTrajectoryJson(const Trajectory& trajectory, const std::string& path);
void writeTrajectoryCsv(const Trajectory& trajectory, const std::string& path);

/// Parses a trajectory document; `source` names it in messages. Throws cannula::Error
/// "<source>: <field>: expected X, got Y" on malformed input: not JSON, another format or
/// version, a missing key or a value of the wrong type, a vector of the wrong size (joint
/// vectors must have one entry per tube of joint_names), a NaN or infinite number (a null
/// clearance reads as +infinity), a quaternion that is not of unit length (to 1e-6), no
/// waypoint, times that do not start at 0 and increase strictly, or a `summary` (optional)
/// that does not say what the waypoints say (its duration, least clearance and margin, to 1e-9
/// relative; its waypoint and vertex counts and planner exactly), or a key the format does not
/// have (in the document, limits, summary, a waypoint or its tip, plan, its target or a file
/// entry; `units` is informative and not read). Limits are checked as by
/// requireValid(JointLimits).
Trajectory parseTrajectoryJson(const std::string& text, const std::string& source);
/// Reads and parses the file (throws cannula::Error naming it when it cannot be read).
Trajectory readTrajectoryJson(const std::string& path);

enum class TrajectoryStatus {
  Valid,
  JointMismatch,       ///< robot name, joint names or count differ from the scene's robot
  Malformed,           ///< wrong vector sizes, non-finite values or non-increasing times
  OutsideJointLimits,  ///< a waypoint breaks a joint limit of the robot
  SpeedLimit,          ///< a joint's speed between two waypoints exceeds its limit
  AccelerationLimit,   ///< the speeds imply an acceleration beyond the limit (rest included)
  InvalidMotion,       ///< the snap-free motion check along the waypoints fails
  StateMismatch,       ///< a recorded psi or tip differs from the recomputed one
  TargetMissed,        ///< the last waypoint's tip does not reach the recorded target
};
/// "valid", "joint_mismatch", "malformed", "outside_joint_limits", "speed_limit",
/// "acceleration_limit", "invalid_motion", "state_mismatch", "target_missed".
const char* toString(TrajectoryStatus status);

struct TrajectoryCheck {
  TrajectoryStatus status = TrajectoryStatus::Valid;
  std::string message;  ///< empty when valid
  int waypoint = -1;    ///< the first failing waypoint (-1 when valid or not about one)
  /// The re-validation of the waypoints as a path (filled when it was run).
  PathCheck path;
  bool valid() const { return status == TrajectoryStatus::Valid; }
};

/// How the input files a trajectory was planned with (record->files) differ from those it is
/// checked against: `checked`, the digests of the scene given and the files it names
/// (io::sceneFileDigests; its roles "scene", "robot", "environment[i]"). One line per
/// difference, in the recorded order, then the checked order:
/// - a role both have, with other contents: "<role>: checked against <path> (sha256 <now>),
///   planned with <recorded path> (sha256 <recorded>)", or, when the two paths are the same,
///   "<role> <path>: the file differs from the one planned with (sha256 <recorded>, now <now>)";
/// - a recorded "environment[i]" that `checked` lacks (checked not empty): "<role> <path>:
///   planned with this file, not in the scene checked against"; a checked one not recorded (the
///   record naming any file): "<role> <path>: in the scene checked against, not in the one
///   planned with";
/// - any other recorded role `checked` lacks (the task file of `cannula tasks`, or every file
///   when `checked` is empty): the file at its recorded path against its digest, "<role>
///   <path>: the file differs from the one planned with (...)" or "... cannot be read now
///   (planned with sha256 <recorded>)".
/// Files with the same contents under another path are no difference. Empty without a record
/// or when nothing differs. Recorded paths are read as recorded (relative ones against the
/// working directory).
std::vector<std::string> recordedFileChanges(const Trajectory& trajectory,
                                             const std::vector<io::FileDigest>& checked = {});

/// Tolerances of validateTrajectory.
struct TrajectoryTolerances {
  double psi = 1e-6;            ///< rad, recorded vs recomputed psi
  double tip_position = 1e-6;   ///< m
  double tip_angle = 1e-6;      ///< rad
  double relative_rate = 1e-6;  ///< allowed relative excess over a speed/acceleration limit
  double clearance = 1e-6;      ///< m, recorded vs recomputed clearance of a waypoint
  double margin = 1e-5;         ///< recorded vs recomputed stability margin of a waypoint
};

/// Re-checks a trajectory against a scene, independently of how it was made, in this order:
/// 1. robot name, joint names and count match the scene's robot (JointMismatch); sizes and
///    finiteness, times strictly increasing (Malformed);
/// 2. every waypoint inside the robot's joint limits (OutsideJointLimits);
/// 3. per joint, the mean speed |dq| / dt between consecutive waypoints within the speed limit
///    (SpeedLimit); the change of mean speed between consecutive intervals divided by half
///    their total duration within the acceleration limit, and, since the robot starts, ends and
///    stops at every vertex at rest, |dq| / dt <= a dt / 2 on the intervals next to them
///    (AccelerationLimit). These hold exactly for any motion that respects the limits, so a
///    correct trajectory passes them up to `tolerances.relative_rate`;
/// 4. the waypoints as a path, MotionChecker::checkPath from the first waypoint's canonical
///    state with `options` (no snap, no branch jump, margin, clearance, base inside the lumen)
///    (InvalidMotion; the waypoint reported is the end of the first failing motion, 0 when the
///    start fails);
/// 5. each recorded psi, tip pose, clearance and stability margin equal to the recomputed
///    state's to the tolerances (StateMismatch; an infinite clearance, without obstacles,
///    equals only an infinite one), and, with backbone points (backbone_spacing > 0), every
///    waypoint's points equal, in number and each to tolerances.tip_position, to the backbone
///    sampled again at that spacing from the recomputed state (a waypoint without them, or
///    points without a spacing, is Malformed), so a controller may trust the per-waypoint
///    figures;
/// 6. with a record (Trajectory::record), the recomputed tip of the last waypoint within the
///    recorded target's tolerance of its position (+ tolerances.tip_position) and, with a
///    recorded direction, within its angular tolerance (+ tolerances.tip_angle) of it
///    (TargetMissed). The recorded file digests are not compared here (the scene given is
///    the one checked against); recordedFileChanges() lists the files that differ.
/// Messages speak the scene's units (planning::messageUnits: its length unit, degrees, tubes
/// from 1), as the command line does. Throws
/// cannula::Error only for invalid options or limits.
TrajectoryCheck validateTrajectory(const environment::Scene& scene, const Trajectory& trajectory,
                                   const ValidityOptions& options, const JointLimits& limits,
                                   const TrajectoryTolerances& tolerances = {});

/// What a caller of validateTrajectory replaced of what the trajectory brings (its recorded
/// clearance and margin, its own limits), and the names it offers for that, for the sentences of
/// looserThanPlanDefaults ("--clearance" on the command line, "clearance=" in Python).
struct ValidationOverrides {
  bool clearance = false, min_margin = false, speed = false, acceleration = false,
       rotation_speed = false, rotation_acceleration = false;
  std::string clearance_name = "--clearance", min_margin_name = "--min-margin",
              speed_name = "--max-speed", acceleration_name = "--max-acceleration",
              rotation_speed_name = "--max-rotation-speed",
              rotation_acceleration_name = "--max-rotation-acceleration";
};

/// What a trajectory is checked against that comes from the file itself and is looser than
/// plan's defaults (ValidityOptions{}, JointLimits{}, TipTarget{}), so that "valid" says less
/// than a reader may think: one sentence each, in this order: the clearance, the stability
/// margin (both unless overridden), the recorded target's tolerance and angular tolerance (no
/// override: the target is the file's), the four joint limits (unless overridden). `validity`
/// and `limits` are those checked against; lengths in `units` (its length unit), angles in
/// degrees. `cannula validate` warns each; Python's validate() returns them.
std::vector<std::string> looserThanPlanDefaults(const Trajectory& trajectory,
                                                const ValidityOptions& validity,
                                                const JointLimits& limits,
                                                const ValidationOverrides& overrides,
                                                const kinematics::MessageUnits& units);

/// What `trajectory` is checked against where its user says nothing else: the validity options
/// of its recorded query (the clearance, margin and capsule length it was planned with), or,
/// for a file without a record, those plan uses by default (ValidityOptions{}). Its joint
/// limits are its own (Trajectory::limits). `cannula validate` and Python's validate() both
/// start from these.
ValidityOptions recordedValidity(const Trajectory& trajectory);

}  // namespace cannula::planning

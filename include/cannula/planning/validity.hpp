#pragma once
/// \file
/// What makes a robot state and a motion valid for planning (no OMPL header here).
///
/// States. The equilibrium of a concentric-tube robot depends on its history, not only on its
/// joint values q. A planner state is q alone, so every q is given one physical state: its
/// *canonical* state, the minimum reached by turning the tubes from rest (all rotations zero,
/// the same translations) to q (kinematics::turnFromRest). A state is valid when
///   1. q is inside the joint limits;
///   2. turning from rest reaches it without a snap, and its stability margin is at least
///      ValidityOptions::min_margin;
///   3. the backbone, swept as capsules (environment/capsules.hpp), stays at least
///      ValidityOptions::clearance away from every wall and obstacle of the scene;
///   4. the base lies inside the lumen (a property of the scene: when it fails, nothing is valid).
///
/// Motions. A motion is the straight joint-space segment q(t) = q0 + t (q1 - q0), t in [0, 1],
/// driven from the state psi0 at q0. It is valid when the equilibrium followed by continuation
/// from psi0 (kinematics::followPath) never snaps, keeps its margin at or above min_margin at
/// every point checked, arrives at q1 in q1's canonical state (to 1e-6 rad: otherwise the motion
/// has changed branch, and later motions from q1 would assume the wrong state), and every
/// checked backbone is valid as above. Points are taken where the continuation's samples fall
/// (at most ValidityOptions::max_rotation_step and max_translation_step apart) and intervals are
/// bisected until consecutive backbones are at most ValidityOptions::max_displacement apart.
/// The displacement of two backbones is the largest distance between their points at equal arc
/// length (every displacement_spacing, tips included; a shorter backbone is compared by its
/// tip) plus the chord-to-arc bound kappa h^2 / 8 of each. Collision is then checked by
/// conservative advancement: a clearance query at a reference point gives its clearance d; later
/// points whose backbone moved (counting also the growth of the swept radius, where an outer
/// tube advances) less than d - clearance - max_displacement from the reference are clear by the
/// triangle inequality and need no query; the first point that is not becomes the next reference.
/// So collision is checked at a resolution set by the backbone's motion, not by joint-space
/// distance, and free space costs few queries. Near the wall (the last clearance measured below
/// clearance + 2 max_displacement, where it would cover no later point) a point is decided by
/// the cheaper contact test with the radii grown by the clearance instead, for up to 8 points in
/// a row before a clearance is measured again; a point that test refuses is measured, so the
/// outcome, the last valid point and the message are those of a clearance query at every point
/// (about a quarter less time for a design search in a real airway, bench/README.md). In a scene
/// without obstacles no query is made.
///
/// Direction matters: a motion valid from q0 to q1 need not be valid from q1 to q0.
///
/// Frames and units: configurations in SI (m, rad); tip poses and contact points in the world
/// frame of the scene (m).
///
/// Thread safety: a MotionChecker is per thread (it owns solver and collision workspaces); many
/// checkers may share one const Scene.
#include <Eigen/Geometry>
#include <array>
#include <atomic>
#include <memory>
#include <string>
#include <unordered_map>
#include <vector>

#include "cannula/environment/scene.hpp"
#include "cannula/kinematics/forward_kinematics.hpp"
#include "cannula/kinematics/stability.hpp"

namespace cannula::planning {

/// Thresholds and resolutions of the validity checks (SI units).
struct ValidityOptions {
  /// Smallest stability margin accepted (dimensionless, see kinematics/equilibrium.hpp; 0 is a
  /// snap). 0.05 keeps the robot away from the fold, where a small model error would snap it.
  double min_margin = 0.05;
  /// Smallest distance between the capsule backbone and the scene (m). The capsules already
  /// contain the tubes; this is the safety margin on top.
  double clearance = 0.2e-3;
  /// Capsule resolution (m), environment/capsules.hpp.
  double max_capsule_length = 2e-3;
  /// Largest backbone displacement between two collision checks along a motion (m). Together
  /// with `clearance` it bounds what can be missed between checks: a wall closer than the
  /// clearance is never crossed while the backbone moves less than max_displacement when
  /// max_displacement <= clearance.
  double max_displacement = 0.2e-3;
  /// Spacing of the backbone points compared for the displacement (m).
  double displacement_spacing = 2e-3;
  /// Largest joint steps between continuation samples along a motion (rad, m).
  double max_rotation_step = 0.1;
  double max_translation_step = 2e-3;
  /// Continuation settings (kinematics/stability.hpp); `samples` and `stop_at_first_snap` are
  /// set by the checker.
  kinematics::PathFollowOptions follow;
};

/// Throws cannula::Error naming the option when a value is NaN, negative, or (resolutions and
/// steps) not positive, or the path-following options are invalid ("follow.<field>: ...",
/// kinematics::requireValid).
void requireValid(const ValidityOptions& options);

enum class StateStatus {
  Valid,
  OutsideJointLimits,  ///< breaks a joint limit
  NotConverged,        ///< the equilibrium solver failed (message says where)
  SnapsFromRest,       ///< turning from rest snaps: not on the untwisted branch
  LowMargin,           ///< stable, but the margin is below min_margin
  InCollision,         ///< the backbone touches the scene
  TooClose,            ///< clear, but closer than the required clearance
  BaseOutsideLumen,    ///< the scene's base is outside its lumen
};
/// "valid", "outside_joint_limits", "not_converged", "snaps_from_rest", "low_margin",
/// "in_collision", "too_close", "base_outside_lumen".
const char* toString(StateStatus status);

/// A checked robot state.
struct CheckedState {
  double t = 0.0;  ///< motion parameter (0 for a single state)
  kinematics::Configuration q;
  kinematics::TubeVector psi;                             ///< rad
  Eigen::Isometry3d tip = Eigen::Isometry3d::Identity();  ///< world frame (m)
  double stability_margin = 1.0;                          ///< dimensionless
  /// m; +infinity in a scene without obstacles. Only filled when asked (see MotionChecker);
  /// otherwise NaN.
  double clearance = 0.0;
  /// Whether psi is q's canonical state (turning from rest reaches it without a snap, to the
  /// checker's same-state tolerance of 1e-6 rad). A motion's end always is (else the motion is a
  /// branch jump); a point inside a motion, reached by continuation, need not be: the followed
  /// minimum can be one that turning from rest at that q never reaches. Computed by
  /// MotionChecker::markCanonical (the planner's final check does it for the trajectory export);
  /// true elsewhere.
  bool canonical = true;
};

struct StateCheck {
  StateStatus status = StateStatus::Valid;
  std::string message;  ///< empty when valid; in the scene's units (planning::messageUnits)
  CheckedState state;   ///< filled as far as the checks got
  bool valid() const { return status == StateStatus::Valid; }
  /// Whether the checks got as far as the state's canonical equilibrium (turned from rest
  /// without a snap) and its stability margin, so that `state` holds them: Valid, LowMargin,
  /// InCollision and TooClose.
  bool hasCanonicalState() const {
    return status == StateStatus::Valid || status == StateStatus::LowMargin ||
           status == StateStatus::InCollision || status == StateStatus::TooClose;
  }
};

enum class MotionStatus {
  Valid,
  StartInvalid,        ///< the start state fails the state checks
  OutsideJointLimits,  ///< an end breaks a joint limit
  NotConverged,        ///< the continuation failed
  Snap,                ///< the followed minimum disappears (the robot would snap)
  BranchJump,          ///< arrives in a state other than the end's canonical state
  LowMargin,           ///< the margin drops below min_margin
  InCollision,         ///< the backbone touches the scene
  TooClose,            ///< the backbone comes within the clearance of the scene (not touching)
};
/// "valid", "start_invalid", "outside_joint_limits", "not_converged", "snap", "branch_jump",
/// "low_margin", "in_collision", "too_close".
const char* toString(MotionStatus status);

struct MotionCheck {
  MotionStatus status = MotionStatus::Valid;
  /// Empty when valid; else what fails and where along the motion, in the scene's units, e.g.
  /// "the backbone comes 0.18 mm from the scene, within the required clearance of 0.2 mm, past
  /// fraction 0.25 of the motion" (the fraction is last_valid_t).
  std::string message;
  /// The last point known valid: motion parameter and state (t = 0 and the start when the
  /// start itself fails; t = 1 when the motion is valid). A point short of the end is given
  /// only when the state followed there is its canonical state (a valid state of its own);
  /// otherwise it is the start.
  double last_valid_t = 0.0;
  CheckedState last_valid;
  /// Every point checked, in order of t, when recording was asked (the end state included).
  std::vector<CheckedState> checked;
  int collision_checks = 0;
  bool valid() const { return status == MotionStatus::Valid; }
};

/// A whole path: motions chained, each driven from where the previous one arrived.
struct PathCheck {
  MotionStatus status = MotionStatus::Valid;
  /// Empty when valid; else "segment i: " and motion_message (a one-vertex path: motion_message
  /// alone).
  std::string message;
  /// The failing motion's own message (MotionCheck::message); empty when valid.
  std::string motion_message;
  int failed_segment = -1;  ///< index of the first invalid motion (-1 when valid)
  /// Every checked point along the path (when recorded), each path vertex included once.
  std::vector<CheckedState> checked;
  /// Index into `checked` of each path vertex (when recorded).
  std::vector<std::size_t> vertex_index;
  double min_clearance = 0.0;  ///< m, over the checked points (when recorded)
  double min_margin = 1.0;     ///< over the checked points
  bool valid() const { return status == MotionStatus::Valid; }
};

/// Checks states, motions and paths against one scene (see the file comment).
class MotionChecker {
 public:
  /// Throws cannula::Error on invalid options. The scene must outlive the checker.
  explicit MotionChecker(const environment::Scene& scene, ValidityOptions options = {});
  ~MotionChecker();
  MotionChecker(const MotionChecker&) = delete;
  MotionChecker& operator=(const MotionChecker&) = delete;

  const environment::Scene& scene() const { return scene_; }
  const ValidityOptions& options() const { return options_; }

  /// The canonical state of q with checks 1, 2 and 4 of the file comment only (no collision
  /// query): what goal tests need. Throws as checkState.
  StateCheck canonicalState(const kinematics::Configuration& q);

  /// The canonical state of q and its checks. With `with_clearance` the clearance is computed
  /// (slower); otherwise only "touches within the clearance or not". Throws cannula::Error when
  /// q has the wrong size or a NaN entry.
  StateCheck checkState(const kinematics::Configuration& q, bool with_clearance = false);

  /// The motion from q0 (in state psi0; nullopt: q0's canonical state, which must then be
  /// valid) to q1. With `record`, MotionCheck::checked lists every checked point with its
  /// clearance. Throws cannula::Error on wrongly sized or NaN input.
  MotionCheck checkMotion(const kinematics::Configuration& q0,
                          const std::optional<kinematics::TubeVector>& psi0,
                          const kinematics::Configuration& q1, bool record = false);

  /// The path through `vertices` (at least one), driven from `start_psi` at the first vertex
  /// (nullopt: its canonical state), motion after motion. Stops at the first invalid motion.
  PathCheck checkPath(const std::vector<kinematics::Configuration>& vertices,
                      const std::optional<kinematics::TubeVector>& start_psi = std::nullopt,
                      bool record = true);

  /// Sets CheckedState::canonical of every point of `check.checked` that is not a vertex
  /// (check.vertex_index) to whether turning from rest at its q reaches its psi without a snap,
  /// to the same-state tolerance; vertices are left as they are (a motion's end is canonical by
  /// the motion check). What timeParametrize needs to export only waypoints that re-validate.
  /// Precondition: `check` recorded (checkPath with record = true) on this checker's scene.
  /// Cost: one rest-turning solve per such point (cached), so checkPath leaves it to the
  /// callers that export.
  void markCanonical(PathCheck& check);

  /// Number of states checked against the scene so far (readable from any thread): a point the
  /// contact test refuses and a clearance query then measures counts once.
  std::size_t collisionChecks() const { return collision_checks_.load(); }

 private:
  /// Backbone points at equal arc-length spacing with the swept radius there (base frame, m).
  struct BackboneSamples {
    std::vector<Eigen::Vector3d> points;
    std::vector<double> radii;
    double bow = 0.0;  ///< largest chord-to-arc distance between neighbouring points (m)
  };
  static double displacement(const BackboneSamples& a, const BackboneSamples& b, bool with_growth);
  /// A checked point of a motion with its backbone.
  struct MotionNode {
    CheckedState state;
    BackboneSamples backbone;
  };
  // checkMotion in three steps; each returns Valid to go on, or the motion's status with the
  // reason in the string.
  /// Step 1: both ends within the joint limits, and the start state (q0 in psi0, or q0's
  /// canonical state) valid; `start` gets it with its backbone (and out.checked, with `record`).
  MotionStatus motionStart(const kinematics::Configuration& q0,
                           const std::optional<kinematics::TubeVector>& psi0,
                           const kinematics::Configuration& q1, bool record, MotionNode& start,
                           MotionCheck& out, std::string& why);
  /// Step 2: follows the equilibrium from `start` to q1 (continuation, bisection to
  /// max_displacement, margin, conservative-advancement collision checks); `arrived` gets the
  /// psi reached at q1.
  MotionStatus followMotion(const kinematics::Configuration& q0,
                            const kinematics::Configuration& q1, bool record, MotionNode start,
                            MotionCheck& out, std::string& why, kinematics::TubeVector& arrived);
  /// Step 3: the motion arrives in q1's canonical state (otherwise BranchJump).
  MotionStatus motionArrival(const kinematics::Configuration& q1,
                             const kinematics::TubeVector& arrived, std::string& why);
  /// Sets status, message and collision count of `out`; after a failure past the start, makes
  /// the last valid point a canonical state (else the start, `start_state`).
  void finishMotion(MotionStatus status, std::string message, const CheckedState* start_state,
                    std::size_t checks_before, MotionCheck& out);
  /// The state turned from rest (kinematics::turnFromRest, stopping at a snap), or one solve
  /// where the energy is provably convex.
  kinematics::PathResult fromRest(const kinematics::Configuration& q);
  kinematics::PathResult computeFromRest(const kinematics::Configuration& q);
  StateCheck computeState(const kinematics::Configuration& q, bool with_clearance);
  /// Puts the shape of a checked state back into data_ (after a cache hit).
  void refreshShape(const CheckedState& state);

  /// Results per exact joint vector (bit-equal coordinates), cleared when full.
  using Key = std::array<double, 2 * kinematics::kMaxTubes>;
  struct KeyHash {
    std::size_t operator()(const Key& k) const;
  };
  static Key keyOf(const kinematics::Configuration& q);
  static constexpr std::size_t kCacheSize = 1 << 14;
  std::unordered_map<Key, StateCheck, KeyHash> state_cache_;
  std::unordered_map<Key, kinematics::PathResult, KeyHash> rest_cache_;
  bool shapeAt(const kinematics::Configuration& q, const kinematics::TubeVector& psi,
               CheckedState& out);
  /// `counted`: whether the query counts in collisionChecks() (not the measurement of a point
  /// the contact test already counted: a point is counted once).
  StateStatus collisionStatus(bool with_clearance, CheckedState& out, bool counted = true);
  void backbone(BackboneSamples& out) const;

  const environment::Scene& scene_;
  ValidityOptions options_;
  kinematics::KinematicsData data_;
  environment::SceneChecker scene_checker_;
  std::atomic<std::size_t> collision_checks_{0};
};

}  // namespace cannula::planning

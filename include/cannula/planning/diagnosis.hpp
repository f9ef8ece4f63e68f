#pragma once
/// \file
/// Why a planning query failed, with the evidence (no OMPL header here): the checks behind
/// PlanResult::failure (planner.hpp). plan() and PlanningContext (planning_context.hpp) call
/// them only where a query fails, except checkTargetInLumen, a cheap test made before goal
/// sampling; they are public for tools that diagnose tasks of their own (plan_bench).
///
/// The measures:
///
/// - Target in the lumen (checkTargetInLumen). The target's depth in the lumen is its distance
///   to the nearest lumen wall (exact point-to-triangle distance through FCL), positive when it
///   lies inside a lumen mesh (environment::insideClosedMesh), negative outside. A tip within
///   the target's tolerance `tol` of the target lies at most depth + tol deep (the distance to a
///   surface is 1-Lipschitz), and a valid tip needs more than r_min + clearance (the thinnest
///   tube's outer radius, innermost tube, plus ValidityOptions::clearance: the tip capsule is at
///   least that thick). So when depth + tol <= r_min + clearance no valid state reaches the
///   target, whatever the robot does: the query can end at once. A scene without a lumen has no
///   lumen check. The same bound holds for each obstacle mesh (Role::Obstacle), with the
///   target's distance to its surface, negative inside it when it is a solid (closed) mesh: a
///   target inside an obstacle, or too near one, ends the query as well. Octrees likewise: the
///   target's exact distance to the nearest occupied voxel; for a target inside an occupied
///   voxel (its depth there unknown), the query ends when no voxel within the tolerance of it
///   is free, since a valid tip must lie in free space.
///
/// - Wall contact of a state (wallContact). The validity check asks every capsule of the swept
///   backbone (environment/capsules.hpp: radius r_k, the outer radius of the outermost tube
///   there plus the capsule's sagitta) to stay more than the clearance c from every wall and
///   obstacle. FCL's penetration depth is not reliable on meshes (collision.hpp), so the depth is
///   measured on the capsule's AXIS segment instead: with d_k the exact distance of the axis
///   segment to the walls, the shortfall of capsule k is r_k + c - d_k (> 0: the check fails
///   there) and its penetration of the wall max(0, r_k - d_k) (0 for a capsule closer than the
///   clearance that does not touch). Where the axis itself touches or crosses a wall (d_k = 0:
///   the backbone leaves the lumen, or enters a solid obstacle) the depth is unknown and at
///   least r_k: the penetration reported is that lower bound r_k and axis_crosses_wall is set.
///   The state's contact is its capsule of largest shortfall (any capsule whose axis crosses a
///   wall counts as larger than every other); its location is the point of the axis nearest the
///   wall (arc length from the base, m), the wall's point nearest it (world frame) and the tube
///   forming the backbone there (the outermost tube present, 0-based; tubeAtArcLength).
///
/// - Unreachable targets (diagnoseUnreachable), when goal sampling found no valid goal
///   configuration: bounded IK queries with the walls ignored (kinematics::IkSolver, one
///   attempt per start, stability margin 0 in the IK so that reach and stability are told
///   apart). The starts alternate between a table of 5 x max_queries configurations drawn at
///   random (kinematics::randomConfiguration, rotations within +-pi, a generator seeded from
///   DiagnosisOptions::seed; its drawing stops once half of max_time has passed), taken in
///   order of their tips' distance to the target, and
///   configurations drawn afresh. Every configuration the IK converged to, or left within the
///   target's tolerance (a goal candidate), is checked as a planner state
///   (MotionChecker::checkState): its canonical tip must reach the target (else it reaches it
///   only on another equilibrium branch: counted with the unstable ones), its stability (snap
///   from rest, margin), its walls. The outcome: no goal candidate: OutOfReach (the closest tip
///   and its distance; "out of reach" of these queries: when max_time cuts them short, the
///   explanation's query count says how few there were), or Undecided when max_time left time
///   for fewer than a quarter of max_queries (the closest tip so far; a robot model too slow
///   for the time, so nothing is ruled out); a valid candidate: NoPathInTime (the
///   goal search missed valid goals; valid_goals counts them); otherwise GoalsTouchWall, with
///   the least wall contact over the candidates that failed for the walls (by shortfall) or,
///   when every candidate failed for stability, that said.
///
/// Units: SI (m, rad) in every field; the explanations in the scene's length unit.
/// Thread safety: the functions only read the scene; several may run concurrently.
#include <Eigen/Core>
#include <cmath>
#include <cstdint>
#include <functional>
#include <optional>
#include <string>
#include <vector>

#include "cannula/environment/scene.hpp"
#include "cannula/kinematics/limit_messages.hpp"
#include "cannula/planning/planner.hpp"

namespace cannula::planning {

/// The target's place in the lumen (see the file comment).
struct TargetLumenCheck {
  /// The scene has a lumen, so the lumen check was made (otherwise the lumen's fields are
  /// default; the obstacles are checked in any scene).
  bool checked = false;
  bool inside = true;  ///< the target lies inside a lumen mesh
  /// Distance from the target to the nearest lumen wall (m, >= 0; NaN when not checked).
  double wall_distance = std::nan("");
  /// r_min + clearance (m): the depth a valid tip needs, more than this (set when the lumen was
  /// checked or an obstacle decided).
  double required_depth = std::nan("");
  /// A valid state may reach the target: no obstacle decided otherwise (obstacle < 0, octree < 0),
  /// and the lumen was not checked or depth + tolerance > required_depth.
  bool reachable = true;
  /// Signed depth (m): wall_distance inside, -wall_distance outside.
  double depth() const { return inside ? wall_distance : -wall_distance; }
  /// The first obstacle (index into Scene::walls(), Role::Obstacle) that no valid tip within
  /// the tolerance can keep clear of (-1: none; then the lumen decides `reachable`), the
  /// target's distance to its surface (m, >= 0) and whether the target lies inside it (a solid
  /// mesh). Checked whether or not the scene has a lumen.
  int obstacle = -1;
  double obstacle_distance = std::nan("");
  bool inside_obstacle = false;
  /// The same for an octree (index into Scene::octrees(); -1: none; set only when no mesh
  /// obstacle decided): the target's distance to its nearest occupied voxel (obstacle_distance,
  /// 0 inside one; inside_obstacle then), and for a target inside an occupied voxel, that no
  /// voxel within the tolerance of it is free (OctreeObstacle::freeSpaceWithin).
  int octree = -1;
};

/// The check of the file comment for `target` (world frame, m; tolerance m > 0) in `scene` with
/// the clearance of `validity`. Cost: one point-in-mesh test (O(triangles)) per lumen and
/// solid obstacle mesh and one distance query per lumen and obstacle mesh; for a target inside
/// a solid obstacle, also a bounding-volume tree of that mesh's surface. Throws cannula::Error on a
/// non-finite target or a tolerance that is not positive.
TargetLumenCheck checkTargetInLumen(const environment::Scene& scene, const TipTarget& target,
                                    const ValidityOptions& validity);

/// The wall contact of one robot state (see the file comment).
struct WallContact {
  /// Some capsule comes within r_k + clearance of a wall or obstacle (the state's collision
  /// check fails); false also in a scene without walls.
  bool touches = false;
  /// The contact's capsule axis touches or crosses a wall: `penetration` is a lower bound.
  bool axis_crosses_wall = false;
  /// Shortfall r_k + c - d_k of the contact's capsule (m; > 0 when touches; NaN without a
  /// capsule); +infinity when the axis crosses a wall.
  double shortfall = std::nan("");
  double penetration = std::nan("");  ///< m, >= 0: max(0, r_k - d_k), or r_k (crossing)
  double arc_length = std::nan("");   ///< m from the base, of the axis point nearest the wall
  int tube = -1;                      ///< tube forming the backbone there (0-based, outermost 0)
  Eigen::Vector3d point = Eigen::Vector3d::Constant(std::nan(""));  ///< wall point, world (m)
  /// What `point` lies on: the index of the scene's wall (Scene::walls(), a lumen or an obstacle
  /// mesh) or octree (Scene::octrees()) nearest it; the other -1 (both -1 without a contact).
  int wall = -1;
  int octree = -1;
  /// The state's backbone capsules (for the record).
  int capsules = 0;
};

/// The wall contact of the robot in state (q, psi) in `scene`, the capsules cut at
/// validity.max_capsule_length, shortfalls against validity.clearance. `psi` must be an
/// equilibrium of q (e.g. MotionChecker::checkState's state.psi); it is the warm start of the
/// forward kinematics, whose converged angles are used. Only the capsules that fail the grown
/// check are measured axis by axis. Throws cannula::Error on wrongly sized or non-finite input
/// or invalid options; a state whose forward kinematics fails gives touches = false and NaNs.
WallContact wallContact(const environment::Scene& scene, const kinematics::Configuration& q,
                        const kinematics::TubeVector& psi, const ValidityOptions& validity);

/// The tube forming the backbone at arc length `s` (m from the base) of the shape in `data`
/// (after forwardKinematics): the outermost tube present in the backbone piece containing s
/// (0-based, outermost first); at a boundary between pieces, the proximal piece. -1 when s
/// lies outside [0, tip arc length] (to 1e-12 m) or no shape is computed.
int tubeAtArcLength(const kinematics::RobotModel& model, const kinematics::KinematicsData& data,
                    double s);

/// Bounds of diagnoseUnreachable.
struct DiagnosisOptions {
  int max_queries = 200;  ///< IK queries at most (>= 1)
  /// s, wall clock at most (> 0; +infinity: no time limit); checked before each query
  double max_time = 1.0;
  std::uint64_t seed = 1;  ///< seeds the drawn configurations (the IK's own restarts too)
};

/// The diagnosis of a tip target for which no valid goal configuration was found (see the file
/// comment): the reason (OutOfReach, GoalsTouchWall or NoPathInTime) and its evidence, with
/// ik_queries the diagnosis's queries and an explanation in the scene's length unit. The same
/// seed gives the same queries and result as long as max_time does not cut them short (a
/// query, one IK attempt of at most 60 iterations, takes about a millisecond).
/// `should_stop` (when set) is polled before each query: when it returns true the diagnosis
/// stops and returns reason Interrupted. The target's tolerance and direction are the
/// request's. Throws cannula::Error on an invalid target, options or bounds.
FailureDiagnosis diagnoseUnreachable(const environment::Scene& scene, const TipTarget& target,
                                     const ValidityOptions& validity,
                                     const DiagnosisOptions& options = {},
                                     const std::function<bool()>& should_stop = {});

/// The diagnosis of a target that checkTargetInLumen found unreachable: reason
/// TargetInObstacle (inside an obstacle or nearer it than any valid tip within the tolerance
/// can be: target_obstacle, target_wall_distance to its surface, target_inside whether inside
/// it), else TargetOutsideLumen (outside the lumen) or TargetNearWall (inside it, nearer its
/// wall than any valid tip can be), target_wall_distance, target_inside; and an explanation
/// such as "the target lies 0.42 mm outside the lumen" (in the scene's length unit).
/// Precondition: !check.reachable.
FailureDiagnosis targetOutsideLumen(const environment::Scene& scene, const TargetLumenCheck& check);

/// The reason a PlanStatus maps to where no finer one is known: Solved None, InvalidInput
/// InvalidInput, StartInvalid StartInvalid, GoalInvalid GoalInvalid, Unreachable None (the
/// diagnosis decides: checkTargetInLumen, diagnoseUnreachable), NoPath NoPathInTime,
/// ValidationFailed ValidationFailed, Interrupted Interrupted.
FailureReason defaultReason(PlanStatus status);

/// The diagnosis of a query that ended with `status` and `message` where no finer check ran:
/// reason defaultReason(status) and the message as explanation; for NoPath (NoPathInTime) with
/// valid_goals = `valid_goals` (the goal states sampled) and an explanation naming them and the
/// budget: `max_iterations` planner iterations in the deterministic mode (> 0), else `time` (s).
/// Solved gives reason None and no explanation.
FailureDiagnosis defaultDiagnosis(PlanStatus status, const std::string& message, int valid_goals,
                                  double time, int max_iterations = 0);

/// Where the insertion-ordered deployment (deploymentPath) of each of `goals` first fails
/// (DeploymentBlock, planner.hpp), checked from `start` in state `start_psi` (nullopt: its
/// canonical state) by `checker` (MotionChecker::checkPath; checker's scene and validity
/// options). One entry per goal, in order. Cost: one path check per goal (milliseconds each).
/// Throws cannula::Error as deploymentPath does (a configuration outside the joint limits) or
/// on wrongly sized input.
std::vector<DeploymentBlock> diagnoseDeployments(
    MotionChecker& checker, const kinematics::Configuration& start,
    const std::optional<kinematics::TubeVector>& start_psi,
    const std::vector<kinematics::Configuration>& goals);

/// One clause for an explanation, grouping the blocks by what fails and which tube extends,
/// most frequent first: "their insertion-ordered deployments: 3 snap or change equilibrium
/// branch while tube 1 (outer) extends, 1 comes within the clearance of the wall while tube 3
/// (inner) extends". Empty for no blocks.
std::string describeDeployments(const kinematics::RobotModel& robot,
                                const std::vector<DeploymentBlock>& blocks);

/// The diagnosis of an invalid start or joint goal (reason StartInvalid or GoalInvalid):
/// `explanation` as given and, when the state (q in state `psi`, or nullopt: q's state turned
/// from rest) is within the joint limits, has an equilibrium and touches a wall, its wall
/// contact (wallContact) in the penetration fields. Never throws for a state that has no
/// equilibrium (the fields stay NaN); throws cannula::Error on wrongly sized or non-finite input.
FailureDiagnosis stateFailure(const environment::Scene& scene, FailureReason reason,
                              std::string explanation, const kinematics::Configuration& q,
                              const std::optional<kinematics::TubeVector>& psi,
                              const ValidityOptions& validity);

/// A length in the scene's unit for explanations: "0.42 mm" (3 significant digits).
std::string formatLength(const environment::Scene& scene, double metres);

/// How the planning messages (explanations, MotionChecker and validateTrajectory messages)
/// speak: the scene's length unit, degrees, tubes counted from 1 (the units of the scene file
/// and the command line; the numbers of the API stay SI).
kinematics::MessageUnits messageUnits(const environment::Scene& scene);

}  // namespace cannula::planning

#include "cannula/planning/diagnosis.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <iomanip>
#include <limits>
#include <random>
#include <sstream>

#include "cannula/environment/capsules.hpp"
#include "cannula/environment/collision.hpp"
#include "cannula/environment/mesh.hpp"
#include "cannula/error.hpp"
#include "cannula/kinematics/forward_kinematics.hpp"
#include "cannula/kinematics/inverse_kinematics.hpp"
#include "cannula/kinematics/sampling.hpp"
#include "cannula/kinematics/stability.hpp"
#include "cannula/planning/state_space.hpp"

namespace cannula::planning {

using kinematics::Configuration;
using kinematics::TubeVector;
using Clock = std::chrono::steady_clock;

namespace {

constexpr double kPi = 3.14159265358979323846;
constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
constexpr double kInf = std::numeric_limits<double>::infinity();

/// Every wall and obstacle of the scene as the collision checker takes them.
environment::CollisionChecker sceneChecker(const environment::Scene& scene) {
  std::vector<const environment::MeshObstacle*> meshes;
  for (const environment::MeshObstacle& m : scene.walls()) meshes.push_back(&m);
  std::vector<const environment::OctreeObstacle*> octrees;
  for (const environment::OctreeObstacle& o : scene.octrees()) octrees.push_back(&o);
  return environment::CollisionChecker(std::move(meshes), std::move(octrees));
}

/// 3 significant digits ("0.433", "12.3"), none after the point from 1000 on ("1234"), and 3
/// significant digits with an exponent from 1e9 on ("1.73e+305").
std::string formatNumber(double v) {
  std::ostringstream s;
  if (std::abs(v) >= 1000.0 && std::abs(v) < 1e9) {
    s << std::fixed << std::setprecision(0) << v;
  } else {
    s.precision(3);
    s << v;
  }
  return s.str();
}

/// "(x, y, z) mm" in the scene's unit, to 0.01 mm.
std::string formatPoint(const environment::Scene& scene, const Eigen::Vector3d& p) {
  const double k = 1.0 / scene.metresPerUnit();
  const int decimals = std::max(0, static_cast<int>(std::ceil(-std::log10(1e-5 * k) - 1e-9)));
  std::ostringstream s;
  s << std::fixed << std::setprecision(decimals) << "(" << p.x() * k << ", " << p.y() * k << ", "
    << p.z() * k << ") " << scene.lengthUnit();
  return s.str();
}

/// "1 configuration" / "2 configurations".
std::string count(int n, const std::string& noun) {
  return std::to_string(n) + " " + noun + (n == 1 ? "" : "s");
}

/// "tube 2 (middle)": 1-based, with the tube's name when it has one.
std::string tubeName(const kinematics::RobotModel& model, int tube) {
  if (tube < 0 || tube >= model.tubeCount()) return "an unknown tube";
  const std::string& name = model.tube(tube).spec.name;
  return "tube " + std::to_string(tube + 1) + (name.empty() ? "" : " (" + name + ")");
}

/// The scene entry's name of wall `wall` (Scene::walls()) or else octree `octree`
/// (Scene::octrees()); empty when both are -1.
std::string entryName(const environment::Scene& scene, int wall, int octree) {
  if (wall >= 0) return scene.walls().at(static_cast<std::size_t>(wall)).name();
  if (octree >= 0) return scene.octrees().at(static_cast<std::size_t>(octree)).name();
  return "";
}

/// The name of what a contact's point lies on; empty without one.
std::string contactObstacle(const environment::Scene& scene, const WallContact& c) {
  return entryName(scene, c.wall, c.octree);
}

/// What a contact touches, in words: "the wall" (a lumen's), "the obstacle 'NAME'" or "the
/// octree 'NAME'".
std::string contactSurface(const environment::Scene& scene, const WallContact& c) {
  if (c.octree >= 0) return "the octree '" + contactObstacle(scene, c) + "'";
  if (c.wall >= 0 && scene.roles().at(static_cast<std::size_t>(c.wall)) != environment::Role::Lumen)
    return "the obstacle '" + contactObstacle(scene, c) + "'";
  return "the wall";
}

/// The wall contact in words, e.g. "tube 2 (middle) penetrates the wall by 0.31 mm, 23.4 mm
/// from the base, at (1, 2, 3) mm" ("the obstacle 'NAME'" or "the octree 'NAME'" for an
/// obstacle's).
std::string contactPhrase(const environment::Scene& scene, const WallContact& c, double clearance) {
  const std::string where =
      formatLength(scene, c.arc_length) + " from the base, at " + formatPoint(scene, c.point);
  const std::string tube = tubeName(scene.robot(), c.tube);
  const std::string surface = contactSurface(scene, c);
  if (c.axis_crosses_wall)
    return "the backbone's axis crosses " + surface + " on " + tube + ", " + where +
           " (penetration at least " + formatLength(scene, c.penetration) + ")";
  if (c.penetration > 0.0)
    return tube + " penetrates " + surface + " by " + formatLength(scene, c.penetration) + ", " +
           where;
  return tube + " comes within " + formatLength(scene, std::max(0.0, clearance - c.shortfall)) +
         " of " + surface + " (the clearance is " + formatLength(scene, clearance) + "), " + where;
}

void copyContact(const environment::Scene& scene, const WallContact& c, FailureDiagnosis& f) {
  f.min_penetration = c.penetration;
  f.penetration_arc_length = c.arc_length;
  f.penetration_tube = c.tube;
  f.penetration_point = c.point;
  f.penetration_obstacle = contactObstacle(scene, c);
  f.penetration_axis_crosses_wall = c.axis_crosses_wall;
}

/// Whether the scene's only collision geometry is its lumens' walls (no obstacle mesh, no
/// octree): what failures may then call "the wall".
bool onlyLumenWalls(const environment::Scene& scene) {
  if (!scene.octrees().empty()) return false;
  for (const environment::Role r : scene.roles())
    if (r != environment::Role::Lumen) return false;
  return true;
}

/// Whether the canonical tip of a checked state reaches the target.
bool reaches(const CheckedState& s, const TipTarget& target) {
  return tipTargetError(target, s.tip).within(target);
}

}  // namespace

std::string formatLength(const environment::Scene& scene, double metres) {
  return formatNumber(metres / scene.metresPerUnit()) + " " + scene.lengthUnit();
}

kinematics::MessageUnits messageUnits(const environment::Scene& scene) {
  kinematics::MessageUnits u;
  u.length = scene.lengthUnit();
  u.metres_per_unit = scene.metresPerUnit();
  u.degrees = true;
  u.one_based_tubes = true;
  return u;
}

FailureReason defaultReason(PlanStatus status) {
  switch (status) {
    case PlanStatus::Solved:
    case PlanStatus::Unreachable:
      return FailureReason::None;
    case PlanStatus::InvalidInput:
      return FailureReason::InvalidInput;
    case PlanStatus::StartInvalid:
      return FailureReason::StartInvalid;
    case PlanStatus::GoalInvalid:
      return FailureReason::GoalInvalid;
    case PlanStatus::NoPath:
      return FailureReason::NoPathInTime;
    case PlanStatus::ValidationFailed:
      return FailureReason::ValidationFailed;
    case PlanStatus::Interrupted:
      return FailureReason::Interrupted;
  }
  return FailureReason::None;
}

FailureDiagnosis defaultDiagnosis(PlanStatus status, const std::string& message, int valid_goals,
                                  double time, int max_iterations) {
  FailureDiagnosis f;
  f.reason = defaultReason(status);
  if (status == PlanStatus::Solved) return f;
  f.explanation = message;
  if (f.reason == FailureReason::NoPathInTime) {
    f.valid_goals = valid_goals;
    f.explanation = std::to_string(valid_goals) + " valid goal configuration" +
                    (valid_goals == 1 ? " was" : "s were") + " found, but no path to them within " +
                    (max_iterations > 0
                         ? "the budget of " + std::to_string(max_iterations) + " planner iterations"
                         : "the time budget of " + formatNumber(time) + " s") +
                    " (" + message + ")";
  }
  return f;
}

TargetLumenCheck checkTargetInLumen(const environment::Scene& scene, const TipTarget& target,
                                    const ValidityOptions& validity) {
  requireValid(target);
  requireValid(validity);
  TargetLumenCheck out;
  double r_min = kInf;
  for (const kinematics::Tube& t : scene.robot().tubes())
    r_min = std::min(r_min, 0.5 * t.spec.outer_diameter);
  const double required = r_min + validity.clearance;
  // The obstacles: the target's signed distance to each (negative inside a solid one) plus the
  // tolerance must exceed r_min + clearance, as for the lumen below.
  environment::CapsuleChain point;
  environment::Capsule c;
  c.a = c.b = target.position;
  c.radius = 0.0;
  point.capsules.push_back(c);
  for (std::size_t k = 0; k < scene.walls().size() && out.obstacle < 0; ++k) {
    if (scene.roles()[k] != environment::Role::Obstacle) continue;
    const environment::MeshObstacle& m = scene.walls()[k];
    // Inside as the collision checker decides it for a solid (its winding number about the
    // point, collision_checker_impl.hpp), so that both agree on nested or grazing cases.
    const bool inside =
        m.solid() && std::abs(environment::windingNumber(m.mesh(), target.position)) >= 0.5;
    double distance = 0.0;
    if (inside) {
      // Inside a solid every query collides: the distance to its surface from a surface-only
      // copy (its tree built here, only for a target that lies inside an obstacle).
      const environment::MeshObstacle surface(m.mesh(), m.name(), environment::MeshInterior::Free);
      const environment::ClearanceResult d =
          environment::CollisionChecker({&surface}).clearance(point, Eigen::Isometry3d::Identity());
      distance = d.in_collision ? 0.0 : d.clearance;
    } else {
      const environment::ClearanceResult d =
          environment::CollisionChecker({&m}).clearance(point, Eigen::Isometry3d::Identity());
      distance = d.in_collision ? 0.0 : d.clearance;
    }
    if (!((inside ? -distance : distance) + target.tolerance > required)) {
      out.obstacle = static_cast<int>(k);
      out.obstacle_distance = distance;
      out.inside_obstacle = inside;
      out.required_depth = required;
      out.reachable = false;
    }
  }
  // Octrees: the distance to the nearest occupied voxel, exact (0 inside one); inside one, a
  // valid tip within the tolerance needs a voxel that is not occupied within the tolerance.
  for (std::size_t k = 0; k < scene.octrees().size() && out.obstacle < 0 && out.octree < 0; ++k) {
    const environment::OctreeObstacle& o = scene.octrees()[k];
    const environment::ClearanceResult d =
        environment::CollisionChecker({}, {&o}).clearance(point, Eigen::Isometry3d::Identity());
    // A point has no volume: FCL's contact test may miss it, the distance search does not.
    const bool inside = d.in_collision || !(d.clearance > 0.0);
    const bool blocked = inside ? !o.freeSpaceWithin(target.position, target.tolerance)
                                : !(d.clearance + target.tolerance > required);
    if (!blocked) continue;
    out.octree = static_cast<int>(k);
    out.obstacle_distance = inside ? 0.0 : d.clearance;
    out.inside_obstacle = inside;
    out.required_depth = required;
    out.reachable = false;
  }
  if (!scene.hasLumen()) return out;
  out.checked = true;
  std::vector<const environment::MeshObstacle*> lumens;
  out.inside = false;
  for (std::size_t k = 0; k < scene.walls().size(); ++k) {
    if (scene.roles()[k] != environment::Role::Lumen) continue;
    lumens.push_back(&scene.walls()[k]);
    if (!out.inside && environment::insideClosedMesh(scene.walls()[k].mesh(), target.position))
      out.inside = true;
  }
  // The exact distance from the point to the nearest lumen triangle: a capsule of zero length
  // and radius at the target (world frame).
  environment::CollisionChecker checker(lumens);
  const environment::ClearanceResult r = checker.clearance(point, Eigen::Isometry3d::Identity());
  out.wall_distance = r.in_collision ? 0.0 : r.clearance;
  if (!(out.wall_distance < 1e150)) {
    // So far away that the squared distance overflows (FCL then answers the largest double):
    // the distance to the lumens' bounding box instead, computed without squaring. It differs
    // from the distance to the wall by at most the box's diagonal, nothing at that distance in
    // double precision.
    Eigen::AlignedBox3d box;
    for (const environment::MeshObstacle* m : lumens)
      for (const Eigen::Vector3d& v : m->mesh().vertices) box.extend(v);
    const Eigen::Vector3d nearest = target.position.cwiseMax(box.min()).cwiseMin(box.max());
    out.wall_distance = (target.position - nearest).stableNorm();
  }
  out.required_depth = required;
  out.reachable = out.reachable && out.depth() + target.tolerance > out.required_depth;
  return out;
}

FailureDiagnosis targetOutsideLumen(const environment::Scene& scene,
                                    const TargetLumenCheck& check) {
  if (check.reachable) throw Error("targetOutsideLumen: expected a check that found no valid tip");
  FailureDiagnosis f;
  if (check.octree >= 0 || check.obstacle >= 0) {
    // An obstacle decided: an octree (its voxels) or an obstacle mesh.
    const bool octree = check.octree >= 0;
    const std::string name = entryName(scene, octree ? -1 : check.obstacle, check.octree);
    f.reason = FailureReason::TargetInObstacle;
    f.target_obstacle = name;
    f.target_wall_distance = check.obstacle_distance;
    f.target_inside = check.inside_obstacle;
    const std::string which =
        octree ? "an occupied voxel of the octree '" + name + "'" : "the obstacle '" + name + "'";
    const std::string room =
        ": no tip within the tolerance of it can keep the thinnest tube's "
        "radius plus the clearance (" +
        formatLength(scene, check.required_depth) + ") from it";
    if (!check.inside_obstacle)
      f.explanation = "the target lies only " + formatLength(scene, check.obstacle_distance) +
                      " from " + which + room;
    else if (octree)  // its depth in the voxels is not measured
      f.explanation = "the target lies inside " + which +
                      ", and no voxel within the tolerance of it is free: no tip there can be "
                      "clear of it";
    else
      f.explanation = "the target lies inside " + which + ", " +
                      formatLength(scene, check.obstacle_distance) + " from its surface" + room;
    return f;
  }
  f.reason = check.inside ? FailureReason::TargetNearWall : FailureReason::TargetOutsideLumen;
  f.target_wall_distance = check.wall_distance;
  f.target_inside = check.inside;
  if (!check.inside) {
    f.explanation =
        "the target lies " + formatLength(scene, check.wall_distance) + " outside the lumen";
  } else {
    f.explanation = "the target lies only " + formatLength(scene, check.wall_distance) +
                    " inside the lumen wall: no tip within the tolerance of it can keep the "
                    "thinnest tube's radius plus the clearance (" +
                    formatLength(scene, check.required_depth) + ") from the wall";
  }
  return f;
}

int tubeAtArcLength(const kinematics::RobotModel& model, const kinematics::KinematicsData& data,
                    double s) {
  if (data.link_frames.empty()) return -1;
  const std::vector<kinematics::Link>& pieces = kinematics::backbonePieces(model, data);
  if (pieces.empty() || !std::isfinite(s)) return -1;
  const double tip = pieces.back().s_begin + pieces.back().length;
  constexpr double kTol = 1e-12;
  if (s < -kTol || s > tip + kTol) return -1;
  for (const kinematics::Link& p : pieces) {
    if (p.present == 0u || s > p.s_begin + p.length + kTol) continue;
    if (p.length <= 0.0 && s > p.s_begin + kTol) continue;
    for (int i = 0; i < model.tubeCount(); ++i)
      if (p.present & (1u << i)) return i;
  }
  return -1;
}

WallContact wallContact(const environment::Scene& scene, const Configuration& q,
                        const TubeVector& psi, const ValidityOptions& validity) {
  const kinematics::RobotModel& model = scene.robot();
  requireValid(validity);
  model.requireConfiguration(q, "q");
  if (psi.size() != model.tubeCount() || !psi.allFinite())
    throw Error("wallContact: psi: expected " + std::to_string(model.tubeCount()) +
                " finite angles");
  WallContact out;
  if (scene.walls().empty() && scene.octrees().empty()) return out;
  kinematics::KinematicsData data(model);
  data.psi = psi;
  data.has_solution = true;
  const kinematics::FkResult fk = kinematics::forwardKinematics(model, data, q);
  if (fk.status != kinematics::FkStatus::Ok) return out;
  const environment::CapsuleChain chain =
      environment::sweptBackbone(model, data, validity.max_capsule_length);
  out.capsules = static_cast<int>(chain.capsules.size());
  if (chain.capsules.empty()) return out;
  environment::CapsuleChain grown = chain;
  for (environment::Capsule& c : grown.capsules) c.radius += validity.clearance;
  environment::CollisionChecker checker = sceneChecker(scene);
  const environment::ClearanceResult g = checker.clearance(grown, scene.worldFromBase());
  if (!g.in_collision) return out;
  out.touches = true;
  std::vector<int> measured;
  for (const environment::CapsuleContact& c : g.contacts) measured.push_back(c.capsule);
  if (measured.empty())  // rounding between the tests: measure every capsule
    for (int k = 0; k < out.capsules; ++k) measured.push_back(k);
  out.shortfall = -kInf;
  for (const int k : measured) {
    if (k < 0 || k >= out.capsules) continue;
    const environment::Capsule& cap = chain.capsules[static_cast<std::size_t>(k)];
    environment::CapsuleChain axis;
    axis.capsules.push_back(cap);
    axis.capsules.back().radius = 0.0;
    const environment::ClearanceResult a = checker.clearance(axis, scene.worldFromBase());
    WallContact here;
    if (a.in_collision) {
      here.axis_crosses_wall = true;
      here.shortfall = kInf;
      here.penetration = cap.radius;
      if (!a.contacts.empty()) {
        here.arc_length = a.contacts.front().arc_length;
        here.point = a.contacts.front().point;
      } else {
        here.arc_length = 0.5 * (cap.s_begin + cap.s_end);
        here.point = a.point_on_obstacle;
      }
    } else {
      here.shortfall = cap.radius + validity.clearance - a.clearance;
      here.penetration = std::max(0.0, cap.radius - a.clearance);
      here.arc_length = a.closest_arc_length;
      here.point = a.point_on_obstacle;
    }
    // The largest shortfall; of axes crossing a wall the first along the backbone.
    if (here.shortfall > out.shortfall) {
      out.axis_crosses_wall = here.axis_crosses_wall;
      out.shortfall = here.shortfall;
      out.penetration = here.penetration;
      out.arc_length = here.arc_length;
      out.point = here.point;
    }
  }
  if (!(out.shortfall > -kInf)) {
    out.shortfall = kNaN;
    return out;
  }
  out.tube = tubeAtArcLength(model, data, out.arc_length);
  // What the point lies on: the wall or octree nearest it (a point, exactly; 0 on the surface).
  double nearest = kInf;
  const environment::Capsule at{out.point, out.point, 0.0, 0.0, 0.0};
  environment::CapsuleChain probe;
  probe.capsules.push_back(at);
  const auto consider = [&](environment::CollisionChecker single, int wall, int octree) {
    const environment::ClearanceResult d = single.clearance(probe, Eigen::Isometry3d::Identity());
    const double distance = d.in_collision ? 0.0 : d.clearance;
    if (distance < nearest) {
      nearest = distance;
      out.wall = wall;
      out.octree = octree;
    }
  };
  if (out.point.allFinite()) {
    for (std::size_t k = 0; k < scene.walls().size(); ++k)
      consider(environment::CollisionChecker({&scene.walls()[k]}), static_cast<int>(k), -1);
    for (std::size_t k = 0; k < scene.octrees().size(); ++k)
      consider(environment::CollisionChecker({}, {&scene.octrees()[k]}), -1, static_cast<int>(k));
  }
  return out;
}

FailureDiagnosis stateFailure(const environment::Scene& scene, FailureReason reason,
                              std::string explanation, const Configuration& q,
                              const std::optional<TubeVector>& psi,
                              const ValidityOptions& validity) {
  const kinematics::RobotModel& model = scene.robot();
  model.requireConfiguration(q, "q");
  FailureDiagnosis f;
  f.reason = reason;
  f.explanation = std::move(explanation);
  if (!scene.baseInsideLumen() || !model.checkLimits(q).ok) return f;
  TubeVector state_psi;
  if (psi) {
    state_psi = *psi;
  } else {
    const kinematics::PathResult rest = kinematics::turnFromRest(model, q);
    if (rest.status != kinematics::PathStatus::Completed || !rest.snaps.empty()) return f;
    state_psi = rest.final_psi;
  }
  const WallContact c = wallContact(scene, q, state_psi, validity);
  if (!c.touches || !std::isfinite(c.arc_length)) return f;
  copyContact(scene, c, f);
  f.explanation += ": " + contactPhrase(scene, c, validity.clearance);
  return f;
}

FailureDiagnosis diagnoseUnreachable(const environment::Scene& scene, const TipTarget& target,
                                     const ValidityOptions& validity,
                                     const DiagnosisOptions& options,
                                     const std::function<bool()>& should_stop) {
  requireValid(target);
  requireValid(validity);
  if (options.max_queries < 1)
    throw Error("DiagnosisOptions::max_queries: expected at least 1, got " +
                std::to_string(options.max_queries));
  if (!(options.max_time > 0.0))  // +infinity: the query count alone
    throw Error("DiagnosisOptions::max_time: expected a positive number of seconds (or infinity)");
  const kinematics::RobotModel& model = scene.robot();
  const Clock::time_point t0 = Clock::now();

  // The IK with the walls ignored: one attempt per start, margin 0 so that stability is judged
  // by the state check below. Starts: alternately the configurations of a table of drawn ones
  // whose tips lie nearest the target (nearest first) and configurations drawn afresh.
  kinematics::IkTarget ik_target;
  const Eigen::Isometry3d base_from_world = scene.worldFromBase().inverse();
  ik_target.position = base_from_world * target.position;
  if (target.direction) {
    ik_target.direction = base_from_world.linear() * target.direction->normalized();
    ik_target.angular_tolerance = kIkAngularShare * target.angular_tolerance;
  }
  kinematics::IkOptions ik;
  ik.position_tolerance = std::min(1e-5, 0.1 * target.tolerance);
  ik.time_budget = 0.05;
  ik.max_restarts = 0;
  ik.table_candidates = 0;
  ik.seed = options.seed;
  ik.min_margin = 0.0;
  const kinematics::IkSolver solver(model, ik, 0);
  std::mt19937_64 rng(options.seed * 0x9e3779b97f4a7c15ull + 0x2545f4914f6cdd1dull);
  std::vector<std::pair<double, Configuration>> table;
  {
    kinematics::KinematicsData data(model);
    const int size = 5 * options.max_queries;
    // At most half the time: a slow model (a fine Cosserat resolution) leaves the rest to the
    // queries, and a time-bounded diagnosis stays within its time.
    for (int k = 0; k < size; ++k) {
      if (k > 0 &&
          std::chrono::duration<double>(Clock::now() - t0).count() > 0.5 * options.max_time)
        break;
      const Configuration q = kinematics::randomConfiguration(model, rng, kPi);
      data.reset();
      const kinematics::FkResult fk = kinematics::forwardKinematics(model, data, q);
      if (fk.status != kinematics::FkStatus::Ok || !fk.stable) continue;
      table.emplace_back((fk.tip.translation() - ik_target.position).norm(), q);
    }
    std::stable_sort(table.begin(), table.end(),
                     [](const auto& a, const auto& b) { return a.first < b.first; });
  }
  std::size_t next_table = 0;
  MotionChecker checker(scene, validity);

  FailureDiagnosis f;
  double best_error = kInf, best_measure = kInf;
  WallContact least;
  least.shortfall = kInf;
  bool have_contact = false;
  for (int k = 0; k < options.max_queries; ++k) {
    if (should_stop && should_stop()) {
      FailureDiagnosis stopped;
      stopped.reason = FailureReason::Interrupted;
      stopped.explanation = "stopped on request while diagnosing the unreachable target";
      stopped.ik_queries = f.ik_queries;
      return stopped;
    }
    if (k > 0 && std::chrono::duration<double>(Clock::now() - t0).count() > options.max_time) break;
    const Configuration seed = k % 2 == 0 && next_table < table.size()
                                   ? table[next_table++].second
                                   : kinematics::randomConfiguration(model, rng, kPi);
    const kinematics::IkResult r = solver.solve(ik_target, seed);
    ++f.ik_queries;
    if (r.status == kinematics::IkStatus::InvalidInput) continue;
    // Closest by the IK's own measure: the distance, plus the angle beyond the target's cone
    // at the IK's default weight.
    const double excess =
        target.direction ? std::max(0.0, r.direction_error - target.angular_tolerance) : 0.0;
    const double error = r.position_error + kinematics::IkTarget{}.orientation_weight * excess;
    if (error < best_measure) {
      best_measure = error;
      best_error = r.position_error;
      f.closest_tip = scene.worldFromBase() * r.tip.translation();
      if (target.direction) f.closest_tip_direction_error = r.direction_error;
    }
    // A candidate: converged to the IK's tolerance, or short of it but within the target's.
    const bool within = r.position_error <= target.tolerance &&
                        (!target.direction || r.direction_error <= target.angular_tolerance);
    if (r.status != kinematics::IkStatus::Converged && !within) continue;
    ++f.goal_candidates;
    const StateCheck c = checker.checkState(r.q);
    // A goal with a canonical state and a margin above the minimum (a low margin counts as
    // unstable here).
    const bool shaped = c.hasCanonicalState() && c.status != StateStatus::LowMargin;
    if (!shaped || !reaches(c.state, target)) {
      ++f.unstable_goals;  // no stable canonical state, low margin, or another branch
      continue;
    }
    if (c.status == StateStatus::Valid) {
      ++f.valid_goals;
      continue;
    }
    ++f.wall_goals;
    const WallContact w = wallContact(scene, r.q, c.state.psi, validity);
    if (!w.touches || !std::isfinite(w.arc_length)) continue;
    const bool better = !have_contact || w.shortfall < least.shortfall ||
                        (w.shortfall == least.shortfall && w.penetration < least.penetration);
    if (better) {
      least = w;
      have_contact = true;
    }
  }

  const std::string tolerance = formatLength(scene, target.tolerance);
  // The diagnosis's own queries (the goal search's are counted in the query's message, and
  // both in FailureDiagnosis::ik_queries once the query ends).
  const std::string queries = "a diagnosis of " + std::to_string(f.ik_queries) + " IK queries";
  if (f.goal_candidates == 0 && f.ik_queries < options.max_queries / 4) {
    // The time ran out before a quarter of the queries: too few to rule the target out (a
    // sanitizer build or a loaded machine still makes most of them).
    f.reason = FailureReason::Undecided;
    f.closest_tip_distance = best_error;
    if (!std::isfinite(best_error)) {
      f.closest_tip.setConstant(kNaN);
      f.closest_tip_direction_error = kNaN;
    }
    f.explanation = "undecided: the diagnosis had time for " + std::to_string(f.ik_queries) +
                    " of its " + std::to_string(options.max_queries) +
                    " IK queries (walls ignored), too few to tell whether the target is out of "
                    "reach; none put the tip within " +
                    tolerance + " of the target" +
                    (std::isfinite(best_error)
                         ? ", the closest lies " + formatLength(scene, best_error) + " from it"
                         : std::string()) +
                    ". The robot's model is slow for this budget: a longer time (or a coarser "
                    "model resolution) decides it";
    return f;
  }
  if (f.goal_candidates == 0) {
    f.reason = FailureReason::OutOfReach;
    f.closest_tip_distance = best_error;
    if (!std::isfinite(best_error)) {
      f.closest_tip.setConstant(kNaN);
      f.closest_tip_direction_error = kNaN;
    }
    std::string closest = "is unknown";
    if (std::isfinite(best_error)) {
      closest = "lies " + formatLength(scene, best_error) + " from the target, at " +
                formatPoint(scene, f.closest_tip);
      if (target.direction)
        closest += ", its tangent " +
                   formatNumber(f.closest_tip_direction_error / kRadiansPerDegree) +
                   " deg off the direction (tolerance " +
                   formatNumber(target.angular_tolerance / kRadiansPerDegree) + " deg)";
    }
    f.explanation =
        "out of reach: no configuration puts the tip within " + tolerance + " of the target" +
        (target.direction ? std::string(" in the requested direction") : "") +
        ", even with the walls ignored (" + queries + "); the closest tip found " + closest;
    return f;
  }
  f.closest_tip.setConstant(kNaN);
  const std::string of = " of the " + count(f.goal_candidates, "configuration") +
                         " that reach the target with the walls ignored (" + queries + ")";
  if (f.valid_goals > 0) {
    f.reason = FailureReason::NoPathInTime;
    f.explanation = "the goal search found no valid goal configuration in its time, but " +
                    std::to_string(f.valid_goals) + of + (f.valid_goals == 1 ? " is" : " are") +
                    " valid: a longer time budget may solve the query";
    return f;
  }
  f.reason = FailureReason::GoalsTouchWall;
  std::ostringstream s;
  if (f.wall_goals == 0) {
    s << "every one" << of
      << " fails the stability check (it snaps when turned from rest, its stability margin is "
         "below "
      << formatNumber(validity.min_margin)
      << ", or it reaches the target only on another equilibrium branch)";
  } else {
    s << "every one" << of << " is invalid: " << f.wall_goals
      << (f.wall_goals == 1 ? " touches" : " touch")
      << (onlyLumenWalls(scene) ? " the wall" : " the wall or an obstacle");
    if (f.unstable_goals > 0)
      s << ", " << f.unstable_goals << (f.unstable_goals == 1 ? " fails" : " fail")
        << " the stability check";
    if (have_contact) {
      copyContact(scene, least, f);
      s << "; the least contact: " << contactPhrase(scene, least, validity.clearance);
    }
  }
  f.explanation = s.str();
  return f;
}

std::vector<DeploymentBlock> diagnoseDeployments(
    MotionChecker& checker, const kinematics::Configuration& start,
    const std::optional<kinematics::TubeVector>& start_psi,
    const std::vector<kinematics::Configuration>& goals) {
  const kinematics::RobotModel& model = checker.scene().robot();
  std::vector<DeploymentBlock> out;
  for (const kinematics::Configuration& goal : goals) {
    const std::vector<kinematics::Configuration> path = deploymentPath(model, start, goal);
    const PathCheck c = checker.checkPath(path, start_psi, false);
    DeploymentBlock b;
    b.status = c.status;
    if (!c.valid()) {
      b.segment = c.failed_segment;
      if (b.segment >= 0 && b.segment + 1 < static_cast<int>(path.size())) {
        const kinematics::Configuration& a = path[static_cast<std::size_t>(b.segment)];
        const kinematics::Configuration& e = path[static_cast<std::size_t>(b.segment) + 1];
        for (int k = 0; k < model.tubeCount() && b.tube < 0; ++k)
          if (a.translation[k] != e.translation[k]) b.tube = k;
      }
    }
    out.push_back(b);
  }
  return out;
}

std::string describeDeployments(const kinematics::RobotModel& robot,
                                const std::vector<DeploymentBlock>& blocks) {
  if (blocks.empty()) return "";
  auto what = [](MotionStatus s) -> std::string {
    switch (s) {
      case MotionStatus::Valid:
        return "passes";
      case MotionStatus::StartInvalid:
        return "an invalid start";
      case MotionStatus::OutsideJointLimits:
        return "a joint limit";
      case MotionStatus::NotConverged:
        return "a lost equilibrium (no convergence)";
      case MotionStatus::Snap:
      case MotionStatus::BranchJump:
        return "a snap or branch change";
      case MotionStatus::LowMargin:
        return "a stability margin below the minimum";
      case MotionStatus::InCollision:
        return "a wall contact";
      case MotionStatus::TooClose:
        return "a wall within the clearance";
    }
    return "?";
  };
  // Group by (what, tube), most frequent first, ties in order of first appearance.
  std::vector<std::pair<std::string, int>> groups;
  for (const DeploymentBlock& b : blocks) {
    std::string key = what(b.status);
    if (b.status != MotionStatus::Valid && b.status != MotionStatus::StartInvalid)
      key +=
          b.tube < 0 ? " while the tubes turn" : " while " + tubeName(robot, b.tube) + " extends";
    auto it =
        std::find_if(groups.begin(), groups.end(), [&](const auto& g) { return g.first == key; });
    if (it == groups.end())
      groups.emplace_back(key, 1);
    else
      ++it->second;
  }
  std::stable_sort(groups.begin(), groups.end(),
                   [](const auto& a, const auto& b) { return a.second > b.second; });
  std::string s =
      "their insertion-ordered deployments (turn while retracted, then extend the "
      "tubes outermost first): ";
  for (std::size_t i = 0; i < groups.size(); ++i)
    s += (i ? "; " : "") + std::to_string(groups[i].second) + ": " + groups[i].first;
  return s;
}

}  // namespace cannula::planning

// Why a planning query fails (planning/diagnosis.hpp, PlanResult::failure): every reason on a
// scene built to produce it, its evidence against closed forms (distances to a straight tube's
// wall, the robot's length), and the measures themselves.
#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <string>

#include "cannula/environment/airway_generator.hpp"
#include "cannula/environment/primitives.hpp"
#include "cannula/kinematics/forward_kinematics.hpp"
#include "cannula/planning/diagnosis.hpp"
#include "cannula/planning/planner.hpp"
#include "cannula/planning/validity.hpp"
#include "planning_helpers.hpp"
#include "test_helpers.hpp"

namespace cannula::test {
namespace {

using planning::FailureReason;
using planning::PlanRequest;
using planning::PlanResult;
using planning::PlanStatus;

constexpr double kPi = 3.14159265358979323846;
// The straight lumen: a closed cylinder of radius 5 mm around the z axis, z from 0 to 300 mm,
// kSegments vertices around (one at azimuth 0, on +x).
constexpr double kRadius = 5e-3, kLength = 0.3;
constexpr int kSegments = 64;

const std::string kRobots = std::string(CANNULA_SOURCE_DIR) + "/environments/robots/";

class Diagnosis : public SceneFolder {
 protected:
  /// A robot of two straight tubes (outer 1.8 mm OD, 60 mm; inner 1.0 mm OD, 100 mm): its
  /// backbone is a straight segment along the base's z axis, its capsules of radius 0.9 mm
  /// (outer) and 0.5 mm (inner).
  std::string straightRobot() {
    const std::filesystem::path p = dir_ / "straight.yaml";
    std::ofstream out(p);
    out << "name: straight\nlength_unit: mm\ntorsion: transmission\ntubes:\n"
        << "  - {name: outer, outer_diameter: 1.8, inner_diameter: 1.5, youngs_modulus: 58.0e9,"
        << " poisson_ratio: 0.35, transmission_length: 650, rotation_limits_deg: [-180, 180],"
        << " sections: [{length: 60.0, curvature: 0.0}]}\n"
        << "  - {name: inner, outer_diameter: 1.0, inner_diameter: 0.8, youngs_modulus: 58.0e9,"
        << " poisson_ratio: 0.35, transmission_length: 700, rotation_limits_deg: [-180, 180],"
        << " sections: [{length: 100.0, curvature: 0.0}]}\n";
    return p.string();
  }

  /// A scene (mm) in the straight lumen (of radius `radius`, m) with `robot` (a file path), the
  /// base at `base` (mm) along +z and the extra `environment:` entries.
  environment::Scene tubeScene(const std::string& robot, const Eigen::Vector3d& base,
                               const std::vector<std::string>& extra = {},
                               double radius = kRadius) {
    const std::filesystem::path stl = dir_ / ("tube" + std::to_string(radius * 1e3) + ".stl");
    if (!std::filesystem::exists(stl))
      environment::writeBinaryStl(environment::cylinderMesh(radius, kLength, kSegments, 30, true),
                                  stl.string());
    const std::filesystem::path path = dir_ / "scene.yaml";
    std::ofstream out(path);
    out << "length_unit: mm\nrobot: " << robot << "\nbase_pose: {position: [" << base.x() << ", "
        << base.y() << ", " << base.z() << "], rotation_rpy_deg: [0, 0, 0]}\n"
        << "environment:\n  - {type: mesh, file: " << stl.string()
        << ", length_unit: mm, role: lumen}\n";
    for (const std::string& e : extra) out << "  - " << e << '\n';
    out.close();
    return environment::Scene::load(path.string());
  }

  PlanRequest request(const environment::Scene& s, const Eigen::Vector3d& target_mm) const {
    PlanRequest r;
    r.start = planning::retractedConfiguration(s.robot());
    r.target.position = 1e-3 * target_mm;
    r.time = 0.5;
    return r;
  }
};

TEST_F(Diagnosis, ATargetOutsideTheLumenEndsTheQueryBeforeGoalSampling) {
  const environment::Scene s = tubeScene(kRobots + "bronchial.yaml", {0, 0, 10});
  // 3 mm outside the wall, on the azimuth of a vertex: the closed-form distance is exact.
  PlanRequest r = request(s, {kRadius * 1e3 + 3.0, 0.0, 60.0});
  const PlanResult p = planning::plan(s, r);
  EXPECT_EQ(p.status, PlanStatus::Unreachable) << p.message;
  EXPECT_EQ(p.failure.reason, FailureReason::TargetOutsideLumen) << p.failure.explanation;
  EXPECT_STREQ(planning::toString(p.failure.reason), "target_outside_lumen");
  EXPECT_NEAR(p.failure.target_wall_distance, 3e-3, 1e-9);
  EXPECT_FALSE(p.failure.target_inside);
  EXPECT_NE(p.failure.explanation.find("3 mm outside the lumen"), std::string::npos)
      << p.failure.explanation;
  // Nothing was sampled: no IK query, no goal state.
  EXPECT_EQ(p.goal_states, 0);
  EXPECT_EQ(p.failure.ik_queries, 0);

  // Inside, but 0.2 mm from the wall between two vertices: the wall there is the polygon's edge,
  // R cos(pi / N) from the axis. With a 0.1 mm tolerance no tip can be 0.4 mm (the inner tube's
  // radius) + 0.2 mm (the clearance) deep.
  const double half = kPi / kSegments;
  const double rho = kRadius * std::cos(half) - 0.2e-3;
  r.target.position = Eigen::Vector3d(rho * std::cos(half), rho * std::sin(half), 0.06);
  r.target.tolerance = 0.1e-3;
  const PlanResult q = planning::plan(s, r);
  EXPECT_EQ(q.status, PlanStatus::Unreachable) << q.message;
  EXPECT_EQ(q.failure.reason, FailureReason::TargetNearWall) << q.failure.explanation;
  EXPECT_STREQ(planning::toString(q.failure.reason), "target_near_wall");
  EXPECT_TRUE(q.failure.target_inside);
  EXPECT_NE(q.failure.explanation.find("only 0.2 mm inside the lumen wall"), std::string::npos)
      << q.failure.explanation;
  EXPECT_EQ(q.failure.ik_queries, 0);
  EXPECT_NEAR(q.failure.target_wall_distance, 0.2e-3, 1e-9);

  // The check itself, both sides of its bound depth + tolerance <= r_min + clearance.
  planning::TipTarget t = r.target;
  const planning::ValidityOptions v;
  planning::TargetLumenCheck c = planning::checkTargetInLumen(s, t, v);
  EXPECT_TRUE(c.checked);
  EXPECT_NEAR(c.required_depth, 0.4e-3 + v.clearance, 1e-12);
  EXPECT_FALSE(c.reachable);
  t.tolerance = 0.41e-3;  // 0.2 + 0.41 > 0.6: a tip 0.61 mm deep is within the tolerance
  c = planning::checkTargetInLumen(s, t, v);
  EXPECT_TRUE(c.reachable);
  // On the axis: its depth is the polygon's inner radius.
  t.position = Eigen::Vector3d(0, 0, 0.06);
  c = planning::checkTargetInLumen(s, t, v);
  EXPECT_TRUE(c.inside);
  EXPECT_NEAR(c.wall_distance, kRadius * std::cos(half), 1e-9);
  EXPECT_TRUE(c.reachable);
}

TEST_F(Diagnosis, ATargetInsideOrBesideAnObstacleEndsTheQueryBeforeGoalSampling) {
  // A 4 x 4 x 4 mm box centred on the axis at z = 60 mm, in the lumen. The bronchial robot's
  // thinnest tube is 0.8 mm across: a valid tip needs 0.4 + 0.2 mm from any wall.
  const environment::Scene s =
      tubeScene(kRobots + "bronchial.yaml", {0, 0, 10},
                {"{type: box, size: [4, 4, 4], pose: {position: [0, 0, 60]}, role: obstacle}"});
  // Inside, 0.5 mm from its +x face: 0.5 mm deep with the 1 mm tolerance leaves 0.5 mm, short of
  // the 0.6 mm a valid tip needs.
  PlanRequest r = request(s, {1.5, 0.0, 60.0});
  const PlanResult p = planning::plan(s, r);
  EXPECT_EQ(p.status, PlanStatus::Unreachable) << p.message;
  EXPECT_EQ(p.failure.reason, FailureReason::TargetInObstacle) << p.failure.explanation;
  EXPECT_STREQ(planning::toString(p.failure.reason), "target_in_obstacle");
  EXPECT_EQ(p.failure.target_obstacle, "environment[1]");
  EXPECT_TRUE(p.failure.target_inside);
  EXPECT_NEAR(p.failure.target_wall_distance, 0.5e-3, 1e-9);
  EXPECT_NE(
      p.failure.explanation.find("inside the obstacle 'environment[1]', 0.5 mm from its surface"),
      std::string::npos)
      << p.failure.explanation;
  EXPECT_EQ(p.failure.ik_queries, 0);
  EXPECT_EQ(p.goal_states, 0);
  // Outside it, 0.1 mm from its +x face, with a 0.1 mm tolerance: too near.
  r.target.position = Eigen::Vector3d(2.1e-3, 0.0, 0.06);
  r.target.tolerance = 0.1e-3;
  const PlanResult q = planning::plan(s, r);
  EXPECT_EQ(q.failure.reason, FailureReason::TargetInObstacle) << q.failure.explanation;
  EXPECT_FALSE(q.failure.target_inside);
  EXPECT_NEAR(q.failure.target_wall_distance, 0.1e-3, 1e-9);
  // The bound both sides, outside the box: distance + tolerance <= 0.6 mm refuses.
  const planning::ValidityOptions v;
  planning::TipTarget t = r.target;
  t.position = Eigen::Vector3d(2.3e-3, 0.0, 0.06);  // 0.3 mm from the face
  t.tolerance = 0.29e-3;
  planning::TargetLumenCheck c = planning::checkTargetInLumen(s, t, v);
  EXPECT_FALSE(c.reachable);
  EXPECT_EQ(c.obstacle, 1);
  EXPECT_NEAR(c.obstacle_distance, 0.3e-3, 1e-9);
  t.tolerance = 0.31e-3;
  c = planning::checkTargetInLumen(s, t, v);
  EXPECT_TRUE(c.reachable);
  EXPECT_EQ(c.obstacle, -1);
  // Inside, the depth counts against the tolerance: 1.9 mm deep (0.1 mm from the face) with a
  // 0.71 mm tolerance leaves 0.61 mm: a tip might be valid there.
  t.position = Eigen::Vector3d(1.9e-3, 0.0, 0.06);
  t.tolerance = 0.71e-3;
  c = planning::checkTargetInLumen(s, t, v);
  EXPECT_TRUE(c.reachable);
  t.tolerance = 0.69e-3;
  c = planning::checkTargetInLumen(s, t, v);
  EXPECT_FALSE(c.reachable);
  EXPECT_TRUE(c.inside_obstacle);
  EXPECT_NEAR(c.obstacle_distance, 0.1e-3, 1e-9);
}

TEST_F(Diagnosis, ATargetDeepInAnOctreeObstacleEndsTheQueryBeforeGoalSampling) {
  // A block of 6 x 6 x 6 voxels of 1 mm spanning [-3, 3] x [-3, 3] x [57, 63] mm, in the lumen:
  // a valid tip needs to lie in free space, 0.4 + 0.2 mm from every occupied voxel.
  {
    std::ofstream xyz(dir_ / "block.xyz");
    for (int i = 0; i < 6; ++i)
      for (int j = 0; j < 6; ++j)
        for (int k = 0; k < 6; ++k) xyz << i - 2.5 << ' ' << j - 2.5 << ' ' << 57.5 + k << '\n';
  }
  const environment::Scene s = tubeScene(kRobots + "bronchial.yaml", {0, 0, 10},
                                         {"{type: octree, file: " + (dir_ / "block.xyz").string() +
                                          ", resolution: 1, role: obstacle}"});
  ASSERT_EQ(s.octrees().size(), 1u);
  // 3 mm deep with the 1 mm tolerance: no free voxel within it, so no valid tip.
  PlanRequest r = request(s, {0.0, 0.0, 60.0});
  const PlanResult p = planning::plan(s, r);
  EXPECT_EQ(p.status, PlanStatus::Unreachable) << p.message;
  EXPECT_EQ(p.failure.reason, FailureReason::TargetInObstacle) << p.failure.explanation;
  EXPECT_EQ(p.failure.target_obstacle, s.octrees()[0].name());
  EXPECT_TRUE(p.failure.target_inside);
  EXPECT_NE(p.failure.explanation.find("inside an occupied voxel of the octree"), std::string::npos)
      << p.failure.explanation;
  EXPECT_EQ(p.failure.ik_queries, 0);
  const planning::ValidityOptions v;
  planning::TipTarget t = r.target;
  // Inside, 0.2 mm from the +x face: free space lies within the tolerance, nothing decided.
  t.position = Eigen::Vector3d(2.8e-3, 0.0, 0.06);
  planning::TargetLumenCheck c = planning::checkTargetInLumen(s, t, v);
  EXPECT_TRUE(c.reachable);
  EXPECT_EQ(c.octree, -1);
  // ... but with a 0.15 mm tolerance no free voxel is that near.
  t.tolerance = 0.15e-3;
  c = planning::checkTargetInLumen(s, t, v);
  EXPECT_FALSE(c.reachable);
  EXPECT_EQ(c.octree, 0);
  EXPECT_TRUE(c.inside_obstacle);
  // Outside, 0.3 mm from the +x face: the exact distance against the tolerance, both sides of
  // the 0.6 mm a valid tip needs.
  t.position = Eigen::Vector3d(3.3e-3, 0.0, 0.06);
  t.tolerance = 0.29e-3;
  c = planning::checkTargetInLumen(s, t, v);
  EXPECT_FALSE(c.reachable);
  EXPECT_EQ(c.octree, 0);
  EXPECT_FALSE(c.inside_obstacle);
  EXPECT_NEAR(c.obstacle_distance, 0.3e-3, 1e-9);
  t.tolerance = 0.31e-3;
  c = planning::checkTargetInLumen(s, t, v);
  EXPECT_TRUE(c.reachable);
  EXPECT_EQ(c.octree, -1);

  // A start whose straight backbone runs through the block (47-53 mm from the base): the
  // contact lies on the octree, and the explanation names it rather than the lumen's wall.
  const environment::Scene straight =
      tubeScene(straightRobot(), {0, 0, 10},
                {"{type: octree, file: " + (dir_ / "block.xyz").string() +
                 ", resolution: 1, role: obstacle}"});
  kinematics::TubeVector ends(2);
  ends << 0.04, 0.06;
  const kinematics::Configuration through = straight.robot().configurationFromExtensions(ends);
  const planning::WallContact w =
      planning::wallContact(straight, through, kinematics::TubeVector::Zero(2), v);
  ASSERT_TRUE(w.touches);
  EXPECT_TRUE(w.axis_crosses_wall);
  EXPECT_EQ(w.octree, 0);
  EXPECT_EQ(w.wall, -1);
  PlanRequest start = request(straight, {0.0, 0.0, 30.0});
  start.start = through;
  const PlanResult q = planning::plan(straight, start);
  EXPECT_EQ(q.status, PlanStatus::StartInvalid) << q.message;
  EXPECT_EQ(q.failure.penetration_obstacle, straight.octrees()[0].name());
  EXPECT_NE(q.failure.explanation.find("crosses the octree '" + straight.octrees()[0].name() +
                                       "' on tube 2 (inner)"),
            std::string::npos)
      << q.failure.explanation;
}

TEST_F(Diagnosis, ATargetBeyondTheRobotsLengthIsOutOfReach) {
  // The bronchial robot reaches at most 100 mm (its inner tube) from the base; the target lies
  // on the axis 140 mm from it, inside the lumen.
  const environment::Scene s = tubeScene(kRobots + "bronchial.yaml", {0, 0, 10});
  const double reach = s.robot().tube(s.robot().tubeCount() - 1).length;
  ASSERT_NEAR(reach, 0.1, 1e-12);
  const PlanRequest r = request(s, {0, 0, 150});
  const PlanResult p = planning::plan(s, r);
  EXPECT_EQ(p.status, PlanStatus::Unreachable) << p.message;
  ASSERT_EQ(p.failure.reason, FailureReason::OutOfReach) << p.failure.explanation;
  EXPECT_EQ(p.failure.goal_candidates, 0);
  EXPECT_GT(p.failure.ik_queries, 0);
  // The tip is never further than the robot's length from the base: the closest tip is at
  // least 140 - 100 mm from the target, and is the reported tip.
  const Eigen::Vector3d base = s.worldFromBase().translation();
  const double bound = (r.target.position - base).norm() - reach;
  ASSERT_TRUE(p.failure.closest_tip.allFinite());
  EXPECT_GE(p.failure.closest_tip_distance, bound - 1e-9);
  EXPECT_NEAR((p.failure.closest_tip - r.target.position).norm(), p.failure.closest_tip_distance,
              1e-9);
  EXPECT_LE((p.failure.closest_tip - base).norm(), reach + 1e-9);
  EXPECT_NE(p.failure.explanation.find("out of reach"), std::string::npos) << p.failure.explanation;

  // The diagnosis alone: bounded by its count, and the same for the same seed.
  planning::DiagnosisOptions o;
  o.max_queries = 20;
  o.max_time = 60.0;
  o.seed = 5;
  const planning::FailureDiagnosis a = planning::diagnoseUnreachable(s, r.target, r.validity, o);
  const planning::FailureDiagnosis b = planning::diagnoseUnreachable(s, r.target, r.validity, o);
  EXPECT_EQ(a.reason, FailureReason::OutOfReach);
  EXPECT_EQ(a.ik_queries, 20);
  EXPECT_EQ(b.ik_queries, 20);
  EXPECT_EQ(a.closest_tip_distance, b.closest_tip_distance);
  EXPECT_EQ(a.explanation, b.explanation);

  // Cut short by its time (a slow model's case, forced here by a time no query fits in): the
  // same target is not called out of reach on one query.
  planning::DiagnosisOptions hurried = o;
  hurried.max_time = 1e-9;
  const planning::FailureDiagnosis c =
      planning::diagnoseUnreachable(s, r.target, r.validity, hurried);
  EXPECT_EQ(c.reason, FailureReason::Undecided) << c.explanation;
  EXPECT_EQ(c.ik_queries, 1);
  EXPECT_EQ(c.goal_candidates, 0);
  EXPECT_GE(c.closest_tip_distance, bound - 1e-9);
  EXPECT_EQ(std::string(planning::toString(c.reason)), "undecided");
  EXPECT_NE(c.explanation.find("had time for 1 of its 20 IK queries"), std::string::npos)
      << c.explanation;
}

// A target on the base's axis within reach, but with the tip pointing back at the base: no
// configuration turns the tip that far. The closest tip is reported with its direction error,
// beyond the target's angular tolerance, and the explanation gives that angle in degrees.
TEST_F(Diagnosis, ATargetDirectionOutOfReachReportsTheClosestTipsAngle) {
  const environment::Scene s = tubeScene(kRobots + "bronchial.yaml", {0, 0, 10});
  PlanRequest r = request(s, {0, 0, 60});
  planning::DiagnosisOptions o;
  o.max_queries = 24;
  o.max_time = 60.0;
  o.seed = 3;
  const planning::FailureDiagnosis plain =
      planning::diagnoseUnreachable(s, r.target, r.validity, o);
  ASSERT_NE(plain.reason, FailureReason::OutOfReach) << "the position alone is within reach";
  EXPECT_TRUE(std::isnan(plain.closest_tip_direction_error));
  r.target.direction = Eigen::Vector3d(0, 0, -1);
  r.target.angular_tolerance = 10.0 * kPi / 180.0;
  const planning::FailureDiagnosis f = planning::diagnoseUnreachable(s, r.target, r.validity, o);
  ASSERT_EQ(f.reason, FailureReason::OutOfReach) << f.explanation;
  ASSERT_TRUE(std::isfinite(f.closest_tip_direction_error)) << f.explanation;
  EXPECT_LE(f.closest_tip_direction_error, kPi);
  // Not a candidate: off in position or in direction.
  EXPECT_TRUE(f.closest_tip_distance > r.target.tolerance ||
              f.closest_tip_direction_error > r.target.angular_tolerance)
      << f.explanation;
  const std::string off = " deg off the direction (tolerance 10 deg)";
  const std::size_t at = f.explanation.find(off);
  ASSERT_NE(at, std::string::npos) << f.explanation;
  const std::size_t from = f.explanation.rfind("its tangent ", at);
  ASSERT_NE(from, std::string::npos) << f.explanation;
  const double printed = std::stod(f.explanation.substr(from + 12, at - from - 12));
  EXPECT_NEAR(printed, f.closest_tip_direction_error * 180.0 / kPi,
              5e-3 * std::max(1.0, printed))  // printed to 3 significant digits
      << f.explanation;
}

TEST_F(Diagnosis, ATargetBehindAPlateHasGoalsThatTouchTheWall) {
  // In a lumen of 15 mm radius, the target is the tip of a valid state of the bronchial robot;
  // a solid plate across the lumen 20 mm past the base hides it: every configuration reaching
  // it crosses the plate.
  const double radius = 15e-3;
  const environment::Scene open = tubeScene(kRobots + "bronchial.yaml", {0, 0, 10}, {}, radius);
  kinematics::TubeVector ends(3);
  ends << 0.03, 0.045, 0.055;
  const kinematics::Configuration goal = open.robot().configurationFromExtensions(ends);
  planning::MotionChecker checker(open);
  const planning::StateCheck g = checker.checkState(goal);
  ASSERT_TRUE(g.valid()) << g.message;
  const Eigen::Vector3d target = g.state.tip.translation();
  ASSERT_GT(target.z(), 0.035);
  const environment::Scene s = tubeScene(
      kRobots + "bronchial.yaml", {0, 0, 10},
      {"{type: box, size: [40, 40, 2], pose: {position: [0, 0, 30]}, role: obstacle}"}, radius);
  PlanRequest r = request(s, 1e3 * target);
  const PlanResult p = planning::plan(s, r);
  EXPECT_EQ(p.status, PlanStatus::Unreachable) << p.message;
  ASSERT_EQ(p.failure.reason, FailureReason::GoalsTouchWall) << p.failure.explanation;
  EXPECT_GT(p.failure.goal_candidates, 0);
  EXPECT_EQ(p.failure.valid_goals, 0);
  EXPECT_GT(p.failure.wall_goals, 0);
  EXPECT_EQ(p.failure.wall_goals + p.failure.unstable_goals, p.failure.goal_candidates);
  EXPECT_GT(p.failure.min_penetration, 0.0);
  // The backbone crosses the plate 19-21 mm from the base (further along if it bends): at an
  // arc length of at least 19 mm less a capsule's half length (1 mm), at a point of the plate,
  // on a tube that is there.
  EXPECT_GE(p.failure.penetration_arc_length, 0.018);
  EXPECT_LE(p.failure.penetration_arc_length, 0.03);
  EXPECT_GE(p.failure.penetration_tube, 0);
  EXPECT_LT(p.failure.penetration_tube, s.robot().tubeCount());
  EXPECT_GE(p.failure.penetration_point.z(), 0.029 - 1e-9);
  EXPECT_LE(p.failure.penetration_point.z(), 0.031 + 1e-9);
  EXPECT_LT(p.failure.penetration_point.head<2>().norm(), radius);
  // What is touched is named: the plate, an obstacle, not the lumen's wall.
  ASSERT_EQ(s.walls().size(), 2u);
  ASSERT_EQ(s.roles()[1], environment::Role::Obstacle);
  EXPECT_EQ(p.failure.penetration_obstacle, s.walls()[1].name());
  EXPECT_NE(p.failure.explanation.find("touch the wall or an obstacle"), std::string::npos)
      << p.failure.explanation;
  EXPECT_NE(p.failure.explanation.find("the obstacle '" + s.walls()[1].name() + "'"),
            std::string::npos)
      << p.failure.explanation;
  // Without the plate the same target is reachable: the plate is the reason.
  r.time = 5.0;
  r.optimize = false;
  const PlanResult q = planning::plan(open, r);
  EXPECT_EQ(q.status, PlanStatus::Solved) << q.message << " / " << q.failure.explanation;
  EXPECT_EQ(q.failure.reason, FailureReason::None);
  EXPECT_TRUE(q.failure.explanation.empty());
}

TEST_F(Diagnosis, WallContactMeasuresTheAxisAgainstTheWall) {
  // The straight robot 0.5 mm from the wall of the straight lumen (base at x = 4.5 mm): its
  // axis lies (R - x) cos(pi / N) from the polygon's nearest edges, so the outer tube (radius
  // 0.9 mm) penetrates the wall by 0.9 mm - that.
  const double x0 = 4.5e-3;
  const environment::Scene s = tubeScene(straightRobot(), {x0 * 1e3, 0, 10});
  ASSERT_TRUE(s.baseInsideLumen());
  kinematics::TubeVector ends(2);
  ends << 0.04, 0.04;
  const kinematics::Configuration q = s.robot().configurationFromExtensions(ends);
  const double d = (kRadius - x0) * std::cos(kPi / kSegments);
  const planning::ValidityOptions v;
  const planning::WallContact c = planning::wallContact(s, q, kinematics::TubeVector::Zero(2), v);
  ASSERT_TRUE(c.touches);
  EXPECT_FALSE(c.axis_crosses_wall);
  EXPECT_NEAR(c.penetration, 0.9e-3 - d, 1e-9);
  EXPECT_NEAR(c.shortfall, 0.9e-3 + v.clearance - d, 1e-9);
  EXPECT_EQ(c.tube, 0);
  EXPECT_GE(c.arc_length, -1e-12);
  EXPECT_LE(c.arc_length, 0.04 + 1e-12);
  EXPECT_NEAR(c.point.head<2>().norm(), kRadius, kRadius * (1 - std::cos(kPi / kSegments)));
  EXPECT_EQ(c.wall, 0);  // the lumen's wall, the scene's only one
  EXPECT_EQ(c.octree, -1);

  // The same state as a start: StartInvalid with that contact.
  PlanRequest r;
  r.start = q;
  r.target.position = Eigen::Vector3d(x0, 0, 0.03);
  const PlanResult p = planning::plan(s, r);
  EXPECT_EQ(p.status, PlanStatus::StartInvalid) << p.message;
  EXPECT_EQ(p.failure.reason, FailureReason::StartInvalid);
  EXPECT_NEAR(p.failure.min_penetration, 0.9e-3 - d, 1e-9);
  EXPECT_EQ(p.failure.penetration_tube, 0);
  EXPECT_EQ(p.failure.penetration_obstacle, s.walls()[0].name());
  EXPECT_NE(p.failure.explanation.find(p.message), std::string::npos) << p.failure.explanation;
  EXPECT_NE(p.failure.explanation.find("tube 1 (outer) penetrates the wall by"), std::string::npos)
      << p.failure.explanation;

  // 1.3 mm from the wall the outer tube is 0.4 mm off it (the inner tube, past 60 mm, does not
  // matter here): closer than the 0.5 mm clearance asked for, but not touching it.
  planning::ValidityOptions wide;
  wide.clearance = 0.5e-3;
  const environment::Scene s2 = tubeScene(straightRobot(), {3.7, 0, 10});
  const planning::WallContact near =
      planning::wallContact(s2, q, kinematics::TubeVector::Zero(2), wide);
  const double d2 = (kRadius - 3.7e-3) * std::cos(kPi / kSegments);
  ASSERT_TRUE(near.touches);
  EXPECT_EQ(near.penetration, 0.0);
  EXPECT_NEAR(near.shortfall, 0.9e-3 + wide.clearance - d2, 1e-9);
  EXPECT_FALSE(planning::wallContact(s2, q, kinematics::TubeVector::Zero(2), v).touches);
}

TEST_F(Diagnosis, AStartThroughABoxAtTheBaseIsInvalidWithItsContact) {
  // A 3 x 3 x 2 mm solid box on the axis 7-9 mm past the base; the start extends the robot
  // 20 mm through it.
  const environment::Scene s =
      tubeScene(straightRobot(), {0, 0, 10},
                {"{type: box, size: [3, 3, 2], pose: {position: [0, 0, 18]}, role: obstacle}"});
  kinematics::TubeVector ends(2);
  ends << 0.02, 0.02;
  PlanRequest r;
  r.start = s.robot().configurationFromExtensions(ends);
  r.target.position = Eigen::Vector3d(0, 0, 0.05);
  const PlanResult p = planning::plan(s, r);
  EXPECT_EQ(p.status, PlanStatus::StartInvalid) << p.message;
  ASSERT_EQ(p.failure.reason, FailureReason::StartInvalid);
  EXPECT_TRUE(p.failure.penetration_axis_crosses_wall);
  EXPECT_NEAR(p.failure.min_penetration, 0.9e-3, 1e-12);  // the capsule's radius: a lower bound
  EXPECT_EQ(p.failure.penetration_tube, 0);
  EXPECT_GE(p.failure.penetration_arc_length, 0.006);
  EXPECT_LE(p.failure.penetration_arc_length, 0.010);
  EXPECT_GE(p.failure.penetration_point.z(), 0.017 - 1e-9);
  EXPECT_LE(p.failure.penetration_point.z(), 0.019 + 1e-9);
  // The box is what the axis crosses, and the explanation says so rather than "the wall".
  ASSERT_EQ(s.walls().size(), 2u);
  ASSERT_EQ(s.roles()[1], environment::Role::Obstacle);
  EXPECT_EQ(p.failure.penetration_obstacle, s.walls()[1].name());
  EXPECT_NE(p.failure.explanation.find("crosses the obstacle '" + s.walls()[1].name() + "' on"),
            std::string::npos)
      << p.failure.explanation;
}

TEST_F(Diagnosis, TheTubeAtAnArcLengthIsTheOutermostPresent) {
  const environment::Scene s = scene("bronchial");
  const kinematics::RobotModel& m = s.robot();
  kinematics::TubeVector ends(3);
  ends << 0.02, 0.04, 0.06;
  kinematics::KinematicsData data(m);
  EXPECT_EQ(planning::tubeAtArcLength(m, data, 0.01), -1);  // no shape yet
  ASSERT_EQ(kinematics::forwardKinematics(m, data, m.configurationFromExtensions(ends)).status,
            kinematics::FkStatus::Ok);
  EXPECT_EQ(planning::tubeAtArcLength(m, data, 0.0), 0);
  EXPECT_EQ(planning::tubeAtArcLength(m, data, 0.01), 0);
  EXPECT_EQ(planning::tubeAtArcLength(m, data, 0.03), 1);
  EXPECT_EQ(planning::tubeAtArcLength(m, data, 0.05), 2);
  EXPECT_EQ(planning::tubeAtArcLength(m, data, 0.06), 2);
  EXPECT_EQ(planning::tubeAtArcLength(m, data, 0.0601), -1);
  EXPECT_EQ(planning::tubeAtArcLength(m, data, -0.001), -1);
}

// The insertion-ordered deployment of the seed prototype's two curved tubes at full overlap,
// relative rotation r: turned while retracted (nothing interacts there, psi = alpha), then
// extended together. Aligned (r = 0) the energy's only minimum stays at psi = alpha: the
// deployment passes. Wound past the opposition (r = 200 deg, turning from rest is still
// snap-free, so the goal is valid) the extension starts from relative psi = 200 deg, where the
// bending coupling -W cos(psi_rel) pulls it on towards 360 deg, while turning from rest at full
// overlap (the goal's canonical state) lags behind 180 deg: two different minima, so the
// extension arrives on another branch than the goal's, in the motion that extends tube 1.
TEST_F(Diagnosis, DeploymentsOfWoundGoalsChangeBranchWhileTheOuterTubeExtends) {
  const environment::Scene s = scene("seed_prototype");
  planning::MotionChecker checker(s);
  const kinematics::Configuration start = planning::retractedConfiguration(s.robot());
  const kinematics::Configuration aligned = fullOverlap();
  const kinematics::Configuration wound = turned(fullOverlap(), 200.0);
  const kinematics::Configuration unwound = turned(fullOverlap(), -200.0);
  for (const auto* g : {&aligned, &wound, &unwound}) ASSERT_TRUE(checker.checkState(*g).valid());

  const std::vector<planning::DeploymentBlock> b =
      planning::diagnoseDeployments(checker, start, std::nullopt, {aligned, wound, unwound});
  ASSERT_EQ(b.size(), 3u);
  EXPECT_EQ(b[0].status, planning::MotionStatus::Valid);
  EXPECT_EQ(b[0].segment, -1);
  EXPECT_EQ(b[0].tube, -1);
  for (int k : {1, 2}) {
    SCOPED_TRACE(k);
    EXPECT_TRUE(b[k].status == planning::MotionStatus::BranchJump ||
                b[k].status == planning::MotionStatus::Snap)
        << planning::toString(b[k].status);
    // Motions: 0 turns the tubes, 1 extends both (tube 1 carrying the wire flush).
    EXPECT_EQ(b[k].segment, 1);
    EXPECT_EQ(b[k].tube, 0);
  }
  const std::string d = planning::describeDeployments(s.robot(), b);
  EXPECT_NE(d.find("2: a snap or branch change while tube 1 (tube) extends; 1: passes"),
            std::string::npos)
      << d;
  EXPECT_EQ(planning::describeDeployments(s.robot(), {}), "");

  // The planner, out of time, says the same of its goal.
  PlanRequest r;
  r.start = start;
  r.joint_goal = wound;
  r.time = 1e-7;  // spent before the planner starts (checking the goal takes longer)
  const PlanResult p = planning::plan(s, r);
  ASSERT_EQ(p.failure.reason, FailureReason::NoPathInTime) << p.message;
  ASSERT_EQ(p.failure.deployments.size(), 1u);
  EXPECT_EQ(p.failure.deployments[0].status, b[1].status);
  EXPECT_EQ(p.failure.deployments[0].tube, 0);
  EXPECT_NE(p.failure.explanation.find("1: a snap or branch change while tube 1 (tube) extends"),
            std::string::npos)
      << p.failure.explanation;
}

TEST_F(Diagnosis, EveryOtherOutcomeHasItsReason) {
  const environment::Scene s = scene("seed_prototype");
  PlanRequest r;
  r.start = planning::retractedConfiguration(s.robot());
  r.joint_goal = fullOverlap();
  r.time = 1e-7;  // spent before the planner starts (checking the goal takes longer)
  PlanResult p = planning::plan(s, r);
  EXPECT_EQ(p.status, PlanStatus::NoPath) << p.message;
  EXPECT_EQ(p.failure.reason, FailureReason::NoPathInTime);
  EXPECT_EQ(p.failure.valid_goals, 1);  // the joint goal
  EXPECT_NE(p.failure.explanation.find("1 valid goal configuration was found"), std::string::npos)
      << p.failure.explanation;

  r.time = 0.0;
  p = planning::plan(s, r);
  EXPECT_EQ(p.status, PlanStatus::InvalidInput);
  EXPECT_EQ(p.failure.reason, FailureReason::InvalidInput);
  EXPECT_EQ(p.failure.explanation, p.message);

  r.time = 1.0;
  r.joint_goal = turned(fullOverlap(), 300.0);  // past the snap angle
  p = planning::plan(s, r);
  EXPECT_EQ(p.status, PlanStatus::GoalInvalid);
  EXPECT_EQ(p.failure.reason, FailureReason::GoalInvalid);
  EXPECT_EQ(p.failure.explanation, p.message);  // no wall in this scene

  r.joint_goal = fullOverlap();
  r.should_stop = [] { return true; };
  p = planning::plan(s, r);
  EXPECT_EQ(p.status, PlanStatus::Interrupted);
  EXPECT_EQ(p.failure.reason, FailureReason::Interrupted);

  r.should_stop = {};
  r.time = 20.0;
  r.optimize = false;
  p = planning::plan(s, r);
  ASSERT_EQ(p.status, PlanStatus::Solved) << p.message;
  EXPECT_EQ(p.failure.reason, FailureReason::None);
  EXPECT_STREQ(planning::toString(p.failure.reason), "none");
}

}  // namespace
}  // namespace cannula::test

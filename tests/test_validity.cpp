// Validity of states, snap-free motions and paths (planning/validity.hpp).
#include <gtest/gtest.h>

#include <cmath>
#include <random>

#include "cannula/error.hpp"
#include "cannula/kinematics/sampling.hpp"
#include "cannula/planning/planner.hpp"
#include "cannula/planning/validity.hpp"
#include "planning_helpers.hpp"
#include "test_helpers.hpp"

namespace cannula::test {
namespace {

using kinematics::Configuration;
using planning::MotionCheck;
using planning::MotionChecker;
using planning::MotionStatus;
using planning::StateStatus;
using planning::ValidityOptions;

Configuration lerp(const Configuration& a, const Configuration& b, double t) {
  Configuration q;
  q.translation = a.translation + t * (b.translation - a.translation);
  q.rotation = a.rotation + t * (b.rotation - a.rotation);
  return q;
}

using Validity = SceneFolder;

TEST_F(Validity, AnEmptySceneMakesNoCollisionQueries) {
  const environment::Scene s = scene("seed_prototype");
  MotionChecker checker(s);
  const planning::StateCheck c = checker.checkState(fullOverlap(), true);
  ASSERT_TRUE(c.valid()) << c.message;
  EXPECT_EQ(c.state.clearance, std::numeric_limits<double>::infinity());
  const MotionCheck m =
      checker.checkMotion(planning::retractedConfiguration(s.robot()), std::nullopt, fullOverlap());
  EXPECT_TRUE(m.valid()) << m.message;
  EXPECT_EQ(checker.collisionChecks(), 0u);
}

TEST_F(Validity, TurningPastTheSnapAngleIsASnapWhereTheClosedFormSaysIt) {
  const environment::Scene s = scene("seed_prototype");
  const kinematics::TwoTubeBifurcation b = kinematics::twoTubeBifurcation(s.robot(), fullOverlap());
  ASSERT_TRUE(b.snap_relative_rotation.has_value());
  const double snap_deg = *b.snap_relative_rotation / kDeg;  // 259.3 degrees
  const double end_deg = 300.0;
  ValidityOptions o;
  o.min_margin = 0.0;
  MotionChecker checker(s, o);
  const MotionCheck m =
      checker.checkMotion(fullOverlap(), std::nullopt, turned(fullOverlap(), end_deg));
  ASSERT_EQ(m.status, MotionStatus::Snap) << m.message;
  // The last valid point lies before the snap, within one continuation sample of it.
  const double last_deg = m.last_valid_t * end_deg;
  EXPECT_LE(last_deg, snap_deg + 1e-6);
  EXPECT_GE(last_deg, snap_deg - o.max_rotation_step / kDeg - 1e-6);
  // The same motion short of the snap is valid; the state past it snaps when turned from rest.
  EXPECT_TRUE(
      checker.checkMotion(fullOverlap(), std::nullopt, turned(fullOverlap(), 250.0)).valid());
  EXPECT_EQ(checker.checkState(turned(fullOverlap(), end_deg)).status, StateStatus::SnapsFromRest);
}

TEST_F(Validity, TheMarginThresholdStopsAMotionBeforeTheSnap) {
  const environment::Scene s = scene("seed_prototype");
  MotionChecker strict(s);  // min_margin 0.05
  const Configuration end = turned(fullOverlap(), 300.0);
  const MotionCheck m = strict.checkMotion(fullOverlap(), std::nullopt, end);
  // The margin falls to 0 at the fold: the motion stops at the first sample below the
  // threshold, or at the snap itself when no sample falls between the two.
  ASSERT_TRUE(m.status == MotionStatus::LowMargin || m.status == MotionStatus::Snap) << m.message;
  EXPECT_GE(m.last_valid.stability_margin, strict.options().min_margin);
  // Every recorded point keeps the margin.
  const MotionCheck recorded = strict.checkMotion(fullOverlap(), std::nullopt, end, true);
  ASSERT_FALSE(recorded.checked.empty());
  for (const planning::CheckedState& p : recorded.checked)
    EXPECT_GE(p.stability_margin, strict.options().min_margin);
  // Just short of the closed-form snap angle the state is stable but too soft.
  const double snap =
      *kinematics::twoTubeBifurcation(s.robot(), fullOverlap()).snap_relative_rotation / kDeg;
  const planning::StateCheck soft = strict.checkState(turned(fullOverlap(), snap - 0.01));
  EXPECT_EQ(soft.status, StateStatus::LowMargin) << soft.state.stability_margin;
  EXPECT_GT(soft.state.stability_margin, 0.0);
}

TEST_F(Validity, AMarginJustBelowTheMinimumIsNotPrintedAsTheMinimum) {
  // A minimum one ulp above a state's margin: the message gives both with the digits that tell
  // them apart (not "stability margin 0.5 below 0.5"), in order, the margin's text reading back
  // within the rounding of its last digit.
  const environment::Scene s = scene("seed_prototype");
  const double snap =
      *kinematics::twoTubeBifurcation(s.robot(), fullOverlap()).snap_relative_rotation / kDeg;
  const Configuration q = turned(fullOverlap(), snap - 1.0);
  const double margin = MotionChecker(s).checkState(q).state.stability_margin;
  ASSERT_GT(margin, 0.05);
  ASSERT_LT(margin, 1.0);
  ValidityOptions v;
  v.min_margin = std::nextafter(margin, 2.0);
  const planning::StateCheck c = MotionChecker(s, v).checkState(q);
  ASSERT_EQ(c.status, StateStatus::LowMargin);
  const std::string prefix = "stability margin ";
  ASSERT_EQ(c.message.rfind(prefix, 0), 0u) << c.message;
  const std::size_t below = c.message.find(" below ");
  ASSERT_NE(below, std::string::npos) << c.message;
  const std::string value = c.message.substr(prefix.size(), below - prefix.size());
  const std::string bound = c.message.substr(below + 7);
  EXPECT_NE(value, bound) << c.message;
  EXPECT_LT(std::stod(value), std::stod(bound)) << c.message;
  EXPECT_LE(std::abs(std::stod(value) - margin), 4 * (v.min_margin - margin)) << c.message;
}

TEST_F(Validity, AMotionIntoABoxStopsWithTheLastValidPointClear) {
  const environment::Scene s =
      scene("three_tube",
            {"{type: box, size: [40, 40, 4], pose: {position: [0, 0, 60]}, role: obstacle}"});
  MotionChecker checker(s);
  const Configuration start = planning::retractedConfiguration(s.robot());
  kinematics::TubeVector ends(3);
  ends << 0.08, 0.09, 0.10;
  const Configuration end = s.robot().configurationFromExtensions(ends);
  EXPECT_EQ(checker.checkState(end).status, StateStatus::TooClose);
  const MotionCheck m = checker.checkMotion(start, std::nullopt, end);
  // The first point that fails comes within the clearance before anything touches the box.
  ASSERT_EQ(m.status, MotionStatus::TooClose) << m.message;
  EXPECT_STREQ(toString(m.status), "too_close");
  ASSERT_GT(m.last_valid_t, 0.0);
  // The message gives the clearance found (below the required 0.2 mm, above 0: nothing touches
  // yet, and below the last valid point's) and where along the motion it fails.
  const std::string head = "the backbone comes ";
  ASSERT_EQ(m.message.rfind(head, 0), 0u) << m.message;
  const std::size_t unit = m.message.find(" mm from the scene, within the required clearance of ");
  ASSERT_NE(unit, std::string::npos) << m.message;
  const double found = std::stod(m.message.substr(head.size(), unit - head.size()));
  EXPECT_GE(found, 0.0) << m.message;
  EXPECT_LE(found, 1e3 * checker.options().clearance) << m.message;
  EXPECT_NE(m.message.find("clearance of 0.2 mm, past fraction "), std::string::npos) << m.message;
  const std::size_t past = m.message.find("past fraction ") + 14;
  EXPECT_NEAR(std::stod(m.message.substr(past)), m.last_valid_t, 1e-5 * m.last_valid_t)
      << m.message;
  EXPECT_NE(m.message.find(" of the motion"), std::string::npos) << m.message;
  // Without a clearance the same motion fails where the backbone touches the box.
  planning::ValidityOptions touching = checker.options();
  touching.clearance = 0.0;
  MotionChecker bare(s, touching);
  const MotionCheck hit = bare.checkMotion(start, std::nullopt, end);
  EXPECT_EQ(hit.status, MotionStatus::InCollision) << hit.message;
  EXPECT_GT(hit.last_valid_t, m.last_valid_t);
  const planning::StateCheck last = checker.checkState(m.last_valid.q, true);
  ASSERT_TRUE(last.valid()) << last.message;
  EXPECT_GT(last.state.clearance, checker.options().clearance);
  EXPECT_LT(found, 1e3 * last.state.clearance) << m.message;
  // The tip stopped short of the box's face at z = 58 mm.
  EXPECT_LT(m.last_valid.tip.translation().z(), 0.058);
  // A little further along, the backbone is too close or touches.
  const planning::StateCheck beyond = checker.checkState(lerp(start, end, m.last_valid_t + 0.02));
  EXPECT_FALSE(beyond.valid());
}

TEST_F(Validity, ConservativeAdvancementAgreesWithAQueryAtEveryPoint) {
  const environment::Scene s = environment::Scene::load(std::string(CANNULA_SOURCE_DIR) +
                                                        "/environments/airways/tortuous_tube.yaml");
  MotionChecker checker(s);
  std::mt19937_64 rng(3);
  const Configuration start = planning::retractedConfiguration(s.robot());
  int valid = 0, invalid = 0;
  for (int k = 0; k < 30; ++k) {
    Configuration end = kinematics::randomConfiguration(s.robot(), rng, kPi);
    // Short extensions, so that some motions stay inside the tube.
    const double f = (k % 3 == 0) ? 0.3 : 0.15;
    kinematics::TubeVector ends(3);
    for (int i = 0; i < 3; ++i) ends[i] = f * (end.translation[i] + s.robot().tube(i).length);
    for (int i = 1; i < 3; ++i) ends[i] = std::max(ends[i], ends[i - 1]);
    Configuration q = s.robot().configurationFromExtensions(ends);
    q.rotation = end.rotation;
    const MotionCheck fast = checker.checkMotion(start, std::nullopt, q, false);
    const MotionCheck full = checker.checkMotion(start, std::nullopt, q, true);
    EXPECT_EQ(fast.status, full.status)
        << "motion " << k << ": " << fast.message << " / " << full.message;
    // Every point is either covered by an earlier clearance or decided on its own (by the
    // distance query, or near the wall by the contact test and, where that refuses it, the
    // distance query): the first failing point and its account are the same.
    EXPECT_EQ(fast.last_valid_t, full.last_valid_t) << "motion " << k;
    EXPECT_EQ(fast.message, full.message) << "motion " << k;
    // Never more states checked than with a query at every point (a point the contact test
    // refuses and a clearance query measures counts once).
    EXPECT_LE(fast.collision_checks, full.collision_checks);
    (full.valid() ? valid : invalid) += 1;
  }
  // Both outcomes occur, so the comparison means something.
  EXPECT_GT(valid, 0);
  EXPECT_GT(invalid, 0);
}

TEST_F(Validity, RecordedPathPointsAreAtMostTheDisplacementResolutionApart) {
  const environment::Scene s = environment::Scene::load(std::string(CANNULA_SOURCE_DIR) +
                                                        "/environments/airways/tortuous_tube.yaml");
  MotionChecker checker(s);
  const Configuration start = planning::retractedConfiguration(s.robot());
  kinematics::TubeVector ends(3);
  ends << 0.008, 0.010, 0.012;
  Configuration mid = s.robot().configurationFromExtensions(ends);
  mid.rotation << 0.3, -0.5, 1.0;
  const planning::PathCheck p = checker.checkPath({start, mid, start});
  ASSERT_TRUE(p.valid()) << p.message;
  ASSERT_EQ(p.vertex_index.size(), 3u);
  EXPECT_EQ(p.vertex_index.front(), 0u);
  EXPECT_EQ(p.vertex_index.back(), p.checked.size() - 1);
  const planning::CheckedState& v1 = p.checked[p.vertex_index[1]];
  EXPECT_LT((v1.q.toVector() - mid.toVector()).cwiseAbs().maxCoeff(), 1e-15);
  // The tip is a backbone point: it never moves more than the resolution (plus the chord bound
  // of the compared points) between recorded points; every point has its clearance.
  const double bound = checker.options().max_displacement + 1e-4;
  for (std::size_t k = 1; k < p.checked.size(); ++k) {
    EXPECT_LE((p.checked[k].tip.translation() - p.checked[k - 1].tip.translation()).norm(), bound)
        << "point " << k;
    EXPECT_GT(p.checked[k].clearance, checker.options().clearance);
  }
  EXPECT_GT(p.min_clearance, checker.options().clearance);
  EXPECT_GE(p.min_margin, checker.options().min_margin);
}

TEST_F(Validity, RefusesBadOptionsAndInput) {
  const environment::Scene s = scene("seed_prototype");
  ValidityOptions o;
  o.clearance = -1e-3;
  EXPECT_THROW(MotionChecker(s, o), Error);
  o = {};
  o.max_displacement = 0.0;
  EXPECT_THROW(MotionChecker(s, o), Error);
  o = {};
  o.min_margin = 2.0;
  EXPECT_THROW(MotionChecker(s, o), Error);
  MotionChecker checker(s);
  Configuration bad = fullOverlap();
  bad.rotation[0] = std::nan("");
  EXPECT_THROW(checker.checkState(bad), Error);
  EXPECT_THROW(checker.checkPath({}), Error);
  Configuration outside = fullOverlap();
  outside.translation[0] = 0.01;
  EXPECT_EQ(checker.checkState(outside).status, StateStatus::OutsideJointLimits);
  EXPECT_EQ(checker.checkMotion(fullOverlap(), std::nullopt, outside).status,
            MotionStatus::OutsideJointLimits);
}

}  // namespace
}  // namespace cannula::test

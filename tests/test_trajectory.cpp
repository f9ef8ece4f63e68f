// Trajectories: time parametrisation properties, export/import, atomic writes, re-validation.
#include <gtest/gtest.h>
#include <sys/stat.h>
#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <functional>
#include <limits>
#include <nlohmann/json.hpp>
#include <optional>
#include <sstream>
#include <string>
#include <vector>

#include "cannula/error.hpp"
#include "cannula/io/atomic_file.hpp"
#include "cannula/io/file_digest.hpp"
#include "cannula/planning/planner.hpp"
#include "cannula/planning/trajectory.hpp"

namespace {

using cannula::Error;
using cannula::kinematics::Configuration;
using cannula::kinematics::JointVector;
using namespace cannula::planning;
namespace fs = std::filesystem;
using json = nlohmann::json;

const std::string kScene =
    std::string(CANNULA_SOURCE_DIR) + "/environments/airways/tortuous_tube.yaml";

std::string readAll(const fs::path& p) {
  std::ifstream in(p, std::ios::binary);
  std::ostringstream s;
  s << in.rdbuf();
  return s.str();
}

fs::path tempDir(const std::string& name) {
  const fs::path d = fs::temp_directory_path() /
                     ("cannula_traj_" + name + "_" + std::to_string(static_cast<long>(::getpid())));
  fs::remove_all(d);
  fs::create_directories(d);
  return d;
}

/// Files in `dir` whose name contains ".tmp-".
int tempFiles(const fs::path& dir) {
  int count = 0;
  for (const auto& e : fs::directory_iterator(dir))
    if (e.path().filename().string().find(".tmp-") != std::string::npos) ++count;
  return count;
}

// --- the segment profile ------------------------------------------------------------------------

TEST(TrajectoryValidation, RecordedValidityIsTheRecordsElseThePlannersDefaults) {
  Trajectory t;
  const ValidityOptions defaults;
  EXPECT_EQ(recordedValidity(t).clearance, defaults.clearance);
  EXPECT_EQ(recordedValidity(t).min_margin, defaults.min_margin);
  EXPECT_EQ(recordedValidity(t).max_capsule_length, defaults.max_capsule_length);
  t.record = PlanRecord{};
  t.record->validity.clearance = 1.5e-3;
  t.record->validity.min_margin = 0.3;
  t.record->validity.max_capsule_length = 0.5e-3;
  t.record->validity.max_rotation_step = 0.02;
  const ValidityOptions v = recordedValidity(t);
  EXPECT_EQ(v.clearance, 1.5e-3);
  EXPECT_EQ(v.min_margin, 0.3);
  EXPECT_EQ(v.max_capsule_length, 0.5e-3);
  EXPECT_EQ(v.max_rotation_step, 0.02);
}

TEST(TrajectoryProfile, SingleJointTrapezoidAndTriangleDurations) {
  JointLimits l;
  l.translation_speed = 0.01;
  l.translation_acceleration = 0.02;
  for (const double d : {0.001, 0.004, 0.005, 0.006, 0.05}) {
    JointVector delta = JointVector::Zero(4);
    delta[2] = -d;  // tube 1's translation
    const SegmentProfile p = SegmentProfile::forStep(delta, l);
    const double v = l.translation_speed, a = l.translation_acceleration;
    const double expected = d >= v * v / a ? d / v + v / a : 2.0 * std::sqrt(d / a);
    EXPECT_NEAR(p.duration, expected, 1e-12 * expected) << "d = " << d;
    EXPECT_LE(p.peak_rate * d, v * (1 + 1e-12));
    EXPECT_NEAR(p.acceleration * d, a, 1e-12 * a);
  }
  // A rotation alone is limited by the rotation limits.
  JointVector delta = JointVector::Zero(2);
  delta[1] = 3.0;
  const SegmentProfile p = SegmentProfile::forStep(delta, l);
  EXPECT_NEAR(p.duration, 3.0 / l.rotation_speed + l.rotation_speed / l.rotation_acceleration,
              1e-12);
  EXPECT_EQ(SegmentProfile::forStep(JointVector::Zero(2), l).duration, 0.0);
}

TEST(TrajectoryProfile, TimeAtInvertsParameterAtAndIsMonotone) {
  JointVector delta(4);
  delta << 0.02, 1.0, 0.03, -2.0;
  const SegmentProfile p = SegmentProfile::forStep(delta, JointLimits{});
  EXPECT_EQ(p.timeAt(0.0), 0.0);
  EXPECT_NEAR(p.timeAt(1.0), p.duration, 1e-12);
  double previous = -1.0;
  for (int i = 0; i <= 200; ++i) {
    const double s = i / 200.0;
    const double time = p.timeAt(s);
    EXPECT_GT(time, previous);
    previous = time;
    EXPECT_NEAR(p.parameterAt(time), s, 1e-12);
  }
  // The joints' speeds and accelerations, from the profile's derivatives, stay in the limits
  // and the tightest joint reaches one of them.
  const JointLimits l;
  double tightest = 0.0;
  for (int j = 0; j < 4; ++j) {
    const double v = j % 2 == 0 ? l.translation_speed : l.rotation_speed;
    const double a = j % 2 == 0 ? l.translation_acceleration : l.rotation_acceleration;
    EXPECT_LE(std::abs(delta[j]) * p.peak_rate, v * (1 + 1e-9));
    EXPECT_LE(std::abs(delta[j]) * p.acceleration, a * (1 + 1e-9));
    tightest = std::max(tightest, std::max(std::abs(delta[j]) * p.peak_rate / v,
                                           std::abs(delta[j]) * p.acceleration / a));
  }
  EXPECT_NEAR(tightest, 1.0, 1e-12);
}

TEST(TrajectoryProfile, RefusesInvalidLimits) {
  JointLimits l;
  l.rotation_speed = 0.0;
  EXPECT_THROW(requireValid(l), Error);
  l = JointLimits{};
  l.translation_acceleration = std::nan("");
  EXPECT_THROW(SegmentProfile::forStep(JointVector::Zero(2), l), Error);
}

// --- a real validated path (checked by the motion checker, no planner needed) ------------------

struct Fixture {
  cannula::environment::Scene scene = cannula::environment::Scene::load(kScene);
  std::vector<Configuration> vertices;
  PathCheck check;
  Trajectory trajectory;

  Fixture() {
    const auto& model = scene.robot();
    Configuration q0 = retractedConfiguration(model);
    Configuration q1 = q0;
    for (int i = 0; i < model.tubeCount(); ++i) q1.translation[i] += 0.010;
    Configuration q2 = q1;
    const int inner = model.tubeCount() - 1;
    q2.translation[inner] += 0.004;
    q2.rotation[inner] += 1.2;
    vertices = {q0, q1, q2};
    MotionChecker checker(scene);
    check = checker.checkPath(vertices, std::nullopt, true);
    checker.markCanonical(check);
    TrajectoryOptions options;
    options.world_from_base = scene.worldFromBase();
    options.backbone_spacing = 0.002;
    if (check.valid()) {
      trajectory = timeParametrize(model, check, vertices, JointLimits{}, options);
      trajectory.scene = kScene;
      trajectory.length_unit = scene.lengthUnit();
      trajectory.planner = "hand-made";
    }
  }
  static const Fixture& get() {
    static const Fixture f;
    return f;
  }
};

TEST(TrajectoryTiming, PathCheckIsValidAndWaypointsAreTheCheckedPoints) {
  const Fixture& f = Fixture::get();
  ASSERT_TRUE(f.check.valid()) << f.check.message;
  const Trajectory& t = f.trajectory;
  ASSERT_EQ(t.waypoints.size(), f.check.checked.size());
  EXPECT_EQ(t.joint_names, jointNames(f.scene.robot()));
  EXPECT_EQ(t.joint_names.front(), f.scene.robot().tube(0).spec.name + ".translation");
  for (std::size_t k = 0; k < t.waypoints.size(); ++k) {
    EXPECT_EQ(t.waypoints[k].q.toVector(), f.check.checked[k].q.toVector());
    EXPECT_EQ(t.waypoints[k].psi, f.check.checked[k].psi);
    EXPECT_FALSE(t.waypoints[k].backbone.empty());
    // The backbone ends at the tip (both world frame).
    EXPECT_LT((t.waypoints[k].backbone.back() - t.waypoints[k].tip.translation()).norm(), 1e-9);
  }
  for (std::size_t v = 0; v < f.vertices.size(); ++v) {
    EXPECT_TRUE(t.waypoints[f.check.vertex_index[v]].vertex);
  }
  EXPECT_EQ(t.duration, t.waypoints.back().time);
  EXPECT_EQ(t.min_margin, f.check.min_margin);
  EXPECT_EQ(t.min_clearance, f.check.min_clearance);
}

TEST(TrajectoryTiming, MarkCanonicalComparesEachPointInsideAMotionWithItsStateFromRest) {
  const Fixture& f = Fixture::get();
  ASSERT_TRUE(f.check.valid());
  MotionChecker checker(f.scene);
  // A point inside the second segment given another psi (0.5 rad off on the innermost tube):
  // no longer the state turning from rest gives; a vertex given one too stays as it is.
  PathCheck c = f.check;
  const std::size_t inside = f.check.vertex_index[1] + 2, vertex = f.check.vertex_index[1];
  ASSERT_LT(inside, f.check.vertex_index[2]);
  c.checked[inside].psi[c.checked[inside].psi.size() - 1] += 0.5;
  c.checked[vertex].psi[c.checked[vertex].psi.size() - 1] += 0.5;
  checker.markCanonical(c);
  for (std::size_t k = 0; k < c.checked.size(); ++k)
    EXPECT_EQ(c.checked[k].canonical, k != inside) << k;
}

TEST(TrajectoryTiming, PointsInsideAMotionOffTheirCanonicalStateAreNoWaypoints) {
  const Fixture& f = Fixture::get();
  ASSERT_TRUE(f.check.valid());
  // In this path every followed state is the one turning from rest gives (checkPath says so for
  // each point inside a motion).
  for (const auto& c : f.check.checked) EXPECT_TRUE(c.canonical);
  // Mark two points inside the second segment as reached on another minimum: they are dropped,
  // the vertices and every other point kept, in order.
  PathCheck marked = f.check;
  const std::size_t a = f.check.vertex_index[1] + 2, b = f.check.vertex_index[2] - 1;
  ASSERT_LT(a, b);
  marked.checked[a].canonical = false;
  marked.checked[b].canonical = false;
  TrajectoryOptions options;
  options.world_from_base = f.scene.worldFromBase();
  const Trajectory t = timeParametrize(f.scene.robot(), marked, f.vertices, JointLimits{}, options);
  ASSERT_EQ(t.waypoints.size(), f.check.checked.size() - 2);
  std::size_t w = 0;
  for (std::size_t k = 0; k < f.check.checked.size(); ++k) {
    if (k == a || k == b) continue;
    EXPECT_EQ(t.waypoints[w].q.toVector(), f.check.checked[k].q.toVector()) << k;
    ++w;
  }
  // The same motion at the same times: the kept points keep the times of the full trajectory.
  for (const Waypoint& p : t.waypoints) {
    const auto it =
        std::find_if(f.trajectory.waypoints.begin(), f.trajectory.waypoints.end(),
                     [&](const Waypoint& q) { return q.q.toVector() == p.q.toVector(); });
    ASSERT_NE(it, f.trajectory.waypoints.end());
    EXPECT_EQ(it->time, p.time);
  }
  // And it re-validates.
  const TrajectoryCheck c = validateTrajectory(f.scene, t, ValidityOptions{}, JointLimits{});
  EXPECT_TRUE(c.valid()) << toString(c.status) << ": " << c.message;
  // A vertex is kept whatever its flag says (a motion's end is canonical by the motion check).
  PathCheck end = f.check;
  end.checked[f.check.vertex_index[1]].canonical = false;
  const Trajectory u = timeParametrize(f.scene.robot(), end, f.vertices, JointLimits{}, options);
  EXPECT_EQ(u.waypoints.size(), f.check.checked.size());
}

TEST(TrajectoryTiming, LimitsRespectedRestAtVerticesTimesIncreasing) {
  const Fixture& f = Fixture::get();
  ASSERT_TRUE(f.check.valid());
  const Trajectory& t = f.trajectory;
  const JointLimits l;
  const double rel = 1e-9;
  std::vector<JointVector> v;
  for (std::size_t k = 0; k + 1 < t.waypoints.size(); ++k) {
    const double dt = t.waypoints[k + 1].time - t.waypoints[k].time;
    ASSERT_GT(dt, 0.0) << k;
    v.push_back((t.waypoints[k + 1].q.toVector() - t.waypoints[k].q.toVector()) / dt);
  }
  for (std::size_t k = 0; k < v.size(); ++k) {
    const double dt = t.waypoints[k + 1].time - t.waypoints[k].time;
    for (int j = 0; j < v[k].size(); ++j) {
      const double vmax = j % 2 == 0 ? l.translation_speed : l.rotation_speed;
      const double amax = j % 2 == 0 ? l.translation_acceleration : l.rotation_acceleration;
      EXPECT_LE(std::abs(v[k][j]), vmax * (1 + rel));
      // Rest at vertices: from rest, a mean speed over dt needs at least 2 |v| / dt.
      if (t.waypoints[k].vertex || t.waypoints[k + 1].vertex) {
        EXPECT_LE(std::abs(v[k][j]), 0.5 * amax * dt * (1 + rel));
      }
      if (k + 1 < v.size()) {
        const double dt2 = t.waypoints[k + 2].time - t.waypoints[k + 1].time;
        EXPECT_LE(std::abs(v[k + 1][j] - v[k][j]) / (0.5 * (dt + dt2)), amax * (1 + rel));
      }
    }
  }
  // Each segment's duration is its profile's, and the total is their sum.
  double total = 0.0;
  for (std::size_t s = 0; s + 1 < f.vertices.size(); ++s) {
    const double d =
        SegmentProfile::forStep(f.vertices[s + 1].toVector() - f.vertices[s].toVector(), l)
            .duration;
    EXPECT_NEAR(
        t.waypoints[f.check.vertex_index[s + 1]].time - t.waypoints[f.check.vertex_index[s]].time,
        d, 1e-12);
    total += d;
  }
  EXPECT_NEAR(t.duration, total, 1e-12);
}

TEST(TrajectoryTiming, RefusesInvalidOrUnrecordedChecks) {
  const Fixture& f = Fixture::get();
  ASSERT_TRUE(f.check.valid());
  const auto& model = f.scene.robot();
  PathCheck bad = f.check;
  bad.status = MotionStatus::Snap;
  EXPECT_THROW(timeParametrize(model, bad, f.vertices, JointLimits{}), Error);
  bad = f.check;
  bad.checked.clear();
  EXPECT_THROW(timeParametrize(model, bad, f.vertices, JointLimits{}), Error);
  bad = f.check;
  bad.vertex_index.pop_back();
  EXPECT_THROW(timeParametrize(model, bad, f.vertices, JointLimits{}), Error);
  std::vector<Configuration> moved = f.vertices;
  moved[1].rotation[0] += 0.1;
  EXPECT_THROW(timeParametrize(model, f.check, moved, JointLimits{}), Error);
  // Backbone points need the base's pose in the world (the tips are in the world frame): no
  // silent identity.
  TrajectoryOptions options;
  options.backbone_spacing = 0.002;
  for (const bool nan : {false, true}) {
    if (nan) {
      Eigen::Isometry3d pose = f.scene.worldFromBase();
      pose.translation().x() = std::nan("");
      options.world_from_base = pose;
    }
    try {
      timeParametrize(model, f.check, f.vertices, JointLimits{}, options);
      ADD_FAILURE() << "expected cannula::Error";
    } catch (const Error& e) {
      EXPECT_NE(std::string(e.what()).find("world_from_base"), std::string::npos) << e.what();
    }
  }
  options.world_from_base = f.scene.worldFromBase();
  EXPECT_FALSE(timeParametrize(model, f.check, f.vertices, JointLimits{}, options)
                   .waypoints.front()
                   .backbone.empty());
}

// --- export and import --------------------------------------------------------------------------

void expectEqual(const Trajectory& a, const Trajectory& b) {
  EXPECT_EQ(a.robot_name, b.robot_name);
  EXPECT_EQ(a.scene, b.scene);
  EXPECT_EQ(a.length_unit, b.length_unit);
  EXPECT_EQ(a.planner, b.planner);
  EXPECT_EQ(a.joint_names, b.joint_names);
  EXPECT_EQ(a.limits.translation_speed, b.limits.translation_speed);
  EXPECT_EQ(a.limits.rotation_acceleration, b.limits.rotation_acceleration);
  EXPECT_EQ(a.duration, b.duration);
  EXPECT_EQ(a.min_clearance, b.min_clearance);
  EXPECT_EQ(a.min_margin, b.min_margin);
  EXPECT_EQ(a.backbone_spacing, b.backbone_spacing);
  ASSERT_EQ(a.waypoints.size(), b.waypoints.size());
  for (std::size_t k = 0; k < a.waypoints.size(); ++k) {
    const Waypoint &x = a.waypoints[k], &y = b.waypoints[k];
    EXPECT_EQ(x.time, y.time);
    EXPECT_EQ(x.vertex, y.vertex);
    EXPECT_EQ(x.q.toVector(), y.q.toVector());
    EXPECT_EQ(x.psi, y.psi);
    EXPECT_EQ(x.tip.translation(), y.tip.translation());
    EXPECT_LT((x.tip.linear() - y.tip.linear()).norm(), 1e-14);
    EXPECT_EQ(x.clearance, y.clearance);
    EXPECT_EQ(x.stability_margin, y.stability_margin);
    ASSERT_EQ(x.backbone.size(), y.backbone.size());
    for (std::size_t i = 0; i < x.backbone.size(); ++i) EXPECT_EQ(x.backbone[i], y.backbone[i]);
  }
}

TEST(TrajectoryJson, RoundTripIsExact) {
  const Fixture& f = Fixture::get();
  ASSERT_TRUE(f.check.valid());
  const fs::path dir = tempDir("roundtrip");
  const std::string path = (dir / "t.json").string();
  writeTrajectoryJson(f.trajectory, path);
  expectEqual(f.trajectory, readTrajectoryJson(path));
  const json j = json::parse(readAll(path));
  EXPECT_EQ(j["format"], "cannula-trajectory");
  EXPECT_EQ(j["version"], 1);
  EXPECT_EQ(j["units"]["translation"], "m");
  EXPECT_EQ(j["summary"]["waypoints"], f.trajectory.waypoints.size());
  EXPECT_EQ(tempFiles(dir), 0);
  fs::remove_all(dir);
}

TEST(TrajectoryJson, RotationsAreNotWrapped) {
  Trajectory t = Fixture::get().trajectory;
  ASSERT_FALSE(t.waypoints.empty());
  for (Waypoint& w : t.waypoints) w.q.rotation[0] += 10.0;  // beyond pi
  const Trajectory back = parseTrajectoryJson(trajectoryJson(t), "mem");
  EXPECT_EQ(back.waypoints.back().q.rotation[0], t.waypoints.back().q.rotation[0]);
  EXPECT_GT(back.waypoints.back().q.rotation[0], 3.15);
}

TEST(TrajectoryCsv, HeaderAndOneRowPerWaypoint) {
  const Trajectory& t = Fixture::get().trajectory;
  ASSERT_FALSE(t.waypoints.empty());
  std::istringstream in(trajectoryCsv(t));
  std::string line;
  std::getline(in, line);
  std::string expected = "time_s";
  for (std::size_t j = 0; j < t.joint_names.size(); ++j)
    expected += "," + t.joint_names[j] + (j % 2 == 0 ? "_m" : "_rad");
  expected += ",tip_x_m,tip_y_m,tip_z_m,clearance_m,stability_margin";
  EXPECT_EQ(line, expected);
  const std::size_t columns = 1 + t.joint_names.size() + 5;
  std::size_t rows = 0;
  while (std::getline(in, line)) {
    std::vector<double> values;
    std::stringstream cells(line);
    std::string cell;
    while (std::getline(cells, cell, ',')) values.push_back(std::stod(cell));
    ASSERT_EQ(values.size(), columns) << line;
    const Waypoint& w = t.waypoints[rows];
    EXPECT_EQ(values[0], w.time);
    EXPECT_EQ(values[1], w.q.translation[0]);
    EXPECT_EQ(values[2], w.q.rotation[0]);
    EXPECT_EQ(values[columns - 3], w.tip.translation().z());
    EXPECT_EQ(values[columns - 1], w.stability_margin);
    ++rows;
  }
  EXPECT_EQ(rows, t.waypoints.size());
}

// Each malformed case is refused with a message naming the field.
TEST(TrajectoryJson, RefusesMalformedDocuments) {
  const Trajectory& t = Fixture::get().trajectory;
  ASSERT_GE(t.waypoints.size(), 3u);
  const json good = json::parse(trajectoryJson(t));
  EXPECT_NO_THROW(parseTrajectoryJson(good.dump(), "good"));
  {
    // A repeated key (last wins in the parse) is refused, naming where.
    std::string text = good.dump();
    const std::size_t at = text.find("\"format\":");
    ASSERT_NE(at, std::string::npos);
    text.insert(at, "\"format\":\"other\",");
    try {
      parseTrajectoryJson(text, "twice.json");
      ADD_FAILURE() << "a repeated key was accepted";
    } catch (const Error& e) {
      EXPECT_STREQ(e.what(),
                   "twice.json: the document: the key 'format' appears twice in one object");
    }
  }
  struct Case {
    const char* name;
    std::function<void(json&)> edit;
    const char* field;  // expected in the message
  };
  const std::vector<Case> cases = {
      {"format", [](json& j) { j["format"] = "other"; }, "format"},
      {"version", [](json& j) { j["version"] = 2; }, "version"},
      {"missing robot", [](json& j) { j.erase("robot"); }, "robot"},
      {"odd joints", [](json& j) { j["joint_names"].erase(0); }, "joint_names"},
      {"missing limits", [](json& j) { j.erase("limits"); }, "limits"},
      {"zero limit", [](json& j) { j["limits"]["rotation_speed_rad_per_s"] = 0.0; },
       "rotation_speed"},
      {"no waypoints", [](json& j) { j["waypoints"] = json::array(); }, "waypoints"},
      {"missing time", [](json& j) { j["waypoints"][1].erase("time_s"); }, "waypoints[1].time_s"},
      {"time as text", [](json& j) { j["waypoints"][1]["time_s"] = "1"; }, "waypoints[1].time_s"},
      {"times not increasing",
       [](json& j) { j["waypoints"][2]["time_s"] = j["waypoints"][1]["time_s"]; },
       "waypoints[2].time_s"},
      {"first time not 0", [](json& j) { j["waypoints"][0]["time_s"] = 0.5; },
       "waypoints[0].time_s"},
      {"short translation", [](json& j) { j["waypoints"][1]["translation_m"].erase(0); },
       "waypoints[1].translation_m"},
      {"nan rotation", [](json& j) { j["waypoints"][1]["rotation_rad"][0] = nullptr; },
       "waypoints[1].rotation_rad[0]"},
      {"bad quaternion",
       [](json& j) {
         j["waypoints"][1]["tip"]["quaternion_wxyz"] = {1, 1, 0, 0};
       },
       "quaternion_wxyz"},
      {"missing psi", [](json& j) { j["waypoints"][1].erase("psi_rad"); }, "waypoints[1].psi_rad"},
      {"bad backbone",
       [](json& j) {
         j["waypoints"][1]["backbone_m"][0] = {1, 2};
       },
       "waypoints[1].backbone_m[0]"},
      // The summary must say what the waypoints say.
      {"summary duration", [](json& j) { j["summary"]["duration_s"] = 99.0; },
       "summary.duration_s: expected "},
      {"summary clearance", [](json& j) { j["summary"]["min_clearance_m"] = 0.05e-3; },
       "summary.min_clearance_m: expected "},
      {"summary clearance null", [](json& j) { j["summary"]["min_clearance_m"] = nullptr; },
       "summary.min_clearance_m: expected "},
      {"summary margin", [](json& j) { j["summary"]["min_margin"] = 0.9999; },
       "summary.min_margin: expected "},
      {"summary count", [](json& j) { j["summary"]["waypoints"] = 3; },
       "summary.waypoints: expected "},
      {"summary vertices", [](json& j) { j["summary"]["vertices"] = 1000; },
       "summary.vertices: expected "},
      {"summary planner", [](json& j) { j["summary"]["planner"] = "other"; },
       "summary.planner: expected "},
      {"summary not an object", [](json& j) { j["summary"] = 1; }, "summary: expected an object"},
      // Keys the format does not have: refused, as robot and scene files refuse them.
      {"unknown top-level key", [](json& j) { j["extra_key"] = 1; },
       "case.json: extra_key: unknown key (expected one of: format, version"},
      {"misspelt waypoint key", [](json& j) { j["waypoints"][1]["clearence_m"] = 0.001; },
       "waypoints[1].clearence_m: unknown key"},
      {"unknown tip key", [](json& j) { j["waypoints"][0]["tip"]["frame"] = "world"; },
       "waypoints[0].tip.frame: unknown key"},
      {"unknown limits key", [](json& j) { j["limits"]["jerk"] = 1; }, "limits.jerk: unknown key"},
      {"unknown summary key", [](json& j) { j["summary"]["notes"] = "x"; },
       "summary.notes: unknown key"},
      {"negative backbone spacing", [](json& j) { j["backbone_spacing_m"] = -1; },
       "backbone_spacing_m: expected a positive length"},
  };
  for (const Case& c : cases) {
    json j = good;
    c.edit(j);
    try {
      parseTrajectoryJson(j.dump(), "case.json");
      ADD_FAILURE() << c.name << ": not refused";
    } catch (const Error& e) {
      const std::string m = e.what();
      EXPECT_NE(m.find("case.json"), std::string::npos) << c.name << ": " << m;
      EXPECT_NE(m.find(c.field), std::string::npos) << c.name << ": " << m;
    }
  }
  // A trajectory cut short ends at a waypoint that is not a vertex: the message names that
  // waypoint by its index and says what it holds.
  {
    json j = good;
    j["waypoints"].erase(j["waypoints"].size() - 1);
    const std::size_t last = j["waypoints"].size() - 1;
    ASSERT_FALSE(j["waypoints"][last]["vertex"].get<bool>());
    try {
      parseTrajectoryJson(j.dump(), "cut.json");
      ADD_FAILURE() << "a trajectory ending between vertices was accepted";
    } catch (const Error& e) {
      EXPECT_EQ(std::string(e.what()),
                "cut.json: waypoints[" + std::to_string(last) +
                    "].vertex (the last): expected true (a trajectory starts and ends at a "
                    "vertex, at rest), got boolean false");
    }
  }
  // Without a summary the document reads (it is derived from the waypoints); with the summary
  // of the waypoints' own figures it reads as well.
  {
    json j = good;
    j.erase("summary");
    const Trajectory bare = parseTrajectoryJson(j.dump(), "bare.json");
    EXPECT_EQ(bare.duration, t.duration);
    EXPECT_EQ(bare.min_clearance, t.min_clearance);
    EXPECT_EQ(bare.min_margin, t.min_margin);
  }
  // NaN written as a bare token is not JSON.
  EXPECT_THROW(parseTrajectoryJson("{\"format\": NaN}", "nan.json"), Error);
  EXPECT_THROW(parseTrajectoryJson("not json", "x.json"), Error);
  EXPECT_THROW(readTrajectoryJson("/nonexistent/trajectory.json"), Error);
}

// --- atomic writes ------------------------------------------------------------------------------

TEST(AtomicFile, WritesAndReplaces) {
  const fs::path dir = tempDir("atomic_ok");
  const std::string p = (dir / "f.txt").string();
  cannula::io::writeFileAtomically(p, "first");
  EXPECT_EQ(readAll(p), "first");
  cannula::io::writeFileAtomically(p, "second, longer");
  EXPECT_EQ(readAll(p), "second, longer");
  EXPECT_EQ(tempFiles(dir), 0);
  fs::remove_all(dir);
}

TEST(AtomicFile, PathThatIsADirectoryIsRefusedAndLeftAlone) {
  const fs::path dir = tempDir("atomic_dir");
  const fs::path target = dir / "sub";
  fs::create_directories(target);
  std::ofstream(target / "keep.txt") << "keep";
  try {
    cannula::io::writeFileAtomically(target.string(), "x");
    ADD_FAILURE() << "not refused";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find(target.string()), std::string::npos) << e.what();
  }
  EXPECT_TRUE(fs::is_directory(target));
  EXPECT_EQ(readAll(target / "keep.txt"), "keep");
  EXPECT_EQ(tempFiles(dir), 0);
  fs::remove_all(dir);
}

TEST(AtomicFile, MissingDirectoryIsRefused) {
  EXPECT_THROW(cannula::io::writeFileAtomically("/nonexistent_dir_cannula/f.txt", "x"), Error);
  EXPECT_THROW(cannula::io::writeFileAtomically("", "x"), Error);
}

// Works as root too: /proc refuses new files, so the temporary file cannot be made.
TEST(AtomicFile, FailureLeavesAnExistingFileUntouched) {
  const std::string p = "/proc/version";
  if (!fs::exists(p)) GTEST_SKIP() << "no /proc";
  const std::string before = readAll(p);
  try {
    cannula::io::writeFileAtomically(p, "replaced");
    ADD_FAILURE() << "not refused";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find(p), std::string::npos) << e.what();
  }
  EXPECT_EQ(readAll(p), before);
}

TEST(AtomicFile, UnwritableDirectoryLeavesTheExistingFileUntouched) {
  if (::geteuid() == 0) GTEST_SKIP() << "root ignores directory permissions";
  const fs::path dir = tempDir("atomic_ro");
  const std::string p = (dir / "f.txt").string();
  cannula::io::writeFileAtomically(p, "original");
  ::chmod(dir.c_str(), 0555);
  EXPECT_THROW(cannula::io::writeFileAtomically(p, "new"), Error);
  ::chmod(dir.c_str(), 0755);
  EXPECT_EQ(readAll(p), "original");
  EXPECT_EQ(tempFiles(dir), 0);
  fs::remove_all(dir);
}

// --- re-validation
// --------------------------------------------------------------------------------

/// Limits so loose that only the motion and state checks can fail.
JointLimits loose() {
  JointLimits l;
  l.translation_speed = l.translation_acceleration = l.rotation_speed = l.rotation_acceleration =
      1e12;
  return l;
}

TEST(TrajectoryValidate, AValidTrajectoryRevalidatesAfterARoundTrip) {
  const Fixture& f = Fixture::get();
  ASSERT_TRUE(f.check.valid());
  const Trajectory back = parseTrajectoryJson(trajectoryJson(f.trajectory), "mem");
  const TrajectoryCheck c = validateTrajectory(f.scene, back, ValidityOptions{}, JointLimits{});
  EXPECT_TRUE(c.valid()) << toString(c.status) << ": " << c.message;
  EXPECT_EQ(c.waypoint, -1);
}

TEST(TrajectoryValidate, WaypointMovedIntoTheWallIsRefused) {
  const Fixture& f = Fixture::get();
  ASSERT_TRUE(f.check.valid());
  // Find a configuration in collision or too close: the last vertex with the tubes extended.
  MotionChecker checker(f.scene);
  const auto& model = f.scene.robot();
  std::optional<Configuration> bad;
  for (double extra = 0.01; extra <= 0.06 && !bad; extra += 0.005) {
    for (double turn : {0.0, 1.5, 3.0}) {
      Configuration q = f.vertices.back();
      for (int i = 0; i < model.tubeCount(); ++i) q.translation[i] += extra;
      q.rotation[0] += turn;
      if (!model.checkLimits(q).ok) continue;
      const StateCheck s = checker.checkState(q);
      if (s.status == StateStatus::InCollision || s.status == StateStatus::TooClose) {
        bad = q;
        break;
      }
    }
  }
  ASSERT_TRUE(bad.has_value()) << "no configuration in collision found";
  Trajectory t = f.trajectory;
  const int k = static_cast<int>(t.waypoints.size()) - 2;
  t.waypoints[static_cast<std::size_t>(k)].q = *bad;
  const TrajectoryCheck c = validateTrajectory(f.scene, t, ValidityOptions{}, loose());
  EXPECT_EQ(c.status, TrajectoryStatus::InvalidMotion) << c.message;
  EXPECT_EQ(c.waypoint, k);
}

TEST(TrajectoryValidate, RecordedBackbonePointsAreCheckedAgainstTheRecomputedBackbone) {
  const Fixture& f = Fixture::get();
  ASSERT_TRUE(f.check.valid());
  ASSERT_EQ(f.trajectory.backbone_spacing, 0.002);
  // The waypoint with the longest backbone.
  std::size_t k = 0;
  for (std::size_t i = 0; i < f.trajectory.waypoints.size(); ++i)
    if (f.trajectory.waypoints[i].backbone.size() > f.trajectory.waypoints[k].backbone.size())
      k = i;
  // The fixture's own points pass (AValidTrajectoryRevalidatesAfterARoundTrip); one moved by
  // 10 um, far inside the lumen, does not.
  Trajectory t = f.trajectory;
  ASSERT_GT(t.waypoints[k].backbone.size(), 6u);
  t.waypoints[k].backbone[5].x() += 1e-5;
  TrajectoryCheck c = validateTrajectory(f.scene, t, ValidityOptions{}, loose());
  EXPECT_EQ(c.status, TrajectoryStatus::StateMismatch) << c.message;
  EXPECT_EQ(c.waypoint, static_cast<int>(k));
  EXPECT_NE(c.message.find("backbone point 5"), std::string::npos) << c.message;
  // Points dropped (the base and the tip kept, each on the backbone): the count differs.
  t = f.trajectory;
  std::vector<Eigen::Vector3d>& b = t.waypoints[k].backbone;
  b = {b.front(), b[b.size() / 2], b.back()};
  c = validateTrajectory(f.scene, t, ValidityOptions{}, loose());
  EXPECT_EQ(c.status, TrajectoryStatus::StateMismatch) << c.message;
  EXPECT_NE(c.message.find("has 3 points"), std::string::npos) << c.message;
  // A waypoint without points, and points without their spacing: malformed.
  t = f.trajectory;
  t.waypoints[k].backbone.clear();
  EXPECT_EQ(validateTrajectory(f.scene, t, ValidityOptions{}, loose()).status,
            TrajectoryStatus::Malformed);
  t = f.trajectory;
  t.backbone_spacing = 0.0;
  c = validateTrajectory(f.scene, t, ValidityOptions{}, loose());
  EXPECT_EQ(c.status, TrajectoryStatus::Malformed) << c.message;
  EXPECT_NE(c.message.find("without backbone_spacing_m"), std::string::npos) << c.message;
  // A coarser spacing than the points were sampled at: the count differs.
  t = f.trajectory;
  t.backbone_spacing = 0.004;
  EXPECT_EQ(validateTrajectory(f.scene, t, ValidityOptions{}, loose()).status,
            TrajectoryStatus::StateMismatch);
}

TEST(TrajectoryValidate, ChangedRotationMakesPsiMismatch) {
  const Fixture& f = Fixture::get();
  ASSERT_TRUE(f.check.valid());
  Trajectory t = f.trajectory;
  const std::size_t k = t.waypoints.size() / 2;
  t.waypoints[k].q.rotation[0] += 0.01;  // small: the motion stays valid, psi does not match
  TrajectoryCheck c = validateTrajectory(f.scene, t, ValidityOptions{}, loose());
  EXPECT_EQ(c.status, TrajectoryStatus::StateMismatch) << c.message;
  EXPECT_EQ(c.waypoint, static_cast<int>(k));
  // A recorded psi or tip that was altered is caught as well.
  t = f.trajectory;
  t.waypoints[k].psi[1] += 1e-3;
  c = validateTrajectory(f.scene, t, ValidityOptions{}, loose());
  EXPECT_EQ(c.status, TrajectoryStatus::StateMismatch);
  t = f.trajectory;
  t.waypoints[k].tip.translation().x() += 1e-4;
  c = validateTrajectory(f.scene, t, ValidityOptions{}, loose());
  EXPECT_EQ(c.status, TrajectoryStatus::StateMismatch);
  // So are a recorded clearance and margin: a controller may trust them.
  ASSERT_TRUE(std::isfinite(f.trajectory.waypoints[k].clearance));
  t = f.trajectory;
  t.waypoints[k].clearance += 0.5e-3;
  c = validateTrajectory(f.scene, t, ValidityOptions{}, loose());
  EXPECT_EQ(c.status, TrajectoryStatus::StateMismatch) << c.message;
  EXPECT_EQ(c.waypoint, static_cast<int>(k));
  EXPECT_NE(c.message.find("recorded clearance"), std::string::npos) << c.message;
  t.waypoints[k].clearance = std::numeric_limits<double>::infinity();
  c = validateTrajectory(f.scene, t, ValidityOptions{}, loose());
  EXPECT_EQ(c.status, TrajectoryStatus::StateMismatch) << c.message;
  EXPECT_NE(c.message.find("none (no obstacle)"), std::string::npos) << c.message;
  t = f.trajectory;
  t.waypoints[k].stability_margin -= 0.01;
  c = validateTrajectory(f.scene, t, ValidityOptions{}, loose());
  EXPECT_EQ(c.status, TrajectoryStatus::StateMismatch) << c.message;
  EXPECT_NE(c.message.find("recorded stability margin"), std::string::npos) << c.message;
  // Within the tolerances: still valid.
  t = f.trajectory;
  t.waypoints[k].clearance += 0.5e-6;
  t.waypoints[k].stability_margin += 0.5e-5;
  c = validateTrajectory(f.scene, t, ValidityOptions{}, loose());
  EXPECT_TRUE(c.valid()) << c.message;
}

TEST(TrajectoryValidate, CompressedTimeExceedsTheSpeedLimit) {
  const Fixture& f = Fixture::get();
  ASSERT_TRUE(f.check.valid());
  Trajectory t = f.trajectory;
  const JointLimits l;
  // The interval closest to a speed limit, compressed so that it is 1.5 times over.
  std::size_t worst = 0;
  double ratio = 0.0;
  for (std::size_t k = 0; k + 1 < t.waypoints.size(); ++k) {
    const JointVector dq = t.waypoints[k + 1].q.toVector() - t.waypoints[k].q.toVector();
    const double dt = t.waypoints[k + 1].time - t.waypoints[k].time;
    for (int j = 0; j < dq.size(); ++j) {
      const double r = std::abs(dq[j]) / dt / (j % 2 == 0 ? l.translation_speed : l.rotation_speed);
      if (r > ratio) ratio = r, worst = k;
    }
  }
  ASSERT_GT(ratio, 0.0);
  const double dt = t.waypoints[worst + 1].time - t.waypoints[worst].time;
  const double shift = dt - dt * ratio / 1.5;
  for (std::size_t k = worst + 1; k < t.waypoints.size(); ++k) t.waypoints[k].time -= shift;
  const TrajectoryCheck c = validateTrajectory(f.scene, t, ValidityOptions{}, l);
  EXPECT_EQ(c.status, TrajectoryStatus::SpeedLimit) << c.message;
  EXPECT_EQ(c.waypoint, static_cast<int>(worst + 1));
  // Stretching every time keeps it valid (slower is always allowed).
  Trajectory slow = f.trajectory;
  for (Waypoint& w : slow.waypoints) w.time *= 2.0;
  EXPECT_TRUE(validateTrajectory(f.scene, slow, ValidityOptions{}, l).valid());
}

TEST(TrajectoryValidate, OtherRefusals) {
  const Fixture& f = Fixture::get();
  ASSERT_TRUE(f.check.valid());
  Trajectory t = f.trajectory;
  t.joint_names[0] = "wrong.translation";
  EXPECT_EQ(validateTrajectory(f.scene, t, {}, {}).status, TrajectoryStatus::JointMismatch);
  t = f.trajectory;
  t.waypoints[1].q.translation[0] = 0.001;  // past the base
  const TrajectoryCheck c = validateTrajectory(f.scene, t, {}, loose());
  EXPECT_EQ(c.status, TrajectoryStatus::OutsideJointLimits);
  EXPECT_EQ(c.waypoint, 1);
  // Starting at full speed (no rest at the first vertex) breaks the acceleration limit.
  t = f.trajectory;
  t.waypoints[1].time = t.waypoints[1].time * 1e-3;
  JointLimits fast_but_not_accelerating;
  fast_but_not_accelerating.translation_speed = fast_but_not_accelerating.rotation_speed = 1e12;
  EXPECT_EQ(validateTrajectory(f.scene, t, {}, fast_but_not_accelerating).status,
            TrajectoryStatus::AccelerationLimit);
}

// --- a planned trajectory (the planner's output re-validates)
// -------------------------------------

TEST(TrajectoryPlanned, PlannedTrajectoryRevalidates) {
  const Fixture& f = Fixture::get();
  PlanRequest request;
  request.start = retractedConfiguration(f.scene.robot());
  request.target.position = Eigen::Vector3d(0.0, 0.0, 0.022);
  request.time = 5.0;
  const PlanResult r = plan(f.scene, request);
  ASSERT_EQ(r.status, PlanStatus::Solved) << r.message;
  Trajectory t = timeParametrize(f.scene.robot(), r.check, r.path, JointLimits{});
  t = parseTrajectoryJson(trajectoryJson(t), "planned");
  const TrajectoryCheck c = validateTrajectory(f.scene, t, request.validity, JointLimits{});
  EXPECT_TRUE(c.valid()) << toString(c.status) << ": " << c.message;
  EXPECT_LT((t.waypoints.back().tip.translation() - request.target.position).norm(),
            request.target.tolerance + 1e-9);
}

// --- the record of the query ---------------------------------------------------------------------

TEST(FileDigest, Sha256KnownAnswers) {
  // FIPS 180-2's examples.
  EXPECT_EQ(cannula::io::sha256Hex("abc"),
            "ba7816bf8f01cfea414140de5dae2223b00361a396177a9cb410ff61f20015ad");
  EXPECT_EQ(cannula::io::sha256Hex(""),
            "e3b0c44298fc1c149afbf4c8996fb92427ae41e4649b934ca495991b7852b855");
  const fs::path dir = tempDir("digest");
  // More than one read buffer (64 KiB): 200000 times 'a' read in pieces.
  const std::string big(200000, 'a');
  { std::ofstream(dir / "big.bin", std::ios::binary) << big; }
  EXPECT_EQ(cannula::io::fileSha256((dir / "big.bin").string()), cannula::io::sha256Hex(big));
  try {
    (void)cannula::io::fileSha256((dir / "missing.bin").string());
    ADD_FAILURE() << "a missing file has no digest";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("missing.bin"), std::string::npos) << e.what();
  }
  // A scene's files: the scene, its robot, each mesh, in that order.
  const std::vector<cannula::io::FileDigest> d = cannula::io::sceneFileDigests(kScene);
  ASSERT_EQ(d.size(), 3u);
  EXPECT_EQ(d[0].role, "scene");
  EXPECT_EQ(d[1].role, "robot");
  EXPECT_EQ(d[2].role, "environment[0]");
  EXPECT_EQ(fs::path(d[1].path).filename(), "three_tube.yaml");
  EXPECT_EQ(fs::path(d[2].path).filename(), "tortuous_tube.stl");
  for (const auto& f : d) EXPECT_EQ(f.sha256, cannula::io::sha256Hex(readAll(f.path))) << f.role;
  // The same files without their digests, absolute.
  const std::vector<cannula::io::SceneFile> files = cannula::io::sceneFiles(kScene);
  ASSERT_EQ(files.size(), d.size());
  for (std::size_t k = 0; k < d.size(); ++k) {
    EXPECT_EQ(files[k].role, d[k].role);
    EXPECT_EQ(files[k].path, d[k].path);
    EXPECT_TRUE(fs::path(files[k].path).is_absolute()) << files[k].path;
  }
  fs::remove_all(dir);
}

/// The planned fixture with the record of its query (target at the last tip).
Trajectory recorded(const Fixture& f, const Eigen::Vector3d& target, double tolerance) {
  Trajectory t = f.trajectory;
  PlanRecord r;
  r.target.position = target;
  r.target.tolerance = tolerance;
  r.seed = 18446744073709551615ull;  // the largest seed survives JSON
  r.planner = "deploy";
  r.time = 2.5;
  r.simplify = false;
  r.validity.clearance = 3e-4;
  r.files = cannula::io::sceneFileDigests(kScene);
  r.software = "cannula test";
  r.command_line = {"plan", "--scene", "s.yaml"};
  t.record = r;
  return t;
}

TEST(TrajectoryRecord, RoundTripsAndOlderFilesStillRead) {
  const Fixture& f = Fixture::get();
  ASSERT_TRUE(f.check.valid());
  const Eigen::Vector3d tip = f.trajectory.waypoints.back().tip.translation();
  Trajectory t = recorded(f, tip, 1e-3);
  t.record->target.direction = Eigen::Vector3d(0, 0.6, 0.8);
  t.record->target.angular_tolerance = 0.25;
  const Trajectory back = parseTrajectoryJson(trajectoryJson(t), "mem");
  ASSERT_TRUE(back.record.has_value());
  const PlanRecord& a = *t.record;
  const PlanRecord& b = *back.record;
  EXPECT_EQ(b.target.position, a.target.position);
  EXPECT_EQ(b.target.tolerance, a.target.tolerance);
  ASSERT_TRUE(b.target.direction.has_value());
  EXPECT_EQ(*b.target.direction, *a.target.direction);
  EXPECT_EQ(b.target.angular_tolerance, 0.25);
  EXPECT_EQ(b.seed, a.seed);
  EXPECT_EQ(b.planner, "deploy");
  EXPECT_EQ(b.time, 2.5);
  EXPECT_FALSE(b.simplify);
  EXPECT_EQ(b.validity.clearance, 3e-4);
  EXPECT_EQ(b.validity.min_margin, a.validity.min_margin);
  EXPECT_EQ(b.validity.max_capsule_length, a.validity.max_capsule_length);
  ASSERT_EQ(b.files.size(), a.files.size());
  for (std::size_t i = 0; i < a.files.size(); ++i) {
    EXPECT_EQ(b.files[i].role, a.files[i].role);
    EXPECT_EQ(b.files[i].path, a.files[i].path);
    EXPECT_EQ(b.files[i].sha256, a.files[i].sha256);
  }
  EXPECT_EQ(b.software, "cannula test");
  EXPECT_EQ(b.command_line, a.command_line);
  // A file without "plan" (written before the record existed) reads, with no record.
  json j = json::parse(trajectoryJson(t));
  j.erase("plan");
  EXPECT_FALSE(parseTrajectoryJson(j.dump(), "old").record.has_value());
  // Malformed records are refused naming the field.
  const auto refused = [&](const std::function<void(json&)>& change, const std::string& field) {
    json k = json::parse(trajectoryJson(t));
    change(k);
    try {
      (void)parseTrajectoryJson(k.dump(), "doc");
      ADD_FAILURE() << field << " accepted";
    } catch (const Error& e) {
      EXPECT_NE(std::string(e.what()).find("doc: " + field), std::string::npos) << e.what();
    }
  };
  refused([](json& k) { k["plan"]["seed"] = -1; }, "plan.seed");
  refused([](json& k) { k["plan"]["target"]["tolerance_m"] = 0; }, "plan.target");
  refused([](json& k) { k["plan"]["files"][0]["sha256"] = "xyz"; }, "plan.files[0].sha256");
  refused([](json& k) { k["plan"].erase("time_s"); }, "plan.time_s");
  refused([](json& k) { k["plan"]["command_line"] = {1}; }, "plan.command_line[0]");
  refused([](json& k) { k["plan"]["tolerence_m"] = 1; }, "plan.tolerence_m: unknown key");
  refused([](json& k) { k["plan"]["target"]["frame"] = "world"; },
          "plan.target.frame: unknown key");
  refused([](json& k) { k["plan"]["files"][0]["size"] = 1; }, "plan.files[0].size: unknown key");
}

TEST(TrajectoryRecord, ValidateChecksTheRecordedTarget) {
  const Fixture& f = Fixture::get();
  ASSERT_TRUE(f.check.valid());
  const Eigen::Isometry3d& end = f.trajectory.waypoints.back().tip;
  const Eigen::Vector3d tip = end.translation();
  const auto check = [&](const Trajectory& t) {
    return validateTrajectory(f.scene, parseTrajectoryJson(trajectoryJson(t), "mem"),
                              ValidityOptions{}, JointLimits{});
  };
  // The tip 0.9 mm from the target, tolerance 1 mm: reached; 1.1 mm: missed, at the last
  // waypoint, in the scene's mm.
  const Eigen::Vector3d side = end.linear().col(0);
  EXPECT_TRUE(check(recorded(f, tip + 0.9e-3 * side, 1e-3)).valid());
  const TrajectoryCheck missed = check(recorded(f, tip + 1.1e-3 * side, 1e-3));
  EXPECT_EQ(missed.status, TrajectoryStatus::TargetMissed) << missed.message;
  EXPECT_EQ(missed.waypoint, static_cast<int>(f.trajectory.waypoints.size()) - 1);
  EXPECT_NE(missed.message.find("1.1 mm from the recorded target"), std::string::npos)
      << missed.message;
  // A direction 0.2 rad off the tip's tangent: reached within 0.25 rad, missed within 0.15.
  const Eigen::Vector3d z = end.linear().col(2), x = end.linear().col(0);
  Trajectory t = recorded(f, tip, 1e-3);
  t.record->target.direction = std::cos(0.2) * z + std::sin(0.2) * x;
  t.record->target.angular_tolerance = 0.25;
  EXPECT_TRUE(check(t).valid()) << check(t).message;
  t.record->target.angular_tolerance = 0.15;
  const TrajectoryCheck off = check(t);
  EXPECT_EQ(off.status, TrajectoryStatus::TargetMissed);
  EXPECT_NE(off.message.find("11.4592 deg off the recorded direction"), std::string::npos)
      << off.message;
  // Without a record the target is not checked.
  EXPECT_TRUE(check(f.trajectory).valid());
}

TEST(TrajectoryRecord, ChangedInputFilesAreListed) {
  const Fixture& f = Fixture::get();
  const fs::path dir = tempDir("changed");
  const fs::path robot = dir / "robot.yaml";
  fs::copy_file(std::string(CANNULA_SOURCE_DIR) + "/environments/robots/three_tube.yaml", robot);
  Trajectory t = f.trajectory;
  EXPECT_TRUE(recordedFileChanges(t).empty()) << "no record, nothing to compare";
  t.record = PlanRecord{};
  t.record->files = {{"robot", robot.string(), cannula::io::fileSha256(robot.string())},
                     {"environment[0]", (dir / "gone.stl").string(), std::string(64, '0')}};
  std::vector<std::string> changes = recordedFileChanges(t);
  ASSERT_EQ(changes.size(), 1u);
  EXPECT_NE(changes[0].find("gone.stl: cannot be read now"), std::string::npos) << changes[0];
  { std::ofstream(robot, std::ios::app) << "# edited\n"; }
  changes = recordedFileChanges(t);
  ASSERT_EQ(changes.size(), 2u);
  EXPECT_NE(changes[0].find("robot " + robot.string() + ": the file differs"), std::string::npos)
      << changes[0];
  fs::remove_all(dir);
}

}  // namespace

namespace {

TEST(TrajectoryState, InterpolatesBetweenTheWaypointsAroundTheTime) {
  Trajectory t;
  for (int k = 0; k < 3; ++k) {
    Waypoint w;
    w.time = k == 0 ? 0.0 : k == 1 ? 1.0 : 3.0;
    w.q.translation = cannula::kinematics::TubeVector::Constant(2, -0.01 * k);
    w.q.rotation = cannula::kinematics::TubeVector::Constant(2, 0.5 * k * k);
    w.psi = w.q.rotation * 1.1;
    t.waypoints.push_back(w);
  }
  t.duration = 3.0;
  // A waypoint's own time gives it; between two, the straight line (a quarter of the way at
  // t = 1.5 between 1 and 3).
  for (int k = 0; k < 3; ++k) {
    const TrajectoryState s = trajectoryStateAt(t, t.waypoints[k].time);
    EXPECT_EQ(s.q.translation, t.waypoints[k].q.translation);
    EXPECT_EQ(s.psi, t.waypoints[k].psi);
  }
  const TrajectoryState s = trajectoryStateAt(t, 1.5);
  EXPECT_NEAR(s.q.translation[0], -0.01 - 0.25 * 0.01, 1e-15);
  EXPECT_NEAR(s.q.rotation[1], 0.5 + 0.25 * (2.0 - 0.5), 1e-15);
  EXPECT_NEAR(s.psi[1], 1.1 * (0.5 + 0.25 * 1.5), 1e-15);
  EXPECT_THROW(trajectoryStateAt(t, -1e-9), Error);
  EXPECT_THROW(trajectoryStateAt(t, 3.0 + 1e-9), Error);
  EXPECT_THROW(trajectoryStateAt(t, NAN), Error);
  EXPECT_THROW(trajectoryStateAt(Trajectory{}, 0.0), Error);
}

}  // namespace

// Trajectories: time parametrisation properties, export/import, atomic writes, re-validation.
#include <gtest/gtest.h>
#include <sys/stat.h>
#include <unistd.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <functional>
#include <nlohmann/json.hpp>
#include <optional>
#include <sstream>
#include <string>
#include <vector>

#include "cannula/error.hpp"
#include "cannula/io/atomic_file.hpp"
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

}  // namespace

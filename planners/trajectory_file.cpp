/// \file
/// Trajectories: JSON and CSV export (atomic) and JSON import (trajectory.hpp).

#include <algorithm>
#include <cmath>
#include <initializer_list>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "cannula/error.hpp"
#include "cannula/io/atomic_file.hpp"
#include "cannula/io/text_file.hpp"
#include "cannula/planning/trajectory.hpp"
#include "trajectory_detail.hpp"

namespace cannula::planning {

namespace {

using detail::kInf;
using detail::shortest;
using json = nlohmann::json;
using kinematics::Configuration;
using kinematics::JointVector;
using kinematics::RobotModel;
using kinematics::TubeVector;

constexpr const char* kFormat = "cannula-trajectory";
constexpr int kVersion = 1;

json finiteOrNull(double v) { return std::isfinite(v) ? json(v) : json(nullptr); }

json vectorJson(const TubeVector& v) {
  json a = json::array();
  for (int i = 0; i < v.size(); ++i) a.push_back(v[i]);
  return a;
}

json pointJson(const Eigen::Vector3d& p) { return json::array({p.x(), p.y(), p.z()}); }

// --- reading ---------------------------------------------------------------------------------

/// Reads fields of one JSON document with errors "<source>: <field>: expected X, got Y".
struct Reader {
  std::string source;

  [[noreturn]] void fail(const std::string& field, const std::string& expected,
                         const json* got) const {
    std::string what = "nothing (missing)";
    if (got != nullptr) {
      what = got->dump();
      if (what.size() > 40) what = what.substr(0, 37) + "...";
      what = std::string(got->type_name()) + " " + what;
    }
    throw Error(source + ": " + field + ": expected " + expected + ", got " + what);
  }
  /// Refuses a key of `object` (the object at `field`, "" for the document) that is not one of
  /// `keys`, as the robot and scene readers refuse unknown keys: a misspelt key is an error, not
  /// ignored.
  void known(const json& object, const std::string& field,
             std::initializer_list<const char*> keys) const {
    for (auto it = object.begin(); it != object.end(); ++it) {
      if (std::any_of(keys.begin(), keys.end(), [&](const char* k) { return it.key() == k; }))
        continue;
      std::string list;
      for (const char* k : keys) list += (list.empty() ? "" : ", ") + std::string(k);
      throw Error(source + ": " + (field.empty() ? "" : field + ".") + it.key() +
                  ": unknown key (expected one of: " + list + ")");
    }
  }
  const json& member(const json& object, const std::string& key, const std::string& field) const {
    const auto it = object.find(key);
    if (it == object.end()) fail(field, "a value", nullptr);
    return *it;
  }
  double finite(const json& v, const std::string& field) const {
    if (!v.is_number()) fail(field, "a number", &v);
    const double x = v.get<double>();
    if (!std::isfinite(x)) fail(field, "a finite number", &v);
    return x;
  }
  double number(const json& object, const std::string& key, const std::string& field) const {
    return finite(member(object, key, field), field);
  }
  /// A finite number, or null for +infinity (clearances).
  double numberOrInfinity(const json& object, const std::string& key,
                          const std::string& field) const {
    const json& v = member(object, key, field);
    if (v.is_null()) return kInf;
    return finite(v, field);
  }
  std::string text(const json& object, const std::string& key, const std::string& field) const {
    const json& v = member(object, key, field);
    if (!v.is_string()) fail(field, "a string", &v);
    return v.get<std::string>();
  }
  const json& array(const json& object, const std::string& key, const std::string& field,
                    std::size_t size, bool any_size = false) const {
    const json& v = member(object, key, field);
    if (!v.is_array() || (!any_size && v.size() != size)) {
      fail(field,
           any_size ? std::string("an array") : "an array of " + std::to_string(size) + " entries",
           &v);
    }
    return v;
  }
  TubeVector tubeVector(const json& object, const std::string& key, const std::string& field,
                        int n) const {
    const json& a = array(object, key, field, static_cast<std::size_t>(n));
    TubeVector v(n);
    for (int i = 0; i < n; ++i)
      v[i] = finite(a[static_cast<std::size_t>(i)], field + "[" + std::to_string(i) + "]");
    return v;
  }
  Eigen::Vector3d point(const json& v, const std::string& field) const {
    if (!v.is_array() || v.size() != 3) fail(field, "an array of 3 numbers", &v);
    return {finite(v[0], field + "[0]"), finite(v[1], field + "[1]"), finite(v[2], field + "[2]")};
  }
  int count(const json& object, const std::string& key, const std::string& field) const {
    const json& v = member(object, key, field);
    if (!v.is_number_unsigned() || v.get<std::uint64_t>() > 2147483647u)
      fail(field, "a count from 0 to 2147483647", &v);
    return static_cast<int>(v.get<std::uint64_t>());
  }
  bool boolean(const json& object, const std::string& key, const std::string& field) const {
    const json& v = member(object, key, field);
    if (!v.is_boolean()) fail(field, "true or false", &v);
    return v.get<bool>();
  }
  std::vector<std::string> texts(const json& object, const std::string& key,
                                 const std::string& field) const {
    const json& a = array(object, key, field, 0, true);
    std::vector<std::string> out;
    for (std::size_t i = 0; i < a.size(); ++i) {
      if (!a[i].is_string()) fail(field + "[" + std::to_string(i) + "]", "a string", &a[i]);
      out.push_back(a[i].get<std::string>());
    }
    return out;
  }

  /// The "plan" object (PlanRecord).
  PlanRecord record(const json& p) const {
    const std::string f = "plan";
    if (!p.is_object()) fail(f, "an object", &p);
    PlanRecord r;
    known(
        p, f,
        {"target", "seed", "planner", "time_s", "simplify", "max_iterations", "goal_attempts",
         "clearance_m", "min_margin", "max_capsule_length_m", "files", "software", "command_line"});
    const json& target = member(p, "target", f + ".target");
    if (!target.is_object()) fail(f + ".target", "an object", &target);
    known(target, f + ".target",
          {"position_m", "tolerance_m", "direction", "angular_tolerance_rad"});
    r.target.position =
        point(member(target, "position_m", f + ".target.position_m"), f + ".target.position_m");
    r.target.tolerance = number(target, "tolerance_m", f + ".target.tolerance_m");
    if (const json& d = member(target, "direction", f + ".target.direction"); !d.is_null()) {
      r.target.direction = point(d, f + ".target.direction");
      r.target.angular_tolerance =
          number(target, "angular_tolerance_rad", f + ".target.angular_tolerance_rad");
    }
    try {
      requireValid(r.target);
    } catch (const Error& e) {
      throw Error(source + ": " + f + ".target: " + e.what());
    }
    const json& seed = member(p, "seed", f + ".seed");
    if (!seed.is_number_unsigned()) fail(f + ".seed", "an unsigned integer", &seed);
    r.seed = seed.get<std::uint64_t>();
    r.planner = text(p, "planner", f + ".planner");
    r.time = number(p, "time_s", f + ".time_s");
    r.simplify = boolean(p, "simplify", f + ".simplify");
    // Counts of the deterministic mode; absent (0: timed) in files that predate it.
    if (p.contains("max_iterations"))
      r.max_iterations = count(p, "max_iterations", f + ".max_iterations");
    if (p.contains("goal_attempts"))
      r.goal_attempts = count(p, "goal_attempts", f + ".goal_attempts");
    r.validity.clearance = number(p, "clearance_m", f + ".clearance_m");
    r.validity.min_margin = number(p, "min_margin", f + ".min_margin");
    r.validity.max_capsule_length = number(p, "max_capsule_length_m", f + ".max_capsule_length_m");
    // What validate checks against: refused here, by the file's key and in its units, rather
    // than later under the option's name.
    if (!(r.validity.clearance >= 0.0))
      fail(f + ".clearance_m", "a non-negative length (m)", &p["clearance_m"]);
    if (!(r.validity.min_margin >= 0.0 && r.validity.min_margin <= 1.0))
      fail(f + ".min_margin", "a stability margin from 0 to 1", &p["min_margin"]);
    if (!(r.validity.max_capsule_length > 0.0))
      fail(f + ".max_capsule_length_m", "a positive length (m)", &p["max_capsule_length_m"]);
    const json& files = array(p, "files", f + ".files", 0, true);
    for (std::size_t i = 0; i < files.size(); ++i) {
      const std::string g = f + ".files[" + std::to_string(i) + "]";
      if (!files[i].is_object()) fail(g, "an object", &files[i]);
      known(files[i], g, {"role", "path", "sha256"});
      io::FileDigest d{text(files[i], "role", g + ".role"), text(files[i], "path", g + ".path"),
                       text(files[i], "sha256", g + ".sha256")};
      const bool hex = d.sha256.size() == 64 &&
                       d.sha256.find_first_not_of("0123456789abcdef") == std::string::npos;
      if (!hex) fail(g + ".sha256", "64 lowercase hex digits", &files[i]["sha256"]);
      r.files.push_back(std::move(d));
    }
    r.software = text(p, "software", f + ".software");
    r.command_line = texts(p, "command_line", f + ".command_line");
    return r;
  }
};

json recordJson(const PlanRecord& r) {
  json files = json::array();
  for (const io::FileDigest& d : r.files)
    files.push_back({{"role", d.role}, {"path", d.path}, {"sha256", d.sha256}});
  return {{"target",
           {{"position_m", pointJson(r.target.position)},
            {"tolerance_m", r.target.tolerance},
            {"direction", r.target.direction ? pointJson(*r.target.direction) : json(nullptr)},
            {"angular_tolerance_rad",
             r.target.direction ? json(r.target.angular_tolerance) : json(nullptr)}}},
          {"seed", r.seed},
          {"planner", r.planner},
          {"time_s", r.time},
          {"simplify", r.simplify},
          {"max_iterations", r.max_iterations},
          {"goal_attempts", r.goal_attempts},
          {"clearance_m", r.validity.clearance},
          {"min_margin", r.validity.min_margin},
          {"max_capsule_length_m", r.validity.max_capsule_length},
          {"files", std::move(files)},
          {"software", r.software},
          {"command_line", r.command_line}};
}

}  // namespace

// --- export -------------------------------------------------------------------------------------

std::string trajectoryJson(const Trajectory& t) {
  json j;
  j["format"] = kFormat;
  j["version"] = kVersion;
  j["robot"] = t.robot_name;
  j["scene"] = t.scene;
  j["length_unit"] = t.length_unit;
  j["planner"] = t.planner;
  j["units"] = {{"time", "s"},
                {"translation", "m"},
                {"rotation", "rad"},
                {"psi", "rad"},
                {"position", "m"},
                {"clearance", "m"},
                {"stability_margin", "1"},
                {"note", "every number is SI; length_unit is the scene's display unit"}};
  j["joint_names"] = t.joint_names;
  j["limits"] = {{"translation_speed_m_per_s", t.limits.translation_speed},
                 {"translation_acceleration_m_per_s2", t.limits.translation_acceleration},
                 {"rotation_speed_rad_per_s", t.limits.rotation_speed},
                 {"rotation_acceleration_rad_per_s2", t.limits.rotation_acceleration}};
  const auto vertices = std::count_if(t.waypoints.begin(), t.waypoints.end(),
                                      [](const Waypoint& w) { return w.vertex; });
  j["summary"] = {{"duration_s", t.duration},
                  {"min_clearance_m", finiteOrNull(t.min_clearance)},
                  {"min_margin", finiteOrNull(t.min_margin)},
                  {"waypoints", t.waypoints.size()},
                  {"vertices", vertices},
                  {"planner", t.planner}};
  if (t.backbone_spacing > 0.0) j["backbone_spacing_m"] = t.backbone_spacing;
  json points = json::array();
  for (const Waypoint& w : t.waypoints) {
    const Eigen::Quaterniond r(w.tip.rotation());
    json p = {{"time_s", w.time},
              {"vertex", w.vertex},
              {"translation_m", vectorJson(w.q.translation)},
              {"rotation_rad", vectorJson(w.q.rotation)},
              {"psi_rad", vectorJson(w.psi)},
              {"tip",
               {{"position_m", pointJson(w.tip.translation())},
                {"quaternion_wxyz", json::array({r.w(), r.x(), r.y(), r.z()})}}},
              {"clearance_m", finiteOrNull(w.clearance)},
              {"stability_margin", w.stability_margin}};
    if (!w.backbone.empty()) {
      json b = json::array();
      for (const Eigen::Vector3d& x : w.backbone) b.push_back(pointJson(x));
      p["backbone_m"] = std::move(b);
    }
    points.push_back(std::move(p));
  }
  j["waypoints"] = std::move(points);
  if (t.record) j["plan"] = recordJson(*t.record);
  // Paths and the command line may hold bytes that are not UTF-8: written as U+FFFD.
  return j.dump(1, ' ', false, json::error_handler_t::replace) + "\n";
}

std::string trajectoryCsv(const Trajectory& t) {
  std::string s = "time_s";
  for (std::size_t j = 0; j < t.joint_names.size(); ++j) {
    s += "," + t.joint_names[j] + (j % 2 == 0 ? "_m" : "_rad");
  }
  s += ",tip_x_m,tip_y_m,tip_z_m,clearance_m,stability_margin\n";
  for (const Waypoint& w : t.waypoints) {
    s += shortest(w.time);
    for (int i = 0; i < w.q.translation.size(); ++i) {
      s += "," + shortest(w.q.translation[i]) + "," + shortest(w.q.rotation[i]);
    }
    const Eigen::Vector3d p = w.tip.translation();
    s += "," + shortest(p.x()) + "," + shortest(p.y()) + "," + shortest(p.z()) + "," +
         shortest(w.clearance) + "," + shortest(w.stability_margin) + "\n";
  }
  return s;
}

void writeTrajectoryJson(const Trajectory& trajectory, const std::string& path) {
  io::writeFileAtomically(path, trajectoryJson(trajectory));
}

void writeTrajectoryCsv(const Trajectory& trajectory, const std::string& path) {
  io::writeFileAtomically(path, trajectoryCsv(trajectory));
}

// --- import -------------------------------------------------------------------------------------

Trajectory parseTrajectoryJson(const std::string& text, const std::string& source) {
  const Reader r{source};
  json j;
  try {
    j = json::parse(text);
    io::requireUniqueJsonKeys(text, source);
  } catch (const json::exception& e) {
    throw Error(source + ": expected a JSON document, got " + io::jsonErrorReason(e.what()));
  }
  if (!j.is_object()) r.fail("the document", "a JSON object", &j);
  r.known(j, "",
          {"format", "version", "robot", "scene", "length_unit", "planner", "units", "joint_names",
           "limits", "summary", "backbone_spacing_m", "waypoints", "plan"});
  if (r.text(j, "format", "format") != kFormat) {
    r.fail("format", std::string("\"") + kFormat + "\"", &j["format"]);
  }
  {
    const json& v = r.member(j, "version", "version");
    if (!v.is_number_integer() || v.get<long>() != kVersion) {
      r.fail("version", std::to_string(kVersion), &v);
    }
  }
  Trajectory t;
  t.robot_name = r.text(j, "robot", "robot");
  t.scene = r.text(j, "scene", "scene");
  t.length_unit = r.text(j, "length_unit", "length_unit");
  t.planner = r.text(j, "planner", "planner");
  const json& names = r.array(j, "joint_names", "joint_names", 0, true);
  if (names.empty() || names.size() % 2 != 0) {
    r.fail("joint_names", "an even, non-zero number of names (two per tube)", &names);
  }
  for (std::size_t i = 0; i < names.size(); ++i) {
    if (!names[i].is_string())
      r.fail("joint_names[" + std::to_string(i) + "]", "a string", &names[i]);
    t.joint_names.push_back(names[i].get<std::string>());
  }
  const int n = static_cast<int>(names.size() / 2);
  if (n > kinematics::kMaxTubes) {
    r.fail("joint_names", "at most " + std::to_string(2 * kinematics::kMaxTubes) + " names",
           &names);
  }
  {
    const json& l = r.member(j, "limits", "limits");
    if (!l.is_object()) r.fail("limits", "an object", &l);
    r.known(l, "limits",
            {"translation_speed_m_per_s", "translation_acceleration_m_per_s2",
             "rotation_speed_rad_per_s", "rotation_acceleration_rad_per_s2"});
    t.limits.translation_speed =
        r.number(l, "translation_speed_m_per_s", "limits.translation_speed_m_per_s");
    t.limits.translation_acceleration = r.number(l, "translation_acceleration_m_per_s2",
                                                 "limits.translation_acceleration_m_per_s2");
    t.limits.rotation_speed =
        r.number(l, "rotation_speed_rad_per_s", "limits.rotation_speed_rad_per_s");
    t.limits.rotation_acceleration =
        r.number(l, "rotation_acceleration_rad_per_s2", "limits.rotation_acceleration_rad_per_s2");
    try {
      requireValid(t.limits);
    } catch (const Error& e) {
      throw Error(source + ": " + e.what());
    }
  }
  if (j.contains("backbone_spacing_m")) {
    t.backbone_spacing = r.number(j, "backbone_spacing_m", "backbone_spacing_m");
    if (!(t.backbone_spacing > 0.0))
      r.fail("backbone_spacing_m", "a positive length (m)", &j["backbone_spacing_m"]);
  }
  const json& points = r.array(j, "waypoints", "waypoints", 0, true);
  if (points.empty()) r.fail("waypoints", "at least one waypoint", &points);
  for (std::size_t k = 0; k < points.size(); ++k) {
    const std::string f = "waypoints[" + std::to_string(k) + "]";
    const json& p = points[k];
    if (!p.is_object()) r.fail(f, "an object", &p);
    r.known(p, f,
            {"time_s", "vertex", "translation_m", "rotation_rad", "psi_rad", "tip", "clearance_m",
             "stability_margin", "backbone_m"});
    Waypoint w;
    w.time = r.number(p, "time_s", f + ".time_s");
    if (k == 0 && w.time != 0.0) r.fail(f + ".time_s", "0 (the first waypoint)", &p["time_s"]);
    if (k > 0 && !(w.time > t.waypoints.back().time)) {
      r.fail(f + ".time_s",
             "a time after the previous waypoint's " + shortest(t.waypoints.back().time) + " s",
             &p["time_s"]);
    }
    const json& vertex = r.member(p, "vertex", f + ".vertex");
    if (!vertex.is_boolean()) r.fail(f + ".vertex", "true or false", &vertex);
    w.vertex = vertex.get<bool>();
    w.q.translation = r.tubeVector(p, "translation_m", f + ".translation_m", n);
    w.q.rotation = r.tubeVector(p, "rotation_rad", f + ".rotation_rad", n);
    w.psi = r.tubeVector(p, "psi_rad", f + ".psi_rad", n);
    const json& tip = r.member(p, "tip", f + ".tip");
    if (!tip.is_object()) r.fail(f + ".tip", "an object", &tip);
    r.known(tip, f + ".tip", {"position_m", "quaternion_wxyz"});
    const Eigen::Vector3d position =
        r.point(r.member(tip, "position_m", f + ".tip.position_m"), f + ".tip.position_m");
    const json& qj = r.array(tip, "quaternion_wxyz", f + ".tip.quaternion_wxyz", 4);
    Eigen::Quaterniond quat(r.finite(qj[0], f + ".tip.quaternion_wxyz[0]"),
                            r.finite(qj[1], f + ".tip.quaternion_wxyz[1]"),
                            r.finite(qj[2], f + ".tip.quaternion_wxyz[2]"),
                            r.finite(qj[3], f + ".tip.quaternion_wxyz[3]"));
    if (!(std::abs(quat.norm() - 1.0) <= 1e-6)) {
      r.fail(f + ".tip.quaternion_wxyz", "a unit quaternion (norm 1 to 1e-6)", &qj);
    }
    w.tip = Eigen::Isometry3d::Identity();
    w.tip.linear() = quat.normalized().toRotationMatrix();
    w.tip.translation() = position;
    w.clearance = r.numberOrInfinity(p, "clearance_m", f + ".clearance_m");
    w.stability_margin = r.number(p, "stability_margin", f + ".stability_margin");
    if (const auto it = p.find("backbone_m"); it != p.end()) {
      if (!it->is_array()) r.fail(f + ".backbone_m", "an array of points", &*it);
      for (std::size_t b = 0; b < it->size(); ++b) {
        w.backbone.push_back(r.point((*it)[b], f + ".backbone_m[" + std::to_string(b) + "]"));
      }
    }
    t.waypoints.push_back(std::move(w));
  }
  if (!t.waypoints.front().vertex || !t.waypoints.back().vertex) {
    const json got = false;
    r.fail(t.waypoints.front().vertex
               ? "waypoints[" + std::to_string(t.waypoints.size() - 1) + "].vertex (the last)"
               : std::string("waypoints[0].vertex"),
           "true (a trajectory starts and ends at a vertex, at rest)", &got);
  }
  if (const auto it = j.find("plan"); it != j.end()) t.record = r.record(*it);
  t.duration = t.waypoints.back().time;
  t.min_clearance = kInf;
  t.min_margin = kInf;
  for (const Waypoint& w : t.waypoints) {
    t.min_clearance = std::min(t.min_clearance, w.clearance);
    t.min_margin = std::min(t.min_margin, w.stability_margin);
  }
  // The summary (optional) must say what the waypoints say: a consumer reading it alone would
  // otherwise be misled. Numbers to 1e-9 relative (a rewriting tool's rounding passes).
  if (const auto it = j.find("summary"); it != j.end()) {
    const json& sm = *it;
    if (!sm.is_object()) r.fail("summary", "an object", &sm);
    r.known(sm, "summary",
            {"duration_s", "min_clearance_m", "min_margin", "waypoints", "vertices", "planner"});
    const auto same = [](double a, double b) {
      if (std::isinf(a) || std::isinf(b)) return a == b;  // null (no obstacle) only as null
      return a == b || std::abs(a - b) <= 1e-9 * std::max(std::abs(a), std::abs(b));
    };
    const auto require = [&](const char* key, double derived, const std::string& what) {
      const std::string field = std::string("summary.") + key;
      const double v = key == std::string("min_clearance_m") ? r.numberOrInfinity(sm, key, field)
                                                             : r.number(sm, key, field);
      if (!same(v, derived)) r.fail(field, shortest(derived) + " (" + what + ")", &sm[key]);
    };
    require("duration_s", t.duration, "the last waypoint's time");
    require("min_clearance_m", t.min_clearance, "the waypoints' least clearance");
    require("min_margin", t.min_margin, "the waypoints' least stability margin");
    const auto vertices = std::count_if(t.waypoints.begin(), t.waypoints.end(),
                                        [](const Waypoint& w) { return w.vertex; });
    for (const auto& [key, count] :
         {std::pair<const char*, std::size_t>{"waypoints", t.waypoints.size()},
          {"vertices", static_cast<std::size_t>(vertices)}}) {
      const json& v = r.member(sm, key, std::string("summary.") + key);
      if (!v.is_number_unsigned() || v.get<std::size_t>() != count)
        r.fail(std::string("summary.") + key,
               std::to_string(count) + (key == std::string("waypoints")
                                            ? " (the waypoints listed)"
                                            : " (the waypoints marked vertex)"),
               &v);
    }
    if (r.text(sm, "planner", "summary.planner") != t.planner) {
      const json got = sm["planner"];
      r.fail("summary.planner", "\"" + t.planner + "\" (the document's planner)", &got);
    }
  }
  return t;
}

Trajectory readTrajectoryJson(const std::string& path) {
  return parseTrajectoryJson(io::readTextFile(path, "trajectory file"), path);
}

}  // namespace cannula::planning

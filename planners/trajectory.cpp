/// \file
/// Trajectories: time parametrisation, export, import and re-validation (trajectory.hpp).

#include "cannula/planning/trajectory.hpp"

#include <algorithm>
#include <cerrno>
#include <charconv>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <limits>
#include <nlohmann/json.hpp>
#include <sstream>
#include <string>
#include <system_error>
#include <vector>

#include "cannula/error.hpp"
#include "cannula/io/atomic_file.hpp"
#include "cannula/kinematics/forward_kinematics.hpp"

namespace cannula::planning {

namespace {

using json = nlohmann::json;
using kinematics::Configuration;
using kinematics::JointVector;
using kinematics::RobotModel;
using kinematics::TubeVector;

constexpr const char* kFormat = "cannula-trajectory";
constexpr int kVersion = 1;
constexpr double kInf = std::numeric_limits<double>::infinity();

/// The speed and acceleration limit of joint j of the vector form (even: translation).
double speedLimit(const JointLimits& l, int j) {
  return j % 2 == 0 ? l.translation_speed : l.rotation_speed;
}
double accelerationLimit(const JointLimits& l, int j) {
  return j % 2 == 0 ? l.translation_acceleration : l.rotation_acceleration;
}

std::string shortest(double v) {
  char buffer[64];
  const auto [end, ec] = std::to_chars(buffer, buffer + sizeof buffer, v);
  return ec == std::errc() ? std::string(buffer, end) : std::string("nan");
}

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
};

double angleBetween(const Eigen::Matrix3d& a, const Eigen::Matrix3d& b) {
  return Eigen::AngleAxisd(a.transpose() * b).angle();
}

}  // namespace

void requireValid(const JointLimits& l) {
  const auto need = [](double v, const char* name) {
    if (!(std::isfinite(v) && v > 0.0)) {
      throw Error(std::string("joint limits: ") + name +
                  ": expected a finite positive number, got " + shortest(v));
    }
  };
  need(l.translation_speed, "translation_speed");
  need(l.translation_acceleration, "translation_acceleration");
  need(l.rotation_speed, "rotation_speed");
  need(l.rotation_acceleration, "rotation_acceleration");
}

// --- the segment profile ------------------------------------------------------------------------

SegmentProfile SegmentProfile::forStep(const JointVector& delta, const JointLimits& limits) {
  requireValid(limits);
  if (delta.size() % 2 != 0) {
    throw Error("segment step: expected an even number of joint entries, got " +
                std::to_string(delta.size()));
  }
  double rate = kInf, accel = kInf;
  for (int j = 0; j < delta.size(); ++j) {
    const double d = std::abs(delta[j]);
    if (!std::isfinite(d)) {
      throw Error("segment step: entry " + std::to_string(j) + ": expected a finite number, got " +
                  shortest(delta[j]));
    }
    if (d > 0.0) {
      rate = std::min(rate, speedLimit(limits, j) / d);
      accel = std::min(accel, accelerationLimit(limits, j) / d);
    }
  }
  SegmentProfile p;
  if (!std::isfinite(rate)) return p;  // zero-length segment
  p.acceleration = accel;
  if (rate * rate / accel <= 1.0) {  // trapezoid: the ramps cover V^2/A <= 1 of the segment
    p.peak_rate = rate;
    p.ramp_time = rate / accel;
    p.duration = 1.0 / rate + rate / accel;
  } else {  // triangle
    p.ramp_time = 1.0 / std::sqrt(accel);
    p.peak_rate = accel * p.ramp_time;
    p.duration = 2.0 * p.ramp_time;
  }
  return p;
}

double SegmentProfile::timeAt(double s) const {
  if (duration <= 0.0) return 0.0;
  s = std::clamp(s, 0.0, 1.0);
  const double ramp = 0.5 * acceleration * ramp_time * ramp_time;  // s covered by one ramp
  if (s <= ramp) return std::sqrt(2.0 * s / acceleration);
  if (s >= 1.0 - ramp) return duration - std::sqrt(2.0 * (1.0 - s) / acceleration);
  return ramp_time + (s - ramp) / peak_rate;
}

double SegmentProfile::parameterAt(double time) const {
  if (duration <= 0.0) return 1.0;
  time = std::clamp(time, 0.0, duration);
  const double ramp = 0.5 * acceleration * ramp_time * ramp_time;
  if (time <= ramp_time) return 0.5 * acceleration * time * time;
  if (time >= duration - ramp_time) {
    const double r = duration - time;
    return 1.0 - 0.5 * acceleration * r * r;
  }
  return ramp + peak_rate * (time - ramp_time);
}

// --- time parametrisation -----------------------------------------------------------------------

std::vector<std::string> jointNames(const RobotModel& model) {
  std::vector<std::string> names;
  for (int i = 0; i < model.tubeCount(); ++i) {
    std::string tube = model.tube(i).spec.name;
    if (tube.empty()) tube = "tube" + std::to_string(i);
    names.push_back(tube + ".translation");
    names.push_back(tube + ".rotation");
  }
  return names;
}

Trajectory timeParametrize(const RobotModel& model, const PathCheck& check,
                           const std::vector<Configuration>& vertices, const JointLimits& limits,
                           const TrajectoryOptions& options) {
  requireValid(limits);
  if (!check.valid()) {
    throw Error(std::string("path check: expected a valid path, got status ") +
                toString(check.status) + " (" + check.message + ")");
  }
  if (vertices.empty()) throw Error("path vertices: expected at least one, got none");
  if (check.checked.empty()) {
    throw Error("path check: expected recorded checked points, got none (record = false?)");
  }
  if (check.vertex_index.size() != vertices.size()) {
    throw Error("path check: vertex_index: expected " + std::to_string(vertices.size()) +
                " entries (one per vertex), got " + std::to_string(check.vertex_index.size()));
  }
  if (!(options.backbone_spacing >= 0.0) || !std::isfinite(options.backbone_spacing)) {
    throw Error("trajectory options: backbone_spacing: expected a finite number >= 0, got " +
                shortest(options.backbone_spacing));
  }
  for (std::size_t i = 0; i < check.checked.size(); ++i) {
    model.requireConfiguration(check.checked[i].q,
                               ("path check: checked[" + std::to_string(i) + "].q").c_str());
  }
  for (std::size_t k = 0; k < vertices.size(); ++k) {
    model.requireConfiguration(vertices[k], ("path vertex " + std::to_string(k)).c_str());
    const std::size_t idx = check.vertex_index[k];
    const bool in_order = idx < check.checked.size() &&
                          (k == 0 ? idx == 0 : idx > check.vertex_index[k - 1]) &&
                          (k + 1 < vertices.size() || idx == check.checked.size() - 1);
    if (!in_order) {
      throw Error("path check: vertex_index[" + std::to_string(k) +
                  "]: expected increasing indices from 0 to the last checked point, got " +
                  std::to_string(idx));
    }
    const double gap =
        (check.checked[idx].q.toVector() - vertices[k].toVector()).lpNorm<Eigen::Infinity>();
    if (!(gap <= 1e-9)) {
      throw Error("path check: vertex " + std::to_string(k) +
                  ": expected the checked point at vertex_index to be the vertex, got one " +
                  shortest(gap) + " away");
    }
  }

  Trajectory out;
  out.robot_name = model.name();
  out.joint_names = jointNames(model);
  out.limits = limits;
  const auto add = [&](const CheckedState& s, double time, bool vertex) {
    Waypoint w;
    w.time = time;
    w.vertex = vertex;
    w.q = s.q;
    w.psi = s.psi;
    w.tip = s.tip;
    w.clearance = s.clearance;
    w.stability_margin = s.stability_margin;
    out.waypoints.push_back(std::move(w));
  };
  add(check.checked.front(), 0.0, true);
  double start = 0.0;
  for (std::size_t k = 0; k + 1 < vertices.size(); ++k) {
    const std::size_t i0 = check.vertex_index[k], i1 = check.vertex_index[k + 1];
    const SegmentProfile profile =
        SegmentProfile::forStep(vertices[k + 1].toVector() - vertices[k].toVector(), limits);
    if (profile.duration <= 0.0) continue;  // zero-length: every point repeats the vertex
    double last_t = 0.0;
    for (std::size_t i = i0 + 1; i <= i1; ++i) {
      const double t = i == i1 ? 1.0 : check.checked[i].t;
      if (!(t >= last_t && t <= 1.0)) {
        throw Error("path check: checked[" + std::to_string(i) +
                    "].t: expected a motion parameter in [" + shortest(last_t) +
                    ", 1] (non-decreasing within segment " + std::to_string(k) + "), got " +
                    shortest(t));
      }
      last_t = t;
      const double time = i == i1 ? start + profile.duration : start + profile.timeAt(t);
      // Drop points whose time would repeat (t = 0, or rounding at the segment's end).
      while (!out.waypoints.empty() && out.waypoints.back().time >= time &&
             !out.waypoints.back().vertex) {
        out.waypoints.pop_back();
      }
      if (out.waypoints.back().time >= time) continue;
      add(check.checked[i], time, i == i1);
    }
    start += profile.duration;
  }
  out.duration = out.waypoints.back().time;
  out.min_clearance = kInf;
  out.min_margin = kInf;
  for (const Waypoint& w : out.waypoints) {
    if (!std::isnan(w.clearance)) out.min_clearance = std::min(out.min_clearance, w.clearance);
    out.min_margin = std::min(out.min_margin, w.stability_margin);
  }

  if (options.backbone_spacing > 0.0) {
    kinematics::KinematicsData data(model);
    for (std::size_t i = 0; i < out.waypoints.size(); ++i) {
      Waypoint& w = out.waypoints[i];
      data.psi = w.psi;
      data.has_solution = true;
      const kinematics::FkResult fk = kinematics::forwardKinematics(model, data, w.q);
      if (fk.status != kinematics::FkStatus::Ok) {
        throw Error("path check: checked state of waypoint " + std::to_string(i) +
                    ": expected a converged equilibrium, got " + kinematics::toString(fk.status) +
                    " (" + fk.message + ")");
      }
      for (const kinematics::BackbonePoint& b :
           kinematics::sampleBackbone(model, data, options.backbone_spacing)) {
        w.backbone.push_back(options.world_from_base * b.frame.translation());
      }
    }
  }
  return out;
}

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
  return j.dump(1) + "\n";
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
  } catch (const json::exception& e) {
    throw Error(source + ": expected a JSON document, got a parse error: " + e.what());
  }
  if (!j.is_object()) r.fail("the document", "a JSON object", &j);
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
  const json& points = r.array(j, "waypoints", "waypoints", 0, true);
  if (points.empty()) r.fail("waypoints", "at least one waypoint", &points);
  for (std::size_t k = 0; k < points.size(); ++k) {
    const std::string f = "waypoints[" + std::to_string(k) + "]";
    const json& p = points[k];
    if (!p.is_object()) r.fail(f, "an object", &p);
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
    r.fail(t.waypoints.front().vertex ? "waypoints[last].vertex" : "waypoints[0].vertex",
           "true (a trajectory starts and ends at a vertex, at rest)", nullptr);
  }
  t.duration = t.waypoints.back().time;
  t.min_clearance = kInf;
  t.min_margin = kInf;
  for (const Waypoint& w : t.waypoints) {
    t.min_clearance = std::min(t.min_clearance, w.clearance);
    t.min_margin = std::min(t.min_margin, w.stability_margin);
  }
  return t;
}

Trajectory readTrajectoryJson(const std::string& path) {
  std::error_code fs_error;
  if (std::filesystem::is_directory(path, fs_error)) {
    throw Error(path + ": cannot read the trajectory file: it is a directory");
  }
  std::ifstream in(path, std::ios::binary);
  if (!in) {
    const int err = errno;
    throw Error(path + ": cannot open the trajectory file: " +
                (err != 0 ? std::generic_category().message(err) : std::string("unknown error")));
  }
  std::ostringstream text;
  text << in.rdbuf();
  if (in.bad()) throw Error(path + ": cannot read the trajectory file");
  return parseTrajectoryJson(text.str(), path);
}

// --- validation ---------------------------------------------------------------------------------

const char* toString(TrajectoryStatus status) {
  switch (status) {
    case TrajectoryStatus::Valid:
      return "valid";
    case TrajectoryStatus::JointMismatch:
      return "joint_mismatch";
    case TrajectoryStatus::Malformed:
      return "malformed";
    case TrajectoryStatus::OutsideJointLimits:
      return "outside_joint_limits";
    case TrajectoryStatus::SpeedLimit:
      return "speed_limit";
    case TrajectoryStatus::AccelerationLimit:
      return "acceleration_limit";
    case TrajectoryStatus::InvalidMotion:
      return "invalid_motion";
    case TrajectoryStatus::StateMismatch:
      return "state_mismatch";
  }
  return "unknown";
}

TrajectoryCheck validateTrajectory(const environment::Scene& scene, const Trajectory& t,
                                   const ValidityOptions& options, const JointLimits& limits,
                                   const TrajectoryTolerances& tol) {
  requireValid(options);
  requireValid(limits);
  const RobotModel& model = scene.robot();
  const int n = model.tubeCount();
  TrajectoryCheck out;
  const auto refuse = [&](TrajectoryStatus status, int waypoint, const std::string& message) {
    out.status = status;
    out.waypoint = waypoint;
    out.message = waypoint >= 0 ? "waypoint " + std::to_string(waypoint) + ": " + message : message;
    return out;
  };

  // 1. Identity and shape.
  if (t.robot_name != model.name()) {
    return refuse(
        TrajectoryStatus::JointMismatch, -1,
        "robot: expected '" + model.name() + "' (the scene's), got '" + t.robot_name + "'");
  }
  const std::vector<std::string> names = jointNames(model);
  if (t.joint_names != names) {
    std::string expected, got;
    for (const std::string& s : names) expected += (expected.empty() ? "" : ",") + s;
    for (const std::string& s : t.joint_names) got += (got.empty() ? "" : ",") + s;
    return refuse(TrajectoryStatus::JointMismatch, -1,
                  "joint_names: expected [" + expected + "], got [" + got + "]");
  }
  if (t.waypoints.empty()) return refuse(TrajectoryStatus::Malformed, -1, "no waypoint");
  for (std::size_t k = 0; k < t.waypoints.size(); ++k) {
    const Waypoint& w = t.waypoints[k];
    const int kk = static_cast<int>(k);
    if (w.q.translation.size() != n || w.q.rotation.size() != n || w.psi.size() != n) {
      return refuse(TrajectoryStatus::Malformed, kk,
                    "expected " + std::to_string(n) + " translations, rotations and psi");
    }
    if (!w.q.toVector().allFinite() || !w.psi.allFinite() || !w.tip.matrix().allFinite() ||
        !std::isfinite(w.time)) {
      return refuse(TrajectoryStatus::Malformed, kk, "expected finite values");
    }
    if (k == 0 ? w.time != 0.0 : !(w.time > t.waypoints[k - 1].time)) {
      return refuse(TrajectoryStatus::Malformed, kk,
                    "time: expected " + std::string(k == 0 ? "0" : "a time after the previous") +
                        ", got " + shortest(w.time) + " s");
    }
  }

  // 2. Joint limits.
  for (std::size_t k = 0; k < t.waypoints.size(); ++k) {
    if (const kinematics::LimitCheck c = model.checkLimits(t.waypoints[k].q); !c.ok) {
      return refuse(TrajectoryStatus::OutsideJointLimits, static_cast<int>(k), c.message);
    }
  }

  // 3. Speeds and accelerations implied by the waypoints.
  const std::size_t m = t.waypoints.size();
  const int dof = 2 * n;
  const auto joint = [&](int j) { return names[static_cast<std::size_t>(j)]; };
  std::vector<JointVector> speed;  // mean speed over [k, k+1]
  for (std::size_t k = 0; k + 1 < m; ++k) {
    const double dt = t.waypoints[k + 1].time - t.waypoints[k].time;
    speed.push_back((t.waypoints[k + 1].q.toVector() - t.waypoints[k].q.toVector()) / dt);
  }
  for (std::size_t k = 0; k < speed.size(); ++k) {
    for (int j = 0; j < dof; ++j) {
      const double v = speedLimit(limits, j);
      if (std::abs(speed[k][j]) > v * (1.0 + tol.relative_rate)) {
        return refuse(TrajectoryStatus::SpeedLimit, static_cast<int>(k + 1),
                      joint(j) + ": mean speed " + shortest(std::abs(speed[k][j])) +
                          " from the previous waypoint, above the limit " + shortest(v) +
                          (j % 2 == 0 ? " m/s" : " rad/s"));
      }
    }
  }
  const auto unit = [](int j) {
    return j % 2 == 0 ? std::string(" m/s^2") : std::string(" rad/s^2");
  };
  for (std::size_t k = 0; k < speed.size(); ++k) {
    const double dt = t.waypoints[k + 1].time - t.waypoints[k].time;
    for (int j = 0; j < dof; ++j) {
      const double a = accelerationLimit(limits, j);
      // At rest at either end of the interval: |mean speed| <= a dt / 2.
      const bool rest_before = t.waypoints[k].vertex, rest_after = t.waypoints[k + 1].vertex;
      if ((rest_before || rest_after) &&
          std::abs(speed[k][j]) > 0.5 * a * dt * (1.0 + tol.relative_rate)) {
        const std::size_t at = rest_before ? k : k + 1;
        return refuse(TrajectoryStatus::AccelerationLimit, static_cast<int>(at),
                      joint(j) + ": reaching a mean speed of " + shortest(std::abs(speed[k][j])) +
                          " within " + shortest(dt) + " s of rest needs an acceleration of " +
                          shortest(2.0 * std::abs(speed[k][j]) / dt) + ", above the limit " +
                          shortest(a) + unit(j));
      }
      if (k + 1 < speed.size()) {
        const double dt2 = t.waypoints[k + 2].time - t.waypoints[k + 1].time;
        const double implied = std::abs(speed[k + 1][j] - speed[k][j]) / (0.5 * (dt + dt2));
        if (implied > a * (1.0 + tol.relative_rate)) {
          return refuse(TrajectoryStatus::AccelerationLimit, static_cast<int>(k + 1),
                        joint(j) + ": implied acceleration " + shortest(implied) +
                            ", above the limit " + shortest(a) + unit(j));
        }
      }
    }
  }

  // 4. The waypoints as a snap-free path.
  std::vector<Configuration> qs;
  qs.reserve(m);
  for (const Waypoint& w : t.waypoints) qs.push_back(w.q);
  MotionChecker checker(scene, options);
  out.path = checker.checkPath(qs, std::nullopt, true);
  if (!out.path.valid()) {
    const int at = out.path.status == MotionStatus::StartInvalid ? 0 : out.path.failed_segment + 1;
    return refuse(TrajectoryStatus::InvalidMotion, at,
                  std::string(toString(out.path.status)) + ": " + out.path.message);
  }

  // 5. The recorded states against the recomputed ones.
  for (std::size_t k = 0; k < m; ++k) {
    const Waypoint& w = t.waypoints[k];
    const CheckedState& s = out.path.checked[out.path.vertex_index[k]];
    const double dpsi = (w.psi - s.psi).lpNorm<Eigen::Infinity>();
    if (!(dpsi <= tol.psi)) {
      return refuse(TrajectoryStatus::StateMismatch, static_cast<int>(k),
                    "psi differs from the recomputed equilibrium by " + shortest(dpsi) + " rad");
    }
    const double dp = (w.tip.translation() - s.tip.translation()).norm();
    const double da = angleBetween(w.tip.rotation(), s.tip.rotation());
    if (!(dp <= tol.tip_position) || !(da <= tol.tip_angle)) {
      return refuse(TrajectoryStatus::StateMismatch, static_cast<int>(k),
                    "tip pose differs from the recomputed one by " + shortest(dp) + " m and " +
                        shortest(da) + " rad");
    }
  }
  return out;
}

}  // namespace cannula::planning

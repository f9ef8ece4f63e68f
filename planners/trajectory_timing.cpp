/// \file
/// Trajectories: time parametrisation (trajectory.hpp).

#include <algorithm>
#include <cmath>
#include <string>
#include <vector>

#include "cannula/error.hpp"
#include "cannula/kinematics/forward_kinematics.hpp"
#include "cannula/planning/trajectory.hpp"
#include "cannula/version.hpp"
#include "trajectory_detail.hpp"

namespace cannula::planning {

using detail::accelerationLimit;
using detail::kInf;
using detail::shortest;
using detail::speedLimit;
using kinematics::Configuration;
using kinematics::JointVector;
using kinematics::RobotModel;
using kinematics::TubeVector;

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

PlanRecord planRecord(const PlanRequest& request, const PlanResult& result) {
  PlanRecord r;
  r.target = request.target;
  r.seed = request.seed;
  r.planner = result.planner.empty() ? request.planner : result.planner;
  r.time = request.time;
  r.simplify = request.simplify;
  r.max_iterations = request.max_iterations;
  r.goal_attempts = request.max_iterations > 0 ? request.goal_attempts : 0;
  r.validity = request.validity;
  r.software = std::string("cannula ") + version();
  return r;
}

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

TrajectoryState trajectoryStateAt(const Trajectory& t, double time) {
  const std::vector<Waypoint>& w = t.waypoints;
  if (w.empty()) throw Error("trajectory: no waypoint");
  if (!(time >= 0.0 && time <= t.duration))
    throw Error("time: expected a time from 0 to the trajectory's duration " +
                shortest(t.duration) + " s, got " + shortest(time));
  const auto after = std::upper_bound(w.begin(), w.end(), time,
                                      [](double x, const Waypoint& p) { return x < p.time; });
  if (after == w.begin() || after == w.end()) {
    const Waypoint& end = after == w.begin() ? w.front() : w.back();
    return {end.q, end.psi};
  }
  const Waypoint& a = *(after - 1);
  const Waypoint& b = *after;
  const double u = (time - a.time) / (b.time - a.time);
  TrajectoryState s;
  s.q.translation = a.q.translation + u * (b.q.translation - a.q.translation);
  s.q.rotation = a.q.rotation + u * (b.q.rotation - a.q.rotation);
  s.psi = a.psi + u * (b.psi - a.psi);
  return s;
}

void requireTrajectoryOf(const Trajectory& t, const RobotModel& model, const std::string& source) {
  if (t.robot_name != model.name() || t.joint_names != jointNames(model))
    throw Error(source + ": robot: expected '" + model.name() +
                "' (the scene's) and its joints, got '" + t.robot_name + "'");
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
  if (options.backbone_spacing > 0.0 &&
      (!options.world_from_base || !options.world_from_base->matrix().allFinite()))
    throw Error(
        "trajectory options: world_from_base: expected the scene's world <- base pose "
        "(Scene::worldFromBase()) for the backbone points, got " +
        std::string(options.world_from_base ? "a pose with a NaN or infinity" : "none"));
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
      // A point inside the motion whose followed state is not its canonical one is no waypoint:
      // a trajectory's waypoints are re-checked as states reached from rest (validateTrajectory).
      // The motion between the points kept is the same straight segment.
      if (i != i1 && !check.checked[i].canonical) continue;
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
    out.backbone_spacing = options.backbone_spacing;
    const Eigen::Isometry3d& world_from_base = *options.world_from_base;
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
        w.backbone.push_back(world_from_base * b.frame.translation());
      }
    }
  }
  return out;
}

}  // namespace cannula::planning

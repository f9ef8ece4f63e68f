/// \file
/// Trajectories: re-validation of a trajectory against its scene (trajectory.hpp).

#include <algorithm>
#include <cmath>
#include <locale>
#include <sstream>
#include <string>
#include <vector>

#include "cannula/constants.hpp"
#include "cannula/error.hpp"
#include "cannula/io/file_digest.hpp"
#include "cannula/kinematics/forward_kinematics.hpp"
#include "cannula/kinematics/limit_messages.hpp"
#include "cannula/planning/diagnosis.hpp"
#include "cannula/planning/trajectory.hpp"
#include "trajectory_detail.hpp"

namespace cannula::planning {

namespace {

using detail::accelerationLimit;
using detail::kInf;
using detail::shortest;
using detail::speedLimit;
using kinematics::Configuration;
using kinematics::JointVector;
using kinematics::RobotModel;
using kinematics::TubeVector;

/// 6 significant digits: "0.001", "12.3457" (a rate just above its limit still reads above it
/// unless they agree to 6 digits, within the check's relative tolerance of 1e-6).
std::string sixDigits(double v) {
  std::ostringstream s;
  s.precision(6);
  s << v;
  return s.str();
}

double angleBetween(const Eigen::Matrix3d& a, const Eigen::Matrix3d& b) {
  return Eigen::AngleAxisd(a.transpose() * b).angle();
}

}  // namespace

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
    case TrajectoryStatus::TargetMissed:
      return "target_missed";
  }
  return "unknown";
}

ValidityOptions recordedValidity(const Trajectory& trajectory) {
  return trajectory.record ? trajectory.record->validity : ValidityOptions{};
}

std::vector<std::string> looserThanPlanDefaults(const Trajectory& t,
                                                const ValidityOptions& validity,
                                                const JointLimits& limits,
                                                const ValidationOverrides& o,
                                                const kinematics::MessageUnits& units) {
  std::vector<std::string> loose;
  const auto note = [&](const std::string& what, const std::string& value, const std::string& bound,
                        const std::string* option) {
    loose.push_back("the file's own " + what + " " + value + " is looser than plan's default " +
                    bound + ", and is what it is checked against" +
                    (option ? " (" + *option + " checks against another)"
                            : std::string(" (no option replaces the recorded target)")));
  };
  const auto length = [&](double metres) {
    return numberText(metres / units.metres_per_unit) + " " + units.length;
  };
  const auto deg = [](double radians) { return numberText(radians / kRadiansPerDegree) + " deg"; };
  const ValidityOptions plan_validity;
  const JointLimits plan_limits;
  if (!o.clearance && validity.clearance < plan_validity.clearance)
    note("clearance", length(validity.clearance), length(plan_validity.clearance),
         &o.clearance_name);
  if (!o.min_margin && validity.min_margin < plan_validity.min_margin)
    note("stability margin", numberText(validity.min_margin), numberText(plan_validity.min_margin),
         &o.min_margin_name);
  if (t.record) {
    const TipTarget plan_target;
    const TipTarget& target = t.record->target;
    if (target.tolerance > plan_target.tolerance)
      note("target tolerance", length(target.tolerance), length(plan_target.tolerance), nullptr);
    if (target.direction && target.angular_tolerance > plan_target.angular_tolerance)
      note("angular tolerance", deg(target.angular_tolerance), deg(plan_target.angular_tolerance),
           nullptr);
  }
  struct Limit {
    bool given;
    double file, plan;
    const char* what;
    bool rotation;
    const char* per;
    const std::string* option;
  };
  for (const Limit& l :
       {Limit{o.speed, limits.translation_speed, plan_limits.translation_speed, "speed limit",
              false, "/s", &o.speed_name},
        Limit{o.acceleration, limits.translation_acceleration, plan_limits.translation_acceleration,
              "acceleration limit", false, "/s^2", &o.acceleration_name},
        Limit{o.rotation_speed, limits.rotation_speed, plan_limits.rotation_speed,
              "rotation speed limit", true, "/s", &o.rotation_speed_name},
        Limit{o.rotation_acceleration, limits.rotation_acceleration,
              plan_limits.rotation_acceleration, "rotation acceleration limit", true, "/s^2",
              &o.rotation_acceleration_name}}) {
    const auto text = [&](double v) { return (l.rotation ? deg(v) : length(v)) + l.per; };
    if (!l.given && l.file > l.plan) note(l.what, text(l.file), text(l.plan), l.option);
  }
  return loose;
}

TrajectoryCheck validateTrajectory(const environment::Scene& scene, const Trajectory& t,
                                   const ValidityOptions& options, const JointLimits& limits,
                                   const TrajectoryTolerances& tol) {
  requireValid(options);
  requireValid(limits);
  const RobotModel& model = scene.robot();
  const int n = model.tubeCount();
  // Messages in the scene's units: lengths in its length unit, angles in degrees.
  const kinematics::MessageUnits units = messageUnits(scene);
  const auto length = [&](double metres) { return sixDigits(metres / units.metres_per_unit); };
  const auto degrees = [](double radians) { return sixDigits(radians / kRadiansPerDegree); };
  // A rate of joint j (even: translation) in the message units, with its unit: "2.5 mm/s".
  const auto rate = [&](int j, double si, const char* per) {
    return (j % 2 == 0 ? length(si) + " " + units.length : degrees(si) + " deg") + per;
  };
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
    // Backbone points are checked against their sampling (step 5): without it they cannot be.
    if (t.backbone_spacing > 0.0 ? w.backbone.empty() : !w.backbone.empty()) {
      return refuse(TrajectoryStatus::Malformed, kk,
                    t.backbone_spacing > 0.0
                        ? "backbone_m: expected the backbone points sampled at "
                          "backbone_spacing_m, got none"
                        : "backbone_m: points without backbone_spacing_m cannot be checked "
                          "against the recomputed backbone (a file written before the spacing "
                          "was recorded: plan it again with the backbone asked for)");
    }
    if (k == 0 ? w.time != 0.0 : !(w.time > t.waypoints[k - 1].time)) {
      return refuse(TrajectoryStatus::Malformed, kk,
                    "time: expected " + std::string(k == 0 ? "0" : "a time after the previous") +
                        ", got " + shortest(w.time) + " s");
    }
  }

  // 2. Joint limits.
  for (std::size_t k = 0; k < t.waypoints.size(); ++k) {
    if (const kinematics::LimitCheck c = kinematics::checkLimits(model, t.waypoints[k].q, units);
        !c.ok) {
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
                      joint(j) + ": mean speed " + rate(j, std::abs(speed[k][j]), "/s") +
                          " from the previous waypoint, above the limit " + rate(j, v, "/s"));
      }
    }
  }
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
                      joint(j) + ": reaching a mean speed of " +
                          rate(j, std::abs(speed[k][j]), "/s") + " within " + sixDigits(dt) +
                          " s of rest needs an acceleration of " +
                          rate(j, 2.0 * std::abs(speed[k][j]) / dt, "/s^2") + ", above the limit " +
                          rate(j, a, "/s^2"));
      }
      if (k + 1 < speed.size()) {
        const double dt2 = t.waypoints[k + 2].time - t.waypoints[k + 1].time;
        const double implied = std::abs(speed[k + 1][j] - speed[k][j]) / (0.5 * (dt + dt2));
        if (implied > a * (1.0 + tol.relative_rate)) {
          return refuse(TrajectoryStatus::AccelerationLimit, static_cast<int>(k + 1),
                        joint(j) + ": implied acceleration " + rate(j, implied, "/s^2") +
                            ", above the limit " + rate(j, a, "/s^2"));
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
    const std::size_t k = static_cast<std::size_t>(std::max(out.path.failed_segment, 0));
    if (out.path.status == MotionStatus::StartInvalid || k + 1 >= t.waypoints.size())
      return refuse(TrajectoryStatus::InvalidMotion, 0,
                    std::string(toString(out.path.status)) + ": " + out.path.message);
    // The failing motion by its waypoints and their times.
    std::ostringstream where;
    where.imbue(std::locale::classic());
    where << "between waypoints " << k << " (t = " << shortest(t.waypoints[k].time) << " s) and "
          << k + 1 << " (t = " << shortest(t.waypoints[k + 1].time) << " s): ";
    return refuse(
        TrajectoryStatus::InvalidMotion, static_cast<int>(k + 1),
        std::string(toString(out.path.status)) + ": " + where.str() + out.path.motion_message);
  }

  // 5. The recorded states against the recomputed ones.
  for (std::size_t k = 0; k < m; ++k) {
    const Waypoint& w = t.waypoints[k];
    const CheckedState& s = out.path.checked[out.path.vertex_index[k]];
    const double dpsi = (w.psi - s.psi).lpNorm<Eigen::Infinity>();
    if (!(dpsi <= tol.psi)) {
      return refuse(TrajectoryStatus::StateMismatch, static_cast<int>(k),
                    "psi differs from the recomputed equilibrium by " + degrees(dpsi) + " deg");
    }
    const double dp = (w.tip.translation() - s.tip.translation()).norm();
    const double da = angleBetween(w.tip.rotation(), s.tip.rotation());
    if (!(dp <= tol.tip_position) || !(da <= tol.tip_angle)) {
      return refuse(TrajectoryStatus::StateMismatch, static_cast<int>(k),
                    "tip pose differs from the recomputed one by " + length(dp) + " " +
                        units.length + " and " + degrees(da) + " deg");
    }
    // An infinite clearance (no obstacles) equals only an infinite one.
    const bool same_clearance = std::isinf(w.clearance) || std::isinf(s.clearance)
                                    ? w.clearance == s.clearance
                                    : std::abs(w.clearance - s.clearance) <= tol.clearance;
    if (!same_clearance) {
      const auto text = [&](double c) {
        return std::isfinite(c) ? length(c) + " " + units.length
                                : std::string("none (no obstacle)");
      };
      return refuse(TrajectoryStatus::StateMismatch, static_cast<int>(k),
                    "recorded clearance " + text(w.clearance) + " differs from the recomputed " +
                        text(s.clearance));
    }
    if (!(std::abs(w.stability_margin - s.stability_margin) <= tol.margin)) {
      std::ostringstream m;
      m.imbue(std::locale::classic());
      m << "recorded stability margin " << w.stability_margin << " differs from the recomputed "
        << s.stability_margin;
      return refuse(TrajectoryStatus::StateMismatch, static_cast<int>(k), m.str());
    }
    if (t.backbone_spacing > 0.0) {
      // The backbone sampled again as the trajectory's writer sampled it (timeParametrize):
      // the recomputed equilibrium, at the recorded spacing, in the scene's world frame.
      kinematics::KinematicsData data(model);
      data.psi = s.psi;
      data.has_solution = true;
      const kinematics::FkResult fk = kinematics::forwardKinematics(model, data, w.q);
      if (fk.status != kinematics::FkStatus::Ok) {
        return refuse(TrajectoryStatus::StateMismatch, static_cast<int>(k),
                      "the backbone cannot be recomputed: " + fk.message);
      }
      // The count first (cheap, in floating point): a tiny spacing with few recorded points is
      // refused without sampling a million frames.
      const double count = kinematics::backboneSampleCount(model, data, t.backbone_spacing);
      if (count != static_cast<double>(w.backbone.size())) {
        return refuse(TrajectoryStatus::StateMismatch, static_cast<int>(k),
                      "recorded backbone has " + std::to_string(w.backbone.size()) +
                          " points, the recomputed one sampled at the recorded spacing " +
                          numberText(count));
      }
      // sampleBackbone returns exactly backboneSampleCount points.
      std::vector<kinematics::BackbonePoint> points;
      try {
        points = kinematics::sampleBackbone(model, data, t.backbone_spacing);
      } catch (const Error& e) {
        return refuse(TrajectoryStatus::Malformed, static_cast<int>(k),
                      std::string("backbone_spacing_m: ") + e.what());
      }
      for (std::size_t b = 0; b < points.size(); ++b) {
        const double d =
            (w.backbone[b] - scene.worldFromBase() * points[b].frame.translation()).norm();
        if (!(d <= tol.tip_position)) {
          return refuse(TrajectoryStatus::StateMismatch, static_cast<int>(k),
                        "recorded backbone point " + std::to_string(b) +
                            " differs from the recomputed one by " + length(d) + " " +
                            units.length);
        }
      }
    }
  }

  // 6. The recorded target.
  if (t.record) {
    const TipTarget& target = t.record->target;
    const CheckedState& last = out.path.checked[out.path.vertex_index[m - 1]];
    const TipTargetError e = tipTargetError(target, last.tip);
    const int at = static_cast<int>(m - 1);
    if (!(e.position <= target.tolerance + tol.tip_position)) {
      return refuse(TrajectoryStatus::TargetMissed, at,
                    "the tip ends " + length(e.position) + " " + units.length +
                        " from the recorded target, beyond its tolerance of " +
                        length(target.tolerance) + " " + units.length);
    }
    if (!e.within(target, tol.tip_position, tol.tip_angle)) {
      return refuse(TrajectoryStatus::TargetMissed, at,
                    "the tip ends pointing " + degrees(e.angle) +
                        " deg off the recorded direction, beyond its tolerance of " +
                        degrees(target.angular_tolerance) + " deg");
    }
  }
  return out;
}

namespace {

bool isEnvironmentRole(const std::string& role) { return role.rfind("environment[", 0) == 0; }

const io::FileDigest* findRole(const std::vector<io::FileDigest>& files, const std::string& role) {
  for (const io::FileDigest& f : files)
    if (f.role == role) return &f;
  return nullptr;
}

}  // namespace

std::vector<std::string> recordedFileChanges(const Trajectory& t,
                                             const std::vector<io::FileDigest>& checked) {
  std::vector<std::string> out;
  if (!t.record) return out;
  const std::vector<io::FileDigest>& recorded = t.record->files;
  const auto differs = [](const io::FileDigest& f, const std::string& now) {
    return f.role + " " + f.path + ": the file differs from the one planned with (sha256 " +
           f.sha256 + ", now " + now + ")";
  };
  for (const io::FileDigest& f : recorded) {
    if (const io::FileDigest* now = findRole(checked, f.role)) {
      if (now->sha256 == f.sha256) continue;
      if (now->path == f.path)
        out.push_back(differs(f, now->sha256));
      else
        out.push_back(f.role + ": checked against " + now->path + " (sha256 " + now->sha256 +
                      "), planned with " + f.path + " (sha256 " + f.sha256 + ")");
      continue;
    }
    if (!checked.empty() && isEnvironmentRole(f.role)) {
      out.push_back(f.role + " " + f.path +
                    ": planned with this file, not in the scene checked against");
      continue;
    }
    std::string now;
    try {
      now = io::fileSha256(f.path);
    } catch (const Error&) {
      out.push_back(f.role + " " + f.path + ": cannot be read now (planned with sha256 " +
                    f.sha256 + ")");
      continue;
    }
    if (now != f.sha256) out.push_back(differs(f, now));
  }
  if (!recorded.empty())
    for (const io::FileDigest& f : checked)
      if (isEnvironmentRole(f.role) && findRole(recorded, f.role) == nullptr)
        out.push_back(f.role + " " + f.path +
                      ": in the scene checked against, not in the one planned with");
  return out;
}

}  // namespace cannula::planning

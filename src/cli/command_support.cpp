/// \file
/// What the robot-file subcommands share (command_support.hpp).

#include "command_support.hpp"

#include <iostream>
#include <string>
#include <utility>

#include "cannula/environment/plausibility.hpp"
#include "cannula/error.hpp"
#include "cannula/io/robot_file.hpp"
#include "cannula/kinematics/limit_messages.hpp"
#include "exit_codes.hpp"

namespace cannula::cli {

using json = nlohmann::json;
using kinematics::RobotModel;
using kinematics::TubeVector;

/// Loads and validates the robot file; throws cannula::Error naming the file.
LoadedRobot loadRobotFile(const std::string& path) {
  RobotModel model = io::loadRobot(path);
  const std::string unit = io::lengthUnitOf(path);
  LoadedRobot r{path, std::move(model), LengthScale::of(unit, path + ": length_unit")};
  warn(environment::robotWarnings(r.model, r.scale.unit, r.scale.metres, path));
  return r;
}

/// Throws cannula::Error unless the robot has two tubes under the transmission model (what the
/// two-tube closed forms and the landscape need).
void requireTwoTubeTransmission(const LoadedRobot& robot, const char* command) {
  const RobotModel& m = robot.model;
  if (m.tubeCount() != 2 || m.torsion() != kinematics::TorsionModel::Transmission) {
    throw Error(std::string(command) +
                ": expected a 2-tube robot with torsion: transmission, got " + robot.path +
                " with " + std::to_string(m.tubeCount()) +
                " tube(s) and torsion: " + kinematics::toString(m.torsion()));
  }
}

// --- output -------------------------------------------------------------------------------------

/// A position (m) in the file's unit.
json position(const Eigen::Vector3d& p, const LengthScale& scale) {
  return json::array({scale.fromMetres(p.x()), scale.fromMetres(p.y()), scale.fromMetres(p.z())});
}

/// A rotation matrix, row-major nested arrays.
json rotationMatrix(const Eigen::Matrix3d& r) {
  json rows = json::array();
  for (int i = 0; i < 3; ++i) rows.push_back(json::array({r(i, 0), r(i, 1), r(i, 2)}));
  return rows;
}

/// Angles (rad) in degrees.
json degrees(const TubeVector& radians) {
  json a = json::array();
  for (int i = 0; i < radians.size(); ++i) a.push_back(toDegrees(radians[i]));
  return a;
}

/// Lengths (m) in the file's unit.
json lengths(const TubeVector& metres, const LengthScale& scale) {
  json a = json::array();
  for (int i = 0; i < metres.size(); ++i) a.push_back(scale.fromMetres(metres[i]));
  return a;
}

/// Outer minus inner rotation (deg) of a two-tube robot, the relative rotation of the two-tube
/// closed forms. Null for any other number of tubes: with three or more, no one difference says
/// where a snap is (the middle tube may drive it), so only the rotations are given.
json relativeRotationDegrees(const TubeVector& rotation) {
  if (rotation.size() != 2) return nullptr;
  return toDegrees(rotation[0] - rotation[1]);
}

/// The snaps of a followed path.
json snapsJson(const std::vector<kinematics::SnapEvent>& snaps) {
  json a = json::array();
  for (const kinematics::SnapEvent& s : snaps) {
    a.push_back({{"t", s.t},
                 {"rotation_deg", degrees(s.at.rotation)},
                 {"relative_rotation_deg", relativeRotationDegrees(s.at.rotation)},
                 {"psi_before_deg", degrees(s.psi_before)},
                 {"psi_after_deg", degrees(s.psi_after)},
                 {"margin_before", number(s.margin_before)}});
  }
  return a;
}

/// The fields every command's JSON starts with.
json header(const char* command, const LoadedRobot& robot) {
  return {{"command", command},
          {"robot", robot.path},
          {"robot_name", robot.model.name()},
          {"length_unit", robot.scale.unit}};
}

/// A list for text output: "a, b, c" (values already in the printed unit).
std::string fmtList(const json& values) {
  std::string out;
  for (const json& v : values) {
    if (!out.empty()) out += ", ";
    out += v.is_number() ? fmt(v.get<double>()) : std::string("null");
  }
  return out;
}

/// Reports a configuration outside the joint limits: JSON on stdout, or a line on stderr.
int reportOutsideLimits(json j, const std::string& message, bool as_json) {
  j["status"] = "outside_joint_limits";
  j["message"] = message;
  if (as_json) {
    emit(j);
  } else {
    std::cerr << "cannula: outside the joint limits: " << message << '\n';
  }
  return kExitOutsideLimits;
}

/// Reports a solver failure: JSON on stdout, or a line on stderr.
int reportNotConverged(json j, const std::string& message, bool as_json) {
  j["status"] = "not_converged";
  j["message"] = message;
  if (as_json) {
    emit(j);
  } else {
    std::cerr << "cannula: not converged: " << message << '\n';
  }
  return kExitNotConverged;
}

int solveState(const kinematics::RobotModel& model, const kinematics::Configuration& q,
               const std::optional<kinematics::TubeVector>& psi, const LengthScale& scale,
               const json& j, bool as_json, kinematics::KinematicsData& data,
               kinematics::FkResult& fk, bool* snapped) {
  if (const kinematics::LimitCheck c = kinematics::checkLimits(model, q, messageUnits(scale));
      !c.ok)
    return reportOutsideLimits(j, c.message, as_json);
  if (psi) {
    data.psi = *psi;
    data.has_solution = true;
    fk = kinematics::forwardKinematics(model, data, q);
  } else {
    fk = kinematics::forwardKinematicsFromRest(model, data, q, snapped);
  }
  if (fk.status != kinematics::FkStatus::Ok) return reportNotConverged(j, fk.message, as_json);
  return kExitOk;
}

planning::ValidityOptions parseValidity(const std::string& clearance, const std::string& min_margin,
                                        const LengthScale& scale, planning::ValidityOptions v) {
  if (!clearance.empty()) {
    const Number c = parseFinite(clearance, "--clearance", "");
    if (c.value < 0.0) throw Error("--clearance: expected a number >= 0, got '" + c.text + "'");
    v.clearance = scale.toMetres(c.text, c.value);
  }
  if (!min_margin.empty()) {
    const Number m = parseFinite(min_margin, "--min-margin", "");
    if (m.value < 0.0 || m.value > 1.0) {
      throw Error("--min-margin: expected a number from 0 to 1, got '" + m.text + "'");
    }
    v.min_margin = m.value;
  }
  return v;
}

CLI::Option* addSceneStateOptions(CLI::App& sub, std::string& scene, std::string& trajectory,
                                  std::string& translation, std::string& rotation) {
  sub.add_option("--scene", scene, "scene file (YAML)")->required();
  CLI::Option* t =
      sub.add_option("--trajectory", trajectory, "trajectory file (JSON, from cannula plan)");
  CLI::Option* p = sub.add_option("--translation", translation,
                                  "translations, one per tube (the scene's length unit)")
                       ->excludes(t);
  CLI::Option* r = sub.add_option("--rotation", rotation, "rotations, one per tube (deg)")
                       ->needs(p)
                       ->excludes(t);
  p->needs(r);
  return t;
}

}  // namespace cannula::cli

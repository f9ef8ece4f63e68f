#pragma once
/// \file
/// What the robot-file subcommands (kinematics_commands.cpp, ik_command.cpp), `check`
/// (check_command.cpp) and `export` (export_command.cpp) share: the loaded robot file and the JSON
/// and text pieces of their output. Private to the command-line tool.

#include <CLI/CLI.hpp>
#include <Eigen/Core>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <vector>

#include "cannula/kinematics/forward_kinematics.hpp"
#include "cannula/kinematics/robot_model.hpp"
#include "cannula/kinematics/stability.hpp"
#include "cannula/planning/validity.hpp"
#include "cli_util.hpp"

namespace cannula::cli {

/// Help of the --robot option.
inline constexpr const char* kRobotHelp =
    "robot description file (YAML); its length_unit is the unit of lengths";
/// Help of the --json flag.
inline constexpr const char* kJsonHelp = "print one JSON object on stdout instead of text";

/// A loaded robot file: the model (SI) and the unit its lengths are written in.
struct LoadedRobot {
  std::string path;
  kinematics::RobotModel model;
  LengthScale scale;
};

/// Loads and validates the robot file; throws cannula::Error naming the file.
LoadedRobot loadRobotFile(const std::string& path);

/// Throws cannula::Error unless the robot has two tubes under the transmission model (what the
/// two-tube closed forms and the landscape need).
void requireTwoTubeTransmission(const LoadedRobot& robot, const char* command);

/// A position (m) in the file's unit.
nlohmann::json position(const Eigen::Vector3d& p, const LengthScale& scale);

/// A rotation matrix, row-major nested arrays.
nlohmann::json rotationMatrix(const Eigen::Matrix3d& r);

/// Angles (rad) in degrees.
nlohmann::json degrees(const kinematics::TubeVector& radians);

/// Lengths (m) in the file's unit.
nlohmann::json lengths(const kinematics::TubeVector& metres, const LengthScale& scale);

/// Outer minus inner rotation (deg) of a two-tube robot, the relative rotation of the two-tube
/// closed forms; null for any other number of tubes.
nlohmann::json relativeRotationDegrees(const kinematics::TubeVector& rotation);

/// The snaps of a followed path.
nlohmann::json snapsJson(const std::vector<kinematics::SnapEvent>& snaps);

/// The fields every command's JSON starts with.
nlohmann::json header(const char* command, const LoadedRobot& robot);

/// A list for text output: "a, b, c" (values already in the printed unit).
std::string fmtList(const nlohmann::json& values);

/// Reports a configuration outside the joint limits: JSON on stdout, or a line on stderr.
/// Returns kExitOutsideLimits.
int reportOutsideLimits(nlohmann::json j, const std::string& message, bool as_json);

/// Reports a solver failure: JSON on stdout, or a line on stderr. Returns kExitNotConverged.
int reportNotConverged(nlohmann::json j, const std::string& message, bool as_json);

/// The state at `q` that check and export report: q inside the joint limits (the message in
/// `scale`'s units), equilibrium angles `psi` (nullopt: turned from rest, as fk does, and
/// `snapped` set when the turn snaps), and the forward kinematics on `data`. Returns kExitOk
/// with `data` and `fk` filled, or the code of the report it printed to `j`'s command
/// (outside the joint limits, not converged).
int solveState(const kinematics::RobotModel& model, const kinematics::Configuration& q,
               const std::optional<kinematics::TubeVector>& psi, const LengthScale& scale,
               const nlohmann::json& j, bool as_json, kinematics::KinematicsData& data,
               kinematics::FkResult& fk, bool* snapped = nullptr);

/// The validity options from --clearance (the scene's length unit, >= 0) and --min-margin
/// (0 to 1) over `v` (plan's defaults unless given): what is given replaces it. Throws
/// cannula::Error naming the option.
planning::ValidityOptions parseValidity(const std::string& clearance, const std::string& min_margin,
                                        const LengthScale& scale, planning::ValidityOptions v = {});

/// The options naming the state `export` and `view` show: --scene (required), --trajectory, and
/// --translation with --rotation (both or neither, not with --trajectory), into the given
/// strings. Returns the --trajectory option (for the options that need it).
CLI::Option* addSceneStateOptions(CLI::App& sub, std::string& scene, std::string& trajectory,
                                  std::string& translation, std::string& rotation);

}  // namespace cannula::cli

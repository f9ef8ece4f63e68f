/// \file
/// The subcommands of the `cannula` tool (see commands.hpp for units, output and exit codes).

#include "commands.hpp"

#include <unistd.h>

#include <cerrno>
#include <charconv>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <limits>
#include <locale>
#include <memory>
#include <nlohmann/json.hpp>
#include <optional>
#include <sstream>
#include <string>
#include <string_view>
#include <system_error>
#include <utility>
#include <vector>

#include "cannula/environment/scene.hpp"
#include "cannula/error.hpp"
#include "cannula/io/ik_targets.hpp"
#include "cannula/io/robot_file.hpp"
#include "cannula/kinematics/forward_kinematics.hpp"
#include "cannula/kinematics/inverse_kinematics.hpp"
#include "cannula/kinematics/stability.hpp"
#include "cli_util.hpp"

namespace cannula::cli {

namespace {

using json = nlohmann::json;
using kinematics::Configuration;
using kinematics::RobotModel;
using kinematics::TubeVector;

// --- the robot ----------------------------------------------------------------------------------

/// A loaded robot file: the model (SI) and the unit its lengths are written in.
struct LoadedRobot {
  std::string path;
  RobotModel model;
  LengthScale scale;
};

/// Loads and validates the robot file; throws cannula::Error naming the file.
LoadedRobot loadRobotFile(const std::string& path) {
  RobotModel model = io::loadRobot(path);
  const std::string unit = io::lengthUnitOf(path);
  return LoadedRobot{path, std::move(model), LengthScale::of(unit, path + ": length_unit")};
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

/// Outermost minus innermost rotation (deg; for two tubes: outer tube minus inner), the
/// relative rotation of the two-tube closed forms. Null for a single tube.
json relativeRotationDegrees(const TubeVector& rotation) {
  if (rotation.size() < 2) return nullptr;
  return toDegrees(rotation[0] - rotation[rotation.size() - 1]);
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

// --- fk -----------------------------------------------------------------------------------------

struct FkArgs {
  std::string robot, translation, rotation, from_rotation, from_psi, backbone_spacing;
  bool json = false;
  CLI::Option* from_rotation_opt = nullptr;
  CLI::Option* from_psi_opt = nullptr;
  CLI::Option* backbone_opt = nullptr;
};

/// `cannula fk`: the state reached by turning from rest (or from a given previous state) to the
/// asked configuration, and its shape.
int runFk(const FkArgs& a) {
  const LoadedRobot robot = loadRobotFile(a.robot);
  const RobotModel& model = robot.model;
  const LengthScale& scale = robot.scale;
  const int n = model.tubeCount();

  Configuration q;
  q.translation = parseLengths(a.translation, "--translation", n, scale);
  q.rotation = parseAngles(a.rotation, "--rotation", n);
  std::optional<Configuration> from;
  if (a.from_rotation_opt->count() > 0) {
    from = Configuration{q.translation, parseAngles(a.from_rotation, "--from-rotation", n)};
  }
  std::optional<TubeVector> from_psi;
  if (a.from_psi_opt->count() > 0) from_psi = parseAngles(a.from_psi, "--from-psi", n);
  std::optional<double> spacing;
  if (a.backbone_opt->count() > 0) {
    const Number s = parsePositive(a.backbone_spacing, "--backbone-spacing");
    spacing = scale.toMetres(s.text, s.value);
  }

  json j = header("fk", robot);
  j["configuration"] = {{"translation", lengths(q.translation, scale)},
                        {"rotation_deg", degrees(q.rotation)}};
  if (const kinematics::LimitCheck c = model.checkLimits(q); !c.ok) {
    return reportOutsideLimits(j, c.message, a.json);
  }
  Configuration start = from ? *from : q;
  if (!from) start.rotation.setZero();
  if (const kinematics::LimitCheck c = model.checkLimits(start); !c.ok) {
    return reportOutsideLimits(
        j,
        (from ? std::string("--from-rotation: ")
              : std::string("the untwisted start (every rotation 0) from which fk turns: ")) +
            c.message,
        a.json);
  }

  const kinematics::PathResult path =
      from ? kinematics::followPath(model, *from, from_psi, q) : kinematics::turnFromRest(model, q);
  j["snapped"] = !path.snaps.empty();
  j["snaps"] = snapsJson(path.snaps);
  if (path.status == kinematics::PathStatus::OutsideJointLimits) {
    return reportOutsideLimits(j, path.message, a.json);
  }
  if (path.status == kinematics::PathStatus::NotConverged) {
    return reportNotConverged(j, path.message, a.json);
  }

  kinematics::KinematicsData data(model);
  data.psi = path.final_psi;
  data.has_solution = true;
  const kinematics::FkResult fk = kinematics::forwardKinematics(model, data, q);

  j["status"] = kinematics::toString(fk.status);
  if (!fk.message.empty()) j["message"] = fk.message;
  j["tip"] = {{"position", position(fk.tip.translation(), scale)},
              {"rotation", rotationMatrix(fk.tip.linear())}};
  j["psi_deg"] = degrees(fk.psi);
  j["stability_margin"] = number(fk.stability_margin);
  j["stable"] = fk.stable;
  j["iterations"] = fk.iterations;
  j["torsion"] = kinematics::toString(model.torsion());
  if (model.torsion() == kinematics::TorsionModel::Cosserat &&
      fk.status == kinematics::FkStatus::Ok)
    j["integration_error"] = scale.fromMetres(kinematics::cosseratErrorEstimate(model, q, fk.psi));

  const std::vector<kinematics::ArcParameters> arcs = kinematics::arcParameters(model, data);
  json links = json::array();
  for (std::size_t k = 0; k < data.links.size() && k < arcs.size(); ++k) {
    const kinematics::Link& link = data.links[k];
    json present = json::array();
    for (int i = 0; i < n; ++i) {
      if (link.present & (1u << i)) present.push_back(model.tube(i).spec.name);
    }
    links.push_back({{"s_begin", scale.fromMetres(link.s_begin)},
                     {"length", scale.fromMetres(link.length)},
                     {"curvature", scale.curvatureFromSi(arcs[k].curvature)},
                     {"bending_plane_deg", toDegrees(arcs[k].bending_plane)},
                     {"tubes", present}});
  }
  j["links"] = links;
  if (spacing) {
    json backbone = json::array();
    for (const kinematics::BackbonePoint& p : kinematics::sampleBackbone(model, data, *spacing)) {
      backbone.push_back(
          {{"s", scale.fromMetres(p.s)}, {"position", position(p.frame.translation(), scale)}});
    }
    j["backbone"] = backbone;
  }

  const int code = fk.status == kinematics::FkStatus::NotConverged ? kExitNotConverged : kExitOk;
  if (a.json) {
    emit(j);
    return code;
  }
  std::cout << "status: " << j["status"].get<std::string>() << '\n';
  if (!fk.message.empty()) std::cout << "message: " << fk.message << '\n';
  std::cout << "tip position (" << scale.unit << "): " << fmtList(j["tip"]["position"]) << '\n'
            << "psi (deg): " << fmtList(j["psi_deg"]) << '\n'
            << "stability margin: " << fmt(fk.stability_margin)
            << (fk.stable ? " (stable)" : " (unstable)") << '\n'
            << "snaps on the way: " << path.snaps.size();
  if (!path.snaps.empty()) {
    std::cout << " (first at rotation " << fmtList(degrees(path.snaps.front().at.rotation))
              << " deg)";
  }
  std::cout << '\n';
  if (spacing) std::cout << "backbone points: " << j["backbone"].size() << '\n';
  return code;
}

// --- sweep --------------------------------------------------------------------------------------

struct SweepArgs {
  std::string robot, translation, rotation_from, rotation_to, steps;
  bool json = false;
};

/// `cannula sweep`: follows the minimum from the untwisted state at rotation-from to
/// rotation-to at fixed translations and lists the snaps.
int runSweep(const SweepArgs& a) {
  const LoadedRobot robot = loadRobotFile(a.robot);
  const RobotModel& model = robot.model;
  const LengthScale& scale = robot.scale;
  const int n = model.tubeCount();

  const TubeVector translation = parseLengths(a.translation, "--translation", n, scale);
  const Configuration q0{translation, parseAngles(a.rotation_from, "--rotation-from", n)};
  const Configuration q1{translation, parseAngles(a.rotation_to, "--rotation-to", n)};
  const int steps = parseInteger(a.steps, "--steps", 1, 100000);

  json j = header("sweep", robot);
  j["translation"] = lengths(translation, scale);
  j["rotation_from_deg"] = degrees(q0.rotation);
  j["rotation_to_deg"] = degrees(q1.rotation);
  j["steps"] = steps;
  if (const kinematics::LimitCheck c = model.checkLimits(q0); !c.ok) {
    return reportOutsideLimits(j, "start (--translation, --rotation-from): " + c.message, a.json);
  }
  if (const kinematics::LimitCheck c = model.checkLimits(q1); !c.ok) {
    return reportOutsideLimits(j, "end (--translation, --rotation-to): " + c.message, a.json);
  }

  kinematics::PathFollowOptions options;
  options.samples = steps;
  const kinematics::PathResult path = kinematics::followPath(model, q0, std::nullopt, q1, options);
  j["snaps"] = snapsJson(path.snaps);
  j["snap_count"] = path.snaps.size();

  kinematics::KinematicsData data(model);
  json samples = json::array();
  for (const kinematics::PathSample& s : path.samples) {
    kinematics::solveAt(model, data, s.q, s.psi);  // at the sample's equilibrium: no iteration
    const Eigen::Isometry3d tip = kinematics::computeShape(model, data, s.psi);
    samples.push_back({{"t", s.t},
                       {"rotation_deg", degrees(s.q.rotation)},
                       {"psi_deg", degrees(s.psi)},
                       {"stability_margin", number(s.stability_margin)},
                       {"tip", {{"position", position(tip.translation(), scale)}}}});
  }
  j["samples"] = samples;
  if (path.status == kinematics::PathStatus::OutsideJointLimits) {
    return reportOutsideLimits(j, path.message, a.json);
  }
  if (path.status == kinematics::PathStatus::NotConverged) {
    return reportNotConverged(j, path.message, a.json);
  }
  j["status"] = "ok";
  j["final_psi_deg"] = degrees(path.final_psi);
  if (a.json) {
    emit(j);
    return kExitOk;
  }
  std::cout << "status: ok\n"
            << "followed " << steps << " steps from rotation " << fmtList(j["rotation_from_deg"])
            << " deg to " << fmtList(j["rotation_to_deg"]) << " deg\n"
            << "snaps: " << path.snaps.size() << '\n';
  for (const json& s : j["snaps"]) {
    std::cout << "  at rotation " << fmtList(s["rotation_deg"]) << " deg";
    if (s["relative_rotation_deg"].is_number()) {
      std::cout << " (relative " << fmt(s["relative_rotation_deg"].get<double>()) << " deg)";
    }
    std::cout << ": psi " << fmtList(s["psi_before_deg"]) << " -> " << fmtList(s["psi_after_deg"])
              << " deg\n";
  }
  std::cout << "final psi (deg): " << fmtList(j["final_psi_deg"]) << '\n';
  return kExitOk;
}

// --- bifurcation --------------------------------------------------------------------------------

struct BifurcationArgs {
  std::string robot, translation;
  bool json = false;
};

/// `cannula bifurcation`: the two-tube closed forms at the given translations.
int runBifurcation(const BifurcationArgs& a) {
  const LoadedRobot robot = loadRobotFile(a.robot);
  requireTwoTubeTransmission(robot, "bifurcation");
  const RobotModel& model = robot.model;
  const LengthScale& scale = robot.scale;
  Configuration q;
  q.translation = parseLengths(a.translation, "--translation", 2, scale);
  q.rotation = TubeVector::Zero(2);

  json j = header("bifurcation", robot);
  j["translation"] = lengths(q.translation, scale);
  if (const kinematics::LimitCheck c = model.checkLimits(q); !c.ok) {
    return reportOutsideLimits(j, c.message, a.json);
  }
  const kinematics::TwoTubeBifurcation b = kinematics::twoTubeBifurcation(model, q);
  j["status"] = "ok";
  j["interaction_weight"] = number(b.interaction_weight);
  j["curved_overlap"] = number(b.curved_overlap);
  j["lambda"] = number(b.lambda);
  j["beta"] = number(b.beta);
  j["cessation_overlap"] = number(b.cessation_overlap);
  j["snap_relative_rotation_deg"] =
      b.snap_relative_rotation ? json(toDegrees(*b.snap_relative_rotation)) : json(nullptr);
  j["snap_relative_angle_deg"] =
      b.snap_relative_angle ? json(toDegrees(*b.snap_relative_angle)) : json(nullptr);
  j["units"] = {{"interaction_weight", "N m/rad"},
                {"curved_overlap", "m"},
                {"lambda", "1"},
                {"beta", "1/m"},
                {"cessation_overlap", "m"},
                {"snap_relative_rotation_deg", "deg"},
                {"snap_relative_angle_deg", "deg"}};
  if (a.json) {
    emit(j);
    return kExitOk;
  }
  std::cout << "lambda: " << fmt(b.lambda) << '\n'
            << "beta (1/m): " << fmt(b.beta) << '\n'
            << "curved overlap: " << fmt(scale.fromMetres(b.curved_overlap)) << ' ' << scale.unit
            << '\n'
            << "cessation overlap: " << fmt(scale.fromMetres(b.cessation_overlap)) << ' '
            << scale.unit << '\n'
            << "interaction weight (N m/rad): " << fmt(b.interaction_weight) << '\n'
            << "snap at relative rotation (outer minus inner): "
            << (b.snap_relative_rotation ? fmt(toDegrees(*b.snap_relative_rotation)) + " deg"
                                         : std::string("none (lambda <= 1)"))
            << '\n';
  return kExitOk;
}

// --- landscape ----------------------------------------------------------------------------------

struct LandscapeArgs {
  std::string robot, translation, rotation, grid, range_deg = "180", out;
  bool json = false;
};

/// Appends the shortest round-trip decimal form of v.
void appendNumber(std::string& line, double v) {
  char buffer[64];
  const auto [end, ec] = std::to_chars(buffer, buffer + sizeof buffer, v);
  line.append(buffer, ec == std::errc() ? end : buffer);
}

/// Writes the landscape as CSV (psi1_deg,psi2_deg,energy_J; one row per grid point, psi1
/// outer) to `path` atomically: into `path`.tmp-<pid> in the same directory, then renamed over
/// `path`. On failure the temporary file is removed and cannula::Error names the file.
void writeLandscapeCsv(const std::string& path, const kinematics::EnergyLandscape& landscape) {
  const std::string tmp = path + ".tmp-" + std::to_string(static_cast<long>(::getpid()));
  auto fail = [&](const std::string& what, int err) {
    std::remove(tmp.c_str());
    throw Error("--out: " + what + (err != 0 ? ": " + std::generic_category().message(err) : ""));
  };
  try {
    std::ofstream f(tmp, std::ios::binary | std::ios::trunc);
    if (!f) fail("cannot create '" + tmp + "'", errno);
    f << "psi1_deg,psi2_deg,energy_J\n";
    const std::size_t g2 = landscape.psi2.size();
    std::string line;
    for (std::size_t ia = 0; ia < landscape.psi1.size() && f; ++ia) {
      for (std::size_t ib = 0; ib < g2; ++ib) {
        line.clear();
        appendNumber(line, toDegrees(landscape.psi1[ia]));
        line += ',';
        appendNumber(line, toDegrees(landscape.psi2[ib]));
        line += ',';
        appendNumber(line, landscape.energy[ia * g2 + ib]);
        line += '\n';
        f.write(line.data(), static_cast<std::streamsize>(line.size()));
      }
    }
    f.close();
    if (f.fail()) fail("cannot write '" + tmp + "'", errno);
  } catch (const Error&) {
    throw;
  } catch (...) {
    std::remove(tmp.c_str());
    throw;
  }
  if (std::rename(tmp.c_str(), path.c_str()) != 0) {
    fail("cannot rename '" + tmp + "' to '" + path + "'", errno);
  }
}

/// `cannula landscape`: the two-tube energy on a grid, written to CSV, and its minima.
int runLandscape(const LandscapeArgs& a) {
  const LoadedRobot robot = loadRobotFile(a.robot);
  requireTwoTubeTransmission(robot, "landscape");
  const RobotModel& model = robot.model;
  const LengthScale& scale = robot.scale;
  Configuration q;
  q.translation = parseLengths(a.translation, "--translation", 2, scale);
  q.rotation = parseAngles(a.rotation, "--rotation", 2);
  const int grid = parseInteger(a.grid, "--grid", 3, 2001);
  const double half_range_deg = parsePositive(a.range_deg, "--range-deg").value;
  if (trim(a.out).empty()) throw Error("--out: expected a file name, got an empty one");
  if (std::error_code ec; std::filesystem::is_directory(a.out, ec)) {
    throw Error("--out: expected a file name, got the directory '" + a.out + "'");
  }

  json j = header("landscape", robot);
  j["translation"] = lengths(q.translation, scale);
  j["rotation_deg"] = degrees(q.rotation);
  j["grid"] = grid;
  j["range_deg"] = half_range_deg;
  if (const kinematics::LimitCheck c = model.checkLimits(q); !c.ok) {
    return reportOutsideLimits(j, c.message, a.json);
  }
  const kinematics::EnergyLandscape landscape =
      kinematics::energyLandscape(model, q, grid, toRadians(half_range_deg));
  writeLandscapeCsv(a.out, landscape);

  json minima = json::array();
  for (const kinematics::LandscapeMinimum& m : landscape.minima) {
    minima.push_back({{"psi_deg", json::array({toDegrees(m.psi.x()), toDegrees(m.psi.y())})},
                      {"energy_J", number(m.energy)},
                      {"stability_margin", number(m.stability_margin)}});
  }
  j["status"] = "ok";
  j["out"] = a.out;
  j["rows"] = landscape.energy.size();
  j["minima"] = minima;
  j["minimum_count"] = landscape.minima.size();
  if (a.json) {
    emit(j);
    return kExitOk;
  }
  std::cout << "wrote " << a.out << " (" << landscape.energy.size() << " rows)\n"
            << "minima: " << landscape.minima.size() << '\n';
  for (const json& m : minima) {
    std::cout << "  psi " << fmtList(m["psi_deg"]) << " deg, energy "
              << fmt(m["energy_J"].get<double>()) << " J, stability margin "
              << fmt(m["stability_margin"].get<double>()) << '\n';
  }
  return kExitOk;
}

// --- ik -----------------------------------------------------------------------------------------

struct IkArgs {
  std::string robot, target, targets, direction, seed_translation, seed_rotation, tolerance,
      direction_tolerance_deg, time_budget_ms, jacobian = "analytic", rng_seed;
  bool json = false;
  CLI::Option* target_opt = nullptr;
  CLI::Option* targets_opt = nullptr;
  CLI::Option* direction_opt = nullptr;
  CLI::Option* seed_translation_opt = nullptr;
  CLI::Option* seed_rotation_opt = nullptr;
  CLI::Option* tolerance_opt = nullptr;
  CLI::Option* direction_tolerance_opt = nullptr;
  CLI::Option* time_budget_opt = nullptr;
  CLI::Option* rng_seed_opt = nullptr;
};

/// Numbers as written, joined back for messages ("1,0,0").
std::string joinTexts(const std::vector<Number>& numbers) {
  std::string s;
  for (const Number& n : numbers) s += (s.empty() ? "" : ",") + n.text;
  return s;
}

/// One IK query as the command line or a CSV row gave it: a target, or why there is none
/// (row 0 for --target).
using IkQuery = io::IkTargetRow;

/// An invalid-input result with `message` (nothing was solved).
kinematics::IkResult invalidResult(const std::string& message) {
  kinematics::IkResult r;
  r.status = kinematics::IkStatus::InvalidInput;
  r.message = message;
  return r;
}

/// The JSON of one IK result. For invalid input every computed quantity is null.
json ikResultJson(const kinematics::IkResult& r, const std::optional<kinematics::IkTarget>& target,
                  const LengthScale& scale) {
  json j;
  j["status"] = kinematics::toString(r.status);
  j["message"] = r.message;
  j["length_unit"] = scale.unit;
  if (target) {
    j["target"] = {{"position", position(target->position, scale)},
                   {"direction", target->direction
                                     ? json::array({target->direction->x(), target->direction->y(),
                                                    target->direction->z()})
                                     : json(nullptr)}};
  } else {
    j["target"] = nullptr;
  }
  const bool solved = r.status != kinematics::IkStatus::InvalidInput;
  j["translation"] = solved ? lengths(r.q.translation, scale) : json(nullptr);
  j["rotation_deg"] = solved ? degrees(r.q.rotation) : json(nullptr);
  j["psi_deg"] = solved ? degrees(r.psi) : json(nullptr);
  j["tip"] = solved ? json{{"position", position(r.tip.translation(), scale)},
                           {"rotation", rotationMatrix(r.tip.linear())}}
                    : json(nullptr);
  j["position_error"] = solved ? number(scale.fromMetres(r.position_error)) : json(nullptr);
  j["direction_error_deg"] =
      solved && target && target->direction ? number(toDegrees(r.direction_error)) : json(nullptr);
  j["iterations"] = r.iterations;
  j["restarts"] = r.restarts;
  j["time_us"] = number(r.time * 1e6);
  return j;
}

/// The exit code of one result.
int ikExitCode(const kinematics::IkResult& r) {
  switch (r.status) {
    case kinematics::IkStatus::Converged:
      return kExitOk;
    case kinematics::IkStatus::NotConverged:
      return kExitNotConverged;
    case kinematics::IkStatus::InvalidInput:
      break;
  }
  return kExitUsage;
}

/// The --targets file as queries, in file order (io::readIkTargets). Throws cannula::Error
/// naming the file when it cannot be read or its header is not `x,y,z` or `x,y,z,dx,dy,dz`; a
/// malformed data row is a query with an error, not an exception.
std::vector<IkQuery> readTargetsCsv(const std::string& path, const LengthScale& scale) {
  return io::readIkTargets(path, scale, "--targets");
}

/// Text summary of one result (without --json).
void printIkText(const json& j, const kinematics::IkResult& r, const LengthScale& scale) {
  std::cout << "status: " << j["status"].get<std::string>() << '\n';
  if (!r.message.empty()) std::cout << "message: " << r.message << '\n';
  if (r.status == kinematics::IkStatus::InvalidInput) return;
  std::cout << "translation (" << scale.unit << "): " << fmtList(j["translation"]) << '\n'
            << "rotation (deg): " << fmtList(j["rotation_deg"]) << '\n'
            << "psi (deg): " << fmtList(j["psi_deg"]) << '\n'
            << "tip position (" << scale.unit << "): " << fmtList(j["tip"]["position"]) << '\n'
            << "position error (" << scale.unit << "): " << fmt(scale.fromMetres(r.position_error))
            << '\n';
  if (j["direction_error_deg"].is_number()) {
    std::cout << "direction error (deg): " << fmt(j["direction_error_deg"].get<double>()) << '\n';
  }
  std::cout << "iterations: " << r.iterations << ", restarts: " << r.restarts
            << ", time: " << fmt(r.time * 1e6) << " us\n";
}

/// `cannula ik`: joint values reaching a tip target (--target) or each row of a CSV file
/// (--targets), from the seed along a straight joint motion without a snap.
int runIk(const IkArgs& a) {
  const LoadedRobot robot = loadRobotFile(a.robot);
  const RobotModel& model = robot.model;
  const LengthScale& scale = robot.scale;
  const int n = model.tubeCount();

  const bool single = a.target_opt->count() > 0;
  if (single == (a.targets_opt->count() > 0)) {
    throw Error("--target, --targets: expected exactly one of them, got " +
                std::string(single ? "both" : "neither"));
  }

  // The queries (parse errors of --target and --direction are usage errors).
  std::vector<IkQuery> queries;
  if (single) {
    IkQuery q;
    kinematics::IkTarget target;
    const std::vector<Number> p = parseList(a.target, "--target", 3, "coordinate");
    for (int k = 0; k < 3; ++k) {
      target.position[k] =
          scale.toMetres(p[static_cast<std::size_t>(k)].text, p[static_cast<std::size_t>(k)].value);
    }
    if (a.direction_opt->count() > 0) {
      const std::vector<Number> d = parseList(a.direction, "--direction", 3, "coordinate");
      target.direction =
          io::normalisedDirection(Eigen::Vector3d(d[0].value, d[1].value, d[2].value));
      if (!target.direction) {
        q.error = "--direction: expected a non-zero vector, got '" + joinTexts(d) + "'";
      }
    }
    if (q.error.empty()) q.target = target;
    queries.push_back(std::move(q));
  }

  // The seed: the robot's current configuration, in the state turned from rest.
  const bool has_seed_translation = a.seed_translation_opt->count() > 0;
  const bool has_seed_rotation = a.seed_rotation_opt->count() > 0;
  if (has_seed_translation != has_seed_rotation) {
    throw Error(std::string("--seed-translation, --seed-rotation: expected both or neither, got "
                            "only ") +
                (has_seed_translation ? "--seed-translation" : "--seed-rotation"));
  }
  Configuration seed;
  if (has_seed_translation) {
    seed.translation = parseLengths(a.seed_translation, "--seed-translation", n, scale);
    seed.rotation = parseAngles(a.seed_rotation, "--seed-rotation", n);
    if (const kinematics::LimitCheck c = model.checkLimits(seed); !c.ok) {
      throw Error("--seed-translation, --seed-rotation: the seed breaks a joint limit: " +
                  c.message);
    }
  } else {
    seed = model.midConfiguration();
  }
  // The seed's state: turned from rest once, shared by every query.
  const kinematics::PathResult rest = kinematics::turnFromRest(model, seed);
  if (rest.status != kinematics::PathStatus::Completed) {
    throw Error(
        "--seed-translation, --seed-rotation: the seed's state cannot be followed from "
        "rest: " +
        rest.message);
  }

  kinematics::IkOptions options;
  if (a.tolerance_opt->count() > 0) {
    const Number t = parsePositive(a.tolerance, "--tolerance");
    options.position_tolerance = scale.toMetres(t.text, t.value);
  }
  if (a.direction_tolerance_opt->count() > 0) {
    options.orientation_tolerance =
        toRadians(parsePositive(a.direction_tolerance_deg, "--direction-tolerance-deg").value);
  }
  if (a.time_budget_opt->count() > 0) {
    options.time_budget = parsePositive(a.time_budget_ms, "--time-budget-ms").value / 1000.0;
  }
  const std::string jacobian(trim(a.jacobian));
  if (jacobian == "analytic") {
    options.jacobian = kinematics::JacobianMethod::Analytic;
  } else if (jacobian == "fd") {
    options.jacobian = kinematics::JacobianMethod::FiniteDifference;
  } else {
    throw Error("--jacobian: expected 'analytic' or 'fd', got '" + jacobian + "'");
  }
  if (a.rng_seed_opt->count() > 0) options.seed = parseUnsigned64(a.rng_seed, "--rng-seed");
  if (!(options.position_tolerance > 0.0) || !std::isfinite(options.position_tolerance)) {
    throw Error("--tolerance: expected a positive length, got '" + std::string(trim(a.tolerance)) +
                "'");
  }
  if (!(options.orientation_tolerance > 0.0) || !std::isfinite(options.orientation_tolerance)) {
    throw Error("--direction-tolerance-deg: expected a positive angle, got '" +
                std::string(trim(a.direction_tolerance_deg)) + "'");
  }

  if (!single) queries = readTargetsCsv(a.targets, scale);

  // One solver (its start table) for every query.
  const kinematics::IkSolver solver(model, options);
  auto solve = [&](const IkQuery& q) {
    return q.target ? solver.solve(*q.target, seed, rest.final_psi) : invalidResult(q.error);
  };

  if (single) {
    const IkQuery& q = queries.front();
    const kinematics::IkResult r = solve(q);
    json j = header("ik", robot);
    j.update(ikResultJson(r, q.target, scale));
    j["position_tolerance"] = scale.fromMetres(options.position_tolerance);
    j["direction_tolerance_deg"] = toDegrees(options.orientation_tolerance);
    const int code = ikExitCode(r);
    if (a.json) {
      emit(j);
    } else if (r.status == kinematics::IkStatus::InvalidInput) {
      std::cerr << "cannula: invalid input: " << r.message << '\n';
    } else {
      printIkText(j, r, scale);
    }
    return code;
  }

  int converged = 0;
  for (const IkQuery& q : queries) {
    const kinematics::IkResult r = solve(q);
    if (r.status == kinematics::IkStatus::Converged) ++converged;
    json j = ikResultJson(r, q.target, scale);
    j["row"] = q.row;
    if (a.json) {
      std::cout << j.dump() << '\n' << std::flush;
      continue;
    }
    std::cout << "row " << q.row << ": " << j["status"].get<std::string>();
    if (r.status != kinematics::IkStatus::InvalidInput) {
      std::cout << ", translation (" << scale.unit << ") " << fmtList(j["translation"])
                << ", rotation (deg) " << fmtList(j["rotation_deg"]) << ", position error "
                << fmt(scale.fromMetres(r.position_error)) << ' ' << scale.unit;
      if (j["direction_error_deg"].is_number()) {
        std::cout << ", direction error " << fmt(j["direction_error_deg"].get<double>()) << " deg";
      }
    }
    if (!r.message.empty()) std::cout << ": " << r.message;
    std::cout << '\n' << std::flush;
  }
  if (!a.json) {
    std::cout << converged << " of " << queries.size() << " rows converged\n";
  }
  return converged == static_cast<int>(queries.size()) ? kExitOk : kExitNotConverged;
}

// --- check
// ----------------------------------------------------------------------------------------

struct CheckArgs {
  std::string scene, translation, rotation, capsule_length;
  bool json = false;
};

/// `cannula check`: the state turned from rest to the given configuration, checked against the
/// scene: collision, clearance and where, and whether the base is inside the lumen. Lengths on
/// the command line and in the output are in the scene's length_unit.
int runCheck(const CheckArgs& a) {
  const environment::Scene scene = environment::Scene::load(a.scene);
  const RobotModel& model = scene.robot();
  const LengthScale scale = LengthScale::of(scene.lengthUnit(), a.scene + ": length_unit");
  const int n = model.tubeCount();
  Configuration q;
  q.translation = parseLengths(a.translation, "--translation", n, scale);
  q.rotation = parseAngles(a.rotation, "--rotation", n);
  double capsule_length = 2e-3;
  if (!a.capsule_length.empty()) {
    const Number c = parsePositive(a.capsule_length, "--capsule-length");
    capsule_length = scale.toMetres(c.text, c.value);
  }
  json j = {{"command", "check"}, {"scene", a.scene}, {"length_unit", scale.unit}};
  j["translation"] = lengths(q.translation, scale);
  j["rotation_deg"] = degrees(q.rotation);
  if (const kinematics::LimitCheck c = model.checkLimits(q); !c.ok)
    return reportOutsideLimits(j, c.message, a.json);
  const kinematics::PathResult path = kinematics::turnFromRest(model, q);
  if (path.status != kinematics::PathStatus::Completed)
    return reportNotConverged(j, path.message, a.json);
  kinematics::KinematicsData data(model);
  data.psi = path.final_psi;
  data.has_solution = true;
  const kinematics::FkResult fk = kinematics::forwardKinematics(model, data, q);
  if (fk.status != kinematics::FkStatus::Ok) return reportNotConverged(j, fk.message, a.json);
  environment::SceneChecker checker(scene, capsule_length);
  const environment::SceneCheck c = checker.check(data);
  j["status"] = "ok";
  j["psi_deg"] = degrees(fk.psi);
  j["snapped"] = !path.snaps.empty();
  j["in_collision"] = c.contact.in_collision;
  j["base_inside"] = c.base_inside;
  j["valid"] = c.valid();
  j["clearance"] = number(scale.fromMetres(c.contact.clearance));
  j["closest_arc_length"] = c.contact.closest_capsule >= 0
                                ? json(scale.fromMetres(c.contact.closest_arc_length))
                                : json(nullptr);
  j["capsule_error"] = scale.fromMetres(c.capsule_error);
  json contacts = json::array();
  for (const environment::CapsuleContact& k : c.contact.contacts)
    contacts.push_back({{"capsule", k.capsule},
                        {"arc_length", scale.fromMetres(k.arc_length)},
                        {"point", position(k.point, scale)}});
  j["contacts"] = contacts;
  j["walls"] = scene.walls().size();
  if (a.json) {
    emit(j);
    return kExitOk;
  }
  std::cout << "valid: " << (c.valid() ? "yes" : "no") << '\n'
            << "in collision: " << (c.contact.in_collision ? "yes" : "no") << '\n'
            << "base inside the lumen: " << (c.base_inside ? "yes" : "no") << '\n'
            << "clearance: " << fmt(scale.fromMetres(c.contact.clearance)) << ' ' << scale.unit
            << '\n';
  return kExitOk;
}

}  // namespace

const char* exitCodeFooter() {
  return "Exit codes: 0 ok, 2 invalid input or usage, 3 outside the joint limits, 4 not "
         "converged, 5 plan: start invalid, 6 plan: target unreachable, 7 plan: no path within "
         "the time, 8 validate: trajectory invalid, 9 calibrate: the fit failed, 10 plan: "
         "interrupted by SIGINT or SIGTERM, nothing written (1: internal error).";
}

void registerCommands(CLI::App& app, Action& action) {
  const char* kRobotHelp = "robot description file (YAML); its length_unit is the unit of lengths";
  const char* kJsonHelp = "print one JSON object on stdout instead of text";

  {
    auto args = std::make_shared<FkArgs>();
    CLI::App* sub = app.add_subcommand(
        "fk",
        "Forward kinematics: the state reached by turning the tubes from rest (every rotation 0, "
        "same translations) to --rotation, following the torsion minimum (and reporting snaps), "
        "or from a previous state given with --from-rotation [--from-psi].");
    sub->footer(exitCodeFooter());
    sub->add_option("--robot", args->robot, kRobotHelp)->required();
    sub->add_option("--translation", args->translation,
                    "translations p_i, one per tube, outermost first (length unit)")
        ->required();
    sub->add_option("--rotation", args->rotation, "rotations alpha_i, one per tube (deg)")
        ->required();
    args->from_rotation_opt = sub->add_option(
        "--from-rotation", args->from_rotation,
        "previous rotations (deg): follow from there (same translations) instead of from rest");
    args->from_psi_opt = sub->add_option("--from-psi", args->from_psi,
                                         "previous equilibrium angles psi_i (deg): the state at "
                                         "--from-rotation (default: descent from psi = alpha)");
    args->from_psi_opt->needs(args->from_rotation_opt);
    args->backbone_opt =
        sub->add_option("--backbone-spacing", args->backbone_spacing,
                        "add backbone points no further apart than this (length unit)");
    sub->add_flag("--json", args->json, kJsonHelp);
    sub->callback([args, &action] { action = [args] { return runFk(*args); }; });
  }
  {
    auto args = std::make_shared<SweepArgs>();
    CLI::App* sub = app.add_subcommand(
        "sweep",
        "Follow the torsion minimum from the untwisted state at --rotation-from to --rotation-to "
        "(fixed translations) and report the snaps.");
    sub->footer(exitCodeFooter());
    sub->add_option("--robot", args->robot, kRobotHelp)->required();
    sub->add_option("--translation", args->translation, "translations, one per tube (length unit)")
        ->required();
    sub->add_option("--rotation-from", args->rotation_from, "start rotations (deg)")->required();
    sub->add_option("--rotation-to", args->rotation_to, "end rotations (deg)")->required();
    sub->add_option("--steps", args->steps, "number of equal steps reported (samples = steps + 1)")
        ->required();
    sub->add_flag("--json", args->json, kJsonHelp);
    sub->callback([args, &action] { action = [args] { return runSweep(*args); }; });
  }
  {
    auto args = std::make_shared<BifurcationArgs>();
    CLI::App* sub = app.add_subcommand(
        "bifurcation",
        "Two-tube closed forms at the given translations: lambda, beta (1/m), the snap's relative "
        "rotation (outer minus inner, deg), curved and cessation overlap (m).");
    sub->footer(exitCodeFooter());
    sub->add_option("--robot", args->robot, kRobotHelp)->required();
    sub->add_option("--translation", args->translation, "translations, one per tube (length unit)")
        ->required();
    sub->add_flag("--json", args->json, kJsonHelp);
    sub->callback([args, &action] { action = [args] { return runBifurcation(*args); }; });
  }
  {
    auto args = std::make_shared<LandscapeArgs>();
    CLI::App* sub = app.add_subcommand(
        "landscape",
        "Two-tube torsion energy on a grid over (psi_1, psi_2) around the rotations: writes CSV "
        "psi1_deg,psi2_deg,energy_J (atomically) and prints the local minima.");
    sub->footer(exitCodeFooter());
    sub->add_option("--robot", args->robot, kRobotHelp)->required();
    sub->add_option("--translation", args->translation, "translations, one per tube (length unit)")
        ->required();
    sub->add_option("--rotation", args->rotation, "rotations, one per tube (deg)")->required();
    sub->add_option("--grid", args->grid, "grid points per axis (3 to 2001)")->required();
    sub->add_option("--range-deg", args->range_deg,
                    "half width of the window around each rotation (deg, default 180)");
    sub->add_option("--out", args->out, "CSV file to write")->required();
    sub->add_flag("--json", args->json, kJsonHelp);
    sub->callback([args, &action] { action = [args] { return runLandscape(*args); }; });
  }
  {
    auto args = std::make_shared<IkArgs>();
    CLI::App* sub = app.add_subcommand(
        "ik",
        "Inverse kinematics: translations and rotations whose tip reaches --target (and points "
        "along --direction), or each row of --targets, on the branch the robot reaches from the "
        "seed along a straight joint motion without a snap. One solver (with its table of start "
        "configurations) serves every row.");
    sub->footer(
        "Seed: --seed-translation and --seed-rotation (both or neither) give the robot's "
        "current configuration, in the state turned from rest. Default: every tube extended "
        "halfway, i.e. distal ends e_0 = length_0/2, e_i = e_{i-1} + (length_i - "
        "length_{i-1})/2, rotations 0.\n\n"
        "Targets file (--targets): CSV, comma-separated, a header line 'x,y,z' or "
        "'x,y,z,dx,dy,dz' first, then one target per line: the tip position (length unit) "
        "and optionally the tip direction (any non-zero length). Blank lines and lines "
        "starting with '#' are ignored. A malformed row (wrong column count, not a finite "
        "number, zero direction) does not stop the batch: its result has status "
        "invalid_input and a message naming the row and column. With --json, one JSON "
        "object per line, in input order, each with 'row' (1-based data row number).\n\n"
        "Output: status (converged, not_converged, invalid_input), message, translation "
        "(length unit), rotation_deg, psi_deg, tip {position (length unit), rotation "
        "(3x3 row-major)}, position_error (length unit), direction_error_deg (null without a "
        "direction target), iterations, restarts, time_us, length_unit; for invalid_input "
        "the computed values are null. Not converged: the closest reachable tip found.\n\n"
        "Exit codes: 0 converged (--targets: every row converged); 2 invalid input or usage, e.g. "
        "a non-finite --target, an unreadable --targets file or a bad header (a zero --direction: "
        "the JSON with status invalid_input is still printed); 4 not converged, the JSON still "
        "printed (--targets: some row did not converge or was invalid; every row is printed); 1 "
        "internal error.");
    sub->add_option("--robot", args->robot, kRobotHelp)->required();
    args->target_opt = sub->add_option("--target", args->target,
                                       "tip position x,y,z in the base frame (length unit)");
    args->targets_opt = sub->add_option("--targets", args->targets,
                                        "CSV file of targets, one per row (see below); batch mode");
    args->target_opt->excludes(args->targets_opt);
    args->direction_opt =
        sub->add_option("--direction", args->direction,
                        "tip direction dx,dy,dz (the tool frame's z axis; any non-zero length)");
    args->direction_opt->excludes(args->targets_opt);
    args->seed_translation_opt =
        sub->add_option("--seed-translation", args->seed_translation,
                        "seed translations, one per tube (length unit; default: see below)");
    args->seed_rotation_opt = sub->add_option("--seed-rotation", args->seed_rotation,
                                              "seed rotations, one per tube (deg)");
    args->tolerance_opt =
        sub->add_option("--tolerance", args->tolerance,
                        "position tolerance (length unit; default 1e-6 m in the file's unit)");
    args->direction_tolerance_opt =
        sub->add_option("--direction-tolerance-deg", args->direction_tolerance_deg,
                        "direction tolerance (deg; default 1e-4 rad = 0.0057 deg)");
    args->time_budget_opt =
        sub->add_option("--time-budget-ms", args->time_budget_ms,
                        "wall-clock budget per target, restarts included (ms; default 5)");
    sub->add_option("--jacobian", args->jacobian,
                    "Jacobian: analytic (default) or fd (finite differences)");
    args->rng_seed_opt = sub->add_option("--rng-seed", args->rng_seed,
                                         "seed of the start table and random restarts (default 1)");
    sub->add_flag("--json", args->json,
                  "print JSON on stdout instead of text (--targets: one object per line)");
    sub->callback([args, &action] { action = [args] { return runIk(*args); }; });
  }
  {
    auto args = std::make_shared<CheckArgs>();
    CLI::App* sub = app.add_subcommand(
        "check",
        "Check the robot turned from rest to a configuration against a scene: in_collision, "
        "clearance and the arc length where it is smallest, per-capsule contacts, base_inside. "
        "Lengths in the scene's length_unit.");
    sub->footer(exitCodeFooter());
    sub->add_option("--scene", args->scene, "scene file (YAML)")->required();
    sub->add_option("--translation", args->translation,
                    "translations, one per tube (the scene's length unit)")
        ->required();
    sub->add_option("--rotation", args->rotation, "rotations, one per tube (deg)")->required();
    sub->add_option("--capsule-length", args->capsule_length,
                    "largest capsule length along the backbone (default 2 mm)");
    sub->add_flag("--json", args->json, kJsonHelp);
    sub->callback([args, &action] { action = [args] { return runCheck(*args); }; });
  }
}

}  // namespace cannula::cli

/// \file
/// The kinematics subcommands of the `cannula` tool: `fk`, `sweep`, `bifurcation` and
/// `landscape` (see commands.hpp for units, output and exit codes).

#include <unistd.h>

#include <cerrno>
#include <charconv>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <iostream>
#include <memory>
#include <nlohmann/json.hpp>
#include <string>
#include <system_error>
#include <vector>

#include "cannula/error.hpp"
#include "cannula/kinematics/forward_kinematics.hpp"
#include "cannula/kinematics/stability.hpp"
#include "command_support.hpp"
#include "commands.hpp"
#include "exit_codes.hpp"

namespace cannula::cli {

namespace {

using json = nlohmann::json;
using kinematics::Configuration;
using kinematics::RobotModel;
using kinematics::TubeVector;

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
  std::optional<Number> spacing_given;
  if (a.backbone_opt->count() > 0) {
    spacing_given = parsePositive(a.backbone_spacing, "--backbone-spacing");
    spacing = scale.toMetres(spacing_given->text, spacing_given->value);
  }

  json j = header("fk", robot);
  j["configuration"] = {{"translation", lengths(q.translation, scale)},
                        {"rotation_deg", degrees(q.rotation)}};
  if (const kinematics::LimitCheck c = kinematics::checkLimits(model, q, messageUnits(scale));
      !c.ok) {
    return reportOutsideLimits(j, c.message, a.json);
  }
  Configuration start = from ? *from : q;
  if (!from) start.rotation.setZero();
  if (const kinematics::LimitCheck c = kinematics::checkLimits(model, start, messageUnits(scale));
      !c.ok) {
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
  const std::vector<kinematics::Link>& pieces = kinematics::backbonePieces(model, data);
  for (std::size_t k = 0; k < pieces.size() && k < arcs.size(); ++k) {
    const kinematics::Link& link = pieces[k];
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
    requireAtMost({{[&](double l) { return kinematics::backboneSampleCount(model, data, l); },
                    kinematics::kMaxBackboneSamples, "backbone points"}},
                  *spacing_given, *spacing, "--backbone-spacing", scale);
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
  if (const kinematics::LimitCheck c = kinematics::checkLimits(model, q0, messageUnits(scale));
      !c.ok) {
    return reportOutsideLimits(j, "start (--translation, --rotation-from): " + c.message, a.json);
  }
  if (const kinematics::LimitCheck c = kinematics::checkLimits(model, q1, messageUnits(scale));
      !c.ok) {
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
  if (const kinematics::LimitCheck c = kinematics::checkLimits(model, q, messageUnits(scale));
      !c.ok) {
    return reportOutsideLimits(j, c.message, a.json);
  }
  const kinematics::TwoTubeBifurcation b = kinematics::twoTubeBifurcation(model, q);
  j["status"] = "ok";
  j["interaction_weight"] = number(b.interaction_weight);
  // Lengths in the robot file's unit (length_unit), as the text output and --translation.
  j["curved_overlap"] = number(scale.fromMetres(b.curved_overlap));
  j["lambda"] = number(b.lambda);
  j["beta"] = number(b.beta);
  j["cessation_overlap"] = number(scale.fromMetres(b.cessation_overlap));
  j["snap_relative_rotation_deg"] =
      b.snap_relative_rotation ? json(toDegrees(*b.snap_relative_rotation)) : json(nullptr);
  j["snap_relative_angle_deg"] =
      b.snap_relative_angle ? json(toDegrees(*b.snap_relative_angle)) : json(nullptr);
  j["units"] = {{"interaction_weight", "N m/rad"},
                {"curved_overlap", scale.unit},
                {"lambda", "1"},
                {"beta", "1/m"},
                {"cessation_overlap", scale.unit},
                {"snap_relative_rotation_deg", "deg"},
                {"snap_relative_angle_deg", "deg"}};
  if (a.json) {
    emit(j);
    return kExitOk;
  }
  // Without a curved overlap beta (lambda per overlap) is undefined here; the pair's own beta
  // (its curved sections' properties) is what `cannula parameters` gives.
  const bool overlap = b.curved_overlap > 0.0;
  const std::string none = "undefined: no curved overlap at these translations";
  std::cout << "lambda: " << fmt(b.lambda) << '\n'
            << "beta (1/m): "
            << (overlap ? fmt(b.beta) : none + " (`cannula parameters` gives the pair's)") << '\n'
            << "curved overlap: " << fmt(scale.fromMetres(b.curved_overlap)) << ' ' << scale.unit
            << '\n'
            << "cessation overlap: "
            << (!overlap ? none
                : std::isfinite(b.cessation_overlap)
                    ? fmt(scale.fromMetres(b.cessation_overlap)) + " " + scale.unit
                    : std::string("none (beta is 0: no overlap makes the pair snap)"))
            << '\n'
            << "interaction weight (N m/rad): " << fmt(b.interaction_weight) << '\n'
            << "snap at relative rotation (outer minus inner): ";
  if (!b.snap_relative_rotation) {
    std::cout << "none (|lambda| <= 1)\n";
  } else if (b.lambda > 0.0) {
    std::cout << fmt(toDegrees(*b.snap_relative_rotation)) << " deg turning the outer tube "
              << "ahead of the inner one, -" << fmt(toDegrees(*b.snap_relative_rotation))
              << " deg turning it behind (as sweep reports it)\n";
  } else {
    // Opposite curvatures: the untwisted state is unstable; at rest the robot holds one of two
    // twisted minima, mirror images, and which one decides the direction of the nearer snap.
    const double near = toDegrees(*b.snap_relative_rotation);
    std::cout << fmt(near) << " deg turning one way, " << fmt(near + 360.0)
              << " deg the other (opposite curvatures, lambda < -1: the untwisted state is "
              << "unstable, and at rest the robot holds one of two mirror-image twisted minima; "
              << "the nearer snap lies the way that minimum folds)\n";
  }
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
  if (!(half_range_deg <= 3600.0))
    throw Error("--range-deg: expected at most 3600 (10 turns either side), got " + a.range_deg);
  if (trim(a.out).empty()) throw Error("--out: expected a file name, got an empty one");
  if (std::error_code ec; std::filesystem::is_directory(a.out, ec)) {
    throw Error("--out: expected a file name, got the directory '" + a.out + "'");
  }
  requireWritableDirectory(a.out, "--out");
  requireDistinctFiles({{a.out, "--out"}}, {{a.robot, "--robot"}});

  json j = header("landscape", robot);
  j["translation"] = lengths(q.translation, scale);
  j["rotation_deg"] = degrees(q.rotation);
  j["grid"] = grid;
  j["range_deg"] = half_range_deg;
  if (const kinematics::LimitCheck c = kinematics::checkLimits(model, q, messageUnits(scale));
      !c.ok) {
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

/// The exit codes of fk and sweep (`solves`: they follow the torsion minimum, which may fail to
/// converge) or of bifurcation and landscape (closed forms and a grid: no solver).
std::string kinematicsFooter(bool solves) {
  if (solves)
    return exitCodesText({{kExitOk},
                          {kExitUsage},
                          {kExitOutsideLimits},
                          {kExitNotConverged, "the equilibrium solver did not converge"},
                          {kExitInternal}});
  return exitCodesText({{kExitOk}, {kExitUsage}, {kExitOutsideLimits}, {kExitInternal}});
}

void registerFk(CLI::App& app, Action& action) {
  auto args = std::make_shared<FkArgs>();
  CLI::App* sub = app.add_subcommand(
      "fk",
      "Forward kinematics: the state reached by turning the tubes from rest (every rotation 0, "
      "same translations) to --rotation, following the torsion minimum (and reporting snaps), "
      "or from a previous state given with --from-rotation [--from-psi].");
  sub->footer(kinematicsFooter(true));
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
                      "add backbone points no further apart than this (length unit; default "
                      "none: the tip only)");
  sub->add_flag("--json", args->json, kJsonHelp);
  sub->callback([args, &action] { action = [args] { return runFk(*args); }; });
}

void registerSweep(CLI::App& app, Action& action) {
  auto args = std::make_shared<SweepArgs>();
  CLI::App* sub = app.add_subcommand(
      "sweep",
      "Follow the torsion minimum from the untwisted state at --rotation-from to --rotation-to "
      "(fixed translations) and report the snaps.");
  sub->footer(kinematicsFooter(true));
  sub->add_option("--robot", args->robot, kRobotHelp)->required();
  sub->add_option("--translation", args->translation, "translations, one per tube (length unit)")
      ->required();
  sub->add_option("--rotation-from", args->rotation_from, "start rotations (deg)")->required();
  sub->add_option("--rotation-to", args->rotation_to, "end rotations (deg)")->required();
  sub->add_option("--steps", args->steps,
                  "number of equal steps reported, 1 to 100000 (samples = steps + 1)")
      ->required();
  sub->add_flag("--json", args->json, kJsonHelp);
  sub->callback([args, &action] { action = [args] { return runSweep(*args); }; });
}

void registerBifurcation(CLI::App& app, Action& action) {
  auto args = std::make_shared<BifurcationArgs>();
  CLI::App* sub = app.add_subcommand(
      "bifurcation",
      "Two-tube closed forms at the given translations: lambda, beta (1/m), the snap's relative "
      "rotation (outer minus inner, deg), curved and cessation overlap (in the robot file's "
      "length unit).");
  sub->footer(kinematicsFooter(false));
  sub->add_option("--robot", args->robot, kRobotHelp)->required();
  sub->add_option("--translation", args->translation, "translations, one per tube (length unit)")
      ->required();
  sub->add_flag("--json", args->json, kJsonHelp);
  sub->callback([args, &action] { action = [args] { return runBifurcation(*args); }; });
}

void registerLandscape(CLI::App& app, Action& action) {
  auto args = std::make_shared<LandscapeArgs>();
  CLI::App* sub = app.add_subcommand(
      "landscape",
      "Two-tube torsion energy on a grid over (psi_1, psi_2) around the rotations: writes CSV "
      "psi1_deg,psi2_deg,energy_J (atomically) and prints the local minima.");
  sub->footer(kinematicsFooter(false));
  sub->add_option("--robot", args->robot, kRobotHelp)->required();
  sub->add_option("--translation", args->translation, "translations, one per tube (length unit)")
      ->required();
  sub->add_option("--rotation", args->rotation, "rotations, one per tube (deg)")->required();
  sub->add_option("--grid", args->grid, "grid points per axis (3 to 2001)")->required();
  sub->add_option(
      "--range-deg", args->range_deg,
      "half width of the window around each rotation (deg, above 0, at most 3600: 10 turns; "
      "default 180)");
  sub->add_option("--out", args->out, "CSV file to write")->required();
  sub->add_flag("--json", args->json, kJsonHelp);
  sub->callback([args, &action] { action = [args] { return runLandscape(*args); }; });
}

}  // namespace

void registerKinematicsCommands(CLI::App& app, Action& action) {
  registerFk(app, action);
  registerSweep(app, action);
  registerBifurcation(app, action);
  registerLandscape(app, action);
}

}  // namespace cannula::cli

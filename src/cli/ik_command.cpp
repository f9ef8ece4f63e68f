/// \file
/// The `cannula ik` subcommand: inverse kinematics for one target or a CSV file of targets (see
/// commands.hpp for units, output and exit codes).

#include <Eigen/Core>
#include <iostream>
#include <memory>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <utility>
#include <vector>

#include "cannula/error.hpp"
#include "cannula/io/ik_targets.hpp"
#include "cannula/kinematics/forward_kinematics.hpp"
#include "cannula/kinematics/inverse_kinematics.hpp"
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

// --- ik -----------------------------------------------------------------------------------------

struct IkArgs {
  std::string robot, target, targets, direction, seed_translation, seed_rotation, tolerance,
      direction_tolerance_deg, time_budget_ms, jacobian = "analytic", rng_seed, max_restarts;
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
  CLI::Option* max_restarts_opt = nullptr;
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
/// naming the file when it cannot be read, its header is not `x,y,z` or `x,y,z,dx,dy,dz`, or no
/// row follows it; a malformed data row is a query with an error, not an exception.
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
    if (const kinematics::LimitCheck c = kinematics::checkLimits(model, seed, messageUnits(scale));
        !c.ok) {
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
  // The direction tolerance: the tip tangent may be up to it off --direction
  // (kinematics::applyDirectionTolerance splits it into the solver's threshold and the target's
  // dead band).
  double direction_band = 0.0;
  if (a.direction_tolerance_opt->count() > 0) {
    const Number deg = parsePositive(a.direction_tolerance_deg, "--direction-tolerance-deg");
    if (!(deg.value <= 180.0))
      throw Error("--direction-tolerance-deg: expected at most 180 (deg), got " +
                  std::string(trim(a.direction_tolerance_deg)));
    direction_band = kinematics::applyDirectionTolerance(options, toRadians(deg.value),
                                                         "--direction-tolerance-deg");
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
  // A restart budget instead of the wall clock: the same answer on any machine and under any
  // load (the wall-clock budget is lifted unless --time-budget-ms is given too).
  if (a.max_restarts_opt->count() > 0) {
    options.max_restarts = parseInteger(a.max_restarts, "--max-restarts", 0, 1000000);
    if (a.time_budget_opt->count() == 0)
      options.time_budget = std::numeric_limits<double>::infinity();
  }
  if (!(options.position_tolerance > 0.0) || !std::isfinite(options.position_tolerance)) {
    throw Error("--tolerance: expected a positive length, got '" + std::string(trim(a.tolerance)) +
                "'");
  }
  if (!(options.orientation_tolerance > 0.0) || !std::isfinite(options.orientation_tolerance)) {
    throw Error("--direction-tolerance-deg: expected a positive angle, got '" +
                std::string(trim(a.direction_tolerance_deg)) + "'");
  }

  if (!single) queries = readTargetsCsv(a.targets, scale);
  for (IkQuery& q : queries)
    if (q.target && q.target->direction) q.target->angular_tolerance = direction_band;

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
    j["direction_tolerance_deg"] = toDegrees(direction_band + options.orientation_tolerance);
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
      std::cout << jsonText(j) << '\n' << std::flush;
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

void registerIk(CLI::App& app, Action& action) {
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
      "the computed values are null. Not converged: the closest reachable tip found.\n\n" +
      exitCodesText({{kExitOk, "converged (--targets: every row converged)"},
                     {kExitUsage,
                      "invalid input or usage, e.g. a non-finite --target, an unreadable "
                      "--targets file, a bad header or no row after it (a zero --direction: the "
                      "JSON with status "
                      "invalid_input is still printed)"},
                     {kExitNotConverged,
                      "not converged, the JSON still printed (--targets: some row did not "
                      "converge or was invalid; every row is printed)"},
                     {kExitInternal}}));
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
  args->seed_rotation_opt =
      sub->add_option("--seed-rotation", args->seed_rotation, "seed rotations, one per tube (deg)");
  args->tolerance_opt =
      sub->add_option("--tolerance", args->tolerance,
                      "position tolerance (length unit; default 1e-6 m in the file's unit)");
  args->direction_tolerance_opt =
      sub->add_option("--direction-tolerance-deg", args->direction_tolerance_deg,
                      "direction tolerance: how far the tip tangent may be off --direction "
                      "(deg, above 0, at most 180; default 1e-4 rad = 0.0057 deg); within it the "
                      "position is brought to --tolerance");
  args->time_budget_opt =
      sub->add_option("--time-budget-ms", args->time_budget_ms,
                      "wall-clock budget per target, restarts included (ms; default 5)");
  sub->add_option("--jacobian", args->jacobian,
                  "Jacobian: analytic (default) or fd (finite differences)");
  args->rng_seed_opt = sub->add_option("--rng-seed", args->rng_seed,
                                       "seed of the start table and random restarts (default 1)");
  args->max_restarts_opt = sub->add_option(
      "--max-restarts", args->max_restarts,
      "deterministic mode: at most N + 1 starts per target, taken nearest first (the seed and "
      "the 8 start-table entries whose tips lie nearest the target, by that distance, then "
      "random ones; so with N < 8 the seed is tried only when it ranks among the first N + 1; "
      "JSON restarts counts the starts other than the seed), and no wall-clock budget (unless "
      "--time-budget-ms is given too), so a run gives the same answer on any machine (default: "
      "1000 restarts within the time budget)");
  sub->add_flag("--json", args->json,
                "print JSON on stdout instead of text (--targets: one object per line)");
  sub->callback([args, &action] { action = [args] { return runIk(*args); }; });
}

}  // namespace

void registerIkCommand(CLI::App& app, Action& action) { registerIk(app, action); }

}  // namespace cannula::cli

/// \file
/// `cannula plan` and `cannula validate` (see plan_commands.hpp).

#include "plan_commands.hpp"

#include <ompl/util/RandomNumbers.h>
#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <csignal>
#include <iostream>
#include <memory>
#include <nlohmann/json.hpp>
#include <optional>
#include <sstream>
#include <string>
#include <vector>

#include "cannula/environment/plausibility.hpp"
#include "cannula/environment/scene.hpp"
#include "cannula/error.hpp"
#include "cannula/io/atomic_file.hpp"
#include "cannula/io/file_digest.hpp"
#include "cannula/planning/ompl_setup.hpp"
#include "cannula/planning/planner.hpp"
#include "cannula/planning/trajectory.hpp"
#include "cli_util.hpp"
#include "command_support.hpp"
#include "failure_json.hpp"
#include "interrupt.hpp"

namespace cannula::cli {

namespace {

using json = nlohmann::json;
using kinematics::Configuration;

/// The speed and acceleration options shared by plan and validate (scene unit, deg, s).
struct LimitArgs {
  std::string speed, acceleration, rotation_speed, rotation_acceleration;
};

/// The --max-* options; `of_file` (validate): their defaults are the trajectory file's own.
void addLimitOptions(CLI::App* sub, LimitArgs& a, bool of_file = false) {
  const auto d = [of_file](const char* plan_default) {
    return std::string("; default ") +
           (of_file ? "the limits the file was timed with" : plan_default) + ")";
  };
  sub->add_option("--max-speed", a.speed,
                  "largest translation speed per tube (length unit/s" + d("10 mm/s"));
  sub->add_option("--max-acceleration", a.acceleration,
                  "largest translation acceleration per tube (length unit/s^2" + d("20 mm/s^2"));
  sub->add_option("--max-rotation-speed", a.rotation_speed,
                  "largest rotation speed per tube (deg/s" + d("90"));
  sub->add_option("--max-rotation-acceleration", a.rotation_acceleration,
                  "largest rotation acceleration per tube (deg/s^2" + d("180"));
}

/// The --max-* options over `l` (the defaults unless given): what is given replaces it.
planning::JointLimits parseLimits(const LimitArgs& a, const LengthScale& scale,
                                  planning::JointLimits l = {}) {
  const auto length = [&](const std::string& text, const char* option, double& out) {
    if (text.empty()) return;
    const Number n = parsePositive(text, option);
    out = scale.toMetres(n.text, n.value);
  };
  const auto angle = [&](const std::string& text, const char* option, double& out) {
    if (!text.empty()) out = toRadians(parsePositive(text, option).value);
  };
  length(a.speed, "--max-speed", l.translation_speed);
  length(a.acceleration, "--max-acceleration", l.translation_acceleration);
  angle(a.rotation_speed, "--max-rotation-speed", l.rotation_speed);
  angle(a.rotation_acceleration, "--max-rotation-acceleration", l.rotation_acceleration);
  return l;
}

// --- plan -------------------------------------------------------------------------------------

struct PlanArgs {
  std::string scene, target, tolerance, direction, angle_tolerance,
      planner = "deploy", time, seed, start_translation, start_rotation, clearance, min_margin, out,
      csv, iterations, goal_attempts;
  LimitArgs limits;
  bool no_simplify = false, backbone = false, json = false, quiet = false, progress = false;
};

/// "cannula: plan: 3.0 s of 30 s: 4 goal states, 2 paths found, the best 41.2 mm long (joint-space
/// metric)" or "..., no path yet".
std::string progressLine(const planning::PlanProgress& p, const LengthScale& scale) {
  std::ostringstream s;
  s.setf(std::ios::fixed);
  s.precision(1);
  s << "cannula: plan: " << p.elapsed << " s of " << p.budget << " s: " << p.goal_states
    << " goal state" << (p.goal_states == 1 ? "" : "s") << ", ";
  if (p.solutions == 0 || !std::isfinite(p.best_cost)) {
    s << "no path yet";
  } else {
    s << p.solutions << " path" << (p.solutions == 1 ? "" : "s") << " found, the best "
      << fmt(scale.fromMetres(p.best_cost)) << ' ' << scale.unit << " long (joint-space metric)";
  }
  return s.str();
}

int planExitCode(planning::PlanStatus s) {
  switch (s) {
    case planning::PlanStatus::Solved:
      return kExitOk;
    case planning::PlanStatus::InvalidInput:
      return kExitUsage;
    case planning::PlanStatus::StartInvalid:
      return kExitStartInvalid;
    case planning::PlanStatus::GoalInvalid:
    case planning::PlanStatus::Unreachable:
      return kExitUnreachable;
    case planning::PlanStatus::NoPath:
    case planning::PlanStatus::ValidationFailed:
      return kExitNoPath;
    case planning::PlanStatus::Interrupted:
      return kExitInterrupted;
  }
  return kExitInternal;
}

/// OMPL seeds the generators it keeps to itself (KPIECE's grid, STRIDE's tree) from the clock
/// unless its process-wide seed is set before the first generator is made: set from --seed,
/// once per process and before anything of OMPL exists, so that the deterministic mode holds
/// for those planners too. (A later call would only log OMPL's complaint: a process that runs
/// several commands, the command-line fuzz target, keeps the first seed.)
void seedOmplOnce(std::uint64_t seed) {
  static bool seeded = false;
  if (seeded) return;
  seeded = true;
  ompl::RNG::setSeed(static_cast<std::uint_fast32_t>((seed ^ (seed >> 32)) | 1u));
}

int runPlan(const PlanArgs& a) {
  // From here on SIGINT and SIGTERM stop the query (checked below and polled by the planner)
  // instead of killing the process: before a path is found nothing is written after one; after,
  // the best path so far is validated and written; an export under way completes (each file is
  // replaced atomically).
  installInterruptHandler();
  // Checked before the scene (and its meshes) load.
  planning::requirePlannerName(a.planner, "--planner");
  const environment::Scene scene = environment::Scene::load(a.scene);
  const kinematics::RobotModel& model = scene.robot();
  const LengthScale scale = LengthScale::of(scene.lengthUnit(), a.scene + ": length_unit");
  warn(environment::sceneWarnings(scene, scale.unit, scale.metres));
  const int n = model.tubeCount();
  // What the trajectory file records of its inputs, read now (before the planning time).
  const std::vector<io::FileDigest> digests = io::sceneFileDigests(a.scene);

  planning::PlanRequest request;
  request.start = planning::retractedConfiguration(model);
  if (!a.start_translation.empty()) {
    request.start.translation = parseLengths(a.start_translation, "--start-translation", n, scale);
  }
  if (!a.start_rotation.empty()) {
    request.start.rotation = parseAngles(a.start_rotation, "--start-rotation", n);
  }
  {
    const std::vector<Number> t = parseList(a.target, "--target", 3, "coordinate");
    for (int i = 0; i < 3; ++i) {
      request.target.position[i] =
          scale.toMetres(t[static_cast<std::size_t>(i)].text, t[static_cast<std::size_t>(i)].value);
    }
  }
  if (!a.tolerance.empty()) {
    const Number t = parsePositive(a.tolerance, "--tolerance");
    request.target.tolerance = scale.toMetres(t.text, t.value);
  }
  if (!a.direction.empty()) {
    const std::vector<Number> d = parseList(a.direction, "--direction", 3, "coordinate");
    const Eigen::Vector3d v(d[0].value, d[1].value, d[2].value);
    const double largest = v.cwiseAbs().maxCoeff();
    if (!(largest > 0.0))
      throw Error("--direction: expected a non-zero vector, got '" + a.direction + "'");
    request.target.direction = (v / largest).normalized();
  }
  if (!a.angle_tolerance.empty()) {
    const double degrees = parsePositive(a.angle_tolerance, "--angle-tolerance").value;
    if (!(degrees <= 180.0))
      throw Error("--angle-tolerance: expected at most 180 (deg), got " + a.angle_tolerance);
    request.target.angular_tolerance = std::min(toRadians(degrees), kPi);
  }
  request.planner = a.planner;
  if (!a.iterations.empty()) {
    // Deterministic: counts end the query; the time (default an hour) is only a safety net.
    request.max_iterations = parseInteger(a.iterations, "--iterations", 1, 100000000);
    request.time = 3600.0;
    if (!a.goal_attempts.empty())
      request.goal_attempts = parseInteger(a.goal_attempts, "--goal-attempts", 1, 1000000);
  }
  if (!a.time.empty()) request.time = parsePositive(a.time, "--time").value;
  if (!a.seed.empty()) request.seed = parseUnsigned64(a.seed, "--seed");
  seedOmplOnce(request.seed);
  request.simplify = !a.no_simplify;
  request.validity = parseValidity(a.clearance, a.min_margin, scale);
  const planning::JointLimits limits = parseLimits(a.limits, scale);
  requireWritableDirectory(a.out, "--out");
  if (!a.csv.empty()) requireWritableDirectory(a.csv, "--csv");
  warnExtension(a.out, "--out", {".json"}, "a JSON trajectory (--csv writes the CSV)");
  if (!a.csv.empty()) warnExtension(a.csv, "--csv", {".csv"}, "CSV");
  requireDistinctFiles({{a.out, "--out"}, {a.csv, "--csv"}}, sceneInputs(a.scene, "--scene"));

  request.should_stop = [] { return interruptRequested(); };
  // A stop after a path was found keeps the best one (validated, written, exit 0).
  request.keep_path_on_stop = true;
  // Progress during the planning phase: on a terminal, or asked for; never with --quiet.
  if (!a.quiet && (a.progress || ::isatty(STDERR_FILENO) == 1)) {
    request.on_progress = [scale](const planning::PlanProgress& p) {
      std::cerr << progressLine(p, scale) + "\n" << std::flush;
    };
  }
  planning::ProgressFn phases;
  if (!a.quiet)
    phases = [](const std::string& line) { std::cerr << "cannula: plan: " << line << '\n'; };
  planning::PlanResult r = planning::plan(scene, request, phases);
  // A signal after the planner returned but before the export began: the path is written, and
  // the output says the run was interrupted.
  if (r.status == planning::PlanStatus::Solved && interruptRequested()) r.interrupted = true;
  if (r.status == planning::PlanStatus::Interrupted) {
    r.message += std::string(" (") + (interruptSignal() == SIGTERM ? "SIGTERM" : "SIGINT") + ")";
  }

  json j = {{"command", "plan"},
            {"scene", a.scene},
            {"length_unit", scale.unit},
            {"status", planning::toString(r.status)},
            {"message", r.message},
            {"planner", r.planner.empty() ? request.planner : r.planner},
            {"times_s",
             {{"goal", r.goal_time},
              {"planning", r.planning_time},
              {"simplify", r.simplify_time},
              {"validation", r.validation_time},
              {"total", r.total_time}}},
            {"goal_states", r.goal_states},
            {"collision_checks", r.collision_checks},
            {"interrupted", r.interrupted || r.status == planning::PlanStatus::Interrupted}};
  int code = planExitCode(r.status);
  if (r.status == planning::PlanStatus::Solved) {
    planning::TrajectoryOptions topt;
    topt.world_from_base = scene.worldFromBase();
    if (a.backbone) topt.backbone_spacing = request.validity.max_capsule_length;
    planning::Trajectory traj = planning::timeParametrize(model, r.check, r.path, limits, topt);
    traj.scene = a.scene;
    traj.length_unit = scale.unit;
    traj.planner = r.planner.empty() ? request.planner : r.planner;
    traj.record = planning::planRecord(request, r);
    traj.record->files = digests;
    traj.record->command_line = commandLine();
    // Both texts are made first, so a failure to format leaves nothing behind.
    const std::string json_text = planning::trajectoryJson(traj);
    const std::string csv_text = a.csv.empty() ? std::string() : planning::trajectoryCsv(traj);
    // Both files or neither: a CSV that cannot be written leaves the old JSON too.
    std::vector<std::pair<std::string, std::string>> files = {{a.out, json_text}};
    if (!a.csv.empty()) files.emplace_back(a.csv, csv_text);
    io::writeFilesAtomically(files);
    j["path_length"] = scale.fromMetres(r.path_length);
    // The joint-space metric: translations, and rotations weighted by the lateral offset of
    // each tube's curved end, both in the length unit.
    j["units"] = {{"path_length", scale.unit + " (joint-space metric)"}};
    j["simplified"] = r.simplified;
    j["vertices"] = r.path.size();
    j["waypoints"] = traj.waypoints.size();
    j["duration_s"] = traj.duration;
    j["min_clearance"] = number(scale.fromMetres(traj.min_clearance));
    j["min_margin"] = number(traj.min_margin);
    const Eigen::Vector3d tip = traj.waypoints.back().tip.translation();
    j["final_tip"] = json::array(
        {scale.fromMetres(tip.x()), scale.fromMetres(tip.y()), scale.fromMetres(tip.z())});
    j["target_error"] = scale.fromMetres((tip - request.target.position).norm());
    j["files"] = {{"json", a.out}, {"csv", a.csv.empty() ? json(nullptr) : json(a.csv)}};
  } else {
    j["files"] = {{"json", nullptr}, {"csv", nullptr}};
  }
  // Why it failed, with the evidence (SI); null when solved.
  j["failure"] = code == kExitOk ? json(nullptr) : failureJson(r.failure, model);
  if (a.json) {
    emit(j);
  } else if (code == kExitOk) {
    if (r.interrupted) std::cout << "interrupted: the best path found by then, ";
    std::cout << "solved with " << j["planner"].get<std::string>() << " in " << fmt(r.total_time)
              << " s: " << j["vertices"].get<std::size_t>() << " vertices, "
              << j["waypoints"].get<std::size_t>() << " waypoints, duration "
              << fmt(j["duration_s"].get<double>()) << " s, "
              << clearanceText(r.check.min_clearance, scale) << ", min margin "
              << fmt(r.check.min_margin) << '\n'
              << "wrote " << a.out << (a.csv.empty() ? "" : " and " + a.csv) << '\n';
  } else {
    std::cerr << "cannula: plan: " << planning::toString(r.status) << ": " << r.message
              << " (nothing written)\n";
    if (!r.failure.explanation.empty())
      std::cerr << "cannula: plan: why: " << planning::toString(r.failure.reason) << ": "
                << r.failure.explanation << '\n';
  }
  return code;
}

// --- validate ---------------------------------------------------------------------------------

struct ValidateArgs {
  std::string scene, trajectory, clearance, min_margin;
  LimitArgs limits;
  bool json = false;
};

int runValidate(const ValidateArgs& a) {
  const environment::Scene scene = environment::Scene::load(a.scene);
  const LengthScale scale = LengthScale::of(scene.lengthUnit(), a.scene + ": length_unit");
  warn(environment::sceneWarnings(scene, scale.unit, scale.metres));
  const planning::Trajectory t = planning::readTrajectoryJson(a.trajectory);
  // What the file was made with is what it is checked against, unless an option says otherwise:
  // its own speed and acceleration limits, and the clearance, margin and capsule length of its
  // recorded query (files without a record: the defaults of plan).
  const planning::ValidityOptions validity =
      parseValidity(a.clearance, a.min_margin, scale, planning::recordedValidity(t));
  const planning::JointLimits limits = parseLimits(a.limits, scale, t.limits);
  // What the file brings of its own check and is looser than plan's defaults checks it less
  // than a reader of "valid" may think: a warning naming each (an option replaces it).
  {
    planning::ValidationOverrides given;
    given.clearance = !a.clearance.empty();
    given.min_margin = !a.min_margin.empty();
    given.speed = !a.limits.speed.empty();
    given.acceleration = !a.limits.acceleration.empty();
    given.rotation_speed = !a.limits.rotation_speed.empty();
    given.rotation_acceleration = !a.limits.rotation_acceleration.empty();
    warn(planning::looserThanPlanDefaults(t, validity, limits, given, messageUnits(scale)));
  }
  // Inputs that differ from those planned with (the scene given, its robot and environment
  // files against the record's): a warning (JSON "warnings"). The scene given is what is checked
  // against.
  if (t.record) warn(planning::recordedFileChanges(t, io::sceneFileDigests(a.scene)));
  const planning::TrajectoryCheck c = planning::validateTrajectory(scene, t, validity, limits);
  json j = {{"command", "validate"},
            {"scene", a.scene},
            {"trajectory", a.trajectory},
            {"length_unit", scale.unit},
            {"status", planning::toString(c.status)},
            {"valid", c.valid()},
            {"message", c.message},
            {"waypoint", c.waypoint >= 0 ? json(c.waypoint) : json(nullptr)},
            {"waypoints", t.waypoints.size()},
            {"duration_s", t.duration},
            {"target_checked", t.record.has_value()}};
  // What it was checked against, and where each came from ("option", or "file": the
  // trajectory's limits and its record's validity; "default" without a record).
  const char* from_record = t.record ? "file" : "default";
  const auto source = [&](const std::string& option, const char* otherwise) {
    return option.empty() ? otherwise : "option";
  };
  j["checked_against"] = {
      {"clearance", number(scale.fromMetres(validity.clearance))},
      {"min_margin", number(validity.min_margin)},
      {"max_capsule_length", number(scale.fromMetres(validity.max_capsule_length))},
      {"max_speed", number(scale.fromMetres(limits.translation_speed))},
      {"max_acceleration", number(scale.fromMetres(limits.translation_acceleration))},
      {"max_rotation_speed_deg", number(toDegrees(limits.rotation_speed))},
      {"max_rotation_acceleration_deg", number(toDegrees(limits.rotation_acceleration))},
      {"source",
       {{"clearance", source(a.clearance, from_record)},
        {"min_margin", source(a.min_margin, from_record)},
        {"max_capsule_length", from_record},
        {"max_speed", source(a.limits.speed, "file")},
        {"max_acceleration", source(a.limits.acceleration, "file")},
        {"max_rotation_speed_deg", source(a.limits.rotation_speed, "file")},
        {"max_rotation_acceleration_deg", source(a.limits.rotation_acceleration, "file")}}}};
  if (c.path.valid() && !c.path.checked.empty()) {
    j["min_clearance"] = number(scale.fromMetres(c.path.min_clearance));
    j["min_margin"] = number(c.path.min_margin);
  }
  if (a.json) {
    emit(j);
  } else if (c.valid()) {
    std::cout << "valid: " << t.waypoints.size() << " waypoints, duration " << fmt(t.duration)
              << " s, " << clearanceText(c.path.min_clearance, scale) << ", min margin "
              << fmt(c.path.min_margin) << '\n'
              << "checked against: clearance " << fmt(scale.fromMetres(validity.clearance)) << ' '
              << scale.unit << ", min margin " << fmt(validity.min_margin) << ", max speed "
              << fmt(scale.fromMetres(limits.translation_speed)) << ' ' << scale.unit
              << "/s, max acceleration " << fmt(scale.fromMetres(limits.translation_acceleration))
              << ' ' << scale.unit << "/s^2, max rotation speed "
              << fmt(toDegrees(limits.rotation_speed)) << " deg/s, max rotation acceleration "
              << fmt(toDegrees(limits.rotation_acceleration)) << " deg/s^2 (JSON checked_against "
              << "says which came from the file)\n";
  } else {
    std::cerr << "cannula: validate: invalid (" << planning::toString(c.status)
              << "): " << c.message << '\n';
  }
  return c.valid() ? kExitOk : kExitTrajectoryInvalid;
}

std::string planFooter() {
  return exitCodesText(
             {{kExitOk, "solved, trajectory written"},
              {kExitUsage,
               "invalid input or usage (bad scene, option or output path; nothing "
               "written)"},
              {kExitStartInvalid, "the start state is invalid"},
              {kExitUnreachable, "the target is unreachable (no valid goal configuration found)"},
              {kExitNoPath, "no valid path within --time"},
              {kExitInterrupted,
               "interrupted by SIGINT or SIGTERM before a path was found (the query stops, "
               "nothing is written). A signal after the planner found one (an anytime planner "
               "improving it, the simplification, the validation) keeps the best path found so "
               "far: it is validated and written, exit 0 with interrupted: true (JSON) or "
               "\"interrupted:\" (text); a signal during the export lets it complete"},
              {kExitInternal}}) +
         " Only exit code 0 writes files (each atomically, never a half file). A failed plan says "
         "why on stderr (\"why: REASON: explanation\", in the scene's length unit) and, with "
         "--json, in the object \"failure\" (reason: target_outside_lumen, target_near_wall, "
         "target_in_obstacle, out_of_reach, "
         "goals_touch_wall, no_path_in_time, start_invalid, goal_invalid, validation_failed, "
         "interrupted, undecided (the diagnosis's time ran out before it could tell: a slow "
         "robot model) or invalid_input; the evidence in SI: target_wall_distance_m, "
         "target_inside and target_obstacle, "
         "closest_tip_m, closest_tip_distance_m, closest_tip_direction_error_rad (with "
         "--direction), min_penetration_m, penetration_arc_length_m, "
         "penetration_tube (1-based, outermost first) and penetration_tube_name, "
         "penetration_point_m, penetration_obstacle (the scene entry it lies on), goal counts).\n\n"
         "The trajectory file is JSON format cannula-trajectory version 1, in SI units (s, m, "
         "rad; each field name carries its unit): waypoints with time, vertex flag, translations, "
         "rotations (continuous, not wrapped), psi, tip position and quaternion (world frame), "
         "clearance, stability margin (with --backbone, backbone_m, the points, and "
         "backbone_spacing_m, their spacing); and \"plan\", the query it solves: target and "
         "tolerances, "
         "seed, planner, --time, simplification, clearance, margin and capsule length, the "
         "scene, robot and environment files with their SHA-256 (as sha256sum prints it), the "
         "software version and the command line. Each straight segment between path vertices is "
         "executed "
         "rest to rest with a synchronised trapezoidal velocity profile. The CSV has one row per "
         "waypoint: time_s, each joint, tip_x_m..tip_z_m, clearance_m, stability_margin.";
}

std::string validateFooter() {
  return "Checks: robot and joint names, joint limits, speeds and accelerations (the --max-* "
         "limits; default the limits the file was timed with), the snap-free motion check along "
         "the waypoints from the first one's canonical state (snap, margin, clearance, base "
         "inside; clearance, margin and capsule length default to those of the file's recorded "
         "query, else to plan's; JSON checked_against says which were used), and the recorded "
         "psi, tip, clearance, stability margin and backbone points (sampled again at the file's "
         "backbone_spacing_m; points without it are a malformed file) of every waypoint against "
         "recomputation (state_mismatch; a summary that disagrees with the waypoints, or a key "
         "the format does not have, is a malformed file), and, "
         "when the file records its query (files "
         "written by cannula plan do), that the last waypoint reaches the recorded target "
         "(target_missed otherwise; JSON target_checked says whether it was checked). Where the "
         "scene given, its robot or its environment files differ from those recorded (by "
         "SHA-256), or a recorded input file differs now, that is a warning naming both. "
         "Messages in "
         "the scene's length unit and degrees.\n\n" +
         exitCodesText(
             {{kExitOk, "valid"},
              {kExitTrajectoryInvalid,
               "invalid (the reason and the first failing waypoint are printed)"},
              {kExitUsage, "invalid input or usage (unreadable or malformed file, bad scene)"},
              {kExitInternal}});
}

}  // namespace

void registerPlanCommands(CLI::App& app, Action& action) {
  const char* kJsonHelp = "print one JSON object on stdout instead of text";
  {
    auto args = std::make_shared<PlanArgs>();
    CLI::App* sub = app.add_subcommand(
        "plan",
        "Plan a snap-free, collision-free motion from the start (default: fully retracted) until "
        "the tip reaches --target, and write it as a time-parametrised trajectory. Lengths in "
        "the scene's length_unit, angles in degrees.");
    sub->footer(planFooter());
    sub->add_option("--scene", args->scene, "scene file (YAML)")->required();
    sub->add_option("--target", args->target, "tip target x,y,z in the world frame (length unit)")
        ->required();
    sub->add_option("--tolerance", args->tolerance,
                    "tip position tolerance (length unit; default 1 mm)");
    auto* dir = sub->add_option("--direction", args->direction,
                                "tip direction dx,dy,dz in the world frame (any non-zero length)");
    sub->add_option("--angle-tolerance", args->angle_tolerance,
                    "tip direction tolerance (deg, above 0, at most 180; default 5.73 = 0.1 rad)")
        ->needs(dir);
    sub->add_option("--planner", args->planner,
                    "deploy (default), rrtconnect, rrtstar, prmstar, bitstar, kpiece, bitrrt, "
                    "bkpiece, lazyprm or stride");
    sub->add_option("--time", args->time,
                    "wall-clock budget of the whole query (s; default 1; with --iterations a "
                    "safety net, default 3600)");
    auto* iterations = sub->add_option(
        "--iterations", args->iterations,
        "deterministic mode: at most this many planner iterations, goal states by a count of IK "
        "queries, nothing bounded by the wall clock, so a seed gives the same path on any "
        "machine (not prmstar, lazyprm)");
    sub->add_option("--goal-attempts", args->goal_attempts,
                    "with --iterations: IK queries for goal states (default 200)")
        ->needs(iterations);
    sub->add_option("--seed", args->seed, "random seed (default 1)");
    sub->add_option("--start-translation", args->start_translation,
                    "start translations, one per tube (length unit; default retracted)");
    sub->add_option("--start-rotation", args->start_rotation,
                    "start rotations, one per tube (deg; default 0)");
    sub->add_option("--clearance", args->clearance,
                    "required clearance from the walls (length unit; default 0.2 mm)");
    sub->add_option("--min-margin", args->min_margin,
                    "smallest stability margin accepted (0 to 1; default 0.05)");
    addLimitOptions(sub, args->limits);
    sub->add_flag("--no-simplify", args->no_simplify, "keep the planner's path as found");
    sub->add_flag("--backbone", args->backbone,
                  "store backbone points (world frame, 2 mm apart) with each waypoint");
    sub->add_option("--out", args->out, "trajectory file to write (JSON)")->required();
    sub->add_option("--csv", args->csv, "also write the trajectory as CSV");
    sub->add_flag("--json", args->json, kJsonHelp);
    auto* quiet = sub->add_flag("--quiet", args->quiet,
                                "no progress on stderr (phases, and the planning line)");
    sub->add_flag("--progress", args->progress,
                  "a progress line every second while planning (elapsed time, goal states, "
                  "paths found, best length) even when stderr is not a terminal (on a terminal "
                  "it is the default)")
        ->excludes(quiet);
    sub->callback([args, &action] { action = [args] { return runPlan(*args); }; });
  }
  {
    auto args = std::make_shared<ValidateArgs>();
    CLI::App* sub = app.add_subcommand(
        "validate",
        "Re-check a trajectory file against a scene, independently of how it was made.");
    sub->footer(validateFooter());
    sub->add_option("--scene", args->scene, "scene file (YAML)")->required();
    sub->add_option("--trajectory", args->trajectory, "trajectory file (JSON, from cannula plan)")
        ->required();
    sub->add_option("--clearance", args->clearance,
                    "required clearance from the walls (length unit; default the file's recorded "
                    "clearance, else 0.2 mm)");
    sub->add_option("--min-margin", args->min_margin,
                    "smallest stability margin accepted (0 to 1; default the file's recorded "
                    "margin, else 0.05)");
    addLimitOptions(sub, args->limits, true);
    sub->add_flag("--json", args->json, kJsonHelp);
    sub->callback([args, &action] { action = [args] { return runValidate(*args); }; });
  }
}

}  // namespace cannula::cli

/// \file
/// `cannula tasks`: every task of a task file planned in one airway (planning/task_runner.hpp),
/// one trajectory per solved task and a summary table (commands.hpp).

#include <algorithm>
#include <chrono>
#include <csignal>
#include <cstdio>
#include <filesystem>
#include <iostream>
#include <map>
#include <memory>
#include <nlohmann/json.hpp>
#include <set>
#include <sstream>
#include <string>
#include <vector>

#include "cannula/environment/plausibility.hpp"
#include "cannula/environment/scene.hpp"
#include "cannula/error.hpp"
#include "cannula/io/atomic_file.hpp"
#include "cannula/io/file_digest.hpp"
#include "cannula/io/scene_file.hpp"
#include "cannula/io/task_file.hpp"
#include "cannula/planning/ompl_setup.hpp"
#include "cannula/planning/planner.hpp"
#include "cannula/planning/task_runner.hpp"
#include "cannula/planning/trajectory.hpp"
#include "cli_util.hpp"
#include "command_support.hpp"
#include "commands.hpp"
#include "failure_json.hpp"
#include "interrupt.hpp"

namespace cannula::cli {

namespace {

using json = nlohmann::json;
namespace fs = std::filesystem;

/// Throws cannula::Error "<what>: no such file: <path><hint>" unless path is a regular file (a
/// folder, a name too long and the like included, with the system's reason).
void requireRegularFile(const std::string& path, const std::string& what, const std::string& hint) {
  std::error_code ec;
  const fs::file_status st = fs::status(path, ec);
  if (ec && ec != std::errc::no_such_file_or_directory)
    throw Error(what + ": cannot read " + path + ": " + ec.message());
  if (fs::is_directory(st)) throw Error(what + ": expected a file, got the directory " + path);
  if (!fs::is_regular_file(st)) throw Error(what + ": no such file: " + path + hint);
}

/// The absolute, normalised path (what the task scenes name).
std::string absolutePath(const std::string& path, const std::string& what) {
  std::error_code ec;
  const fs::path p = fs::absolute(path, ec);
  if (ec) throw Error(what + ": cannot resolve " + path + ": " + ec.message());
  return p.lexically_normal().string();
}

/// Makes the output folder and the missing ones above it; on failure removes the folders it
/// made (so a refused run leaves no folder behind) and throws cannula::Error.
void makeOutputDirectory(const std::string& dir) {
  std::vector<fs::path> made;  // the folders that did not exist, outermost last
  std::error_code ec;
  for (fs::path p = fs::absolute(dir, ec).lexically_normal(); !ec && !p.empty();
       p = p.parent_path()) {
    if (fs::exists(p, ec) || ec) break;
    made.push_back(p);
    if (p == p.parent_path()) break;
  }
  std::error_code create_ec;
  fs::create_directories(dir, create_ec);
  std::error_code check_ec;
  if (create_ec || !fs::is_directory(dir, check_ec)) {
    for (const fs::path& p : made) {
      std::error_code ignored;
      fs::remove(p, ignored);  // only an empty folder this call made
    }
    throw Error("--out-dir: cannot create the directory '" + dir +
                "': " + (create_ec ? create_ec.message() : std::string("not a directory")) +
                " (nothing was written)");
  }
}
using Clock = std::chrono::steady_clock;

struct TasksArgs {
  std::string tasks, mesh, robot, out_dir, time, seed = "1", jobs = "0", planner = "deploy",
                                                 mesh_unit = "mm", tolerance, iterations;
  bool json = false, quiet = false;
};

/// A number with round-trip precision, locale-independent (for the scene files).
std::string exact(double v) { return json(v).dump(); }

/// Seconds with two decimals, for the progress lines.
std::string seconds2(double s) {
  char text[32];
  std::snprintf(text, sizeof text, "%.2f", s);
  return text;
}

/// A file-name stem for a task id: its letters, digits, '.', '-' and '_', every other byte
/// replaced by '_' (a leading '.' too), at most its first 160 bytes (so that the stem, a
/// "-N" that makes it unique and ".trajectory.json" fit a file name of 255 bytes); "task" when
/// nothing is left.
std::string fileStem(const std::string& id) {
  std::string s;
  for (const char c : id.substr(0, 160)) {
    const bool ok = (c >= 'a' && c <= 'z') || (c >= 'A' && c <= 'Z') || (c >= '0' && c <= '9') ||
                    c == '-' || c == '_' || (c == '.' && !s.empty());
    s += ok ? c : '_';
  }
  return s.empty() ? std::string("task") : s;
}

/// The scene file text of one task (lengths in mm): the robot, the airway as a lumen and the
/// task's base pose as a matrix.
std::string sceneText(const std::string& robot, const std::string& mesh,
                      const std::string& mesh_unit, const Eigen::Isometry3d& world_from_base,
                      const std::string& comment) {
  std::ostringstream s;
  s << comment << "length_unit: mm\nrobot: " << jsonText(json(robot))
    << "\nbase_pose:\n  matrix:\n";
  const Eigen::Matrix4d m = world_from_base.matrix();
  for (int r = 0; r < 4; ++r) {
    s << "    - [";
    for (int c = 0; c < 4; ++c) {
      const double v = (c == 3 && r < 3) ? m(r, c) * 1e3 : m(r, c);
      s << (c ? ", " : "") << exact(v);
    }
    s << "]\n";
  }
  s << "environment:\n  - {type: mesh, file: " << jsonText(json(mesh))
    << ", length_unit: " << mesh_unit << ", role: lumen}\n";
  return s.str();
}

/// The summary's reason: the failure reason, or the status where plan() gave none.
std::string reasonOf(const planning::PlanResult& r) {
  if (r.failure.reason != planning::FailureReason::None)
    return planning::toString(r.failure.reason);
  if (r.status != planning::PlanStatus::Solved) return planning::toString(r.status);
  return "none";
}

std::string explanationOf(const planning::PlanResult& r) {
  if (!r.failure.explanation.empty()) return r.failure.explanation;
  return r.status == planning::PlanStatus::Solved ? std::string() : r.message;
}

/// mm, or null.
json mm(double metres) { return number(metres * 1e3); }

/// The columns of summary.csv, in order (summary.jsonl has the same keys, and `failure`).
const std::vector<std::string> kColumns = {
    "index",         "id",          "status",           "reason",     "explanation",
    "plan_time_s",   "goal_states", "min_clearance_mm", "min_margin", "target_error_mm",
    "path_vertices", "seed",        "trajectory",       "scene",      "message",
    "warnings"};

/// One CSV cell (RFC 4180: quoted when it holds a comma, a quote or a line break).
std::string csvCell(const json& v) {
  std::string text;
  if (v.is_null()) return text;
  if (v.is_string()) {
    text = v.get<std::string>();
  } else {
    text = jsonText(v);
  }
  if (text.find_first_of(",\"\r\n") == std::string::npos) return text;
  std::string q = "\"";
  for (const char c : text) q += c == '"' ? std::string("\"\"") : std::string(1, c);
  return q + "\"";
}

int runTasksCommand(const TasksArgs& a) {
  // SIGINT and SIGTERM stop the run (polled by every query); the finished tasks are written.
  installInterruptHandler();
  const Clock::time_point t0 = Clock::now();

  // Everything is checked before anything is written.
  planning::PlanRequest request;
  request.time = 5.0;
  if (!a.iterations.empty()) {
    // Deterministic: counts end each query; the time (default an hour) is only a safety net.
    request.max_iterations = parseInteger(a.iterations, "--iterations", 1, 100000000);
    request.time = 3600.0;
  }
  if (!a.time.empty()) request.time = parsePositive(a.time, "--time").value;
  request.seed = parseUnsigned64(a.seed, "--seed");
  planning::requirePlannerName(a.planner, "--planner");
  request.planner = a.planner;
  if (!a.tolerance.empty())
    request.target.tolerance = parsePositive(a.tolerance, "--tolerance").value * 1e-3;
  const int jobs = parseInteger(a.jobs, "--jobs", 0, 4096);
  const LengthScale mesh_unit = LengthScale::of(a.mesh_unit, "--mesh-unit");

  const io::TaskFile task_file = io::loadTaskFile(a.tasks);
  std::string mesh = a.mesh;
  if (mesh.empty()) {
    if (task_file.mesh.empty())
      throw Error("--mesh: required, since the task file " + a.tasks + " names no mesh");
    mesh = task_file.mesh;
    requireRegularFile(mesh, a.tasks + ": mesh", " (or give --mesh)");
  } else {
    requireRegularFile(mesh, "--mesh", "");
  }
  requireRegularFile(a.robot, "--robot", "");
  const std::string mesh_path = absolutePath(mesh, "--mesh");
  const std::string robot_path = absolutePath(a.robot, "--robot");
  if (a.out_dir.empty()) throw Error("--out-dir: expected a directory, got ''");
  {
    std::error_code ec;
    const fs::file_status st = fs::status(a.out_dir, ec);
    if (ec && ec != std::errc::no_such_file_or_directory)
      throw Error("--out-dir: cannot use '" + a.out_dir + "': " + ec.message());
    if (fs::exists(st) && !fs::is_directory(st))
      throw Error("--out-dir: expected a directory, got the file '" + a.out_dir + "'");
  }

  // The airway is loaded once; each task's scene shares it (Scene::withBase).
  const std::string source = "cannula tasks (--robot " + a.robot + ", --mesh " + mesh + ")";
  const environment::Scene scene(io::parseSceneSpec(
      sceneText(robot_path, mesh_path, mesh_unit.unit, Eigen::Isometry3d::Identity(), ""), source));
  const kinematics::RobotModel& model = scene.robot();
  warn(environment::sceneWarnings(scene, mesh_unit.unit, mesh_unit.metres));
  const std::vector<io::PlanningTask>& tasks = task_file.tasks;

  planning::TaskRunOptions options;
  options.request_template = request;
  options.request_template.should_stop = [] { return interruptRequested(); };
  options.jobs = jobs;
  {
    // The request is checked (for the first task) before the output folder is made.
    planning::PlanRequest first = request;
    first.start = planning::retractedConfiguration(model);
    first.target.position = tasks.front().target;
    planning::requireValid(first, model);
  }

  // File names: one stem per task, made unique.
  std::vector<std::string> stems;
  {
    std::set<std::string> used = {"summary"};
    for (std::size_t i = 0; i < tasks.size(); ++i) {
      std::string s = fileStem(tasks[i].id);
      while (used.count(s)) s += "-" + std::to_string(i);
      used.insert(s);
      stems.push_back(s);
    }
  }

  {
    // No file this run writes may be one of its inputs (a task file kept in the output folder
    // under a name the run writes).
    const fs::path out(a.out_dir);
    std::vector<NamedPath> outputs = {{(out / "summary.jsonl").string(), "--out-dir's summary"},
                                      {(out / "summary.csv").string(), "--out-dir's summary"}};
    for (const std::string& stem : stems) {
      outputs.push_back({(out / (stem + ".scene.yaml")).string(), "--out-dir's task scene"});
      outputs.push_back({(out / (stem + ".trajectory.json")).string(), "--out-dir's trajectory"});
    }
    requireDistinctFiles(outputs,
                         {{a.tasks, "--tasks"}, {mesh_path, "--mesh"}, {robot_path, "--robot"}});
  }
  makeOutputDirectory(a.out_dir);

  // What each trajectory records of its inputs (its own scene file's digest is added per task).
  const std::vector<io::FileDigest> shared_digests = {
      {"robot", robot_path, io::fileSha256(robot_path)},
      {"environment[0]", mesh_path, io::fileSha256(mesh_path)},
      {"tasks", absolutePath(a.tasks, "--tasks"), io::fileSha256(a.tasks)}};

  std::size_t solved_so_far = 0;
  const planning::TaskProgressFn progress = [&](const planning::TaskOutcome& o,
                                                std::size_t finished, std::size_t total) {
    if (o.solved()) ++solved_so_far;
    if (a.quiet) return;
    std::ostringstream line;
    line << '[' << finished << '/' << total << "] " << o.id << ": ";
    if (o.solved()) {
      line << "solved in " << seconds2(o.result.total_time) << " s";
    } else {
      line << reasonOf(o.result);
      if (o.ran) line << " after " << seconds2(o.result.total_time) << " s";
      const std::string why = explanationOf(o.result);
      if (!why.empty()) line << ": " << why;
    }
    line << " (" << solved_so_far << " solved so far)\n";
    std::cerr << line.str() << std::flush;
  };
  const std::vector<planning::TaskOutcome> outcomes =
      planning::runTasks(scene, tasks, options, progress);

  // Per task: its scene file (every task: `cannula plan --scene` reruns it, `cannula validate`
  // re-checks its trajectory) and, when solved, its trajectory.
  const fs::path dir(a.out_dir);
  std::string jsonl, csv;
  for (std::size_t k = 0; k < kColumns.size(); ++k) csv += (k ? "," : "") + kColumns[k];
  csv += '\n';
  std::map<std::string, int> reasons;
  int solved = 0, interrupted = 0;
  const std::vector<std::string> run_warnings = warningsSoFar();
  for (std::size_t i = 0; i < outcomes.size(); ++i) {
    const planning::TaskOutcome& o = outcomes[i];
    const planning::PlanResult& r = o.result;
    const std::string scene_name = stems[i] + ".scene.yaml";
    const std::string traj_name = stems[i] + ".trajectory.json";
    const std::string scene_file = (dir / scene_name).string();
    const std::string traj_file = (dir / traj_name).string();
    const std::string scene_text =
        sceneText(robot_path, mesh_path, mesh_unit.unit, tasks[i].world_from_base,
                  "# Task " + jsonText(json(o.id)) + " of " + jsonText(json(a.tasks)) +
                      " (written by cannula tasks; base pose re-orthonormalised, lengths in "
                      "mm).\n# Re-check its trajectory: cannula validate --scene " +
                      scene_name + " --trajectory " + traj_name + "\n");
    io::writeFileAtomically(scene_file, scene_text);
    if (o.solved()) {
      ++solved;
      planning::TrajectoryOptions topt;
      topt.world_from_base = tasks[i].world_from_base;
      planning::Trajectory traj =
          planning::timeParametrize(model, r.check, r.path, planning::JointLimits{}, topt);
      traj.scene = scene_file;
      traj.length_unit = "mm";
      traj.planner = r.planner.empty() ? request.planner : r.planner;
      traj.record = planning::planRecord(planning::taskRequest(request, model, tasks[i]), r);
      traj.record->files = {
          {"scene", absolutePath(scene_file, "--out-dir"), io::sha256Hex(scene_text)}};
      traj.record->files.insert(traj.record->files.end(), shared_digests.begin(),
                                shared_digests.end());
      traj.record->command_line = commandLine();
      io::writeFileAtomically(traj_file, planning::trajectoryJson(traj));
    } else {
      // A trajectory left by an earlier run in this folder is not this run's answer.
      std::error_code ignored;
      fs::remove(traj_file, ignored);
      ++reasons[reasonOf(r)];
      if (r.status == planning::PlanStatus::Interrupted) ++interrupted;
    }
    json row = {{"index", o.index},
                {"id", o.id},
                {"status", planning::toString(r.status)},
                {"reason", reasonOf(r)},
                {"explanation", explanationOf(r)},
                {"plan_time_s", o.ran ? json(r.total_time) : json(nullptr)},
                {"goal_states", r.goal_states},
                {"min_clearance_mm", mm(o.min_clearance)},
                {"min_margin", number(o.min_margin)},
                {"target_error_mm", mm(o.target_error)},
                {"path_vertices", r.path.size()},
                {"seed", std::to_string(o.seed)},
                {"trajectory", o.solved() ? json(traj_name) : json(nullptr)},
                {"scene", scene_name},
                {"message", r.message},
                // What the run warned of (a mesh out of scale with the robot for a wrong
                // --mesh-unit, an implausible robot), kept with each row, since the row alone is
                // what a later reader of the table sees; null when nothing.
                {"warnings", run_warnings.empty() ? json(nullptr) : json(run_warnings)}};
    for (std::size_t k = 0; k < kColumns.size(); ++k)
      csv += (k ? "," : "") + csvCell(row[kColumns[k]]);
    csv += '\n';
    if (!o.solved()) row["failure"] = failureJson(r.failure, model);
    jsonl += jsonText(row) + '\n';
  }
  const std::string jsonl_file = (dir / "summary.jsonl").string();
  const std::string csv_file = (dir / "summary.csv").string();
  io::writeFileAtomically(jsonl_file, jsonl);
  io::writeFileAtomically(csv_file, csv);

  const double seconds = std::chrono::duration<double>(Clock::now() - t0).count();
  // A signal that came after the last task had finished stopped nothing: the run is complete.
  const bool stopped = interruptRequested() && interrupted > 0;
  const int code = stopped                                    ? kExitInterrupted
                   : solved == static_cast<int>(tasks.size()) ? kExitOk
                                                              : kExitTasksUnsolved;
  if (a.json) {
    json reasons_json = json::object();
    for (const auto& [reason, n] : reasons) reasons_json[reason] = n;
    json j = {{"command", "tasks"},
              {"tasks_file", a.tasks},
              {"mesh", mesh},
              {"robot", a.robot},
              {"robot_name", model.name()},
              {"out_dir", a.out_dir},
              {"status", stopped           ? "interrupted"
                         : code == kExitOk ? "all_solved"
                                           : "some_unsolved"},
              {"tasks", tasks.size()},
              {"solved", solved},
              {"interrupted", interrupted},
              {"reasons", reasons_json},
              {"planner", request.planner},
              {"time_s", request.time},
              {"seed", std::to_string(request.seed)},
              {"wall_time_s", seconds},
              {"files", {{"summary_jsonl", jsonl_file}, {"summary_csv", csv_file}}}};
    emit(j);
  } else {
    std::ostringstream s;
    s << "solved " << solved << " of " << tasks.size() << " tasks in " << fmt(seconds) << " s";
    if (!reasons.empty()) {
      s << " (unsolved:";
      bool first = true;
      for (const auto& [reason, n] : reasons) {
        s << (first ? " " : ", ") << n << ' ' << reason;
        first = false;
      }
      s << ')';
    }
    if (stopped) s << "; interrupted by " << (interruptSignal() == SIGTERM ? "SIGTERM" : "SIGINT");
    s << "\nwrote " << csv_file << ", " << jsonl_file << " and " << solved << " trajectories\n";
    std::cout << s.str();
  }
  return code;
}

std::string tasksFooter() {
  return "Each task is planned from the fully retracted configuration to its target, in the "
         "airway with the robot's base at the task's base pose (lengths of the task file in its "
         "units, default mm; base poses re-orthonormalised within 1e-5). Each task's seed is "
         "derived from --seed and its id (the summary's `seed` column: `cannula plan --seed "
         "<it>` on the task's scene file reproduces it, up to time-budget effects). Written into "
         "--out-dir, each file atomically: <id>.scene.yaml for every task (robot, airway, base "
         "pose; what `cannula validate --scene` needs), <id>.trajectory.json for every solved "
         "task (the format of `cannula plan --out`; a stale one of an unsolved task is removed), "
         "summary.jsonl (one JSON object per task) and summary.csv (RFC 4180 quoting), columns " +
         [] {
           std::string c;
           for (const std::string& k : kColumns) c += (c.empty() ? "" : ", ") + k;
           return c;
         }() +
         ". Lengths in the summary in mm; `warnings` repeats in each row what the run warned of "
         "on stderr (a wrong --mesh-unit makes the mesh out of scale; null when nothing).\n\n" +
         exitCodesText({{kExitOk, "every task solved"},
                        {kExitTasksUnsolved, "the run completed, some tasks are unsolved"},
                        {kExitUsage,
                         "invalid input or usage (bad task file, missing mesh or robot, bad "
                         "option; nothing written)"},
                        {kExitInterrupted,
                         "interrupted by SIGINT or SIGTERM: the queries under way stop, the "
                         "finished tasks are written, the others marked interrupted"},
                        {kExitInternal}});
}

}  // namespace

void registerTasksCommand(CLI::App& app, Action& action) {
  auto args = std::make_shared<TasksArgs>();
  CLI::App* sub = app.add_subcommand(
      "tasks",
      "Plan every task of a task file (JSON: tasks with id, base_pose 4x4 and target) in one "
      "airway, in parallel, and write a trajectory per solved task and a summary per task. "
      "Lengths in mm.");
  sub->footer(tasksFooter());
  sub->add_option("--tasks", args->tasks, "task file (JSON)")->required();
  sub->add_option("--mesh", args->mesh,
                  "airway surface mesh, the lumen (default: the task file's `mesh`)");
  sub->add_option("--robot", args->robot, "robot description file (YAML)")->required();
  sub->add_option("--out-dir", args->out_dir, "folder to write into (made when missing)")
      ->required();
  sub->add_option("--time", args->time,
                  "wall-clock budget per task (s; default 5; with --iterations a safety net, "
                  "default 3600)");
  sub->add_option("--iterations", args->iterations,
                  "deterministic mode, as plan --iterations: the same seed gives the same "
                  "results on any machine and with any --jobs (not prmstar, lazyprm, kpiece, "
                  "stride)");
  sub->add_option("--seed", args->seed, "random seed of the run (default 1)");
  sub->add_option("--jobs", args->jobs, "tasks planned at once (default 0: every hardware thread)");
  sub->add_option("--planner", args->planner,
                  "deploy (default), rrtconnect, rrtstar, prmstar, bitstar, kpiece, bitrrt, "
                  "bkpiece, lazyprm or stride (as plan)");
  sub->add_option("--tolerance", args->tolerance, "tip position tolerance (mm; default 1)");
  sub->add_option("--mesh-unit", args->mesh_unit,
                  "length unit of the mesh file: m, cm, mm, um or in (default mm)");
  sub->add_flag("--json", args->json, kJsonHelp);
  sub->add_flag("--quiet", args->quiet, "no progress line per task on stderr");
  sub->callback([args, &action] { action = [args] { return runTasksCommand(*args); }; });
}

}  // namespace cannula::cli

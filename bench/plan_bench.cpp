// plan_bench: OMPL planners on planning tasks in airways, with ompl::tools::Benchmark (see
// bench/README.md, "Planning").
//
//     plan_bench [--tasks synthetic|real|all] [--runs N] [--time S] [--planners a,b,...]
//                [--real-runs N] [--real-planners a,b,...] [--real-limit K] [--threads T]
//                [--airways DIR] [--robot FILE] [--synthetic-tasks FILE] [--out-dir DIR]
//                [--logs none|one|all] [--seed S] [--goal-samples N] [--only SUBSTRING]
//                [--range M] [--plan-check N] [--plan-check-set synthetic|real|all]
//                [--plan-check-planner NAME]
//
// A --planners / --real-planners entry is a planner name (allocatePlanner) or
// NAME:PARAM=VALUE/PARAM=VALUE... with OMPL planner parameters (e.g.
// deploy:deployment_bias=0.8/range=0.01), so variants of one planner run side by side.
//
// Per task: a Scene (the airway mesh as lumen, the robot, the task's base pose; written as a
// temporary scene file under /tmp and loaded with Scene::load) and a PlanningContext
// (planning_context.hpp) of the request a user would make: start = the fully retracted robot,
// the task's target with 1 mm tolerance, plan()'s defaults otherwise. The bench drives the
// context's steps, so it runs plan()'s pipeline: checkStart(); sampleGoals() once per task (4
// goal states within 0.3 of the budget, up to 0.8 when none is found; when still none, plan()'s
// diagnosis says why (PlanResult::failure) and a longer search of 3 s tells an unreachable
// target from one the short search missed; a target outside the lumen ends it before any IK
// query), so every run of
// every planner sees the same goal states. Then ompl::tools::Benchmark runs each planner `runs`
// times for `time` seconds on the context's SimpleSetup. A post-run event does what plan()
// does after solving, with the context's own steps: acceptSolution() (exact solutions only),
// simplify() (plan()'s seeded simplifier) and finalCheck() (start to end, falling back to the
// unsimplified path), and stores "valid BOOLEAN" (exact solution and a valid path),
// "min_clearance REAL" (m), "valid length REAL" (m, the state space's metric) and "validation
// time REAL" (s, simplification and final check) as run properties, so they are in the OMPL
// logs (Planner Arena) too.
//
// Outputs in --out-dir (default bench/results of the source tree):
//   plan_summary.csv  one row per task set and planner (with the tasks per failure reason)
//   plan_tasks.csv    one row per task set, task and planner (goal states, the failure reason
//                     of planning/diagnosis.hpp with its evidence, classification)
//   plan_logs/<set>/<task>.log  OMPL benchmark logs (--logs all; `one`: the first task of each
//                               set only; `none`: no logs)
// Units in the CSV files: times in s, lengths in mm (path length in m of the joint-space metric).
#include <ompl/tools/benchmark/Benchmark.h>
#include <ompl/util/Console.h>
#include <ompl/util/RandomNumbers.h>
#include <unistd.h>

#include <atomic>
#include <chrono>
#include <cstdio>
#include <ctime>
#include <filesystem>
#include <fstream>
#include <iomanip>
#include <iostream>
#include <limits>
#include <map>
#include <mutex>
#include <nlohmann/json.hpp>
#include <random>
#include <sstream>
#include <thread>

#include "bench_common.hpp"
#include "cannula/environment/scene.hpp"
#include "cannula/error.hpp"
#include "cannula/io/scene_file.hpp"
#include "cannula/kinematics/sampling.hpp"
#include "cannula/planning/ompl_context.hpp"
#include "cannula/planning/planner.hpp"
#include "cannula/planning/planning_context.hpp"

namespace ob = ompl::base;
namespace fs = std::filesystem;
using cannula::Error;
using cannula::kinematics::Configuration;
using namespace cannula::planning;
using Clock = std::chrono::steady_clock;

namespace {

double seconds(Clock::time_point since) {
  return std::chrono::duration<double>(Clock::now() - since).count();
}

struct Task {
  std::string set;  // "synthetic" or "real"
  std::string id;
  std::string mesh;                                    // absolute path (mm)
  Eigen::Matrix4d base = Eigen::Matrix4d::Identity();  // mm
  Eigen::Vector3d target = Eigen::Vector3d::Zero();    // mm
  double min_lumen_radius = std::nan("");              // mm, from the task file
  double mesh_clearance_target = std::nan("");         // mm (real tasks only)
  double straight = std::nan("");                      // mm
};

std::vector<std::string> split(const std::string& s) {
  std::vector<std::string> out;
  std::stringstream in(s);
  std::string item;
  while (std::getline(in, item, ','))
    if (!item.empty()) out.push_back(item);
  return out;
}

std::vector<Task> readTasks(const std::string& file, const std::string& set,
                            const std::string& mesh) {
  std::ifstream in(file);
  if (!in) throw Error(file + ": cannot open the tasks file");
  const nlohmann::json j = nlohmann::json::parse(in);
  std::vector<Task> tasks;
  for (const auto& t : j.at("tasks")) {
    Task k;
    k.set = set;
    k.id = t.at("id").get<std::string>();
    k.mesh = mesh;
    for (int r = 0; r < 4; ++r)
      for (int c = 0; c < 4; ++c) k.base(r, c) = t.at("base_pose").at(r).at(c).get<double>();
    for (int i = 0; i < 3; ++i) k.target[i] = t.at("target").at(i).get<double>();
    if (t.contains("min_lumen_radius_along_path_mm"))
      k.min_lumen_radius = t["min_lumen_radius_along_path_mm"].get<double>();
    if (t.contains("mesh_clearance_at_target_mm"))
      k.mesh_clearance_target = t["mesh_clearance_at_target_mm"].get<double>();
    // Task files print 6 decimals: the scene files' reading of a pose matrix (within
    // io::kRigidTransformTolerance, the nearest rotation) is used.
    k.base = cannula::io::rigidTransformFromMatrix(k.base, file + ": tasks[" + k.id + "].base_pose")
                 .matrix();
    k.straight = (k.target - k.base.topRightCorner<3, 1>()).norm();
    tasks.push_back(k);
  }
  return tasks;
}

/// The scene of a task, through a temporary scene file (Scene::load is the only way in).
cannula::environment::Scene loadScene(const Task& task, const std::string& robot,
                                      const std::string& tmp_dir) {
  const std::string path = tmp_dir + "/" + task.id + ".yaml";
  {
    std::ofstream f(path);
    f << std::setprecision(17) << "length_unit: mm\nrobot: " << robot
      << "\nbase_pose:\n  matrix:\n";
    for (int r = 0; r < 4; ++r) {
      f << "    - [";
      for (int c = 0; c < 4; ++c) f << (c ? ", " : "") << task.base(r, c);
      f << "]\n";
    }
    f << "environment:\n  - {type: mesh, file: " << task.mesh
      << ", length_unit: mm, role: lumen}\n";
    if (!f) throw Error(path + ": cannot write the temporary scene file");
  }
  cannula::environment::Scene scene = cannula::environment::Scene::load(path);
  std::remove(path.c_str());
  return scene;
}

struct RunRecord {
  bool exact = false, approximate = false, valid = false;
  double time = 0.0;        // s, OMPL's solve time
  double length = 0.0;      // m, state-space metric
  double clearance = 0.0;   // m
  double validation = 0.0;  // s
  std::string failure;      // why a run with an exact solution failed validation
};

struct TaskResult {
  Task task;
  int goal_states = 0;
  int goal_attempts = 0;
  double goal_time = 0.0;     // s
  bool deep_search = false;   // the short goal search found nothing
  std::string start_problem;  // non-empty when the start or scene is invalid
  // Why a task has no goal states or an invalid start: the library's diagnosis
  // (planning/diagnosis.hpp), as plan() reports it.
  FailureDiagnosis failure;
  std::map<std::string, std::vector<RunRecord>> runs;  // per planner
};

struct Options {
  int runs = 50, real_runs = 10, threads = 2, real_limit = 0, goal_samples = 4;
  int plan_check = 0;                                            // plan() calls per task (0: none)
  std::string plan_check_set = "synthetic", plan_check_planner;  // empty: plan()'s default
  double time = 1.0;
  double range = 0.0;  // m; 0: OMPL's default
  std::vector<std::string> planners, real_planners;
  std::string logs = "all";
  std::string robot, out_dir, tmp_dir;
};

/// A planner from a --planners entry: NAME or NAME:PARAM=VALUE/PARAM=VALUE... (OMPL planner
/// parameters, e.g. deploy:deployment_bias=0.8/range=0.01); the entry is the planner's name in
/// the tables and logs.
ob::PlannerPtr makePlanner(const std::string& entry, const ob::SpaceInformationPtr& si,
                           double range) {
  const std::size_t colon = entry.find(':');
  const ob::PlannerPtr planner = allocatePlanner(entry.substr(0, colon), si, range);
  if (colon != std::string::npos) {
    std::stringstream in(entry.substr(colon + 1));
    std::string item;
    while (std::getline(in, item, '/')) {
      const std::size_t eq = item.find('=');
      if (eq == std::string::npos ||
          !planner->params().setParam(item.substr(0, eq), item.substr(eq + 1)))
        throw Error("planner " + entry + ": cannot set the parameter \"" + item + "\"");
    }
    planner->setName(entry);
  }
  return planner;
}

std::mutex print_mutex;
void say(const std::string& s) {
  std::lock_guard<std::mutex> lock(print_mutex);
  std::cout << s << std::endl;
}

TaskResult runTask(const Task& task, const Options& opt, bool write_log) {
  TaskResult res;
  res.task = task;
  const cannula::environment::Scene scene = loadScene(task, opt.robot, opt.tmp_dir);
  const cannula::kinematics::RobotModel& model = scene.robot();
  const std::vector<std::string>& planners = task.set == "real" ? opt.real_planners : opt.planners;
  const int runs = task.set == "real" ? opt.real_runs : opt.runs;

  // plan()'s pipeline: the request of a user (1 mm tolerance, plan()'s defaults otherwise).
  PlanRequest request;
  request.start = retractedConfiguration(model);
  request.target.position = task.target * 1e-3;
  request.time = opt.time;
  request.seed = 1;
  request.range = opt.range;
  request.goal_samples = opt.goal_samples;
  PlanningContext context(scene, request);
  if (!context.checkStart()) {
    res.start_problem =
        scene.baseInsideLumen() ? context.result().message : "base outside the lumen";
    res.failure = context.result().failure;
  }
  if (!res.start_problem.empty()) {
    for (const auto& p : planners) res.runs[p].resize(runs);
    return res;
  }

  // Goal states, once per task (see the file comment).
  // A target outside the lumen ends sampleGoals() before any IK query (no goal region then);
  // otherwise, when the short search finds no goal state, sampleGoals() has diagnosed why
  // (planning/diagnosis.hpp) and a longer search tells that from a search that was too short.
  const Clock::time_point g0 = Clock::now();
  if (!context.sampleGoals()) {
    res.failure = context.result().failure;
    if (tipGoal(context)) {
      res.deep_search = true;
      tipGoal(context)->addSamples(1, 20000, 3.0);
    }
  }
  const std::shared_ptr<TipGoal> goal = tipGoal(context);
  res.goal_time = seconds(g0);
  res.goal_states = goal ? static_cast<int>(goal->maxSampleCount()) : 0;
  res.goal_attempts = goal ? goal->attempts() : 0;
  if (res.goal_states == 0) {
    for (const auto& p : planners) res.runs[p].resize(runs);
    return res;
  }
  res.failure = FailureDiagnosis();

  ompl::tools::Benchmark bench(simpleSetup(context), task.id);
  bench.addExperimentParameter("goal_states", "INTEGER", std::to_string(res.goal_states));
  bench.addExperimentParameter("goal_time", "REAL", std::to_string(res.goal_time));
  std::map<const ob::Planner*, std::string> ours;
  const ob::SpaceInformationPtr si = spaceInformation(context);
  for (const auto& p : planners) {
    const ob::PlannerPtr planner = makePlanner(p, si, opt.range);
    ours[planner.get()] = p;
    bench.addPlanner(planner);
  }

  // After each run, the rest of plan()'s pipeline on the run's solution.
  bench.setPostRunEvent(
      [&](const ob::PlannerPtr& planner, ompl::tools::Benchmark::RunProperties& run) {
        RunRecord r;
        const ob::ProblemDefinitionPtr& pdef = planner->getProblemDefinition();
        r.exact = pdef->hasExactSolution();
        r.approximate = pdef->hasApproximateSolution();
        r.time = std::stod(run["time REAL"]);
        if (r.exact) {
          const Clock::time_point v0 = Clock::now();
          if (context.acceptSolution() && context.simplify()) context.finalCheck();
          const PlanResult checked = context.result();
          r.valid = checked.status == PlanStatus::Solved;
          r.validation = seconds(v0);
          if (r.valid) {
            r.clearance = checked.check.min_clearance;
            r.length = checked.path_length;
            run["min_clearance REAL"] = std::to_string(r.clearance);
            run["valid length REAL"] = std::to_string(r.length);
          } else {
            r.failure = checked.check.message;
          }
          run["validation time REAL"] = std::to_string(r.validation);
        }
        run["valid BOOLEAN"] = r.valid ? "1" : "0";
        res.runs[ours.at(planner.get())].push_back(r);
      });

  ompl::tools::Benchmark::Request req(opt.time, 8192.0, runs, 0.5, false, false, false);
  bench.benchmark(req);
  if (write_log) {
    const fs::path dir = fs::path(opt.out_dir) / "plan_logs" / task.set;
    fs::create_directories(dir);
    bench.saveResultsToFile((dir / (task.id + ".log")).string().c_str());
  }
  return res;
}

/// End to end: plan() itself (rrtconnect, the whole budget for goal sampling and planning, its
/// default settings), `count` times with seeds 1..count.
struct PlanCheck {
  int count = 0, solved = 0;
  std::map<std::string, int> status;
  std::vector<double> total_time;                                                // s, solved calls
  std::vector<double> goal_time, planning_time, simplify_time, validation_time;  // s, solved
  std::vector<int> goal_states;
};
PlanCheck planCheck(const Task& task, const Options& opt) {
  PlanCheck out;
  const cannula::environment::Scene scene = loadScene(task, opt.robot, opt.tmp_dir);
  for (int k = 1; k <= opt.plan_check; ++k) {
    PlanRequest req;
    req.start = retractedConfiguration(scene.robot());
    req.target.position = task.target * 1e-3;
    req.time = opt.time;
    req.seed = static_cast<std::uint64_t>(k);
    if (!opt.plan_check_planner.empty()) req.planner = opt.plan_check_planner;
    const PlanResult r = plan(scene, req);
    ++out.count;
    ++out.status[toString(r.status)];
    out.goal_states.push_back(r.goal_states);
    if (r.status == PlanStatus::Solved) {
      ++out.solved;
      out.total_time.push_back(r.total_time);
      out.goal_time.push_back(r.goal_time);
      out.planning_time.push_back(r.planning_time);
      out.simplify_time.push_back(r.simplify_time);
      out.validation_time.push_back(r.validation_time);
    }
  }
  return out;
}

std::string fmt(double v, int digits) {
  if (!std::isfinite(v)) return "nan";
  std::ostringstream s;
  s << std::fixed << std::setprecision(digits) << v;
  return s.str();
}

/// The failure reason of a task for one planner (toString(FailureReason), as plan() reports
/// it): the library's diagnosis for an invalid start or a task without goal states; with goal
/// states, "none" when every run gave a valid path, "validation_failed" when every failed run
/// had an exact solution that failed the final check, "no_path_in_time" otherwise.
std::string reasonOf(const TaskResult& r, const std::vector<RunRecord>& runs) {
  if (!r.start_problem.empty())
    return r.failure.reason == FailureReason::None ? toString(FailureReason::StartInvalid)
                                                   : toString(r.failure.reason);
  if (r.goal_states == 0) return toString(r.failure.reason);
  int failed = 0, invalid = 0;
  for (const RunRecord& x : runs) {
    failed += !x.valid;
    invalid += x.exact && !x.valid;
  }
  if (failed == 0) return toString(FailureReason::None);
  return toString(failed == invalid ? FailureReason::ValidationFailed
                                    : FailureReason::NoPathInTime);
}

/// Why a task failed, in words, for the report.
std::string classify(const TaskResult& r, double success) {
  if (!r.start_problem.empty()) return "start invalid (" + r.failure.explanation + ")";
  if (r.goal_states == 0) {
    if (r.failure.reason == FailureReason::TargetOutsideLumen ||
        r.failure.reason == FailureReason::TargetNearWall ||
        r.failure.reason == FailureReason::TargetInObstacle)
      return r.failure.explanation;
    return "no valid IK goal configuration in " + std::to_string(r.goal_attempts) +
           " IK queries; " + r.failure.explanation;
  }
  if (success >= 1.0) return "solved";
  if (success > 0.0) return "planner weakness (partly solved)";
  return "planner weakness (goal states exist, no path in time)";
}

}  // namespace

int main(int argc, char** argv) {
  try {
    using cannula::bench::takeFlag;
    const std::string command = [&] {
      std::string c;
      for (int i = 0; i < argc; ++i) c += (i ? " " : "") + std::string(argv[i]);
      return c;
    }();
    Options opt;
    const std::string set = takeFlag(argc, argv, "tasks", "all");
    opt.runs = std::stoi(takeFlag(argc, argv, "runs", "50"));
    opt.real_runs = std::stoi(takeFlag(argc, argv, "real-runs", "10"));
    opt.time = std::stod(takeFlag(argc, argv, "time", "1"));
    opt.threads = std::stoi(takeFlag(argc, argv, "threads", "2"));
    opt.real_limit = std::stoi(takeFlag(argc, argv, "real-limit", "0"));
    opt.planners =
        split(takeFlag(argc, argv, "planners", "rrtconnect,rrtstar,prmstar,bitstar,kpiece"));
    opt.real_planners = split(takeFlag(argc, argv, "real-planners", "rrtconnect"));
    opt.logs = takeFlag(argc, argv, "logs", "all");
    opt.range = std::stod(takeFlag(argc, argv, "range", "0"));
    opt.plan_check = std::stoi(takeFlag(argc, argv, "plan-check", "0"));
    opt.plan_check_set = takeFlag(argc, argv, "plan-check-set", "synthetic");
    opt.plan_check_planner = takeFlag(argc, argv, "plan-check-planner", "");
    opt.goal_samples = std::stoi(takeFlag(argc, argv, "goal-samples", "4"));
    const std::string only = takeFlag(argc, argv, "only", "");
    const std::string airways = takeFlag(
        argc, argv, "airways", std::string(CANNULA_SOURCE_DIR) + "/../shared/data/airways");
    opt.robot = fs::absolute(takeFlag(argc, argv, "robot",
                                      cannula::bench::defaultRobotsDir() + "/bronchial.yaml"))
                    .string();
    const std::string synthetic_file = takeFlag(
        argc, argv, "synthetic-tasks",
        std::string(CANNULA_SOURCE_DIR) + "/environments/airways/bronchial_tree_tasks.json");
    opt.out_dir =
        takeFlag(argc, argv, "out-dir", std::string(CANNULA_SOURCE_DIR) + "/bench/results");
    const std::uint32_t seed =
        static_cast<std::uint32_t>(std::stoul(takeFlag(argc, argv, "seed", "20261214")));
    if (argc > 1) throw Error(std::string("unknown argument: ") + argv[1]);
    if (set != "synthetic" && set != "real" && set != "all")
      throw Error("--tasks: expected synthetic, real or all, got " + set);
    if (opt.plan_check_set != "synthetic" && opt.plan_check_set != "real" &&
        opt.plan_check_set != "all")
      throw Error("--plan-check-set: expected synthetic, real or all, got " + opt.plan_check_set);
    if (opt.logs != "none" && opt.logs != "one" && opt.logs != "all")
      throw Error("--logs: expected none, one or all, got " + opt.logs);
    for (const auto& p : opt.planners) (void)p;  // names are checked by allocatePlanner

    ompl::RNG::setSeed(seed);
    ompl::msg::setLogLevel(ompl::msg::LOG_ERROR);
    opt.tmp_dir = "/tmp/cannula_plan_bench_" + std::to_string(static_cast<long>(::getpid()));
    fs::create_directories(opt.tmp_dir);
    fs::create_directories(opt.out_dir);

    std::vector<Task> all_tasks;
    std::vector<Task>& tasks = all_tasks;
    if (set != "real") {
      const std::string mesh =
          (fs::path(synthetic_file).parent_path() / "bronchial_tree.stl").string();
      for (auto& t : readTasks(synthetic_file, "synthetic", fs::absolute(mesh).string()))
        tasks.push_back(t);
    }
    if (set != "synthetic") {
      const fs::path root = fs::path(airways) / "medmpd";
      if (!fs::exists(root)) {
        std::cout << "real airways: " << root.string()
                  << " not found; benchmarking the synthetic tasks only (pass --airways DIR)\n";
      } else {
        int count = 0;
        for (int p = 1; p <= 9; ++p) {
          const fs::path dir = root / ("patient" + std::to_string(p));
          if (!fs::exists(dir / "tasks.json")) continue;
          for (auto& t : readTasks((dir / "tasks.json").string(), "real",
                                   fs::absolute(dir / "airway.stl").string())) {
            if (opt.real_limit > 0 && count >= opt.real_limit) break;
            tasks.push_back(t);
            ++count;
          }
        }
      }
    }

    if (!only.empty()) {  // comma-separated substrings: a task is kept when its id has one
      const std::vector<std::string> keep = split(only);
      tasks.erase(std::remove_if(tasks.begin(), tasks.end(),
                                 [&](const Task& t) {
                                   return std::none_of(keep.begin(), keep.end(),
                                                       [&](const std::string& k) {
                                                         return t.id.find(k) != std::string::npos;
                                                       });
                                 }),
                  tasks.end());
    }
    char date[32];
    const std::time_t now = std::time(nullptr);
    std::strftime(date, sizeof date, "%Y-%m-%d %H:%M", std::localtime(&now));
    std::cout << "plan_bench " << date << ", " << std::thread::hardware_concurrency() << " cores, "
              << cannula::bench::cpuModel() << "\ncommand: " << command << "\nrobot: " << opt.robot
              << "\ntasks: " << tasks.size() << ", time " << opt.time << " s, runs " << opt.runs
              << " (real: " << opt.real_runs << "), threads " << opt.threads << ", OMPL seed "
              << seed << std::endl;

    // Tasks are spread over worker threads (one Benchmark at a time per thread).
    std::vector<TaskResult> results(tasks.size());
    std::atomic<std::size_t> next{0};
    const Clock::time_point t0 = Clock::now();
    std::map<std::string, bool> first_of_set;
    for (std::size_t i = 0; i < tasks.size(); ++i)
      if (!first_of_set.count(tasks[i].set))
        first_of_set[tasks[i].set] = true, first_of_set[tasks[i].id + "#first"] = true;
    auto worker = [&] {
      for (std::size_t i; (i = next++) < tasks.size();) {
        const Clock::time_point w0 = Clock::now();
        const bool log =
            opt.logs == "all" || (opt.logs == "one" && first_of_set.count(tasks[i].id + "#first"));
        try {
          results[i] = runTask(tasks[i], opt, log);
        } catch (const std::exception& e) {
          results[i].task = tasks[i];
          results[i].start_problem = e.what();
        }
        const TaskResult& r = results[i];
        std::ostringstream s;
        s << tasks[i].set << " " << tasks[i].id << ": goal states " << r.goal_states << " ("
          << fmt(r.goal_time, 2) << " s)";
        for (const auto& [p, rs] : r.runs) {
          int ok = 0;
          for (const auto& x : rs) ok += x.valid;
          s << ", " << p << " " << ok << "/" << rs.size();
        }
        if (!r.start_problem.empty()) s << " [" << r.start_problem << "]";
        s << " (" << fmt(seconds(w0), 1) << " s; " << fmt(seconds(t0), 0) << " s elapsed)";
        say(s.str());
      }
    };
    std::vector<std::thread> pool;
    for (int k = 0; k < std::max(1, opt.threads); ++k) pool.emplace_back(worker);
    for (auto& th : pool) th.join();
    const double wall = seconds(t0);

    // Per task.
    {
      std::ofstream f(fs::path(opt.out_dir) / "plan_tasks.csv");
      f << "set,task,planner,runs,valid,exact,approximate,exact_invalid,success_pct,"
           "time_median_s,time_p95_s,path_length_median_m,min_clearance_median_mm,"
           "goal_states,goal_time_s,straight_distance_mm,min_lumen_radius_mm,"
           "mesh_clearance_target_mm,reason,target_wall_distance_mm,closest_tip_distance_mm,"
           "min_penetration_mm,penetration_arc_length_mm,penetration_tube,goal_candidates,"
           "diagnosis_valid_goals,classification,first_validation_failure\n";
      for (const TaskResult& r : results)
        for (const auto& [p, rs] : r.runs) {
          int valid = 0, exact = 0, approx = 0, bad = 0;
          std::vector<double> t, len, clr;
          std::string failure;
          for (const auto& x : rs) {
            valid += x.valid;
            exact += x.exact;
            approx += (!x.exact && x.approximate);
            if (x.exact && !x.valid) {
              ++bad;
              if (failure.empty()) failure = x.failure;
            }
            if (x.valid) {
              t.push_back(x.time);
              len.push_back(x.length);
              clr.push_back(x.clearance * 1e3);
            }
          }
          for (char& c : failure)
            if (c == ',' || c == '\n') c = ';';
          const double success = rs.empty() ? 0.0 : double(valid) / rs.size();
          std::string why = classify(r, success);
          for (char& c : why)
            if (c == ',' || c == '\n') c = ';';
          const FailureDiagnosis& d = r.failure;
          f << r.task.set << ',' << r.task.id << ',' << p << ',' << rs.size() << ',' << valid << ','
            << exact << ',' << approx << ',' << bad << ',' << fmt(100 * success, 1) << ','
            << fmt(cannula::bench::quantile(t, 0.5), 4) << ','
            << fmt(cannula::bench::quantile(t, 0.95), 4) << ','
            << fmt(cannula::bench::quantile(len, 0.5), 5) << ','
            << fmt(cannula::bench::quantile(clr, 0.5), 3) << ',' << r.goal_states << ','
            << fmt(r.goal_time, 3) << ',' << fmt(r.task.straight, 1) << ','
            << fmt(r.task.min_lumen_radius, 3) << ',' << fmt(r.task.mesh_clearance_target, 3) << ','
            << reasonOf(r, rs) << ',' << fmt(d.target_wall_distance * 1e3, 3) << ','
            << fmt(d.closest_tip_distance * 1e3, 3) << ',' << fmt(d.min_penetration * 1e3, 3) << ','
            << fmt(d.penetration_arc_length * 1e3, 2) << ',' << d.penetration_tube << ','
            << d.goal_candidates << ',' << d.valid_goals << ',' << why << ',' << failure << '\n';
        }
    }
    // Per set and planner.
    {
      std::ofstream f(fs::path(opt.out_dir) / "plan_summary.csv");
      f << "# plan_bench " << date << "; " << std::thread::hardware_concurrency() << " cores, "
        << cannula::bench::cpuModel() << "; wall " << fmt(wall, 0) << " s; command: " << command
        << "\n";
      f << "set,planner,tasks,tasks_reachable,runs,valid,success_pct,success_pct_reachable,"
           "time_median_s,time_p95_s,path_length_median_m,min_clearance_median_mm,reasons\n";
      std::cout << "\n| set | planner | tasks | with goal states | runs | success (%) | success "
                   "on reachable (%) | time median (s) | time p95 (s) | path length median (m) "
                   "| min clearance median (mm) "
                   "|\n|---|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|\n";
      std::vector<std::string> reason_lines;
      for (const std::string s : {"synthetic", "real"}) {
        std::vector<std::string> names;
        for (const TaskResult& r : results)
          if (r.task.set == s)
            for (const auto& kv : r.runs)
              if (std::find(names.begin(), names.end(), kv.first) == names.end())
                names.push_back(kv.first);
        for (const std::string& p : names) {
          int ntasks = 0, reach = 0, runs = 0, valid = 0, runs_reach = 0;
          std::vector<double> t, len, clr;
          std::map<std::string, int> reasons;  // tasks per failure reason (reasonOf)
          for (const TaskResult& r : results) {
            if (r.task.set != s || !r.runs.count(p)) continue;
            ++ntasks;
            ++reasons[reasonOf(r, r.runs.at(p))];
            const bool reachable = r.goal_states > 0 && r.start_problem.empty();
            reach += reachable;
            for (const auto& x : r.runs.at(p)) {
              ++runs;
              runs_reach += reachable;
              valid += x.valid;
              if (x.valid) {
                t.push_back(x.time);
                len.push_back(x.length);
                clr.push_back(x.clearance * 1e3);
              }
            }
          }
          const std::string row = s + "," + p + "," + std::to_string(ntasks) + "," +
                                  std::to_string(reach) + "," + std::to_string(runs) + "," +
                                  std::to_string(valid) + "," +
                                  fmt(runs ? 100.0 * valid / runs : std::nan(""), 1) + "," +
                                  fmt(runs_reach ? 100.0 * valid / runs_reach : std::nan(""), 1) +
                                  "," + fmt(cannula::bench::quantile(t, 0.5), 4) + "," +
                                  fmt(cannula::bench::quantile(t, 0.95), 4) + "," +
                                  fmt(cannula::bench::quantile(len, 0.5), 5) + "," +
                                  fmt(cannula::bench::quantile(clr, 0.5), 3);
          std::string counts;
          for (const auto& [reason, n] : reasons)
            counts += (counts.empty() ? "" : ";") + reason + "=" + std::to_string(n);
          f << row << ',' << counts << '\n';
          reason_lines.push_back("| " + s + " | " + p + " | " + counts + " |");
          std::cout << "| " << s << " | " << p << " | " << ntasks << " | " << reach << " | " << runs
                    << " | " << fmt(runs ? 100.0 * valid / runs : std::nan(""), 1) << " | "
                    << fmt(runs_reach ? 100.0 * valid / runs_reach : std::nan(""), 1) << " | "
                    << fmt(cannula::bench::quantile(t, 0.5), 3) << " | "
                    << fmt(cannula::bench::quantile(t, 0.95), 3) << " | "
                    << fmt(cannula::bench::quantile(len, 0.5), 4) << " | "
                    << fmt(cannula::bench::quantile(clr, 0.5), 2) << " |\n";
        }
      }
      std::cout << "\nTasks per failure reason (planning/diagnosis.hpp; none: every run "
                   "solved):\n\n| set | planner | reasons |\n|---|---|---|\n";
      for (const std::string& line : reason_lines) std::cout << line << '\n';
    }
    if (opt.plan_check > 0) {
      // Sequential: plan() timing without a second benchmark thread beside it.
      std::ofstream f(fs::path(opt.out_dir) / "plan_check.csv");
      f << "set,task,calls,solved,success_pct,total_time_median_s,total_time_p95_s,statuses\n";
      std::cout << "\nplan() end to end ("
                << (opt.plan_check_planner.empty() ? "default planner" : opt.plan_check_planner)
                << ", " << opt.time << " s budget, " << opt.plan_check << " seeds per task):\n";
      int calls = 0, solved = 0;
      std::vector<double> all_times;  // s, solved calls of every task
      for (const Task& t : tasks) {
        if (opt.plan_check_set != "all" && t.set != opt.plan_check_set) continue;
        const PlanCheck c = planCheck(t, opt);
        calls += c.count;
        solved += c.solved;
        all_times.insert(all_times.end(), c.total_time.begin(), c.total_time.end());
        std::string st;
        for (const auto& [k, n] : c.status)
          st += (st.empty() ? "" : " ") + k + "=" + std::to_string(n);
        f << t.set << ',' << t.id << ',' << c.count << ',' << c.solved << ','
          << fmt(100.0 * c.solved / std::max(1, c.count), 1) << ','
          << fmt(cannula::bench::quantile(c.total_time, 0.5), 4) << ','
          << fmt(cannula::bench::quantile(c.total_time, 0.95), 4) << ',' << st << '\n';
        say("  " + t.id + ": " + std::to_string(c.solved) + "/" + std::to_string(c.count) +
            " solved, median total " + fmt(cannula::bench::quantile(c.total_time, 0.5), 3) +
            " s (goal " + fmt(cannula::bench::quantile(c.goal_time, 0.5), 3) + ", planning " +
            fmt(cannula::bench::quantile(c.planning_time, 0.5), 3) + ", simplification " +
            fmt(cannula::bench::quantile(c.simplify_time, 0.5), 3) + ", validation " +
            fmt(cannula::bench::quantile(c.validation_time, 0.5), 3) + "; " + st + ")");
      }
      std::cout << "  all: " << solved << "/" << calls << " = "
                << fmt(100.0 * solved / std::max(1, calls), 1) << " %, median total "
                << fmt(cannula::bench::quantile(all_times, 0.5), 3) << " s, p95 "
                << fmt(cannula::bench::quantile(all_times, 0.95), 3) << " s\n";
      f << "# all " << opt.plan_check_set << ": " << solved << "/" << calls << "\n";
    }
    std::cout << "\nwall time " << fmt(wall, 0) << " s; CSV in " << opt.out_dir << std::endl;
    fs::remove_all(opt.tmp_dir);
  } catch (const std::exception& e) {
    std::cerr << "plan_bench: " << e.what() << '\n';
    return 1;
  }
  return 0;
}

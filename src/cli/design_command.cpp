/// \file
/// The `cannula design` subcommand: searches the robot of a design space that solves the most
/// planning tasks of a task file in one airway (cannula::design, design.hpp), and writes it as a
/// robot file.

#include <filesystem>
#include <iomanip>
#include <iostream>
#include <memory>
#include <nlohmann/json.hpp>
#include <set>
#include <sstream>
#include <string>
#include <thread>

#include "cannula/design/design.hpp"
#include "cannula/environment/scene.hpp"
#include "cannula/error.hpp"
#include "cannula/io/atomic_file.hpp"
#include "cannula/io/robot_file.hpp"
#include "cannula/io/task_file.hpp"
#include "cli_util.hpp"
#include "commands.hpp"
#include "exit_codes.hpp"
#include "interrupt.hpp"

namespace cannula::cli {

namespace {

using json = nlohmann::json;
namespace fs = std::filesystem;

struct DesignArgs {
  std::string tasks, secondary, mesh, out, space, compare, jobs;
  std::vector<std::string> init;  ///< robot files the initial population starts with
  std::string time = "600", seed = "1", generations = "0";
  std::string population = std::to_string(design::SearchOptions{}.population);
  std::string goal_attempts = std::to_string(design::ObjectiveOptions{}.goal_attempts);
  std::string goal_restarts = std::to_string(design::ObjectiveOptions{}.goal_restarts);
  std::string plan_iterations = std::to_string(design::ObjectiveOptions{}.plan_iterations);
  std::string restart_after = std::to_string(design::SearchOptions{}.restart_after);
  bool json = false, no_prune = false;
};

std::string mmText(double metres) { return fmt(metres * 1e3); }

json tasksJson(const std::vector<design::TaskOutcome>& outcomes) {
  json out = json::array();
  for (const design::TaskOutcome& o : outcomes) {
    json t = {{"id", o.id},
              {"stage", design::toString(o.stage)},
              {"solved", o.stage == design::TaskStage::Solved},
              {"target_wall_distance_mm", number(o.target_wall_distance * 1e3)},
              {"goal_states", o.goal_states}};
    t["closest_tip_mm"] = o.stage == design::TaskStage::OutOfReach
                              ? number(o.closest_tip_distance * 1e3)
                              : json(nullptr);
    t["min_clearance_mm"] =
        o.stage == design::TaskStage::Solved ? number(o.min_clearance * 1e3) : json(nullptr);
    t["min_margin"] = o.stage == design::TaskStage::Solved ? number(o.min_margin) : json(nullptr);
    out.push_back(t);
  }
  return out;
}

json scoreJson(const design::Evaluation& e) {
  return {{"solved", e.solved},
          {"tasks", e.tasks.size()},
          {"secondary_solved", e.secondary_solved},
          {"secondary_tasks", e.secondary.size()},
          {"min_clearance_mm", e.solved > 0 ? number(e.min_clearance * 1e3) : json(nullptr)},
          {"value", e.score}};
}

/// ", and S of N secondary tasks" (nothing without secondary tasks).
std::string secondaryText(const design::Evaluation& e) {
  if (e.secondary.empty()) return "";
  return ", and " + std::to_string(e.secondary_solved) + " of " +
         std::to_string(e.secondary.size()) + " secondary tasks";
}

/// One task's line in the robot file's comments and the text output.
std::string taskLine(const design::TaskOutcome& o) {
  std::ostringstream s;
  s << o.id << ": " << design::toString(o.stage);
  if (o.stage == design::TaskStage::Solved)
    s << " (min clearance " << mmText(o.min_clearance) << " mm, margin " << fmt(o.min_margin)
      << ")";
  else if (o.stage == design::TaskStage::OutOfReach)
    s << " (closest tip " << mmText(o.closest_tip_distance) << " mm off)";
  else if (o.stage == design::TaskStage::TargetOutsideLumen ||
           o.stage == design::TaskStage::TargetNearWall)
    s << " (target " << mmText(o.target_wall_distance) << " mm from the wall, "
      << (o.stage == design::TaskStage::TargetNearWall ? "inside" : "outside") << ")";
  else if (o.stage == design::TaskStage::NoPath || o.stage == design::TaskStage::ValidationFailed)
    s << " (" << o.goal_states << " goal configurations)";
  else if (o.stage == design::TaskStage::GoalsFound)
    s << " (" << o.goal_states << " goal configurations; not planned: raced out)";
  else if (o.stage == design::TaskStage::Reached)
    s << " (reached with the walls ignored; no goal search: raced out)";
  return s.str();
}

/// The robot file's line on the initial population.
std::string initialText(const std::vector<std::string>& init, int population) {
  if (init.empty()) return "Initial population: drawn from the seed.";
  std::string files;
  for (const std::string& f : init) files += (files.empty() ? "" : ", ") + f;
  return "Initial population: " + files + " (--init), and " +
         std::to_string(population - static_cast<int>(init.size())) +
         " designs drawn from the seed.";
}

int runDesign(const DesignArgs& a) {
  // Everything the run needs is read and checked before the search: refused input writes
  // nothing.
  const double time = parseFinite(a.time, "--time", "").value;
  if (time < 0.0) throw Error("--time: expected a number of seconds >= 0, got " + a.time);
  const std::uint64_t seed = parseUnsigned64(a.seed, "--seed");
  const int hardware = std::max(1u, std::thread::hardware_concurrency());
  const int jobs = a.jobs.empty() ? hardware : parseInteger(a.jobs, "--jobs", 1, 1024);
  const int generations = parseInteger(a.generations, "--generations", 0, 1000000);
  const int population = parseInteger(a.population, "--population", 7, 100000);
  const int restart_after = parseInteger(a.restart_after, "--restart-after", 0, 1000000);
  const int goal_attempts = parseInteger(a.goal_attempts, "--goal-attempts", 1, 1000000);
  const int goal_restarts = parseInteger(a.goal_restarts, "--goal-restarts", 0, 1000000);
  const int plan_iterations = parseInteger(a.plan_iterations, "--plan-iterations", 1, 100000000);
  if (time == 0.0 && generations == 0)
    throw Error("--time 0 and --generations 0: the search needs a bound (one of them)");
  {
    const fs::path out(a.out);
    const fs::path dir = out.has_parent_path() ? out.parent_path() : fs::path(".");
    std::error_code ec;
    if (!fs::is_directory(dir, ec))
      throw Error(a.out + ": cannot write the robot file: no such directory " + dir.string());
    if (fs::is_directory(out, ec))
      throw Error(a.out + ": cannot write the robot file: a directory");
    requireWritableDirectory(a.out, "--out");  // a folder that takes no file, before the search
    warnExtension(a.out, "--out", {".yaml", ".yml"}, "a YAML robot file");
  }
  const io::TaskFile task_file = io::loadTaskFile(a.tasks);
  const std::string mesh = !a.mesh.empty() ? a.mesh : task_file.mesh;
  if (mesh.empty()) throw Error("--mesh: missing (the task file " + a.tasks + " names no mesh)");
  {
    std::error_code ec;
    const bool exists = fs::exists(mesh, ec);
    if (!exists || ec)
      throw Error("--mesh: no such file: " + mesh + (ec ? " (" + ec.message() + ")" : ""));
    if (fs::is_directory(mesh, ec))
      throw Error("--mesh: expected a mesh file, got the directory " + mesh);
  }
  std::vector<io::PlanningTask> secondary;
  if (!a.secondary.empty()) {
    const io::TaskFile f = io::loadTaskFile(a.secondary);
    if (!f.mesh.empty()) {
      std::error_code ec;
      const bool same = fs::equivalent(f.mesh, mesh, ec);
      std::error_code exists_ec;
      if (!fs::exists(f.mesh, exists_ec))
        throw Error("--secondary-tasks: " + a.secondary + " names the airway " + f.mesh +
                    ": no such file");
      if (!same)
        throw Error("--secondary-tasks: " + a.secondary + " names the airway " + f.mesh + ", not " +
                    mesh + " (secondary tasks must lie in the same airway)");
    }
    // One id, one task: the outputs (JSON, comments) name tasks by id.
    std::set<std::string> ids;
    for (const io::PlanningTask& t : task_file.tasks) ids.insert(t.id);
    for (const io::PlanningTask& t : f.tasks)
      if (ids.count(t.id))
        throw Error("--secondary-tasks: " + a.secondary + ": the task id " + t.id + " is also in " +
                    a.tasks + " (ids must differ)");
    secondary = f.tasks;
  }
  const design::DesignSpace space =
      a.space.empty() ? design::defaultDesignSpace() : io::loadDesignSpace(a.space);
  // Robots of the space a robot file cannot hold are refused now, not after the search; its
  // implausible values (a modulus in GPa, lengths in metres) are warnings.
  warn(design::checkSpaceRobots(space));
  if (static_cast<int>(a.init.size()) > population)
    throw Error("--init: " + std::to_string(a.init.size()) + " robot files for a population of " +
                std::to_string(population));
  std::vector<design::Design> initial;
  for (const std::string& path : a.init)
    initial.push_back(design::designOfRobot(space, io::loadRobotSpec(path), "--init " + path));
  {
    std::vector<NamedPath> inputs = {{a.tasks, "--tasks"},
                                     {a.secondary, "--secondary-tasks"},
                                     {mesh, "--mesh"},
                                     {a.space, "--space"},
                                     {a.compare, "--compare"}};
    for (const std::string& path : a.init) inputs.push_back({path, "--init"});
    requireDistinctFiles({{a.out, "--out"}}, inputs);
  }
  std::shared_ptr<const kinematics::RobotModel> compare;
  if (!a.compare.empty())
    compare = std::make_shared<const kinematics::RobotModel>(io::loadRobot(a.compare));

  // The airway, loaded once; the robot is replaced by each design.
  io::SceneSpec spec;
  spec.source = a.tasks;
  spec.length_unit = "mm";
  spec.metres_per_unit = 1e-3;
  {
    const std::vector<double> mid = [&] {
      const auto b = design::designBounds(space);
      std::vector<double> x(b.first.size());
      for (std::size_t k = 0; k < x.size(); ++k) x[k] = 0.5 * (b.first[k] + b.second[k]);
      return x;
    }();
    spec.robot = design::robotSpec(space, design::decodeDesign(space, mid));
  }
  io::SceneEntry entry;
  entry.type = io::SceneEntry::Type::Mesh;
  entry.role = io::SceneRole::Lumen;
  entry.name = "--mesh";
  entry.file = mesh;
  entry.length_unit = "mm";
  entry.metres_per_unit = 1e-3;
  spec.environment.push_back(entry);
  const environment::Scene scene(spec);

  design::ObjectiveOptions objective_options;
  objective_options.goal_attempts = goal_attempts;
  objective_options.goal_restarts = goal_restarts;
  objective_options.plan_iterations = plan_iterations;
  objective_options.jobs = jobs;
  objective_options.seed = seed;
  design::Objective objective(scene, task_file.tasks, space, objective_options, secondary);

  installInterruptHandler();
  design::Evaluation compared;
  if (compare) {
    std::cerr << "cannula: design: evaluating " << a.compare << " for comparison" << std::endl;
    compared = objective.evaluate(compare);
    std::cerr << "cannula: design: " << a.compare << ": " << compared.solved << " of "
              << compared.tasks.size() << " tasks solved" << secondaryText(compared) << std::endl;
  }

  design::SearchOptions search;
  search.population = population;
  search.generations = generations;
  search.time = time;
  search.seed = seed;
  search.prune = !a.no_prune;
  search.restart_after = restart_after;
  search.initial = initial;
  search.should_stop = [] { return interruptRequested(); };
  const std::size_t task_count = task_file.tasks.size();
  json history = json::array();  // one entry per generation, for --json
  search.progress = [&](const design::SearchProgress& p) {
    history.push_back({{"generation", p.generation},
                       {"evaluations", p.evaluations},
                       {"best_solved", p.best_solved},
                       {"best_secondary_solved", p.best_secondary_solved},
                       {"best_score", p.best_score},
                       {"elapsed_s", p.elapsed},
                       {"restarts", p.restarts}});
    std::cerr << "cannula: design: generation " << p.generation << ": best " << p.best_solved
              << " of " << task_count << " tasks solved"
              << (secondary.empty() ? std::string()
                                    : ", " + std::to_string(p.best_secondary_solved) + " of " +
                                          std::to_string(secondary.size()) + " secondary")
              << " (score " << std::fixed << std::setprecision(4) << p.best_score
              << std::defaultfloat << "), " << p.evaluations << " evaluations, " << std::fixed
              << std::setprecision(1) << p.elapsed << " s" << std::defaultfloat
              << (p.restarts > 0 ? ", " + std::to_string(p.restarts) + " restarts" : std::string())
              << std::endl;
  };
  design::SearchResult r;
  try {
    r = design::searchDesign(objective, search);
  } catch (const Error& e) {
    // Every task out before the search (searchDesign's refusal): with --json, the screening's
    // outcome of each task as `furthest`, for scripts that read the stages.
    if (!a.json || !objective.everyTaskExcluded()) throw;
    const auto primary = static_cast<long>(objective.tasks().size());
    std::cerr << "cannula: error: " << e.what() << std::endl;
    // The screening's outcomes: the primary tasks (`tasks`, as a finished search gives its
    // design's), then the secondary ones (`furthest` holds both).
    const std::vector<design::TaskOutcome> screened = objective.furthestOutcomes();
    emit({{"command", "design"},
          {"status", "invalid_input"},
          {"message", e.what()},
          {"tasks", tasksJson(std::vector<design::TaskOutcome>(screened.begin(),
                                                               screened.begin() + primary))},
          {"furthest", tasksJson(screened)}});
    return kExitUsage;
  }
  if (r.stopped_by == "stopped") {
    std::cerr << "cannula: design: interrupted; nothing written" << std::endl;
    if (a.json)
      emit({{"command", "design"},
            {"status", "interrupted"},
            {"message", "stopped by SIGINT or SIGTERM; nothing written"}});
    return kExitInterrupted;
  }

  std::vector<std::string> comments = {
      "Designed by `cannula design` for the tasks of " + a.tasks,
      "in the airway " + mesh + ".",
      "Design space: " + space.source + " (" + space.name + ").",
      initialText(a.init, population),
      "Seed: " + std::to_string(seed) + "; population " + std::to_string(population) + ", " +
          std::to_string(r.generations) + " generations (stopped by " + r.stopped_by + "), " +
          std::to_string(r.evaluations) + " designs evaluated (" + std::to_string(r.pruned) +
          " stopped early, losing) in " + fmt(r.time) + " s; " +
          (restart_after > 0 ? std::to_string(r.restarts) + " restarts (after " +
                                   std::to_string(restart_after) + " generations without a gain)"
                             : std::string("no restarts")) +
          ".",
      "Score: " + std::to_string(r.evaluation.solved) + " of " + std::to_string(task_count) +
          " tasks solved (validated, snap-free plans)" +
          (r.evaluation.solved > 0
               ? ", smallest clearance " + mmText(r.evaluation.min_clearance) + " mm"
               : std::string()) +
          "; objective value " + fmt(r.evaluation.score) + ".",
      "Per task (stage reached):"};
  for (const design::TaskOutcome& o : r.evaluation.tasks) comments.push_back("  " + taskLine(o));
  if (!secondary.empty()) {
    comments.push_back("Secondary tasks of " + a.secondary +
                       " (they break ties): " + std::to_string(r.evaluation.secondary_solved) +
                       " of " + std::to_string(secondary.size()) + " solved:");
    for (const design::TaskOutcome& o : r.evaluation.secondary)
      comments.push_back("  " + taskLine(o));
  }
  if (r.evaluation.solved < static_cast<int>(task_count)) {
    comments.push_back("Unsolved tasks, the furthest any of the " + std::to_string(r.evaluations) +
                       " designs evaluated got:");
    for (std::size_t i = 0; i < task_count; ++i)
      if (r.evaluation.tasks[i].stage != design::TaskStage::Solved)
        comments.push_back("  " + taskLine(r.furthest[i]));
  }
  if (compare)
    comments.push_back("For comparison, " + a.compare + " solves " +
                       std::to_string(compared.solved) + " of " + std::to_string(task_count) +
                       secondaryText(compared) + " under the same objective.");
  comments.push_back("");
  const std::string text = design::robotYaml(space, r.design, comments, "designed");
  // The file must load with the robot reader before it is written.
  (void)kinematics::RobotModel(io::parseRobotSpec(text, a.out));
  io::writeFileAtomically(a.out, text);

  if (a.json) {
    json tubes = json::array();
    for (std::size_t i = 0; i < r.design.tubes.size(); ++i) {
      const design::TubeDesign& t = r.design.tubes[i];
      json tube = {{"name", space.tubes[i].name},
                   {"catalogue_index", t.size},
                   {"outer_diameter_mm", t.outer_diameter * 1e3},
                   {"inner_diameter_mm", t.inner_diameter * 1e3},
                   {"curvature_per_m", t.curvature},
                   {"curved_length_mm", t.curved_length * 1e3},
                   {"length_mm", t.length * 1e3},
                   {"straight_length_mm", (t.length - t.curved_length - t.tip_length) * 1e3},
                   {"strain", t.strain()}};
      if (space.tubes[i].tip_arc) {
        tube["tip_curvature_per_m"] = t.tip_curvature;
        tube["tip_length_mm"] = t.tip_length * 1e3;
      }
      tubes.push_back(tube);
    }
    json j = {{"command", "design"},
              {"status", "ok"},
              {"out", a.out},
              {"tasks_file", a.tasks},
              {"mesh", mesh},
              {"space", space.source},
              {"seed", seed},
              {"population", population},
              {"goal_attempts", goal_attempts},
              {"goal_restarts", goal_restarts},
              {"plan_iterations", plan_iterations},
              {"generations", r.generations},
              {"stopped_by", r.stopped_by},
              {"evaluations", r.evaluations},
              {"pruned_evaluations", r.pruned},
              {"prune", search.prune},
              {"restart_after", restart_after},
              {"restarts", r.restarts},
              {"init", a.init},
              {"fitness_calls", r.fitness_calls},
              {"time_s", r.time},
              {"score", scoreJson(r.evaluation)},
              {"tasks", tasksJson(r.evaluation.tasks)},
              {"secondary_tasks_file", a.secondary.empty() ? json(nullptr) : json(a.secondary)},
              {"secondary", tasksJson(r.evaluation.secondary)},
              {"furthest", tasksJson(r.furthest)},
              {"design", tubes},
              {"history", history}};
    if (compare)
      j["compare"] = {{"robot", a.compare},
                      {"score", scoreJson(compared)},
                      {"tasks", tasksJson(compared.tasks)},
                      {"secondary", tasksJson(compared.secondary)}};
    emit(j);
    return kExitOk;
  }
  std::cout << "design: " << r.evaluation.solved << " of " << task_count << " tasks solved";
  if (r.evaluation.solved > 0)
    std::cout << ", smallest clearance " << mmText(r.evaluation.min_clearance) << " mm";
  std::cout << secondaryText(r.evaluation) << " (" << r.generations << " generations, "
            << r.evaluations << " designs evaluated, " << fmt(r.time) << " s)\n";
  for (std::size_t i = 0; i < r.design.tubes.size(); ++i) {
    const design::TubeDesign& t = r.design.tubes[i];
    std::cout << "  " << space.tubes[i].name << ": OD " << mmText(t.outer_diameter) << " mm, ID "
              << mmText(t.inner_diameter) << " mm, length " << mmText(t.length) << " mm";
    if (t.curvature > 0)
      std::cout << ", curved " << mmText(t.curved_length) << " mm at " << fmt(t.curvature)
                << " 1/m";
    if (t.tip_length > 0)
      std::cout << ", tip arc " << mmText(t.tip_length) << " mm at " << fmt(t.tip_curvature)
                << " 1/m";
    if (t.curvature == 0 && t.tip_length == 0) std::cout << ", straight";
    std::cout << '\n';
  }
  for (const design::TaskOutcome& o : r.evaluation.tasks) std::cout << "  " << taskLine(o) << '\n';
  if (compare)
    std::cout << "compare: " << a.compare << ": " << compared.solved << " of " << task_count
              << " tasks solved" << secondaryText(compared) << "\n";
  std::cout << "written: " << a.out << '\n';
  return kExitOk;
}

}  // namespace

void registerDesignCommand(CLI::App& app, Action& action) {
  auto args = std::make_shared<DesignArgs>();
  CLI::App* sub = app.add_subcommand(
      "design",
      "Search the robot of a design space (per tube: catalogue size, curvature, curved length, "
      "length beyond the scope) that solves the most planning tasks of a task file with "
      "validated, snap-free plans, ties broken by the secondary tasks solved (when given), then "
      "by clearance; write it as a robot file (mm) "
      "recording the space, the seed, the score and each task's result in comments. Progress "
      "on stderr.");
  sub->footer(
      exitCodesText({{kExitOk, "ok, the robot file written"},
                     {kExitUsage},
                     {kExitInterrupted, "interrupted by SIGINT or SIGTERM, nothing written"},
                     {kExitInternal}}));
  sub->add_option("--tasks", args->tasks, "task file (JSON, Med-MPD layout; mm)")->required();
  sub->add_option("--secondary-tasks", args->secondary,
                  "task file of other targets in the same airway (JSON, mm) that break ties: "
                  "of two designs solving equally many --tasks, the one solving more of these "
                  "wins");
  sub->add_option("--mesh", args->mesh, "airway lumen mesh (mm; default: the task file's `mesh`)");
  sub->add_option("--out", args->out, "robot file to write (YAML, mm)")->required();
  sub->add_option("--space", args->space,
                  "design space (YAML; default: the built-in "
                  "environments/design/bronchoscope_3tube.yaml)");
  sub->add_option("--time", args->time,
                  "bound of the whole search (s; default 600; 0: none): the generation under way "
                  "when it passes is abandoned, the best of those completed written");
  sub->add_option("--seed", args->seed,
                  "random seed (default 1): the same seed gives the same design when the search "
                  "ends by --generations");
  sub->add_option("--jobs", args->jobs, "threads over the tasks (default: the cores)");
  sub->add_option("--generations", args->generations,
                  "generations at most after the initial population (default 0: no bound)");
  sub->add_option("--population", args->population,
                  "designs per generation (>= 7; default " + args->population + ")");
  sub->add_option("--compare", args->compare,
                  "a robot file to evaluate under the same objective, for comparison");
  sub->add_option("--goal-attempts", args->goal_attempts,
                  "IK queries per task for collision-free goal configurations (default " +
                      args->goal_attempts + ")");
  sub->add_option("--goal-restarts", args->goal_restarts,
                  "IK restarts per goal query (>= 0; default " + args->goal_restarts + ")");
  sub->add_option("--plan-iterations", args->plan_iterations,
                  "RRT-Connect iterations per task (default " + args->plan_iterations + ")");
  sub->add_flag("--no-prune", args->no_prune,
                "evaluate every trial design in full (default: a trial that cannot solve as many "
                "tasks as the design it competes with stops early; the search is the same)");
  sub->add_option("--restart-after", args->restart_after,
                  "restart the search from a fresh population around the best design after this "
                  "many generations in a row without a task more solved (0: never; default " +
                      args->restart_after + ")");
  sub->add_option("--init", args->init,
                  "a robot file of the design space to start the search from (repeatable): it "
                  "joins the initial population, the rest is drawn from the seed; e.g. the best "
                  "robot of a smaller space, to search a larger one from it");
  sub->add_flag("--json", args->json, "print one JSON summary object on stdout");
  sub->callback([args, &action] { action = [args] { return runDesign(*args); }; });
}

}  // namespace cannula::cli

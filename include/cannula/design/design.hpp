#pragma once
/// \file
/// cannula::design: a concentric-tube robot designed for an anatomy (no pagmo, OMPL or FCL
/// header here). What `cannula design` runs.
///
/// The design vector. Each tube of a DesignSpace (io/design_space_file.hpp), outermost first,
/// gives four numbers, x = (u_0, kappa_0, c_0, L_0, u_1, ...):
///   u_i     in [0, 1]: the catalogue size, as a fraction of the sizes still open to the tube;
///   kappa_i in 1/m: the curvature of its distal, curved section (0 for a straight tube);
///   c_i     in m: the curved section's length;
///   L_i     in m: the tube's length beyond the base (the scope's tip);
/// and a tube the space gives a tip arc (TubeBounds::tip_arc) two more after L_i:
///   t_i     in 1/m: the tip arc's curvature (signed: negative bends to the other side);
///   d_i     in m: the tip arc's length (the last d_i of the tube).
/// The search works on this continuous relaxation; decodeDesign() rounds and repairs it into a
/// robot that is always valid (no penalty is needed, documented there).
///
/// The objective (Objective) is what a user cares about: the number of tasks for which the
/// planner finds a snap-free, collision-free plan that passes the final start-to-end validation
/// (the PathCheck of planning/validity.hpp that `cannula validate` applies); ties are broken
/// first by the number of secondary tasks solved (other targets in the same airway, when given:
/// a robot that also reaches them is the more general one), then by the smallest clearance over
/// the solved plans. Every stage is bounded by counts, never by
/// wall time, so an evaluation is a deterministic function of the design.
///
/// Units: SI (m, 1/m, rad) unless a name says otherwise.
#include <cstdint>
#include <functional>
#include <memory>
#include <string>
#include <vector>

#include "cannula/environment/scene.hpp"
#include "cannula/io/design_space_file.hpp"
#include "cannula/io/task_file.hpp"
#include "cannula/kinematics/robot_model.hpp"
#include "cannula/planning/validity.hpp"

namespace cannula::design {

using io::DesignSpace;

/// One tube of a decoded design.
struct TubeDesign {
  int size = 0;                 ///< index into DesignSpace::catalogue
  double outer_diameter = 0.0;  ///< m (the catalogue's)
  double inner_diameter = 0.0;  ///< m (the catalogue's)
  double curvature = 0.0;       ///< 1/m, >= 0 (0: no first arc)
  double curved_length = 0.0;   ///< m, 0 when straight
  double length = 0.0;          ///< m beyond the base; straight part = length - curved_length
                                ///< - tip_length
  double tip_curvature = 0.0;   ///< 1/m, either sign; 0 without a tip arc
  double tip_length = 0.0;      ///< m, the distal tip arc; 0 without one
  /// The largest bending strain of the tube's pre-curvature: max(|kappa|, |tip kappa|) OD / 2.
  double strain() const;
};

/// A decoded design: every tube, outermost first.
struct Design {
  std::vector<TubeDesign> tubes;
  /// The rounded values (curvatures in units of 0.1 1/m, lengths of 0.1 mm, sizes): the cache
  /// key; two designs with equal keys are the same robot.
  std::vector<long long> key() const;
};

/// 4 per tube, 6 for a tube with a tip arc (see the file comment).
int designDimension(const DesignSpace& space);
/// Lower and upper bounds of x: u in [0, 1], kappa, c and L (and t, d for a tip arc) within the
/// space's bounds (a straight tube's kappa and c are [0, 0]). Throws when the space is invalid
/// (io::requireValid).
std::pair<std::vector<double>, std::vector<double>> designBounds(const DesignSpace& space);

/// The design x stands for, always a valid robot of the space. Decoding, tube by tube from the
/// outermost:
///   size: the catalogue sizes open to tube i are those that nest inside tube i-1 (OD <= ID of
///     tube i-1 minus the nesting gap) and still leave room for the tubes inside it (a nesting
///     chain of the remaining depth); sorted by OD (then ID), u_i picks floor(u_i * count). So
///     the diameters always nest: no combination needs a penalty.
///   curvature: clamped into the space's bounds and then to the strain limit of the chosen size,
///     kappa <= 2 strain_limit / OD; rounded to 0.1 1/m; 0 for a straight tube.
///   length: clamped into the bounds and rounded to 0.1 mm, then raised to 0.1 mm more than the
///     length of the tube around it (an inner tube is always longer: the space's maxima make
///     that possible).
///   tip arc (a tube the space gives one): its curvature clamped into the bounds and to the
///     strain limit in magnitude, rounded to 0.1 1/m towards 0; its length clamped into the
///     bounds and to the tube's length, rounded to 0.1 mm; either rounding to 0 leaves no tip
///     arc (both 0).
///   curved length: clamped into the bounds and to the tube's length less the tip arc; rounded
///     to 0.1 mm; a curved length or curvature that rounds to 0 leaves no first arc (a tube
///     with neither arc is straight).
/// Throws cannula::Error when x has the wrong size or a NaN entry, or the space is invalid.
Design decodeDesign(const DesignSpace& space, const std::vector<double>& x);

/// A design vector that decodes to `design` when `design` is one of the space (for seeding a
/// search and round trips), within designBounds() (entries a design leaves unused, such as an
/// absent tip arc's, at the nearest bound).
std::vector<double> encodeDesign(const DesignSpace& space, const Design& design);

/// The design of the space that is `robot`: what seeds a search from an existing robot
/// (SearchOptions::initial, `cannula design --init`), for instance a search of a larger space
/// started from the best design of a smaller one. `robot` must be a robot of the space, as
/// robotSpec() makes them: as many tubes; each tube's OD and ID a catalogue size (to 1e-9 m)
/// that nests as decoding requires; its sections straight (optional), an arc of positive
/// curvature, a tip arc where the space gives one (a tube with only a tip arc when its one
/// arc has a negative curvature); its curvatures and lengths within the space's bounds, its
/// strain limit and the rounding to 0.1 1/m and 0.1 mm; the space's material, transmission
/// lengths, rotation limits and the transmission torsion model. A file that `cannula design`
/// wrote in this space, or in a space that differs only by more freedom (wider bounds, tip arcs
/// the robot does not use), qualifies. The tube names are not compared. Throws cannula::Error
/// "<source>: not a robot of the design space <space>: tubes[i] (name): <what differs>" naming
/// the first difference (with the nearest design's value for a section).
Design designOfRobot(const DesignSpace& space, const kinematics::RobotSpec& robot,
                     const std::string& source = "<robot>");

/// The robot of a design: tubes named as in the space, the space's material, transmissions
/// and rotation limits, sections [straight (length - curved_length - tip_length), curved, tip
/// arc] (the straight one omitted when shorter than 0.1 mm, an arc when it has no length), the
/// transmission torsion model.
kinematics::RobotSpec robotSpec(const DesignSpace& space, const Design& design,
                                const std::string& name = "designed");

/// The robot file (robot_file.hpp format, mm) of a design, `comments` (lines without '#')
/// written first as comments. io::parseRobotSpec reads it back to the same robot.
std::string robotYaml(const DesignSpace& space, const Design& design,
                      const std::vector<std::string>& comments,
                      const std::string& name = "designed");

/// The robots of the space's extreme designs (every variable at its lower bound, then at its
/// upper bound) checked as the robot files `cannula design` writes are read back (robotYaml,
/// io::parseRobotSpec, kinematics::RobotModel), so that a space whose robots no robot file holds
/// (a modulus beyond 1e13 Pa, ...) is refused before a search rather than after it. Throws
/// cannula::Error "<space.source>: the robot of its <lower|upper> bounds is refused: <why>".
/// Returns the plausibility warnings of those robots (environment::robotWarnings, in mm; each
/// once): a modulus in GPa where pascals are meant, a length in metres, ...
std::vector<std::string> checkSpaceRobots(const DesignSpace& space);

/// How far a task got for one design (the stages of the objective, cheapest first).
enum class TaskStage {
  /// Not run: a secondary task of an evaluation that stopped early (a design raced against a
  /// bound it cannot reach: Objective::evaluate's `must_solve`). Lowest of all stages, so it
  /// never counts as getting further than any outcome (Objective::furthestOutcomes).
  Skipped,
  BaseOutsideLumen,    ///< the task's base lies outside the lumen: out for every design
  TargetOutsideLumen,  ///< the target is outside the lumen: out for every design
  /// the target is inside the lumen, but nearer its wall than the thinnest catalogue tube's
  /// radius plus the clearance: out for every design
  TargetNearWall,
  OutOfReach,        ///< the IK with the walls ignored does not reach the target
  Reached,           ///< reached with the walls ignored; the evaluation stopped early
                     ///< (Evaluation::pruned) before this task's goal stage
  StartInvalid,      ///< the retracted start state is invalid
  NoGoal,            ///< no collision-free, snap-free goal configuration was found
  GoalsFound,        ///< goal configurations found (goal_states); the evaluation stopped
                     ///< early (Evaluation::pruned) before planning this task
  NoPath,            ///< goal configurations exist, the planner found no path
  ValidationFailed,  ///< the planner's path failed the final validation
  Solved,            ///< a validated plan
};
/// "skipped", "base_outside_lumen", "target_outside_lumen", "target_near_wall", "out_of_reach",
/// "reached",
/// "start_invalid", "no_goal", "goals_found", "no_path", "validation_failed", "solved".
const char* toString(TaskStage stage);

/// One task's result for one design.
struct TaskOutcome {
  std::string id;
  TaskStage stage = TaskStage::OutOfReach;
  /// Signed distance from the target to the nearest lumen wall (m; negative outside the lumen:
  /// planning::checkTargetInLumen's depth).
  double target_wall_distance = 0.0;
  double closest_tip_distance = 0.0;  ///< m, the reach stage's closest tip (0 when reached)
  int goal_states = 0;                ///< goal configurations found
  double min_clearance = 0.0;         ///< m, over the validated plan (Solved only)
  double min_margin = 0.0;            ///< stability margin over the validated plan (Solved)
};

/// The score of one design.
struct Evaluation {
  int solved = 0;              ///< tasks with a validated plan
  double min_clearance = 0.0;  ///< m, the smallest clearance over the solved plans (0 if none)
  int secondary_solved = 0;    ///< secondary tasks with a validated plan
  /// solved + (s + 0.5 c / (c + 1 mm) + 0.001 p) / (n + 1), with s = secondary_solved of the
  /// n secondary tasks, c = min_clearance and p in [0, 1) the mean progress through the stages
  /// of the (primary) tasks (added for every design; it is what tells apart designs that solve
  /// nothing, whose c is 0): the number the
  /// search maximises. Its integer part is `solved`, and among designs of equal `solved` one
  /// that solves more secondary tasks always scores higher (the order is lexicographic).
  /// Without secondary tasks (n = 0): solved + 0.5 c / (c + 1 mm) + 0.001 p.
  double score = 0.0;
  std::vector<TaskOutcome> tasks;      ///< in task-file order
  std::vector<TaskOutcome> secondary;  ///< the secondary tasks', in their order
  /// True when the evaluation stopped early because the design provably solves fewer primary
  /// tasks than the `must_solve` it was evaluated against (Objective::evaluate). Then `solved`
  /// counts the tasks solved before it stopped (a lower bound), `score` equals `solved` (below
  /// `must_solve`, so below the score of any design that solves `must_solve` tasks), a primary
  /// task not decided shows the stage it got to (Reached or GoalsFound) and the secondary tasks
  /// are not run (all Skipped).
  bool pruned = false;
  /// An upper bound on the primary tasks this design solves: `solved` when not pruned; when
  /// pruned, the tasks still open when the evaluation stopped plus those solved (< must_solve).
  int solved_upper_bound = 0;
  /// True when a stop request (Objective::evaluate's should_stop) ended the evaluation before
  /// it was complete: then nothing else in it is a result (every other field is default).
  bool interrupted = false;
};

/// Bounds of each stage of the objective: counts only (deterministic).
struct ObjectiveOptions {
  double tolerance = 1e-3;  ///< m, the tip target tolerance (as `cannula plan`'s default)
  planning::ValidityOptions validity;  ///< the planner's validity checks (defaults: plan's)
  int reach_restarts = 24;             ///< IK restarts of the reach query (walls ignored)
  int goal_samples = 2;                ///< goal configurations wanted before planning
  int goal_attempts = 48;              ///< IK queries for them at most
  int goal_restarts = 4;               ///< IK restarts per goal query
  int plan_iterations = 1500;          ///< RRT-Connect iterations (OMPL's termination checks)
  /// Seeds of the IK, goal sampling and planner: task i (the primary tasks first, then the
  /// secondary ones) uses seed + 7919 i.
  std::uint64_t seed = 1;
  int jobs = 1;  ///< threads over the tasks of one evaluation (>= 1)
};

/// Throws cannula::Error naming the field when a count is below 1 (plan_iterations, jobs,
/// goal_samples, goal_attempts; restarts below 0), the tolerance is not positive, or the
/// validity options are invalid.
void requireValid(const ObjectiveOptions& options);

/// The objective over a task file in one airway. The lumen is loaded once (the scene given);
/// each task makes a scene with its base (Scene::withBase) once, each design one with its robot
/// (Scene::withRobot). Tasks whose target or base lies outside the lumen are found once, at
/// construction, and count for no design. Results are cached by Design::key().
/// Thread safety: evaluate() may be called from one thread at a time; it runs the tasks on
/// `options.jobs` threads. The result does not depend on the number of threads.
class Objective {
 public:
  /// `scene`: the airway as a lumen (any robot; its base pose is replaced per task). `space`
  /// gives the thinnest tube of the target screening. `secondary`: tasks in the same airway
  /// that only break ties between designs solving equally many `tasks` (Evaluation::score),
  /// for instance targets near the planned ones, so the search prefers the robot that also
  /// reaches them; they are screened and run like the others. Throws cannula::Error for
  /// invalid options, an invalid space, no tasks, or a scene without a lumen.
  Objective(const environment::Scene& scene, std::vector<io::PlanningTask> tasks, DesignSpace space,
            ObjectiveOptions options = {}, std::vector<io::PlanningTask> secondary = {});
  ~Objective();
  Objective(const Objective&) = delete;
  Objective& operator=(const Objective&) = delete;

  /// The score of a design (cached). `must_solve` (>= 0) races the design against a bound:
  /// the primary tasks are run stage by stage over all of them (reach, then goal
  /// configurations, then planning: the stages of TaskStage), and when after a stage fewer than
  /// `must_solve` of them can still be solved (those out after a stage can no longer be) the
  /// evaluation stops and comes back `pruned` (Evaluation::pruned): its score is then below
  /// that of every design solving `must_solve` tasks, whatever their tie-breaks, so a search
  /// that compares the design with one such design makes the same decision as with the full
  /// evaluation, for a fraction of its cost. When the design solves at least `must_solve`
  /// tasks the result equals the full evaluation (same stages, same seeds); only an error
  /// (cannula::Error from a task) may differ: stage by stage, another task's may come first,
  /// and a pruned evaluation never runs the stages it skipped. 0 (the default): never pruned,
  /// each task's stages run one after the other. A cached pruned evaluation is returned again
  /// while `must_solve` exceeds its solved_upper_bound; otherwise the design is evaluated again
  /// (counted in evaluations() again) and the cache updated. `should_stop` (when set) is polled
  /// before each task's stage, before each goal IK query and at each planner iteration; once it
  /// returns true the evaluation ends at the next poll and comes back `interrupted`, neither
  /// cached nor counted (it must stay true once it has been: a deadline, an interrupt). A stop
  /// request that never comes changes nothing (the same stages and seeds). Throws
  /// cannula::Error when must_solve < 0.
  Evaluation evaluate(const Design& design, int must_solve = 0,
                      const std::function<bool()>& should_stop = {});
  /// The score of any robot (e.g. a shipped one, for comparison; not cached).
  Evaluation evaluate(std::shared_ptr<const kinematics::RobotModel> robot);

  const DesignSpace& space() const;
  const std::vector<io::PlanningTask>& tasks() const;           ///< the primary tasks
  const std::vector<io::PlanningTask>& secondaryTasks() const;  ///< the secondary tasks
  const ObjectiveOptions& options() const;
  /// Tasks out for every design (base or target outside the lumen), by index (the primary
  /// tasks 0 to tasks().size() - 1, then the secondary ones).
  std::vector<int> excludedTasks() const;
  /// Whether there are primary tasks and every one of them is excluded (excludedTasks): no
  /// design can solve any of them, so searchDesign refuses before trying one.
  bool everyTaskExcluded() const;
  /// Designs evaluated (cache misses): pruned evaluations included, and a pruned design
  /// evaluated again under a lower bound counts again.
  int evaluations() const;
  int prunedEvaluations() const;  ///< of them, the evaluations that stopped early (pruned)
  int cacheHits() const;
  /// Per task (the primary tasks in task-file order, then the secondary ones), the furthest
  /// any design of the space evaluated so far got:
  /// the outcome of the latest stage reached (TaskStage order; a solved task: the solution of
  /// the largest clearance; out of reach: the closest tip; no goal: the one design that came
  /// first), over the evaluations() designs evaluated. The evidence that a task is
  /// out of reach of the space as far as the search has seen it: no design solved it, and none
  /// got past this stage (a pruned evaluation counts with the stage each task got to: Reached
  /// or GoalsFound for those it left undecided). Robots
  /// given to evaluate(robot) do not count. Before any evaluation:
  /// the screening's outcomes (the excluded tasks' stage, OutOfReach at infinite distance for
  /// the others).
  std::vector<TaskOutcome> furthestOutcomes() const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

/// Progress of a search after each generation.
struct SearchProgress {
  int generation = 0;  ///< generations done (0: the initial population)
  int evaluations = 0;
  double best_score = 0.0;
  int best_solved = 0;
  int best_secondary_solved = 0;  ///< the best design's secondary tasks solved
  double elapsed = 0.0;           ///< s
  int restarts = 0;               ///< restarts so far (SearchOptions::restart_after)
};

struct SearchOptions {
  int population = 10;  ///< designs per generation (>= 7, what self-adaptive DE needs)
  /// Generations at most after the initial population (0: no bound; then `time` ends it).
  int generations = 0;
  /// s, the bound of the whole search. Once it has passed, the generation under way (or a
  /// restart's new population) is abandoned at the evaluation's next poll (Objective::evaluate's
  /// should_stop) and the search returns the best design of the generations completed: the
  /// designs of that generation evaluated so far stay in the objective's cache and count in
  /// `evaluations`, but none enters the population. A search ended by `time` therefore gives
  /// the design that the same search ended by `generations` at that count gives. The initial
  /// population is always evaluated in full (there is no design before it), so the time may be
  /// overrun by that population's evaluation. 0: no bound (then `generations` must be set).
  double time = 600.0;
  std::uint64_t seed = 1;  ///< the search's random numbers (initial population, DE)
  /// Called after each generation (from the calling thread).
  std::function<void(const SearchProgress&)> progress;
  /// Polled between generations and inside each evaluation (as `time`: the generation under
  /// way is abandoned); true stops the search with stopped_by "stopped" and the best design of
  /// the generations completed. Must stay true once it has been. During the initial population
  /// it ends the search with no design: `design`, `evaluation` and `population` empty,
  /// generations 0.
  std::function<bool()> should_stop;
  /// Race each trial design against the member of the population it competes with: pagmo's
  /// sade makes one trial per member and puts it in that member's place only when it scores at
  /// least as well, so a trial is evaluated with must_solve = the tasks its member solves
  /// (Objective::evaluate), and one that cannot solve as many stops after the stage that shows
  /// it. Such a trial loses whatever its full score, so the search takes the same steps with
  /// and without racing (the same design and final population for the same seed and
  /// generations) and only the cost of the losing trials drops. The pairing relies on the order
  /// of pagmo 2's sade (trial i against member i, i = 0 first, one trial per member and
  /// generation). After each generation the search checks that every decision agrees with it
  /// (slot i holds trial i exactly when trial i scored at least as well as member i); from a
  /// generation where one does not, it races every trial against the population's weakest
  /// member instead, which is exact whatever the order (a generation before the check could
  /// only have rejected a trial, never accepted a worse one). false: every trial is evaluated
  /// in full.
  bool prune = true;
  /// Restart a stalled search: after this many generations in a row in which the best design
  /// solved no more tasks than before (primary tasks, then secondary ones; the clearance term
  /// does not count), the population is drawn afresh (population - 1 new random designs, from
  /// the seed and the restart's number) around the best design so far, which stays in it, and
  /// DE's adaptation starts again. A search caught early on a poor plateau gets a new start
  /// while the best design is never lost. Deterministic for a seed, like the rest of the
  /// search. 0: never restart. The default, 40, lies above the longest stall after which a
  /// search on the real airways still gained (38 generations) and well below the stalls that
  /// ended searches (83 and 99; bench/README.md, "Real airways, a ninth time").
  int restart_after = 40;
  /// Designs the initial population starts with (at most `population`; e.g. designOfRobot of
  /// an existing robot): population - initial.size() designs are drawn from the seed (the
  /// same as the first ones drawn without initial designs), then these follow, in this order.
  /// Each must be a design of the objective's space (encodeDesign accepts it and decoding its
  /// vector gives it back). Restarts draw around the best design as always. Empty: all drawn
  /// from the seed.
  std::vector<Design> initial;
};

struct SearchResult {
  Design design;          ///< the best design found
  Evaluation evaluation;  ///< its score
  /// Objective::furthestOutcomes() at the end of the search: per task (the primary ones, then
  /// the secondary ones) the furthest stage of any design the search evaluated (the evidence
  /// for the tasks it did not solve).
  std::vector<TaskOutcome> furthest;
  int generations = 0;
  int evaluations = 0;  ///< designs evaluated (Objective::evaluations, during the search)
  int pruned = 0;       ///< of them, evaluations stopped early (SearchOptions::prune)
  /// The final population, in pagmo's order, and each member's score (Evaluation::score).
  std::vector<Design> population;
  std::vector<double> population_scores;
  int restarts = 0;        ///< times the population was drawn afresh (restart_after)
  int fitness_calls = 0;   ///< objective calls of the optimiser (cache hits included)
  double time = 0.0;       ///< s
  std::string stopped_by;  ///< "generations", "time" or "stopped"
};

/// Searches the space for the design of the best score with pagmo's self-adaptive
/// differential evolution (pagmo::sade, variant rand/1/exp, jDE adaptation, F and CR kept from
/// generation to generation) on the continuous relaxation of the file comment (its free
/// entries: those whose bounds differ; the fixed ones stay at their value): DE needs no
/// gradient, copes with the plateaus of an integer score and of rounded catalogue choices
/// (CMA-ES's covariance learning stalls on them), and works with a small population. The same
/// seed gives the same design whenever the search ends by `generations` (or `should_stop` at
/// the same generation); a search ended by `time` stops after a number of generations that
/// depends on the machine's speed, and returns the best design so far. Throws cannula::Error
/// for invalid options (population below 7, generations < 0, time < 0, both unbounded, more
/// initial designs than the population, an initial design not of the space), and, before any
/// design is tried, when every primary task is out for any robot (Objective::excludedTasks:
/// base or target outside the lumen, target too near its wall; a wrong mesh or length unit
/// gives that), naming the count per reason and a task of each.
SearchResult searchDesign(Objective& objective, const SearchOptions& options);

/// The default design space (environments/design/bronchoscope_3tube.yaml, built into the
/// library), with `source` "environments/design/bronchoscope_3tube.yaml (built in)".
const DesignSpace& defaultDesignSpace();

}  // namespace cannula::design

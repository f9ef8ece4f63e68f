/// \file
/// The design search of cannula::design: pagmo's self-adaptive differential evolution on the
/// continuous relaxation of the design vector (design.hpp). pagmo stays private to this file.

#include <algorithm>
#include <chrono>
#include <cmath>
#include <functional>
#include <limits>
#include <pagmo/algorithms/sade.hpp>
#include <pagmo/config.hpp>
#include <pagmo/population.hpp>
#include <pagmo/problem.hpp>
#include <pagmo/types.hpp>
#include <tuple>
#include <utility>

#include "cannula/design/design.hpp"
#include "cannula/error.hpp"

namespace cannula::design {

namespace {

using Clock = std::chrono::steady_clock;

/// The free entries of the design vector (lower bound below the upper one) and the full vector
/// with the fixed entries at their value: DE searches the free ones only.
struct FreeVariables {
  std::vector<double> lo, hi;  ///< full bounds
  std::vector<std::size_t> free;
  explicit FreeVariables(const DesignSpace& space) {
    std::tie(lo, hi) = designBounds(space);
    for (std::size_t k = 0; k < lo.size(); ++k)
      if (lo[k] < hi[k]) free.push_back(k);
  }
  std::vector<double> full(const pagmo::vector_double& x) const {
    std::vector<double> v = lo;
    for (std::size_t j = 0; j < free.size(); ++j) v[free[j]] = x[j];
    return v;
  }
};

// Racing pairs the i-th fitness call of a generation with member i: the order of pagmo 2's
// sade (Race::check verifies every decision after each generation).
static_assert(PAGMO_VERSION_MAJOR == 2, "design search: racing assumes pagmo 2's sade");

/// The bounds trials are raced against (SearchOptions::prune). pagmo::sade makes one trial per
/// member per generation, member 0 first, and puts trial i in slot i only when it scores at
/// least as well as member i: so the i-th fitness call of a generation is raced against the
/// tasks member i solves. Whether each decision agreed with that pairing is checked after the
/// generation (check); if one did not, every later trial is raced against the population's
/// weakest member, which is exact whatever the order.
struct Race {
  bool active = false;                       ///< false: no bound (the initial population)
  bool per_member = true;                    ///< false: the weakest member's bound for every trial
  std::vector<int> bounds;                   ///< per member: the tasks it solves
  int weakest = 0;                           ///< the fewest tasks a member solves
  std::size_t call = 0;                      ///< fitness calls in this generation
  std::vector<pagmo::vector_double> trials;  ///< the i-th call's decision vector
  std::vector<double> fitness;               ///< and the fitness it returned

  /// The tasks a member of fitness f solves: floor(score), 0 for a non-finite score.
  static int solvedOf(double f) {
    const double score = -f;
    return std::isfinite(score) ? std::max(0, static_cast<int>(std::floor(score))) : 0;
  }
  void start(const pagmo::population& pop) {
    bounds.clear();
    for (const pagmo::vector_double& f : pop.get_f()) bounds.push_back(solvedOf(f[0]));
    weakest = bounds.empty() ? 0 : *std::min_element(bounds.begin(), bounds.end());
    trials.assign(bounds.size(), {});
    fitness.assign(bounds.size(), 0.0);
    call = 0;
    active = true;
  }
  /// The bound of the next call (whose decision vector is x).
  int bound(const pagmo::vector_double& x) {
    if (!active) return 0;
    const std::size_t i = call;
    if (i < trials.size()) trials[i] = x;
    if (!per_member || i >= bounds.size()) return weakest;
    return bounds[i];
  }
  /// Records what the call just bounded returned.
  void returned(double f) {
    if (!active) return;
    if (call < fitness.size()) fitness[call] = f;
    ++call;
  }
  /// After the generation: one call per member, and slot i holds trial i exactly when trial i
  /// scored at least as well as member i (sade's rule, fitness <=); else per-member racing is
  /// given up for good.
  void check(const pagmo::population& before, const pagmo::population& after) {
    active = false;
    bool kept = call == bounds.size();
    for (std::size_t i = 0; kept && i < bounds.size(); ++i) {
      const bool accepted = fitness[i] <= before.get_f()[i][0];
      const bool holds_trial = after.get_x()[i] == trials[i];
      const bool holds_member = after.get_x()[i] == before.get_x()[i];
      kept = accepted ? holds_trial : holds_member;
    }
    if (!kept) per_member = false;
  }
};

/// Thrown through pagmo by DesignProblem::fitness when the search's stop request ends an
/// evaluation (Evaluation::interrupted): searchDesign catches it and keeps the population it
/// had. Not an error, so not a cannula::Error; it never leaves searchDesign.
struct SearchStopped {};

/// The user-defined problem: minimise -score. pagmo copies it; the copies share the objective.
struct DesignProblem {
  Objective* objective = nullptr;
  const FreeVariables* variables = nullptr;
  int* calls = nullptr;
  Race* race = nullptr;
  const std::function<bool()>* stop = nullptr;  ///< the search's stop request

  pagmo::vector_double fitness(const pagmo::vector_double& x) const {
    ++*calls;
    const int must_solve = race->bound(x);
    const Design d = decodeDesign(objective->space(), variables->full(x));
    const Evaluation e = objective->evaluate(d, must_solve, *stop);
    if (e.interrupted) throw SearchStopped{};
    const double f = -e.score;
    race->returned(f);
    return {f};
  }
  std::pair<pagmo::vector_double, pagmo::vector_double> get_bounds() const {
    pagmo::vector_double lo, hi;
    for (std::size_t k : variables->free) {
      lo.push_back(variables->lo[k]);
      hi.push_back(variables->hi[k]);
    }
    return {lo, hi};
  }
  std::string get_name() const { return "cannula design"; }
};

}  // namespace

namespace {

/// Refuses a search none of whose tasks any robot can solve: every primary task is out before
/// any design is tried (its base or target outside the lumen, or the target too near its wall),
/// which a wrong airway, a wrong length unit or the wrong task file gives. Names the count per
/// reason and the first task of each.
void requireSomeTaskOpen(const Objective& objective) {
  if (!objective.everyTaskExcluded()) return;
  const std::size_t primary = objective.tasks().size();
  const std::vector<TaskOutcome> outcomes = objective.furthestOutcomes();
  std::vector<std::pair<TaskStage, std::pair<int, std::string>>> reasons;  // count, first id
  for (std::size_t i = 0; i < primary && i < outcomes.size(); ++i) {
    auto it = std::find_if(reasons.begin(), reasons.end(),
                           [&](const auto& r) { return r.first == outcomes[i].stage; });
    if (it == reasons.end())
      reasons.push_back({outcomes[i].stage, {1, outcomes[i].id}});
    else
      ++it->second.first;
  }
  std::string text;
  for (const auto& [stage, count_id] : reasons)
    text += std::string(text.empty() ? "" : "; ") + toString(stage) + " in " +
            std::to_string(count_id.first) + " (first: " + count_id.second + ")";
  throw Error("design search: " +
              (primary == 1 ? std::string("the task is")
                            : "every one of the " + std::to_string(primary) + " tasks is") +
              " out for any robot before a design is tried (" + text +
              "): is the airway mesh the one of the task file, in its length unit?");
}

}  // namespace

SearchResult searchDesign(Objective& objective, const SearchOptions& options) {
  if (options.population < 7)
    throw Error("design search: population: expected at least 7 (differential evolution), got " +
                std::to_string(options.population));
  if (options.generations < 0)
    throw Error("design search: generations: expected >= 0, got " +
                std::to_string(options.generations));
  if (!(options.time >= 0.0) || !std::isfinite(options.time))
    throw Error("design search: time: expected a finite number of seconds >= 0");
  if (options.generations == 0 && options.time == 0.0)
    throw Error("design search: expected a bound: generations or time (or both)");
  if (options.restart_after < 0)
    throw Error("design search: restart_after: expected >= 0 generations (0: never), got " +
                std::to_string(options.restart_after));
  requireSomeTaskOpen(objective);
  const Clock::time_point t0 = Clock::now();
  auto elapsed = [&] { return std::chrono::duration<double>(Clock::now() - t0).count(); };

  int calls = 0;
  Race race;
  // The stop request of the evaluations: the interrupt always, the time once the initial
  // population is complete (SearchOptions::time).
  bool timed = false;
  const auto timeUp = [&] { return options.time > 0.0 && elapsed() >= options.time; };
  const std::function<bool()> stop = [&] {
    return (timed && timeUp()) || (options.should_stop && options.should_stop());
  };
  const int evaluations_before = objective.evaluations();
  const int pruned_before = objective.prunedEvaluations();
  const FreeVariables variables(objective.space());
  if (variables.free.empty())
    throw Error("design search: the design space fixes every variable: nothing to search");
  pagmo::problem problem{DesignProblem{&objective, &variables, &calls, &race, &stop}};
  // The initial population and DE's random numbers come from the seed (pagmo's generators are
  // seeded explicitly, never from its random device).
  const auto seed = static_cast<unsigned>(options.seed & 0xffffffffu);
  if (options.initial.size() > static_cast<std::size_t>(options.population))
    throw Error("design search: initial: " + std::to_string(options.initial.size()) +
                " designs for a population of " + std::to_string(options.population));
  // The initial designs' free entries (encodeDesign keeps them in the bounds, where pagmo and
  // DE work), checked to decode to themselves.
  std::vector<pagmo::vector_double> initial;
  for (std::size_t i = 0; i < options.initial.size(); ++i) {
    const std::vector<double> x = encodeDesign(objective.space(), options.initial[i]);
    if (decodeDesign(objective.space(), x).key() != options.initial[i].key())
      throw Error("design search: initial[" + std::to_string(i) + "]: not a design of the space " +
                  objective.space().source +
                  " (its vector decodes to another design; see designOfRobot)");
    pagmo::vector_double free;
    for (std::size_t k : variables.free) free.push_back(x[k]);
    initial.push_back(free);
  }
  SearchResult result;
  pagmo::population pop;
  try {
    pop = pagmo::population(
        problem, static_cast<pagmo::population::size_type>(options.population) - initial.size(),
        seed);
    for (const pagmo::vector_double& x : initial) pop.push_back(x);
  } catch (const SearchStopped&) {  // interrupted before there is any design
    result.stopped_by = "stopped";
    result.evaluations = objective.evaluations() - evaluations_before;
    result.pruned = objective.prunedEvaluations() - pruned_before;
    result.fitness_calls = calls;
    result.furthest = objective.furthestOutcomes();
    result.time = elapsed();
    return result;
  }
  timed = true;
  // One generation per evolve() call, so that the search can end after any generation and a
  // generation cut short leaves the population of those before it; memory = true keeps the adapted
  // F and CR across calls, so n calls of one generation are one run of n generations. ftol = xtol =
  // 0: never stop on a flat population (an integer score is flat for long stretches).
  auto sadeOf = [](unsigned s) { return pagmo::sade(1u, 2u, 1u, 0.0, 0.0, true, s); };
  pagmo::sade algorithm = sadeOf(seed ^ 0x5bd1e995u);

  // The tasks the champion solves: primary, then secondary (what restart_after counts).
  auto championCounts = [&] {
    const double score = -pop.champion_f()[0];
    const int solved = static_cast<int>(std::floor(score));
    // The score's fraction times (n + 1) is the secondary count plus a term in [0, 0.501)
    // (Evaluation::score); + 0.25 keeps a count whose term is 0 from rounding down.
    const double n = static_cast<double>(objective.secondaryTasks().size());
    const int secondary = static_cast<int>(std::floor((score - solved) * (n + 1) + 0.25));
    return std::make_pair(solved, secondary);
  };
  auto report = [&](int generation) {
    SearchProgress p;
    p.generation = generation;
    p.evaluations = objective.evaluations() - evaluations_before;
    p.best_score = -pop.champion_f()[0];
    std::tie(p.best_solved, p.best_secondary_solved) = championCounts();
    p.elapsed = elapsed();
    p.restarts = result.restarts;
    if (options.progress) options.progress(p);
  };
  report(0);
  std::pair<int, int> best_counts = championCounts();
  int last_gain = 0;  // the generation the champion last solved more tasks
  result.stopped_by = "generations";
  int generation = 0;
  while (true) {
    if (options.generations > 0 && generation >= options.generations) {
      result.stopped_by = "generations";
      break;
    }
    if (timeUp()) {
      result.stopped_by = "time";
      break;
    }
    if (options.should_stop && options.should_stop()) {
      result.stopped_by = "stopped";
      break;
    }
    // A trial that cannot solve as many tasks as its member loses whatever its full score:
    // it may stop as soon as that shows (SearchOptions::prune, Race).
    // A stop inside the generation abandons it: evolve() works on a copy, so `pop` stays the
    // population of the generations completed.
    try {
      if (options.prune) {
        race.start(pop);
        const pagmo::population before = pop;
        pop = algorithm.evolve(pop);
        race.check(before, pop);
      } else {
        pop = algorithm.evolve(pop);
      }
    } catch (const SearchStopped&) {
      result.stopped_by = timeUp() ? "time" : "stopped";
      break;
    }
    ++generation;
    const std::pair<int, int> counts = championCounts();
    if (counts > best_counts) {
      best_counts = counts;
      last_gain = generation;
    } else if (options.restart_after > 0 && generation - last_gain >= options.restart_after &&
               !(options.generations > 0 && generation >= options.generations) && !timeUp()) {
      // Stalled: a fresh population around the champion (kept, with its fitness: not evaluated
      // again), drawn and adapted from seeds of the restart's number. The new designs are
      // evaluated in full (no race: they compete with nothing).
      ++result.restarts;
      const auto r = static_cast<unsigned>(result.restarts);
      const unsigned restart_seed = seed + 0x9e3779b9u * r;
      pagmo::population fresh;
      try {
        fresh = pagmo::population(problem,
                                  static_cast<pagmo::population::size_type>(options.population - 1),
                                  restart_seed);
      } catch (const SearchStopped&) {  // the restart is abandoned: the population stays
        --result.restarts;
        result.stopped_by = timeUp() ? "time" : "stopped";
        report(generation);
        break;
      }
      fresh.push_back(pop.champion_x(), pop.champion_f());
      pop = std::move(fresh);
      algorithm = sadeOf(restart_seed ^ 0x5bd1e995u);
      last_gain = generation;
    }
    report(generation);
  }
  result.design = decodeDesign(objective.space(), variables.full(pop.champion_x()));
  result.evaluation = objective.evaluate(result.design);  // cached
  result.furthest = objective.furthestOutcomes();
  result.generations = generation;
  result.evaluations = objective.evaluations() - evaluations_before;
  result.pruned = objective.prunedEvaluations() - pruned_before;
  result.fitness_calls = calls;
  for (std::size_t i = 0; i < pop.size(); ++i) {
    result.population.push_back(decodeDesign(objective.space(), variables.full(pop.get_x()[i])));
    result.population_scores.push_back(-pop.get_f()[i][0]);
  }
  result.time = elapsed();
  return result;
}

}  // namespace cannula::design

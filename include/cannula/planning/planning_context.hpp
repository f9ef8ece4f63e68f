#pragma once
/// \file
/// The planning pipeline of one query as separate steps, in the manner of OMPL's SimpleSetup
/// (no OMPL header here: the OMPL objects are reached through ompl_context.hpp).
///
/// A PlanningContext is built from a scene and a request (planner.hpp). It sets up the OMPL
/// problem (JointStateSpace over the tube joints, the validity checker and snap-free motion
/// validator of validity.hpp sharing one CheckerPool, the request's planner, seeds local to the
/// query, a path-length objective) and then runs, step by step:
///
///     checkStart() -> sampleGoals() -> solve() -> simplify() -> finalCheck() -> result()
///
/// Each step returns true when the query goes on and false when it ends there: result() then
/// holds the status (StartInvalid, GoalInvalid, Unreachable, NoPath, ValidationFailed or
/// Interrupted) and a message. run() runs every step in that order; plan() is
/// `PlanningContext(scene, request, progress).run()` after checking the request. Users with
/// an OMPL set-up of their own (e.g. ompl::tools::Benchmark over several planners) may solve
/// the problem themselves and call acceptSolution(), simplify() and finalCheck() on the
/// solution it left in the problem definition.
///
/// Times: the query's budget `request.time` (s) is counted from the context's construction.
/// Frames and units: configurations in SI (m, rad); the target in the scene's world frame (m).
///
/// Thread safety: one context is used from one thread at a time (OMPL's planner may call the
/// checkers from threads of its own); several contexts may run concurrently on one const Scene.
/// The scene must outlive the context.
#include <memory>

#include "cannula/planning/planner.hpp"

namespace cannula::planning {

/// Sets OMPL's console log level to LOG_NONE, once per process (later calls do nothing), so that
/// OMPL does not print from inside the library: every PlanningContext calls it when it is built,
/// so plan(), plan_bench and the design objective, which all plan through one, do. OMPL's level
/// is process-wide: a program that wants OMPL's messages sets its level (ompl::msg::setLogLevel)
/// after its first query.
void silenceOmplConsole();

class PlanningContext {
 public:
  /// Sets up the OMPL problem of `request` on `scene`. Throws cannula::Error naming the field
  /// when the request is invalid (see requireValid(const PlanRequest&, ...)) or the planner
  /// name unknown. Nothing is checked or sampled yet.
  PlanningContext(const environment::Scene& scene, const PlanRequest& request,
                  ProgressFn progress = {});
  ~PlanningContext();
  PlanningContext(PlanningContext&&) noexcept;
  PlanningContext& operator=(PlanningContext&&) noexcept;
  PlanningContext(const PlanningContext&) = delete;
  PlanningContext& operator=(const PlanningContext&) = delete;

  const environment::Scene& scene() const;
  const PlanRequest& request() const;

  /// Step 1: the start state (with `request.start_psi`) passes the validity checks and is set
  /// as the problem's start; false with StartInvalid (or Interrupted) otherwise.
  bool checkStart();
  /// Step 2: the goal. A joint-space goal is checked (GoalInvalid) and set, reached to 1e-6
  /// in the state space's metric (m). A tip target is first checked against the lumen
  /// (checkTargetInLumen, diagnosis.hpp: a few milliseconds): when no valid tip can lie within
  /// its tolerance, false at once with Unreachable (reason TargetOutsideLumen, TargetNearWall
  /// for a target inside the lumen but too near its wall, or TargetInObstacle) and no IK query.
  /// Otherwise it becomes a TipGoal region (ompl_setup.hpp), set as the problem's goal, and its
  /// goal configurations are sampled through the IK: `request.goal_samples` of them within
  /// `request.goal_time_fraction` of the budget and, when none was found, one more up to 80 % of
  /// the budget; false with Unreachable when none was found (or Interrupted), after
  /// diagnoseUnreachable (diagnosis.hpp: at most 200 IK queries and 1 s, beyond the budget) has
  /// said why in result().failure.
  bool sampleGoals();
  /// Step 3: runs the planner for what is left of the budget (or until `request.should_stop`)
  /// and accepts its solution (acceptSolution()); false with NoPath (or Interrupted).
  bool solve();
  /// The exact-solution check of the solution in the problem definition, however it was
  /// solved (solve() or an OMPL set-up of the caller's): an exact solution becomes the raw
  /// path of the next steps, and the previous path's results are cleared; false with NoPath
  /// when there is no exact solution (an approximate one does not count).
  bool acceptSolution();
  /// Step 4 (when `request.simplify`; otherwise it does nothing): OMPL's path simplifier
  /// (seeded from `request.seed`): at most 5 rounds of vertex reduction and shortcutting, each
  /// operation at most as many attempts as the path has states, stopped between operations once
  /// a tenth of the budget (at least 0.05 s) has passed; every change re-checked by the
  /// snap-free motion validator. Precondition: an accepted
  /// solution (throws cannula::Error otherwise). False only when interrupted.
  bool simplify();
  /// Step 5: re-follows the path start to end with the kinematics, each motion driven from
  /// where the previous one arrived (from `request.start_psi`), every point recorded; when the
  /// simplified path fails, the raw path is tried. On success the path, its check and its
  /// length are in result(); false with ValidationFailed (or Interrupted). Precondition: an
  /// accepted solution (throws cannula::Error otherwise).
  bool finalCheck();
  /// Every step in order, then result().
  PlanResult run();

  /// The result so far: the status of the step that ended the query (Solved after a passed
  /// finalCheck(); InvalidInput while no step has ended it), the timings of the steps run,
  /// goal states, collision checks; total_time is the time since construction.
  PlanResult result() const;

 private:
  struct Impl;  // the OMPL objects (reached through ompl_context.hpp)
  std::unique_ptr<Impl> impl_;
  friend struct PlanningContextAccess;
};

}  // namespace cannula::planning

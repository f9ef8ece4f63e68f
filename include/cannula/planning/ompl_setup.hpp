#pragma once
/// \file
/// The OMPL pieces of cannula::planning: validity checker, snap-free motion validator, tip-target
/// goal region and planner factory (this header includes OMPL). Most users call plan()
/// (planner.hpp) or drive a PlanningContext (planning_context.hpp, whose OMPL objects
/// ompl_context.hpp reaches) instead; these are for building OMPL set-ups of one's own.
///
/// Every piece takes its checks from validity.hpp; they share one CheckerPool, which lends each
/// calling thread a MotionChecker of its own, so all of them are thread safe as OMPL requires.
#include <ompl/base/MotionValidator.h>
#include <ompl/base/Planner.h>
#include <ompl/base/StateValidityChecker.h>
#include <ompl/base/goals/GoalSampleableRegion.h>
#include <ompl/geometric/planners/rrt/RRTConnect.h>

#include <functional>
#include <mutex>
#include <random>

#include "cannula/kinematics/inverse_kinematics.hpp"
#include "cannula/planning/state_space.hpp"
#include "cannula/planning/tip_target.hpp"
#include "cannula/planning/validity.hpp"

namespace cannula::planning {

/// Lends MotionCheckers to threads: acquire() hands out an idle checker (making one when none is
/// idle) and the lease gives it back. Thread safe. The scene must outlive the pool.
class CheckerPool {
 public:
  CheckerPool(const environment::Scene& scene, ValidityOptions options);
  class Lease {
   public:
    Lease(const CheckerPool* pool, std::unique_ptr<MotionChecker> checker);
    Lease(Lease&&) = default;
    ~Lease();
    MotionChecker& operator*() const { return *checker_; }
    MotionChecker* operator->() const { return checker_.get(); }

   private:
    const CheckerPool* pool_;
    std::unique_ptr<MotionChecker> checker_;
  };
  Lease acquire() const;
  const environment::Scene& scene() const { return scene_; }
  const ValidityOptions& options() const { return options_; }
  /// Collision checks made by every checker of the pool so far.
  std::size_t collisionChecks() const;

 private:
  const environment::Scene& scene_;
  ValidityOptions options_;
  mutable std::mutex mutex_;
  mutable std::vector<std::unique_ptr<MotionChecker>> idle_;
  mutable std::vector<const MotionChecker*>
      all_;  ///< every checker made (owned by idle_ or a lease)
};

/// OMPL state validity: MotionChecker::checkState (canonical state, margin, clearance, base).
/// clearance() is the backbone's clearance (m; +infinity without obstacles, 0 for an invalid
/// state).
class ValidityChecker : public ompl::base::StateValidityChecker {
 public:
  ValidityChecker(const ompl::base::SpaceInformationPtr& si,
                  std::shared_ptr<const CheckerPool> pool);
  bool isValid(const ompl::base::State* state) const override;
  double clearance(const ompl::base::State* state) const override;

 private:
  const JointStateSpace* space_;
  std::shared_ptr<const CheckerPool> pool_;
};

/// The snap-free motion validator of validity.hpp: each motion is driven from its first state's
/// canonical state. lastValid gets the last checked valid point and its motion parameter.
class SnapFreeMotionValidator : public ompl::base::MotionValidator {
 public:
  SnapFreeMotionValidator(const ompl::base::SpaceInformationPtr& si,
                          std::shared_ptr<const CheckerPool> pool);
  bool checkMotion(const ompl::base::State* s1, const ompl::base::State* s2) const override;
  bool checkMotion(const ompl::base::State* s1, const ompl::base::State* s2,
                   std::pair<ompl::base::State*, double>& lastValid) const override;

 private:
  const JointStateSpace* space_;
  std::shared_ptr<const CheckerPool> pool_;
  mutable std::mutex count_mutex_;  ///< guards OMPL's valid_ / invalid_ counters
};

/// The goal region of a tip target: a state satisfies it when its canonical tip is within
/// `tolerance` of the target point and (with a direction) its tip tangent within
/// `angular_tolerance` of the direction. Goal states are sampled through the IK
/// (kinematics::IkSolver from random configurations; each answer, converged or only the closest the
/// IK found, kept when it satisfies the region, is a valid state and is not within 1e-4 (m, the
/// state space's metric) of a goal state already found): sampleGoal() hands out the states found so
/// far by addSamples(), in turn. The first IK query uses the given solver (its start table and
/// restarts find a first solution fast); the later ones start from their random seed alone (a copy
/// of the solver's options without table and restarts), because the solver's table and restarts are
/// the same for every query of one target and would give the same few solutions again and again.
/// Thread safe.
class TipGoal : public ompl::base::GoalSampleableRegion {
 public:
  /// The solver must outlive the goal. Throws cannula::Error on an invalid target.
  TipGoal(const ompl::base::SpaceInformationPtr& si, std::shared_ptr<const CheckerPool> pool,
          const kinematics::IkSolver& solver, const TipTarget& target, std::uint64_t seed);
  /// Runs IK until `count` more goal states are found, `max_attempts` IK queries are spent,
  /// `time` (s) has passed or `should_stop` (when set; polled before each IK query) returns
  /// true; returns how many were found.
  int addSamples(int count, int max_attempts, double time,
                 const std::function<bool()>& should_stop = {});
  /// IK queries made so far.
  int attempts() const { return attempts_; }

  void sampleGoal(ompl::base::State* state) const override;
  unsigned int maxSampleCount() const override;
  bool couldSample() const override { return maxSampleCount() > 0; }
  /// Position error of the canonical tip (m), plus 0.01 m per radian of direction error beyond
  /// the tolerance; +infinity for a state without a valid equilibrium.
  double distanceGoal(const ompl::base::State* state) const override;
  bool isSatisfied(const ompl::base::State* state, double* distance) const override;
  bool isSatisfied(const ompl::base::State* state) const override {
    return isSatisfied(state, nullptr);
  }
  const TipTarget& target() const { return target_; }
  /// The goal states found so far, in the order they were found (at most `max`).
  std::vector<kinematics::Configuration> configurations(std::size_t max) const;

 private:
  /// Errors of the canonical tip of `q` (m, rad); false when q has no valid equilibrium.
  bool tipErrors(const kinematics::Configuration& q, double& position, double& angle) const;

  const JointStateSpace* space_;
  std::shared_ptr<const CheckerPool> pool_;
  const kinematics::IkSolver& solver_;
  kinematics::IkSolver single_start_;  ///< solver_'s options, from the seed alone
  TipTarget target_;
  kinematics::IkTarget base_target_;  ///< the target in the robot base frame
  std::mt19937_64 rng_;
  mutable std::mutex mutex_;
  std::vector<ompl::base::State*> samples_;
  mutable std::size_t next_sample_ = 0;
  int attempts_ = 0;

 public:
  ~TipGoal() override;
};

/// RRT-Connect for narrow lumens ("deploy" of allocatePlanner). solve() first tries the
/// insertion-ordered deployment (deploymentPath(), state_space.hpp) from the first start state
/// to each goal state the goal can sample (a GoalSampleableRegion: a TipGoal's IK goal states,
/// or a joint-space goal), every motion checked by the space information's motion validator;
/// the first path that passes is the solution. Otherwise it runs OMPL's RRT-Connect with a
/// DeploymentSampler over those deployment paths for the rest of the time. Parameters (OMPL
/// ParamSet, besides RRT-Connect's "range" and "intermediate_states"): "deployment_bias" (share
/// of the sampler's draws on the deployment paths, [0, 1], default 0.5), "deployment_spread"
/// (the draws' standard deviation, m of the space's metric, default 2e-3) and
/// "deployment_paths" (1: try the deployment paths first, 0: do not; default 1); "range"
/// defaults to kDefaultRange. Requires a JointStateSpace. Thread safe as OMPL planners are (one
/// solve at a time).
class DeploymentRRTConnect : public ompl::geometric::RRTConnect {
 public:
  /// The default extension length (m, the space's metric): 1 cm of joint motion.
  static constexpr double kDefaultRange = 0.01;
  /// `seed` (non-zero) seeds the planner's own random numbers locally.
  DeploymentRRTConnect(const ompl::base::SpaceInformationPtr& si, std::uint64_t seed = 0);
  ompl::base::PlannerStatus solve(const ompl::base::PlannerTerminationCondition& ptc) override;

  double deploymentBias() const { return bias_; }
  /// Throws cannula::Error outside [0, 1].
  void setDeploymentBias(double bias);
  double deploymentSpread() const { return spread_; }
  /// Throws cannula::Error when negative or not finite.
  void setDeploymentSpread(double spread);
  bool tryDeploymentPaths() const { return try_paths_; }
  void setTryDeploymentPaths(bool on) { try_paths_ = on; }
  /// Whether the last solve() was answered by a deployment path (without RRT-Connect).
  bool solvedByDeployment() const { return by_deployment_; }

 private:
  const JointStateSpace* space_;
  double bias_ = 0.5;
  double spread_ = 2e-3;
  bool try_paths_ = true;
  bool by_deployment_ = false;
};

/// Planner names: "deploy" (DeploymentRRTConnect, plan()'s default), "rrtconnect", "rrtstar",
/// "prmstar", "bitstar", "kpiece", "bitrrt", "bkpiece", "lazyprm", "stride" (OMPL's BiTRRT,
/// BKPIECE1, LazyPRM, STRIDE).
const std::vector<std::string>& plannerNames();
/// Throws cannula::Error "<what>: expected one of deploy, rrtconnect, ..., got '<name>'" unless
/// `name` is one of plannerNames() (a command line passes its option, "--planner").
void requirePlannerName(const std::string& name, const std::string& what = "planner");
/// A new planner of that name. Throws cannula::Error listing the names when it is unknown.
/// `range` (m in the state space's metric; 0: the planner's default) sets the extension length
/// of the planners that have one. `seed` (non-zero) seeds the planner's own random numbers
/// locally (every planner but BIT*, BiTRRT and LazyPRM, which keep OMPL's global seeding), so that
/// with a seeded JointStateSpace a run does not depend on other threads. PRM* grows its roadmap
/// in a thread of its own and is not repeatable.
ompl::base::PlannerPtr allocatePlanner(const std::string& name,
                                       const ompl::base::SpaceInformationPtr& si,
                                       double range = 0.0, std::uint64_t seed = 0);

}  // namespace cannula::planning

#include "cannula/planning/ompl_setup.hpp"

#include <ompl/base/SpaceInformation.h>
#include <ompl/geometric/PathGeometric.h>
#include <ompl/geometric/planners/informedtrees/BITstar.h>
#include <ompl/geometric/planners/kpiece/BKPIECE1.h>
#include <ompl/geometric/planners/kpiece/KPIECE1.h>
#include <ompl/geometric/planners/prm/LazyPRM.h>
#include <ompl/geometric/planners/prm/PRMstar.h>
#include <ompl/geometric/planners/rrt/BiTRRT.h>
#include <ompl/geometric/planners/rrt/RRTConnect.h>
#include <ompl/geometric/planners/rrt/RRTstar.h>
#include <ompl/geometric/planners/stride/STRIDE.h>

#include <algorithm>
#include <chrono>
#include <cmath>

#include "cannula/constants.hpp"
#include "cannula/error.hpp"
#include "cannula/kinematics/sampling.hpp"

namespace cannula::planning {

namespace ob = ompl::base;
namespace og = ompl::geometric;
using kinematics::Configuration;

// --- CheckerPool ---------------------------------------------------------------------------

CheckerPool::CheckerPool(const environment::Scene& scene, ValidityOptions options)
    : scene_(scene), options_((requireValid(options), options)) {}

CheckerPool::Lease::Lease(const CheckerPool* pool, std::unique_ptr<MotionChecker> checker)
    : pool_(pool), checker_(std::move(checker)) {}

CheckerPool::Lease::~Lease() {
  if (!checker_) return;
  std::lock_guard<std::mutex> lock(pool_->mutex_);
  pool_->idle_.push_back(std::move(checker_));
}

CheckerPool::Lease CheckerPool::acquire() const {
  {
    std::lock_guard<std::mutex> lock(mutex_);
    if (!idle_.empty()) {
      std::unique_ptr<MotionChecker> c = std::move(idle_.back());
      idle_.pop_back();
      return Lease(this, std::move(c));
    }
  }
  auto made = std::make_unique<MotionChecker>(scene_, options_);
  {
    std::lock_guard<std::mutex> lock(mutex_);
    all_.push_back(made.get());
  }
  return Lease(this, std::move(made));
}

std::size_t CheckerPool::collisionChecks() const {
  std::lock_guard<std::mutex> lock(mutex_);
  std::size_t n = 0;
  for (const MotionChecker* c : all_) n += c->collisionChecks();
  return n;
}

// --- validity and motions ------------------------------------------------------------------

namespace {

const JointStateSpace* jointSpace(const ob::SpaceInformationPtr& si) {
  const auto* space = dynamic_cast<const JointStateSpace*>(si->getStateSpace().get());
  if (space == nullptr)
    throw Error("space information: expected a cannula::planning::JointStateSpace");
  return space;
}

}  // namespace

ValidityChecker::ValidityChecker(const ob::SpaceInformationPtr& si,
                                 std::shared_ptr<const CheckerPool> pool)
    : ob::StateValidityChecker(si), space_(jointSpace(si)), pool_(std::move(pool)) {
  specs_.clearanceComputationType = ob::StateValidityCheckerSpecs::EXACT;
}

bool ValidityChecker::isValid(const ob::State* state) const {
  if (!space_->satisfiesBounds(state)) return false;
  return pool_->acquire()->checkState(space_->toConfiguration(state)).valid();
}

double ValidityChecker::clearance(const ob::State* state) const {
  if (!space_->satisfiesBounds(state)) return 0.0;
  const StateCheck c = pool_->acquire()->checkState(space_->toConfiguration(state), true);
  return c.valid() ? c.state.clearance : 0.0;
}

SnapFreeMotionValidator::SnapFreeMotionValidator(const ob::SpaceInformationPtr& si,
                                                 std::shared_ptr<const CheckerPool> pool)
    : ob::MotionValidator(si), space_(jointSpace(si)), pool_(std::move(pool)) {}

bool SnapFreeMotionValidator::checkMotion(const ob::State* s1, const ob::State* s2) const {
  std::pair<ob::State*, double> unused(nullptr, 0.0);
  return checkMotion(s1, s2, unused);
}

bool SnapFreeMotionValidator::checkMotion(const ob::State* s1, const ob::State* s2,
                                          std::pair<ob::State*, double>& lastValid) const {
  bool ok = false;
  if (space_->satisfiesBounds(s1) && space_->satisfiesBounds(s2)) {
    const Configuration q1 = space_->toConfiguration(s1);
    const Configuration q2 = space_->toConfiguration(s2);
    const MotionCheck m = pool_->acquire()->checkMotion(q1, std::nullopt, q2);
    ok = m.valid();
    lastValid.second = m.last_valid_t;
    if (lastValid.first != nullptr) space_->fromConfiguration(m.last_valid.q, lastValid.first);
  } else {
    lastValid.second = 0.0;
    if (lastValid.first != nullptr) space_->copyState(lastValid.first, s1);
  }
  std::lock_guard<std::mutex> lock(count_mutex_);
  (ok ? valid_ : invalid_) += 1;
  return ok;
}

// --- goals ---------------------------------------------------------------------------------

TipGoal::TipGoal(const ob::SpaceInformationPtr& si, std::shared_ptr<const CheckerPool> pool,
                 const kinematics::IkSolver& solver, const TipTarget& target, std::uint64_t seed)
    : ob::GoalSampleableRegion(si),
      space_(jointSpace(si)),
      pool_(std::move(pool)),
      solver_(solver),
      single_start_(
          space_->model(),
          [&] {
            kinematics::IkOptions o = solver.options();
            o.max_restarts = 0;
            o.table_candidates = 0;
            return o;
          }(),
          0),
      target_((requireValid(target), target)),
      rng_(seed) {
  if (target_.direction) target_.direction->normalize();
  threshold_ = target_.tolerance;
  const Eigen::Isometry3d base_from_world = pool_->scene().worldFromBase().inverse();
  base_target_.position = base_from_world * target_.position;
  if (target_.direction) {
    base_target_.direction = base_from_world.linear() * *target_.direction;
    base_target_.angular_tolerance = kIkAngularShare * target_.angular_tolerance;
  }
}

TipGoal::~TipGoal() {
  for (ob::State* s : samples_) si_->freeState(s);
}

bool TipGoal::tipErrors(const Configuration& q, double& position, double& angle) const {
  const StateCheck c = pool_->acquire()->canonicalState(q);
  if (!c.valid()) return false;
  const TipTargetError e = tipTargetError(target_, c.state.tip);
  position = e.position;
  angle = e.angle;
  return true;
}

double TipGoal::distanceGoal(const ob::State* state) const {
  double position = 0.0, angle = 0.0;
  if (!space_->satisfiesBounds(state) ||
      !tipErrors(space_->toConfiguration(state), position, angle))
    return std::numeric_limits<double>::infinity();
  const double excess = target_.direction ? std::max(0.0, angle - target_.angular_tolerance) : 0.0;
  return position + 0.01 * excess;
}

bool TipGoal::isSatisfied(const ob::State* state, double* distance) const {
  double position = 0.0, angle = 0.0;
  const bool ok =
      space_->satisfiesBounds(state) && tipErrors(space_->toConfiguration(state), position, angle);
  if (distance != nullptr) {
    const double excess =
        target_.direction ? std::max(0.0, angle - target_.angular_tolerance) : 0.0;
    *distance = ok ? position + 0.01 * excess : std::numeric_limits<double>::infinity();
  }
  return ok && position <= target_.tolerance &&
         (!target_.direction || angle <= target_.angular_tolerance);
}

int TipGoal::addSamples(int count, int max_attempts, double time,
                        const std::function<bool()>& should_stop) {
  using Clock = std::chrono::steady_clock;
  const auto deadline = Clock::now() + std::chrono::duration<double>(std::max(time, 0.0));
  const kinematics::RobotModel& model = space_->model();
  int found = 0;
  while (found < count && max_attempts-- > 0 && Clock::now() < deadline) {
    if (should_stop && should_stop()) break;
    ++attempts_;
    // Seeds drawn inside the limits and the state space's rotation bounds.
    Configuration seed = kinematics::randomConfiguration(model, rng_, kPi);
    const kinematics::IkResult r =
        (attempts_ == 1 ? solver_ : single_start_).solve(base_target_, seed);
    // The IK converges to a tighter tolerance than the target's (planning_context.cpp); an
    // answer it could not bring that close may still lie within the target's tolerance (a
    // target at the edge of the workspace): the goal region decides (isSatisfied below), as
    // the diagnosis and the design objective do.
    if (r.status == kinematics::IkStatus::InvalidInput) continue;
    ob::State* s = si_->allocState();
    space_->fromConfiguration(r.q, s);
    space_->enforceBounds(s);
    bool known = false;
    {
      std::lock_guard<std::mutex> lock(mutex_);
      for (const ob::State* g : samples_) known = known || space_->distance(g, s) < 1e-4;
    }
    if (known || !isSatisfied(s) || !si_->isValid(s)) {
      si_->freeState(s);
      continue;
    }
    std::lock_guard<std::mutex> lock(mutex_);
    samples_.push_back(s);
    ++found;
  }
  return found;
}

void TipGoal::sampleGoal(ob::State* state) const {
  std::lock_guard<std::mutex> lock(mutex_);
  if (samples_.empty()) throw Error("TipGoal::sampleGoal: no goal state has been found");
  si_->copyState(state, samples_[next_sample_++ % samples_.size()]);
}

std::vector<Configuration> TipGoal::configurations(std::size_t max) const {
  std::lock_guard<std::mutex> lock(mutex_);
  std::vector<Configuration> out;
  for (std::size_t k = 0; k < samples_.size() && k < max; ++k)
    out.push_back(space_->toConfiguration(samples_[k]));
  return out;
}

unsigned int TipGoal::maxSampleCount() const {
  std::lock_guard<std::mutex> lock(mutex_);
  return static_cast<unsigned int>(samples_.size());
}

// --- planners ------------------------------------------------------------------------------

DeploymentRRTConnect::DeploymentRRTConnect(const ob::SpaceInformationPtr& si, std::uint64_t seed)
    : og::RRTConnect(si), space_(jointSpace(si)) {
  setName("DeploymentRRTConnect");
  // Short extensions pay in narrow lumens (bench/README.md, "Narrow lumens"): OMPL's default,
  // a fifth of the space's extent, is several centimetres of joint motion.
  setRange(kDefaultRange);
  if (seed != 0) rng_.setLocalSeed(static_cast<std::uint_fast32_t>(seed | 1u));
  Planner::declareParam<double>("deployment_bias", this, &DeploymentRRTConnect::setDeploymentBias,
                                &DeploymentRRTConnect::deploymentBias, "0.:.05:1.");
  Planner::declareParam<double>("deployment_spread", this,
                                &DeploymentRRTConnect::setDeploymentSpread,
                                &DeploymentRRTConnect::deploymentSpread, "0.:.0005:.02");
  Planner::declareParam<bool>("deployment_paths", this,
                              &DeploymentRRTConnect::setTryDeploymentPaths,
                              &DeploymentRRTConnect::tryDeploymentPaths, "0,1");
}

void DeploymentRRTConnect::setDeploymentBias(double bias) {
  if (!(bias >= 0.0 && bias <= 1.0))
    throw Error("deployment_bias: expected a probability in [0, 1], got " +
                cannula::numberText(bias));
  bias_ = bias;
}

void DeploymentRRTConnect::setDeploymentSpread(double spread) {
  if (!(spread >= 0.0) || !std::isfinite(spread))
    throw Error("deployment_spread: expected a finite length >= 0, got " +
                cannula::numberText(spread));
  spread_ = spread;
}

ob::PlannerStatus DeploymentRRTConnect::solve(const ob::PlannerTerminationCondition& ptc) {
  checkValidity();
  by_deployment_ = false;
  auto* goal = dynamic_cast<ob::GoalSampleableRegion*>(pdef_->getGoal().get());
  if (goal == nullptr || pdef_->getStartStateCount() == 0) return og::RRTConnect::solve(ptc);
  const ob::State* start = pdef_->getStartState(0);
  const kinematics::RobotModel& model = space_->model();
  if (!space_->satisfiesBounds(start)) return og::RRTConnect::solve(ptc);
  const Configuration q0 = space_->toConfiguration(start);
  // The goal states sampled so far (a TipGoal hands out its IK goal states in turn).
  std::vector<Configuration> goals;
  {
    ob::State* g = si_->allocState();
    const unsigned count = std::min(goal->maxSampleCount(), 256u);
    for (unsigned k = 0; k < count; ++k) {
      goal->sampleGoal(g);
      if (space_->satisfiesBounds(g)) goals.push_back(space_->toConfiguration(g));
    }
    si_->freeState(g);
  }
  if (try_paths_) {
    ob::State* a = si_->allocState();
    ob::State* b = si_->allocState();
    for (const Configuration& q : goals) {
      if (ptc) break;
      const std::vector<Configuration> path = deploymentPath(model, q0, q);
      bool ok = true;
      for (std::size_t i = 1; ok && i < path.size(); ++i) {
        space_->fromConfiguration(path[i - 1], a);
        space_->fromConfiguration(path[i], b);
        ok = si_->checkMotion(a, b);
      }
      if (!ok) continue;
      auto solution = std::make_shared<og::PathGeometric>(si_);
      for (const Configuration& v : path) {
        space_->fromConfiguration(v, a);
        solution->append(a);
      }
      si_->freeState(a);
      si_->freeState(b);
      pdef_->addSolutionPath(solution, false, 0.0, getName());
      by_deployment_ = true;
      return ob::PlannerStatus::EXACT_SOLUTION;
    }
    si_->freeState(a);
    si_->freeState(b);
  }
  if (bias_ > 0.0 && !goals.empty())
    sampler_ = std::make_shared<DeploymentSampler>(space_, q0, goals, bias_, spread_);
  return og::RRTConnect::solve(ptc);
}

const std::vector<std::string>& plannerNames() {
  static const std::vector<std::string> names = {"rrtconnect", "rrtstar", "prmstar", "bitstar",
                                                 "kpiece",     "deploy",  "bitrrt",  "bkpiece",
                                                 "lazyprm",    "stride"};
  return names;
}

namespace {

/// An OMPL planner whose protected random number generator is seeded locally.
template <class P>
class Seeded : public P {
 public:
  Seeded(const ob::SpaceInformationPtr& si, std::uint64_t seed) : P(si) {
    if (seed != 0) this->rng_.setLocalSeed(static_cast<std::uint_fast32_t>(seed | 1u));
  }
};

template <class P>
std::shared_ptr<P> withRange(std::shared_ptr<P> p, double range) {
  if (range > 0.0) p->setRange(range);
  return p;
}

}  // namespace

ob::PlannerPtr allocatePlanner(const std::string& name, const ob::SpaceInformationPtr& si,
                               double range, std::uint64_t seed) {
  if (name == "rrtconnect")
    return withRange(std::make_shared<Seeded<og::RRTConnect>>(si, seed), range);
  if (name == "rrtstar") return withRange(std::make_shared<Seeded<og::RRTstar>>(si, seed), range);
  if (name == "prmstar") return std::make_shared<Seeded<og::PRMstar>>(si, seed);
  if (name == "bitstar") {
    // Without graph pruning: OMPL 1.5's BIT* may prune the start and the goal vertex of a direct
    // start-to-goal solution when the goal region has several goal states, then dereference the
    // pruned goal when it publishes the solution (a segfault in bestPathFromGoalToStart, seen
    // in plan_bench on the synthetic tasks at 0.1 s). Pruning only saves memory and time on
    // long runs; the queries here are seconds long.
    auto p = std::make_shared<og::BITstar>(si);
    p->setPruning(false);
    return p;
  }
  if (name == "kpiece") return withRange(std::make_shared<Seeded<og::KPIECE1>>(si, seed), range);
  if (name == "deploy") return withRange(std::make_shared<DeploymentRRTConnect>(si, seed), range);
  if (name == "bitrrt") return withRange(std::make_shared<og::BiTRRT>(si), range);
  if (name == "bkpiece") return withRange(std::make_shared<Seeded<og::BKPIECE1>>(si, seed), range);
  if (name == "lazyprm") return withRange(std::make_shared<og::LazyPRM>(si), range);
  if (name == "stride") return withRange(std::make_shared<Seeded<og::STRIDE>>(si, seed), range);
  requirePlannerName(name);                                            // throws: not a planner name
  throw Error("planner: '" + name + "' is listed but not allocated");  // unreachable
}

void requirePlannerName(const std::string& name, const std::string& what) {
  const std::vector<std::string>& names = plannerNames();
  if (std::find(names.begin(), names.end(), name) != names.end()) return;
  std::string list;
  for (const std::string& s : names) list += (list.empty() ? "" : ", ") + s;
  throw Error(what + ": expected one of " + list + ", got '" + name + "'");
}

}  // namespace cannula::planning

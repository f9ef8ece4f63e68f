#include "cannula/planning/validity.hpp"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <functional>
#include <limits>
#include <locale>
#include <sstream>
#include <utility>

#include "cannula/constants.hpp"
#include "cannula/error.hpp"
#include "cannula/kinematics/limit_messages.hpp"
#include "cannula/kinematics/shape.hpp"
#include "cannula/planning/diagnosis.hpp"

namespace cannula::planning {

using kinematics::Configuration;
using kinematics::TubeVector;

namespace {

/// "the backbone comes 0.18 mm from the scene, within the required clearance of 0.2 mm" (the
/// scene's length unit; the two numbers printed apart), or without a known clearance (NaN, a
/// check that asked only whether it is clear) "the backbone comes within the required
/// clearance of 0.2 mm of the scene".
std::string tooCloseText(const environment::Scene& scene, double clearance, double required) {
  if (!std::isfinite(clearance))
    return "the backbone comes within the required clearance of " + formatLength(scene, required) +
           " of the scene";
  const double unit = scene.metresPerUnit();
  const auto [value, bound] = distinctNumberTexts(clearance / unit, required / unit);
  return "the backbone comes " + value + " " + scene.lengthUnit() +
         " from the scene, within the required clearance of " + bound + " " + scene.lengthUnit();
}

/// Deeper bisection than this means the backbone moves discontinuously along the motion.
constexpr int kMaxBisections = 40;
/// A motion arrives in the end's canonical state when every angle agrees to this (rad).
constexpr double kSameStateTolerance = 1e-6;

Configuration lerp(const Configuration& a, const Configuration& b, double t) {
  Configuration q;
  q.translation = a.translation + t * (b.translation - a.translation);
  q.rotation = a.rotation + t * (b.rotation - a.rotation);
  return q;
}

void requireOption(double value, const char* name, bool allow_zero) {
  const bool ok = std::isfinite(value) && (allow_zero ? value >= 0.0 : value > 0.0);
  if (!ok) {
    std::ostringstream s;
    s << name << ": expected a " << (allow_zero ? "non-negative" : "positive")
      << " finite number, got " << value;
    throw Error(s.str());
  }
}

/// The joint-limit check of q with its message in the scene's units (messageUnits): the SI check
/// first, as every state check makes it (no allocation when q is inside), the message only for a
/// configuration outside.
kinematics::LimitCheck limitsInSceneUnits(const environment::Scene& scene, const Configuration& q) {
  kinematics::LimitCheck c = scene.robot().checkLimits(q);
  if (!c.ok) c = kinematics::checkLimits(scene.robot(), q, messageUnits(scene));
  return c;
}

}  // namespace

void requireValid(const ValidityOptions& o) {
  requireOption(o.min_margin, "min_margin", true);
  requireOption(o.clearance, "clearance", true);
  requireOption(o.max_capsule_length, "max_capsule_length", false);
  requireOption(o.max_displacement, "max_displacement", false);
  requireOption(o.displacement_spacing, "displacement_spacing", false);
  requireOption(o.max_rotation_step, "max_rotation_step", false);
  requireOption(o.max_translation_step, "max_translation_step", false);
  if (o.min_margin > 1.0)
    throw Error("min_margin: expected at most 1 (the margin never exceeds 1), got " +
                cannula::numberText(o.min_margin));
  try {
    kinematics::requireValid(o.follow);
  } catch (const Error& e) {
    throw Error(std::string("follow.") + e.what());
  }
}

const char* toString(StateStatus s) {
  switch (s) {
    case StateStatus::Valid:
      return "valid";
    case StateStatus::OutsideJointLimits:
      return "outside_joint_limits";
    case StateStatus::NotConverged:
      return "not_converged";
    case StateStatus::SnapsFromRest:
      return "snaps_from_rest";
    case StateStatus::LowMargin:
      return "low_margin";
    case StateStatus::InCollision:
      return "in_collision";
    case StateStatus::TooClose:
      return "too_close";
    case StateStatus::BaseOutsideLumen:
      return "base_outside_lumen";
  }
  return "unknown";
}

const char* toString(MotionStatus s) {
  switch (s) {
    case MotionStatus::Valid:
      return "valid";
    case MotionStatus::StartInvalid:
      return "start_invalid";
    case MotionStatus::OutsideJointLimits:
      return "outside_joint_limits";
    case MotionStatus::NotConverged:
      return "not_converged";
    case MotionStatus::Snap:
      return "snap";
    case MotionStatus::BranchJump:
      return "branch_jump";
    case MotionStatus::LowMargin:
      return "low_margin";
    case MotionStatus::InCollision:
      return "in_collision";
    case MotionStatus::TooClose:
      return "too_close";
  }
  return "unknown";
}

MotionChecker::MotionChecker(const environment::Scene& scene, ValidityOptions options)
    : scene_(scene),
      options_((requireValid(options), options)),
      data_(scene.robot()),
      scene_checker_(scene, options.max_capsule_length) {}

MotionChecker::~MotionChecker() = default;

bool MotionChecker::shapeAt(const Configuration& q, const TubeVector& psi, CheckedState& out) {
  const kinematics::RobotModel& model = scene_.robot();
  const kinematics::SolveResult r =
      kinematics::solveAt(model, data_, q, psi, options_.follow.solver);
  if (r.status != kinematics::SolveStatus::Converged) return false;
  out.q = q;
  out.psi = r.psi;
  out.tip = scene_.worldFromBase() * kinematics::computeShape(model, data_, r.psi);
  out.stability_margin = kinematics::stabilityMargin(model, data_, r.psi);
  out.clearance = std::numeric_limits<double>::quiet_NaN();
  data_.psi = r.psi;
  data_.has_solution = true;
  return true;
}

StateStatus MotionChecker::collisionStatus(bool with_clearance, CheckedState& out, bool counted) {
  if (!scene_.baseInsideLumen()) return StateStatus::BaseOutsideLumen;
  if (!scene_checker_.hasObstacles()) {
    out.clearance = std::numeric_limits<double>::infinity();
    return StateStatus::Valid;
  }
  if (counted) ++collision_checks_;
  if (!with_clearance)
    return scene_checker_.validWithClearance(data_, options_.clearance) ? StateStatus::Valid
                                                                        : StateStatus::TooClose;
  const environment::SceneCheck c = scene_checker_.check(data_);
  out.clearance = c.contact.clearance;
  if (c.contact.in_collision) return StateStatus::InCollision;
  if (c.contact.clearance <= options_.clearance) return StateStatus::TooClose;
  return StateStatus::Valid;
}

/// How far a backbone moved: the largest distance between points at equal arc length (a
/// shorter backbone is compared by its tip), plus (with_growth) the largest growth of the swept
/// radius there, plus the chord bound between the compared points (both arcs can bow out by
/// kappa h^2 / 8). Bisection uses the positions only: a radius step where an outer tube's end
/// passes cannot be made smaller by bisecting; the advancement counts it.
double MotionChecker::displacement(const BackboneSamples& a, const BackboneSamples& b,
                                   bool with_growth) {
  const std::size_t n = std::max(a.points.size(), b.points.size());
  double d = 0.0;
  for (std::size_t k = 0; k < n; ++k) {
    const std::size_t ka = std::min(k, a.points.size() - 1);
    const std::size_t kb = std::min(k, b.points.size() - 1);
    const double grow = with_growth ? std::max(0.0, b.radii[kb] - a.radii[ka]) : 0.0;
    d = std::max(d, (a.points[ka] - b.points[kb]).norm() + grow);
  }
  return d + a.bow + b.bow;
}

void MotionChecker::backbone(BackboneSamples& out) const {
  // Backbone positions (base frame) at s = 0, h, 2h, ... and the tip, with the radius of the
  // outermost tube present there, from the last computed shape.
  out.points.clear();
  out.radii.clear();
  const kinematics::RobotModel& model = scene_.robot();
  const double h = options_.displacement_spacing;
  const std::vector<kinematics::Link>& pieces = kinematics::backbonePieces(model, data_);
  const std::size_t links = pieces.size();
  double s = 0.0, radius = 0.0, kappa_max = 0.0;
  for (std::size_t j = 0; j < links; ++j) {
    const kinematics::Link& link = pieces[j];
    if (link.present == 0 || link.length <= 0.0) continue;
    int outermost = 0;
    while (((link.present >> outermost) & 1u) == 0u) ++outermost;
    radius = 0.5 * model.tube(outermost).spec.outer_diameter;
    kappa_max = std::max(kappa_max, data_.link_curvature[j].norm());
    const double end = link.s_begin + link.length;
    while (s < end) {
      out.points.push_back((data_.link_frames[j] *
                            kinematics::arcTransform(data_.link_curvature[j], s - link.s_begin))
                               .translation());
      out.radii.push_back(radius);
      s += h;
    }
  }
  out.points.push_back(links == 0 ? Eigen::Vector3d::Zero()
                                  : Eigen::Vector3d(data_.link_frames[links].translation()));
  out.radii.push_back(radius);
  out.bow = kappa_max * h * h / 8.0;
}

kinematics::PathResult MotionChecker::fromRest(const Configuration& q) {
  const Key key = keyOf(q);
  if (auto it = rest_cache_.find(key); it != rest_cache_.end()) return it->second;
  kinematics::PathResult out = computeFromRest(q);
  out.samples.clear();
  if (rest_cache_.size() >= kCacheSize) rest_cache_.clear();
  rest_cache_[key] = out;
  return out;
}

kinematics::PathResult MotionChecker::computeFromRest(const Configuration& q) {
  const kinematics::RobotModel& model = scene_.robot();
  kinematics::PathResult out;
  // Where the energy is convex in psi for every psi, its minimum is unique: turning from rest
  // cannot snap and ends in it, so one solve replaces the continuation. Sufficient (Gershgorin
  // on the Hessian c_i delta_ik + W_ik terms, |cos| <= 1): c_i > sum_k |W_ik| + sum_{k free}
  // |W_ik| for every free tube i.
  const kinematics::SolveResult direct =
      kinematics::solveAt(model, data_, q, q.rotation, options_.follow.solver);
  ++out.solves;
  const kinematics::TorsionProblem& p = data_.problem;
  // The Cosserat model has no such bound here: it always follows the path from rest.
  bool convex = direct.status == kinematics::SolveStatus::Converged &&
                model.torsion() != kinematics::TorsionModel::Cosserat;
  for (int i = 0; convex && i < p.size(); ++i) {
    if (p.held(i)) continue;
    double bound = 0.0;
    for (int k = 0; k < p.size(); ++k)
      if (k != i) bound += (p.held(k) ? 1.0 : 2.0) * std::abs(p.W(i, k));
    convex = p.c[i] > bound;
  }
  if (convex) {
    out.status = kinematics::PathStatus::Completed;
    out.final_psi = direct.psi;
    return out;
  }
  kinematics::PathFollowOptions follow = options_.follow;
  // Start the continuation with steps of about half a radian (fewer halvings than one step).
  follow.samples =
      static_cast<int>(std::clamp(std::ceil(q.rotation.cwiseAbs().maxCoeff() / 0.5), 1.0, 1e4));
  follow.stop_at_first_snap = true;
  return kinematics::turnFromRest(model, q, follow);
}

std::size_t MotionChecker::KeyHash::operator()(const Key& k) const {
  std::size_t h = 1469598103934665603ull;
  for (std::size_t i = 0; i < k.size(); ++i) {
    std::uint64_t bits = 0;
    std::memcpy(&bits, &k[i], sizeof bits);
    h = (h ^ bits) * 1099511628211ull;
  }
  return h;
}

MotionChecker::Key MotionChecker::keyOf(const Configuration& q) {
  Key k{};
  k.fill(0.0);
  for (Eigen::Index i = 0; i < q.translation.size(); ++i) {
    k[2 * i] = q.translation[i];
    k[2 * i + 1] = q.rotation[i];
  }
  return k;
}

StateCheck MotionChecker::checkState(const Configuration& q, bool with_clearance) {
  // Planners check the same states again and again (tree nodes start many motions): the result
  // of a state, a pure function of q, is kept in a bounded cache.
  scene_.robot().requireConfiguration(q, "state");
  const Key key = keyOf(q);
  if (auto it = state_cache_.find(key); it != state_cache_.end()) {
    const StateCheck& c = it->second;
    if (!with_clearance || !c.valid() || !std::isnan(c.state.clearance)) {
      if (c.valid()) refreshShape(c.state);
      return c;
    }
  }
  StateCheck out = computeState(q, with_clearance);
  if (state_cache_.size() >= kCacheSize) state_cache_.clear();
  state_cache_[key] = out;
  return out;
}

void MotionChecker::refreshShape(const CheckedState& state) {
  CheckedState scratch;
  shapeAt(state.q, state.psi, scratch);
}

StateCheck MotionChecker::computeState(const Configuration& q, bool with_clearance) {
  StateCheck out = canonicalState(q);
  if (!out.valid()) return out;
  out.status = collisionStatus(with_clearance, out.state);
  if (out.status == StateStatus::InCollision) out.message = "the backbone touches the scene";
  if (out.status == StateStatus::TooClose) {
    out.message = tooCloseText(scene_, out.state.clearance, options_.clearance);
  }
  return out;
}

StateCheck MotionChecker::canonicalState(const Configuration& q) {
  const kinematics::RobotModel& model = scene_.robot();
  model.requireConfiguration(q, "state");
  StateCheck out;
  out.state.q = q;
  out.state.psi = q.rotation;
  if (const kinematics::LimitCheck c = limitsInSceneUnits(scene_, q); !c.ok) {
    out.status = StateStatus::OutsideJointLimits;
    out.message = c.message;
    return out;
  }
  if (!scene_.baseInsideLumen()) {
    out.status = StateStatus::BaseOutsideLumen;
    out.message = "the scene's base lies outside its lumen";
    return out;
  }
  const kinematics::PathResult rest = fromRest(q);
  if (rest.status == kinematics::PathStatus::StoppedAtSnap) {
    out.status = StateStatus::SnapsFromRest;
    out.message = "turning the tubes from rest to this state snaps";
    return out;
  }
  if (rest.status != kinematics::PathStatus::Completed || !shapeAt(q, rest.final_psi, out.state)) {
    out.status = StateStatus::NotConverged;
    out.message = rest.message.empty() ? "the equilibrium solver did not converge" : rest.message;
    return out;
  }
  if (out.state.stability_margin < options_.min_margin) {
    out.status = StateStatus::LowMargin;
    std::ostringstream s;
    const auto [value, bound] =
        distinctNumberTexts(out.state.stability_margin, options_.min_margin);
    s << "stability margin " << value << " below " << bound;
    out.message = s.str();
  }
  return out;
}

MotionCheck MotionChecker::checkMotion(const Configuration& q0,
                                       const std::optional<TubeVector>& psi0,
                                       const Configuration& q1, bool record) {
  const kinematics::RobotModel& model = scene_.robot();
  model.requireConfiguration(q0, "motion start");
  model.requireConfiguration(q1, "motion end");
  if (psi0 && (psi0->size() != model.tubeCount() || !psi0->allFinite()))
    throw Error("motion start psi: expected " + std::to_string(model.tubeCount()) +
                " finite angles");
  MotionCheck out;
  const std::size_t checks_before = collision_checks_.load();
  std::string message;
  MotionNode start;
  MotionStatus status = motionStart(q0, psi0, q1, record, start, out, message);
  if (status != MotionStatus::Valid) {
    finishMotion(status, std::move(message), nullptr, checks_before, out);
    return out;
  }
  const CheckedState start_state = start.state;
  TubeVector arrived;
  status = followMotion(q0, q1, record, std::move(start), out, message, arrived);
  if (status == MotionStatus::Valid) status = motionArrival(q1, arrived, message);
  finishMotion(status, std::move(message), &start_state, checks_before, out);
  return out;
}

MotionStatus MotionChecker::motionStart(const Configuration& q0,
                                        const std::optional<TubeVector>& psi0,
                                        const Configuration& q1, bool record, MotionNode& start,
                                        MotionCheck& out, std::string& why) {
  for (const auto& [q, name] : {std::pair{&q0, "start"}, std::pair{&q1, "end"}}) {
    if (const kinematics::LimitCheck c = limitsInSceneUnits(scene_, *q); !c.ok) {
      why = std::string("motion ") + name + ": " + c.message;
      return MotionStatus::OutsideJointLimits;
    }
  }
  const bool obstacles = scene_checker_.hasObstacles();
  // The start state, with its clearance (the first reference of the advancement).
  if (!psi0) {
    const StateCheck c = checkState(q0, obstacles);
    if (!c.valid()) {
      out.last_valid = c.state;
      why = std::string("motion start: ") + c.message;
      return MotionStatus::StartInvalid;
    }
    start.state = c.state;
  } else {
    if (!shapeAt(q0, *psi0, start.state)) {
      why = "motion start: no equilibrium at the given psi";
      return MotionStatus::StartInvalid;
    }
    out.last_valid = start.state;
    if (start.state.stability_margin < options_.min_margin) {
      why = "motion start: stability margin too small";
      return MotionStatus::StartInvalid;
    }
    if (collisionStatus(obstacles, start.state) != StateStatus::Valid) {
      why = "motion start: the backbone is not clear";
      return MotionStatus::StartInvalid;
    }
  }
  // data_ holds the start's shape (checkState and collisionStatus leave it there).
  backbone(start.backbone);
  out.last_valid = start.state;
  out.last_valid_t = 0.0;
  if (record) out.checked.push_back(start.state);
  return MotionStatus::Valid;
}

MotionStatus MotionChecker::followMotion(const Configuration& q0, const Configuration& q1,
                                         bool record, MotionNode start, MotionCheck& out,
                                         std::string& message, TubeVector& arrived) {
  const kinematics::RobotModel& model = scene_.robot();
  const bool obstacles = scene_checker_.hasObstacles();
  // Continuation samples at most max_rotation_step / max_translation_step apart.
  const double rotation_span = (q1.rotation - q0.rotation).cwiseAbs().maxCoeff();
  const double translation_span = (q1.translation - q0.translation).cwiseAbs().maxCoeff();
  const double steps = std::max(rotation_span / options_.max_rotation_step,
                                translation_span / options_.max_translation_step);
  kinematics::PathFollowOptions follow = options_.follow;
  follow.samples = static_cast<int>(std::clamp(std::ceil(steps), 1.0, 1e6));
  follow.stop_at_first_snap = true;
  const kinematics::PathResult path =
      kinematics::followPath(model, q0, start.state.psi, q1, follow);
  if (path.status == kinematics::PathStatus::NotConverged) {
    message = path.message;
    return MotionStatus::NotConverged;
  }

  // Conservative advancement: a collision query at the reference point `ref` gives its
  // clearance; every later point whose backbone moved less than (clearance - required -
  // max_displacement) from ref's is clear by the triangle inequality, so it needs no query.
  // Consecutive points are at most max_displacement apart (intervals are bisected until so).
  // With `record` every point is queried (its clearance is reported).
  const double required = options_.clearance;
  MotionNode ref = start;
  // Near the wall a clearance covers no later point (consecutive points move up to
  // max_displacement): there the distance query buys nothing, and the contact test with the
  // radii grown by the clearance (collides: a walk that stops at the first triangle in reach)
  // decides each point alone, at a fraction of its cost. `near_clearance` is the last clearance
  // measured; after kContactRun such tests a distance query looks again.
  constexpr int kContactRun = 8;
  constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
  double near_clearance = ref.backbone.points.size() > 1 ? ref.state.clearance : kNaN;
  int contact_run = 0;
  std::function<MotionStatus(const MotionNode&, MotionNode&, int, std::string&)> advance =
      [&](const MotionNode& prev, MotionNode& next, int depth, std::string& why) -> MotionStatus {
    if (displacement(prev.backbone, next.backbone, false) > options_.max_displacement) {
      if (depth >= kMaxBisections) {
        why = "the backbone moves discontinuously along the motion";
        return MotionStatus::NotConverged;
      }
      MotionNode mid;
      const double t = 0.5 * (prev.state.t + next.state.t);
      const Configuration qm = lerp(q0, q1, t);
      kinematics::PathFollowOptions sub = follow;
      sub.samples = 1;
      const kinematics::PathResult r =
          kinematics::followPath(model, prev.state.q, prev.state.psi, qm, sub);
      if (r.status == kinematics::PathStatus::StoppedAtSnap) {
        why = "the robot snaps";
        return MotionStatus::Snap;
      }
      if (r.status != kinematics::PathStatus::Completed || !shapeAt(qm, r.final_psi, mid.state)) {
        why = "the continuation failed";
        return MotionStatus::NotConverged;
      }
      mid.state.t = t;
      backbone(mid.backbone);
      if (const MotionStatus s = advance(prev, mid, depth + 1, why); s != MotionStatus::Valid)
        return s;
      return advance(mid, next, depth + 1, why);
    }
    if (next.state.stability_margin < options_.min_margin) {
      std::ostringstream s;
      const auto [value, bound] =
          distinctNumberTexts(next.state.stability_margin, options_.min_margin);
      s << "the stability margin drops to " << value << " (below " << bound << ")";
      why = s.str();
      return MotionStatus::LowMargin;
    }
    if (obstacles) {
      const double moved = displacement(ref.backbone, next.backbone, true);
      // A fully retracted reference has no capsules (clearance +inf) but a base point whose
      // clearance is unknown: it covers nothing.
      const double ref_clearance = ref.backbone.points.size() > 1 ? ref.state.clearance : 0.0;
      const bool covered = !record && moved + options_.max_displacement < ref_clearance - required;
      if (covered) {
        next.state.clearance = std::numeric_limits<double>::quiet_NaN();
      } else {
        // The collision query needs next's shape in data_.
        if (!shapeAt(next.state.q, next.state.psi, next.state)) {
          why = "the equilibrium solver did not converge";
          return MotionStatus::NotConverged;
        }
        const bool contact_only = !record && contact_run < kContactRun &&
                                  near_clearance < required + 2.0 * options_.max_displacement;
        StateStatus c = contact_only ? collisionStatus(false, next.state) : StateStatus::Valid;
        if (contact_only && c == StateStatus::Valid) {
          next.state.clearance = kNaN;
          ++contact_run;
        } else {
          // Measured: the clearance (and, for a point the contact test refused, whether it
          // touches the scene or only comes too close).
          c = collisionStatus(true, next.state, !contact_only);
          near_clearance = next.state.clearance;
          contact_run = 0;
        }
        if (c != StateStatus::Valid) {
          if (c == StateStatus::InCollision) {
            why = "the backbone touches the scene";
            return MotionStatus::InCollision;
          }
          why = tooCloseText(scene_, next.state.clearance, required);
          return MotionStatus::TooClose;
        }
        ref = next;
      }
    } else {
      next.state.clearance = std::numeric_limits<double>::infinity();
    }
    out.last_valid = next.state;
    out.last_valid_t = next.state.t;
    if (record) out.checked.push_back(next.state);
    return MotionStatus::Valid;
  };

  MotionNode prev = std::move(start);
  for (std::size_t k = 1; k < path.samples.size(); ++k) {
    const kinematics::PathSample& sample = path.samples[k];
    MotionNode next;
    if (!shapeAt(sample.q, sample.psi, next.state)) {
      message = "the equilibrium solver did not converge";
      return MotionStatus::NotConverged;
    }
    next.state.t = sample.t;
    backbone(next.backbone);
    std::string why;
    if (const MotionStatus s = advance(prev, next, 0, why); s != MotionStatus::Valid) {
      std::ostringstream m;
      m << why << ", past fraction " << out.last_valid_t << " of the motion";
      message = m.str();
      return s;
    }
    prev = std::move(next);
  }
  if (path.status == kinematics::PathStatus::StoppedAtSnap) {
    std::ostringstream m;
    m << "the robot snaps at fraction " << path.snaps.front().t << " of the motion";
    message = m.str();
    return MotionStatus::Snap;
  }
  arrived = path.final_psi;
  return MotionStatus::Valid;
}

MotionStatus MotionChecker::motionArrival(const Configuration& q1, const TubeVector& arrived,
                                          std::string& why) {
  const kinematics::PathResult rest = fromRest(q1);
  if (rest.status != kinematics::PathStatus::Completed) {
    why = "the end state is not reached from rest without a snap";
    return MotionStatus::BranchJump;
  }
  const double difference = (rest.final_psi - arrived).cwiseAbs().maxCoeff();
  if (!(difference <= kSameStateTolerance)) {
    std::ostringstream m;
    m << "the motion arrives on another branch than the end's canonical state (psi differs by "
      << difference / kRadiansPerDegree << " deg)";
    why = m.str();
    return MotionStatus::BranchJump;
  }
  return MotionStatus::Valid;
}

void MotionChecker::finishMotion(MotionStatus status, std::string message,
                                 const CheckedState* start_state, std::size_t checks_before,
                                 MotionCheck& out) {
  out.status = status;
  out.message = std::move(message);
  // The last valid point is handed out as a state of its own (planners add it to their
  // trees): it must be the canonical state of its q, or later motions from it would start
  // from the wrong branch. Otherwise the motion's start is the last valid point.
  if (status != MotionStatus::Valid && out.last_valid_t > 0.0 && start_state != nullptr) {
    const kinematics::PathResult rest = fromRest(out.last_valid.q);
    const bool canonical =
        rest.status == kinematics::PathStatus::Completed &&
        (rest.final_psi - out.last_valid.psi).cwiseAbs().maxCoeff() <= kSameStateTolerance;
    if (!canonical) {
      out.last_valid = *start_state;
      out.last_valid_t = 0.0;
    }
  }
  out.collision_checks = static_cast<int>(collision_checks_.load() - checks_before);
}

void MotionChecker::markCanonical(PathCheck& check) {
  std::size_t next_vertex = 0;
  for (std::size_t k = 0; k < check.checked.size(); ++k) {
    if (next_vertex < check.vertex_index.size() && check.vertex_index[next_vertex] == k) {
      ++next_vertex;
      continue;
    }
    CheckedState& c = check.checked[k];
    const kinematics::PathResult rest = fromRest(c.q);
    c.canonical = rest.status == kinematics::PathStatus::Completed &&
                  (rest.final_psi - c.psi).cwiseAbs().maxCoeff() <= kSameStateTolerance;
  }
}

PathCheck MotionChecker::checkPath(const std::vector<Configuration>& vertices,
                                   const std::optional<TubeVector>& start_psi, bool record) {
  if (vertices.empty()) throw Error("path: expected at least one vertex, got none");
  PathCheck out;
  out.min_clearance = std::numeric_limits<double>::infinity();
  auto take = [&](const CheckedState& s) {
    out.min_margin = std::min(out.min_margin, s.stability_margin);
    if (!std::isnan(s.clearance)) out.min_clearance = std::min(out.min_clearance, s.clearance);
    if (record) out.checked.push_back(s);
  };
  std::optional<TubeVector> psi = start_psi;
  if (vertices.size() == 1) {
    MotionCheck m = checkMotion(vertices[0], psi, vertices[0], record);
    out.status = m.status;
    out.message = m.message;
    if (!m.valid()) {
      out.failed_segment = 0;
      out.motion_message = m.message;
    }
    if (!m.checked.empty()) take(m.checked.front());
    out.vertex_index.push_back(0);
    return out;
  }
  for (std::size_t i = 0; i + 1 < vertices.size(); ++i) {
    MotionCheck m = checkMotion(vertices[i], psi, vertices[i + 1], record);
    if (!m.valid()) {
      out.status = m.status;
      out.failed_segment = static_cast<int>(i);
      out.message = "segment " + std::to_string(i) + ": " + m.message;
      out.motion_message = m.message;
      return out;
    }
    if (record) {
      for (std::size_t k = i == 0 ? 0 : 1; k < m.checked.size(); ++k) {
        take(m.checked[k]);
        if (i == 0 && k == 0) out.vertex_index.push_back(0);
      }
      out.vertex_index.push_back(out.checked.size() - 1);
    } else {
      take(m.last_valid);
    }
    psi = m.last_valid.psi;
  }
  return out;
}

}  // namespace cannula::planning

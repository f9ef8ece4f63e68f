#include "cannula/kinematics/inverse_kinematics.hpp"

#include <Eigen/Cholesky>
#include <algorithm>
#include <cmath>
#include <random>
#include <sstream>

#include "cannula/constants.hpp"
#include "cannula/error.hpp"
#include "cannula/kinematics/sampling.hpp"

namespace cannula::kinematics {

const char* toString(IkStatus status) {
  switch (status) {
    case IkStatus::Converged:
      return "converged";
    case IkStatus::NotConverged:
      return "not_converged";
    case IkStatus::InvalidInput:
      return "invalid_input";
  }
  return "unknown";
}

Configuration projectToLimits(const RobotModel& model, const Configuration& q) {
  model.requireConfiguration(q, "q");
  Configuration out = q;
  const int n = model.tubeCount();
  for (int i = 0; i < n; ++i) {
    const Tube& t = model.tube(i);
    double lo = -t.length, hi = 0.0;
    if (i > 0) {
      const Tube& o = model.tube(i - 1);
      lo = std::max(lo, out.translation[i - 1] + o.length - t.length);
      hi = std::min(hi, out.translation[i - 1]);
    }
    out.translation[i] = std::clamp(q.translation[i], lo, hi);
    out.rotation[i] = std::clamp(q.rotation[i], std::max(t.spec.rotation_min, -kMaxRotation),
                                 std::min(t.spec.rotation_max, kMaxRotation));
  }
  return out;
}

namespace {

using Clock = std::chrono::steady_clock;
using Vector6 = Eigen::Matrix<double, 6, 1>;
using ResidualJacobian = Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, 0, 6, 2 * kMaxTubes>;

enum class Mode { Position, Direction, Pose };

struct Errors {
  Vector6 e = Vector6::Zero();  // weighted residual target - current (rows used: see rows)
  int rows = 3;
  double position = 0.0, direction = 0.0, orientation = 0.0;
  double cost() const { return 0.5 * e.head(rows).squaredNorm(); }
};

Eigen::Vector3d rotationLog(const Eigen::Matrix3d& r) {
  const Eigen::AngleAxisd aa(r);
  return aa.axis() * aa.angle();
}

struct Problem {
  const RobotModel& model;
  const IkTarget& target;
  const IkOptions& options;
  Mode mode;
  Eigen::Vector3d direction;  // unit, when mode == Direction
};

Errors errorsAt(const Problem& p, const Eigen::Isometry3d& tip) {
  Errors out;
  const Eigen::Vector3d dp = p.target.position - tip.translation();
  out.e.head<3>() = dp;
  out.position = dp.norm();
  const Eigen::Vector3d z = tip.linear().col(2);
  if (p.mode == Mode::Direction) {
    const Eigen::Vector3d c = z.cross(p.direction);
    const double s = c.norm();
    out.direction = std::atan2(s, z.dot(p.direction));
    Eigen::Vector3d axis;
    if (s > 1e-300) {
      axis = c / s;
    } else {  // parallel or anti-parallel: any axis perpendicular to z
      axis = z.unitOrthogonal();
    }
    // Only the angle beyond the target's angular tolerance counts (a dead band).
    const double excess = p.target.angular_tolerance > 0.0
                              ? std::max(0.0, out.direction - p.target.angular_tolerance)
                              : out.direction;
    out.e.tail<3>() = p.target.orientation_weight * excess * axis;
    out.rows = 6;
  } else if (p.mode == Mode::Pose) {
    const Eigen::Vector3d w = rotationLog(*p.target.rotation * tip.linear().transpose());
    out.orientation = w.norm();
    const Eigen::Vector3d zt = p.target.rotation->col(2);
    out.direction = std::atan2(z.cross(zt).norm(), z.dot(zt));
    out.e.tail<3>() = p.target.orientation_weight * w;
    out.rows = 6;
  }
  return out;
}

bool withinTolerance(const Problem& p, const Errors& e) {
  if (e.position > p.options.position_tolerance) return false;
  if (p.mode == Mode::Direction)
    return e.direction <= p.target.angular_tolerance + p.options.orientation_tolerance;
  if (p.mode == Mode::Pose) return e.orientation <= p.options.orientation_tolerance;
  return true;
}

// Rows of d(current)/dq matching Errors::e.
bool residualJacobian(const Problem& p, const Configuration& q, KinematicsData& data,
                      const Eigen::Isometry3d& tip, Jacobian& out, EquilibriumJacobian& dpsi) {
  Jacobian j;
  if (p.options.jacobian == JacobianMethod::Analytic) {
    if (!tipJacobian(p.model, data, Frame::Base, j, dpsi)) return false;
  } else {
    try {
      j = tipJacobianFiniteDifference(p.model, q, data.psi, Frame::Base);
    } catch (const Error&) {
      return false;  // a perturbed equilibrium did not converge: treat like a singular point
    }
    if (!equilibriumJacobian(p.model, data, dpsi)) return false;
  }
  out = j;
  if (p.mode == Mode::Direction) {
    const Eigen::Vector3d z = tip.linear().col(2);
    const Eigen::Matrix3d proj = Eigen::Matrix3d::Identity() - z * z.transpose();
    out.bottomRows<3>() = p.target.orientation_weight * proj * j.bottomRows<3>();
    if (p.target.angular_tolerance > 0.0) {
      // The residual is (theta - tau) a for theta > tau (a the rotation axis), 0 inside the
      // band: its change along a is theta's, across a that of theta a scaled by
      // (theta - tau) / theta.
      const Eigen::Vector3d c = z.cross(p.direction);
      const double s = c.norm();
      const double theta = std::atan2(s, z.dot(p.direction));
      if (!(theta > p.target.angular_tolerance)) {
        out.bottomRows<3>().setZero();
      } else if (s > 1e-300) {
        const Eigen::Vector3d a = c / s;
        const Eigen::Matrix3d along = a * a.transpose();
        const double across = (theta - p.target.angular_tolerance) / theta;
        out.bottomRows<3>() =
            (along + across * (Eigen::Matrix3d::Identity() - along)) * out.bottomRows<3>();
      }
    }
  } else if (p.mode == Mode::Pose) {
    out.bottomRows<3>() = p.target.orientation_weight * j.bottomRows<3>();
  }
  return true;
}

// Box coordinates of the joint space: x_{2i+1} = alpha_i, x_0 = e_0 (the outer tube's distal
// end) and x_{2i} = e_i - e_{i-1} (how far tube i extends beyond tube i-1). In them the joint
// limits, telescoping order included, are exactly the box lo <= x <= hi, so a step can be
// projected by clamping and limits that bind are handled as an active set.
struct Box {
  JointVector lo, hi;
  JointMatrix dq_dx;  // q = dq_dx * x + offset (constant)
  JointVector offset;

  explicit Box(const RobotModel& model) {
    const int n = model.tubeCount();
    lo.resize(2 * n);
    hi.resize(2 * n);
    dq_dx.setZero(2 * n, 2 * n);
    offset.setZero(2 * n);
    for (int i = 0; i < n; ++i) {
      const Tube& t = model.tube(i);
      lo[2 * i] = 0.0;
      hi[2 * i] = i == 0 ? t.length : t.length - model.tube(i - 1).length;
      lo[2 * i + 1] = std::max(t.spec.rotation_min, -kMaxRotation);
      hi[2 * i + 1] = std::min(t.spec.rotation_max, kMaxRotation);
      for (int k = 0; k <= i; ++k) dq_dx(2 * i, 2 * k) = 1.0;  // p_i = sum_k x_2k - L_i
      offset[2 * i] = -t.length;
      dq_dx(2 * i + 1, 2 * i + 1) = 1.0;
    }
  }
  JointVector toBox(const Configuration& q) const {
    JointVector x = q.toVector();
    const Eigen::Index n = x.size() / 2;
    for (Eigen::Index i = n - 1; i >= 0; --i) {
      const double e = q.translation[i] - offset[2 * i];
      const double e_prev = i > 0 ? q.translation[i - 1] - offset[2 * i - 2] : 0.0;
      x[2 * i] = e - e_prev;
    }
    return x.cwiseMax(lo).cwiseMin(hi);
  }
  Configuration fromBox(const JointVector& x) const {
    return Configuration::fromVector(dq_dx * x + offset);
  }
};

std::string invalid(const std::string& what, IkResult& r) {
  r.status = IkStatus::InvalidInput;
  r.message = what;
  return what;
}

}  // namespace

namespace {

double secondsSince(Clock::time_point start) {
  return std::chrono::duration<double>(Clock::now() - start).count();
}

/// What the input checks establish: the target's mode, its unit direction, and the seed's psi.
struct CheckedInputs {
  Mode mode = Mode::Position;
  Eigen::Vector3d direction = Eigen::Vector3d::UnitZ();
  TubeVector start_psi;
};

/// Step 1, the input checks: false (with result set to InvalidInput) when the target, the
/// options, the seed or its psi is unusable; never throws.
bool checkInputs(const RobotModel& model, const IkTarget& target, const Configuration& seed,
                 const std::optional<TubeVector>& seed_psi, const IkOptions& options,
                 IkResult& result, CheckedInputs& in) {
  if (!target.position.allFinite()) {
    invalid("target position: expected finite coordinates, got a NaN or infinity", result);
    return false;
  }
  if (target.rotation) {
    const Eigen::Matrix3d& r = *target.rotation;
    if (!r.allFinite() || (r * r.transpose() - Eigen::Matrix3d::Identity()).norm() > 1e-6 ||
        r.determinant() < 0.0) {
      invalid("target rotation: expected an orthonormal right-handed matrix", result);
      return false;
    }
    in.mode = Mode::Pose;
  } else if (target.direction) {
    const double norm = target.direction->norm();
    if (!target.direction->allFinite() || !(norm > 1e-12)) {
      invalid("target direction: expected a finite non-zero vector", result);
      return false;
    }
    in.direction = *target.direction / norm;
    in.mode = Mode::Direction;
    if (!(target.angular_tolerance >= 0.0 && target.angular_tolerance < kPi)) {
      invalid("target angular_tolerance: expected an angle in [0, pi) rad, got " +
                  numberText(target.angular_tolerance),
              result);
      return false;
    }
  }
  if (!(target.orientation_weight > 0.0) || !std::isfinite(target.orientation_weight) ||
      !(options.position_tolerance > 0.0) || !(options.orientation_tolerance > 0.0) ||
      !(options.time_budget > 0.0) || options.max_iterations < 1 || options.max_restarts < 0 ||
      !(options.max_translation_step > 0.0) || !(options.max_rotation_step > 0.0) ||
      !(options.max_psi_jump > 0.0)) {
    invalid("ik options: expected positive tolerances, weights, steps and time budget", result);
    return false;
  }
  if (!(options.min_margin >= 0.0 && options.min_margin <= 1.0)) {
    std::ostringstream m;
    m << "ik options: min_margin: expected a stability margin in [0, 1] (the margin never "
         "exceeds 1), got "
      << options.min_margin;
    invalid(m.str(), result);
    return false;
  }
  if (options.table_candidates < 0) {
    invalid("ik options: table_candidates: expected at least 0, got " +
                std::to_string(options.table_candidates),
            result);
    return false;
  }
  try {
    model.requireConfiguration(seed, "seed");
  } catch (const Error& e) {
    invalid(e.what(), result);
    return false;
  }
  const LimitCheck seed_check = model.checkLimits(seed);
  if (!seed_check.ok) {
    invalid("seed: " + seed_check.message, result);
    return false;
  }
  if (seed_psi) {
    if (seed_psi->size() != model.tubeCount() || !seed_psi->allFinite()) {
      invalid("seed psi: expected one finite angle per tube", result);
      return false;
    }
    in.start_psi = *seed_psi;
  } else {
    const PathResult rest = turnFromRest(model, seed);
    if (rest.status != PathStatus::Completed) {
      invalid("seed: its state could not be followed from rest (" + rest.message + ")", result);
      return false;
    }
    in.start_psi = rest.final_psi;
  }
  return true;
}

/// The order of the start points: the table's configurations whose tips lie nearest the
/// target (indices into the table, nearest tip first), and where the seed goes among them (the
/// seed first on ties). Random configurations come after them.
struct StartOrder {
  std::vector<std::size_t> nearest;
  std::size_t seed_rank = 0;  ///< position of the seed among the table starts
};

/// Step 2: the start order for a seed whose tip is at seed_tip.
StartOrder orderStarts(const IkStartTable* table, const IkTarget& target, const IkOptions& options,
                       const Eigen::Vector3d& seed_tip) {
  StartOrder order;
  if (table && !table->tips.empty() && options.table_candidates > 0) {
    std::vector<std::pair<double, std::size_t>> d(table->tips.size());
    for (std::size_t k = 0; k < d.size(); ++k)
      d[k] = {(table->tips[k] - target.position).squaredNorm(), k};
    const std::size_t count =
        std::min(d.size(), static_cast<std::size_t>(options.table_candidates));
    std::partial_sort(d.begin(), d.begin() + static_cast<std::ptrdiff_t>(count), d.end());
    const double seed_distance = (seed_tip - target.position).squaredNorm();
    for (std::size_t k = 0; k < count; ++k) {
      order.nearest.push_back(d[k].second);
      if (d[k].first < seed_distance) order.seed_rank = k + 1;
    }
  }
  return order;
}

/// Step 3: the start configuration of attempt `a` (0-based): the seed (with its psi as the warm
/// start of `current`), a table configuration or a random one (`current` reset, counted as a
/// restart in result).
Configuration startOf(const RobotModel& model, const IkStartTable* table, const StartOrder& order,
                      std::size_t a, const Configuration& seed, const TubeVector& start_psi,
                      std::mt19937_64& rng, KinematicsData& current, IkResult& result) {
  Configuration q = seed;
  if (a == order.seed_rank) {
    current.psi = start_psi;
    current.has_solution = true;
    return q;
  }
  ++result.restarts;
  const std::size_t table_index = a < order.seed_rank ? a : a - 1;
  if (table_index < order.nearest.size()) {
    q = table->configurations[order.nearest[table_index]];
  } else {
    q = randomConfiguration(model, rng, 3.14159265358979323846);
    q.rotation += seed.rotation;
    q = projectToLimits(model, q);
  }
  current.reset();
  return q;
}

/// Step 4a: the damped Gauss-Newton step in box coordinates, (A + mu diag(A)) step = g, with an
/// active set: a coordinate on a bound whose step would leave the box is held (three passes).
JointVector boxStep(const JointMatrix& a, const JointVector& g, double mu, const JointVector& x,
                    const Box& box, int n) {
  JointVector step;
  std::uint32_t held = 0;
  for (int pass = 0; pass < 3; ++pass) {
    JointMatrix damped = a;
    JointVector rhs = g;
    for (int k = 0; k < 2 * n; ++k) {
      damped(k, k) += mu * a(k, k) + 1e-18;
      if (held & (1u << k)) {
        damped.row(k).setZero();
        damped.col(k).setZero();
        damped(k, k) = 1.0;
        rhs[k] = 0.0;
      }
    }
    step = Eigen::LDLT<JointMatrix>(damped).solve(rhs);
    std::uint32_t more = held;
    for (int k = 0; k < 2 * n; ++k) {
      if ((x[k] <= box.lo[k] && step[k] < 0.0) || (x[k] >= box.hi[k] && step[k] > 0.0))
        more |= 1u << k;
    }
    if (more == held) break;
    held = more;
  }
  return step;
}

/// Step 4b: the factor (<= 1) that keeps a step within the caps on translation and rotation,
/// times the trust-region factor `radius`.
double stepScale(const JointVector& step, double radius, const IkOptions& options, int n) {
  double scale = 1.0;
  for (int i = 0; i < n; ++i) {
    scale = std::min(
        scale, radius * options.max_translation_step / std::max(std::abs(step[2 * i]), 1e-300));
    scale = std::min(
        scale, radius * options.max_rotation_step / std::max(std::abs(step[2 * i + 1]), 1e-300));
  }
  return scale;
}

/// The state of one descent: where it is and how far from the target.
struct Descent {
  Configuration q;
  FkResult fk;
  Errors err;
  bool converged = false;
};

/// Step 4: Levenberg-Marquardt iterations in box coordinates from d.q (state in `current`),
/// until converged, out of iterations or time, or out of descent. Each accepted step swaps
/// `trial` (where it was evaluated) into `current`.
void descend(const Problem& problem, const Box& box, Clock::time_point start,
             KinematicsData& current, KinematicsData& trial, Descent& d, IkResult& result) {
  const RobotModel& model = problem.model;
  const IkOptions& options = problem.options;
  const int n = model.tubeCount();
  Jacobian jac;
  EquilibriumJacobian dpsi_dq;
  JointVector x = box.toBox(d.q);
  double mu = 1e-3, nu = 2.0;
  double radius = 1.0;  // trust-region factor on the step caps: halved on every refusal
  d.converged = withinTolerance(problem, d.err);
  for (int it = 0; it < options.max_iterations && !d.converged; ++it) {
    if (secondsSince(start) > options.time_budget) break;
    ++result.iterations;
    if (!residualJacobian(problem, d.q, current, d.fk.tip, jac, dpsi_dq)) break;
    const ResidualJacobian jr = jac.topRows(d.err.rows) * box.dq_dx;
    const JointMatrix a = jr.transpose() * jr;
    const JointVector g = jr.transpose() * d.err.e.head(d.err.rows);
    const JointVector step = boxStep(a, g, mu, x, box, n);
    if (!step.allFinite()) break;
    const double scale = stepScale(step, radius, options, n);
    const JointVector x_new = (x + scale * step).cwiseMax(box.lo).cwiseMin(box.hi);
    const JointVector actual = x_new - x;
    const double predicted = actual.dot(g) - 0.5 * actual.dot(a * actual);
    const Configuration q_new = box.fromBox(x_new);
    // First-order prediction of the equilibrium: the warm start, and the reference that a
    // snap between iterates would leave far behind.
    const TubeVector psi_predicted = d.fk.psi + dpsi_dq * (q_new.toVector() - d.q.toVector());
    trial.psi = psi_predicted;
    trial.has_solution = true;
    const FkResult fk_new = forwardKinematics(model, trial, q_new);
    bool accepted = false;
    if (fk_new.status == FkStatus::Ok && fk_new.stability_margin > options.min_margin &&
        (fk_new.psi - psi_predicted).cwiseAbs().maxCoeff() <= options.max_psi_jump &&
        predicted > 0.0) {
      const Errors err_new = errorsAt(problem, fk_new.tip);
      const double rho = (d.err.cost() - err_new.cost()) / predicted;
      if (rho > 0.0) {
        accepted = true;
        std::swap(current, trial);
        d.q = q_new;
        x = x_new;
        d.fk = fk_new;
        d.err = err_new;
        mu *= std::max(1.0 / 3.0, 1.0 - std::pow(2.0 * rho - 1.0, 3));
        nu = 2.0;
        radius = std::min(1.0, 2.0 * radius);
        d.converged = withinTolerance(problem, d.err);
      }
    }
    if (!accepted) {
      mu *= nu;
      nu *= 2.0;
      radius *= 0.5;
      if (mu > 1e12 || radius < 1e-12) break;  // no descent left from here: restart
    }
  }
}

/// A candidate is reachable when the straight motion from the seed ends in its state.
bool onBranch(const RobotModel& model, const IkOptions& options, const Configuration& seed,
              const TubeVector& start_psi, const Configuration& q, const TubeVector& psi) {
  if (!options.verify_branch) return true;
  PathFollowOptions follow;
  follow.samples = 1;
  follow.stop_at_first_snap = true;
  follow.min_step = 1e-7;               // enough to tell a fold from a long step
  follow.max_corrector_distance = 0.3;  // a snap lands much further from the prediction
  follow.max_psi_change = 1.5;
  const PathResult path = followPath(model, seed, start_psi, q, follow);
  return path.status == PathStatus::Completed && path.snaps.empty() &&
         (path.final_psi - psi).cwiseAbs().maxCoeff() < 1e-6;
}

/// Step 5: the errors of the best state found and the message of an unconverged solve.
void summarize(const CheckedInputs& in, const Errors& best_errors, double elapsed,
               IkResult& result) {
  // A target beyond about 1e154 m overflows the plain norm: the scaled one gives its distance.
  result.position_error = std::isfinite(best_errors.position)
                              ? best_errors.position
                              : Eigen::Vector3d(best_errors.e.head<3>()).stableNorm();
  const Eigen::Vector3d z = result.tip.linear().col(2);
  if (in.mode == Mode::Direction) {
    result.direction_error = std::atan2(z.cross(in.direction).norm(), z.dot(in.direction));
  } else if (in.mode == Mode::Pose) {
    result.direction_error = best_errors.direction;
    result.orientation_error = best_errors.orientation;
  }
  if (result.status == IkStatus::NotConverged && result.message.empty()) {
    std::ostringstream s;
    s << "no configuration within tolerance found in " << result.restarts << " restarts and "
      << elapsed * 1e3 << " ms; returning the closest reachable tip found";
    result.message = s.str();
  }
}

/// The solve: input checks, the seed's state, the start order, then one descent per start until
/// one converges on the seed's branch; the closest reachable state otherwise.
IkResult solveImpl(const RobotModel& model, const IkStartTable* table, const IkTarget& target,
                   const Configuration& seed, const std::optional<TubeVector>& seed_psi,
                   const IkOptions& options) {
  const Clock::time_point start = Clock::now();
  IkResult result;
  result.q = seed;
  auto finish = [&](IkResult& r) -> IkResult {
    r.time = secondsSince(start);
    return r;
  };
  CheckedInputs in;
  if (!checkInputs(model, target, seed, seed_psi, options, result, in)) return finish(result);

  const Problem problem{model, target, options, in.mode, in.direction};
  KinematicsData current(model), trial(model);
  std::mt19937_64 rng(options.seed);

  // The seed is always reachable: it is the first "closest" candidate.
  current.psi = in.start_psi;
  current.has_solution = true;
  FkResult seed_fk = forwardKinematics(model, current, seed);
  if (seed_fk.status != FkStatus::Ok) {
    invalid("seed: no equilibrium at the seed (" + seed_fk.message + ")", result);
    return finish(result);
  }
  Errors best_errors = errorsAt(problem, seed_fk.tip);
  result.status = IkStatus::NotConverged;
  result.q = seed;
  result.psi = seed_fk.psi;
  result.tip = seed_fk.tip;
  auto record = [&](const Descent& d, IkStatus status) {
    best_errors = d.err;
    result.status = status;
    result.q = d.q;
    result.psi = d.fk.psi;
    result.tip = d.fk.tip;
  };

  const StartOrder order = orderStarts(table, target, options, seed_fk.tip.translation());
  const Box box(model);
  for (int attempt = 0; attempt <= options.max_restarts; ++attempt) {
    if (attempt > 0 && secondsSince(start) > options.time_budget) break;
    Descent d;
    d.q = startOf(model, table, order, static_cast<std::size_t>(attempt), seed, in.start_psi, rng,
                  current, result);
    d.fk = forwardKinematics(model, current, d.q, SolverOptions{});
    if (d.fk.status != FkStatus::Ok || d.fk.stability_margin <= options.min_margin) continue;
    d.err = errorsAt(problem, d.fk.tip);
    descend(problem, box, start, current, trial, d, result);
    if (d.converged && onBranch(model, options, seed, in.start_psi, d.q, d.fk.psi)) {
      record(d, IkStatus::Converged);
      break;
    }
    if (!d.converged && d.err.cost() < best_errors.cost() &&
        onBranch(model, options, seed, in.start_psi, d.q, d.fk.psi))
      record(d, IkStatus::NotConverged);
  }
  summarize(in, best_errors, secondsSince(start), result);
  return finish(result);
}

}  // namespace

double applyDirectionTolerance(IkOptions& options, double theta, const std::string& what) {
  if (!(theta > 0.0 && theta <= kPi))
    throw Error(what + ": expected a direction tolerance in (0, pi] rad, got " + numberText(theta));
  options.orientation_tolerance = std::min(theta, options.orientation_tolerance);
  return theta - options.orientation_tolerance;
}

IkResult solveIk(const RobotModel& model, const IkTarget& target, const Configuration& seed,
                 const std::optional<TubeVector>& seed_psi, const IkOptions& options) {
  return solveImpl(model, nullptr, target, seed, seed_psi, options);
}

IkSolver::IkSolver(const RobotModel& model, const IkOptions& options, int table_size,
                   double table_time)
    : model_(model), options_(options) {
  if (table_size < 0)
    throw Error("table_size: expected a non-negative count, got " + std::to_string(table_size));
  if (!(table_time > 0.0))
    throw Error("table_time: expected a positive number of seconds (or infinity), got " +
                std::to_string(table_time));
  const Clock::time_point start = Clock::now();
  std::mt19937_64 rng(options.seed ^ 0x9e3779b97f4a7c15ull);
  KinematicsData data(model);
  for (int k = 0; k < table_size; ++k) {
    if (k > 0 && secondsSince(start) > table_time) break;
    const Configuration q = randomConfiguration(model, rng);
    data.reset();
    const FkResult fk = forwardKinematics(model, data, q);
    if (fk.status != FkStatus::Ok || !fk.stable) continue;
    table_.tips.push_back(fk.tip.translation());
    table_.configurations.push_back(q);
  }
}

IkResult IkSolver::solve(const IkTarget& target, const Configuration& seed,
                         const std::optional<TubeVector>& seed_psi) const {
  return solveImpl(model_, &table_, target, seed, seed_psi, options_);
}

}  // namespace cannula::kinematics

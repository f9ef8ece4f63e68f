#include "cannula/kinematics/stability.hpp"

#include <cmath>
#include <sstream>

#include "cannula/error.hpp"
#include "cannula/kinematics/jacobian.hpp"
#include "numerics.hpp"

namespace cannula::kinematics {

namespace {

/// followPath checks a step backwards when its start has a margin below this (a fold is near;
/// the shallow snap of the stability suite is caught down to 0.05).
constexpr double kReverseCheckMargin = 0.25;
/// Two minima closer than this (rad) are the same point of a branch.
constexpr double kSameBranchTolerance = 1e-6;

void requireTwoTubeTransmission(const RobotModel& model, const char* what) {
  if (model.tubeCount() != 2 || model.torsion() != TorsionModel::Transmission) {
    std::ostringstream s;
    s << what << ": expected a 2-tube robot with torsion: transmission, got " << model.tubeCount()
      << " tubes with torsion: " << toString(model.torsion());
    throw Error(s.str());
  }
}

void requireWithinLimits(const RobotModel& model, const Configuration& q, const char* what) {
  model.requireConfiguration(q, what);
  const LimitCheck check = model.checkLimits(q);
  if (!check.ok) throw Error(std::string(what) + ": " + check.message);
}

Configuration lerp(const Configuration& a, const Configuration& b, double t) {
  Configuration q;
  q.translation = a.translation + t * (b.translation - a.translation);
  q.rotation = a.rotation + t * (b.rotation - a.rotation);
  return q;
}

double maxChange(const TubeVector& a, const TubeVector& b) {
  return a.size() ? (a - b).cwiseAbs().maxCoeff() : 0.0;
}

}  // namespace

const char* toString(PathStatus status) {
  switch (status) {
    case PathStatus::Completed:
      return "completed";
    case PathStatus::OutsideJointLimits:
      return "outside_joint_limits";
    case PathStatus::NotConverged:
      return "not_converged";
    case PathStatus::StoppedAtSnap:
      return "stopped_at_snap";
  }
  return "unknown";
}

std::optional<double> snapRelativeRotation(double lambda) {
  // lambda < 0 (opposite curvatures) is the |lambda| case shifted by half a turn: with
  // D_psi = phi + pi, D_alpha - pi = phi + |lambda| sin(phi).
  const double m = std::abs(lambda);
  if (!(m > 1.0)) return std::nullopt;
  const double fold = std::acos(-1.0 / m) + std::sqrt(m * m - 1.0);
  return lambda > 0.0 ? fold : fold - kPi;
}

TwoTubeBifurcation twoTubeBifurcation(const RobotModel& model, const Configuration& q) {
  requireTwoTubeTransmission(model, "bifurcation");
  requireWithinLimits(model, q, "bifurcation configuration");
  std::vector<Link> links;
  computeLinks(model, q.translation, links);
  TorsionProblem problem;
  buildTorsionProblem(model, links, q.rotation, problem);
  TwoTubeBifurcation b;
  b.interaction_weight = problem.W(0, 1);
  for (const Link& link : links)
    if (link.curvature[0] != 0.0 && link.curvature[1] != 0.0) b.curved_overlap += link.length;
  b.lambda = b.interaction_weight * (1.0 / problem.c[0] + 1.0 / problem.c[1]);
  if (b.curved_overlap > 0.0) {
    b.beta = -b.lambda / b.curved_overlap;
    b.cessation_overlap =
        b.beta != 0.0 ? 1.0 / std::abs(b.beta) : std::numeric_limits<double>::infinity();
  } else {
    b.beta = std::numeric_limits<double>::quiet_NaN();
    b.cessation_overlap = std::numeric_limits<double>::infinity();
  }
  b.snap_relative_rotation = snapRelativeRotation(b.lambda);
  if (b.snap_relative_rotation)
    b.snap_relative_angle =
        b.lambda > 0.0 ? std::acos(-1.0 / b.lambda) : -std::acos(-1.0 / b.lambda);
  return b;
}

void requireValid(const PathFollowOptions& options) {
  requireValid(options.solver);
  if (options.samples < 1)
    throw Error("samples: expected at least 1, got " + std::to_string(options.samples));
  detail::requirePositive(options.max_corrector_distance, "max_corrector_distance", "angle (rad)");
  detail::requirePositive(options.max_psi_change, "max_psi_change", "angle (rad)");
  if (!(options.min_step > 0.0 && options.min_step < 1.0)) {
    std::ostringstream m;
    m << "min_step: expected a step of the path parameter in (0, 1), got " << options.min_step;
    throw Error(m.str());
  }
}

PathResult followPath(const RobotModel& model, const Configuration& q0,
                      const std::optional<TubeVector>& psi0, const Configuration& q1,
                      const PathFollowOptions& options) {
  model.requireConfiguration(q0, "path start");
  model.requireConfiguration(q1, "path end");
  if (psi0 && (psi0->size() != model.tubeCount() || !psi0->allFinite()))
    throw Error("path start psi: expected " + std::to_string(model.tubeCount()) +
                " finite angles, got " + std::to_string(psi0->size()) + " (or a NaN)");
  requireValid(options);

  PathResult result;
  for (const auto& [q, name] : {std::pair{&q0, "start"}, std::pair{&q1, "end"}}) {
    const LimitCheck check = model.checkLimits(*q);
    if (!check.ok) {
      result.status = PathStatus::OutsideJointLimits;
      result.message = std::string("path ") + name + ": " + check.message;
      return result;
    }
  }
  KinematicsData data(model);
  SolverOptions start_options = options.solver;
  start_options.max_iterations = std::max(start_options.max_iterations, 1000);
  SolveResult start = solveAt(model, data, q0, psi0 ? *psi0 : q0.rotation, start_options);
  ++result.solves;
  if (start.status != SolveStatus::Converged) {
    result.status = PathStatus::NotConverged;
    result.message = "no equilibrium found at the path start";
    return result;
  }
  TubeVector psi = start.psi;
  auto record = [&](double t, const Configuration& q) {
    result.samples.push_back({t, q, psi, stabilityMargin(model, data, psi)});
  };
  record(0.0, q0);
  // Tangent of the branch, dpsi/dt = dpsi/dq (q1 - q0); false where the Hessian is not
  // positive definite. data must hold the problem at the point.
  const JointVector dq = q1.toVector() - q0.toVector();
  auto tangentAt = [&](const TubeVector& at, TubeVector& out) {
    data.psi = at;
    return equilibriumTangent(model, data, dq, out);
  };
  TubeVector tangent;
  if (!tangentAt(psi, tangent)) tangent = TubeVector::Zero(model.tubeCount());
  KinematicsData reverse(model);  // for the reverse check near folds
  double margin = stabilityMargin(model, data, psi);
  double margin_slope = 0.0;  // dmargin/dt over the last accepted step (0: unknown)
  // A trial step that needs many iterations is too long: halve it instead.
  SolverOptions trial_options = options.solver;
  trial_options.max_iterations = std::min(trial_options.max_iterations, 25);

  const double spacing = 1.0 / options.samples;
  double t = 0.0;
  double h = spacing;
  int next_sample = 1;
  while (next_sample <= options.samples) {
    const double t_sample = next_sample == options.samples ? 1.0 : next_sample * spacing;
    // Approaching a fold the margin falls like sqrt(t_fold - t), so t_fold - t is about
    // margin / (2 |dmargin/dt|): near a fold (margin below kReverseCheckMargin, falling) a step
    // covers at most half of that. The steps then close in on the fold geometrically and a
    // fold too shallow for the reverse check at the usual step (its bistable window narrower
    // than the step: only the old branch exists at the old t, only the new one at the new t)
    // is reached inside its window, where that check sees it.
    // (Not below 1e-4 of the sample spacing: a window narrower than that is a negligible snap,
    // and a margin at round-off, whose slope is noise, must not stall the path.)
    if (margin < kReverseCheckMargin && margin_slope < 0.0)
      h = std::min(h, std::max(0.25 * margin / -margin_slope, 1e-4 * spacing));
    const double t_next = std::min(t + h, t_sample);
    const double step = t_next - t;
    const Configuration q = lerp(q0, q1, t_next);
    // Predictor (tangent) and corrector (Newton from the prediction): a corrector that lands
    // far from the prediction has left the branch.
    const TubeVector predicted = psi + step * tangent;
    const SolveResult r = solveAt(model, data, q, predicted, trial_options);
    ++result.solves;
    TubeVector next_tangent;
    bool ok = r.status == SolveStatus::Converged &&
              maxChange(r.psi, predicted) <= options.max_corrector_distance &&
              maxChange(r.psi, psi) <= options.max_psi_change && tangentAt(r.psi, next_tangent);
    // A shallow fold (close to the cessation overlap) can be stepped over: the corrector lands
    // in the other minimum, close to the prediction. Near a fold (the step starts with a margin
    // below kReverseCheckMargin), descent from the new point back at the old t must return to the
    // old point; it lands elsewhere when the old branch ended in between.
    if (ok && margin < kReverseCheckMargin) {
      const SolveResult back = solveAt(model, reverse, lerp(q0, q1, t), r.psi, trial_options);
      ++result.solves;
      ok =
          back.status == SolveStatus::Converged && maxChange(back.psi, psi) <= kSameBranchTolerance;
    }
    if (ok) {
      const double next_margin = stabilityMargin(model, data, r.psi);
      margin_slope = (next_margin - margin) / step;
      margin = next_margin;
      t = t_next;
      psi = r.psi;
      tangent = next_tangent;
      if (t_next == t_sample) {
        record(t_sample, q);
        ++next_sample;
      }
      h = std::min(2.0 * h, spacing);
      continue;
    }
    if (step > options.min_step) {
      h = 0.5 * step;
      continue;
    }
    // The followed minimum ends between t and t_next: the robot snaps. It lands where descent
    // from the old state leads at t_next.
    SnapEvent snap;
    snap.t = t;
    snap.at = lerp(q0, q1, t);
    snap.psi_before = psi;
    if (options.stop_at_first_snap) {
      result.snaps.push_back(snap);
      result.status = PathStatus::StoppedAtSnap;
      result.final_psi = psi;
      return result;
    }
    SolverOptions land_options = options.solver;
    land_options.max_iterations = std::max(land_options.max_iterations, 10000);
    const SolveResult land = solveAt(model, data, q, psi, land_options);
    ++result.solves;
    if (land.status != SolveStatus::Converged) {
      result.status = PathStatus::NotConverged;
      std::ostringstream s;
      s << "the equilibrium could not be followed past t = " << t;
      result.message = s.str();
      result.final_psi = psi;
      return result;
    }
    snap.psi_after = land.psi;
    {
      KinematicsData before(model);
      solveAt(model, before, snap.at, psi, options.solver);
      snap.margin_before = stabilityMargin(model, before, psi);
    }
    result.snaps.push_back(snap);
    t = t_next;
    psi = land.psi;
    margin = stabilityMargin(model, data, psi);
    margin_slope = 0.0;
    if (!tangentAt(psi, tangent)) tangent = TubeVector::Zero(model.tubeCount());
    h = spacing;
    if (t_next == t_sample) {
      record(t_sample, q);
      ++next_sample;
    }
  }
  result.final_psi = psi;
  return result;
}

PathResult turnFromRest(const RobotModel& model, const Configuration& q,
                        const PathFollowOptions& options) {
  model.requireConfiguration(q, "configuration");
  Configuration rest = q;
  rest.rotation.setZero();
  return followPath(model, rest, TubeVector(TubeVector::Zero(model.tubeCount())), q, options);
}

FkResult forwardKinematicsFromRest(const RobotModel& model, KinematicsData& data,
                                   const Configuration& q, bool* snapped) {
  const PathResult path = turnFromRest(model, q);
  if (snapped != nullptr) *snapped = !path.snaps.empty();
  if (path.status != PathStatus::Completed) {
    FkResult fk;
    fk.status = FkStatus::NotConverged;
    fk.message = path.message;
    return fk;
  }
  data.psi = path.final_psi;
  data.has_solution = true;
  return forwardKinematics(model, data, q);
}

EnergyLandscape energyLandscape(const RobotModel& model, const Configuration& q, int grid,
                                double half_range) {
  requireTwoTubeTransmission(model, "landscape");
  requireWithinLimits(model, q, "landscape configuration");
  if (grid < 3)
    throw Error("grid: expected at least 3 points per axis, got " + std::to_string(grid));
  if (!(half_range > 0.0) || !(half_range <= kMaxLandscapeHalfRange))
    throw Error("half_range: expected a positive angle of at most " +
                cannula::numberText(kMaxLandscapeHalfRange) + " rad (10 turns), got " +
                cannula::numberText(half_range));
  std::vector<Link> links;
  computeLinks(model, q.translation, links);
  TorsionProblem problem;
  buildTorsionProblem(model, links, q.rotation, problem);

  EnergyLandscape out;
  const auto g = static_cast<std::size_t>(grid);
  for (std::size_t a = 0; a < g; ++a) {
    const double f = -1.0 + 2.0 * static_cast<double>(a) / static_cast<double>(g - 1);
    out.psi1.push_back(q.rotation[0] + f * half_range);
    out.psi2.push_back(q.rotation[1] + f * half_range);
  }
  out.energy.resize(g * g);
  TubeVector psi(2);
  for (std::size_t a = 0; a < g; ++a)
    for (std::size_t b = 0; b < g; ++b) {
      psi << out.psi1[a], out.psi2[b];
      out.energy[a * g + b] = energy(problem, psi);
    }
  for (std::size_t a = 1; a + 1 < g; ++a)
    for (std::size_t b = 1; b + 1 < g; ++b) {
      const double e = out.energy[a * g + b];
      bool lowest = true;
      for (int da = -1; da <= 1 && lowest; ++da)
        for (int db = -1; db <= 1; ++db) {
          if (da == 0 && db == 0) continue;
          if (out.energy[(a + da) * g + (b + db)] <= e) {
            lowest = false;
            break;
          }
        }
      if (!lowest) continue;
      psi << out.psi1[a], out.psi2[b];
      SolverOptions refine;
      refine.max_step = 2.0 * half_range / static_cast<double>(g - 1);
      refine.max_iterations = 1000;
      const SolveResult r = solveEquilibrium(problem, psi, refine);
      if (r.status != SolveStatus::Converged) continue;
      if (std::abs(r.psi[0] - q.rotation[0]) > half_range ||
          std::abs(r.psi[1] - q.rotation[1]) > half_range)
        continue;
      bool duplicate = false;
      for (const LandscapeMinimum& m : out.minima)
        if ((m.psi - Eigen::Vector2d(r.psi[0], r.psi[1])).cwiseAbs().maxCoeff() < 1e-6)
          duplicate = true;
      if (duplicate) continue;
      out.minima.push_back({Eigen::Vector2d(r.psi[0], r.psi[1]), energy(problem, r.psi),
                            stabilityMargin(problem, r.psi)});
    }
  return out;
}

}  // namespace cannula::kinematics

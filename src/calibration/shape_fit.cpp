/// \file
/// Shape calibration (shape_fit.hpp).

#include "cannula/calibration/shape_fit.hpp"

#include <Eigen/Dense>
#include <Eigen/Geometry>
#include <algorithm>
#include <boost/math/distributions/students_t.hpp>
#include <cmath>
#include <limits>
#include <map>
#include <optional>
#include <string>

#include "cannula/calibration/parameters.hpp"
#include "cannula/error.hpp"
#include "cannula/kinematics.hpp"
#include "levenberg_marquardt.hpp"

namespace cannula::calibration {

namespace {

using kinematics::Configuration;
using kinematics::RobotModel;
using kinematics::RobotSpec;
using kinematics::TorsionModel;

constexpr double kWeightFloor = 1e-12;  // m

Eigen::Matrix3d rotationOf(const Eigen::Vector3d& r) {
  const double a = r.norm();
  if (a == 0.0) return Eigen::Matrix3d::Identity();
  return Eigen::AngleAxisd(a, r / a).toRotationMatrix();
}

/// The point of the last computed shape at arc length s (m), or false beyond the tip.
bool pointAt(const RobotModel& model, const kinematics::KinematicsData& data, double s,
             Eigen::Vector3d& out) {
  const std::vector<kinematics::Link>& pieces = kinematics::backbonePieces(model, data);
  const std::size_t m = pieces.size();
  for (std::size_t j = 0; j < m; ++j) {
    const kinematics::Link& link = pieces[j];
    if (s <= link.s_begin + link.length + 1e-12 || j + 1 == m) {
      if (s > link.s_begin + link.length + 1e-12) return false;
      const double ds = std::clamp(s - link.s_begin, 0.0, link.length);
      out = (data.link_frames[j] * kinematics::arcTransform(data.link_curvature[j], ds))
                .translation();
      return true;
    }
  }
  return false;
}

/// Base-frame points predicted for the measurements.
std::vector<Eigen::Vector3d> basePoints(const RobotModel& model,
                                        const std::vector<ShapeMeasurement>& data) {
  std::vector<Eigen::Vector3d> out(data.size());
  kinematics::KinematicsData kd(model);
  std::map<std::vector<double>, std::vector<std::size_t>> groups;  // one solve per configuration
  for (std::size_t k = 0; k < data.size(); ++k) {
    const std::string where = "measurement " + std::to_string(k);
    const Configuration& q = data[k].q;
    model.requireConfiguration(q, where.c_str());
    const kinematics::LimitCheck lc = model.checkLimits(q);
    if (!lc.ok) throw Error(where + ": expected joint values within the limits, got " + lc.message);
    const kinematics::JointVector v = q.toVector();
    groups[std::vector<double>(v.data(), v.data() + v.size())].push_back(k);
  }
  for (const auto& [key, members] : groups) {
    const std::size_t k0 = members.front();
    const Configuration& q = data[k0].q;
    const kinematics::PathResult path = kinematics::turnFromRest(model, q);
    if (path.status != kinematics::PathStatus::Completed) {
      throw Error("measurement " + std::to_string(k0) +
                  ": expected an equilibrium reached from rest, got " +
                  kinematics::toString(path.status) + " (" + path.message + ")");
    }
    kd.psi = path.final_psi;
    kd.has_solution = true;
    const kinematics::FkResult fk = kinematics::forwardKinematics(model, kd, q);
    if (fk.status != kinematics::FkStatus::Ok) {
      throw Error("measurement " + std::to_string(k0) + ": expected a converged equilibrium, got " +
                  kinematics::toString(fk.status) + " (" + fk.message + ")");
    }
    for (std::size_t k : members) {
      const ShapeMeasurement& m = data[k];
      double s = 0.0;
      switch (m.kind) {
        case PointKind::Tip:
          out[k] = fk.tip.translation();
          continue;
        case PointKind::OuterEnd:
          s = q.translation[0] + model.tube(0).length;
          break;
        case PointKind::Fiducial:
          s = m.arc_length;
          break;
      }
      if (!std::isfinite(s) || s < 0.0 || !pointAt(model, kd, s, out[k])) {
        throw Error("measurement " + std::to_string(k) +
                    ": arc length: expected a point on the backbone (0 to the tip), got " +
                    cannula::numberText(s) + " m");
      }
    }
  }
  return out;
}

/// The model parameters (physical values) from the fitted coordinates.
struct Params {
  TorsionModel model;
  double b1_sign = 1.0;
  double B = 1.0;
  std::vector<double> values(const Eigen::VectorXd& theta) const {
    if (model == TorsionModel::Rigid) return {std::exp(theta[0])};
    return {b1_sign * std::exp(theta[0]), std::exp(theta[1])};
  }
  int count() const { return model == TorsionModel::Rigid ? 1 : 2; }
  RobotModel robot(const RobotSpec& nominal, const Eigen::VectorXd& theta) const {
    const std::vector<double> v = values(theta);
    RobotSpec spec = nominal;
    spec.torsion = model;
    if (model == TorsionModel::Rigid) return RobotModel(specWithParameters(spec, 1.0, 1.0, v[0]));
    return RobotModel(specWithParameters(spec, v[0], v[1], B));
  }
};

void stats(const std::vector<double>& errors, const std::vector<ShapeMeasurement>& data,
           double& mean_tip, double& max_tip) {
  double sum = 0.0, mx = 0.0;
  int n = 0;
  bool any_tip = false;
  for (const ShapeMeasurement& m : data) any_tip = any_tip || m.kind == PointKind::Tip;
  for (std::size_t k = 0; k < data.size(); ++k) {
    if (any_tip && data[k].kind != PointKind::Tip) continue;
    sum += errors[k];
    mx = std::max(mx, errors[k]);
    ++n;
  }
  mean_tip = n > 0 ? sum / n : 0.0;
  max_tip = mx;
}

}  // namespace

const char* toString(PointKind kind) {
  switch (kind) {
    case PointKind::Tip:
      return "tip";
    case PointKind::OuterEnd:
      return "outer_end";
    case PointKind::Fiducial:
      return "fiducial";
  }
  return "unknown";
}

Eigen::Isometry3d BaseFrame::pose() const {
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  T.linear() = rotationOf(rotation);
  T.translation() = position;
  return T;
}

BaseFrame BaseFrame::fromPose(const Eigen::Isometry3d& pose) {
  BaseFrame f;
  f.position = pose.translation();
  const Eigen::AngleAxisd aa(pose.linear());
  f.rotation = aa.axis() * aa.angle();
  return f;
}

BaseFrame registerBaseFrame(const std::vector<Eigen::Vector3d>& base_points,
                            const std::vector<Eigen::Vector3d>& world_points) {
  if (base_points.size() != world_points.size()) {
    throw Error("registration points: expected as many world points as base points (" +
                std::to_string(base_points.size()) + "), got " +
                std::to_string(world_points.size()));
  }
  const std::size_t n = base_points.size();
  if (n < 3) {
    throw Error("registration points: expected at least 3 point pairs, got " + std::to_string(n));
  }
  Eigen::Matrix3Xd src(3, n), dst(3, n);
  for (std::size_t k = 0; k < n; ++k) {
    if (!base_points[k].allFinite() || !world_points[k].allFinite()) {
      throw Error("registration point " + std::to_string(k) + ": expected finite coordinates");
    }
    src.col(static_cast<Eigen::Index>(k)) = base_points[k];
    dst.col(static_cast<Eigen::Index>(k)) = world_points[k];
  }
  const Eigen::Matrix3Xd centred = src.colwise() - src.rowwise().mean();
  const Eigen::Vector3d sv = Eigen::JacobiSVD<Eigen::Matrix3Xd>(centred).singularValues();
  if (!(sv[1] > 1e-9 * sv[0]) || !(sv[0] > 0.0)) {
    throw Error("registration points: expected base points that are not collinear, got points " +
                cannula::numberText(1e3 * std::hypot(sv[1], sv[2]) / std::sqrt(double(n))) +
                " mm (rms) off their best line");
  }
  // Mirrored pairs (a flipped axis, swapped columns): the best orthogonal map is a reflection.
  // Umeyama's guard returns the best rotation, which fits them badly, and a fit from it goes
  // nowhere; for points spread in three dimensions that is a data error, not a start frame.
  // Points near a plane (smallest singular value of the cross-covariance below 1 % of the
  // largest) leave the reflection to noise and are registered as given.
  const Eigen::Matrix3d cross =
      (dst.colwise() - dst.rowwise().mean()) * centred.transpose() / static_cast<double>(n);
  const Eigen::JacobiSVD<Eigen::Matrix3d> cs(cross, Eigen::ComputeFullU | Eigen::ComputeFullV);
  if (cs.matrixU().determinant() * cs.matrixV().determinant() < 0.0 &&
      cs.singularValues()[2] > 1e-2 * cs.singularValues()[0]) {
    throw Error(
        "registration points: the world points are a mirror image of the base points (no "
        "rotation maps one set onto the other; a reflection does): check the signs of the axes "
        "and the order of the columns");
  }
  const Eigen::Matrix4d T = Eigen::umeyama(src, dst, false);
  Eigen::Isometry3d pose = Eigen::Isometry3d::Identity();
  pose.matrix() = T;
  return BaseFrame::fromPose(pose);
}

std::vector<Eigen::Vector3d> predictPoints(const RobotModel& model,
                                           const std::vector<ShapeMeasurement>& data,
                                           const BaseFrame& frame) {
  std::vector<Eigen::Vector3d> p = basePoints(model, data);
  const Eigen::Isometry3d T = frame.pose();
  for (Eigen::Vector3d& x : p) x = T * x;
  return p;
}

namespace {

/// fitShape's preconditions (shape_fit.hpp), the tube count and the data's size apart.
void requireShapeFitInputs(const std::vector<ShapeMeasurement>& data, const BaseFrame& start,
                           const ShapeFitOptions& options) {
  if (!(options.parameter_factor > 1.0) || !std::isfinite(options.parameter_factor)) {
    throw Error("parameter_factor: expected a finite number > 1, got " +
                cannula::numberText(options.parameter_factor));
  }
  if (!(options.rotation_radius > 0.0) || !std::isfinite(options.rotation_radius)) {
    throw Error("rotation_radius: expected a positive finite number, got " +
                cannula::numberText(options.rotation_radius));
  }
  if (options.max_iterations < 1) {
    throw Error("max_iterations: expected >= 1, got " + std::to_string(options.max_iterations));
  }
  if (!start.position.allFinite() || !start.rotation.allFinite()) {
    throw Error("start frame: expected finite numbers");
  }
  if (data.size() < 3) {
    throw Error("shape data: expected at least 3 measured points, got " +
                std::to_string(data.size()));
  }
  for (std::size_t k = 0; k < data.size(); ++k) {
    if (!data[k].measured.allFinite()) {
      throw Error("measurement " + std::to_string(k) + ": expected finite coordinates, got NaN");
    }
  }
}

double sumOf(const std::vector<double>& d) {
  double s = 0.0;
  for (double v : d) s += v;
  return s;
}

/// The fit's residual model. Coordinates x (nx = np + 6): the model parameters' logarithms (np),
/// the base frame's position (m, world frame) and rotation vector (rad). The cost is the sum of
/// the distances between the predicted world points and the measured ones.
struct ShapeProblem {
  const RobotSpec& nominal;
  const std::vector<ShapeMeasurement>& data;
  const BaseFrame& start;
  const ShapeFitOptions& options;
  Params par;
  int np = 0, nx = 0;
  std::size_t n = 0;

  /// Base-frame points predicted at coordinates v (throws where the model has no equilibrium).
  std::vector<Eigen::Vector3d> base(const Eigen::VectorXd& v) const {
    return basePoints(par.robot(nominal, v), data);
  }
  /// World points: the base-frame points through v's base frame.
  std::vector<Eigen::Vector3d> world(const std::vector<Eigen::Vector3d>& b,
                                     const Eigen::VectorXd& v) const {
    const Eigen::Matrix3d R = rotationOf(v.segment<3>(np + 3));
    std::vector<Eigen::Vector3d> w(b.size());
    for (std::size_t k = 0; k < b.size(); ++k) w[k] = R * b[k] + v.segment<3>(np);
    return w;
  }
  std::vector<double> distances(const std::vector<Eigen::Vector3d>& w) const {
    std::vector<double> d(n);
    for (std::size_t k = 0; k < n; ++k) d[k] = (w[k] - data[k].measured).norm();
    return d;
  }
  /// Brings v's model parameters back within options.parameter_factor of the nominal ones
  /// (coordinates x0) and its rotation within options.rotation_radius of the start's.
  void project(Eigen::VectorXd& v, const Eigen::VectorXd& x0) const {
    const double reach = std::log(options.parameter_factor);
    for (int j = 0; j < np; ++j) v[j] = std::clamp(v[j], x0[j] - reach, x0[j] + reach);
    const Eigen::Vector3d dr = v.segment<3>(np + 3) - start.rotation;
    const double len = dr.norm();
    if (len > options.rotation_radius)
      v.segment<3>(np + 3) = start.rotation + dr * (options.rotation_radius / len);
  }
  /// Jacobian of the 3n residual coordinates: model parameters by forward (or, `central`,
  /// central) differences through the model, the frame by central differences of the rigid map.
  Eigen::MatrixXd jacobian(const Eigen::VectorXd& v, const std::vector<Eigen::Vector3d>& b,
                           const std::vector<Eigen::Vector3d>& w0, bool central) const {
    Eigen::MatrixXd J(3 * n, nx);
    for (int j = 0; j < np; ++j) {
      const double h = central ? 1e-5 : 1e-6;
      Eigen::VectorXd vp = v;
      vp[j] += h;
      const std::vector<Eigen::Vector3d> wp = world(base(vp), vp);
      if (central) {
        Eigen::VectorXd vm = v;
        vm[j] -= h;
        const std::vector<Eigen::Vector3d> wm = world(base(vm), vm);
        for (std::size_t k = 0; k < n; ++k) J.block<3, 1>(3 * k, j) = (wp[k] - wm[k]) / (2 * h);
      } else {
        for (std::size_t k = 0; k < n; ++k) J.block<3, 1>(3 * k, j) = (wp[k] - w0[k]) / h;
      }
    }
    for (int j = np; j < nx; ++j) {
      const double h = j < np + 3 ? 1e-6 * std::max(1.0, std::abs(v[j])) : 1e-6;
      Eigen::VectorXd vp = v, vm = v;
      vp[j] += h;
      vm[j] -= h;
      const std::vector<Eigen::Vector3d> wp = world(b, vp), wm = world(b, vm);
      for (std::size_t k = 0; k < n; ++k) J.block<3, 1>(3 * k, j) = (wp[k] - wm[k]) / (2 * h);
    }
    return J;
  }
};

/// The fit's current point: coordinates, their base-frame points, distances and cost.
struct ShapeFitState {
  Eigen::VectorXd x;
  std::vector<Eigen::Vector3d> base;
  std::vector<double> d;
  double s = 0.0;
};

/// The start coordinates: the nominal parameters' logarithms and the start frame.
Eigen::VectorXd startCoordinates(const PhysicalParameters& phys, TorsionModel model,
                                 const BaseFrame& start, int np) {
  Eigen::VectorXd x(np + 6);
  if (model == TorsionModel::Rigid) {
    x[0] = std::log(phys.B.nominal);
  } else {
    x[0] = std::log(std::abs(phys.b1.nominal));
    x[1] = std::log(phys.b2.nominal);
  }
  x.segment<3>(np) = start.position;
  x.segment<3>(np + 3) = start.rotation;
  return x;
}

/// Minimises the sum of distances by Levenberg-Marquardt on the normal equations weighted by the
/// inverse distances (each point's weight 1 / max(d_k, kWeightFloor): iteratively reweighted
/// least squares), from `state` (updated). Converged also when the cost is at most
/// kWeightFloor per point, or when a step lowers it by at most options.tolerance relatively.
detail::LevenbergMarquardtResult minimiseDistances(const ShapeProblem& p, ShapeFitState& state) {
  const Eigen::VectorXd x0 = state.x;
  ShapeFitState trial_state;  // the last evaluated trial
  detail::LeastSquaresProblem problem;
  problem.linearize = [&](const Eigen::VectorXd& v, Eigen::MatrixXd& H, Eigen::VectorXd& g) {
    const std::vector<Eigen::Vector3d> w0 = p.world(state.base, v);
    const Eigen::MatrixXd J = p.jacobian(v, state.base, w0, false);
    g.setZero();
    H.setZero();
    for (std::size_t k = 0; k < p.n; ++k) {
      const double wk = 1.0 / std::max(state.d[k], kWeightFloor);
      const auto Jk = J.block(3 * static_cast<Eigen::Index>(k), 0, 3, p.nx);
      H += wk * Jk.transpose() * Jk;
      g += wk * Jk.transpose() * (w0[k] - p.data[k].measured);
    }
    return state.s <= kWeightFloor * static_cast<double>(p.n) ? detail::Linearization::Converged
                                                              : detail::Linearization::Proceed;
  };
  problem.evaluate = [&](const Eigen::VectorXd& v, const Eigen::VectorXd& step,
                         Eigen::VectorXd& trial) -> std::optional<double> {
    trial = v + step;
    p.project(trial, x0);
    try {
      trial_state.base = p.base(trial);
    } catch (const Error&) {
      return std::nullopt;  // e.g. the equilibrium from rest fails for that trial: a shorter step
    }
    trial_state.d = p.distances(p.world(trial_state.base, trial));
    return sumOf(trial_state.d);
  };
  problem.converged = [&](const Eigen::VectorXd&, const Eigen::VectorXd&, double cost,
                          double trial_cost) {
    return cost - trial_cost <= p.options.tolerance * cost;
  };
  problem.accept = [&] {
    state.base = std::move(trial_state.base);
    state.d = trial_state.d;
  };
  detail::LevenbergMarquardtOptions lm;
  lm.max_iterations = p.options.max_iterations;
  lm.mu_max = 1e16;
  return detail::levenbergMarquardt(problem, state.x, state.s, lm);
}

/// Reciprocal condition number of the normal matrix H scaled to a unit diagonal (0 when a
/// diagonal entry is not positive).
double scaledReciprocalCondition(const Eigen::MatrixXd& H) {
  const Eigen::VectorXd diag = H.diagonal();
  double rcond = 0.0;
  if ((diag.array() > 0.0).all()) {
    const Eigen::VectorXd sc = diag.cwiseSqrt().cwiseInverse();
    const Eigen::MatrixXd Hs = sc.asDiagonal() * H * sc.asDiagonal();
    const Eigen::VectorXd ev = Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd>(Hs).eigenvalues();
    rcond = ev.minCoeff() / ev.maxCoeff();
  }
  return rcond;
}

/// Uncertainty (shape_fit.hpp): the least-squares covariance s^2 (J^T J)^-1 at the optimum, the
/// standard errors and 95 % intervals of the coordinates, parameters and frame.
void estimateUncertainty(const ShapeProblem& p, const ShapeFitState& state, ShapeFitResult& r) {
  const std::size_t n = p.n;
  const int nx = p.nx, np = p.np;
  const Eigen::VectorXd& x = state.x;
  const std::vector<Eigen::Vector3d> w = p.world(state.base, x);
  Eigen::MatrixXd J;
  try {
    J = p.jacobian(x, state.base, w, true);
  } catch (const Error&) {
    try {
      J = p.jacobian(x, state.base, w, false);  // a central step failed to reach an equilibrium
    } catch (const Error&) {
      J = Eigen::MatrixXd::Constant(3 * static_cast<Eigen::Index>(n), nx,
                                    std::numeric_limits<double>::quiet_NaN());
    }
  }
  double ss = 0.0;
  for (std::size_t k = 0; k < n; ++k) ss += (w[k] - p.data[k].measured).squaredNorm();
  const int dof = static_cast<int>(3 * n) - nx;
  r.degrees_of_freedom = dof;
  const double nan = std::numeric_limits<double>::quiet_NaN();
  const double s2 = dof > 0 ? ss / dof : nan;
  r.residual_sd = std::sqrt(s2);
  r.t_quantile = dof > 0 ? boost::math::quantile(boost::math::complement(
                               boost::math::students_t(static_cast<double>(dof)), 0.025))
                         : nan;
  // (J^T J)^-1 through the column-scaled normal matrix; NaN where it is singular.
  const Eigen::MatrixXd N = J.transpose() * J;
  Eigen::MatrixXd inv = Eigen::MatrixXd::Constant(nx, nx, nan);
  const Eigen::VectorXd nd = N.diagonal();
  if ((nd.array() > 0.0).all() && nd.allFinite()) {
    const Eigen::VectorXd sc = nd.cwiseSqrt().cwiseInverse();
    const Eigen::MatrixXd Ns = sc.asDiagonal() * N * sc.asDiagonal();
    const Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> es(Ns);
    const Eigen::VectorXd ev = es.eigenvalues();
    if (ev.minCoeff() > 1e-14 * ev.maxCoeff()) {
      inv = sc.asDiagonal() * es.eigenvectors() * ev.cwiseInverse().asDiagonal() *
            es.eigenvectors().transpose() * sc.asDiagonal();
    }
  }
  r.covariance = s2 * inv;
  if (r.model == TorsionModel::Rigid) {
    r.coordinate_names = {"log_B"};
  } else {
    r.coordinate_names = {"log_b1", "log_b2"};
  }
  for (const char* c : {"x", "y", "z", "rx", "ry", "rz"}) r.coordinate_names.push_back(c);
  const double t = r.t_quantile;
  for (int j = 0; j < nx; ++j) {
    const double se = std::sqrt(std::max(r.covariance(j, j), 0.0));  // NaN stays NaN
    r.coordinate_values.push_back(x[j]);
    r.coordinate_standard_errors.push_back(se);
    r.coordinate_ci95.push_back({x[j] - t * se, x[j] + t * se});
  }
  const std::vector<double> v = r.fitted_parameters;
  for (int j = 0; j < np; ++j) {
    const double sign = v[j] < 0.0 ? -1.0 : 1.0;
    const double se = r.coordinate_standard_errors[j];
    r.standard_errors.push_back(std::abs(v[j]) * se);
    const double lo = sign * std::exp(x[j] - t * se), hi = sign * std::exp(x[j] + t * se);
    r.ci95.push_back({std::min(lo, hi), std::max(lo, hi)});
  }
  for (int i = 0; i < 3; ++i) {
    r.frame_standard_errors.position[i] = r.coordinate_standard_errors[np + i];
    r.frame_standard_errors.rotation[i] = r.coordinate_standard_errors[np + 3 + i];
    r.position_ci95[0][i] = r.coordinate_ci95[np + i][0];
    r.position_ci95[1][i] = r.coordinate_ci95[np + i][1];
    r.rotation_ci95[0][i] = r.coordinate_ci95[np + 3 + i][0];
    r.rotation_ci95[1][i] = r.coordinate_ci95[np + 3 + i][1];
  }
  r.intervals_valid =
      r.status == FitStatus::Ok && !r.rotation_at_bound && !r.parameters_at_bound && dof > 0 &&
      std::all_of(r.coordinate_standard_errors.begin(), r.coordinate_standard_errors.end(),
                  [](double e) { return std::isfinite(e); });
}

}  // namespace

ShapeFitResult fitShape(const RobotSpec& nominal, TorsionModel model,
                        const std::vector<ShapeMeasurement>& data, const BaseFrame& start,
                        const ShapeFitOptions& options) {
  requireShapeFitInputs(data, start, options);
  const PhysicalParameters phys = physicalParameters(nominal);
  if (nominal.tubes.size() != 2) {
    throw Error("robot: expected 2 tubes for the shape fit, got " +
                std::to_string(nominal.tubes.size()));
  }
  const Params par{model, phys.b1.nominal < 0.0 ? -1.0 : 1.0, phys.B.nominal};
  const ShapeProblem p{nominal, data,        start,           options,
                       par,     par.count(), par.count() + 6, data.size()};
  if (3 * p.n < static_cast<std::size_t>(p.nx)) {
    throw Error("shape data: expected at least " + std::to_string((p.nx + 2) / 3) +
                " measured points for " + std::to_string(p.nx) + " parameters, got " +
                std::to_string(p.n));
  }

  ShapeFitResult r;
  r.model = model;
  r.B = phys.B.nominal;
  r.start_frame = start;
  r.parameter_names = model == TorsionModel::Rigid ? std::vector<std::string>{"B"}
                                                   : std::vector<std::string>{"b1", "b2"};
  ShapeFitState state;
  state.x = startCoordinates(phys, model, start, p.np);
  r.start_parameters = par.values(state.x);
  state.base = p.base(state.x);
  state.d = p.distances(p.world(state.base, state.x));
  state.s = sumOf(state.d);
  r.sum_before = state.s;
  stats(state.d, data, r.mean_tip_error_before, r.max_tip_error_before);

  const Eigen::VectorXd x0 = state.x;
  const detail::LevenbergMarquardtResult solved = minimiseDistances(p, state);
  r.iterations = solved.iterations;

  const Eigen::VectorXd& x = state.x;
  const double reach = std::log(options.parameter_factor);
  for (int j = 0; j < p.np; ++j)
    r.parameters_at_bound |= std::abs(x[j] - x0[j]) >= reach * (1 - 1e-9);
  r.fitted_parameters = par.values(x);
  r.fitted_frame.position = x.segment<3>(p.np);
  r.fitted_frame.rotation = x.segment<3>(p.np + 3);
  r.rotation_at_bound =
      (r.fitted_frame.rotation - start.rotation).norm() >= options.rotation_radius * (1 - 1e-9);
  r.sum_after = state.s;
  r.errors_after = state.d;
  stats(state.d, data, r.mean_tip_error_after, r.max_tip_error_after);
  r.mean_error_after = state.s / static_cast<double>(p.n);
  r.max_error_after = *std::max_element(state.d.begin(), state.d.end());

  // Identifiability: the scaled normal matrix at the solution.
  const double rcond = scaledReciprocalCondition(solved.normal_matrix);
  if (!(rcond > 1e-12)) {
    r.status = FitStatus::IllConditioned;
    r.message = "the measurements do not determine every parameter (reciprocal condition number " +
                cannula::numberText(rcond) +
                " of the scaled normal matrix); measure more distinct configurations";
  } else if (r.parameters_at_bound) {
    r.status = FitStatus::NotConverged;
    r.message = "a model parameter stopped at its bound, a factor " +
                cannula::numberText(options.parameter_factor) +
                " from its nominal value: no optimum near the robot's parameters (check the "
                "registration or the start frame, and the measurements)";
  } else if (!solved.converged) {
    r.status = FitStatus::NotConverged;
    r.message = "no convergence in " + std::to_string(options.max_iterations) + " iterations";
  }
  estimateUncertainty(p, state, r);
  return r;
}

BaseFrame nominalStartFrame(const kinematics::RobotModel& model,
                            const std::vector<ShapeMeasurement>& data) {
  const std::vector<Eigen::Vector3d> predicted = predictPoints(model, data, BaseFrame{});
  std::vector<Eigen::Vector3d> measured;
  for (const ShapeMeasurement& m : data) measured.push_back(m.measured);
  return registerBaseFrame(predicted, measured);
}

void requireShapeCalibrationRobot(const kinematics::RobotModel& model) {
  if (model.tubeCount() != 2) {
    throw Error("expected a two-tube robot for the shape calibration, got " +
                std::to_string(model.tubeCount()) + " tubes");
  }
  if (model.torsion() == kinematics::TorsionModel::Cosserat) {
    throw Error(
        "torsion: cosserat: the shape calibration fits the transmission (torsion) and rigid "
        "(torsionless) models and compares them; give the robot file with "
        "`torsion: transmission` (the same tubes) to calibrate them");
  }
}

ShapeCalibration calibrateShape(const kinematics::RobotModel& model,
                                const std::vector<ShapeMeasurement>& data, const BaseFrame& start,
                                const std::string& start_frame_from,
                                const ShapeFitOptions& options) {
  requireShapeCalibrationRobot(model);
  RobotSpec spec;
  spec.name = model.name();
  spec.torsion = model.torsion();
  for (const kinematics::Tube& t : model.tubes()) spec.tubes.push_back(t.spec);
  ShapeCalibration c;
  c.start_frame_from = start_frame_from;
  c.start = start;
  c.torsion = fitShape(spec, kinematics::TorsionModel::Transmission, data, start, options);
  c.torsionless = fitShape(spec, kinematics::TorsionModel::Rigid, data, start, options);
  return c;
}

}  // namespace cannula::calibration

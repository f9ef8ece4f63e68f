#include "cannula/kinematics/jacobian.hpp"

#include <Eigen/Cholesky>
#include <algorithm>
#include <cmath>
#include <sstream>

#include "cannula/error.hpp"
#include "numerics.hpp"
#include "shape_detail.hpp"

namespace cannula::kinematics {

namespace {

using PsiJacobian = EquilibriumJacobian;
using ParamJacobian = Eigen::Matrix<double, 3, Eigen::Dynamic, 0, 3, 2 * kMaxTubes>;

using detail::hat;

/// m: the slack of backboneJacobian's range check at either end of the backbone (the 1e-12 m
/// of RobotModel::checkLimits).
constexpr double kArcLengthSlack = 1e-12;

// d(link length)/dp_i: the transition ending the link moves with its tube, the one beginning it
// too; the base (tube -1) does not move.
double lengthDerivative(const Link& link, int tube) {
  return (link.end_tube == tube ? 1.0 : 0.0) - (link.begin_tube == tube ? 1.0 : 0.0);
}

// Solves H X = -B for symmetric positive definite H (n x n, n <= kMaxTubes); false when H is
// not positive definite. Fixed-size paths for 2 and 3 tubes: Eigen's dynamic triangular
// solvers are made for large matrices.
template <int N>
bool solveFixed(const TubeMatrix& h, const PsiJacobian& b, PsiJacobian& x) {
  const Eigen::Matrix<double, N, N> hf = h;
  const Eigen::LLT<Eigen::Matrix<double, N, N>> llt(hf);
  if (llt.info() != Eigen::Success) return false;
  const Eigen::Matrix<double, N, Eigen::Dynamic, 0, N, 2 * kMaxTubes> bf = b;
  x = -llt.solve(bf);
  return true;
}

bool solvePositiveDefinite(const TubeMatrix& h, const PsiJacobian& b, PsiJacobian& x) {
  switch (h.rows()) {
    case 1:
      if (!(h(0, 0) > 0.0)) return false;
      x = -b / h(0, 0);
      return true;
    case 2:
      return solveFixed<2>(h, b, x);
    case 3:
      return solveFixed<3>(h, b, x);
    default: {
      const Eigen::LLT<TubeMatrix> llt(h);
      if (llt.info() != Eigen::Success) return false;
      x = -llt.solve(b);
      return true;
    }
  }
}

void requireShape(const RobotModel& model, const KinematicsData& data) {
  requireDataOf(model, data);
  if (!data.has_solution || data.link_frames.size() != backbonePieces(model, data).size() + 1)
    throw Error(
        "kinematics data: expected the state of a successful forwardKinematics call, got none");
}

// Adds link j's contribution to J for the point at `point` (base frame) attached to the frame
// at the link's end `end` (base frame). `length` is the (possibly partial) arc length used and
// `fixed_end` says whether the arc ends at a fixed arc length (backbone point) rather than at
// the link's end transition.
void addLink(const RobotModel& model, const KinematicsData& data, std::size_t j, double length,
             bool fixed_end, const Eigen::Vector3d& point, const Eigen::Vector3d& end,
             const PsiJacobian& dpsi, Jacobian& J) {
  const int n = model.tubeCount();
  const Link& link = data.links[j];
  const Eigen::Vector2d& u = data.link_curvature[j];
  const ArcDerivatives d = detail::arcTransformDerivativesUnchecked(u, length);
  ParamJacobian m = ParamJacobian::Zero(3, 2 * n);
  for (int i = 0; i < n; ++i) {
    double dl = fixed_end ? -(link.begin_tube == i ? 1.0 : 0.0) : lengthDerivative(link, i);
    m(0, 2 * i) = dl;
  }
  for (int i = 0; i < n; ++i) {
    const double kappa = link.curvature[static_cast<std::size_t>(i)];
    if (kappa == 0.0) continue;
    const double w = model.tube(i).bending_stiffness * kappa / link.stiffness_sum;
    const double psi = data.psi[i];
    // du/dpsi_i = w (-sin psi_i, cos psi_i)
    m.row(1) += (-w * std::sin(psi)) * dpsi.row(i);
    m.row(2) += (w * std::cos(psi)) * dpsi.row(i);
  }
  const Eigen::Matrix3d& rg = data.link_frames[j].linear();
  const Eigen::Matrix<double, 3, Eigen::Dynamic, 0, 3, 2 * kMaxTubes> omega = rg * d.omega * m;
  J.topRows<3>() += rg * d.dp * m - hat(point - end) * omega;
  J.bottomRows<3>() += omega;
}

void toTipFrame(const Eigen::Matrix3d& r, Jacobian& J) {
  J.topRows<3>() = r.transpose() * J.topRows<3>();
  J.bottomRows<3>() = r.transpose() * J.bottomRows<3>();
}

}  // namespace

namespace {

// B = d(grad U)/dq at fixed psi (n x 2n).
void gradientJointDerivative(const RobotModel& model, const KinematicsData& data, PsiJacobian& b) {
  const int n = model.tubeCount();
  const TorsionProblem& p = data.problem;
  const TubeVector& psi = data.psi;
  b.setZero(n, 2 * n);
  for (int i = 0; i < n; ++i) b(i, 2 * i + 1) = p.held(i) ? -1.0 : -p.c[i];
  for (const Link& link : data.links) {
    for (int tube : {link.begin_tube, link.end_tube}) {
      if (tube < 0) continue;
      const double dl = lengthDerivative(link, tube);
      if (dl == 0.0 || (tube == link.end_tube && tube == link.begin_tube)) continue;
      for (int k = 0; k < n; ++k) {
        const double kk = model.tube(k).bending_stiffness * link.curvature[k];
        if (kk == 0.0 || p.held(k)) continue;
        for (int m = 0; m < n; ++m) {
          if (m == k) continue;
          const double km = model.tube(m).bending_stiffness * link.curvature[m];
          if (km == 0.0) continue;
          b(k, 2 * tube) += dl / link.stiffness_sum * kk * km * std::sin(psi[k] - psi[m]);
        }
      }
    }
  }
}

/// The transmission model's problem in data must be the one of a solveAt on this model.
void requireProblem(const RobotModel& model, const KinematicsData& data) {
  if (data.problem.size() != model.tubeCount())
    throw Error(
        "kinematics data: expected the state of a solveAt or forwardKinematics call, got none");
}

}  // namespace

bool equilibriumJacobian(const RobotModel& model, KinematicsData& data, PsiJacobian& dpsi_dq) {
  requireDataOf(model, data);
  const int n = model.tubeCount();
  if (model.torsion() == TorsionModel::Cosserat)
    return cosseratEquilibriumJacobian(model, data, dpsi_dq);
  if (model.torsion() == TorsionModel::Rigid) {
    dpsi_dq.setZero(n, 2 * n);
    for (int i = 0; i < n; ++i) dpsi_dq(i, 2 * i + 1) = 1.0;
    return true;
  }
  requireProblem(model, data);
  PsiJacobian b;
  gradientJointDerivative(model, data, b);
  return solvePositiveDefinite(hessian(data.problem, data.psi), b, dpsi_dq);
}

bool equilibriumTangent(const RobotModel& model, KinematicsData& data, const JointVector& dq,
                        TubeVector& dpsi) {
  requireDataOf(model, data);
  const int n = model.tubeCount();
  if (dq.size() != 2 * n || !dq.allFinite())
    throw Error("dq: expected " + std::to_string(2 * n) +
                " finite joint rates (translation, rotation per tube), got " +
                std::to_string(dq.size()) + (dq.allFinite() ? "" : " with a NaN or infinity"));
  if (model.torsion() == TorsionModel::Cosserat) {
    PsiJacobian d;
    if (!cosseratEquilibriumJacobian(model, data, d)) return false;
    dpsi = d * dq;
    return true;
  }
  if (model.torsion() == TorsionModel::Rigid) {
    dpsi.resize(n);
    for (int i = 0; i < n; ++i) dpsi[i] = dq[2 * i + 1];
    return true;
  }
  requireProblem(model, data);
  PsiJacobian b;
  gradientJointDerivative(model, data, b);
  const PsiJacobian rhs = b * dq;  // one column
  PsiJacobian x;
  if (!solvePositiveDefinite(hessian(data.problem, data.psi), rhs, x)) return false;
  dpsi = x.col(0);
  return true;
}

bool tipJacobian(const RobotModel& model, KinematicsData& data, Frame frame, Jacobian& J) {
  PsiJacobian dpsi;
  return tipJacobian(model, data, frame, J, dpsi);
}

bool tipJacobian(const RobotModel& model, KinematicsData& data, Frame frame, Jacobian& J,
                 EquilibriumJacobian& dpsi) {
  requireShape(model, data);
  const int n = model.tubeCount();
  if (!equilibriumJacobian(model, data, dpsi)) return false;
  if (model.torsion() == TorsionModel::Cosserat) {
    Eigen::Isometry3d tool;
    if (!cosseratFrameJacobian(model, data, -1.0, J, &tool)) return false;
    if (frame == Frame::Tip) toTipFrame(tool.linear(), J);
    return true;
  }
  J.setZero(6, 2 * n);
  const Eigen::Isometry3d& tip_rm = data.link_frames.back();
  const Eigen::Vector3d point = tip_rm.translation();
  for (std::size_t j = 0; j < data.links.size(); ++j)
    addLink(model, data, j, data.links[j].length, false, point,
            data.link_frames[j + 1].translation(), dpsi, J);
  // The tool frame rolls with the innermost tube's angle about the tangent.
  J.bottomRows<3>() += tip_rm.linear().col(2) * dpsi.row(n - 1);
  if (frame == Frame::Tip) {
    const Eigen::Matrix3d r =
        tip_rm.linear() * Eigen::AngleAxisd(data.psi[n - 1], Eigen::Vector3d::UnitZ()).matrix();
    toTipFrame(r, J);
  }
  return true;
}

bool backboneJacobian(const RobotModel& model, KinematicsData& data, double s, Frame frame,
                      Jacobian& J) {
  requireShape(model, data);
  const std::vector<Link>& pieces = backbonePieces(model, data);
  const double tip_s = pieces.empty() ? 0.0 : pieces.back().s_begin + pieces.back().length;
  // The tip's arc length summed over the pieces may differ from the tubes' own in the last
  // bits: within kArcLengthSlack of the ends, s is the end.
  if (!(s >= -kArcLengthSlack && s <= tip_s + kArcLengthSlack)) {
    std::ostringstream m;
    m.precision(17);
    m << "s: expected an arc length in [0, " << tip_s << "] m, got " << s;
    throw Error(m.str());
  }
  s = std::clamp(s, 0.0, tip_s);
  const int n = model.tubeCount();
  if (model.torsion() == TorsionModel::Cosserat) {
    Eigen::Isometry3d at;
    if (!cosseratFrameJacobian(model, data, s, J, &at)) return false;
    if (frame == Frame::Tip) toTipFrame(at.linear(), J);
    return true;
  }
  PsiJacobian dpsi;
  if (!equilibriumJacobian(model, data, dpsi)) return false;
  J.setZero(6, 2 * n);
  std::size_t last = 0;
  while (last < data.links.size() && data.links[last].s_begin + data.links[last].length < s) ++last;
  if (data.links.empty()) return true;  // fully retracted: the only point is the fixed base
  if (last == data.links.size()) last = data.links.size() - 1;
  const double partial = s - data.links[last].s_begin;
  const Eigen::Isometry3d frame_s =
      data.link_frames[last] * detail::arcTransformUnchecked(data.link_curvature[last], partial);
  const Eigen::Vector3d point = frame_s.translation();
  for (std::size_t j = 0; j < last; ++j)
    addLink(model, data, j, data.links[j].length, false, point,
            data.link_frames[j + 1].translation(), dpsi, J);
  addLink(model, data, last, partial, true, point, point, dpsi, J);
  if (frame == Frame::Tip) toTipFrame(frame_s.linear(), J);
  return true;
}

namespace {

Eigen::Isometry3d poseAt(const RobotModel& model, const Configuration& q, const TubeVector& psi,
                         const SolverOptions& solver, KinematicsData& data) {
  const SolveResult r = solveAt(model, data, q, psi, solver);
  if (r.status != SolveStatus::Converged)
    throw Error("finite differences: the equilibrium did not converge at a perturbed point");
  return computeShape(model, data, r.psi);
}

}  // namespace

Jacobian tipJacobianFiniteDifference(const RobotModel& model, const Configuration& q,
                                     const TubeVector& psi, Frame frame,
                                     const FiniteDifferenceOptions& options) {
  model.requireConfiguration(q, "finite-difference configuration");
  for (const auto& [h, field] : {std::pair{options.translation_step, "translation_step"},
                                 std::pair{options.rotation_step, "rotation_step"}})
    if (!(h > 0.0) || !std::isfinite(h)) {
      std::ostringstream m;
      m << "finite-difference " << field << ": expected a positive finite step, got " << h;
      throw Error(m.str());
    }
  if (psi.size() != model.tubeCount() || !psi.allFinite())
    throw Error("finite-difference psi: expected one finite angle per tube");
  const int n = model.tubeCount();
  KinematicsData data(model);
  const Eigen::Isometry3d center = poseAt(model, q, psi, options.solver, data);
  Jacobian J(6, 2 * n);
  for (int k = 0; k < 2 * n; ++k) {
    const double h = k % 2 == 0 ? options.translation_step : options.rotation_step;
    Configuration plus = q, minus = q;
    if (k % 2 == 0) {
      plus.translation[k / 2] += h;
      minus.translation[k / 2] -= h;
    } else {
      plus.rotation[k / 2] += h;
      minus.rotation[k / 2] -= h;
    }
    const Eigen::Isometry3d tp = poseAt(model, plus, psi, options.solver, data);
    const Eigen::Isometry3d tm = poseAt(model, minus, psi, options.solver, data);
    J.block<3, 1>(0, k) = (tp.translation() - tm.translation()) / (2 * h);
    const Eigen::AngleAxisd rot(tp.linear() * tm.linear().transpose());
    J.block<3, 1>(3, k) = rot.axis() * rot.angle() / (2 * h);
  }
  if (frame == Frame::Tip) toTipFrame(center.linear(), J);
  return J;
}

}  // namespace cannula::kinematics

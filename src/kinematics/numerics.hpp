#pragma once
/// \file
/// Small numerical helpers shared by the kinematics sources (not installed): the cross-product
/// matrix, the eigen-decomposition of a small symmetric matrix over tubes, and the mirrored-
/// eigenvalue Newton direction that the torsion solvers (equilibrium.cpp, the Cosserat shooting)
/// take where the energy's Hessian is not positive definite.

#include <Eigen/Core>
#include <Eigen/Eigenvalues>
#include <algorithm>
#include <cmath>
#include <sstream>
#include <string>

#include "cannula/error.hpp"
#include "cannula/kinematics/types.hpp"

namespace cannula::kinematics::detail {

/// Throws cannula::Error "<what>: expected a positive finite <kind>, got <value>" unless value is
/// positive and finite: the one check of the robot model's and the solvers' positive options.
inline void requirePositive(double value, const std::string& what, const char* kind = "number") {
  if (std::isfinite(value) && value > 0.0) return;
  std::ostringstream s;
  s << what << ": expected a positive finite " << kind << ", got " << value;
  throw Error(s.str());
}

/// The cross-product matrix: hat(v) w = v x w.
inline Eigen::Matrix3d hat(const Eigen::Vector3d& v) {
  Eigen::Matrix3d m;
  m << 0.0, -v.z(), v.y(), v.z(), 0.0, -v.x(), -v.y(), v.x(), 0.0;
  return m;
}

/// Eigenvalues (ascending) of a small symmetric matrix, and its eigenvectors (columns, in the
/// same order) when `vectors` is not null. 2 x 2 and 3 x 3 use Eigen's closed forms
/// (computeDirect: exact enough to shape a descent direction or to judge a sign, and much
/// cheaper than the QR iteration used above).
inline void symmetricEigen(const TubeMatrix& m, TubeVector& values, TubeMatrix* vectors) {
  const Eigen::Index n = m.rows();
  const int options = vectors != nullptr ? Eigen::ComputeEigenvectors : Eigen::EigenvaluesOnly;
  if (n == 3) {
    Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> eig;
    eig.computeDirect(Eigen::Matrix3d(m), options);
    values = eig.eigenvalues();
    if (vectors != nullptr) *vectors = eig.eigenvectors();
    return;
  }
  if (n == 2) {
    Eigen::SelfAdjointEigenSolver<Eigen::Matrix2d> eig;
    eig.computeDirect(Eigen::Matrix2d(m), options);
    values = eig.eigenvalues();
    if (vectors != nullptr) *vectors = eig.eigenvectors();
    return;
  }
  const Eigen::SelfAdjointEigenSolver<TubeMatrix> eig(m, options);
  values = eig.eigenvalues();
  if (vectors != nullptr) *vectors = eig.eigenvectors();
}

/// The smallest eigenvalue of a small symmetric matrix: closed forms up to 3 x 3.
inline double smallestSymmetricEigenvalue(const TubeMatrix& m) {
  const Eigen::Index n = m.rows();
  if (n == 1) return m(0, 0);
  if (n == 2) {
    const double mean = 0.5 * (m(0, 0) + m(1, 1));
    const double half = 0.5 * (m(0, 0) - m(1, 1));
    return mean - std::hypot(half, m(0, 1));
  }
  if (n == 3) {  // closed form (Eigen's computeDirect), much cheaper than the QR iteration
    Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> eig;
    eig.computeDirect(Eigen::Matrix3d(m), Eigen::EigenvaluesOnly);
    return eig.eigenvalues()[0];
  }
  Eigen::SelfAdjointEigenSolver<TubeMatrix> eig(m, Eigen::EigenvaluesOnly);
  return eig.eigenvalues()[0];
}

/// The mirrored-eigenvalue Newton direction for a symmetric Hessian H that is not positive
/// definite: with H = V diag(lambda) V^T (from symmetricEigen), returns
/// V diag(1 / max(|lambda_i|, floor)) V^T g, floor = 1e-10 max(1, max |lambda_i|). Its negative
/// is a descent direction of an energy with gradient g. The caller keeps `values` and `vectors`
/// (the softest mode is vectors.col(0)).
inline TubeVector mirroredNewtonDirection(const TubeVector& values, const TubeMatrix& vectors,
                                          const TubeVector& g) {
  const double floor = 1e-10 * std::max(1.0, values.cwiseAbs().maxCoeff());
  TubeVector coeff = vectors.transpose() * g;
  for (Eigen::Index i = 0; i < values.size(); ++i) coeff[i] /= std::max(std::abs(values[i]), floor);
  return vectors * coeff;
}

}  // namespace cannula::kinematics::detail

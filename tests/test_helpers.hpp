#pragma once
// Shared helpers for the kinematics tests: robots built in code (independent of the YAML
// loader), Eigen comparisons and finite differences.

#include <gtest/gtest.h>

#include <cmath>
#include <random>

#include "cannula/constants.hpp"
#include "cannula/kinematics.hpp"

namespace cannula::test {

using namespace cannula::kinematics;

using cannula::kPi;
constexpr double kDeg = kPi / 180.0;

inline TubeSpec makeTube(const char* name, double od_mm, double id_mm, double straight_mm,
                         double curved_mm, double curvature_per_mm, double E = 58e9,
                         double nu = 0.35) {
  TubeSpec t;
  t.name = name;
  t.outer_diameter = od_mm * 1e-3;
  t.inner_diameter = id_mm * 1e-3;
  t.youngs_modulus = E;
  t.shear_modulus = E / (2.0 * (1.0 + nu));
  t.sections = {{straight_mm * 1e-3, 0.0}, {curved_mm * 1e-3, curvature_per_mm * 1e3}};
  return t;
}

/// The seed's prototype (docs/model.md section 7), E = 58 GPa, nu = 0.35.
inline RobotSpec seedPrototypeSpec() {
  RobotSpec s;
  s.name = "seed-prototype";
  s.tubes = {makeTube("tube", 2.39, 2.01, 93.5, 92.3, 0.0099),
             makeTube("wire", 1.60, 0.0, 218.5, 85.0, 0.0138)};
  return s;
}

/// An illustrative three-tube robot (the same numbers as environments/robots/three_tube.yaml).
inline RobotSpec threeTubeSpec() {
  RobotSpec s;
  s.name = "three-tube";
  s.tubes = {makeTube("outer", 2.39, 2.01, 100.0, 60.0, 0.008),
             makeTube("middle", 1.80, 1.50, 170.0, 70.0, 0.012),
             makeTube("inner", 1.20, 0.90, 260.0, 50.0, 0.02)};
  return s;
}

/// The seed's poses given by the arc lengths of its three links (mm): tube curved alone, both
/// curved, wire alone. Valid for the seed prototype.
inline Configuration seedPose(double l1_mm, double l2_mm, double l3_mm) {
  // The tube's curved section ends at s = l1 + l2 and is exposed over [.., l1 + l2]; the wire's
  // curve starts at s = l1 and ends at l1 + l2 + l3.
  const double tube_end = (l1_mm + l2_mm) * 1e-3;
  const double wire_end = (l1_mm + l2_mm + l3_mm) * 1e-3;
  Configuration q;
  q.translation.resize(2);
  q.translation << tube_end - (93.5 + 92.3) * 1e-3, wire_end - (218.5 + 85.0) * 1e-3;
  q.rotation = TubeVector::Zero(2);
  return q;
}

inline Configuration fullOverlap() { return seedPose(10.0, 82.3, 2.7); }

/// q with the inner tube turned against the outer one by `relative_deg` (outer minus inner).
inline Configuration turned(Configuration q, double relative_deg) {
  q.rotation[1] = q.rotation[0] - relative_deg * kDeg;
  return q;
}
inline Configuration partialOverlap() { return seedPose(48.0, 44.3, 40.7); }

inline ::testing::AssertionResult near(const Eigen::MatrixXd& a, const Eigen::MatrixXd& b,
                                       double tol) {
  if (a.rows() != b.rows() || a.cols() != b.cols())
    return ::testing::AssertionFailure() << "size mismatch";
  const double err = (a - b).cwiseAbs().maxCoeff();
  if (err <= tol) return ::testing::AssertionSuccess();
  return ::testing::AssertionFailure() << "max abs difference " << err << " > " << tol << "\n"
                                       << a << "\nvs\n"
                                       << b;
}

}  // namespace cannula::test

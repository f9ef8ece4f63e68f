/// \file
/// Physical parameter estimates and their error propagation (parameters.hpp).

#include "cannula/calibration/parameters.hpp"

#include <array>
#include <cmath>
#include <string>

#include "cannula/constants.hpp"
#include "cannula/error.hpp"

namespace cannula::calibration {

namespace {

/// The seven measured quantities of one tube.
struct TubeQuantities {
  double od, id, E, elastic, L, kappa;  // elastic: nu or G
  bool poisson;
};

double secondMoment(double od, double id) {
  return kPi / 64.0 * (od * od * od * od - id * id * id * id);
}

/// (b1, b2, beta, B) from the quantities of the pair.
Eigen::Vector4d evaluate(const TubeQuantities& t1, const TubeQuantities& t2, double* c3_out,
                         double* c1_out, double* c2_out) {
  const double I1 = secondMoment(t1.od, t1.id), I2 = secondMoment(t2.od, t2.id);
  const double k1 = t1.E * I1, k2 = t2.E * I2;
  const double G1 = t1.poisson ? t1.E / (2.0 * (1.0 + t1.elastic)) : t1.elastic;
  const double G2 = t2.poisson ? t2.E / (2.0 * (1.0 + t2.elastic)) : t2.elastic;
  const double c1 = G1 * 2.0 * I1 / t1.L, c2 = G2 * 2.0 * I2 / t2.L;
  const double c3 = k1 * k2 * t1.kappa * t2.kappa / (k1 + k2);
  if (c3_out) *c3_out = c3;
  if (c1_out) *c1_out = c1;
  if (c2_out) *c2_out = c2;
  const double b1 = c3 / c1, b2 = c1 / c2;
  return {b1, b2, -b1 * (1.0 + b2), k1 / k2};
}

void requireSd(double v, const std::string& what) {
  if (!std::isfinite(v) || v < 0.0) {
    throw Error(what + ": expected a finite standard deviation >= 0, got " +
                cannula::numberText(v));
  }
}

}  // namespace

TubeShape tubeShape(const kinematics::RobotSpec& spec, int tube) {
  if (tube < 0 || tube >= static_cast<int>(spec.tubes.size())) {
    throw Error("tube index: expected 0.." + std::to_string(spec.tubes.size()) + " - 1, got " +
                std::to_string(tube));
  }
  const kinematics::TubeSpec& t = spec.tubes[static_cast<std::size_t>(tube)];
  TubeShape s;
  double straight = 0.0;
  bool curved = false;
  for (const kinematics::Section& sec : t.sections) {
    if (sec.curvature == 0.0) {
      if (!curved) straight += sec.length;
      continue;
    }
    if (curved && sec.curvature != s.curvature) {
      throw Error("tube '" + t.name +
                  "': expected curved sections of one curvature (the closed forms need one), got " +
                  cannula::numberText(s.curvature) + " and " + cannula::numberText(sec.curvature) +
                  " 1/m");
    }
    curved = true;
    s.curvature = sec.curvature;
  }
  if (!curved) {
    throw Error("tube '" + t.name + "': expected a curved section, got a straight tube");
  }
  s.transmission_length = t.transmission_length.value_or(straight);
  if (!(s.transmission_length > 0.0)) {
    throw Error("tube '" + t.name +
                "': expected a positive transmission length, got 0 (curved from its proximal end)");
  }
  return s;
}

PhysicalParameters physicalParameters(const kinematics::RobotSpec& spec,
                                      const std::vector<TubeUncertainty>& uncertainty, int outer,
                                      int inner) {
  // The spec's own checks (positive finite moduli and diameters, nesting, sections), as a robot
  // file gets them: a NaN modulus or a negative diameter is refused, not turned into parameters.
  (void)kinematics::RobotModel(spec);
  const int n = static_cast<int>(spec.tubes.size());
  if (outer < 0 || inner >= n || outer >= inner) {
    throw Error("tube pair: expected indices 0 <= outer < inner < " + std::to_string(n) +
                ", got (" + std::to_string(outer) + ", " + std::to_string(inner) + ")");
  }
  if (!uncertainty.empty() && static_cast<int>(uncertainty.size()) != n) {
    throw Error("uncertainty: expected one entry per tube (" + std::to_string(n) + "), got " +
                std::to_string(uncertainty.size()));
  }
  const std::array<int, 2> pair{outer, inner};
  std::array<TubeQuantities, 2> q{};
  PhysicalParameters r;
  r.outer = outer;
  r.inner = inner;
  r.x.resize(12);
  r.x_sd.resize(12);
  for (int a = 0; a < 2; ++a) {
    const int i = pair[static_cast<std::size_t>(a)];
    const kinematics::TubeSpec& t = spec.tubes[static_cast<std::size_t>(i)];
    const TubeShape shape = tubeShape(spec, i);
    const TubeUncertainty u =
        uncertainty.empty() ? TubeUncertainty{} : uncertainty[static_cast<std::size_t>(i)];
    TubeQuantities& tq = q[static_cast<std::size_t>(a)];
    tq.od = t.outer_diameter;
    tq.id = t.inner_diameter;
    tq.E = t.youngs_modulus;
    tq.poisson = u.poisson;
    tq.elastic = u.poisson ? t.youngs_modulus / (2.0 * t.shear_modulus) - 1.0 : t.shear_modulus;
    tq.L = shape.transmission_length;
    tq.kappa = shape.curvature;
    const std::string p = "tubes[" + std::to_string(i) + "].";
    const std::array<std::string, 6> names{
        "outer_diameter",      "inner_diameter",
        "youngs_modulus",      u.poisson ? "poisson_ratio" : "shear_modulus",
        "transmission_length", "curvature"};
    const std::array<double, 6> values{tq.od, tq.id, tq.E, tq.elastic, tq.L, tq.kappa};
    const std::array<double, 6> sds{
        u.outer_diameter,      u.inner_diameter,
        u.youngs_modulus,      u.poisson ? u.poisson_ratio : u.shear_modulus,
        u.transmission_length, u.curvature};
    for (int k = 0; k < 6; ++k) {
      const std::size_t ks = static_cast<std::size_t>(k);
      requireSd(sds[ks], "uncertainty of " + p + names[ks]);
      r.quantities.push_back(p + names[ks]);
      r.x[6 * a + k] = values[ks];
      r.x_sd[6 * a + k] = sds[ks];
    }
  }
  const Eigen::VectorXd x = r.x, sd = r.x_sd;

  const auto at = [&](const Eigen::VectorXd& v) {
    std::array<TubeQuantities, 2> t = q;
    for (int a = 0; a < 2; ++a) {
      TubeQuantities& tq = t[static_cast<std::size_t>(a)];
      tq.od = v[6 * a + 0];
      tq.id = v[6 * a + 1];
      tq.E = v[6 * a + 2];
      tq.elastic = v[6 * a + 3];
      tq.L = v[6 * a + 4];
      tq.kappa = v[6 * a + 5];
    }
    return t;
  };
  const Eigen::Vector4d b = evaluate(q[0], q[1], &r.c3, &r.c1, &r.c2);
  r.jacobian.resize(4, 12);
  for (int k = 0; k < 12; ++k) {
    // Relative step; for a zero quantity (a solid wire's ID) a step relative to the tube's OD.
    const double h = x[k] != 0.0 ? 1e-6 * std::abs(x[k]) : 1e-6 * x[6 * (k / 6)];
    Eigen::VectorXd xp = x, xm = x;
    xp[k] += h;
    xm[k] -= h;
    const auto tp = at(xp), tm = at(xm);
    r.jacobian.col(k) = (evaluate(tp[0], tp[1], nullptr, nullptr, nullptr) -
                         evaluate(tm[0], tm[1], nullptr, nullptr, nullptr)) /
                        (2.0 * h);
  }
  r.covariance = r.jacobian * sd.cwiseAbs2().asDiagonal() * r.jacobian.transpose();
  r.b1 = {b[0], std::sqrt(r.covariance(0, 0))};
  r.b2 = {b[1], std::sqrt(r.covariance(1, 1))};
  r.beta = {b[2], std::sqrt(r.covariance(2, 2))};
  r.B = {b[3], std::sqrt(r.covariance(3, 3))};
  return r;
}

kinematics::RobotSpec specWithParameters(const kinematics::RobotSpec& spec, double b1, double b2,
                                         double B) {
  if (spec.tubes.size() != 2) {
    throw Error("robot: expected 2 tubes for the two-tube parameters, got " +
                std::to_string(spec.tubes.size()));
  }
  if (!std::isfinite(B) || !(B > 0.0)) {
    throw Error("B: expected a positive finite number, got " + cannula::numberText(B));
  }
  const TubeShape s1 = tubeShape(spec, 0), s2 = tubeShape(spec, 1);
  kinematics::RobotSpec out = spec;
  kinematics::TubeSpec& t1 = out.tubes[0];
  kinematics::TubeSpec& t2 = out.tubes[1];
  const double I1 = secondMoment(t1.outer_diameter, t1.inner_diameter);
  const double I2 = secondMoment(t2.outer_diameter, t2.inner_diameter);
  const double k2 = t2.youngs_modulus * I2, k1 = B * k2;
  t1.youngs_modulus = k1 / I1;
  if (spec.torsion == kinematics::TorsionModel::Rigid) return out;
  const double c3 = k1 * k2 * s1.curvature * s2.curvature / (k1 + k2);
  if (!std::isfinite(b1) || !(b1 * c3 > 0.0)) {
    throw Error("b1: expected a finite number with the sign of kappa_1 kappa_2 (" +
                std::to_string(c3 > 0 ? 1 : -1) + "), got " + cannula::numberText(b1));
  }
  if (!std::isfinite(b2) || !(b2 > 0.0)) {
    throw Error("b2: expected a positive finite number, got " + cannula::numberText(b2));
  }
  const double c1 = c3 / b1, c2 = c1 / b2;
  t1.shear_modulus = c1 * s1.transmission_length / (2.0 * I1);
  t2.shear_modulus = c2 * s2.transmission_length / (2.0 * I2);
  t1.transmission_length = s1.transmission_length;
  t2.transmission_length = s2.transmission_length;
  return out;
}

}  // namespace cannula::calibration

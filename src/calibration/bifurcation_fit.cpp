/// \file
/// Bifurcation calibration (bifurcation_fit.hpp).

#include "cannula/calibration/bifurcation_fit.hpp"

#include <algorithm>
#include <boost/math/distributions/students_t.hpp>
#include <cmath>
#include <limits>
#include <optional>
#include <sstream>
#include <string>

#include "cannula/constants.hpp"
#include "cannula/error.hpp"
#include "levenberg_marquardt.hpp"

namespace cannula::calibration {

namespace {

/// D_alpha*(lambda), pi for lambda <= 1.
double snapOfLambda(double lambda) {
  if (!(lambda > 1.0)) return kPi;
  return std::acos(-1.0 / lambda) + std::sqrt(lambda * lambda - 1.0);
}

/// dD_alpha*/dlambda = sqrt(lambda^2 - 1) / lambda, 0 for lambda <= 1.
double snapSlope(double lambda) {
  if (!(lambda > 1.0)) return 0.0;
  return std::sqrt(lambda * lambda - 1.0) / lambda;
}

std::string str(double v) {
  std::ostringstream s;
  s.precision(10);
  s << v;
  return s.str();
}

/// Below this (rad) residuals are rounding, not scatter: the others' scatter s_(k) below it
/// leaves a measurement untested, and residuals all below it are "no scatter"
/// (bifurcation_fit.hpp).
constexpr double kNoScatter = 1e-9;

/// 4 significant digits, for the figures of a warning.
std::string brief(double v) {
  std::ostringstream s;
  s.precision(4);
  s << v;
  return s.str();
}

std::string degreesText(double radians) { return brief(radians * 180.0 / kPi) + " deg"; }

/// The warnings of BifurcationFit (bifurcation_fit.hpp): studentized residuals and outliers,
/// implausible values, data without scatter. `ssr` and `jtj` at the fitted beta.
void diagnose(const std::vector<SnapMeasurement>& data, const BifurcationFitOptions& options,
              double ssr, double jtj, BifurcationFit& fit) {
  const std::size_t n = data.size();
  const double nan = std::numeric_limits<double>::quiet_NaN();
  fit.studentized_residuals.assign(n, nan);
  fit.outlier_threshold = nan;
  if (n >= 3) {
    const double dof = static_cast<double>(n - 2);
    const boost::math::students_t dist(dof);
    fit.outlier_threshold = boost::math::quantile(
        boost::math::complement(dist, options.outlier_alpha / (2.0 * static_cast<double>(n))));
    for (std::size_t k = 0; k < n; ++k) {
      const double r = fit.residuals[k];
      const double j = data[k].overlap * snapSlope(-fit.beta * data[k].overlap);
      const double h = jtj > 0.0 ? j * j / jtj : 0.0;
      const double rest = 1.0 - h;
      if (!(rest > 1e-12)) continue;  // the fit passes through this measurement alone
      // The others agreeing exactly (repeated rows) leave nothing to compare with: untested.
      const double scatter = std::sqrt(std::max(ssr - r * r / rest, 0.0) / dof);
      if (!(scatter > kNoScatter)) continue;
      fit.studentized_residuals[k] = r / (scatter * std::sqrt(rest));
    }
  }
  double lo = data[0].overlap, hi = data[0].overlap, largest = 0.0;
  for (std::size_t k = 0; k < n; ++k) {
    const int index = static_cast<int>(k);
    const SnapMeasurement& m = data[k];
    lo = std::min(lo, m.overlap);
    hi = std::max(hi, m.overlap);
    largest = std::max(largest, std::abs(fit.residuals[k]));
    const double t = fit.studentized_residuals[k];
    if (std::abs(t) > fit.outlier_threshold) {
      fit.outliers.push_back(index);
      fit.warnings.push_back({index, "an outlier: its residual " + degreesText(fit.residuals[k]) +
                                         " is " + brief(std::abs(t)) +
                                         " times the scatter of the others (studentized; "
                                         "beyond " +
                                         brief(fit.outlier_threshold) + ", a " +
                                         brief(options.outlier_alpha * 100.0) +
                                         " % test over the " + std::to_string(n) +
                                         " measurements): a typing or unit slip?"});
    }
    if (m.overlap < 1e-3 || m.overlap > 2.0) {
      fit.warnings.push_back(
          {index, "overlap " + brief(m.overlap * 1e3) + " mm is " +
                      (m.overlap < 1e-3 ? "below 1 mm" : "above 2 m") +
                      " (the curved overlaps of concentric tubes are millimetres to tens of "
                      "centimetres): a length in another unit?"});
    }
    for (std::size_t j = 0; j < k; ++j) {
      if (data[j].overlap != m.overlap || data[j].relative_rotation != m.relative_rotation)
        continue;
      fit.warnings.push_back({index,
                              "repeats an earlier measurement exactly (the same overlap and "
                              "angle): a copied row counts twice and narrows the interval"});
      break;
    }
    if (m.relative_rotation > 4.0 * kPi) {
      fit.warnings.push_back(
          {index, "relative rotation " + degreesText(m.relative_rotation) +
                      " is more than two turns (720 deg; the closed form needs lambda near 11 "
                      "for it): a typing slip, or an angle in another unit?"});
    }
  }
  if (largest <= kNoScatter) {
    fit.warnings.push_back(
        {-1, "the residuals are all below " + str(kNoScatter) +
                 " rad (repeated or exact values): beta_se and the interval show no measurement "
                 "scatter, only rounding"});
  }
  if (n >= 2 && hi == lo) {
    fit.warnings.push_back({-1, "every measurement has the same overlap, " + brief(lo * 1e3) +
                                    " mm: beta is fitted at one overlap, and the data do not "
                                    "test how the snap angle changes with it"});
  }
}

}  // namespace

const char* toString(FitStatus status) {
  switch (status) {
    case FitStatus::Ok:
      return "ok";
    case FitStatus::IllConditioned:
      return "ill_conditioned";
    case FitStatus::NotConverged:
      return "not_converged";
  }
  return "unknown";
}

double snapRotationModel(double beta, double overlap) { return snapOfLambda(-beta * overlap); }

double lambdaForSnapRotation(double relative_rotation) {
  if (!std::isfinite(relative_rotation) || !(relative_rotation > kPi)) {
    throw Error(
        "relative rotation: expected a finite angle above 180 degrees (no snap is "
        "possible at or below it), got " +
        str(relative_rotation * 180.0 / kPi) + " degrees");
  }
  // snapOfLambda is increasing, >= pi/2 + sqrt(lambda^2 - 1) >= pi/2 + lambda - 1.
  double lo = 1.0, hi = relative_rotation - kPi / 2.0 + 1.0;
  for (int i = 0; i < 200 && hi - lo > 0.0; ++i) {
    const double mid = 0.5 * (lo + hi);
    if (mid <= lo || mid >= hi) break;
    (snapOfLambda(mid) < relative_rotation ? lo : hi) = mid;
  }
  return 0.5 * (lo + hi);
}

BifurcationFit fitBifurcation(const std::vector<SnapMeasurement>& data,
                              const BifurcationFitOptions& options) {
  if (!(options.confidence > 0.0 && options.confidence < 1.0)) {
    throw Error("confidence: expected a number in (0, 1), got " + str(options.confidence));
  }
  if (!(options.outlier_alpha > 0.0 && options.outlier_alpha < 1.0)) {
    throw Error("outlier_alpha: expected a number in (0, 1), got " + str(options.outlier_alpha));
  }
  if (options.max_iterations < 1) {
    throw Error("max_iterations: expected >= 1, got " + std::to_string(options.max_iterations));
  }
  const std::size_t n = data.size();
  if (n < 2) {
    throw Error(
        "bifurcation data: expected at least 2 measurements (one parameter and one "
        "degree of freedom for its error), got " +
        std::to_string(n));
  }
  std::vector<double> beta_k(n);
  for (std::size_t k = 0; k < n; ++k) {
    const SnapMeasurement& m = data[k];
    const std::string where = "measurement " + std::to_string(k);
    if (!std::isfinite(m.overlap) || !(m.overlap > 0.0)) {
      throw Error(where + ": overlap: expected a positive finite length, got " + str(m.overlap) +
                  " m");
    }
    try {
      beta_k[k] = -lambdaForSnapRotation(m.relative_rotation) / m.overlap;
    } catch (const Error& e) {
      throw Error(where + ": " + e.what());
    }
  }

  const auto ssr = [&](double beta) {
    double s = 0.0;
    for (const SnapMeasurement& m : data) {
      const double r = m.relative_rotation - snapRotationModel(beta, m.overlap);
      s += r * r;
    }
    return s;
  };
  const auto normal = [&](double beta, double& jtr, double& jtj) {
    jtr = jtj = 0.0;
    for (const SnapMeasurement& m : data) {
      const double r = m.relative_rotation - snapRotationModel(beta, m.overlap);
      const double j = m.overlap * snapSlope(-beta * m.overlap);  // dr/dbeta
      jtr += j * r;
      jtj += j * j;
    }
  };

  std::vector<double> sorted = beta_k;
  std::nth_element(sorted.begin(), sorted.begin() + static_cast<long>(n / 2), sorted.end());
  Eigen::VectorXd x = Eigen::VectorXd::Constant(1, sorted[n / 2]);  // beta (1/m)
  double s = ssr(x[0]);
  detail::LeastSquaresProblem problem;
  problem.linearize = [&](const Eigen::VectorXd& v, Eigen::MatrixXd& H, Eigen::VectorXd& g) {
    normal(v[0], g[0], H(0, 0));
    if (!(H(0, 0) > 0.0)) {
      return detail::Linearization::Degenerate;  // no measurement where a snap is possible
    }
    return g[0] == 0.0 ? detail::Linearization::Converged : detail::Linearization::Proceed;
  };
  problem.evaluate = [&](const Eigen::VectorXd& v, const Eigen::VectorXd& step,
                         Eigen::VectorXd& trial) -> std::optional<double> {
    trial = v + step;
    if (!(trial[0] < 0.0)) return std::nullopt;  // beta < 0: the model's domain
    return ssr(trial[0]);
  };
  problem.converged = [&](const Eigen::VectorXd& v, const Eigen::VectorXd& step, double cost,
                          double trial_cost) {
    return std::abs(step[0]) <= options.tolerance * std::abs(v[0]) || trial_cost == cost;
  };
  detail::LevenbergMarquardtOptions lm;
  lm.max_iterations = options.max_iterations;
  lm.mu_max = 1e20;
  lm.accept_equal_cost = true;
  const detail::LevenbergMarquardtResult solved = detail::levenbergMarquardt(problem, x, s, lm);
  const double beta = x[0];
  const bool converged = solved.converged;
  BifurcationFit fit;
  fit.iterations = solved.iterations;

  fit.beta = beta;
  fit.cessation_overlap = 1.0 / std::abs(beta);
  fit.residuals.resize(n);
  int snapping = 0;
  for (std::size_t k = 0; k < n; ++k) {
    fit.residuals[k] = data[k].relative_rotation - snapRotationModel(beta, data[k].overlap);
    if (-beta * data[k].overlap > 1.0) {
      ++snapping;
    } else {
      fit.no_snap.push_back(static_cast<int>(k));
    }
  }
  fit.rms = std::sqrt(s / static_cast<double>(n));
  double jtr = 0.0, jtj = 0.0;
  normal(beta, jtr, jtj);
  const double dof = static_cast<double>(n - 1);
  fit.beta_se = std::sqrt(s / dof / jtj);
  const boost::math::students_t dist(dof);
  const double t =
      boost::math::quantile(boost::math::complement(dist, (1.0 - options.confidence) / 2.0));
  fit.ci_low = beta - t * fit.beta_se;
  fit.ci_high = beta + t * fit.beta_se;

  diagnose(data, options, s, jtj, fit);

  if (snapping < 2) {
    fit.status = FitStatus::IllConditioned;
    fit.message = "only " + std::to_string(snapping) + " of " + std::to_string(n) +
                  " measurements lie where a snap is possible for beta = " + str(beta) +
                  " 1/m (overlap above " + str(fit.cessation_overlap) +
                  " m); at least 2 are needed to determine beta and its error";
  } else if (!(jtj > 0.0) || !std::isfinite(fit.beta_se)) {
    // Enough snapping measurements, but the model's slope in beta vanishes or overflows there
    // (a rotation far beyond any snap): the data do not determine beta's error.
    fit.status = FitStatus::IllConditioned;
    fit.message = "the measurements do not determine beta's error at beta = " + str(beta) +
                  " 1/m (the snap angle's derivative in beta is " + str(std::sqrt(jtj)) +
                  " there; the residuals' rms is " + str(fit.rms) +
                  " rad): check the measurements for an angle far from any snap";
  } else if (!converged) {
    fit.status = FitStatus::NotConverged;
    fit.message = "no convergence in " + std::to_string(options.max_iterations) + " iterations";
  }
  return fit;
}

}  // namespace cannula::calibration

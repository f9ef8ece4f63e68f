#pragma once
/// \file
/// Bifurcation calibration (docs/model.md sections 5 and 6): fit beta to measured snaps.
///
/// A measurement is a curved overlap length l (m) and the relative input rotation
/// D_alpha = |alpha_1 - alpha_2| (rad) at which the robot, turned apart from D_alpha = 0, snapped.
/// The model is the two-tube closed form with lambda = -beta l (beta < 0 as in
/// kinematics::TwoTubeBifurcation):
///
///     D_alpha*(l; beta) = arccos(-1/lambda) + sqrt(lambda^2 - 1)   for lambda > 1,
///
/// extended by pi for lambda <= 1 (no snap there). The extension is continuous with a continuous
/// derivative (dD_alpha*/dlambda = sqrt(lambda^2 - 1) / lambda -> 0 at lambda = 1), so the least
/// squares problem stays smooth; a measurement that falls in the extension at the fitted beta is
/// one where no snap can occur: it is kept in the fit and listed in BifurcationFit::no_snap.
///
/// The fit is nonlinear least squares on the angle residuals (Levenberg-Marquardt in the one
/// parameter), started from the median of the per-measurement inversions. Standard error and
/// confidence interval as MATLAB's nlinfit + nlparci: s^2 = SSR / (n - 1),
/// se = s / sqrt(J^T J), CI = beta -+ t_{(1+c)/2, n-1} se (Student t).
///
/// What the status does not say comes back as warnings (BifurcationFit::warnings); they never
/// change the fit or its status:
/// - an outlier: a measurement whose externally studentized residual (linearised at the fitted
///   beta: t_k = r_k / (s_(k) sqrt(1 - h_k)), h_k = J_k^2 / J^T J the leverage, s_(k)^2 =
///   (SSR - r_k^2 / (1 - h_k)) / (n - 2) the scatter of the others; untested, NaN, when the
///   others agree to 1e-9 rad, as repeated rows do: there is no scatter to compare with) exceeds
///   the Bonferroni threshold t_{1 - alpha / (2n), n - 2} (alpha = outlier_alpha, 5 %: with
///   Gaussian noise a data set without outliers is flagged at most 5 % of the time). Needs
///   n >= 3. A typing slip (2370 for 237 degrees) is the usual cause;
/// - an implausible value, most often a unit slip: an overlap below 1 mm or above 2 m, a relative
///   rotation above 720 degrees (two turns; the closed form needs lambda near 11 for it);
/// - a measurement equal to an earlier one in both values (a copied row: it counts twice, and
///   the interval narrows as if it had been measured twice);
/// - data that cannot show scatter: residuals all below 1e-9 rad (repeated or exact values: the
///   interval then has no width from the data), or every measurement at the same overlap (beta
///   is fitted at one overlap, the overlap dependence of the model untested).

#include <string>
#include <vector>

namespace cannula::calibration {

/// One measured snap.
struct SnapMeasurement {
  double overlap = 0.0;            ///< l (m), > 0
  double relative_rotation = 0.0;  ///< D_alpha at the snap (rad), > pi
};

/// How a fit ended (bifurcation and shape fits).
enum class FitStatus {
  Ok,              ///< converged, the parameters are determined
  IllConditioned,  ///< the data do not determine the parameters (message says why)
  NotConverged,    ///< the iteration budget was spent
};

/// "ok", "ill_conditioned", "not_converged".
const char* toString(FitStatus status);

struct BifurcationFitOptions {
  double confidence = 0.95;  ///< of the interval, in (0, 1)
  int max_iterations = 200;
  /// Converged when the relative change of beta in a step is below this.
  double tolerance = 1e-13;
  /// The family-wise rate of the outlier test (file comment), in (0, 1).
  double outlier_alpha = 0.05;
};

/// A sentence about the data (file comment). `measurement` is the 0-based index of the
/// measurement it is about, -1 when it is about the data as a whole; the message does not name
/// the measurement (the caller does, by index or by file line).
struct FitWarning {
  int measurement = -1;
  std::string message;
};

struct BifurcationFit {
  FitStatus status = FitStatus::Ok;
  std::string message;             ///< empty when Ok
  double beta = 0.0;               ///< 1/m (negative)
  double beta_se = 0.0;            ///< 1/m, standard error
  double ci_low = 0.0;             ///< 1/m, the confidence interval
  double ci_high = 0.0;            ///< 1/m
  double cessation_overlap = 0.0;  ///< 1/|beta| (m): no snap below this overlap
  std::vector<double> residuals;   ///< rad, measured minus model, per measurement
  double rms = 0.0;                ///< rad
  /// Indices of measurements whose overlap is at or below the cessation overlap: no snap can
  /// occur there for the fitted beta (their model value is pi).
  std::vector<int> no_snap;
  int iterations = 0;
  /// Per measurement, the externally studentized residual t_k (file comment); NaN for all when
  /// n < 3, and for a measurement whose leverage is 1 or whose others agree exactly.
  std::vector<double> studentized_residuals;
  /// The |t_k| beyond which a measurement is an outlier (file comment); NaN when n < 3.
  double outlier_threshold = 0.0;
  /// Indices of the outliers, increasing (each also has a warning).
  std::vector<int> outliers;
  /// Outliers, implausible values, data without scatter: in measurement order, then the data as
  /// a whole.
  std::vector<FitWarning> warnings;
};

/// D_alpha*(l; beta) (rad) as in the file comment (pi where -beta l <= 1). Precondition: finite.
double snapRotationModel(double beta, double overlap);

/// The lambda > 1 with D_alpha*(lambda) = relative_rotation (rad, > pi): the inverse of the
/// closed form (monotonic), by bisection and Newton to full precision. Throws cannula::Error
/// unless relative_rotation is finite and > pi.
double lambdaForSnapRotation(double relative_rotation);

/// Fits beta. Throws cannula::Error (naming the measurement index) when there are fewer than 2
/// measurements, a value is NaN or infinite, an overlap is not positive, or a relative rotation is
/// not above pi (a snap is impossible at or below 180 degrees), or the options are invalid.
/// Returns IllConditioned when fewer than 2 measurements lie where a snap is possible at the
/// fitted beta (the curvature of the fit is then degenerate), NotConverged when the budget is
/// spent.
BifurcationFit fitBifurcation(const std::vector<SnapMeasurement>& data,
                              const BifurcationFitOptions& options = {});

}  // namespace cannula::calibration

#pragma once
/// \file
/// Shape calibration (docs/model.md section 6): fit the model parameters of a two-tube robot and
/// the six nuisance parameters of its base frame to measured 3-D points.
///
/// Frames: measured points are in the world (camera) frame. The base frame (robot_model.hpp) is
/// placed in it by BaseFrame: x_world = R(r) x_base + t, r a rotation vector (rad, axis times
/// angle) and t a position (m).
///
/// Model parameters: under the transmission model b1 (1/m) and b2 with B = k_1/k_2 held at the
/// robot file's value (B changes only the curvature of the overlap, not the torsion balance
/// b1, b2 sets); under the rigid (torsionless) model B alone. A parameter set is realised as a
/// robot by specWithParameters (parameters.hpp); the robot state at each measurement is the one
/// reached turning the tubes from rest (kinematics::turnFromRest).
///
/// Objective: the sum of Euclidean distances between predicted and measured points (the seed's),
/// minimised by iteratively reweighted Gauss-Newton (weights 1 / max(d_k, 1e-12 m), the majoriser
/// of the sum of distances), Levenberg-Marquardt damped, a step accepted only when the true sum
/// decreases. Model parameters are fitted as logarithms (they keep their sign). The rotation
/// vector is held within `rotation_radius` of its start by projecting each step onto that ball.
/// Jacobians by finite differences.
///
/// Uncertainty (as MATLAB's nlinfit + nlparci): at the optimum x^ (the fitted coordinates: log|b1|,
/// log b2, or log B, then the position t and the rotation vector r), with J = d(residual
/// coordinates)/dx (3 residual coordinates per measured point, central differences), p the
/// number of coordinates (8 or 7) and m the number of points,
///   s^2 = sum of squared residual coordinates / (3m - p),   Cov(x^) = s^2 (J^T J)^-1,
/// and the 95 % interval x^ +- t se, t the two-sided 97.5 % quantile of Student's t with 3m - p
/// degrees of freedom. Note that the objective is the sum of distances, while this covariance is
/// the least-squares (Gauss-Newton) approximation at the optimum: it is what a least-squares fit
/// would report there. For isotropic Gaussian noise the sum-of-distances estimator has
/// asymptotically 3 pi / 8 = 1.18 times the least-squares variance (se about 8 % larger), so the
/// nominal 95 % intervals cover about 93 % in that case; for heavier-tailed noise (outliers) the
/// sum of distances is the more robust choice. Model parameters are transformed to physical
/// values by the delta method, se(b) = |b| se(log|b|), and their interval is the exponential of
/// the interval of the logarithm (sign restored for b1): asymmetric, always of the fitted sign.
/// The intervals are valid only where the fit is an unconstrained stationary point: when the
/// rotation sits at its bound (rotation_at_bound), or a model parameter at its own
/// (parameters_at_bound), the linearisation ignores the active constraint, and `intervals_valid`
/// is false (the numbers are still filled in). They are also
/// flagged invalid when the status is not Ok, when 3m = p (no degrees of freedom), or when J^T J is
/// singular or the Jacobian cannot be evaluated (then the standard errors and intervals are NaN).

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <array>
#include <string>
#include <vector>

#include "cannula/calibration/bifurcation_fit.hpp"
#include "cannula/kinematics/robot_model.hpp"

namespace cannula::calibration {

/// Which point of the robot was measured.
enum class PointKind {
  Tip,       ///< the innermost tube's distal end
  OuterEnd,  ///< the outermost tube's distal end (arc length p_0 + length_0)
  Fiducial,  ///< a mark on the backbone at a given arc length (e.g. on the straight part)
};

/// "tip", "outer_end", "fiducial".
const char* toString(PointKind kind);

/// One measured point.
struct ShapeMeasurement {
  kinematics::Configuration q;  ///< the joint values it was measured at (m, rad)
  PointKind kind = PointKind::Tip;
  double arc_length = 0.0;  ///< m, base-frame arc length of a Fiducial (else unused)
  Eigen::Vector3d measured = Eigen::Vector3d::Zero();  ///< m, world frame
};

/// The base frame in the world frame.
struct BaseFrame {
  Eigen::Vector3d position = Eigen::Vector3d::Zero();  ///< t (m)
  Eigen::Vector3d rotation = Eigen::Vector3d::Zero();  ///< r (rad), rotation vector
  Eigen::Isometry3d pose() const;
  static BaseFrame fromPose(const Eigen::Isometry3d& pose);
};

/// A rigid registration (Eigen::umeyama, no scaling) of points known in the base frame to their
/// measured world positions: the start frame of the fit. Throws cannula::Error unless both lists
/// have the same size >= 3, all finite, and the base points are not collinear; also when the
/// world points are a mirror image of the base points (the best orthogonal map between points
/// spread in three dimensions is a reflection: the smallest singular value of their
/// cross-covariance at least 1 % of the largest), which no rigid motion explains.
BaseFrame registerBaseFrame(const std::vector<Eigen::Vector3d>& base_points,
                            const std::vector<Eigen::Vector3d>& world_points);

/// The points the model predicts for the measurements (world frame, m) with the robot state
/// reached from rest. Throws cannula::Error when a measurement's configuration has the wrong
/// size, a NaN, breaks the joint limits, or a fiducial's arc length is outside [0, tip], or the
/// equilibrium does not converge; messages name the measurement index.
std::vector<Eigen::Vector3d> predictPoints(const kinematics::RobotModel& model,
                                           const std::vector<ShapeMeasurement>& data,
                                           const BaseFrame& frame);

struct ShapeFitOptions {
  double rotation_radius = 0.349;  ///< rad, the bound on |r - r_start|
  /// The bound on each model parameter: within a factor parameter_factor of its nominal value
  /// (b in [b_nominal / f, b_nominal f], sign kept). A calibration corrects a robot's nominal
  /// parameters; a fit that would move one further (a wrong registration or start frame, a
  /// mirrored point set) stops at the bound and says so (parameters_at_bound), instead of
  /// following the torsion of a robot 1e15 times too compliant for ever. > 1.
  double parameter_factor = 100.0;
  int max_iterations = 200;
  /// Converged when a step decreases the sum of distances by less than this fraction.
  double tolerance = 1e-12;
};

struct ShapeFitResult {
  FitStatus status = FitStatus::Ok;
  std::string message;
  kinematics::TorsionModel model = kinematics::TorsionModel::Transmission;
  /// "b1", "b2" (transmission) or "B" (rigid), with start and fitted values.
  std::vector<std::string> parameter_names;
  std::vector<double> start_parameters, fitted_parameters;
  double B = 0.0;  ///< k_1/k_2 used (fixed under the transmission model)
  BaseFrame start_frame, fitted_frame;
  bool rotation_at_bound = false;
  /// A model parameter ends at its bound (ShapeFitOptions::parameter_factor): the status is then
  /// NotConverged (no interior optimum was found) and the intervals are not valid.
  bool parameters_at_bound = false;
  double sum_before = 0.0, sum_after = 0.0;  ///< sum of distances (m)
  /// Over the Tip measurements (over all points when there are none): m.
  double mean_tip_error_before = 0.0, max_tip_error_before = 0.0;
  double mean_tip_error_after = 0.0, max_tip_error_after = 0.0;
  double mean_error_after = 0.0, max_error_after = 0.0;  ///< over all points (m)
  std::vector<double> errors_after;                      ///< per measurement (m)
  int iterations = 0;

  // Uncertainty at the optimum (see the file comment: least-squares approximation).
  /// Aligned with parameter_names, in physical units (b1 1/m, b2 and B 1): the delta-method
  /// standard error |b| se(log|b|) and the 95 % interval exp(log|b| -+ t se(log|b|)) (sign of b).
  std::vector<double> standard_errors;
  std::vector<std::array<double, 2>> ci95;
  /// Every fitted coordinate: "log_b1", "log_b2" (or "log_B"), "x", "y", "z" (position, m),
  /// "rx", "ry", "rz" (rotation vector, rad); their values, standard errors, 95 % intervals
  /// (value -+ t se) and covariance (the fitted parameterisation, SI units).
  std::vector<std::string> coordinate_names;
  std::vector<double> coordinate_values, coordinate_standard_errors;
  std::vector<std::array<double, 2>> coordinate_ci95;
  Eigen::MatrixXd covariance;
  /// Standard errors of the fitted frame (position m, rotation vector rad), and its 95 %
  /// intervals per component (lower, upper).
  BaseFrame frame_standard_errors;
  std::array<Eigen::Vector3d, 2> position_ci95{Eigen::Vector3d::Zero(), Eigen::Vector3d::Zero()};
  std::array<Eigen::Vector3d, 2> rotation_ci95{Eigen::Vector3d::Zero(), Eigen::Vector3d::Zero()};
  int degrees_of_freedom = 0;  ///< 3m - p
  double residual_sd = 0.0;    ///< s (m), the root of the residual variance per coordinate
  double t_quantile = 0.0;     ///< Student's t, 97.5 %, degrees_of_freedom
  /// False when the intervals are not to be trusted: the rotation at its bound, a status other
  /// than Ok, no degrees of freedom, or a standard error that is not finite.
  bool intervals_valid = false;
};

/// Fits `model`'s parameters (start: the values of `nominal`) and the base frame (start: `start`)
/// to the measurements. nominal.torsion is ignored: `model` chooses. Throws cannula::Error for
/// invalid input (as predictPoints; a robot that is not two tubes with curved sections; fewer
/// than 3 measurements; invalid options). Returns IllConditioned when the data do not determine
/// every parameter (reciprocal condition number of the scaled normal matrix below 1e-12),
/// NotConverged when the budget is spent.
ShapeFitResult fitShape(const kinematics::RobotSpec& nominal, kinematics::TorsionModel model,
                        const std::vector<ShapeMeasurement>& data, const BaseFrame& start,
                        const ShapeFitOptions& options = {});

/// The shape calibration procedure of `cannula calibrate shape`: both models fitted from the
/// same start frame, to compare them.
struct ShapeCalibration {
  /// "registration" (given registration points) or "nominal_model_points" (the nominal model's
  /// predicted points registered to the measured ones).
  std::string start_frame_from;
  BaseFrame start;
  ShapeFitResult torsion;      ///< the transmission (torsion) model's fit; its status decides
  ShapeFitResult torsionless;  ///< the rigid (torsionless) model's fit
};

/// The start frame of the shape fit without registration points: the points the nominal model
/// predicts in the base frame (predictPoints with the identity frame) registered to the measured
/// ones (registerBaseFrame). Throws as those do.
BaseFrame nominalStartFrame(const kinematics::RobotModel& model,
                            const std::vector<ShapeMeasurement>& data);

/// Throws cannula::Error unless calibrateShape can calibrate `model`: a two-tube robot under the
/// transmission or rigid model (the procedure compares the transmission and torsionless models;
/// calibrating them to a Cosserat robot would report a model it does not use: give the same
/// tubes with `torsion: transmission`).
void requireShapeCalibrationRobot(const kinematics::RobotModel& model);

/// Fits the transmission and the rigid model of `model`'s tubes (nominal values: the model's)
/// to `data` from `start` (fitShape, twice). Throws cannula::Error as
/// requireShapeCalibrationRobot and fitShape do.
ShapeCalibration calibrateShape(const kinematics::RobotModel& model,
                                const std::vector<ShapeMeasurement>& data, const BaseFrame& start,
                                const std::string& start_frame_from,
                                const ShapeFitOptions& options = {});

}  // namespace cannula::calibration

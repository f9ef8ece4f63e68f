#pragma once
/// \file
/// The seed's physical parameter estimates for a pair of tubes (docs/model.md sections 3, 5, 6) and
/// their expected ranges by first-order error propagation.
///
/// For the pair (outer tube 1, inner tube 2) with bending stiffnesses k_i = E_i I_i, torsional
/// stiffnesses G_i J_i (J = 2 I), transmission lengths L_i, transmission stiffnesses
/// c_i = G_i J_i / L_i and the curvatures kappa_i of their curved sections:
///
///     c3   = k_1 k_2 kappa_1 kappa_2 / (k_1 + k_2)      (N m^2 / m^2 = N)
///     b1   = c3 / c1                                     (1/m)
///     b2   = c1 / c2                                     (dimensionless)
///     beta = -c3/c1 - c3/c2 = -b1 (1 + b2)              (1/m)
///     B    = k_1 / k_2                                   (the torsionless model's parameter)
///
/// With G = E / (2 (1 + nu)) these are docs/model.md's b1 = k_2 L_1 kappa_1 kappa_2 (1 + nu_1) /
/// (k_1 + k_2) and b2 = k_1 L_2 (1 + nu_2) / (k_2 L_1 (1 + nu_1)). beta is the one of
/// kinematics::TwoTubeBifurcation (beta = -lambda / l there): lambda = -beta l for the curved
/// overlap l, no snap below l = 1/|beta|. beta < 0 when both curvatures have the same sign.
///
/// For a robot of more than two tubes the pair is named (tube indices) and the values are those
/// of the two tubes alone, as if the others were absent (the closed forms are two-tube forms).

#include <Eigen/Core>
#include <string>
#include <vector>

#include "cannula/kinematics/robot_model.hpp"

namespace cannula::calibration {

/// Standard deviations of the measured quantities of one tube (SI). 0: known exactly.
struct TubeUncertainty {
  double outer_diameter = 0.0;       ///< m
  double inner_diameter = 0.0;       ///< m
  double youngs_modulus = 0.0;       ///< Pa
  double poisson_ratio = 0.0;        ///< used when `poisson` is true
  double shear_modulus = 0.0;        ///< Pa, used when `poisson` is false
  double transmission_length = 0.0;  ///< m
  double curvature = 0.0;            ///< 1/m
  /// The measured elastic quantities are (E, nu) (true; G = E / (2 (1 + nu))) or (E, G).
  bool poisson = true;
};

/// The tolerance convention of robot files (io::TubeTolerances): a tolerance is a 2-sigma bound,
/// so sd = kSdPerTolerance * tolerance.
inline constexpr double kSdPerTolerance = 0.5;

/// A value and its standard deviation.
struct Estimate {
  double nominal = 0.0;
  double sd = 0.0;
};

/// The parameters of a tube pair with their propagated uncertainty.
struct PhysicalParameters {
  int outer = 0, inner = 1;   ///< tube indices of the pair
  Estimate b1;                ///< 1/m
  Estimate b2;                ///< dimensionless
  Estimate beta;              ///< 1/m
  Estimate B;                 ///< dimensionless, k_outer / k_inner
  double c3 = 0.0;            ///< N (see the file comment)
  double c1 = 0.0, c2 = 0.0;  ///< N m / rad, transmission stiffnesses of the pair
  /// The measured quantities x, 6 per tube (outer first): outer_diameter, inner_diameter,
  /// youngs_modulus, poisson_ratio or shear_modulus, transmission_length, curvature; each name
  /// prefixed with "tubes[i].".
  std::vector<std::string> quantities;
  Eigen::VectorXd x;     ///< their nominal values (SI)
  Eigen::VectorXd x_sd;  ///< their standard deviations
  /// J = d(b1, b2, beta, B)/dx (4 x 12), by central differences (relative step 1e-6).
  Eigen::MatrixXd jacobian;
  /// Q_b = J Q_x J^T with Q_x = diag(x_sd^2) (4 x 4, order b1, b2, beta, B).
  Eigen::Matrix4d covariance = Eigen::Matrix4d::Zero();
};

/// The curvature of tube i's curved sections and its transmission length (the spec's, or the
/// length of the sections before the first curved one). Throws cannula::Error unless the tube
/// has at least one curved section and all its curved sections have the same curvature.
struct TubeShape {
  double curvature = 0.0;            ///< 1/m
  double transmission_length = 0.0;  ///< m
};
TubeShape tubeShape(const kinematics::RobotSpec& spec, int tube);

/// b1, b2, beta, B of tubes (outer, inner) of `spec`, and their standard deviations from
/// `uncertainty` (one entry per tube of spec, or empty for all exact). E and nu / G are taken
/// from the spec (nu = E / (2 G) - 1 where `poisson`). Throws cannula::Error when the spec is not
/// a valid robot (the checks of kinematics::RobotModel's constructor), outer >= inner,
/// an index is out of range, uncertainty has the wrong size or a negative or non-finite entry, or
/// tubeShape fails for a tube of the pair.
PhysicalParameters physicalParameters(const kinematics::RobotSpec& spec,
                                      const std::vector<TubeUncertainty>& uncertainty = {},
                                      int outer = 0, int inner = 1);

/// A two-tube spec whose tubes have the given b1, b2 and B, every other quantity (geometry,
/// curvatures, transmission lengths, the inner tube's E) kept: E of the outer tube is set so that
/// k_1 / k_2 = B, then G_1 and G_2 so that c1 = c3 / b1 and c2 = c1 / b2. Under the rigid model
/// only B matters. Throws cannula::Error unless spec has 2 tubes with curved sections, B > 0,
/// and b1 has the sign of kappa_1 kappa_2 and b2 > 0 (positive stiffnesses).
kinematics::RobotSpec specWithParameters(const kinematics::RobotSpec& spec, double b1, double b2,
                                         double B);

}  // namespace cannula::calibration

#pragma once
/// \file
/// Reading robot descriptions (YAML). Part of the cannula::io target (yaml-cpp), kept out of
/// cannula::kinematics so that kinematics needs Eigen alone.
///
/// File format (every length in `length_unit`; curvatures in 1/length_unit):
///
///     name: seed-prototype
///     length_unit: mm              # m | cm | mm | um | in
///     torsion: transmission        # transmission | rigid | cosserat
///     cosserat: {steps_per_radian: 15, max_step: 10}  # optional, only with torsion: cosserat
///     tubes:                       # outermost first
///       - name: tube
///         outer_diameter: 2.39
///         inner_diameter: 2.01     # 0 for a solid wire
///         youngs_modulus: 58.0e9   # Pa
///         poisson_ratio: 0.35      # or shear_modulus (Pa); exactly one of the two
///         transmission_length: 93.5  # optional; default: length before the first curved section
///         rotation_limits_deg: [-720, 720]  # optional; default unbounded
///         tolerances:              # optional: measurement tolerances, see below
///           {outer_diameter: 0.0254, inner_diameter: 0.0254, youngs_modulus: 17.0e9,
///            poisson_ratio: 0.125, transmission_length: 1.0, curvature: 0.00099}
///         sections:                # proximal to distal
///           - {length: 93.5, curvature: 0.0}
///           - {length: 92.3, curvature: 0.0099}
///
/// Keys. Required: name, length_unit, torsion, tubes (1 to kinematics::kMaxTubes entries) and,
/// per tube, name (unique), outer_diameter (> 0), inner_diameter (>= 0, < outer_diameter),
/// youngs_modulus (> 0), exactly one of poisson_ratio (in (-1, 0.5]; then
/// G = E / (2 (1 + nu))) and shear_modulus (> 0), and sections (at least one), each with
/// length (> 0) and curvature (any sign; 0 for straight). Optional per tube:
/// transmission_length (> 0; required under `torsion: transmission` or `cosserat` when the first
/// section is curved) and rotation_limits_deg ([min, max], finite, min <= 0 <= max: every state is
/// turned from the untwisted rest; omit for unbounded).
/// Optional at the top level with `torsion: cosserat` only: cosserat, a map of the integrator
/// settings (kinematics::CosseratSettings): steps_per_radian (1 to kMaxStepsPerRadian, default
/// 15) and max_step (length_unit, default 10 mm; at least the longest tube / kMaxCosseratSteps,
/// refused below it in the file's unit). Under the Cosserat model a transmission may not be shorter
/// than the straight sections before the tube's first curve.
/// tolerances (a map; every entry optional, default 0 = exactly known): outer_diameter,
/// inner_diameter, transmission_length (length_unit), youngs_modulus (Pa), poisson_ratio or
/// shear_modulus (whichever the tube gives; Pa), curvature (1/length_unit, the curvature of the
/// tube's curved sections); each a number >= 0. A tolerance is a symmetric bound "value +-
/// tolerance" read as a 2-sigma (about 95 %) bound: the calibration module takes the standard
/// deviation as tolerance / 2 (calibration::kSdPerTolerance). loadRobot and parseRobotSpec
/// check and otherwise ignore them; loadRobotTolerances returns them.
/// Moduli are always in pascals, whatever length_unit says. Numbers must be plain YAML numbers:
/// a quoted "2.39" is a string and is refused.
///
/// Units: lengths are converted to metres and curvatures to 1/m. For the decimal units
/// (m, cm, mm, um) the conversion shifts the decimal exponent of the number as written and then
/// rounds once, so a robot written in mm gives bit-for-bit the same RobotSpec as the same robot
/// written in m (2.01 mm and 0.00201 m are the same double). Inches are multiplied by 0.0254.
///
/// Errors: every key is checked. Unknown or duplicate keys, missing keys, values of the wrong
/// type, NaN or infinite numbers, unknown units or torsion models, and out-of-range values are
/// refused with a cannula::Error whose message reads "<source>: <key path>: <problem>", where
/// the key path looks like "tubes[1].sections[0].length" and the problem names the offending
/// value, printed as written in the file (so in the file's unit). The geometric checks of
/// kinematics::RobotModel are also made here with key paths: ID < OD, nesting
/// (OD_{i+1} <= ID_i), each inner tube at least as long as the tube around it, and a
/// transmission length under the transmission model. YAML syntax errors read
/// "<source>: line L, column C: YAML syntax error: <what>".

#include <string>
#include <vector>

#include "cannula/io/length_unit.hpp"  // metresPerUnit, LengthUnit
#include "cannula/kinematics/robot_model.hpp"

namespace cannula::io {

/// The largest sizes a robot file may give (SI), so that no later computation overflows or
/// allocates without bound: beyond them the reader refuses the value, in the file's unit. They
/// are far outside any concentric-tube robot (diameters of millimetres, lengths of decimetres).
inline constexpr double kMaxDiameter = 0.05;            ///< m, outer and inner diameters
inline constexpr double kMaxTubeLength = 5.0;           ///< m, a section and a whole tube
inline constexpr double kMaxTransmissionLength = 20.0;  ///< m
inline constexpr double kMaxCurvature = 1e4;            ///< 1/m, |curvature| (radius >= 0.1 mm)
inline constexpr double kMaxModulus = 1e13;             ///< Pa, Young's and shear moduli

/// Parses a robot description from YAML text; `source` names it in error messages. Makes every
/// check described above, but does not construct a kinematics::RobotModel: construct one (or use
/// loadRobot) to get the model's derived constants. Thread-safe (no shared state).
kinematics::RobotSpec parseRobotSpec(const std::string& yaml_text,
                                     const std::string& source = "<robot>");

/// The `tolerances` of one tube, in SI (metres, pascals, 1/m), as written in the file (bounds,
/// not standard deviations): 0 where the file gives none.
struct TubeTolerances {
  double outer_diameter = 0.0;       ///< m
  double inner_diameter = 0.0;       ///< m
  double youngs_modulus = 0.0;       ///< Pa
  double poisson_ratio = 0.0;        ///< dimensionless (when poisson_ratio_given)
  double shear_modulus = 0.0;        ///< Pa (when !poisson_ratio_given)
  double transmission_length = 0.0;  ///< m
  double curvature = 0.0;            ///< 1/m
  /// The tube's elasticity is given by poisson_ratio (true) or by shear_modulus (false).
  bool poisson_ratio_given = true;
};

/// Parses a robot description (all the checks of parseRobotSpec) and returns the tolerances of
/// its tubes, outermost first. A tolerance on the elastic quantity the tube does not give
/// (poisson_ratio for a tube given by shear_modulus, or the reverse) is refused, as are negative
/// or non-finite tolerances and unknown keys. Thread-safe.
std::vector<TubeTolerances> parseRobotTolerances(const std::string& yaml_text,
                                                 const std::string& source = "<robot>");

/// parseRobotTolerances on a file (errors start with the path).
std::vector<TubeTolerances> loadRobotTolerances(const std::string& path);

/// Reads a robot description file and parses it (parseRobotSpec with the path as the source):
/// for callers that need the description, not a model (e.g. design::designOfRobot). Errors
/// start with the path.
kinematics::RobotSpec loadRobotSpec(const std::string& path);

/// Reads and validates a robot description file (loadRobotSpec, then kinematics::RobotModel).
/// Throws cannula::Error whose message starts with the path when the file cannot be opened or read,
/// or the description is invalid; errors from the RobotModel constructor are prefixed with the path
/// too.
kinematics::RobotModel loadRobot(const std::string& path);

/// The `length_unit` of a robot description file ("m", "cm", "mm", "um" or "in"), read without
/// parsing or validating the rest of the description (use loadRobot for that). Lengths the
/// command-line tool takes and prints are in this unit. Throws cannula::Error whose message
/// starts with the path when the file cannot be read, is not YAML, has no top-level
/// `length_unit` string, or names an unknown unit. Thread-safe (no shared state).
std::string lengthUnitOf(const std::string& path);

}  // namespace cannula::io

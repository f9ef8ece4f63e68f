#pragma once
/// \file
/// The immutable description of a concentric-tube robot and its joint space.
///
/// Units: SI throughout (metres, radians, pascals). Curvatures are in 1/m.
///
/// Frames and conventions (used by every kinematics function):
/// - The robot base frame sits where the tubes leave the actuation unit; its z axis is the
///   insertion direction. Arc length s is measured along the backbone from this frame (s = 0).
/// - Tubes are numbered 0..n-1 from the OUTERMOST to the innermost.
/// - Joint space: for each tube a translation p_i and a rotation alpha_i applied at its base.
///   p_i is the arc length of tube i's proximal end relative to the base frame, so tube i spans
///   s in [p_i, p_i + length_i] and only the part at s >= 0 is outside the actuation unit.
///   alpha_i is a real number (radians, not reduced mod 2 pi): with torsional windup alpha and
///   alpha + 2 pi are different states.
/// - A tube's precurvature lies in its own x-z plane: a tube whose material angle is psi in the
///   (rotation-minimising) backbone frame bends its tip towards (cos psi, sin psi, 0).
/// - The vector form q = (p_0, alpha_0, p_1, alpha_1, ...) is the order of Jacobian columns.
///
/// Joint limits (RobotModel::checkLimits):
/// - -length_i <= p_i <= 0: a tube's proximal end is never pushed past the base frame, and its
///   distal end is never pulled behind it;
/// - telescoping order, for every inner tube i+1 inside tube i:
///   p_{i+1} <= p_i (the inner tube's carriage is behind the outer one's) and
///   p_{i+1} + length_{i+1} >= p_i + length_i (the inner tube never retracts into the outer one);
/// - optional rotation limits per tube (within +-kMaxRotation), and for every tube
///   |alpha_i| <= kMaxRotation also without limits: the state is followed from rest by
///   continuation, whose work grows with the angle (about 0.1 s per 1e5 rad), so a rotation beyond
///   that bound is refused instead of run for hours.
///
/// Thread safety: a RobotModel is immutable after construction and may be shared by any number
/// of threads; per-call state lives in KinematicsData.

#include <Eigen/Core>
#include <array>
#include <limits>
#include <optional>
#include <string>
#include <vector>

#include "cannula/kinematics/types.hpp"

namespace cannula::kinematics {

/// How the tubes twist.
enum class TorsionModel {
  /// The seed model: curved parts torsionally rigid, all twist in the straight transmissions.
  Transmission,
  /// Torsionless: infinite torsional stiffness, psi = alpha, closed form, never snaps.
  Rigid,
  /// Cosserat rods (docs/model.md section 8): every tube twists along its whole length; the
  /// boundary-value problem is solved by shooting (cosserat.hpp).
  Cosserat,
};

/// "transmission", "rigid" or "cosserat".
const char* toString(TorsionModel model);

/// Upper bounds of CosseratSettings (RobotModel refuses beyond them): steps_per_radian, and the
/// number of max_step steps over the longest tube.
inline constexpr double kMaxStepsPerRadian = 1e4;
inline constexpr double kMaxCosseratSteps = 1e5;

/// Settings of the Cosserat model (unused by the other models).
struct CosseratSettings {
  /// Integration resolution: RK4 steps per radian of torsional phase in the links where two or
  /// more curved tubes interact (the phase advances at the rate omega_j of cosserat.hpp), and
  /// per 2.5 rad of backbone bending there. The global error falls as the 4th power of this.
  /// Must be in [1, kMaxStepsPerRadian]. The default is the smallest round value whose tip error
  /// stays below 1 um, with a factor of 3 to spare, on every shipped robot (bench/README.md,
  /// "Cosserat").
  double steps_per_radian = 15.0;
  /// No interacting link is integrated with steps longer than this (m); at least the longest
  /// tube's length / kMaxCosseratSteps.
  double max_step = 0.01;
  /// Multiplies G J of every tube from its first curved section on (dimensionless, > 0). 1 is
  /// the physical rod; large values make the curved parts torsionally rigid, the seed model's
  /// assumption (a consistency check of the two models).
  double curved_torsion_scale = 1.0;
};

/// One section of a tube: constant curvature over an arc length.
struct Section {
  double length = 0.0;  ///< m, > 0
  /// 1/m; 0 for a straight section; > 0 bends towards +x of the tube's own frame (at rotation
  /// 0, the base frame's +x), < 0 towards -x
  double curvature = 0.0;
};

/// A tube as described by the user, in SI units.
struct TubeSpec {
  std::string name;
  double outer_diameter = 0.0;    ///< m, > 0
  double inner_diameter = 0.0;    ///< m, 0 <= ID < OD (0 for a solid wire)
  double youngs_modulus = 0.0;    ///< Pa, > 0
  double shear_modulus = 0.0;     ///< Pa, > 0
  std::vector<Section> sections;  ///< proximal to distal, at least one
  /// Length of the straight transmission whose twist the seed model accounts for (m). When
  /// absent it is the total length of the sections before the first curved one.
  std::optional<double> transmission_length;
  double rotation_min = -std::numeric_limits<double>::infinity();  ///< rad
  double rotation_max = std::numeric_limits<double>::infinity();   ///< rad
};

/// A robot as described by the user, in SI units, tubes outermost first.
struct RobotSpec {
  std::string name;
  TorsionModel torsion = TorsionModel::Transmission;
  std::vector<TubeSpec> tubes;
  CosseratSettings cosserat;  ///< used when torsion is Cosserat
};

/// A tube with its derived constants.
struct Tube {
  TubeSpec spec;
  double length = 0.0;               ///< total arc length (m)
  double bending_stiffness = 0.0;    ///< k = E I (N m^2)
  double torsional_stiffness = 0.0;  ///< G J (N m^2)
  double transmission_length = 0.0;  ///< L (m)
  /// c = G J / L (N m / rad); +infinity when the robot is torsionally rigid.
  double transmission_stiffness = 0.0;
  /// Arc lengths of the section boundaries relative to the proximal end, size sections+1,
  /// starting at 0 and ending at length.
  std::vector<double> boundaries;
  /// Whether any section is curved.
  bool curved = false;
  /// Arc length of the first curved section's start from the proximal end (m); the tube's
  /// length when it is straight.
  double first_curve_offset = 0.0;
};

/// The constants of the Cosserat model (cosserat.hpp) for one curved ("free") tube, derived
/// from its Tube once by RobotModel.
struct CosseratTube {
  int tube = 0;                      ///< index of the tube (0 = outermost)
  double bending_stiffness = 0.0;    ///< k = E I (N m^2)
  double torsional_stiffness = 0.0;  ///< G J of the transmission part (N m^2)
  /// CosseratSettings::curved_torsion_scale times G J: from the first curved section on (N m^2).
  double curved_torsional_stiffness = 0.0;
  double transmission_stiffness = 0.0;  ///< c = G J / L (N m / rad)
  double transmission_length = 0.0;     ///< L (m)
  double first_curve_offset = 0.0;      ///< a: the first curved section's start (m, from the
                                        ///< proximal end)
  double length = 0.0;                  ///< the tube's length (m)
  /// Total torsional stiffness from the actuator to the distal end (N m / rad):
  /// 1 / (L / (G J) + (length - a) / (scale G J)).
  double total_stiffness = 0.0;
};

/// The Cosserat model's constants of a robot, computed once when the RobotModel is built (all
/// zero, no free tube, under the other torsion models).
struct CosseratConstants {
  int tube_count = 0;  ///< n, every tube
  int free_count = 0;  ///< the number of curved tubes (the shooting unknowns)
  /// The curved tubes, outermost first; entries [0, free_count) are used.
  std::array<CosseratTube, kMaxTubes> free{};
  /// Tube index -> index into `free`, or -1 for a straight tube; entries [0, tube_count).
  std::array<int, kMaxTubes> free_index{};
};

/// A configuration: translations (m) and rotations (rad) per tube.
struct Configuration {
  TubeVector translation;
  TubeVector rotation;

  /// q = (p_0, alpha_0, p_1, alpha_1, ...).
  JointVector toVector() const;
  /// Inverse of toVector(). Throws cannula::Error when q has an odd size or more than
  /// 2 kMaxTubes entries.
  static Configuration fromVector(const JointVector& q);
};

/// The largest rotation of any tube (rad): 1e5 rad, about 16,000 turns, beyond what a cable or
/// a carriage of a real robot turns (see the file comment).
inline constexpr double kMaxRotation = 1e5;

/// Result of a joint-limit check: which limit, if any, a configuration breaks.
struct LimitCheck {
  bool ok = true;
  std::string message;  ///< empty when ok, else names the tube and the limit
};

/// The immutable robot model.
class RobotModel {
 public:
  /// Validates the description and derives the constants.
  /// Throws cannula::Error naming the tube and the quantity when: there are no tubes or more than
  /// kMaxTubes; a value is NaN or infinite; a diameter, length or modulus is not positive;
  /// ID >= OD; tube i+1 does not fit inside tube i (OD_{i+1} > ID_i); an inner tube is shorter
  /// than the tube around it (the telescoping limits would be empty); a transmission length is
  /// not positive under the transmission or Cosserat model; under the Cosserat model, a
  /// transmission is shorter than the tube's straight sections before its first curve (the
  /// transmission ends where the curve begins), or a Cosserat setting is out of range; a
  /// rotation range is empty, does not contain 0 (every state is reached by turning the tubes
  /// from rest, all rotations 0), or has a finite limit beyond +-kMaxRotation.
  explicit RobotModel(RobotSpec spec);

  const std::string& name() const { return name_; }
  TorsionModel torsion() const { return torsion_; }
  const CosseratSettings& cosserat() const { return cosserat_; }
  /// The Cosserat model's derived constants (see CosseratConstants).
  const CosseratConstants& cosseratConstants() const { return cosserat_constants_; }
  int tubeCount() const { return static_cast<int>(tubes_.size()); }
  const Tube& tube(int i) const { return tubes_.at(static_cast<std::size_t>(i)); }
  const std::vector<Tube>& tubes() const { return tubes_; }
  /// The description this model was built from (SI): RobotModel(spec()) is the same model,
  /// every derived constant bit for bit (what a copy sent to another process is made from).
  RobotSpec spec() const;

  /// The joint-limit check described in the file comment. Distances are compared with a
  /// tolerance of 1e-12 m. Throws cannula::Error when q has the wrong size or a NaN entry.
  LimitCheck checkLimits(const Configuration& q) const;

  /// Throws cannula::Error unless both vectors have tubeCount() entries, all finite. `what` names
  /// the argument in the message.
  void requireConfiguration(const Configuration& q, const char* what = "configuration") const;

  /// A valid configuration with every tube fully extended in turn: the translations that put the
  /// distal ends at the given arc lengths (m), rotations zero. Throws cannula::Error when the
  /// result would break the joint limits.
  Configuration configurationFromExtensions(const TubeVector& distal_ends) const;

  /// The middle of the joint space: the outer tube extended half its length, every inner tube
  /// extended half of its travel beyond the tube around it (e_0 = length_0 / 2,
  /// e_i = e_{i-1} + (length_i - length_{i-1}) / 2), rotations zero. The default seed of IK.
  Configuration midConfiguration() const;

 private:
  CosseratConstants cosseratConstantsOf() const;

  std::string name_;
  TorsionModel torsion_;
  CosseratSettings cosserat_;
  CosseratConstants cosserat_constants_;
  std::vector<Tube> tubes_;
};

}  // namespace cannula::kinematics

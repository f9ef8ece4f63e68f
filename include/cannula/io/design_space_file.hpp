#pragma once
/// \file
/// Design spaces of concentric-tube robots (what `cannula design` searches) and their YAML file
/// reader. Part of the cannula::io target (yaml-cpp private); the search itself is
/// cannula::design (cannula/design/design.hpp).
///
/// File format. Units are fixed, as tube catalogues and design tables give them: lengths and
/// diameters in millimetres, curvatures in 1/m, angles in degrees, moduli in pascals.
///
///     name: bronchoscope-3tube
///     youngs_modulus: 58.0e9        # Pa, every tube
///     poisson_ratio: 0.35           # every tube
///     strain_limit: 0.06            # optional, default 0.06: kappa * OD / 2 <= strain_limit
///     nesting_gap: 0.1              # mm on the diameter: OD of tube i+1 <= ID of tube i - gap
///     catalogue:                    # tube sizes [OD, ID] in mm, any order
///       - [0.30, 0.20]
///       - [0.64, 0.48]
///     tubes:                        # outermost first, 1 to kinematics::kMaxTubes
///       - name: outer
///         curved: false             # whether the tube may be pre-curved
///         curvature: [0, 0]         # 1/m, [min, max]; omitted or [0, 0] when curved: false
///         curved_length: [0, 0]     # mm, [min, max] (the distal, curved section)
///         length: [20, 80]          # mm, [min, max]: the length beyond the scope (the base)
///         transmission_length: 650  # mm, through the scope to the tube's carriage
///         rotation_limits_deg: [-180, 180]   # optional; default unbounded
///         tip_arc:                  # optional, only when curved: true (see below)
///           curvature: [-200, 200]  # 1/m, [min, max]; negative bends the other way
///           length: [2, 30]         # mm, [min, max]
///
/// Keys. Required: name, youngs_modulus (> 0), poisson_ratio (in (-1, 0.5]), nesting_gap (>= 0),
/// catalogue (at least one [OD, ID] pair with OD > 0 and 0 <= ID < OD; no pair twice), tubes
/// and per tube name (unique), curved (true or false), length ([min, max] with 0 < min <= max),
/// transmission_length (> 0). Optional: strain_limit (> 0, default 0.06); per tube curvature and
/// curved_length ([min, max] with 0 <= min <= max; required when curved: true, and then
/// curvature max > 0; when curved: false both must be absent or [0, 0]), rotation_limits_deg
/// ([min, max], min <= 0 <= max), tip_arc (a map of curvature, [min, max] with min <= max, finite,
/// and length, [min, max] with 0 < min <= max and min at most the longest tube; only when curved:
/// true). Consistency: each length maximum must be at least 0.1 mm above that of
/// the tube around it (the search makes an inner tube at least 0.1 mm longer than its outer), and
/// the catalogue must hold a chain of tubes().size() sizes that nest with the gap.
///
/// A tip arc is a second pre-curved section at the tube's distal end, in the plane of the first
/// (the tube is then straight - arc - tip arc): with a curvature of the other sign it makes an
/// S-curve, with a larger one a hook. Tubes without one are straight - arc, as before.
///
/// Strict rules (the robot file's, robot_file.hpp): one YAML document; unknown, duplicate and
/// non-string keys refused; plain finite numbers (a quoted "0.3" is refused). Errors read
/// "<source>: <key path>: <problem>" with key paths like "tubes[1].curvature[0]" or
/// "catalogue[3]".
#include <limits>
#include <string>
#include <vector>

namespace cannula::io {

/// A tube size of a catalogue (m).
struct TubeSize {
  double outer_diameter = 0.0;  ///< m, > 0
  double inner_diameter = 0.0;  ///< m, 0 <= ID < OD
};

/// The bounds of one tube of a design space (SI: m, 1/m, rad).
struct TubeBounds {
  std::string name;
  bool curved = true;  ///< whether the tube may be pre-curved (false: straight)
  double curvature_min = 0.0, curvature_max = 0.0;          ///< 1/m, 0 <= min <= max
  double curved_length_min = 0.0, curved_length_max = 0.0;  ///< m, 0 <= min <= max
  /// The tube's length beyond the base (the scope's tip), m: 0 < min <= max. The straight
  /// part is this length minus the curved length.
  double length_min = 0.0, length_max = 0.0;
  double transmission_length = 0.0;                                ///< m, > 0
  double rotation_min = -std::numeric_limits<double>::infinity();  ///< rad (unbounded)
  double rotation_max = std::numeric_limits<double>::infinity();   ///< rad (unbounded)
  /// Whether the tube may have a tip arc: a second curved section at its distal end, in the
  /// plane of the first (only for a curved tube).
  bool tip_arc = false;
  /// 1/m, finite, min <= max; either sign (a negative curvature bends towards the other side
  /// of the first arc's plane). [0, 0] without a tip arc.
  double tip_curvature_min = 0.0, tip_curvature_max = 0.0;
  /// m, 0 < min <= max (min at most length_max); [0, 0] without a tip arc.
  double tip_length_min = 0.0, tip_length_max = 0.0;
};

/// A design space: the tubes' bounds, the catalogue of sizes, the gap, the strain limit and the
/// material (SI).
struct DesignSpace {
  std::string source = "<design space>";  ///< names the space in messages and outputs
  std::string name;
  double youngs_modulus = 58.0e9;  ///< Pa
  double poisson_ratio = 0.35;
  double strain_limit = 0.06;       ///< dimensionless, kappa * OD / 2 <= strain_limit
  double nesting_gap = 0.1e-3;      ///< m on the diameter
  std::vector<TubeSize> catalogue;  ///< in file order
  std::vector<TubeBounds> tubes;    ///< outermost first
};

/// Throws cannula::Error "<space.source>: <field>: <problem>" when `space` breaks a rule of the
/// file comment (the same rules the reader applies, for spaces made in code). Thread-safe.
void requireValid(const DesignSpace& space);

/// Whether `inner` nests inside `outer` with the gap (m): inner OD <= outer ID - gap, to 1e-12 m
/// (sizes written in mm land a rounding apart in m: 1.35 in 1.45 with a gap of 0.1 mm nests).
/// The one rule of the reader, longestNestingChain and the design decoder.
bool nestsInside(const TubeSize& inner, const TubeSize& outer, double nesting_gap);

/// The longest chain of catalogue sizes that nest with the gap (nestsInside): how many tubes the
/// catalogue can make. 0 for an empty catalogue.
int longestNestingChain(const std::vector<TubeSize>& catalogue, double nesting_gap);

/// Parses a design space from YAML text under the rules above; `source` names it in messages.
/// Throws cannula::Error "<source>: <key path>: <problem>". Opens no file. Thread-safe.
DesignSpace parseDesignSpace(const std::string& yaml_text,
                             const std::string& source = "<design space>");

/// Reads the file `path` (io::readTextFile) and parses it with the path as the source.
DesignSpace loadDesignSpace(const std::string& path);

}  // namespace cannula::io

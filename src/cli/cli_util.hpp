#pragma once
/// \file
/// Helpers shared by the `cannula` subcommands (commands.cpp, plan_commands.cpp): units, strict
/// number parsing of command-line lists, and output. Private to the command-line tool.

#include <cstdint>
#include <nlohmann/json.hpp>
#include <string>
#include <string_view>
#include <vector>

#include "cannula/constants.hpp"
#include "cannula/io/robot_file.hpp"
#include "cannula/kinematics/robot_model.hpp"

namespace cannula::cli {

/// Degrees to radians.
inline double toRadians(double degrees) { return degrees * (kPi / 180.0); }
/// Radians to degrees.
inline double toDegrees(double radians) { return radians * (180.0 / kPi); }

// --- units ------------------------------------------------------------------------------------

/// The robot file's length unit and its conversion to and from metres.
struct LengthScale {
  std::string unit;     ///< "m", "cm", "mm", "um" or "in"
  double metres = 1.0;  ///< metres per unit
  /// Decimal units convert by shifting the decimal exponent of the number as written (as the
  /// robot file loader does), so "-93.5" mm is bit-for-bit the loader's 93.5 mm.
  bool decimal = true;
  int exponent = 0;  ///< metres = 10^exponent when decimal

  /// The scale of `unit`; `context` names the source in the error for an unknown unit.
  static LengthScale of(const std::string& unit, const std::string& context) {
    LengthScale s;
    s.unit = unit;
    s.metres = io::metresPerUnit(unit, context);  // throws for an unknown unit
    if (unit == "m") {
      s.exponent = 0;
    } else if (unit == "cm") {
      s.exponent = -2;
    } else if (unit == "mm") {
      s.exponent = -3;
    } else if (unit == "um") {
      s.exponent = -6;
    } else {
      s.decimal = false;
    }
    return s;
  }

  /// A length written as `text` (value `value`, in the unit) in metres.
  double toMetres(const std::string& text, double value) const;
  /// A length (m) in the unit.
  double fromMetres(double metres_value) const { return metres_value / metres; }
  /// A curvature (1/m) in 1/unit.
  double curvatureFromSi(double per_metre) const { return per_metre * metres; }
};

// --- strict number parsing --------------------------------------------------------------------

/// Removes leading and trailing blanks.
std::string_view trim(std::string_view s);

/// Parses the whole of `text` as a decimal number (locale-independent, correctly rounded; an
/// optional leading '+'). Returns false unless all of it is a number within the range of a
/// double; non-finite spellings ("nan", "inf") parse, the caller refuses them.
bool parseDecimal(std::string_view text, double& value);

/// A number as written on the command line.
struct Number {
  std::string text;  ///< trimmed, as written
  double value = 0.0;
};

/// Parses one finite number; `what` names it in messages (e.g. "--translation" or
/// "--translation (entry 2 of 3)"). Throws cannula::Error for anything else.
Number parseFinite(std::string_view raw, const std::string& option, const std::string& where);

/// Parses a comma-separated list of exactly `count` finite numbers, one per `per` (e.g.
/// "tube"). Throws cannula::Error naming `option` on a wrong count or a bad entry.
std::vector<Number> parseList(const std::string& text, const std::string& option, int count,
                              const char* per);

/// One length per tube (the robot file's unit on the command line) in metres.
kinematics::TubeVector parseLengths(const std::string& text, const std::string& option, int tubes,
                                    const LengthScale& scale);

/// One angle per tube (degrees on the command line) in radians.
kinematics::TubeVector parseAngles(const std::string& text, const std::string& option, int tubes);

/// A positive finite number (in whatever unit the option documents).
Number parsePositive(const std::string& text, const std::string& option);

/// An integer in [lo, hi].
int parseInteger(const std::string& text, const std::string& option, int lo, int hi);

/// An unsigned 64-bit integer (decimal digits only).
std::uint64_t parseUnsigned64(const std::string& text, const std::string& option);

// --- output -------------------------------------------------------------------------------------

/// A finite number, or null (JSON has no NaN or infinity).
nlohmann::json number(double v);

/// Prints one JSON object on stdout.
void emit(const nlohmann::json& j);

/// A number for text output (6 significant digits, locale-independent).
std::string fmt(double v);

}  // namespace cannula::cli

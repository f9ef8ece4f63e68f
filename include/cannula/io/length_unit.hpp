#pragma once
/// \file
/// Length units and exact decimal number handling, shared by every reader of cannula::io (robot
/// and scene files, CSV tables) and by the command-line tool.
///
/// Units: "m", "cm", "mm", "um" and "in" (case-sensitive). The decimal units convert a number to
/// metres by shifting the decimal exponent of the number as written and rounding once, so 2.01 mm
/// and 0.00201 m give the same double; inches are multiplied by 0.0254.

#include <string>
#include <string_view>
#include <system_error>

namespace cannula::io {

/// A length unit and its relation to the metre.
struct LengthUnit {
  std::string name = "m";  ///< "m", "cm", "mm", "um" or "in"
  double metres = 1.0;     ///< metres per unit
  /// True for the decimal units (m, cm, mm, um): metres per unit = 10^exponent exactly.
  bool decimal = true;
  int exponent = 0;  ///< metres per unit = 10^exponent when decimal

  /// The unit called `name`. Throws cannula::Error "<context>: unknown length unit '<name>'
  /// (expected m, cm, mm, um or in)" for any other string (e.g. context "robots/x.yaml:
  /// length_unit").
  static LengthUnit of(const std::string& name, const std::string& context);

  /// A length written as `text` (whose value is `value`, in this unit) in metres: for decimal
  /// units the exponent of `text` is shifted (shiftDecimal), otherwise value * metres.
  /// Precondition: `value` is the number `text` reads as (parseDecimal).
  double toMetres(std::string_view text, double value) const;
  /// A curvature written as `text` (value `value`, in 1/unit) in 1/m, shifted as toMetres.
  double toPerMetre(std::string_view text, double value) const;
  /// A length (m) in this unit (a division, for output).
  double fromMetres(double metres_value) const { return metres_value / metres; }
  /// A curvature (1/m) in 1/unit (a multiplication, for output).
  double curvatureFromSi(double per_metre) const { return per_metre * metres; }
};

/// Metres per unit for "m", "cm", "mm", "um" and "in" (case-sensitive). Throws cannula::Error
/// whose message starts with `context` (e.g. "robots/x.yaml: length_unit") for any other string.
double metresPerUnit(const std::string& unit, const std::string& context);

/// Parses the whole of `text` as a decimal floating-point number, locale-independently and
/// correctly rounded. An optional leading '+' is allowed (YAML allows it, std::from_chars does
/// not). Returns std::errc() on success, std::errc::result_out_of_range for numbers beyond the
/// range of a double and std::errc::invalid_argument for anything else (an empty text, trailing
/// characters). Non-finite spellings ("nan", "inf") parse: callers refuse them.
std::errc parseDecimal(std::string_view text, double& value);

/// The number written as `text` (whose value is `value`) times 10^shift, correctly rounded: the
/// exponent is shifted in the decimal text before one conversion. Falls back to
/// value * 10^shift when the text cannot be shifted (or the shifted number is not finite).
double shiftDecimal(std::string_view text, double value, int shift);

/// A number for messages and text output: 6 significant digits, locale-independent ("93.5",
/// "1e-06").
std::string formatNumber(double value);

}  // namespace cannula::io

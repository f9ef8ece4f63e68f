#pragma once
/// \file
/// The exception every cannula contract violation throws.

#include <stdexcept>
#include <string>
#include <utility>

namespace cannula {

/// Thrown when a caller breaks a documented precondition (NaN input, a vector of the wrong size,
/// an invalid robot description). The message names the offending input and says what was
/// expected, in the form "<input>: expected <X>, got <Y>".
///
/// Expected outcomes (a configuration outside the joint limits, a solver that does not converge,
/// a snap) are never reported through this exception: they come back as status values.
class Error : public std::runtime_error {
 public:
  explicit Error(const std::string& message) : std::runtime_error(message) {}
};

/// A number as the messages of Error (and every text output) write it: 6 significant digits,
/// locale-independent, exponent form for small and large magnitudes ("93.5", "1e-06", "-1",
/// "nan", "inf"). std::to_string's fixed 6 decimals would write 1e-7 as "0.000000".
std::string numberText(double value);

/// A value and the bound it is compared with, as numberText writes them but with as many digits
/// (6 at least, 17 at most) as it takes to tell them apart, so that a value just past a limit
/// never prints as the limit itself ("rotation 1080 deg: outside its limits [-1080, 1080]").
/// `scale` multiplies both first (a unit conversion).
std::pair<std::string, std::string> distinctNumberTexts(double value, double bound,
                                                        double scale = 1.0);

}  // namespace cannula

#pragma once
/// \file
/// The exception every cannula contract violation throws.

#include <stdexcept>
#include <string>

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

}  // namespace cannula

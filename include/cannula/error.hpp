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

}  // namespace cannula

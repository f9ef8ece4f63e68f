#pragma once
// Helpers shared by the trajectory sources (trajectory_timing.cpp, trajectory_file.cpp,
// trajectory_validation.cpp); not installed.
#include <charconv>
#include <limits>
#include <string>
#include <system_error>

#include "cannula/planning/trajectory.hpp"

namespace cannula::planning::detail {

constexpr double kInf = std::numeric_limits<double>::infinity();

/// The speed and acceleration limit of joint j of the vector form (even: translation).
inline double speedLimit(const JointLimits& l, int j) {
  return j % 2 == 0 ? l.translation_speed : l.rotation_speed;
}
inline double accelerationLimit(const JointLimits& l, int j) {
  return j % 2 == 0 ? l.translation_acceleration : l.rotation_acceleration;
}

/// The shortest decimal text that reads back as v ("nan" if it cannot be written).
inline std::string shortest(double v) {
  char buffer[64];
  const auto [end, ec] = std::to_chars(buffer, buffer + sizeof buffer, v);
  return ec == std::errc() ? std::string(buffer, end) : std::string("nan");
}

}  // namespace cannula::planning::detail

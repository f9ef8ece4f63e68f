#pragma once
/// \file
/// Mathematical constants used across cannula (one definition; C++17 has no std::numbers).

namespace cannula {

/// pi to double precision.
inline constexpr double kPi = 3.14159265358979323846;
/// Radians per degree.
inline constexpr double kRadiansPerDegree = kPi / 180.0;

}  // namespace cannula

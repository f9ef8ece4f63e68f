#pragma once
/// \file
/// Random configurations inside the joint limits (tests, benchmarks, planners, IK restarts).

#include <random>

#include "cannula/kinematics/robot_model.hpp"

namespace cannula::kinematics {

/// Draws a configuration that satisfies every joint limit, telescoping order included.
/// Distal ends are drawn tube by tube, outermost first: e_0 uniform in [0, length_0], then
/// e_i uniform in [e_{i-1}, e_{i-1} + length_i - length_{i-1}] (the set the limits leave given
/// e_{i-1}); so the draw covers the whole joint space but is not uniform over it. Rotations are
/// uniform in [-rotation_half_range, rotation_half_range] (rad) intersected with each tube's
/// rotation limits. Precondition: rotation_half_range >= 0 and the intersection is non-empty;
/// throws cannula::Error otherwise.
Configuration randomConfiguration(const RobotModel& model, std::mt19937_64& rng,
                                  double rotation_half_range = 3.14159265358979323846);

}  // namespace cannula::kinematics

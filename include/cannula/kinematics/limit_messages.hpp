#pragma once
/// \file
/// Joint-limit checks whose messages speak the reader's units: what the command line (mm or m,
/// degrees, tubes counted from 1) reports when a configuration breaks a limit, where
/// RobotModel::checkLimits speaks the library's SI, radians and 0-based tubes.

#include <string>

#include "cannula/kinematics/robot_model.hpp"

namespace cannula::kinematics {

/// How messages about a configuration speak to their reader: a length unit (`length`, one unit
/// being `metres_per_unit` metres), degrees or radians, and tubes counted from 0 or 1. The
/// default is the library's: SI, radians, 0-based.
struct MessageUnits {
  std::string length = "m";
  double metres_per_unit = 1.0;  ///< > 0
  bool degrees = false;
  bool one_based_tubes = false;
};

/// RobotModel::checkLimits(q) with its message in `units`: the tube by number (0- or 1-based)
/// and name, lengths in units.length, angles in degrees or radians, and the limit broken in the
/// same units. Throws cannula::Error when q has the wrong size or a NaN entry, or when
/// units.metres_per_unit is not positive and finite.
LimitCheck checkLimits(const RobotModel& model, const Configuration& q, const MessageUnits& units);

}  // namespace cannula::kinematics

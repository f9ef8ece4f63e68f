#pragma once
/// \file
/// The measurement files of the calibrations (CSV, formats: README.md, "Calibration"): measured
/// snaps, measured points along a robot and registration points, read with the one CSV reader of
/// cannula::io (io/csv.hpp). Lengths are millimetres and angles degrees in the files; everything
/// returned is SI (m, rad).
///
/// Every reader throws cannula::Error whose message starts with the file's path (and names the
/// line and column where one is at fault) for an unreadable file, a missing or extra column, a
/// row with the wrong number of cells, a cell that is not a finite number, or a value out of
/// range; it never prints. Thread-safe (no shared state).

#include <Eigen/Core>
#include <string>
#include <vector>

#include "cannula/calibration/bifurcation_fit.hpp"
#include "cannula/calibration/shape_fit.hpp"
#include "cannula/kinematics/robot_model.hpp"

namespace cannula::calibration {

/// Measured snaps: header `overlap_mm,angle_deg` (exactly these two columns, either order),
/// overlaps > 0, angles above 180 degrees, at least 2 rows.
struct SnapData {
  std::vector<SnapMeasurement> measurements;  ///< SI (m, rad), file order
  std::vector<int> lines;                     ///< the file line of each measurement
};
SnapData readSnapData(const std::string& path);

/// Measured points of a robot of `model`: header `kind,arc_mm,p<i>_mm,a<i>_deg,..,x_mm,y_mm,
/// z_mm` for i = 1..tubeCount (any order, no other column); kind is tip, outer_end or fiducial
/// (arc_mm, the arc length of a fiducial, lies on the backbone: from 0 at the base to the tip of
/// the tube that reaches furthest; it is empty on tip and outer_end rows, refused there); joint
/// values within the model's limits; x, y, z in the world (measurement) frame; at least 3 rows. SI.
std::vector<ShapeMeasurement> readShapeData(const std::string& path,
                                            const kinematics::RobotModel& model);

/// Registration points: header `base_x_mm,base_y_mm,base_z_mm,x_mm,y_mm,z_mm` (any order; other
/// columns ignored); appends the robot-base-frame points to `base` and the measured (world)
/// points to `world`, in metres, row by row.
void readRegistrationData(const std::string& path, std::vector<Eigen::Vector3d>& base,
                          std::vector<Eigen::Vector3d>& world);

}  // namespace cannula::calibration

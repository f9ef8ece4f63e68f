#pragma once
/// \file
/// The CSV files of `cannula calibrate` (formats: README.md, "Calibration"): a strict CSV table
/// reader and the readers of the measured snaps, the measured points and the registration
/// points. Private to the command-line tool (and the calibration CSV fuzz target, fuzz/).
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

namespace cannula::cli {

/// A CSV table: the header's column names and the data rows with their line numbers. Blank lines
/// and lines starting with '#' are skipped.
struct Table {
  std::vector<std::string> header;
  std::vector<std::vector<std::string>> rows;
  std::vector<int> lines;
  std::string path;

  int column(const std::string& name) const;
  std::string where(std::size_t row) const { return path + ": line " + std::to_string(lines[row]); }
};

/// The comma-separated cells of `line`, each trimmed (a trailing comma makes an empty cell).
std::vector<std::string> splitCsv(const std::string& line);

/// Reads the table of `path`; every data row must have as many cells as the header.
Table readCsv(const std::string& path);

/// The finite number in a cell (throws naming the file, line and column otherwise).
double cell(const Table& t, std::size_t row, int col);

/// The index of the column `name` (throws when the header has none).
int requireColumn(const Table& t, const std::string& name);

/// Measured snaps: header `overlap_mm,angle_deg`, overlaps > 0, angles above 180 degrees, at
/// least 2 rows; SI in `measurements`, the file's line of each in `lines`.
struct SnapData {
  std::vector<calibration::SnapMeasurement> measurements;
  std::vector<int> lines;
};
SnapData readSnapData(const std::string& path);

/// Measured points of a robot of `model` (header `kind,arc_mm,p<i>_mm,a<i>_deg,..,x_mm,y_mm,
/// z_mm`, any order): joint values within the model's limits, at least 3 rows; SI.
std::vector<calibration::ShapeMeasurement> readShapeData(const std::string& path,
                                                         const kinematics::RobotModel& model);

/// Registration points: header `base_x_mm,base_y_mm,base_z_mm,x_mm,y_mm,z_mm` (any order); the
/// base-frame and measured (world) points in metres.
void readRegistrationData(const std::string& path, std::vector<Eigen::Vector3d>& base,
                          std::vector<Eigen::Vector3d>& world);

}  // namespace cannula::cli

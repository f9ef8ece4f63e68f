#pragma once
/// \file
/// IK target files (CSV, the one reader of csv.hpp): a header `x,y,z` or `x,y,z,dx,dy,dz`, then
/// one target per row: the tip position (in the given length unit, world = robot base frame)
/// and, with six columns, a tip direction (any finite non-zero length, normalised). Blank lines
/// and lines starting with '#' are skipped.

#include <Eigen/Core>
#include <optional>
#include <string>
#include <vector>

#include "cannula/io/length_unit.hpp"
#include "cannula/kinematics/inverse_kinematics.hpp"

namespace cannula::io {

/// One data row of a target file: a target, or why the row has none.
struct IkTargetRow {
  int row = 0;                                 ///< 1-based data row
  int line = 0;                                ///< 1-based line of the file
  std::optional<kinematics::IkTarget> target;  ///< SI (m); empty when the row is invalid
  std::string error;  ///< "<path>: row R (line L), column C (x): <problem>" when invalid
};

/// The rows of the target file `path`, in file order; positions are converted from `unit` to
/// metres (decimal shift, LengthUnit::toMetres). `option` (e.g. "--targets") starts the
/// messages of the file-level errors, which throw cannula::Error naming the file: the file
/// cannot be read, has no header line, its header is not `x,y,z` or `x,y,z,dx,dy,dz`, or no row
/// follows it. A
/// malformed data row (wrong column count, a cell that is not a finite number, a zero direction)
/// is returned as a row with an error, not thrown. Thread-safe.
std::vector<IkTargetRow> readIkTargets(const std::string& path, const LengthUnit& unit,
                                       const std::string& option = "--targets");

/// `d` normalised to unit length, or empty for the zero vector (and for non-finite entries). `d`
/// is scaled by its largest entry first, so that huge entries do not overflow the norm.
std::optional<Eigen::Vector3d> normalisedDirection(const Eigen::Vector3d& d);

}  // namespace cannula::io

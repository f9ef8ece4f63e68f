/// \file
/// The measurement files of the calibrations (measurement_files.hpp).

#include "cannula/calibration/measurement_files.hpp"

#include <algorithm>
#include <string>
#include <vector>

#include "cannula/constants.hpp"
#include "cannula/error.hpp"
#include "cannula/io/csv.hpp"
#include "cannula/io/length_unit.hpp"
#include "cannula/kinematics/limit_messages.hpp"

namespace cannula::calibration {

namespace {

using io::CsvTable;

std::string textOf(double v) { return io::formatNumber(v); }

double toRadians(double degrees) { return degrees * (kPi / 180.0); }

double cell(const CsvTable& t, std::size_t row, int col) { return io::csvNumber(t, row, col); }

int requireColumn(const CsvTable& t, const std::string& name) {
  return io::requireCsvColumn(t, name);
}

}  // namespace

SnapData readSnapData(const std::string& path) {
  const CsvTable t = io::readCsv(path);
  const int co = requireColumn(t, "overlap_mm"), ca = requireColumn(t, "angle_deg");
  if (t.header.size() != 2) {
    throw Error(path + ": header: expected exactly overlap_mm,angle_deg, got " +
                std::to_string(t.header.size()) + " columns");
  }
  SnapData out;
  std::vector<SnapMeasurement>& data = out.measurements;
  for (std::size_t r = 0; r < t.rows.size(); ++r) {
    const double l = cell(t, r, co), deg = cell(t, r, ca);
    if (!(l > 0.0)) {
      throw Error(t.where(r) + ": overlap_mm: expected a positive overlap, got " + textOf(l));
    }
    if (!(deg > 180.0)) {
      throw Error(t.where(r) +
                  ": angle_deg: expected a relative rotation above 180 degrees (a snap is "
                  "impossible at or below it), got " +
                  textOf(deg));
    }
    data.push_back({l * 1e-3, toRadians(deg)});
    out.lines.push_back(t.lines[r]);
  }
  if (data.size() < 2) {
    throw Error(path +
                ": expected at least 2 measurements (one parameter and one degree of "
                "freedom for its error), got " +
                std::to_string(data.size()));
  }
  return out;
}

std::vector<ShapeMeasurement> readShapeData(const std::string& path,
                                            const kinematics::RobotModel& model) {
  const int n = model.tubeCount();
  const CsvTable t = io::readCsv(path);
  const int ck = requireColumn(t, "kind"), cs = requireColumn(t, "arc_mm");
  const int cx = requireColumn(t, "x_mm"), cy = requireColumn(t, "y_mm"),
            cz = requireColumn(t, "z_mm");
  std::vector<int> cp, ca;
  for (int i = 1; i <= n; ++i) {
    cp.push_back(requireColumn(t, "p" + std::to_string(i) + "_mm"));
    ca.push_back(requireColumn(t, "a" + std::to_string(i) + "_deg"));
  }
  if (static_cast<int>(t.header.size()) != 5 + 2 * n) {
    throw Error(path +
                ": header: expected kind,arc_mm,p1_mm,a1_deg,p2_mm,a2_deg,x_mm,y_mm,"
                "z_mm (any order), got " +
                std::to_string(t.header.size()) + " columns");
  }
  std::vector<ShapeMeasurement> data;
  for (std::size_t r = 0; r < t.rows.size(); ++r) {
    ShapeMeasurement m;
    const std::string& kind = t.rows[r][static_cast<std::size_t>(ck)];
    if (kind == "tip") {
      m.kind = PointKind::Tip;
    } else if (kind == "outer_end") {
      m.kind = PointKind::OuterEnd;
    } else if (kind == "fiducial") {
      m.kind = PointKind::Fiducial;
      m.arc_length = cell(t, r, cs) * 1e-3;
    } else {
      throw Error(t.where(r) + ": kind: expected tip, outer_end or fiducial, got '" + kind + "'");
    }
    // The arc length is a fiducial's only: a value on another row would be dropped unread (a
    // tip's arc length is the model's to compute), so it is refused rather than ignored.
    const std::string& arc = t.rows[r][static_cast<std::size_t>(cs)];
    if (m.kind != PointKind::Fiducial && !arc.empty()) {
      throw Error(t.where(r) + ": arc_mm: expected an empty cell on a row of kind " + kind +
                  " (only a fiducial's arc length is measured; the model computes the " + kind +
                  "'s), got '" + arc + "'");
    }
    m.q.translation.resize(n);
    m.q.rotation.resize(n);
    for (int i = 0; i < n; ++i) {
      m.q.translation[i] = cell(t, r, cp[static_cast<std::size_t>(i)]) * 1e-3;
      m.q.rotation[i] = toRadians(cell(t, r, ca[static_cast<std::size_t>(i)]));
    }
    m.measured = Eigen::Vector3d(cell(t, r, cx), cell(t, r, cy), cell(t, r, cz)) * 1e-3;
    // In the file's own units (mm, degrees, tubes numbered from 1 as its p1, a1 columns).
    const kinematics::LimitCheck lc =
        kinematics::checkLimits(model, m.q, kinematics::MessageUnits{"mm", 1e-3, true, true});
    if (!lc.ok)
      throw Error(t.where(r) + ": expected joint values within the limits, got " + lc.message);
    if (m.kind == PointKind::Fiducial) {
      // The backbone runs from the base (arc length 0) to the tube that reaches furthest.
      double tip = 0.0;
      for (int i = 0; i < n; ++i) tip = std::max(tip, m.q.translation[i] + model.tube(i).length);
      if (!(m.arc_length >= 0.0 && m.arc_length <= tip)) {
        throw Error(t.where(r) + ": arc_mm: expected a point on the backbone, 0 to the tip at " +
                    textOf(tip * 1e3) + " mm, got " + textOf(m.arc_length * 1e3));
      }
    }
    data.push_back(m);
  }
  if (data.size() < 3) {
    throw Error(path + ": expected at least 3 measured points, got " + std::to_string(data.size()));
  }
  return data;
}

void readRegistrationData(const std::string& path, std::vector<Eigen::Vector3d>& base,
                          std::vector<Eigen::Vector3d>& world) {
  const CsvTable rt = io::readCsv(path);
  const char* names[] = {"base_x_mm", "base_y_mm", "base_z_mm", "x_mm", "y_mm", "z_mm"};
  int c[6];
  for (int k = 0; k < 6; ++k) c[k] = requireColumn(rt, names[k]);
  for (std::size_t r = 0; r < rt.rows.size(); ++r) {
    base.emplace_back(Eigen::Vector3d(cell(rt, r, c[0]), cell(rt, r, c[1]), cell(rt, r, c[2])) *
                      1e-3);
    world.emplace_back(Eigen::Vector3d(cell(rt, r, c[3]), cell(rt, r, c[4]), cell(rt, r, c[5])) *
                       1e-3);
  }
}

}  // namespace cannula::calibration

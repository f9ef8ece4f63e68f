/// \file
/// IK target files (ik_targets.hpp).

#include "cannula/io/ik_targets.hpp"

#include <cmath>
#include <system_error>

#include "cannula/error.hpp"
#include "cannula/io/csv.hpp"
#include "cannula/io/text_file.hpp"

namespace cannula::io {

namespace {

struct Cell {
  std::string text;
  double value = 0.0;
};

/// The finite number in `raw` (trimmed); `what` starts the message otherwise.
Cell finiteCell(std::string_view raw, const std::string& what) {
  Cell c;
  c.text = std::string(trimBlanks(raw));
  if (c.text.empty()) throw Error(what + ": expected a number, got an empty entry");
  if (parseDecimal(c.text, c.value) != std::errc()) {
    throw Error(what + ": expected a number, got '" + c.text + "'");
  }
  if (!std::isfinite(c.value))
    throw Error(what + ": expected a finite number, got '" + c.text + "'");
  return c;
}

}  // namespace

std::optional<Eigen::Vector3d> normalisedDirection(const Eigen::Vector3d& d) {
  const double largest = d.cwiseAbs().maxCoeff();
  if (!(largest > 0.0)) return std::nullopt;
  const Eigen::Vector3d scaled = d / largest;
  return Eigen::Vector3d(scaled / scaled.norm());
}

std::vector<IkTargetRow> readIkTargets(const std::string& path, const LengthUnit& unit,
                                       const std::string& option) {
  std::string text;
  try {
    text = readTextFile(path, "target file");
  } catch (const Error& e) {
    throw Error(option + ": " + e.what());
  }
  static const std::vector<std::string> kNames = {"x", "y", "z", "dx", "dy", "dz"};
  std::vector<IkTargetRow> rows;
  int columns = 0;  // 0 until the header is read
  for (const CsvLine& line : csvContentLines(text)) {
    const std::vector<std::string> fields = splitCsvLine(line.text);
    if (columns == 0) {
      bool ok = fields.size() == 3 || fields.size() == 6;
      for (std::size_t c = 0; ok && c < fields.size(); ++c) ok = fields[c] == kNames[c];
      if (!ok) {
        throw Error(option + ": " + path + " line " + std::to_string(line.number) +
                    ": expected the header 'x,y,z' or 'x,y,z,dx,dy,dz', got '" + line.text + "'");
      }
      columns = static_cast<int>(fields.size());
      continue;
    }
    IkTargetRow q;
    q.row = static_cast<int>(rows.size()) + 1;
    q.line = line.number;
    const std::string where =
        path + ": row " + std::to_string(q.row) + " (line " + std::to_string(line.number) + ")";
    if (fields.size() != static_cast<std::size_t>(columns)) {
      q.error = where + ": expected " + std::to_string(columns) + " columns (" +
                (columns == 3 ? "x,y,z" : "x,y,z,dx,dy,dz") + "), got " +
                std::to_string(fields.size());
      rows.push_back(std::move(q));
      continue;
    }
    try {
      std::vector<Cell> cells;
      for (int c = 0; c < columns; ++c) {
        cells.push_back(finiteCell(fields[static_cast<std::size_t>(c)],
                                   where + ", column " + std::to_string(c + 1) + " (" +
                                       kNames[static_cast<std::size_t>(c)] + ")"));
      }
      kinematics::IkTarget target;
      for (int k = 0; k < 3; ++k) {
        const Cell& n = cells[static_cast<std::size_t>(k)];
        target.position[k] = unit.toMetres(n.text, n.value);
      }
      if (columns == 6) {
        target.direction =
            normalisedDirection(Eigen::Vector3d(cells[3].value, cells[4].value, cells[5].value));
        if (!target.direction) {
          throw Error(where + ", columns 4-6 (dx,dy,dz): expected a non-zero direction, got " +
                      cells[3].text + "," + cells[4].text + "," + cells[5].text);
        }
      }
      q.target = target;
    } catch (const Error& e) {
      q.error = e.what();
    }
    rows.push_back(std::move(q));
  }
  if (columns == 0) {
    throw Error(option + ": " + path +
                ": no header line (expected 'x,y,z' or 'x,y,z,dx,dy,dz' before the rows)");
  }
  if (rows.empty()) {
    // A header alone would report "0 of 0 rows converged" and succeed: nothing was asked.
    throw Error(option + ": " + path + ": no target rows after the header (expected at least one)");
  }
  return rows;
}

}  // namespace cannula::io

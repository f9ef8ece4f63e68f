/// \file
/// The one CSV reader of cannula (csv.hpp).

#include "cannula/io/csv.hpp"

#include <cmath>
#include <system_error>

#include "cannula/error.hpp"
#include "cannula/io/length_unit.hpp"
#include "cannula/io/text_file.hpp"

namespace cannula::io {

std::string_view trimBlanks(std::string_view s) {
  while (!s.empty() && (s.front() == ' ' || s.front() == '\t')) s.remove_prefix(1);
  while (!s.empty() && (s.back() == ' ' || s.back() == '\t')) s.remove_suffix(1);
  return s;
}

std::vector<std::string> splitCsvLine(std::string_view line) {
  std::vector<std::string> cells;
  for (;;) {
    const std::size_t comma = line.find(',');
    cells.emplace_back(trimBlanks(line.substr(0, comma)));
    if (comma == std::string_view::npos) break;
    line.remove_prefix(comma + 1);
  }
  return cells;
}

std::vector<CsvLine> csvContentLines(std::string_view text) {
  if (text.compare(0, 3, "\xEF\xBB\xBF") == 0) text.remove_prefix(3);  // a UTF-8 byte-order mark
  std::vector<CsvLine> out;
  int number = 0;
  while (!text.empty()) {
    const std::size_t newline = text.find('\n');
    std::string_view line = text.substr(0, newline);
    text.remove_prefix(newline == std::string_view::npos ? text.size() : newline + 1);
    ++number;
    if (!line.empty() && line.back() == '\r') line.remove_suffix(1);
    line = trimBlanks(line);
    if (line.empty() || line.front() == '#') continue;
    out.push_back({std::string(line), number});
  }
  return out;
}

int CsvTable::column(const std::string& name) const {
  for (std::size_t i = 0; i < header.size(); ++i) {
    if (header[i] == name) return static_cast<int>(i);
  }
  return -1;
}

std::string CsvTable::where(std::size_t row) const {
  return path + ": line " + std::to_string(lines[row]);
}

CsvTable parseCsv(std::string_view text, const std::string& path) {
  CsvTable t;
  t.path = path;
  for (const CsvLine& line : csvContentLines(text)) {
    std::vector<std::string> cells = splitCsvLine(line.text);
    if (t.header.empty()) {
      t.header = std::move(cells);
      continue;
    }
    if (cells.size() != t.header.size()) {
      throw Error(path + ": line " + std::to_string(line.number) + ": expected " +
                  std::to_string(t.header.size()) + " comma-separated values, got " +
                  std::to_string(cells.size()));
    }
    t.rows.push_back(std::move(cells));
    t.lines.push_back(line.number);
  }
  if (t.header.empty()) throw Error(path + ": expected a CSV header line, got an empty file");
  return t;
}

CsvTable readCsv(const std::string& path) {
  return parseCsv(readTextFile(path, "data file"), path);
}

double csvNumber(const CsvTable& t, std::size_t row, int col) {
  const std::string what = t.where(row) + ": " + t.header[static_cast<std::size_t>(col)];
  const std::string text(trimBlanks(t.rows[row][static_cast<std::size_t>(col)]));
  if (text.empty()) throw Error(what + ": expected a number, got an empty entry");
  double value = 0.0;
  if (parseDecimal(text, value) != std::errc()) {
    throw Error(what + ": expected a number, got '" + text + "'");
  }
  if (!std::isfinite(value)) throw Error(what + ": expected a finite number, got '" + text + "'");
  return value;
}

int requireCsvColumn(const CsvTable& t, const std::string& name) {
  const int c = t.column(name);
  if (c < 0) throw Error(t.path + ": header: expected a column '" + name + "', got none");
  return c;
}

}  // namespace cannula::io

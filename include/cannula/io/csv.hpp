#pragma once
/// \file
/// The one CSV reader of cannula: comma-separated cells without quoting, a header line naming
/// the columns, blank lines and lines starting with '#' skipped, CRLF line ends and a UTF-8
/// byte-order mark accepted. Used by the calibration measurement files
/// (calibration/measurement_files.hpp) and the IK target files (ik_targets.hpp).

#include <string>
#include <string_view>
#include <vector>

namespace cannula::io {

/// Removes leading and trailing blanks (spaces and tabs).
std::string_view trimBlanks(std::string_view s);

/// The comma-separated cells of one line, each trimmed; a trailing comma makes an empty cell,
/// an empty line gives one empty cell.
std::vector<std::string> splitCsvLine(std::string_view line);

/// The content lines of a CSV text: each line's content (trimmed, its CR removed) and number
/// (1-based), skipping blank lines and lines starting with '#'. A UTF-8 byte-order mark at the
/// start of the text is dropped.
struct CsvLine {
  std::string text;
  int number = 0;
};
std::vector<CsvLine> csvContentLines(std::string_view text);

/// A CSV table: the header's column names and the data rows with their line numbers.
struct CsvTable {
  std::vector<std::string> header;
  std::vector<std::vector<std::string>> rows;
  std::vector<int> lines;  ///< the file line of each row
  std::string path;        ///< names the table in messages

  /// The index of the column `name`, or -1 when the header has none.
  int column(const std::string& name) const;
  /// "<path>: line <n>" for data row `row` (0-based).
  std::string where(std::size_t row) const;
};

/// Parses a CSV text; `path` names it in messages. The first content line is the header; every
/// data row must have as many cells as the header. Throws cannula::Error "<path>: line <n>:
/// expected <k> comma-separated values, got <m>" or "<path>: expected a CSV header line, got an
/// empty file".
CsvTable parseCsv(std::string_view text, const std::string& path);

/// Reads and parses the CSV file `path` (the errors of parseCsv; "<path>: cannot open the data
/// file" when it cannot be opened).
CsvTable readCsv(const std::string& path);

/// The finite number in a cell (row 0-based); throws cannula::Error "<path>: line <n>: <column
/// name>: expected a number, got '<cell>'" (or "expected a finite number", or "... got an empty
/// entry") otherwise.
double csvNumber(const CsvTable& t, std::size_t row, int col);

/// The index of the column `name`; throws cannula::Error "<path>: header: expected a column
/// '<name>', got none" when the header has none.
int requireCsvColumn(const CsvTable& t, const std::string& name);

}  // namespace cannula::io

// cannula::io's shared pieces: length units and decimal shifting (length_unit.hpp), the one CSV
// reader (csv.hpp) and the IK target files built on it (ik_targets.hpp).

#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <string>

#include "cannula/error.hpp"
#include "cannula/io/csv.hpp"
#include "cannula/io/ik_targets.hpp"
#include "cannula/io/length_unit.hpp"

namespace cannula::test {
namespace {

namespace fs = std::filesystem;

/// The message of the cannula::Error `f` throws ("(no error)" when it throws none).
template <class F>
std::string errorOf(F f) {
  try {
    f();
  } catch (const Error& e) {
    return e.what();
  }
  return "(no error)";
}

std::string writeTemp(const std::string& name, const std::string& contents) {
  const fs::path p = fs::path(::testing::TempDir()) / ("cannula_io_tables_" + name);
  std::ofstream(p, std::ios::binary) << contents;
  return p.string();
}

TEST(LengthUnit, DecimalUnitsShiftTheNumberAsWritten) {
  const io::LengthUnit mm = io::LengthUnit::of("mm", "ctx");
  EXPECT_EQ(mm.name, "mm");
  EXPECT_TRUE(mm.decimal);
  EXPECT_EQ(mm.exponent, -3);
  // 2.01 mm is the double 0.00201, not 2.01 * 1e-3 (which differs in the last bit).
  EXPECT_EQ(mm.toMetres("2.01", 2.01), 0.00201);
  EXPECT_EQ(mm.toMetres("2.01e2", 201.0), 0.201);
  EXPECT_EQ(mm.toPerMetre("0.0099", 0.0099), 9.9);
  const io::LengthUnit in = io::LengthUnit::of("in", "ctx");
  EXPECT_FALSE(in.decimal);
  EXPECT_EQ(in.toMetres("2", 2.0), 2.0 * 0.0254);
  EXPECT_EQ(in.fromMetres(0.0254), 1.0);
  EXPECT_NE(errorOf([] {
              io::LengthUnit::of("MM", "scene.yaml: length_unit");
            }).find("scene.yaml: length_unit: unknown length unit 'MM'"),
            std::string::npos);
}

TEST(LengthUnit, ParseDecimalIsStrict) {
  double v = 0.0;
  EXPECT_EQ(io::parseDecimal("+1.5", v), std::errc());
  EXPECT_EQ(v, 1.5);
  EXPECT_EQ(io::parseDecimal("", v), std::errc::invalid_argument);
  EXPECT_EQ(io::parseDecimal("1.5mm", v), std::errc::invalid_argument);
  EXPECT_EQ(io::parseDecimal("+-1", v), std::errc::invalid_argument);
  EXPECT_EQ(io::parseDecimal("1e999", v), std::errc::result_out_of_range);
  EXPECT_EQ(io::shiftDecimal("93.5", 93.5, -3), 0.0935);
  EXPECT_EQ(io::formatNumber(1e-6), "1e-06");
}

TEST(Csv, TablesSkipCommentsAndBlankLinesAndCountLines) {
  const io::CsvTable t =
      io::parseCsv("\xEF\xBB\xBF# comment\n a , b \r\n\n1,2\n  # another\n3, 4\n", "t.csv");
  ASSERT_EQ(t.header, (std::vector<std::string>{"a", "b"}));
  ASSERT_EQ(t.rows.size(), 2u);
  EXPECT_EQ(t.lines, (std::vector<int>{4, 6}));
  EXPECT_EQ(t.column("b"), 1);
  EXPECT_EQ(t.column("c"), -1);
  EXPECT_EQ(io::csvNumber(t, 1, 1), 4.0);
  EXPECT_EQ(t.where(1), "t.csv: line 6");
  EXPECT_EQ(io::splitCsvLine("a,,b,"), (std::vector<std::string>{"a", "", "b", ""}));
}

TEST(Csv, RefusalsNameTheFileLineAndColumn) {
  EXPECT_EQ(errorOf([] { io::parseCsv("a,b\n1,2,3\n", "t.csv"); }),
            "t.csv: line 2: expected 2 comma-separated values, got 3");
  EXPECT_EQ(errorOf([] { io::parseCsv("# nothing\n", "t.csv"); }),
            "t.csv: expected a CSV header line, got an empty file");
  const io::CsvTable t = io::parseCsv("a,b\nx,\ninf,1\n", "t.csv");
  EXPECT_EQ(errorOf([&] { io::csvNumber(t, 0, 0); }),
            "t.csv: line 2: a: expected a number, got 'x'");
  EXPECT_EQ(errorOf([&] { io::csvNumber(t, 0, 1); }),
            "t.csv: line 2: b: expected a number, got an empty entry");
  EXPECT_EQ(errorOf([&] { io::csvNumber(t, 1, 0); }),
            "t.csv: line 3: a: expected a finite number, got 'inf'");
  EXPECT_EQ(errorOf([&] { io::requireCsvColumn(t, "c"); }),
            "t.csv: header: expected a column 'c', got none");
  const std::string missing = (fs::path(::testing::TempDir()) / "cannula_no_such.csv").string();
  EXPECT_NE(errorOf([&] { io::readCsv(missing); }).find(missing + ": cannot open the data file"),
            std::string::npos);
}

TEST(IkTargets, RowsAreTargetsOrErrorsAndTheHeaderIsChecked) {
  const std::string path = writeTemp(
      "targets.csv", "x,y,z,dx,dy,dz\n10,0,150,0,0,2\n1,abc,3,0,0,1\n1,2,3\n1,2,3,0,0,0\n");
  const std::vector<io::IkTargetRow> rows =
      io::readIkTargets(path, io::LengthUnit::of("mm", "ctx"));
  ASSERT_EQ(rows.size(), 4u);
  ASSERT_TRUE(rows[0].target.has_value());
  EXPECT_EQ(rows[0].row, 1);
  EXPECT_EQ(rows[0].line, 2);
  EXPECT_EQ(rows[0].target->position, Eigen::Vector3d(0.01, 0.0, 0.15));
  ASSERT_TRUE(rows[0].target->direction.has_value());
  EXPECT_EQ(*rows[0].target->direction, Eigen::Vector3d(0, 0, 1));
  EXPECT_FALSE(rows[1].target.has_value());
  EXPECT_EQ(rows[1].error, path + ": row 2 (line 3), column 2 (y): expected a number, got 'abc'");
  EXPECT_EQ(rows[2].error, path + ": row 3 (line 4): expected 6 columns (x,y,z,dx,dy,dz), got 3");
  EXPECT_EQ(rows[3].error, path +
                               ": row 4 (line 5), columns 4-6 (dx,dy,dz): expected a non-zero "
                               "direction, got 0,0,0");
  const std::string bad = writeTemp("bad_header.csv", "x,y\n1,2\n");
  EXPECT_EQ(errorOf([&] { io::readIkTargets(bad, io::LengthUnit::of("mm", "ctx")); }),
            "--targets: " + bad +
                " line 1: expected the header 'x,y,z' or 'x,y,z,dx,dy,dz', got "
                "'x,y'");
  const std::string empty = writeTemp("empty.csv", "# only a comment\n");
  EXPECT_NE(errorOf([&] {
              io::readIkTargets(empty, io::LengthUnit::of("mm", "ctx"), "--t");
            }).find("--t: " + empty + ": no header line"),
            std::string::npos);
  // A header and no row: refused (it read as "0 of 0 rows converged", a success).
  const std::string header_only = writeTemp("header_only.csv", "x,y,z\n# nothing yet\n");
  EXPECT_EQ(
      errorOf([&] { io::readIkTargets(header_only, io::LengthUnit::of("mm", "ctx")); }),
      "--targets: " + header_only + ": no target rows after the header (expected at least one)");
  EXPECT_FALSE(io::normalisedDirection(Eigen::Vector3d::Zero()).has_value());
  EXPECT_EQ(*io::normalisedDirection(Eigen::Vector3d(0, 1e300, 0)), Eigen::Vector3d(0, 1, 0));
}

}  // namespace
}  // namespace cannula::test

// Tests of the robot-description loader (cannula::io): the shipped robot files, unit
// conversion, and every way a description is refused.

#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <limits>
#include <ostream>
#include <stdexcept>
#include <string>
#include <vector>

#include "cannula/constants.hpp"
#include "cannula/error.hpp"
#include "cannula/io/robot_file.hpp"
#include "cannula/kinematics/robot_model.hpp"

namespace {

using cannula::Error;
using cannula::io::lengthUnitOf;
using cannula::io::loadRobot;
using cannula::io::metresPerUnit;
using cannula::io::parseRobotSpec;
using cannula::kinematics::RobotModel;
using cannula::kinematics::RobotSpec;
using cannula::kinematics::TorsionModel;
using cannula::kinematics::TubeSpec;

using cannula::kPi;

std::string robotPath(const std::string& file) {
  return std::string(CANNULA_SOURCE_DIR) + "/environments/robots/" + file;
}

/// A valid two-tube description in mm; the refusal cases edit it. Every line that a case
/// replaces occurs exactly once.
const char* const kBase = R"(name: test-robot
length_unit: mm
torsion: transmission
tubes:
  - name: tube
    outer_diameter: 2.39
    inner_diameter: 2.01
    youngs_modulus: 58.0e9
    poisson_ratio: 0.35
    sections:
      - {length: 93.5, curvature: 0.0}
      - {length: 92.3, curvature: 0.0099}
  - name: wire
    outer_diameter: 1.6
    inner_diameter: 0.0
    youngs_modulus: 60e9
    shear_modulus: 21.5e9
    rotation_limits_deg: [-1080, 1080]
    sections:
      - {length: 218.5, curvature: 0.0}
      - {length: 85.0, curvature: 0.0138}
)";

/// `text` with `from`, which must occur exactly once, replaced by `to`. Throws
/// std::logic_error otherwise (a broken test case, not a loader failure).
std::string replaced(std::string text, const std::string& from, const std::string& to) {
  const std::size_t at = text.find(from);
  if (at == std::string::npos || text.find(from, at + 1) != std::string::npos) {
    throw std::logic_error("test case: '" + from + "' does not occur exactly once in:\n" + text);
  }
  return text.replace(at, from.size(), to);
}

/// kBase with `from` (which must occur exactly once) replaced by `to`.
std::string edited(const std::string& from, const std::string& to) {
  return replaced(kBase, from, to);
}

/// Passes when `f` throws cannula::Error whose message starts with "<source>: <path>: " (or
/// "<source>: " when path is empty) and contains `problem`.
template <class F>
::testing::AssertionResult throwsError(F f, const std::string& source, const std::string& path,
                                       const std::string& problem) {
  try {
    f();
  } catch (const Error& e) {
    const std::string message = e.what();
    const std::string prefix = path.empty() ? source + ": " : source + ": " + path + ": ";
    if (message.rfind(prefix, 0) != 0) {
      return ::testing::AssertionFailure()
             << "message does not start with \"" << prefix << "\": \"" << message << "\"";
    }
    if (message.find(problem) == std::string::npos) {
      return ::testing::AssertionFailure()
             << "message does not contain \"" << problem << "\": \"" << message << "\"";
    }
    return ::testing::AssertionSuccess();
  } catch (const std::exception& e) {
    return ::testing::AssertionFailure()
           << "threw something other than cannula::Error: " << e.what();
  }
  return ::testing::AssertionFailure() << "did not throw";
}

::testing::AssertionResult refuses(const std::string& yaml, const std::string& path,
                                   const std::string& problem) {
  return throwsError([&] { parseRobotSpec(yaml, "test.yaml"); }, "test.yaml", path, problem);
}

std::string errorMessage(const std::string& yaml) {
  try {
    parseRobotSpec(yaml, "robots/x.yaml");
  } catch (const Error& e) {
    return e.what();
  }
  return "(no error)";
}

/// A file under the test temp directory, removed at the end of the test.
class TempFile {
 public:
  explicit TempFile(const std::string& contents) {
    const auto* info = ::testing::UnitTest::GetInstance()->current_test_info();
    path_ = (std::filesystem::path(::testing::TempDir()) /
             ("cannula_robot_file_" + std::string(info->name()) + ".yaml"))
                .string();
    std::ofstream(path_) << contents;
  }
  ~TempFile() { std::remove(path_.c_str()); }
  TempFile(const TempFile&) = delete;
  TempFile& operator=(const TempFile&) = delete;
  const std::string& path() const { return path_; }

 private:
  std::string path_;
};

void expectSameTube(const TubeSpec& a, const TubeSpec& b) {
  EXPECT_EQ(a.name, b.name);
  EXPECT_EQ(a.outer_diameter, b.outer_diameter);
  EXPECT_EQ(a.inner_diameter, b.inner_diameter);
  EXPECT_EQ(a.youngs_modulus, b.youngs_modulus);
  EXPECT_EQ(a.shear_modulus, b.shear_modulus);
  EXPECT_EQ(a.transmission_length, b.transmission_length);
  EXPECT_EQ(a.rotation_min, b.rotation_min);
  EXPECT_EQ(a.rotation_max, b.rotation_max);
  ASSERT_EQ(a.sections.size(), b.sections.size());
  for (std::size_t k = 0; k < a.sections.size(); ++k) {
    EXPECT_EQ(a.sections[k].length, b.sections[k].length) << "section " << k;
    EXPECT_EQ(a.sections[k].curvature, b.sections[k].curvature) << "section " << k;
  }
}

// --- the shipped robot files ---------------------------------------------------------------

TEST(RobotFile, SeedPrototypeLoadsWithSiValues) {
  const RobotModel robot = loadRobot(robotPath("seed_prototype.yaml"));
  EXPECT_EQ(robot.name(), "seed-prototype");
  EXPECT_EQ(robot.torsion(), TorsionModel::Transmission);
  ASSERT_EQ(robot.tubeCount(), 2);

  const TubeSpec& tube = robot.tube(0).spec;
  EXPECT_EQ(tube.name, "tube");
  // Decimal units convert exactly: the same double as the number written in metres.
  EXPECT_EQ(tube.outer_diameter, 2.39e-3);
  EXPECT_EQ(tube.inner_diameter, 2.01e-3);
  EXPECT_EQ(tube.youngs_modulus, 58e9);
  EXPECT_DOUBLE_EQ(tube.shear_modulus, 58e9 / 2.7);
  ASSERT_EQ(tube.sections.size(), 2u);
  EXPECT_EQ(tube.sections[0].length, 93.5e-3);
  EXPECT_EQ(tube.sections[0].curvature, 0.0);
  EXPECT_EQ(tube.sections[1].length, 92.3e-3);
  EXPECT_EQ(tube.sections[1].curvature, 9.9);
  EXPECT_FALSE(tube.transmission_length.has_value());
  EXPECT_DOUBLE_EQ(tube.rotation_min, -6.0 * kPi);
  EXPECT_DOUBLE_EQ(tube.rotation_max, 6.0 * kPi);
  EXPECT_DOUBLE_EQ(robot.tube(0).length, 185.8e-3);
  EXPECT_EQ(robot.tube(0).transmission_length, 93.5e-3);  // the straight section

  const TubeSpec& wire = robot.tube(1).spec;
  EXPECT_EQ(wire.name, "wire");
  EXPECT_EQ(wire.outer_diameter, 1.6e-3);
  EXPECT_EQ(wire.inner_diameter, 0.0);
  EXPECT_EQ(wire.youngs_modulus, 58e9);
  EXPECT_DOUBLE_EQ(wire.shear_modulus, 58e9 / 2.7);
  ASSERT_EQ(wire.sections.size(), 2u);
  EXPECT_EQ(wire.sections[0].length, 218.5e-3);
  EXPECT_EQ(wire.sections[0].curvature, 0.0);
  EXPECT_EQ(wire.sections[1].length, 85e-3);
  EXPECT_EQ(wire.sections[1].curvature, 13.8);
  EXPECT_DOUBLE_EQ(wire.rotation_min, -6.0 * kPi);
  EXPECT_DOUBLE_EQ(wire.rotation_max, 6.0 * kPi);
  EXPECT_DOUBLE_EQ(robot.tube(1).length, 303.5e-3);
  EXPECT_EQ(robot.tube(1).transmission_length, 218.5e-3);

  // Bending stiffness from the SI values: E pi / 64 (OD^4 - ID^4).
  EXPECT_DOUBLE_EQ(robot.tube(1).bending_stiffness, 58e9 * kPi / 64.0 * std::pow(1.6e-3, 4));
}

TEST(RobotFile, ThreeTubeLoadsAndNests) {
  const RobotModel robot = loadRobot(robotPath("three_tube.yaml"));
  EXPECT_EQ(robot.name(), "three-tube");
  ASSERT_EQ(robot.tubeCount(), 3);
  EXPECT_EQ(robot.tube(0).spec.name, "outer");
  EXPECT_EQ(robot.tube(1).spec.name, "middle");
  EXPECT_EQ(robot.tube(2).spec.name, "inner");
  const double curvatures[] = {8.0, 12.0, 20.0};
  const double lengths[] = {160e-3, 240e-3, 310e-3};
  for (int i = 0; i < 3; ++i) {
    const auto& t = robot.tube(i);
    EXPECT_EQ(t.spec.sections.back().curvature, curvatures[i]) << "tube " << i;
    EXPECT_DOUBLE_EQ(t.length, lengths[i]) << "tube " << i;
    if (i > 0) {
      EXPECT_LE(t.spec.outer_diameter, robot.tube(i - 1).spec.inner_diameter) << "tube " << i;
      EXPECT_GE(t.length, robot.tube(i - 1).length) << "tube " << i;
    }
  }
}

TEST(RobotFile, AModelRebuiltFromItsSpecIsTheSameModel) {
  // RobotModel(spec()) gives every derived constant bit for bit, for each torsion model, with
  // a transmission given or defaulted and rotation limits bounded or not.
  for (const char* name : {"seed_prototype.yaml", "seed_prototype_cosserat.yaml", "three_tube.yaml",
                           "bronchial.yaml"}) {
    const RobotModel robot = loadRobot(robotPath(name));
    const RobotModel copy(robot.spec());
    EXPECT_EQ(copy.name(), robot.name()) << name;
    EXPECT_EQ(copy.torsion(), robot.torsion()) << name;
    EXPECT_EQ(copy.cosserat().steps_per_radian, robot.cosserat().steps_per_radian) << name;
    EXPECT_EQ(copy.cosserat().max_step, robot.cosserat().max_step) << name;
    ASSERT_EQ(copy.tubeCount(), robot.tubeCount()) << name;
    for (int i = 0; i < robot.tubeCount(); ++i) {
      const auto& a = robot.tube(i);
      const auto& b = copy.tube(i);
      EXPECT_EQ(a.spec.name, b.spec.name);
      EXPECT_EQ(a.length, b.length) << name << " tube " << i;
      EXPECT_EQ(a.bending_stiffness, b.bending_stiffness) << name << " tube " << i;
      EXPECT_EQ(a.torsional_stiffness, b.torsional_stiffness) << name << " tube " << i;
      EXPECT_EQ(a.transmission_length, b.transmission_length) << name << " tube " << i;
      EXPECT_EQ(a.transmission_stiffness, b.transmission_stiffness) << name << " tube " << i;
      EXPECT_EQ(a.boundaries, b.boundaries) << name << " tube " << i;
      EXPECT_EQ(a.spec.rotation_min, b.spec.rotation_min) << name << " tube " << i;
      EXPECT_EQ(a.spec.rotation_max, b.spec.rotation_max) << name << " tube " << i;
      EXPECT_EQ(a.spec.transmission_length.has_value(), b.spec.transmission_length.has_value());
    }
  }
}

TEST(RobotFile, HeaderExampleParses) {
  // The example in robot_file.hpp's file comment, verbatim apart from the indentation.
  const RobotSpec spec = parseRobotSpec(R"(
name: seed-prototype
length_unit: mm              # m | cm | mm | um | in
torsion: transmission        # transmission | rigid
tubes:                       # outermost first
  - name: tube
    outer_diameter: 2.39
    inner_diameter: 2.01     # 0 for a solid wire
    youngs_modulus: 58.0e9   # Pa
    poisson_ratio: 0.35      # or shear_modulus (Pa); exactly one of the two
    transmission_length: 93.5  # optional; default: length before the first curved section
    rotation_limits_deg: [-720, 720]  # optional; default unbounded
    sections:                # proximal to distal
      - {length: 93.5, curvature: 0.0}
      - {length: 92.3, curvature: 0.0099}
)");
  ASSERT_EQ(spec.tubes.size(), 1u);
  EXPECT_EQ(spec.tubes[0].transmission_length, 93.5e-3);
  EXPECT_DOUBLE_EQ(spec.tubes[0].rotation_min, -4.0 * kPi);
  EXPECT_DOUBLE_EQ(spec.tubes[0].rotation_max, 4.0 * kPi);
}

// --- values and units ----------------------------------------------------------------------

TEST(RobotFile, MetresPerUnit) {
  EXPECT_EQ(metresPerUnit("m", "ctx"), 1.0);
  EXPECT_EQ(metresPerUnit("cm", "ctx"), 0.01);
  EXPECT_EQ(metresPerUnit("mm", "ctx"), 0.001);
  EXPECT_EQ(metresPerUnit("um", "ctx"), 1e-6);
  EXPECT_EQ(metresPerUnit("in", "ctx"), 0.0254);
  EXPECT_TRUE(throwsError([] { metresPerUnit("MM", "scene.yaml: unit"); }, "scene.yaml", "unit",
                          "unknown length unit 'MM'"));
  EXPECT_TRUE(throwsError([] { metresPerUnit("", "ctx"); }, "ctx", "", "unknown length unit"));
}

TEST(RobotFile, SameRobotInMetresAndMillimetresGivesIdenticalSpecs) {
  const RobotSpec mm = parseRobotSpec(kBase);
  const RobotSpec m = parseRobotSpec(R"(name: test-robot
length_unit: m
torsion: transmission
tubes:
  - name: tube
    outer_diameter: 0.00239
    inner_diameter: 2.01e-3
    youngs_modulus: 58.0e9
    poisson_ratio: 0.35
    sections:
      - {length: 0.0935, curvature: 0}
      - {length: 0.0923, curvature: 9.9}
  - name: wire
    outer_diameter: 0.0016
    inner_diameter: 0
    youngs_modulus: 60e9
    shear_modulus: 21.5e9
    rotation_limits_deg: [-1080, 1080]
    sections:
      - {length: 0.2185, curvature: 0.0}
      - {length: 85e-3, curvature: 13.8}
)");
  EXPECT_EQ(mm.name, m.name);
  EXPECT_EQ(mm.torsion, m.torsion);
  ASSERT_EQ(mm.tubes.size(), 2u);
  ASSERT_EQ(m.tubes.size(), 2u);
  for (std::size_t i = 0; i < 2; ++i) {
    SCOPED_TRACE("tube " + std::to_string(i));
    expectSameTube(mm.tubes[i], m.tubes[i]);
  }
}

TEST(RobotFile, EveryDecimalUnitGivesIdenticalSpecs) {
  const std::string robot = R"(name: r
length_unit: UNIT
torsion: transmission
tubes:
  - name: t
    outer_diameter: OD
    inner_diameter: ID
    youngs_modulus: 5.8e+10
    poisson_ratio: 0.35
    transmission_length: TL
    sections:
      - {length: L, curvature: K}
)";
  struct Written {
    const char *unit, *od, *id, *tl, *length, *curvature;
  };
  const Written forms[] = {
      {"m", "0.00201", "0.0015", "0.0935", "0.1", "9.9"},
      {"cm", "0.201", "0.15", "9.35", "10", "0.099"},
      {"mm", "2.01", "1.5", "93.5", "100", "0.0099"},
      {"um", "2010", "1.5e3", "93500", "1e5", "9.9e-6"},
  };
  std::vector<RobotSpec> specs;
  for (const Written& w : forms) {
    std::string text = robot;
    const std::pair<std::string, std::string> substitutions[] = {
        {"UNIT", w.unit},
        {"OD", w.od},
        {"ID", w.id},
        {"TL", w.tl},
        {"L,", std::string(w.length) + ","},
        {"K}", std::string(w.curvature) + "}"}};
    for (const auto& [key, value] : substitutions) text.replace(text.find(key), key.size(), value);
    specs.push_back(parseRobotSpec(text));
  }
  EXPECT_EQ(specs[0].tubes[0].outer_diameter, 2.01e-3);
  for (std::size_t j = 1; j < specs.size(); ++j) {
    SCOPED_TRACE(forms[j].unit);
    expectSameTube(specs[0].tubes[0], specs[j].tubes[0]);
  }
}

TEST(RobotFile, InchesConvertByTheFactor) {
  const RobotSpec spec = parseRobotSpec(R"(name: r
length_unit: in
torsion: rigid
tubes:
  - name: t
    outer_diameter: 0.1
    inner_diameter: 0.05
    youngs_modulus: 58e9
    shear_modulus: 21e9
    sections:
      - {length: 4, curvature: 0.25}
)");
  EXPECT_DOUBLE_EQ(spec.tubes[0].outer_diameter, 2.54e-3);
  EXPECT_DOUBLE_EQ(spec.tubes[0].inner_diameter, 1.27e-3);
  EXPECT_DOUBLE_EQ(spec.tubes[0].sections[0].length, 0.1016);
  EXPECT_DOUBLE_EQ(spec.tubes[0].sections[0].curvature, 0.25 / 0.0254);
}

TEST(RobotFile, ShearModulusAndRigidTorsion) {
  // Rigid torsion needs no transmission, so a tube may be curved from its proximal end.
  const RobotSpec spec = parseRobotSpec(replaced(edited("torsion: transmission", "torsion: rigid"),
                                                 "{length: 93.5, curvature: 0.0}",
                                                 "{length: 93.5, curvature: -0.001}"));
  EXPECT_EQ(spec.torsion, TorsionModel::Rigid);
  EXPECT_EQ(spec.tubes[0].sections[0].curvature, -1.0);
  EXPECT_EQ(spec.tubes[1].shear_modulus, 21.5e9);
  EXPECT_EQ(spec.tubes[1].youngs_modulus, 60e9);
  EXPECT_DOUBLE_EQ(spec.tubes[1].rotation_min, -6.0 * kPi);
  EXPECT_EQ(spec.tubes[0].rotation_min, -std::numeric_limits<double>::infinity());
  EXPECT_EQ(spec.tubes[0].rotation_max, std::numeric_limits<double>::infinity());
  EXPECT_NO_THROW(RobotModel{spec});
}

TEST(RobotFile, AcceptsEqualLengthsAndTouchingDiameters) {
  // An inner tube exactly as long as the outer one, whose OD equals the outer ID.
  std::string text = edited("outer_diameter: 1.6", "outer_diameter: 2.01");
  text = replaced(text, "{length: 218.5,", "{length: 93.5,");
  text = replaced(text, "{length: 85.0,", "{length: 92.3,");
  const RobotSpec spec = parseRobotSpec(text);
  EXPECT_NO_THROW(RobotModel{spec});
}

// --- refusals: every message is "<source>: <key path>: <problem>" ---------------------------

struct Refusal {
  const char* test_name;
  std::string yaml;
  const char* path;
  const char* problem;
};

void PrintTo(const Refusal& r, std::ostream* os) { *os << r.test_name; }

class Refuses : public ::testing::TestWithParam<Refusal> {};

TEST_P(Refuses, WithKeyPathAndProblem) {
  EXPECT_TRUE(refuses(GetParam().yaml, GetParam().path, GetParam().problem));
}

std::string tubeWith(const std::string& extra_lines,
                     const std::string& sections = "      - {length: 10, curvature: 0}\n") {
  return "name: r\nlength_unit: mm\ntorsion: transmission\ntubes:\n  - name: t\n"
         "    outer_diameter: 2\n    inner_diameter: 1\n    youngs_modulus: 58e9\n" +
         extra_lines + "    sections:\n" + sections;
}

std::string manyTubes(int n) {
  std::string text = "name: r\nlength_unit: mm\ntorsion: rigid\ntubes:\n";
  for (int i = 0; i < n; ++i) {
    const std::string od = std::to_string(20 - 2 * i), id = std::to_string(19 - 2 * i);
    text +=
        "  - {name: t" + std::to_string(i) + ", outer_diameter: " + od + ", inner_diameter: " + id +
        ", youngs_modulus: 1e9, poisson_ratio: 0.3, sections: [{length: " + std::to_string(10 + i) +
        ", curvature: 0}]}\n";
  }
  return text;
}

std::vector<Refusal> refusals() {
  return {
      // Unknown keys.
      {"UnknownTopLevelKey", std::string(kBase) + "colour: red\n", "colour", "unknown key"},
      {"UnknownTubeKey",
       edited("    poisson_ratio: 0.35\n", "    poisson_ratio: 0.35\n    stiff: 3\n"),
       "tubes[0].stiff", "unknown key"},
      {"UnknownSectionKey",
       edited("{length: 85.0, curvature: 0.0138}", "{length: 85.0, curvature: 0.0138, twist: 1}"),
       "tubes[1].sections[1].twist", "unknown key"},
      {"MisspelledKey", edited("outer_diameter: 1.6", "outer_diametre: 1.6"),
       "tubes[1].outer_diametre", "unknown key"},
      {"DuplicateKey",
       edited("    youngs_modulus: 60e9\n", "    youngs_modulus: 60e9\n    youngs_modulus: 1e9\n"),
       "tubes[1].youngs_modulus", "duplicate key"},
      // Sizes beyond any concentric-tube robot (bounded before anything is computed).
      {"HugeSectionLength",
       edited("{length: 92.3, curvature: 0.0099}", "{length: 1e200, curvature: 0}"),
       "tubes[0].sections[1].length", "at most 5000 mm"},
      {"HugeTubeLength",
       edited("{length: 93.5, curvature: 0.0}",
              "{length: 4999, curvature: 0.0}\n      - {length: 4999, curvature: 0.0}"),
       "tubes[0].sections", "at most 5000 mm in all"},
      {"HugeDiameter", edited("outer_diameter: 2.39", "outer_diameter: 1e6"),
       "tubes[0].outer_diameter", "at most 50 mm"},
      {"HugeCurvature", edited("curvature: 0.0138", "curvature: 1e9"),
       "tubes[1].sections[1].curvature", "at most 10 1/mm"},
      {"HugeModulus", edited("youngs_modulus: 60e9", "youngs_modulus: 1e300"),
       "tubes[1].youngs_modulus", "at most"},
      // Missing keys.
      {"MissingName", edited("name: test-robot\n", ""), "name", "missing"},
      {"MissingLengthUnit", edited("length_unit: mm\n", ""), "length_unit", "missing"},
      {"MissingTorsion", edited("torsion: transmission\n", ""), "torsion", "missing"},
      {"MissingTubes", "name: r\nlength_unit: mm\ntorsion: rigid\n", "tubes", "missing"},
      {"MissingTubeName",
       edited("  - name: wire\n    outer_diameter: 1.6\n", "  - outer_diameter: 1.6\n"),
       "tubes[1].name", "missing"},
      {"MissingOuterDiameter", edited("    outer_diameter: 2.39\n", ""), "tubes[0].outer_diameter",
       "missing"},
      {"MissingInnerDiameter", edited("    inner_diameter: 0.0\n", ""), "tubes[1].inner_diameter",
       "missing"},
      {"MissingYoungsModulus", edited("    youngs_modulus: 60e9\n", ""), "tubes[1].youngs_modulus",
       "missing"},
      {"MissingSections",
       replaced(tubeWith("    poisson_ratio: 0.3\n"),
                "    sections:\n      - {length: 10, curvature: 0}\n", ""),
       "tubes[0].sections", "missing"},
      {"MissingSectionLength", edited("{length: 92.3, curvature: 0.0099}", "{curvature: 0.0099}"),
       "tubes[0].sections[1].length", "missing"},
      {"MissingSectionCurvature", edited("{length: 92.3, curvature: 0.0099}", "{length: 92.3}"),
       "tubes[0].sections[1].curvature", "missing"},
      // Wrong YAML types.
      {"StringForNumber", edited("outer_diameter: 2.39", "outer_diameter: wide"),
       "tubes[0].outer_diameter", "expected a number, got 'wide'"},
      {"QuotedNumber", edited("outer_diameter: 2.39", "outer_diameter: \"2.39\""),
       "tubes[0].outer_diameter", "quoted string"},
      {"MapForNumber", edited("youngs_modulus: 58.0e9", "youngs_modulus: {value: 58, unit: GPa}"),
       "tubes[0].youngs_modulus", "got a map"},
      {"SequenceForNumber",
       edited("{length: 93.5, curvature: 0.0}", "{length: [93.5], curvature: 0.0}"),
       "tubes[0].sections[0].length", "got a sequence"},
      {"EmptyValueForNumber", edited("inner_diameter: 2.01", "inner_diameter:"),
       "tubes[0].inner_diameter", "got no value"},
      {"NumberWithTrailingText", edited("outer_diameter: 2.39", "outer_diameter: 2.39mm"),
       "tubes[0].outer_diameter", "expected a number, got '2.39mm'"},
      // A long text is quoted by its start (a CSV file given as a robot file was quoted whole).
      {"LongTextForNumber",
       edited("outer_diameter: 2.39", "outer_diameter: " + std::string(500, 'x')),
       "tubes[0].outer_diameter",
       "expected a number, got 'xxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxx...' (a text of 500 "
       "bytes)"},
      // ... and cut before a character of several bytes, not inside it (39 x, then a 2-byte e).
      {"LongTextCutAtACharacter",
       edited("outer_diameter: 2.39",
              "outer_diameter: " + std::string(39, 'x') + "\xc3\xa9" + std::string(100, 'y')),
       "tubes[0].outer_diameter",
       "expected a number, got 'xxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxx...' (a text of 141 "
       "bytes)"},
      {"BooleanForNumber", edited("poisson_ratio: 0.35", "poisson_ratio: true"),
       "tubes[0].poisson_ratio", "expected a number"},
      {"ScalarForTubes", "name: r\nlength_unit: mm\ntorsion: rigid\ntubes: 3\n", "tubes",
       "expected a non-empty sequence"},
      {"MapForTubes", "name: r\nlength_unit: mm\ntorsion: rigid\ntubes: {name: t}\n", "tubes",
       "got a map"},
      {"EmptyTubes", "name: r\nlength_unit: mm\ntorsion: rigid\ntubes: []\n", "tubes",
       "empty sequence"},
      {"ScalarForTube", "name: r\nlength_unit: mm\ntorsion: rigid\ntubes:\n  - 3\n", "tubes[0]",
       "expected a map"},
      {"ScalarForSections", tubeWith("    poisson_ratio: 0.3\n", "      10\n"), "tubes[0].sections",
       "expected a non-empty sequence"},
      {"EmptySections", tubeWith("    poisson_ratio: 0.3\n", "      []\n"), "tubes[0].sections",
       "empty sequence"},
      {"ScalarForSection", tubeWith("    poisson_ratio: 0.3\n", "      - 10\n"),
       "tubes[0].sections[0]", "expected a map"},
      {"SequenceForName", edited("name: test-robot", "name: [a, b]"), "name",
       "expected a string, got a sequence"},
      {"EmptyName", edited("name: test-robot", "name: \"\""), "name", "empty"},
      {"MapForTubeName", edited("  - name: wire", "  - name: {first: w}"), "tubes[1].name",
       "expected a string"},
      {"ComplexKey", std::string(kBase) + "[a, b]: 1\n", "", "expected key names"},
      // Not finite.
      {"NaN", edited("youngs_modulus: 58.0e9", "youngs_modulus: .nan"), "tubes[0].youngs_modulus",
       "finite"},
      {"Infinity", edited("curvature: 0.0138", "curvature: .inf"), "tubes[1].sections[1].curvature",
       "finite"},
      {"NegativeInfinity", edited("curvature: 0.0138", "curvature: -.Inf"),
       "tubes[1].sections[1].curvature", "finite"},
      {"Overflow", edited("outer_diameter: 2.39", "outer_diameter: 1e400"),
       "tubes[0].outer_diameter", "finite"},
      {"InfiniteRotationLimit", edited("[-1080, 1080]", "[-.inf, 1080]"),
       "tubes[1].rotation_limits_deg[0]", "finite"},
      // Unknown names.
      {"UnknownUnit", edited("length_unit: mm", "length_unit: furlong"), "length_unit",
       "unknown length unit 'furlong'"},
      {"UnitIsCaseSensitive", edited("length_unit: mm", "length_unit: MM"), "length_unit",
       "unknown length unit"},
      {"UnknownTorsion", edited("torsion: transmission", "torsion: elastic"), "torsion",
       "unknown torsion model 'elastic'"},
      // Poisson ratio and shear modulus.
      {"BothPoissonAndShear",
       edited("    poisson_ratio: 0.35\n", "    poisson_ratio: 0.35\n    shear_modulus: 21e9\n"),
       "tubes[0]", "exactly one of poisson_ratio and shear_modulus, got both"},
      {"NeitherPoissonNorShear", edited("    shear_modulus: 21.5e9\n", ""), "tubes[1]",
       "got neither"},
      {"PoissonTooLarge", edited("poisson_ratio: 0.35", "poisson_ratio: 0.6"),
       "tubes[0].poisson_ratio", "(-1, 0.5], got 0.6"},
      {"PoissonMinusOne", edited("poisson_ratio: 0.35", "poisson_ratio: -1"),
       "tubes[0].poisson_ratio", "(-1, 0.5], got -1"},
      // Non-positive values.
      {"ZeroOuterDiameter", edited("outer_diameter: 2.39", "outer_diameter: 0"),
       "tubes[0].outer_diameter", "expected a positive number, got 0"},
      {"NegativeOuterDiameter", edited("outer_diameter: 2.39", "outer_diameter: -2.39"),
       "tubes[0].outer_diameter", "positive"},
      {"NegativeInnerDiameter", edited("inner_diameter: 0.0", "inner_diameter: -0.1"),
       "tubes[1].inner_diameter", ">= 0"},
      {"ZeroSectionLength", edited("{length: 92.3,", "{length: 0,"), "tubes[0].sections[1].length",
       "positive"},
      {"NegativeSectionLength", edited("{length: 92.3,", "{length: -92.3,"),
       "tubes[0].sections[1].length", "positive"},
      {"NegativeYoungsModulus", edited("youngs_modulus: 60e9", "youngs_modulus: -60e9"),
       "tubes[1].youngs_modulus", "positive"},
      {"ZeroShearModulus", edited("shear_modulus: 21.5e9", "shear_modulus: 0"),
       "tubes[1].shear_modulus", "positive"},
      {"ZeroTransmissionLength", tubeWith("    poisson_ratio: 0.3\n    transmission_length: 0\n"),
       "tubes[0].transmission_length", "positive"},
      // Geometry.
      {"InnerDiameterNotSmallerThanOuter", edited("inner_diameter: 2.01", "inner_diameter: 2.39"),
       "tubes[0].inner_diameter", "smaller than outer_diameter (2.39), got 2.39"},
      {"InnerTubeDoesNotFit", edited("outer_diameter: 1.6", "outer_diameter: 2.1"),
       "tubes[1].outer_diameter", "does not fit inside tube 'tube' (ID 2.01 mm)"},
      {"InnerTubeShorter", edited("{length: 218.5,", "{length: 50,"), "tubes[1].sections",
       "shorter than tube 'tube'"},
      {"CurvedFromProximalEndWithoutTransmission",
       edited("{length: 93.5, curvature: 0.0}", "{length: 93.5, curvature: 0.001}"),
       "tubes[0].transmission_length", "curved from its proximal end"},
      {"CosseratTransmissionShorterThanTheStraightPart",
       replaced(edited("torsion: transmission", "torsion: cosserat"), "poisson_ratio: 0.35\n",
                "poisson_ratio: 0.35\n    transmission_length: 50\n"),
       "tubes[0].transmission_length",
       "expected at least the straight sections before the tube's first curve (93.5 mm) under "
       "the Cosserat model (the transmission ends where the curve begins), got 50"},
      // The Cosserat settings' upper bounds (RobotModel's), by the file's keys and in its unit.
      {"CosseratStepsPerRadianAboveTheBound",
       edited("torsion: transmission", "torsion: cosserat\ncosserat: {steps_per_radian: 1e9}"),
       "cosserat.steps_per_radian", "expected 1 to 10000, got 1e9"},
      // The longest tube is the wire, 218.5 + 85 = 303.5 mm.
      {"CosseratMaxStepBelowTheBound",
       edited("torsion: transmission", "torsion: cosserat\ncosserat: {max_step: 1e-4}"),
       "cosserat.max_step",
       "expected at least 0.003035 mm (100000 steps over the longest tube, 303.5 mm), got 1e-4 "
       "mm"},
      {"DuplicateTubeName", edited("  - name: wire", "  - name: tube"), "tubes[1].name",
       "duplicate tube name 'tube'"},
      {"TooManyTubes", manyTubes(cannula::kinematics::kMaxTubes + 1), "tubes", "at most 8 tubes"},
      // Rotation limits.
      {"RotationLimitsNotASequence", edited("[-1080, 1080]", "1080"),
       "tubes[1].rotation_limits_deg", "expected a sequence [min, max]"},
      {"RotationLimitsWrongSize", edited("[-1080, 1080]", "[-1080, 0, 1080]"),
       "tubes[1].rotation_limits_deg", "expected 2 numbers"},
      {"RotationLimitsReversed", edited("[-1080, 1080]", "[1080, -1080]"),
       "tubes[1].rotation_limits_deg", "min <= max"},
      {"RotationLimitNotANumber", edited("[-1080, 1080]", "[-1080, lots]"),
       "tubes[1].rotation_limits_deg[1]", "expected a number"},
      // Every state is turned from rest (rotation 0): a range without 0 has no state.
      {"RotationLimitsWithoutZero", edited("[-1080, 1080]", "[10, 350]"),
       "tubes[1].rotation_limits_deg",
       "contains 0 (the untwisted rest every state is turned "
       "from), got [10, 350]"},
      {"RotationLimitsBelowZero", edited("[-1080, 1080]", "[-90, -0.5]"),
       "tubes[1].rotation_limits_deg", "got [-90, -0.5]"},
      // The document as a whole.
      {"SyntaxError", "name: r\ntubes: [1, 2\nlength_unit: mm\n", "", "YAML syntax error"},
      {"TopLevelSequence", "- name: r\n", "", "at the top level, got a sequence"},
      {"TopLevelScalar", "just text\n", "", "at the top level"},
      {"EmptyDocument", "", "", "empty document"},
      {"OnlyComments", "# nothing here\n", "", "empty document"},
      {"TwoDocuments", std::string(kBase) + "---\n" + kBase, "", "one YAML document, got 2"},
  };
}

INSTANTIATE_TEST_SUITE_P(RobotFile, Refuses, ::testing::ValuesIn(refusals()),
                         [](const ::testing::TestParamInfo<Refusal>& info) {
                           return std::string(info.param.test_name);
                         });

TEST(RobotFile, BaseDescriptionIsValid) {
  // The refusal cases above only prove something if the description they edit is valid.
  EXPECT_NO_THROW(RobotModel{parseRobotSpec(kBase)});
  EXPECT_NO_THROW(parseRobotSpec(tubeWith("    poisson_ratio: 0.3\n")));
  EXPECT_NO_THROW(parseRobotSpec(manyTubes(cannula::kinematics::kMaxTubes)));
}

TEST(RobotFile, MessagesNameTheValueInTheFileUnit) {
  EXPECT_EQ(errorMessage(edited("inner_diameter: 0.0", "inner_diameter: 2.5")),
            "robots/x.yaml: tubes[1].inner_diameter: expected a number smaller than "
            "outer_diameter (1.6), got 2.5");
  EXPECT_EQ(errorMessage(edited("outer_diameter: 1.6", "outer_diameter: 2.5")),
            "robots/x.yaml: tubes[1].outer_diameter: tube 'wire' (OD 2.5 mm) does not fit inside "
            "tube 'tube' (ID 2.01 mm)");
  EXPECT_EQ(errorMessage(edited("{length: 218.5,", "{length: 50,")),
            "robots/x.yaml: tubes[1].sections: tube 'wire' (length 135 mm) is shorter than tube "
            "'tube' around it (length 185.8 mm); an inner tube must be at least as long as the "
            "tube around it");
}

TEST(RobotFile, SyntaxErrorNamesTheLine) {
  const std::string message = errorMessage("name: r\nlength_unit: mm\ntubes: [1, 2\ntorsion: x\n");
  EXPECT_NE(message.find("robots/x.yaml: line "), std::string::npos) << message;
  EXPECT_NE(message.find("syntax error"), std::string::npos) << message;
}

TEST(RobotFile, DefaultSourceName) {
  EXPECT_TRUE(throwsError([] { parseRobotSpec("[]"); }, "<robot>", "", "top level"));
}

// --- loadRobot -----------------------------------------------------------------------------

TEST(RobotFile, LoadRobotNamesTheFileInParseErrors) {
  const TempFile file(edited("outer_diameter: 1.6", "outer_diameter: 2.5"));
  EXPECT_TRUE(throwsError([&] { loadRobot(file.path()); }, file.path(), "tubes[1].outer_diameter",
                          "does not fit inside"));
}

TEST(RobotFile, LoadRobotNamesTheFileInSyntaxErrors) {
  const TempFile file("name: [\n");
  EXPECT_TRUE(throwsError([&] { loadRobot(file.path()); }, file.path(), "", "line"));
}

TEST(RobotFile, LoadRobotReadsAValidFile) {
  const TempFile file(kBase);
  const RobotModel robot = loadRobot(file.path());
  EXPECT_EQ(robot.name(), "test-robot");
  EXPECT_EQ(robot.tubeCount(), 2);
}

TEST(RobotFile, LoadRobotRefusesAMissingFile) {
  const std::string path = robotPath("no_such_robot.yaml");
  EXPECT_TRUE(throwsError([&] { loadRobot(path); }, path, "", "cannot open"));
  EXPECT_TRUE(throwsError([&] { loadRobot(path); }, path, "", "No such file"));
}

TEST(RobotFile, LoadRobotRefusesADirectory) {
  const std::string path = robotPath("");
  EXPECT_TRUE(throwsError([&] { loadRobot(path); }, path, "", "directory"));
}

// --- lengthUnitOf --------------------------------------------------------------------------

TEST(RobotFile, LengthUnitOfReadsTheUnit) {
  EXPECT_EQ(lengthUnitOf(robotPath("seed_prototype.yaml")), "mm");
  const TempFile file("length_unit: in\n");  // the rest of the description is not needed
  EXPECT_EQ(lengthUnitOf(file.path()), "in");
}

TEST(RobotFile, LengthUnitOfRefusesAMissingKey) {
  const TempFile file("name: r\n");
  EXPECT_TRUE(
      throwsError([&] { lengthUnitOf(file.path()); }, file.path(), "length_unit", "missing"));
}

TEST(RobotFile, LengthUnitOfRefusesAnUnknownUnit) {
  const TempFile file("length_unit: furlong\n");
  EXPECT_TRUE(throwsError([&] { lengthUnitOf(file.path()); }, file.path(), "length_unit",
                          "unknown length unit 'furlong'"));
}

TEST(RobotFile, LengthUnitOfRefusesAMissingFile) {
  const std::string path = robotPath("no_such_robot.yaml");
  EXPECT_TRUE(throwsError([&] { lengthUnitOf(path); }, path, "", "cannot open"));
}

}  // namespace

// Hostile inputs for every parser of outside input (the libFuzzer targets of fuzz/ and what
// they found): robot files, scenes, meshes (assimp), trajectory files and the calibration CSV
// files. Each must be refused with a cannula::Error whose message names the file and the
// problem; nothing may crash, hang, leak or throw another exception type.

#include <gtest/gtest.h>
#include <unistd.h>

#include <filesystem>
#include <fstream>
#include <functional>
#include <string>
#include <vector>

#include "cannula/calibration/measurement_files.hpp"
#include "cannula/environment/mesh.hpp"
#include "cannula/environment/scene.hpp"
#include "cannula/error.hpp"
#include "cannula/io/robot_file.hpp"
#include "cannula/planning/trajectory.hpp"

namespace {

namespace fs = std::filesystem;
using cannula::Error;

class FuzzRegression : public ::testing::Test {
 protected:
  void SetUp() override {
    const auto* info = ::testing::UnitTest::GetInstance()->current_test_info();
    dir_ = fs::temp_directory_path() /
           (std::string("cannula_fuzzreg_") + std::to_string(::getpid()) + "_" + info->name());
    fs::remove_all(dir_);
    fs::create_directories(dir_);
  }
  void TearDown() override {
    std::error_code ec;
    fs::remove_all(dir_, ec);
  }

  std::string write(const std::string& name, const std::string& bytes) const {
    const fs::path p = dir_ / name;
    std::ofstream(p, std::ios::binary) << bytes;
    return p.string();
  }

  /// Expects `f` to throw cannula::Error whose message contains `path` and `problem` (one of
  /// its '|'-separated alternatives).
  static void expectRefused(const std::string& path, const std::string& problem,
                            const std::function<void()>& f) {
    try {
      f();
      ADD_FAILURE() << path << ": accepted, expected a refusal naming '" << problem << "'";
    } catch (const Error& e) {
      const std::string what = e.what();
      EXPECT_NE(what.find(path), std::string::npos) << what;
      // The problem must be named apart from the path (a file called "empty.yaml" must not
      // satisfy "empty").
      std::string rest = what;
      for (std::size_t at = rest.find(path); at != std::string::npos; at = rest.find(path))
        rest.erase(at, path.size());
      bool named = false;
      std::size_t from = 0;
      while (!named) {
        const std::size_t bar = problem.find('|', from);
        named = rest.find(problem.substr(from, bar - from)) != std::string::npos;
        if (bar == std::string::npos) break;
        from = bar + 1;
      }
      EXPECT_TRUE(named) << "expected '" << problem << "' in: " << what;
    }
  }

  fs::path dir_;
};

std::string sourceFile(const std::string& relative) {
  std::ifstream in(std::string(CANNULA_SOURCE_DIR) + "/" + relative, std::ios::binary);
  return std::string(std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>());
}

const std::string kBinaryGarbage =
    std::string("\x00\xff\xfe\x01\x7f\x80\x9c[{\x00\x12", 11) + std::string(200, '\xa5');

// --- robot files -------------------------------------------------------------------------------

TEST_F(FuzzRegression, RobotFileHostileInputs) {
  using cannula::io::loadRobot;
  const std::string good = sourceFile("environments/robots/three_tube.yaml");
  ASSERT_FALSE(good.empty());
  struct Case {
    std::string name, text, problem;
  };
  const std::vector<Case> cases = {
      {"empty.yaml", "", "empty"},
      {"truncated.yaml", good.substr(0, good.find("sections:") + 30), "tubes[0]"},
      {"unterminated.yaml", "name: x\ntubes: [{outer_diameter: 2.39, sections: [", "YAML"},
      {"nan.yaml", std::string(good).replace(good.find("2.39"), 4, ".nan"), "finite"},
      {"huge.yaml", std::string(good).replace(good.find("2.39"), 4, "1e999"), "range"},
      {"binary.yaml", kBinaryGarbage, "YAML syntax error|expected a map of robot keys"},
  };
  for (const Case& c : cases) {
    SCOPED_TRACE(c.name);
    const std::string path = write(c.name, c.text);
    expectRefused(path, c.problem, [&] { (void)loadRobot(path); });
  }
}

// fuzz_robot_file finding 1 (a timeout): a file starting with ',' followed by NUL bytes.
// yaml-cpp 0.7's YAML::LoadAll never returns on a stray top-level ',' (its parser reports
// empty documents forever, and LoadAll collects them until memory runs out). The loader now
// counts documents with a bounded loop and refuses the file.
TEST_F(FuzzRegression, StrayCommaDoesNotHangTheRobotLoader) {
  const std::string path =
      std::string(CANNULA_SOURCE_DIR) + "/tests/data/fuzz/robot_loadall_hang.yaml";
  ASSERT_TRUE(fs::is_regular_file(path));
  expectRefused(path, "one YAML document", [&] { (void)cannula::io::loadRobot(path); });
  expectRefused(path, "one YAML document", [&] { (void)cannula::io::loadRobotTolerances(path); });
  for (const std::string text : {",", ",\n", "name: x\n,\n"}) {
    SCOPED_TRACE(text);
    expectRefused("<text>", "YAML document|YAML syntax error",
                  [&] { (void)cannula::io::parseRobotSpec(text, "<text>"); });
  }
  // Two documents are still counted as such.
  const std::string good = sourceFile("environments/robots/three_tube.yaml");
  expectRefused("<two>", "one YAML document, got 2",
                [&] { (void)cannula::io::parseRobotSpec(good + "---\n" + good, "<two>"); });
  EXPECT_NO_THROW((void)cannula::io::parseRobotSpec(good, "<one>"));
}

// --- scenes ------------------------------------------------------------------------------------

TEST_F(FuzzRegression, SceneHostileInputs) {
  using cannula::environment::Scene;
  write("robot.yaml", sourceFile("environments/robots/three_tube.yaml"));
  const std::string good =
      "length_unit: mm\nrobot: robot.yaml\nbase_pose: {position: [0, 0, 10], "
      "rotation_rpy_deg: [0, 0, 0]}\nenvironment:\n  - {type: box, size: [10, 10, 10], pose: "
      "{position: [0, 0, 50]}, role: obstacle}\n";
  ASSERT_NO_THROW((void)Scene::load(write("good.yaml", good)));
  struct Case {
    std::string name, text, problem;
  };
  const std::vector<Case> cases = {
      {"empty.yaml", "", "expected a map"},
      {"truncated.yaml", good.substr(0, good.size() - 30), "invalid YAML"},
      {"nan.yaml", std::string(good).replace(good.find("[0, 0, 10]"), 10, "[0, .nan, 10]"),
       "base_pose"},
      {"huge.yaml", std::string(good).replace(good.find("[10, 10, 10]"), 12, "[1e999, 10, 10]"),
       "environment[0]"},
      {"binary.yaml", kBinaryGarbage, "invalid YAML|expected a map"},
      {"robot_is_dir.yaml", std::string(good).replace(good.find("robot.yaml"), 10, "."), "robot"},
  };
  for (const Case& c : cases) {
    SCOPED_TRACE(c.name);
    const std::string path = write(c.name, c.text);
    expectRefused(path, c.problem, [&] { (void)Scene::load(path); });
  }
}

// fuzz_scene finding 1: a pose written `{position: 5 ,[0, 50]}` is a flow map whose second key
// is a sequence. The scene reader asked yaml-cpp for that key's name and its
// YAML::TypedBadConversion escaped Scene::load (std::terminate in the CLI's place of a clear
// refusal). Non-scalar keys are now refused with the key path.
TEST_F(FuzzRegression, SceneKeyThatIsASequenceIsRefused) {
  using cannula::environment::Scene;
  const std::string finding =
      std::string(CANNULA_SOURCE_DIR) + "/tests/data/fuzz/scene_sequence_as_key.yaml";
  ASSERT_TRUE(fs::is_regular_file(finding));
  // The finding refers to robot.yaml next to it: run it from a copy in the temp directory.
  write("robot.yaml", sourceFile("environments/robots/three_tube.yaml"));
  const std::string copy =
      write("finding.yaml", sourceFile("tests/data/fuzz/scene_sequence_as_key.yaml"));
  expectRefused(copy, "environment[0].pose: expected key names", [&] { (void)Scene::load(copy); });
  const std::string head =
      "length_unit: mm\nrobot: robot.yaml\nbase_pose: {position: [0, 0, 10]}\n";
  const std::vector<std::pair<std::string, std::string>> cases = {
      {head + "environment: []\n[1, 2]: 3\n", "the top level: expected key names"},
      {head + "environment: []\n{a: 1}: 3\n", "the top level: expected key names"},
      {"length_unit: mm\nrobot: robot.yaml\nbase_pose: {position: [0, 0, 10], [1]: 2}\n",
       "base_pose: expected key names"},
      {head + "environment:\n  - {type: box, size: [1, 1, 1], role: obstacle, ~: 1}\n",
       "environment[0]: expected key names"},
  };
  for (std::size_t k = 0; k < cases.size(); ++k) {
    SCOPED_TRACE(cases[k].first);
    const std::string path = write("case" + std::to_string(k) + ".yaml", cases[k].first);
    expectRefused(path, cases[k].second, [&] { (void)Scene::load(path); });
  }
}

// fuzz_scene finding 2 (a contract violation): a box entry at position 8.9e22 mm. Its corners
// round together, the box mesh has degenerate triangles, and the refusal named the entry
// ("environment[0]: triangle 0 is degenerate") but not the scene file. It then named both; now
// a box beyond 1 km is refused by the scene reader before any mesh is made, with the limit.
TEST_F(FuzzRegression, DegenerateBoxErrorNamesTheSceneFile) {
  using cannula::environment::Scene;
  write("robot.yaml", sourceFile("environments/robots/three_tube.yaml"));
  const std::string copy =
      write("finding.yaml", sourceFile("tests/data/fuzz/scene_box_far_away.yaml"));
  expectRefused(copy, "environment[0].pose.position: expected a position within 1 km",
                [&] { (void)Scene::load(copy); });
  // The same box at a sane position loads.
  std::string text = sourceFile("tests/data/fuzz/scene_box_far_away.yaml");
  text = text.substr(0, text.find("  - {type: octpee"));
  text.replace(text.find("088888888888888888888888"), 24, "0");
  EXPECT_NO_THROW((void)Scene::load(write("sane.yaml", text))) << text;
}

// --- meshes (assimp) ---------------------------------------------------------------------------

TEST_F(FuzzRegression, MeshHostileInputs) {
  using cannula::environment::loadMesh;
  struct Case {
    std::string name, bytes, problem;
  };
  const std::vector<Case> cases = {
      {"empty.stl", "", "cannot read the mesh: File is empty"},
      {"garbage.stl", kBinaryGarbage, "cannot read the mesh"},
      {"garbage.obj", kBinaryGarbage, "cannot read the mesh"},
      {"garbage.ply", kBinaryGarbage, "cannot read the mesh"},
      {"truncated.ply", "ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\n",
       "without end_header"},
      {"nan.obj", "v 0 0 0\nv nan 0 0\nv 0 1 0\nf 1 2 3\n", "vertex 1 has a non-finite"},
      {"huge.off", "OFF\n3 1 0\n0 0 0\n1e999 0 0\n0 1 0\n3 0 1 2\n", "vertex 1 has a non-finite"},
      {"bad_index.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 99\n", "index out of range"},
  };
  for (const Case& c : cases) {
    SCOPED_TRACE(c.name);
    const std::string path = write(c.name, c.bytes);
    expectRefused(path, c.problem, [&] { (void)loadMesh(path); });
  }
}

// fuzz_mesh finding 1: an OFF file announcing 4 faces whose first face line was overwritten by
// control bytes ("3 \x02\0..."). assimp's OFF importer left a face without indices, and its
// Triangulate step then aborted the process (ai_assert). loadMesh now asks assimp to validate
// the imported scene first, so the file is refused with an error naming it.
TEST_F(FuzzRegression, OffFaceWithoutIndicesIsRefusedNotAborted) {
  const std::string path =
      std::string(CANNULA_SOURCE_DIR) + "/tests/data/fuzz/off_face_without_indices.off";
  ASSERT_TRUE(fs::is_regular_file(path));
  expectRefused(path, "cannot read the mesh", [&] { (void)cannula::environment::loadMesh(path); });
  // The same file with the face repaired loads: the refusal is about that face.
  std::ifstream in(path, std::ios::binary);
  std::string text((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  const std::size_t bad = text.find('\x02');
  ASSERT_NE(bad, std::string::npos);
  // The mutation overwrote "0 2 1\n3 " (the first face and the start of the second): with it
  // back, the file is the tetrahedron of the seed corpus (fuzz/corpus/mesh/tetra.off.bin).
  text.replace(bad, text.find('0', bad) - bad, "0 2 1\n3 ");
  const std::string repaired = write("repaired.off", text);
  cannula::environment::MeshInfo info;
  EXPECT_NO_THROW((void)cannula::environment::loadMesh(repaired, {}, &info)) << text;
  EXPECT_EQ(info.triangles, 4u);
}

// fuzz_mesh finding 2 (a leak in assimp): an ASCII STL whose vertex line reads "vertex 0 0
// dfacet". assimp's STL importer throws on it and leaks the mesh and node it had allocated
// (inside the library, past loadMesh's reach: scripts/lsan.supp documents the suppression).
// What cannula controls: the file is refused with an error naming it.
TEST_F(FuzzRegression, MalformedStlVertexIsRefused) {
  const std::string path =
      std::string(CANNULA_SOURCE_DIR) + "/tests/data/fuzz/stl_malformed_vertex_leak.stl";
  ASSERT_TRUE(fs::is_regular_file(path));
  expectRefused(path, "cannot read the mesh", [&] { (void)cannula::environment::loadMesh(path); });
}

// Found by MeshHostileInputs above (the truncated PLY case), not by the fuzzer: a PLY file
// whose header stops before end_header made assimp 5.2's PLY reader loop forever. loadMesh
// now refuses such a file before handing it to assimp.
TEST_F(FuzzRegression, PlyHeaderWithoutEndHeaderIsRefusedNotHung) {
  for (const std::string text :
       {"ply\nformat ascii 1.0\nelement vertex 3\n", "ply\nformat ascii 1.0\n",
        "ply\r\nformat binary_little_endian 1.0\nelement vertex 3\nproperty float x\n",
        "ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nend_heade"}) {
    SCOPED_TRACE(text);
    const std::string path = write("truncated.ply", text);
    expectRefused(path, "without end_header", [&] { (void)cannula::environment::loadMesh(path); });
  }
  // A complete header is handed to assimp as before (which refuses this one: no faces).
  const std::string path = write(
      "complete.ply", "ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nend_header\n0\n");
  try {
    (void)cannula::environment::loadMesh(path);
    ADD_FAILURE() << "a PLY file without faces was accepted";
  } catch (const Error& e) {
    EXPECT_EQ(std::string(e.what()).find("without end_header"), std::string::npos) << e.what();
  }
}

// fuzz_mesh finding 3: "ply" followed by a NUL instead of a line end (and no end_header) in a
// .ply file: assimp 5.2 reads it as PLY and its header parser never returns. loadMesh now
// requires end_header of every file assimp would read as PLY: named .ply or starting with "ply".
TEST_F(FuzzRegression, PlyMagicWithoutALineEndIsRefusedNotHung) {
  const std::string path =
      std::string(CANNULA_SOURCE_DIR) + "/tests/data/fuzz/ply_nul_after_magic.ply";
  ASSERT_TRUE(fs::is_regular_file(path));
  expectRefused(path, "without end_header", [&] { (void)cannula::environment::loadMesh(path); });
  // The same bytes as .obj are not PLY to assimp: refused by the OBJ reader (no face), not by
  // the PLY check.
  std::ifstream in(path, std::ios::binary);
  const std::string bytes((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  const std::string obj = write("not_ply.obj", "v 0 0 0\n" + bytes);
  try {
    (void)cannula::environment::loadMesh(obj);
    ADD_FAILURE() << "accepted";
  } catch (const Error& e) {
    EXPECT_EQ(std::string(e.what()).find("without end_header"), std::string::npos) << e.what();
  }
}

// --- trajectory files --------------------------------------------------------------------------

TEST_F(FuzzRegression, TrajectoryHostileInputs) {
  using cannula::planning::readTrajectoryJson;
  const std::string good = sourceFile("fuzz/corpus/trajectory/two_tube.json");
  ASSERT_FALSE(good.empty());
  ASSERT_NO_THROW((void)readTrajectoryJson(write("good.json", good)));
  struct Case {
    std::string name, text, problem;
  };
  const std::vector<Case> cases = {
      {"empty.json", "", "JSON"},
      {"truncated.json", good.substr(0, good.size() / 2), "JSON"},
      {"nan.json", std::string(good).replace(good.find("0.9"), 3, "NaN"), "JSON"},
      {"huge.json",
       std::string(good).replace(good.find("\"stability_margin\": 0.9") + 20, 3, "1e999"),
       "JSON|stability_margin"},
      {"binary.json", kBinaryGarbage, "JSON"},
      {"not_object.json", "[1, 2, 3]", "object"},
  };
  for (const Case& c : cases) {
    SCOPED_TRACE(c.name);
    const std::string path = write(c.name, c.text);
    expectRefused(path, c.problem, [&] { (void)readTrajectoryJson(path); });
  }
}

// --- calibration CSV ---------------------------------------------------------------------------

TEST_F(FuzzRegression, CalibrationCsvHostileInputs) {
  const cannula::kinematics::RobotModel seed = cannula::io::loadRobot(
      std::string(CANNULA_SOURCE_DIR) + "/environments/robots/seed_prototype.yaml");
  struct Case {
    std::string name, text, problem;
  };
  const std::vector<Case> snaps = {
      {"empty.csv", "", "empty file"},
      {"truncated.csv", "overlap_mm,angle_deg\n45,250\n51", "line 3"},
      {"nan.csv", "overlap_mm,angle_deg\n45,250\n51,nan\n", "line 3"},
      {"huge.csv", "overlap_mm,angle_deg\n45,250\n1e999,240\n", "line 3"},
      {"binary.csv", kBinaryGarbage, "header"},
  };
  for (const Case& c : snaps) {
    SCOPED_TRACE(c.name);
    const std::string path = write(c.name, c.text);
    expectRefused(path, c.problem, [&] { (void)cannula::calibration::readSnapData(path); });
  }
  const std::string header = "kind,arc_mm,p1_mm,a1_deg,p2_mm,a2_deg,x_mm,y_mm,z_mm\n";
  const std::vector<Case> shape = {
      {"shape_empty.csv", "", "empty file"},
      {"shape_truncated.csv", header + "tip,,-50,0,-150,0,0,0", "line 2"},
      {"shape_nan.csv", header + "tip,,-50,0,-150,0,nan,0,100\n", "line 2"},
      {"shape_huge.csv", header + "tip,,-50,0,-150,1e999,0,0,100\n", "line 2"},
      {"shape_binary.csv", kBinaryGarbage, "header"},
      // A fiducial off the backbone: named by line and field, in mm (was found only by the fit,
      // as "measurement 0: arc length ... got -0.05 m").
      {"shape_arc_negative.csv", header + "fiducial,-50,-50,0,-150,0,0,0,100\n",
       "line 2: arc_mm: expected a point on the backbone, 0 to the tip at"},
      {"shape_arc_beyond.csv", header + "fiducial,1e6,-50,0,-150,0,0,0,100\n", "got 1e+06"},
      // An arc length on a tip or outer_end row was dropped unread: refused, by line and field.
      {"shape_arc_on_tip.csv", header + "tip,120,-50,0,-150,0,0,0,100\n",
       "line 2: arc_mm: expected an empty cell on a row of kind tip"},
      {"shape_arc_on_outer_end.csv",
       header + "fiducial,20,-50,0,-150,0,0,0,100\nouter_end,0,-50,0,-150,0,0,0,100\n",
       "line 3: arc_mm: expected an empty cell on a row of kind outer_end"},
  };
  for (const Case& c : shape) {
    SCOPED_TRACE(c.name);
    const std::string path = write(c.name, c.text);
    expectRefused(path, c.problem, [&] { (void)cannula::calibration::readShapeData(path, seed); });
  }
  const std::vector<Case> registration = {
      {"reg_nan.csv", "base_x_mm,base_y_mm,base_z_mm,x_mm,y_mm,z_mm\n0,0,0,nan,0,0\n", "line 2"},
      {"reg_binary.csv", kBinaryGarbage, "header"},
  };
  for (const Case& c : registration) {
    SCOPED_TRACE(c.name);
    const std::string path = write(c.name, c.text);
    std::vector<Eigen::Vector3d> base, world;
    expectRefused(path, c.problem,
                  [&] { cannula::calibration::readRegistrationData(path, base, world); });
  }
}

}  // namespace

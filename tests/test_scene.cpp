#include <algorithm>
#include <array>
#include <filesystem>
#include <fstream>
#include <iomanip>
#include <sstream>
#include <utility>

#include "cannula/environment/plausibility.hpp"
#include "cannula/environment/primitives.hpp"
#include "cannula/environment/scene.hpp"
#include "cannula/io/robot_file.hpp"
#include "cannula/io/scene_file.hpp"
#include "test_helpers.hpp"

namespace cannula::test {
namespace {

namespace fs = std::filesystem;
using namespace cannula::environment;

std::string readFile(const std::string& path) {
  std::ifstream in(path);
  std::ostringstream text;
  text << in.rdbuf();
  return text.str();
}

class SceneFiles : public ::testing::Test {
 protected:
  void SetUp() override {
    dir = fs::temp_directory_path() /
          ("cannula_scene_" + std::to_string(::testing::UnitTest::GetInstance()->random_seed()) +
           "_" + ::testing::UnitTest::GetInstance()->current_test_info()->name());
    fs::remove_all(dir);
    fs::create_directories(dir);
  }
  void TearDown() override { fs::remove_all(dir); }

  // ASCII STL of a mesh given in metres, written in millimetres.
  std::string writeStl(const std::string& name, const TriangleMesh& m) {
    const fs::path p = dir / name;
    std::ofstream out(p);
    out.precision(17);
    out << "solid t\n";
    for (const auto& t : m.triangles) {
      out << "facet normal 0 0 0\nouter loop\n";
      for (int k : t) {
        const Eigen::Vector3d v = m.vertices[static_cast<std::size_t>(k)] * 1e3;
        out << "vertex " << v.x() << ' ' << v.y() << ' ' << v.z() << '\n';
      }
      out << "endloop\nendfacet\n";
    }
    out << "endsolid t\n";
    return p.string();
  }
  std::string writeScene(const std::string& body) {
    const fs::path p = dir / "scene.yaml";
    std::ofstream(p) << "length_unit: mm\nrobot: " << CANNULA_SOURCE_DIR
                     << "/environments/robots/seed_prototype.yaml\n"
                     << body;
    return p.string();
  }
  void expectRefused(const std::string& body, const std::string& fragment) {
    const std::string path = writeScene(body);
    try {
      Scene::load(path);
      ADD_FAILURE() << "expected a refusal containing '" << fragment << "'";
    } catch (const Error& e) {
      EXPECT_NE(std::string(e.what()).find(fragment), std::string::npos) << e.what();
      EXPECT_NE(std::string(e.what()).find(path), std::string::npos) << e.what();
    }
  }

  fs::path dir;
};

TEST_F(SceneFiles, EmptySceneBuildsNothingAndMakesNoCollisionQuery) {
  const Scene scene = Scene::load(writeScene("base_pose: {position: [1, 2, 3]}\n"));
  EXPECT_TRUE(scene.walls().empty());
  EXPECT_TRUE(scene.baseInsideLumen());
  EXPECT_TRUE(near(scene.worldFromBase().translation(), Eigen::Vector3d(1e-3, 2e-3, 3e-3), 1e-18));
  SceneChecker checker(scene);
  KinematicsData data(scene.robot());
  forwardKinematics(scene.robot(), data, fullOverlap());
  EXPECT_TRUE(checker.valid(data));
  const SceneCheck c = checker.check(data);
  EXPECT_FALSE(c.contact.in_collision);
  EXPECT_EQ(checker.queries(), 0u);
}

TEST_F(SceneFiles, LumenContainsTheBaseAndWallsAreChecked) {
  // A capped cylinder lumen of radius 60 mm around the z axis from z = -50 mm to 150 mm.
  TriangleMesh lumen = cylinderMesh(60e-3, 200e-3, 128, 4, true);
  for (auto& v : lumen.vertices) v.z() -= 50e-3;
  writeStl("lumen.stl", lumen);
  const Scene inside = Scene::load(writeScene(
      "environment:\n  - {type: mesh, file: lumen.stl, length_unit: mm, role: lumen}\n"));
  EXPECT_TRUE(inside.baseInsideLumen());
  SceneChecker checker(inside, 1e-3);
  KinematicsData data(inside.robot());
  forwardKinematics(inside.robot(), data, fullOverlap());  // tip about 42 mm off the axis
  const SceneCheck c = checker.check(data);
  EXPECT_TRUE(c.valid());
  // The tip is the point furthest from the axis: the clearance is the wall's distance from it
  // (between the polygon's apothem and its radius) less the wire's radius, within the capsule
  // error.
  const double apothem = 60e-3 * std::cos(kPi / 128);
  const double rho = data.link_frames.back().translation().head<2>().norm();
  EXPECT_GE(c.contact.clearance, apothem - rho - 0.8e-3 - c.capsule_error - 1e-9);
  EXPECT_LE(c.contact.clearance, 60e-3 - rho - 0.8e-3 + 1e-9);
  EXPECT_NEAR(c.contact.closest_arc_length, 95e-3, 1e-3);
  EXPECT_GT(checker.queries(), 0u);
  // The same lumen shifted so that the base is outside it.
  const Scene outside =
      Scene::load(writeScene("base_pose: {position: [70, 0, 0]}\nenvironment:\n"
                             "  - {type: mesh, file: lumen.stl, length_unit: mm, role: lumen}\n"));
  EXPECT_FALSE(outside.baseInsideLumen());
  SceneChecker out_checker(outside);
  EXPECT_FALSE(out_checker.valid(data));
}

TEST_F(SceneFiles, ASceneRebuiltFromItsSpecChecksAlike) {
  // Scene(spec()) reads the same files and gives the same checks; a scene from withBase or
  // withRobot hands back its own base and robot.
  TriangleMesh lumen = cylinderMesh(60e-3, 200e-3, 128, 4, true);
  for (auto& v : lumen.vertices) v.z() -= 50e-3;
  writeStl("lumen.stl", lumen);
  const Scene scene = Scene::load(
      writeScene("environment:\n  - {type: mesh, file: lumen.stl, length_unit: mm, role: lumen}\n"
                 "  - {type: box, size: [10, 10, 10], pose: {position: [0, 45, 60]}, role: "
                 "obstacle}\n"));
  Eigen::Isometry3d moved = Eigen::Isometry3d::Identity();
  moved.translation() = Eigen::Vector3d(0.0, 0.0, 5e-3);
  const Scene shifted = scene.withBase(moved);
  ASSERT_EQ(shifted.spec().environment.size(), 2u);
  EXPECT_TRUE(shifted.spec().world_from_base.isApprox(moved, 0.0));
  EXPECT_TRUE(scene.spec().world_from_base.isApprox(Eigen::Isometry3d::Identity(), 0.0));
  const Scene copy(shifted.spec());
  EXPECT_EQ(copy.walls().size(), shifted.walls().size());
  EXPECT_EQ(copy.lengthUnit(), shifted.lengthUnit());
  EXPECT_EQ(copy.baseInsideLumen(), shifted.baseInsideLumen());
  for (const Configuration& q : {fullOverlap(), shifted.robot().midConfiguration()}) {
    KinematicsData data(shifted.robot());
    forwardKinematics(shifted.robot(), data, q);
    SceneChecker a(shifted, 1e-3), b(copy, 1e-3);
    const SceneCheck ca = a.check(data), cb = b.check(data);
    EXPECT_EQ(ca.contact.in_collision, cb.contact.in_collision);
    EXPECT_EQ(ca.contact.clearance, cb.contact.clearance);
  }
  const RobotSpec other =
      io::loadRobot(std::string(CANNULA_SOURCE_DIR) + "/environments/robots/three_tube.yaml")
          .spec();
  const Scene swapped = scene.withRobot(std::make_shared<const RobotModel>(other));
  ASSERT_TRUE(swapped.spec().robot.has_value());
  EXPECT_EQ(swapped.spec().robot->name, "three-tube");
  EXPECT_EQ(swapped.spec().robot->tubes.size(), 3u);
}

TEST_F(SceneFiles, DroppedDegenerateTrianglesAreCountedAndReported) {
  // Two zero-area triangles (a repeated vertex) in the lumen: refused without drop_degenerate;
  // with it they are removed, counted, and every command's warnings say so.
  TriangleMesh lumen = cylinderMesh(60e-3, 200e-3, 32, 2, true);
  for (auto& v : lumen.vertices) v.z() -= 50e-3;
  lumen.triangles.push_back({0, 0, 1});
  lumen.triangles.push_back({2, 3, 3});
  writeStl("lumen.stl", lumen);
  EXPECT_THROW(
      Scene::load(writeScene(
          "environment:\n  - {type: mesh, file: lumen.stl, length_unit: mm, role: lumen}\n")),
      Error);
  const Scene scene = Scene::load(writeScene(
      "environment:\n  - {type: mesh, file: lumen.stl, length_unit: mm, role: lumen, "
      "drop_degenerate: true}\n  - {type: box, size: [1, 1, 1], pose: {position: [0, 40, 60]}, "
      "role: obstacle}\n"));
  ASSERT_EQ(scene.degenerateDropped().size(), 2u);
  EXPECT_EQ(scene.degenerateDropped()[0], 2u);
  EXPECT_EQ(scene.degenerateDropped()[1], 0u);
  EXPECT_EQ(scene.walls()[0].mesh().triangles.size(), lumen.triangles.size() - 2);
  const std::vector<std::string> w = sceneWarnings(scene, "mm", 1e-3);
  const auto said = std::count_if(w.begin(), w.end(), [](const std::string& m) {
    return m.find("environment[0]: 2 degenerate triangles (zero area) dropped") !=
           std::string::npos;
  });
  EXPECT_EQ(said, 1) << (w.empty() ? std::string("no warnings") : w.front());
}

TEST_F(SceneFiles, OctreesOutOfScaleWithTheTubesAreWarnedOf) {
  // The same cloud at three voxel edges: 0.5 mm is plausible; 1 um (a file of metres read as
  // mm) is below a tenth of the thinnest tube; 0.5 m (mm read as m) beyond the longest tube.
  std::ofstream(dir / "p.xyz") << "1 0 2\n1.5 0 2\n";
  double thinnest = 1.0, longest = 0.0;
  const RobotModel seed =
      io::loadRobot(std::string(CANNULA_SOURCE_DIR) + "/environments/robots/seed_prototype.yaml");
  for (const kinematics::Tube& t : seed.tubes()) {
    thinnest = std::min(thinnest, t.spec.outer_diameter);
    longest = std::max(longest, t.length);
  }
  ASSERT_GT(0.5e-3, 0.1 * thinnest);
  ASSERT_LT(0.5e-3, longest);
  const auto warnings = [&](const std::string& entry) {
    return sceneWarnings(Scene::load(writeScene("environment:\n  - {type: octree, file: p.xyz, " +
                                                entry + ", role: obstacle}\n")),
                         "mm", 1e-3);
  };
  EXPECT_TRUE(warnings("resolution: 0.5").empty());
  const std::vector<std::string> fine = warnings("resolution: 0.001");
  ASSERT_EQ(fine.size(), 1u);
  EXPECT_NE(fine[0].find("p.xyz (octree 1 of 1): its voxel edge 0.001 mm is below a tenth of the "
                         "thinnest tube's outer diameter"),
            std::string::npos)
      << fine[0];
  EXPECT_NE(fine[0].find("length_unit: m"), std::string::npos) << fine[0];
  const std::vector<std::string> coarse = warnings("resolution: 0.5, length_unit: m");
  ASSERT_EQ(coarse.size(), 1u);
  EXPECT_NE(coarse[0].find("its voxel edge 500 mm is above the robot's longest tube"),
            std::string::npos)
      << coarse[0];
}

TEST_F(SceneFiles, BoxObstacleInTheWayCollides) {
  // The seed at full overlap bends towards +x; a box around its tip.
  const Scene scene = Scene::load(writeScene(
      "environment:\n  - {type: box, size: [10, 10, 10], pose: {position: [42, 0, 80]}, role: "
      "obstacle}\n"));
  SceneChecker checker(scene);
  KinematicsData d(scene.robot());
  forwardKinematics(scene.robot(), d, fullOverlap());
  EXPECT_FALSE(checker.valid(d));
  const SceneCheck c = checker.check(d);
  EXPECT_TRUE(c.contact.in_collision);
  EXPECT_FALSE(c.contact.contacts.empty());
}

TEST_F(SceneFiles, ARobotInsideAClosedObstacleCollides) {
  // A 600 mm cube centred at the base holds the whole seed robot. As a closed obstacle mesh
  // (or a box entry) it is solid: the robot is in collision though it touches no face. With its
  // bottom face removed it is open and only its surface counts; as a lumen it is a wall.
  const TriangleMesh cube = boxMesh(Eigen::Vector3d(0.6, 0.6, 0.6));
  TriangleMesh open = cube;
  open.triangles.erase(std::remove_if(open.triangles.begin(), open.triangles.end(),
                                      [&](const std::array<int, 3>& t) {
                                        for (int k : t)
                                          if (cube.vertices[static_cast<std::size_t>(k)].z() > 0)
                                            return false;
                                        return true;
                                      }),
                       open.triangles.end());
  ASSERT_EQ(open.triangles.size(), 10u);
  writeStl("cube.stl", cube);
  writeStl("open.stl", open);
  const auto check = [&](const std::string& entry) {
    const Scene scene = Scene::load(writeScene("environment:\n  - " + entry + "\n"));
    KinematicsData d(scene.robot());
    forwardKinematics(scene.robot(), d, fullOverlap());
    const Eigen::Vector3d tip = d.link_frames.back().translation();
    EXPECT_LT(tip.cwiseAbs().maxCoeff(), 0.25) << "the robot must lie well inside the cube";
    SceneChecker checker(scene);
    return std::make_pair(checker.valid(d), checker.check(d));
  };
  const auto solid_mesh = check("{type: mesh, file: cube.stl, length_unit: mm, role: obstacle}");
  EXPECT_FALSE(solid_mesh.first);
  EXPECT_TRUE(solid_mesh.second.contact.in_collision);
  EXPECT_FALSE(solid_mesh.second.contact.contacts.empty());
  EXPECT_EQ(solid_mesh.second.contact.clearance, 0.0);
  const auto box = check("{type: box, size: [600, 600, 600], role: obstacle}");
  EXPECT_FALSE(box.first);
  EXPECT_TRUE(box.second.contact.in_collision);
  const auto open_mesh = check("{type: mesh, file: open.stl, length_unit: mm, role: obstacle}");
  EXPECT_TRUE(open_mesh.first);
  EXPECT_FALSE(open_mesh.second.contact.in_collision);
  EXPECT_GT(open_mesh.second.contact.clearance, 0.0);
  const auto lumen = check("{type: mesh, file: cube.stl, length_unit: mm, role: lumen}");
  EXPECT_TRUE(lumen.first);
  EXPECT_FALSE(lumen.second.contact.in_collision);
  // The open cube's clearance is the closed cube's wall clearance (the robot, in z >= 0, is
  // nearer the other faces than the removed bottom one at z = -300 mm): the same number.
  EXPECT_DOUBLE_EQ(open_mesh.second.contact.clearance, lumen.second.contact.clearance);
}

TEST_F(SceneFiles, ABaseInsideASolidBoxIsInvalidHoweverFarTheTubesAreRetracted) {
  // The fully retracted robot has no backbone: its tubes' tips at the base still count, so the
  // state is in collision inside a solid box, and valid with the box beside the base.
  const auto retracted = [](const Scene& scene) {
    const kinematics::RobotModel& model = scene.robot();
    const kinematics::Configuration q =
        model.configurationFromExtensions(kinematics::TubeVector::Zero(model.tubeCount()));
    KinematicsData d(model);
    EXPECT_EQ(forwardKinematics(model, d, q).status, FkStatus::Ok);
    return d;
  };
  for (const auto& [position, inside] :
       {std::pair<const char*, bool>{"[0, 0, 0]", true}, {"[0, 0, -30]", false}}) {
    const Scene scene = Scene::load(writeScene(
        std::string("environment:\n  - {type: box, size: [20, 20, 20], pose: {position: ") +
        position + "}, role: obstacle}\n"));
    const KinematicsData d = retracted(scene);
    ASSERT_TRUE(kinematics::backbonePieces(scene.robot(), d).empty() ||
                d.link_frames.back().translation().norm() < 1e-12);
    SceneChecker checker(scene);
    EXPECT_EQ(checker.valid(d), !inside) << position;
    EXPECT_EQ(checker.check(d).contact.in_collision, inside) << position;
  }
}

TEST_F(SceneFiles, RefusalsNameTheEntry) {
  expectRefused("environment:\n  - {type: mesh, file: nothere.stl, role: obstacle}\n",
                "environment[0].file");
  expectRefused("environment:\n  - {type: sphere, role: obstacle}\n", "unknown type 'sphere'");
  expectRefused("environment:\n  - {type: box, size: [1, 1, 1], role: wall}\n",
                "unknown role 'wall'");
  expectRefused("environment:\n  - {type: octree, file: a.bt, role: obstacle}\n",
                "environment[0].file");
  expectRefused("environment:\n  - {type: box, size: [1, 1], role: obstacle}\n",
                "environment[0].size");
  // Boxes beyond 1 km (the scene's unit is mm here): refused with the limit, not as a degenerate
  // mesh with advice about an option boxes do not have.
  expectRefused("environment:\n  - {type: box, size: [1e300, 1, 1], role: obstacle}\n",
                "environment[0].size: expected edge lengths of at most 1e+06 mm (1 km)");
  expectRefused(
      "environment:\n  - {type: box, size: [1, 1, 1], pose: {position: [0, 0, 2e6]}, role: "
      "obstacle}\n",
      "environment[0].pose.position: expected a position within 1 km");
  // Every pose has the same bound: an octree or mesh transform at 1e300 made every clearance
  // infinite ("no obstacles"); a base 2 km away in a matrix.
  expectRefused(
      "environment:\n  - {type: octree, file: scene.yaml, role: obstacle, transform: {position: "
      "[1e300, 0, 0]}}\n",
      "environment[0].transform.position: expected a position within 1 km");
  expectRefused(
      "environment:\n  - {type: mesh, file: scene.yaml, role: lumen, transform: {position: [0, "
      "-1e7, 0]}}\n",
      "environment[0].transform.position: expected a position within 1 km");
  expectRefused("base_pose: {matrix: [[1,0,0,2e6],[0,1,0,0],[0,0,1,0],[0,0,0,1]]}\n",
                "base_pose.matrix: expected a position within 1 km");
  expectRefused("colour: red\n", "unknown key");
  expectRefused(
      "environment:\n  - {type: mesh, file: scene.yaml, role: lumen, drop_degenerate: maybe}\n",
      "environment[0].drop_degenerate");
  expectRefused("base_pose: {matrix: [[2,0,0,0],[0,1,0,0],[0,0,1,0],[0,0,0,1]]}\n",
                "rigid transform");
  const fs::path bad_robot = dir / "bad_robot.yaml";
  std::ofstream(bad_robot) << "name: x\n";
  const fs::path p = dir / "scene2.yaml";
  std::ofstream(p) << "length_unit: mm\nrobot: bad_robot.yaml\n";
  try {
    Scene::load(p.string());
    ADD_FAILURE();
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("robot: the robot does not load"), std::string::npos)
        << e.what();
  }
}

// The scene reader follows the robot file's strict rules: each of these was accepted before.
TEST_F(SceneFiles, StrictRulesOfTheRobotFileApply) {
  // Duplicate keys (the first or the last value used to win silently).
  expectRefused("length_unit: m\n", "length_unit: duplicate key");
  expectRefused("base_pose: {position: [0, 0, 0], position: [1, 0, 0]}\n",
                "base_pose.position: duplicate key");
  expectRefused("environment:\n  - {type: box, size: [1, 1, 1], size: [2, 2, 2], role: obstacle}\n",
                "environment[0].size: duplicate key");
  // Quoted numbers are strings.
  expectRefused("base_pose: {position: [0, '1', 0]}\n",
                "base_pose.position[1]: expected a number, got the quoted string '1'");
  expectRefused("environment:\n  - {type: box, size: [1, \"1\", 1], role: obstacle}\n",
                "environment[0].size[1]: expected a number, got the quoted string");
  // Non-finite spellings and numbers out of the range of a double.
  expectRefused("base_pose: {position: [0, .inf, 0]}\n", "expected a finite number");
  expectRefused("base_pose: {position: [0, 1e999, 0]}\n", "within the range of a double");
  // A quoted boolean.
  expectRefused(
      "environment:\n  - {type: mesh, file: a.stl, role: lumen, drop_degenerate: 'true'}\n",
      "environment[0].drop_degenerate: expected true or false, got the quoted string");
  // Empty strings.
  expectRefused("environment:\n  - {type: box, size: [1, 1, 1], role: ''}\n",
                "environment[0].role: expected a non-empty string");
  // A missing key is named as such.
  expectRefused("environment:\n  - {type: box, size: [1, 1, 1]}\n",
                "environment[0].role: missing required key");
  // More than one YAML document.
  expectRefused("---\nlength_unit: mm\n", "expected one YAML document, got 2");
  // The unknown key lists the known ones.
  expectRefused(
      "colour: red\n",
      "colour: unknown key (expected one of: length_unit, robot, base_pose, environment)");
}

TEST(SceneSpec, ParsesTheTextWithoutOpeningAFile) {
  const io::SceneSpec spec = io::parseSceneSpec(
      "length_unit: mm\nrobot: robots/r.yaml\nbase_pose: {position: [1, 2, 3]}\n"
      "environment:\n"
      "  - {type: mesh, file: meshes/a.stl, length_unit: m, role: lumen, drop_degenerate: true}\n"
      "  - {type: box, size: [10, 20, 30], pose: {rotation_rpy_deg: [0, 0, 90]}, role: obstacle}\n"
      "  - {type: octree, file: p.xyz, resolution: 0.5, role: obstacle}\n",
      "scenes/s.yaml");
  EXPECT_EQ(spec.source, "scenes/s.yaml");
  EXPECT_EQ(spec.length_unit, "mm");
  EXPECT_EQ(spec.metres_per_unit, 1e-3);
  EXPECT_EQ(spec.robot_file, "scenes/robots/r.yaml");
  EXPECT_FALSE(spec.robot.has_value());
  EXPECT_EQ(spec.world_from_base.translation(), Eigen::Vector3d(1, 2, 3) * 1e-3);
  ASSERT_EQ(spec.environment.size(), 3u);
  const io::SceneEntry& mesh = spec.environment[0];
  EXPECT_EQ(mesh.type, io::SceneEntry::Type::Mesh);
  EXPECT_EQ(mesh.name, "environment[0]");
  EXPECT_EQ(mesh.file, "scenes/meshes/a.stl");
  EXPECT_EQ(mesh.length_unit, "m");
  EXPECT_EQ(mesh.metres_per_unit, 1.0);
  EXPECT_EQ(mesh.role, io::SceneRole::Lumen);
  EXPECT_TRUE(mesh.drop_degenerate);
  const io::SceneEntry& box = spec.environment[1];
  EXPECT_EQ(box.type, io::SceneEntry::Type::Box);
  EXPECT_EQ(box.size, Eigen::Vector3d(10, 20, 30) * 1e-3);
  EXPECT_TRUE(near(box.transform * Eigen::Vector3d::UnitX(), Eigen::Vector3d::UnitY(), 1e-15));
  const io::SceneEntry& octree = spec.environment[2];
  EXPECT_EQ(octree.type, io::SceneEntry::Type::Octree);
  EXPECT_EQ(octree.length_unit, "mm");
  EXPECT_EQ(octree.resolution, 0.5 * 1e-3);
  EXPECT_EQ(octree.role, io::SceneRole::Obstacle);
}

// A rotation whose every entry matters (no zero, no one): Rz(50 deg) Ry(-35 deg) Rx(20 deg).
Eigen::Matrix3d genericRotation() {
  const double d = kPi / 180.0;
  return (Eigen::AngleAxisd(50 * d, Eigen::Vector3d::UnitZ()) *
          Eigen::AngleAxisd(-35 * d, Eigen::Vector3d::UnitY()) *
          Eigen::AngleAxisd(20 * d, Eigen::Vector3d::UnitX()))
      .toRotationMatrix();
}

// "{matrix: [[...], ...]}" of [rotation, translation; 0 0 0 1], every digit written.
std::string matrixPose(const Eigen::Matrix3d& rotation, const Eigen::Vector3d& translation,
                       int precision = 17) {
  std::ostringstream out;
  out.precision(precision);
  if (precision < 17) out << std::fixed;
  out << "{matrix: [";
  for (int r = 0; r < 3; ++r) {
    out << '[';
    for (int c = 0; c < 3; ++c) out << rotation(r, c) << ", ";
    out << translation[r] << "], ";
  }
  out << "[0, 0, 0, 1]]}";
  return out.str();
}

// Matrices within kRigidTransformTolerance of a rigid transform (a task file's, written with 6
// decimals) are accepted and re-orthonormalised, in base_pose and in an entry's pose alike.
TEST(SceneSpec, MatricesWithinTheToleranceAreReOrthonormalised) {
  const Eigen::Vector3d translation(1.5, -2, 3);  // mm
  Eigen::Matrix3d perturbed = genericRotation();
  perturbed(0, 1) += 0.5e-5;
  Eigen::Matrix4d m = Eigen::Matrix4d::Identity();
  m.topLeftCorner<3, 3>() = perturbed;
  const double deviation = io::rigidTransformDeviation(m);
  EXPECT_GT(deviation, 0.4e-5);                        // the case is near the tolerance...
  EXPECT_LE(deviation, io::kRigidTransformTolerance);  // ...and inside it
  const io::SceneSpec spec = io::parseSceneSpec(
      "length_unit: mm\nrobot: r.yaml\nbase_pose: " + matrixPose(perturbed, translation) +
          "\nenvironment:\n  - {type: box, size: [1, 1, 1], pose: " +
          matrixPose(perturbed, translation) + ", role: obstacle}\n",
      "s.yaml");
  for (const Eigen::Isometry3d& t : {spec.world_from_base, spec.environment.at(0).transform}) {
    const Eigen::Matrix3d r = t.linear();
    EXPECT_LE((r.transpose() * r - Eigen::Matrix3d::Identity()).cwiseAbs().maxCoeff(), 1e-12);
    EXPECT_GT(r.determinant(), 0.0);
    EXPECT_LE((r - perturbed).cwiseAbs().maxCoeff(), 1e-5);
    EXPECT_TRUE(near(t.translation(), translation * 1e-3, 1e-18));
    EXPECT_TRUE(t.matrix().row(3).isApprox(Eigen::RowVector4d(0, 0, 0, 1)));
  }
  // The case: a rotation written with 6 decimals.
  const io::SceneSpec rounded =
      io::parseSceneSpec("length_unit: mm\nrobot: r.yaml\nbase_pose: " +
                             matrixPose(genericRotation(), translation, 6) + "\n",
                         "s.yaml");
  EXPECT_LE((rounded.world_from_base.linear() - genericRotation()).cwiseAbs().maxCoeff(), 1e-5);
  // An exact rotation stays what it was (to rounding).
  EXPECT_LE(
      (io::rigidTransformFromMatrix(m.setIdentity(), "m").matrix() - Eigen::Matrix4d::Identity())
          .cwiseAbs()
          .maxCoeff(),
      1e-15);
}

TEST(SceneSpec, MatricesBeyondTheToleranceAreRefusedWithTheDeviation) {
  Eigen::Matrix3d perturbed = genericRotation();
  perturbed(0, 1) += 2e-5;
  Eigen::Matrix4d m = Eigen::Matrix4d::Identity();
  m.topLeftCorner<3, 3>() = perturbed;
  EXPECT_GT(io::rigidTransformDeviation(m), io::kRigidTransformTolerance);
  const std::string pose = matrixPose(perturbed, Eigen::Vector3d(0, 0, 0));
  const auto refusal = [](const std::string& text) {
    try {
      io::parseSceneSpec(text, "s.yaml");
    } catch (const Error& e) {
      return std::string(e.what());
    }
    return std::string("accepted");
  };
  for (const auto& [text, key] :
       {std::pair<std::string, std::string>{"length_unit: mm\nrobot: r.yaml\nbase_pose: " + pose,
                                            "s.yaml: base_pose.matrix: "},
        std::pair<std::string, std::string>{
            "length_unit: mm\nrobot: r.yaml\nenvironment:\n  - {type: box, size: [1, 1, 1], "
            "pose: " +
                pose + ", role: obstacle}\n",
            "s.yaml: environment[0].pose.matrix: "}}) {
    const std::string what = refusal(text);
    EXPECT_NE(what.find(key + "expected a rigid transform"), std::string::npos) << what;
    EXPECT_NE(what.find("above the tolerance 1e-05"), std::string::npos) << what;
    std::ostringstream measured;
    measured << std::setprecision(3) << io::rigidTransformDeviation(m);
    EXPECT_NE(what.find("its deviation (the largest entry of |R^T R - I| and of |last row - [0 0 "
                        "0 1]|) is " +
                        measured.str()),
              std::string::npos)
        << what;
  }
  // A last row off by more than the tolerance, and a reflection.
  EXPECT_NE(refusal("length_unit: mm\nrobot: r.yaml\nbase_pose: {matrix: [[1, 0, 0, 0], [0, 1, 0, "
                    "0], [0, 0, 1, 0], [0, 0, 0.001, 1]]}\n")
                .find("is 0.001, above the tolerance"),
            std::string::npos);
  EXPECT_NE(refusal("length_unit: mm\nrobot: r.yaml\nbase_pose: {matrix: [[-1, 0, 0, 0], [0, 1, 0, "
                    "0], [0, 0, 1, 0], [0, 0, 0, 1]]}\n")
                .find("base_pose.matrix: expected a rigid transform (orthonormal rotation with "
                      "determinant +1, last row 0 0 0 1): the rotation's determinant is -1 (a "
                      "reflection)"),
            std::string::npos);
}

TEST_F(SceneFiles, ASceneBuiltFromASpecInCodeMatchesTheFile) {
  const std::string path = writeScene(
      "base_pose: {position: [0, 0, 5]}\nenvironment:\n"
      "  - {type: box, size: [10, 10, 10], pose: {position: [42, 0, 80]}, role: obstacle}\n");
  const Scene from_file = Scene::load(path);
  io::SceneSpec spec;
  spec.length_unit = "mm";
  spec.metres_per_unit = 1e-3;
  spec.robot = io::parseRobotSpec(
      readFile(std::string(CANNULA_SOURCE_DIR) + "/environments/robots/seed_prototype.yaml"),
      "seed_prototype.yaml");
  spec.world_from_base.translation() = Eigen::Vector3d(0, 0, 5e-3);
  io::SceneEntry box;
  box.type = io::SceneEntry::Type::Box;
  box.name = "environment[0]";
  box.size = Eigen::Vector3d(10e-3, 10e-3, 10e-3);
  box.transform.translation() = Eigen::Vector3d(42e-3, 0, 80e-3);
  spec.environment.push_back(box);
  const Scene from_code(spec);
  EXPECT_EQ(from_code.worldFromBase().matrix(), from_file.worldFromBase().matrix());
  ASSERT_EQ(from_code.walls().size(), 1u);
  EXPECT_EQ(from_code.walls()[0].mesh().vertices, from_file.walls()[0].mesh().vertices);
  EXPECT_EQ(from_code.robot().tubeCount(), from_file.robot().tubeCount());
  // A spec in code is checked too, naming its source.
  spec.source = "code";
  spec.environment[0].role = io::SceneRole::Lumen;
  EXPECT_THROW(
      {
        try {
          Scene{spec};
        } catch (const Error& e) {
          EXPECT_NE(
              std::string(e.what()).find("code: environment[0].role: a box cannot be a lumen"),
              std::string::npos)
              << e.what();
          throw;
        }
      },
      Error);
}

TEST(InsideClosedMesh, AgreesWithTheAnalyticCylinder) {
  const TriangleMesh m = cylinderMesh(10e-3, 50e-3, 64, 3, true);
  std::mt19937_64 rng(5);
  std::uniform_real_distribution<double> u(-15e-3, 15e-3), z(-10e-3, 60e-3);
  const double apothem = 10e-3 * std::cos(kPi / 64);
  int checked = 0;
  for (int k = 0; k < 2000; ++k) {
    const Eigen::Vector3d p(u(rng), u(rng), z(rng));
    const double r = p.head<2>().norm();
    const bool surely_inside = r < apothem - 1e-6 && p.z() > 1e-6 && p.z() < 50e-3 - 1e-6;
    const bool surely_outside = r > 10e-3 + 1e-6 || p.z() < -1e-6 || p.z() > 50e-3 + 1e-6;
    if (!surely_inside && !surely_outside) continue;
    EXPECT_EQ(insideClosedMesh(m, p), surely_inside) << p.transpose();
    ++checked;
  }
  EXPECT_GT(checked, 1500);
}

}  // namespace
}  // namespace cannula::test

// The tubes as closed meshes (environment/tube_mesh.hpp): closed forms for the volume (a
// straight tube: pi r^2 L; a bent one: the same, by Pappus's theorem), watertightness, and the
// files assimp writes read back with the same volume and closedness.
#include <gtest/gtest.h>
#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <set>
#include <sstream>
#include <string>
#include <utility>

#include "cannula/constants.hpp"
#include "cannula/environment/mesh.hpp"
#include "cannula/environment/tube_mesh.hpp"
#include "cannula/error.hpp"
#include "cannula/io/robot_file.hpp"
#include "cannula/kinematics/forward_kinematics.hpp"
#include "cannula/kinematics/stability.hpp"

namespace {

using namespace cannula;
namespace fs = std::filesystem;

/// The enclosed volume of a closed, outward-oriented mesh (divergence theorem), m^3.
double volume(const environment::TriangleMesh& m) {
  double v = 0.0;
  for (const auto& t : m.triangles) {
    const Eigen::Vector3d& a = m.vertices[static_cast<std::size_t>(t[0])];
    const Eigen::Vector3d& b = m.vertices[static_cast<std::size_t>(t[1])];
    const Eigen::Vector3d& c = m.vertices[static_cast<std::size_t>(t[2])];
    v += a.dot(b.cross(c)) / 6.0;
  }
  return v;
}

/// Two tubes (mm): outer 1.8 mm wide, 60 mm long; inner 1.0 mm wide, 100 mm, its last
/// `curved` mm bent with curvature `kappa` (1/mm).
kinematics::RobotModel robot(double curved, double kappa) {
  std::ostringstream y;
  y << "name: test\nlength_unit: mm\ntorsion: transmission\ntubes:\n"
    << "  - {name: outer, outer_diameter: 1.8, inner_diameter: 1.5, youngs_modulus: 58.0e9,"
    << " poisson_ratio: 0.35, rotation_limits_deg: [-180, 180],"
    << " sections: [{length: 60.0, curvature: 0.0}]}\n"
    << "  - {name: inner, outer_diameter: 1.0, inner_diameter: 0.8, youngs_modulus: 58.0e9,"
    << " poisson_ratio: 0.35, rotation_limits_deg: [-180, 180], sections: [";
  if (curved > 0.0)
    y << "{length: " << 100.0 - curved << ", curvature: 0.0}, {length: " << curved
      << ", curvature: " << kappa << "}";
  else
    y << "{length: 100.0, curvature: 0.0}";
  y << "]}\n";
  return kinematics::RobotModel(io::parseRobotSpec(y.str(), "test robot"));
}

/// The shape of `model` at distal ends `ends` (m), rotations zero.
struct Posed {
  kinematics::RobotModel model;
  kinematics::KinematicsData data;
  kinematics::Configuration q;
  Posed(kinematics::RobotModel m, double outer_end, double inner_end)
      : model(std::move(m)), data(model) {
    kinematics::TubeVector ends(2);
    ends << outer_end, inner_end;
    q = model.configurationFromExtensions(ends);
    const kinematics::PathResult rest = kinematics::turnFromRest(model, q);
    data.psi = rest.final_psi;
    data.has_solution = true;
    (void)kinematics::forwardKinematics(model, data, q);
  }
};

fs::path tempDir() {
  const fs::path d = fs::temp_directory_path() /
                     ("cannula_tube_mesh_" + std::to_string(static_cast<long>(::getpid())));
  fs::create_directories(d);
  return d;
}

TEST(TubeMesh, StraightTubesHaveTheCylindersVolumeAndAreClosed) {
  const Posed p(robot(0.0, 0.0), 0.030, 0.070);
  const std::vector<environment::TubeSurface> s =
      environment::tubeSurfaces(p.model, p.data, p.q, Eigen::Isometry3d::Identity());
  ASSERT_EQ(s.size(), 2u);
  EXPECT_EQ(s[0].name, "outer");
  EXPECT_EQ(s[1].name, "inner");
  const double r0 = 0.9e-3, r1 = 0.5e-3;
  // The ring's polygon has the circle's area: the volume is pi r^2 L to rounding.
  EXPECT_NEAR(volume(s[0].mesh), kPi * r0 * r0 * 0.030, 1e-9 * kPi * r0 * r0 * 0.030);
  EXPECT_NEAR(volume(s[1].mesh), kPi * r1 * r1 * 0.070, 1e-9 * kPi * r1 * r1 * 0.070);
  for (const auto& t : s) {
    EXPECT_TRUE(environment::isClosed(t.mesh)) << t.name;
    // Along z from the base to the distal end.
    double lo = 1.0, hi = -1.0;
    for (const Eigen::Vector3d& v : t.mesh.vertices) {
      lo = std::min(lo, v.z());
      hi = std::max(hi, v.z());
    }
    EXPECT_NEAR(lo, 0.0, 1e-12);
    EXPECT_NEAR(hi, t.tube == 0 ? 0.030 : 0.070, 1e-12);
  }
  // A retracted tube (its distal end at the base) has no surface; the frame given moves every
  // vertex.
  const Posed in(robot(0.0, 0.0), 0.0, 0.020);
  Eigen::Isometry3d world = Eigen::Isometry3d::Identity();
  world.translation() = Eigen::Vector3d(0.1, -0.2, 0.3);
  const auto moved = environment::tubeSurfaces(in.model, in.data, in.q, world);
  ASSERT_EQ(moved.size(), 1u);
  EXPECT_EQ(moved[0].name, "inner");
  EXPECT_NEAR(moved[0].mesh.vertices.back().z(), 0.3 + 0.020, 1e-12);  // the distal cap's centre
  EXPECT_NEAR(volume(moved[0].mesh), kPi * r1 * r1 * 0.020, 1e-9);
}

TEST(TubeMesh, ABentTubeKeepsItsVolumeAndStaysClosed) {
  // The inner tube's last 40 mm, past the outer tube's end at 45 mm, bent at 0.02 / mm (radius
  // 50 mm): Pappus gives pi r^2 L; the chords of rings 0.5 mm apart lose (0.5 * 0.02)^2 / 12 ~
  // 1e-5 of it.
  const Posed p(robot(40.0, 0.02), 0.045, 0.085);
  environment::TubeMeshOptions o;
  o.max_spacing = 0.5e-3;
  const auto s = environment::tubeSurfaces(p.model, p.data, p.q, Eigen::Isometry3d::Identity(), o);
  ASSERT_EQ(s.size(), 2u);
  const double r1 = 0.5e-3;
  EXPECT_NEAR(volume(s[1].mesh), kPi * r1 * r1 * 0.085, 1e-3 * kPi * r1 * r1 * 0.085);
  EXPECT_TRUE(environment::isClosed(s[1].mesh));
  // It really bends: the distal cap's centre is off the axis by the arcs' sagitta.
  EXPECT_GT(s[1].mesh.vertices.back().head<2>().norm(), 5e-3);
}

/// The smallest triangle area of `m` (m^2).
double smallestArea(const environment::TriangleMesh& m) {
  double least = 1.0;
  for (const auto& t : m.triangles) {
    const Eigen::Vector3d& a = m.vertices[static_cast<std::size_t>(t[0])];
    const Eigen::Vector3d& b = m.vertices[static_cast<std::size_t>(t[1])];
    const Eigen::Vector3d& c = m.vertices[static_cast<std::size_t>(t[2])];
    least = std::min(least, 0.5 * (b - a).cross(c - a).norm());
  }
  return least;
}

TEST(TubeMesh, NearlyCoincidingTransitionsGiveOneRingNotADegenerateBand) {
  // The outer tube's end and the inner tube's curve start 40 mm behind the inner end: the same
  // arc length written two ways, which rounding puts up to an ulp apart for most of these ends.
  // Two rings there made zero-area triangles, and an STL whose re-read (assimp welds equal
  // positions) has edges shared by six triangles.
  const fs::path dir = tempDir();
  for (int k = 1; k <= 6; ++k) {  // the outer tube (60 mm) from 35 mm out to all of it
    const double outer_end = 0.03 + 0.005 * k;
    SCOPED_TRACE("outer end " + std::to_string(outer_end));
    const Posed p(robot(40.0, 0.02), outer_end, outer_end + 0.04);
    const auto s = environment::tubeSurfaces(p.model, p.data, p.q, Eigen::Isometry3d::Identity());
    for (const auto& t : s) {
      EXPECT_TRUE(environment::isClosed(t.mesh)) << t.name;
      // A ring's triangles at the default 32 segments and 1 mm rings: about 1e-8 m^2.
      EXPECT_GT(smallestArea(t.mesh), 1e-12) << t.name;
    }
    const std::string path = (dir / "robot.stl").string();
    environment::writeTubeMeshes(s, path, 1e-3);
    environment::MeshLoadOptions load;
    load.metres_per_unit = 1e-3;
    EXPECT_TRUE(environment::isClosed(environment::loadMesh(path, load)));
  }
  fs::remove_all(dir);
}

TEST(TubeMesh, StlFacetNormalsAreTheFacetsOutwardNormals) {
  // Binary STL: 80-byte header, a count, then per facet a normal, three vertices and 2 bytes.
  // Each stored normal must be its facet's (by the winding), even with 3 segments per ring
  // (where smooth vertex normals turned a third of them inwards).
  const Posed p(robot(40.0, 0.02), 0.045, 0.085);
  environment::TubeMeshOptions o;
  o.segments = 3;
  const auto s = environment::tubeSurfaces(p.model, p.data, p.q, Eigen::Isometry3d::Identity(), o);
  const fs::path dir = tempDir();
  const std::string path = (dir / "flat.stl").string();
  environment::writeTubeMeshes(s, path, 1e-3);
  std::ifstream in(path, std::ios::binary);
  const std::string bytes((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  std::uint32_t count = 0;
  ASSERT_GE(bytes.size(), 84u);
  std::memcpy(&count, bytes.data() + 80, 4);
  std::size_t expected = 0;
  for (const auto& t : s) expected += t.mesh.triangles.size();
  ASSERT_EQ(count, expected);
  ASSERT_EQ(bytes.size(), 84u + 50u * count);
  double worst = 0.0;
  for (std::uint32_t f = 0; f < count; ++f) {
    float v[12];
    std::memcpy(v, bytes.data() + 84 + 50 * static_cast<std::size_t>(f), sizeof v);
    const Eigen::Vector3d stored(v[0], v[1], v[2]);
    const Eigen::Vector3d a(v[3], v[4], v[5]), b(v[6], v[7], v[8]), c(v[9], v[10], v[11]);
    const Eigen::Vector3d n = (b - a).cross(c - a).normalized();
    worst = std::max(worst, std::acos(std::clamp(stored.normalized().dot(n), -1.0, 1.0)));
  }
  EXPECT_LT(worst, 1e-3) << "the worst stored normal is " << worst << " rad off its facet's";
  fs::remove_all(dir);
}

TEST(TubeMesh, ExportedFilesReadBackClosedWithTheSameVolume) {
  const Posed p(robot(40.0, 0.02), 0.045, 0.085);
  const auto s = environment::tubeSurfaces(p.model, p.data, p.q, Eigen::Isometry3d::Identity());
  double expected = 0.0;
  for (const auto& t : s) expected += volume(t.mesh);
  const fs::path dir = tempDir();
  for (const std::string& extension : environment::tubeMeshExtensions()) {
    const std::string path = (dir / ("robot" + extension)).string();
    environment::writeTubeMeshes(s, path, 1e-3);  // in mm
    environment::MeshLoadOptions load;
    load.metres_per_unit = 1e-3;
    const environment::TriangleMesh back = environment::loadMesh(path, load);
    // assimp welds identical positions: each tube is closed again, their volumes add up.
    EXPECT_TRUE(environment::isClosed(back)) << extension;
    EXPECT_NEAR(volume(back), expected, 1e-5 * expected) << extension;  // float coordinates
  }
  // The PLY keeps each tube's colour per vertex (the palette's first two, as 0-255 bytes).
  std::ifstream ply(dir / "robot.ply");
  const std::string text((std::istreambuf_iterator<char>(ply)), std::istreambuf_iterator<char>());
  EXPECT_NE(text.find("property uchar red"), std::string::npos) << text.substr(0, 400);
  // The glTF names each tube's node after it.
  std::ifstream glb(dir / "robot.glb", std::ios::binary);
  const std::string bytes((std::istreambuf_iterator<char>(glb)), std::istreambuf_iterator<char>());
  EXPECT_NE(bytes.find("\"outer\""), std::string::npos);
  EXPECT_NE(bytes.find("\"inner\""), std::string::npos);
  fs::remove_all(dir);
}

TEST(TubeMesh, RefusesBadRequestsAndLeavesTheFile) {
  const Posed p(robot(0.0, 0.0), 0.030, 0.070);
  const auto s = environment::tubeSurfaces(p.model, p.data, p.q, Eigen::Isometry3d::Identity());
  const fs::path dir = tempDir();
  const auto refused = [&](const std::string& name, const std::vector<environment::TubeSurface>& t,
                           double unit, const std::string& part) {
    const fs::path path = dir / name;
    { std::ofstream(path) << "old"; }
    try {
      environment::writeTubeMeshes(t, path.string(), unit);
      ADD_FAILURE() << name << " written";
    } catch (const Error& e) {
      EXPECT_NE(std::string(e.what()).find(path.string()), std::string::npos) << e.what();
      EXPECT_NE(std::string(e.what()).find(part), std::string::npos) << e.what();
    }
    std::ifstream in(path);
    std::string text;
    in >> text;
    EXPECT_EQ(text, "old") << name;
  };
  refused("robot.vtk", s, 1e-3, "expected a mesh file ending in .stl, .ply, .obj, .glb");
  refused("robot.stl", {}, 1e-3, "no tube is out of the base");
  refused("robot.ply", s, 0.0, "length unit");
  environment::TubeMeshOptions o;
  o.segments = 2;
  EXPECT_THROW(environment::tubeSurfaces(p.model, p.data, p.q, Eigen::Isometry3d::Identity(), o),
               Error);
  o.segments = 32;
  o.max_spacing = 1e-9;  // 1e8 rings: refused before anything is allocated
  try {
    (void)environment::tubeSurfaces(p.model, p.data, p.q, Eigen::Isometry3d::Identity(), o);
    ADD_FAILURE() << "a spacing of 1 nm accepted";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("max_spacing"), std::string::npos) << e.what();
  }
  fs::remove_all(dir);
}

}  // namespace

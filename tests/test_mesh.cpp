/// \file
/// Tests of loadMesh and validateMesh: small STL, OBJ and PLY files written here (a unit cube in
/// millimetres, broken files) are loaded and checked against their known contents; every
/// refusal names the file.

#include <gtest/gtest.h>
#include <unistd.h>

#include <array>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <limits>
#include <random>
#include <string>
#include <utility>
#include <vector>

#include "cannula/environment/mesh.hpp"
#include "cannula/environment/scene.hpp"
#include "cannula/error.hpp"

namespace {

namespace fs = std::filesystem;
using cannula::Error;
using cannula::environment::loadMesh;
using cannula::environment::MeshInfo;
using cannula::environment::MeshLoadOptions;
using cannula::environment::TriangleMesh;
using cannula::environment::validateMesh;

/// A fresh directory under the system's temporary directory, removed at the end of the test.
class MeshFiles : public ::testing::Test {
 protected:
  void SetUp() override {
    std::random_device device;
    dir_ = fs::temp_directory_path() /
           ("cannula_test_mesh_" + std::to_string(::getpid()) + "_" + std::to_string(device()));
    fs::create_directories(dir_);
  }
  void TearDown() override {
    std::error_code ec;
    fs::remove_all(dir_, ec);
  }
  std::string write(const std::string& name, const std::string& text) const {
    const fs::path path = dir_ / name;
    std::ofstream(path) << text;
    return path.string();
  }
  fs::path dir_;
};

/// The unit cube [0, 1]^3: corner v has x = bit 0, y = bit 1, z = bit 2; 12 triangles, outward.
const std::array<std::array<int, 3>, 12> kCubeTriangles = {{{0, 2, 3},
                                                            {0, 3, 1},
                                                            {4, 5, 7},
                                                            {4, 7, 6},
                                                            {0, 1, 5},
                                                            {0, 5, 4},
                                                            {2, 6, 7},
                                                            {2, 7, 3},
                                                            {0, 4, 6},
                                                            {0, 6, 2},
                                                            {1, 3, 7},
                                                            {1, 7, 5}}};

std::array<double, 3> corner(int v) {
  return {double(v & 1), double((v >> 1) & 1), double(v >> 2)};
}

/// ASCII STL: every facet repeats its three vertices (36 in all, unwelded).
std::string cubeStl() {
  std::string s = "solid cube\n";
  for (const auto& t : kCubeTriangles) {
    s += " facet normal 0 0 0\n  outer loop\n";
    for (int v : t) {
      const auto p = corner(v);
      s += "   vertex " + std::to_string(p[0]) + " " + std::to_string(p[1]) + " " +
           std::to_string(p[2]) + "\n";
    }
    s += "  endloop\n endfacet\n";
  }
  return s + "endsolid cube\n";
}

/// OBJ with the six faces as quads (assimp triangulates them).
std::string cubeObj() {
  std::string s = "# unit cube\n";
  for (int v = 0; v < 8; ++v) {
    const auto p = corner(v);
    s += "v " + std::to_string(p[0]) + " " + std::to_string(p[1]) + " " + std::to_string(p[2]) +
         "\n";
  }
  // 1-based indices; quads around each face.
  s += "f 1 3 4 2\nf 5 6 8 7\nf 1 2 6 5\nf 3 7 8 4\nf 1 5 7 3\nf 2 4 8 6\n";
  return s;
}

std::string cubePly() {
  std::string s =
      "ply\nformat ascii 1.0\nelement vertex 8\nproperty float x\nproperty float y\n"
      "property float z\nelement face 6\nproperty list uchar int vertex_indices\nend_header\n";
  for (int v = 0; v < 8; ++v) {
    const auto p = corner(v);
    s += std::to_string(p[0]) + " " + std::to_string(p[1]) + " " + std::to_string(p[2]) + "\n";
  }
  s += "4 0 2 3 1\n4 4 5 7 6\n4 0 1 5 4\n4 2 6 7 3\n4 0 4 6 2\n4 1 3 7 5\n";
  return s;
}

/// Expects `f` to throw cannula::Error whose message contains every one of `parts`.
template <typename F>
void expectError(F f, const std::vector<std::string>& parts) {
  try {
    f();
    ADD_FAILURE() << "expected cannula::Error";
  } catch (const Error& e) {
    for (const auto& part : parts) {
      EXPECT_NE(std::string(e.what()).find(part), std::string::npos)
          << "message \"" << e.what() << "\" lacks \"" << part << "\"";
    }
  }
}

void expectUnitCubeMm(const TriangleMesh& mesh, const MeshInfo& info,
                      const Eigen::Vector3d& offset) {
  EXPECT_EQ(mesh.vertices.size(), 8u);
  EXPECT_EQ(mesh.triangles.size(), 12u);
  EXPECT_EQ(info.vertices, 8u);
  EXPECT_EQ(info.triangles, 12u);
  EXPECT_EQ(info.degenerate_dropped, 0u);
  for (int k = 0; k < 3; ++k) {
    EXPECT_NEAR(info.bounds.min()[k], offset[k], 1e-15) << k;
    EXPECT_NEAR(info.bounds.max()[k], offset[k] + 1e-3, 1e-15) << k;
  }
  // The surface is closed: total area 6 mm^2.
  double area = 0.0;
  for (const auto& t : mesh.triangles) {
    area += 0.5 * (mesh.vertices[t[1]] - mesh.vertices[t[0]])
                      .cross(mesh.vertices[t[2]] - mesh.vertices[t[0]])
                      .norm();
  }
  EXPECT_NEAR(area, 6e-6, 1e-18);
  EXPECT_TRUE(info.closed);  // welded and watertight, facets oriented alike
}

TEST_F(MeshFiles, AsciiStlCubeIsWeldedToEightVertices) {
  const std::string path = write("cube.stl", cubeStl());
  MeshInfo info;
  const TriangleMesh mesh = loadMesh(path, {}, &info);
  expectUnitCubeMm(mesh, info, Eigen::Vector3d::Zero());
}

TEST_F(MeshFiles, ObjQuadsAreTriangulated) {
  const std::string path = write("cube.obj", cubeObj());
  MeshInfo info;
  const TriangleMesh mesh = loadMesh(path, {}, &info);
  expectUnitCubeMm(mesh, info, Eigen::Vector3d::Zero());
}

TEST_F(MeshFiles, AsciiPlyCubeLoads) {
  const std::string path = write("cube.ply", cubePly());
  MeshInfo info;
  const TriangleMesh mesh = loadMesh(path, {}, &info);
  expectUnitCubeMm(mesh, info, Eigen::Vector3d::Zero());
}

TEST_F(MeshFiles, TransformAppliesAfterScaling) {
  const std::string path = write("cube.stl", cubeStl());
  MeshLoadOptions options;
  options.transform = Eigen::Translation3d(1e-3, 2e-3, 3e-3);  // (1, 2, 3) mm
  MeshInfo info;
  const TriangleMesh mesh = loadMesh(path, options, &info);
  expectUnitCubeMm(mesh, info, Eigen::Vector3d(1e-3, 2e-3, 3e-3));

  // A rotation of a quarter turn about z maps x in [0, 1] mm to y in [0, 1] mm.
  options.transform = Eigen::AngleAxisd(M_PI / 2, Eigen::Vector3d::UnitZ());
  loadMesh(path, options, &info);
  EXPECT_NEAR(info.bounds.min().x(), -1e-3, 1e-15);
  EXPECT_NEAR(info.bounds.max().x(), 0.0, 1e-15);
  EXPECT_NEAR(info.bounds.min().y(), 0.0, 1e-15);
  EXPECT_NEAR(info.bounds.max().y(), 1e-3, 1e-15);
}

/// COLLADA with one triangle instanced by two nodes, translated by (10, 0, 0) and (0, 20, 0).
const char* kTwoNodesDae = R"(<?xml version="1.0" encoding="utf-8"?>
<COLLADA xmlns="http://www.collada.org/2005/11/COLLADASchema" version="1.4.1">
  <asset><unit name="meter" meter="1"/><up_axis>Y_UP</up_axis></asset>
  <library_geometries>
    <geometry id="tri"><mesh>
      <source id="pos"><float_array id="pos-a" count="9">0 0 0 1 0 0 0 1 0</float_array>
        <technique_common><accessor source="#pos-a" count="3" stride="3"><param name="X" type="float"/><param name="Y" type="float"/><param name="Z" type="float"/></accessor></technique_common></source>
      <vertices id="v"><input semantic="POSITION" source="#pos"/></vertices>
      <triangles count="1"><input semantic="VERTEX" source="#v" offset="0"/><p>0 1 2</p></triangles>
    </mesh></geometry>
  </library_geometries>
  <library_visual_scenes><visual_scene id="s">
    <node id="a"><matrix>1 0 0 10 0 1 0 0 0 0 1 0 0 0 0 1</matrix><instance_geometry url="#tri"/></node>
    <node id="b"><matrix>1 0 0 0 0 1 0 20 0 0 1 0 0 0 0 1</matrix><instance_geometry url="#tri"/></node>
  </visual_scene></library_visual_scenes>
  <scene><instance_visual_scene url="#s"/></scene>
</COLLADA>
)";

TEST_F(MeshFiles, NodeTransformsApplyAndMeshesMerge) {
  const std::string path = write("nodes.dae", kTwoNodesDae);
  MeshInfo info;
  const TriangleMesh mesh = loadMesh(path, {}, &info);
  EXPECT_EQ(info.triangles, 2u);
  ASSERT_EQ(mesh.vertices.size(), 6u);
  // The unit triangle (mm) at x = 10 mm and at y = 20 mm.
  EXPECT_NEAR(info.bounds.min().x(), 0.0, 1e-15);
  EXPECT_NEAR(info.bounds.max().x(), 11e-3, 1e-15);
  EXPECT_NEAR(info.bounds.min().y(), 0.0, 1e-15);
  EXPECT_NEAR(info.bounds.max().y(), 21e-3, 1e-15);
  int at_ten = 0, at_twenty = 0;
  for (const auto& v : mesh.vertices) {
    at_ten += std::abs(v.x() - 10e-3) < 1e-12 && std::abs(v.y()) < 1e-12;
    at_twenty += std::abs(v.x()) < 1e-12 && std::abs(v.y() - 20e-3) < 1e-12;
  }
  EXPECT_EQ(at_ten, 1);
  EXPECT_EQ(at_twenty, 1);
}

TEST_F(MeshFiles, MetresPerUnitScales) {
  const std::string path = write("cube.obj", cubeObj());
  MeshLoadOptions options;
  options.metres_per_unit = 1.0;
  MeshInfo info;
  loadMesh(path, options, &info);
  EXPECT_NEAR(info.bounds.max().x(), 1.0, 1e-15);
  options.metres_per_unit = 0.0254;  // inches
  loadMesh(path, options, &info);
  EXPECT_NEAR(info.bounds.max().z(), 0.0254, 1e-15);
}

TEST_F(MeshFiles, NonPositiveUnitIsRefused) {
  const std::string path = write("cube.obj", cubeObj());
  for (double unit : {0.0, -1e-3, std::numeric_limits<double>::quiet_NaN()}) {
    MeshLoadOptions options;
    options.metres_per_unit = unit;
    expectError([&] { loadMesh(path, options); }, {path, "metres_per_unit"});
  }
}

TEST_F(MeshFiles, MissingFileIsRefusedWithItsPath) {
  const std::string path = (dir_ / "no_such_airway.stl").string();
  expectError([&] { loadMesh(path); }, {path});
}

TEST_F(MeshFiles, GarbageIsRefusedWithItsPath) {
  const std::string path = write("garbage.stl", "this is not a mesh \x01\x02\x03 at all\n");
  expectError([&] { loadMesh(path); }, {path});
  const std::string unknown = write("garbage.xyz123", "1 2 3\n");
  expectError([&] { loadMesh(unknown); }, {unknown});
}

TEST_F(MeshFiles, PointsAndLinesOnlyAreRefused) {
  const std::string path = write("lines.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\nl 1 2\nl 2 3\n");
  expectError([&] { loadMesh(path); }, {path});
  const std::string points = write("points.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\np 1 2 3\n");
  expectError([&] { loadMesh(points); }, {points});
}

TEST_F(MeshFiles, LinesBesideTrianglesAreSkipped) {
  const std::string path = write("mixed.obj", cubeObj() + "v 5 5 5\nl 1 9\n");
  MeshInfo info;
  const TriangleMesh mesh = loadMesh(path, {}, &info);
  EXPECT_EQ(info.triangles, 12u);
  EXPECT_EQ(info.vertices, 8u);
  EXPECT_NEAR(info.bounds.max().x(), 1e-3, 1e-15);
  EXPECT_EQ(mesh.vertices.size(), 8u);
}

TEST_F(MeshFiles, NanVertexIsRefused) {
  const std::string path = write("nan.obj", "v nan 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n");
  expectError([&] { loadMesh(path); }, {path, "vertex", "non-finite"});
}

TEST_F(MeshFiles, DegenerateTriangleIsRefusedOrDropped) {
  // Triangle 12 (the 13th): three distinct collinear points.
  const std::string path =
      write("degenerate.obj", cubeObj() + "v 2 0 0\nv 3 0 0\nv 4 0 0\nf 9 10 11\n");
  expectError([&] { loadMesh(path); }, {path, "triangle 12 is degenerate", "drop_degenerate"});
  MeshLoadOptions options;
  options.drop_degenerate = true;
  MeshInfo info;
  const TriangleMesh mesh = loadMesh(path, options, &info);
  EXPECT_EQ(info.degenerate_dropped, 1u);
  EXPECT_EQ(info.triangles, 12u);
  EXPECT_EQ(mesh.triangles.size(), 12u);
}

TEST_F(MeshFiles, TriangleWeldedOntoAnEdgeIsDegenerate) {
  // Two corners at the same place: welding makes the triangle repeat a vertex.
  const std::string path = write("welded.obj", cubeObj() + "v 1 1 1\nf 8 9 1\n");
  expectError([&] { loadMesh(path); }, {path, "triangle 12 is degenerate"});
}

TEST(ValidateMesh, RefusesEmptyNonFiniteAndOutOfRange) {
  TriangleMesh empty;
  expectError([&] { validateMesh(empty, "empty-source"); }, {"empty-source", "triangle"});

  TriangleMesh inf;
  inf.vertices = {{0, 0, 0}, {1, 0, 0}, {0, std::numeric_limits<double>::infinity(), 0}};
  inf.triangles = {{0, 1, 2}};
  expectError([&] { validateMesh(inf, "inf-source"); }, {"inf-source", "vertex 2"});

  TriangleMesh range;
  range.vertices = {{0, 0, 0}, {1, 0, 0}, {0, 1, 0}};
  range.triangles = {{0, 1, 3}};
  expectError([&] { validateMesh(range, "range-source"); }, {"range-source", "triangle 0"});
  range.triangles = {{0, -1, 2}};
  expectError([&] { validateMesh(range, "range-source"); }, {"range-source", "triangle 0"});
}

TEST(ValidateMesh, DropsRepeatedIndicesAndTinyAreas) {
  TriangleMesh mesh;
  mesh.vertices = {{0, 0, 0}, {1e-3, 0, 0}, {0, 1e-3, 0}, {2e-3, 1e-20, 0}};
  mesh.triangles = {{0, 1, 2}, {0, 0, 2}, {0, 1, 3}};  // good, repeated index, sliver
  TriangleMesh copy = mesh;
  expectError([&] { validateMesh(copy, "in-memory"); }, {"in-memory", "triangle 1"});
  EXPECT_EQ(validateMesh(mesh, "in-memory", true), 2u);
  ASSERT_EQ(mesh.triangles.size(), 1u);
  EXPECT_EQ(mesh.triangles[0], (std::array<int, 3>{0, 1, 2}));

  // A small but well-shaped triangle (1 um sides) is kept.
  TriangleMesh small;
  small.vertices = {{0, 0, 0}, {1e-6, 0, 0}, {0, 1e-6, 0}};
  small.triangles = {{0, 1, 2}};
  EXPECT_EQ(validateMesh(small, "small"), 0u);
}

TriangleMesh unitCube() {
  TriangleMesh m;
  for (int v = 0; v < 8; ++v) {
    const auto p = corner(v);
    m.vertices.emplace_back(p[0], p[1], p[2]);
  }
  for (const auto& t : kCubeTriangles) m.triangles.push_back(t);
  return m;
}

TEST(MeshTopology, ClosedMeansEveryEdgeTwiceInOppositeDirections) {
  using cannula::environment::isClosed;
  const TriangleMesh cube = unitCube();
  EXPECT_TRUE(isClosed(cube));
  // A face removed: its boundary edges are used once.
  TriangleMesh open = cube;
  open.triangles.resize(10);
  EXPECT_FALSE(isClosed(open));
  // One triangle flipped: watertight but not consistently oriented.
  TriangleMesh flipped = cube;
  std::swap(flipped.triangles[3][1], flipped.triangles[3][2]);
  EXPECT_FALSE(isClosed(flipped));
  // Every triangle flipped: closed again (oriented inwards).
  TriangleMesh inward = cube;
  for (auto& t : inward.triangles) std::swap(t[1], t[2]);
  EXPECT_TRUE(isClosed(inward));
  // A face doubled: those edges are used three or four times.
  TriangleMesh doubled = cube;
  doubled.triangles.push_back(cube.triangles[0]);
  EXPECT_FALSE(isClosed(doubled));
  // Unwelded (facets with their own vertices): no edge is shared by index.
  TriangleMesh unwelded;
  for (const auto& t : cube.triangles) {
    const int base = static_cast<int>(unwelded.vertices.size());
    for (int k : t) unwelded.vertices.push_back(cube.vertices[static_cast<std::size_t>(k)]);
    unwelded.triangles.push_back({base, base + 1, base + 2});
  }
  EXPECT_FALSE(isClosed(unwelded));
  EXPECT_FALSE(isClosed(TriangleMesh{}));
}

TEST(MeshTopology, WindingNumberIsOneInsideAndZeroOutside) {
  using cannula::environment::windingNumber;
  const TriangleMesh cube = unitCube();
  TriangleMesh inward = cube;
  for (auto& t : inward.triangles) std::swap(t[1], t[2]);
  std::mt19937 rng(11);
  std::uniform_real_distribution<double> coord(-1.0, 2.0);
  int inside = 0, outside = 0;
  for (int i = 0; i < 2000; ++i) {
    const Eigen::Vector3d p(coord(rng), coord(rng), coord(rng));
    const bool in = (p.array() > 0.0).all() && (p.array() < 1.0).all();
    const double w = windingNumber(cube, p);
    EXPECT_NEAR(w, in ? 1.0 : 0.0, 1e-12) << p.transpose();
    EXPECT_NEAR(windingNumber(inward, p), -w, 1e-12);
    (in ? inside : outside) += 1;
  }
  EXPECT_GT(inside, 40);  // 1 in 27 of the draws
  EXPECT_GT(outside, 100);
  // Points whose axis-aligned and diagonal rays meet vertices and edges: the centre, a point
  // on the line through two vertices, one level with an edge.
  EXPECT_NEAR(windingNumber(cube, Eigen::Vector3d(0.5, 0.5, 0.5)), 1.0, 1e-12);
  EXPECT_NEAR(windingNumber(cube, Eigen::Vector3d(0.25, 0.25, 0.25)), 1.0, 1e-12);
  EXPECT_NEAR(windingNumber(cube, Eigen::Vector3d(2.0, 2.0, 2.0)), 0.0, 1e-12);
  EXPECT_NEAR(windingNumber(cube, Eigen::Vector3d(0.5, 1.0 - 1e-9, 0.5)), 1.0, 1e-6);
  EXPECT_NEAR(windingNumber(cube, Eigen::Vector3d(1.5, 1.0, 0.0)), 0.0, 1e-12);
  // A triangle naming a vertex the mesh does not have is refused, not read out of bounds.
  TriangleMesh broken = cube;
  broken.triangles[3][1] = 100000000;
  EXPECT_THROW(windingNumber(broken, Eigen::Vector3d(0.5, 0.5, 0.5)), cannula::Error);
  EXPECT_THROW(cannula::environment::insideClosedMesh(broken, Eigen::Vector3d(0.5, 0.5, 0.5)),
               cannula::Error);
  broken.triangles[3][1] = -1;
  EXPECT_THROW(windingNumber(broken, Eigen::Vector3d(0.5, 0.5, 0.5)), cannula::Error);
}

}  // namespace

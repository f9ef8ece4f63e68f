#include <gtest/gtest.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <filesystem>
#include <map>
#include <random>
#include <utility>

#include "cannula/constants.hpp"
#include "cannula/environment/airway_generator.hpp"
#include "cannula/environment/scene.hpp"
#include "cannula/error.hpp"

namespace cannula::test {
namespace {

namespace fs = std::filesystem;
using namespace cannula::environment;

using cannula::kPi;
// The resolutions examples/generate_airways.cpp ships (environments/airways/README.md).
constexpr double kTreeResolution = 1.25e-3;
constexpr double kTubeResolution = 8e-4;

// Every undirected edge and how many triangles use it.
std::map<std::pair<int, int>, int> edgeUse(const TriangleMesh& m) {
  std::map<std::pair<int, int>, int> use;
  for (const auto& t : m.triangles) {
    for (int k = 0; k < 3; ++k) {
      const int a = t[static_cast<std::size_t>(k)], b = t[static_cast<std::size_t>((k + 1) % 3)];
      ++use[{std::min(a, b), std::max(a, b)}];
    }
  }
  return use;
}

double signedVolume(const TriangleMesh& m) {
  double v = 0.0;
  for (const auto& t : m.triangles) {
    v += m.vertices[static_cast<std::size_t>(t[0])].dot(
             m.vertices[static_cast<std::size_t>(t[1])].cross(
                 m.vertices[static_cast<std::size_t>(t[2])])) /
         6.0;
  }
  return v;
}

// Membership of the round cone, independent of the generator's distance formula: the distance
// |p - c(t)| - r(t) is convex in t, minimised by ternary search.
bool insideRoundCone(const AirwaySegment& s, const Eigen::Vector3d& p) {
  auto g = [&](double t) {
    return (p - (s.a + t * (s.b - s.a))).norm() - (s.radius_a + t * (s.radius_b - s.radius_a));
  };
  double lo = 0.0, hi = 1.0;
  for (int i = 0; i < 100; ++i) {
    const double m1 = lo + (hi - lo) / 3.0, m2 = hi - (hi - lo) / 3.0;
    if (g(m1) < g(m2)) {
      hi = m2;
    } else {
      lo = m1;
    }
  }
  return g(0.5 * (lo + hi)) <= 0.0;
}

double monteCarloVolume(const AirwayTree& tree, int samples) {
  Eigen::AlignedBox3d box;
  for (const auto& s : tree.segments) {
    box.extend(s.a - Eigen::Vector3d::Constant(s.radius_a));
    box.extend(s.a + Eigen::Vector3d::Constant(s.radius_a));
    box.extend(s.b - Eigen::Vector3d::Constant(s.radius_b));
    box.extend(s.b + Eigen::Vector3d::Constant(s.radius_b));
  }
  std::mt19937_64 rng(7);
  std::uniform_real_distribution<double> u(0.0, 1.0);
  int hits = 0;
  for (int i = 0; i < samples; ++i) {
    const Eigen::Vector3d p =
        box.min() + Eigen::Vector3d(u(rng), u(rng), u(rng)).cwiseProduct(box.max() - box.min());
    for (const auto& s : tree.segments) {
      const Eigen::Vector3d lo =
          s.a.cwiseMin(s.b) - Eigen::Vector3d::Constant(std::max(s.radius_a, s.radius_b));
      const Eigen::Vector3d hi =
          s.a.cwiseMax(s.b) + Eigen::Vector3d::Constant(std::max(s.radius_a, s.radius_b));
      if ((p.array() < lo.array()).any() || (p.array() > hi.array()).any()) continue;
      if (insideRoundCone(s, p)) {
        ++hits;
        break;
      }
    }
  }
  return box.volume() * hits / samples;
}

void expectWatertight(const TriangleMesh& mesh) {
  std::size_t bad = 0;
  for (const auto& [edge, count] : edgeUse(mesh)) bad += count == 2 ? 0 : 1;
  EXPECT_EQ(bad, 0u) << "edges not shared by exactly two triangles";
  TriangleMesh copy = mesh;
  EXPECT_EQ(validateMesh(copy, "generated", true), 0u) << "degenerate triangles";
  EXPECT_EQ(copy.triangles.size(), mesh.triangles.size());
  // Every vertex is used (welded, no strays).
  std::vector<bool> used(mesh.vertices.size(), false);
  for (const auto& t : mesh.triangles) {
    for (int k : t) used[static_cast<std::size_t>(k)] = true;
  }
  EXPECT_EQ(std::count(used.begin(), used.end(), false), 0);
}

// Centreline points (ends and quarter points) lie at least radius - 1.5 resolution from every
// vertex.
void expectCentrelineInside(const AirwayTree& tree, const TriangleMesh& mesh, double resolution) {
  double worst = std::numeric_limits<double>::infinity();
  for (const auto& s : tree.segments) {
    for (double t : {0.0, 0.25, 0.5, 0.75, 1.0}) {
      const Eigen::Vector3d p = s.a + t * (s.b - s.a);
      const double r = s.radius_a + t * (s.radius_b - s.radius_a);
      double nearest = std::numeric_limits<double>::infinity();
      for (const auto& v : mesh.vertices) nearest = std::min(nearest, (v - p).norm());
      worst = std::min(worst, nearest - (r - 1.5 * resolution));
      EXPECT_TRUE(insideClosedMesh(mesh, p));
    }
  }
  EXPECT_GE(worst, 0.0);
}

TEST(AirwayGenerator, BronchialTreeFollowsWeibelModelA) {
  const BronchialTreeOptions o;
  const AirwayTree tree = bronchialTree(o);
  ASSERT_EQ(tree.segments.size(), 31u);  // 2^5 - 1
  std::vector<int> per_generation(5, 0);
  for (const auto& s : tree.segments) {
    ASSERT_GE(s.generation, 0);
    ASSERT_LE(s.generation, 4);
    ++per_generation[static_cast<std::size_t>(s.generation)];
    const double d = o.diameters[static_cast<std::size_t>(s.generation)];
    EXPECT_DOUBLE_EQ(s.radius_a, 0.5 * d);
    EXPECT_DOUBLE_EQ(s.radius_b, 0.5 * d);
    EXPECT_NEAR((s.b - s.a).norm(), o.lengths[static_cast<std::size_t>(s.generation)], 1e-12);
  }
  for (int g = 0; g <= 4; ++g) EXPECT_EQ(per_generation[static_cast<std::size_t>(g)], 1 << g);
  // Weibel's table: 18, 12.2, 8.3, 5.6, 4.5 mm; each generation narrower than its parent by
  // the table's ratio (about 0.68, then 0.80), not the homothety 2^(-1/3).
  const double weibel[5] = {18.0, 12.2, 8.3, 5.6, 4.5};
  for (int g = 1; g <= 4; ++g) {
    EXPECT_NEAR(o.diameters[static_cast<std::size_t>(g)] * 1e3, weibel[g], 1e-9);
    const double ratio = weibel[g] / weibel[g - 1];
    EXPECT_LT(ratio, 0.81);
    EXPECT_GT(ratio, 0.67);
  }
  // Trachea from the origin along +z; children start where their parent ends.
  EXPECT_TRUE(tree.segments[0].a.isZero());
  EXPECT_NEAR((tree.segments[0].b - Eigen::Vector3d(0, 0, 0.120)).norm(), 0.0, 1e-15);
  for (std::size_t i = 1; i < tree.segments.size(); ++i) {
    bool has_parent = false;
    for (std::size_t j = 0; j < i; ++j) {
      has_parent |= tree.segments[j].generation == tree.segments[i].generation - 1 &&
                    (tree.segments[j].b - tree.segments[i].a).norm() < 1e-15;
    }
    EXPECT_TRUE(has_parent) << "segment " << i;
  }
  // Main bronchi: right (towards -x) at 25 degrees, left (+x) at 40 degrees from the trachea.
  const AirwaySegment* right = nullptr;
  const AirwaySegment* left = nullptr;
  for (const auto& s : tree.segments) {
    if (s.generation != 1) continue;
    (s.b.x() < 0 ? right : left) = &s;
  }
  ASSERT_TRUE(right != nullptr && left != nullptr);
  auto angleDeg = [](const AirwaySegment& s) {
    return std::acos((s.b - s.a).normalized().z()) * 180.0 / kPi;
  };
  EXPECT_NEAR(angleDeg(*right), 25.0, 1e-9);
  EXPECT_NEAR(angleDeg(*left), 40.0, 1e-9);
  // Deeper children within the asymmetry band around 35 degrees from their parent.
  for (const auto& c : tree.segments) {
    if (c.generation < 2) continue;
    for (const auto& p : tree.segments) {
      if (p.generation != c.generation - 1 || (p.b - c.a).norm() > 1e-15) continue;
      const double a =
          std::acos(std::clamp((p.b - p.a).normalized().dot((c.b - c.a).normalized()), -1.0, 1.0)) *
          180.0 / kPi;
      EXPECT_GE(a, 30.0 - 1e-9);
      EXPECT_LE(a, 40.0 + 1e-9);
    }
  }
  // Another seed gives another tree.
  BronchialTreeOptions other = o;
  other.seed = 2;
  EXPECT_FALSE(bronchialTree(other).segments.back().b.isApprox(tree.segments.back().b));
}

TEST(AirwayGenerator, RefusesBadOptions) {
  BronchialTreeOptions o;
  o.generations = 5;
  EXPECT_THROW(bronchialTree(o), Error);
  o.generations = -1;
  EXPECT_THROW(bronchialTree(o), Error);
  o = {};
  o.diameters[2] = 0.0;
  EXPECT_THROW(bronchialTree(o), Error);
  o = {};
  o.lengths.pop_back();
  EXPECT_THROW(bronchialTree(o), Error);
  TortuousTubeOptions t;
  t.min_bend_radius = t.radius;
  EXPECT_THROW(tortuousTube(t), Error);
  t = {};
  t.bends = 0;
  EXPECT_THROW(tortuousTube(t), Error);
  EXPECT_THROW(airwayMesh(AirwayTree{}, 1e-3), Error);
  EXPECT_THROW(airwayMesh(bronchialTree(), 0.0), Error);
  EXPECT_THROW(airwayMesh(bronchialTree(), 1e-6), Error);  // too many grid nodes
}

TEST(AirwayGenerator, TortuousTubeIsSmoothWithBoundedCurvature) {
  const TortuousTubeOptions o;
  const AirwayTree tube = tortuousTube(o);
  ASSERT_EQ(tube.segments.size(), 75u);
  double length = 0.0, max_kappa = 0.0;
  for (std::size_t i = 0; i < tube.segments.size(); ++i) {
    const auto& s = tube.segments[i];
    EXPECT_EQ(s.radius_a, 0.006);
    EXPECT_EQ(s.radius_b, 0.006);
    length += (s.b - s.a).norm();
    if (i > 0) {
      EXPECT_EQ(s.a, tube.segments[i - 1].b);
      const Eigen::Vector3d d0 = (tube.segments[i - 1].b - tube.segments[i - 1].a).normalized();
      const Eigen::Vector3d d1 = (s.b - s.a).normalized();
      const double turn = std::acos(std::clamp(d0.dot(d1), -1.0, 1.0));
      max_kappa = std::max(max_kappa, turn / o.step);
    }
  }
  EXPECT_NEAR(length, 0.150, 1e-4);  // chords of the arc-length parametrised curve
  EXPECT_NEAR(1.0 / max_kappa, 0.025, 0.001);
  // Straight along +z for the first 15 mm.
  EXPECT_NEAR(tube.segments[6].b.x(), 0.0, 1e-12);
  EXPECT_NEAR(tube.segments[6].b.z(), 0.014, 1e-12);
  // The tube never comes back near itself: centreline points more than 30 mm apart along the
  // curve are more than two radii apart.
  for (std::size_t i = 0; i < tube.segments.size(); ++i) {
    for (std::size_t j = i + 15; j < tube.segments.size(); ++j) {
      EXPECT_GT((tube.segments[i].a - tube.segments[j].a).norm(), 2.0 * o.radius);
    }
  }
}

TEST(AirwayGenerator, MeshIsDeterministic) {
  const TriangleMesh a = airwayMesh(bronchialTree(), kTreeResolution);
  const TriangleMesh b = airwayMesh(bronchialTree(), kTreeResolution);
  ASSERT_EQ(a.vertices.size(), b.vertices.size());
  ASSERT_EQ(a.triangles, b.triangles);
  for (std::size_t i = 0; i < a.vertices.size(); ++i) ASSERT_EQ(a.vertices[i], b.vertices[i]);
}

TEST(AirwayGenerator, BronchialTreeMeshIsWatertightOutwardAndAccurate) {
  const AirwayTree tree = bronchialTree();
  for (double resolution : {kTreeResolution, 6e-4}) {
    SCOPED_TRACE(resolution);
    const TriangleMesh mesh = airwayMesh(tree, resolution);
    expectWatertight(mesh);
    const double volume = signedVolume(mesh);
    EXPECT_GT(volume, 0.0);
    const double expected = monteCarloVolume(tree, 400000);
    EXPECT_NEAR(volume / expected, 1.0, 0.03) << volume << " vs " << expected;
    if (resolution == kTreeResolution) expectCentrelineInside(tree, mesh, resolution);
  }
}

TEST(AirwayGenerator, TortuousTubeMeshIsWatertightOutwardAndAccurate) {
  const AirwayTree tube = tortuousTube();
  const TriangleMesh mesh = airwayMesh(tube, kTubeResolution);
  expectWatertight(mesh);
  const double volume = signedVolume(mesh);
  EXPECT_GT(volume, 0.0);
  // The union of the capsules: a 150 mm tube plus the two hemispherical caps, less the tiny
  // overlaps at the joints (the centreline's bends are gentle against the radius).
  const double r = 0.006;
  const double analytic = kPi * r * r * 0.150 + 4.0 / 3.0 * kPi * r * r * r;
  EXPECT_NEAR(volume / analytic, 1.0, 0.02) << volume << " vs " << analytic;
  EXPECT_NEAR(volume / monteCarloVolume(tube, 200000), 1.0, 0.03);
  expectCentrelineInside(tube, mesh, kTubeResolution);
}

TEST(AirwayGenerator, SignedDistanceOfTheUnion) {
  const AirwayTree tree = bronchialTree();
  EXPECT_NEAR(airwaySignedDistance(tree, Eigen::Vector3d(0, 0, 0.05)), -0.009, 1e-12);
  EXPECT_NEAR(airwaySignedDistance(tree, Eigen::Vector3d(0.02, 0, 0.05)), 0.011, 1e-12);
  EXPECT_NEAR(airwaySignedDistance(tree, Eigen::Vector3d(0, 0, -0.019)), 0.010, 1e-12);  // cap
  // A tapered round cone: on the side, the distance is along the cone's slanted normal.
  AirwayTree cone;
  cone.segments.push_back({Eigen::Vector3d::Zero(), Eigen::Vector3d(0, 0, 0.1), 0.02, 0.01, 0});
  std::mt19937_64 rng(3);
  std::uniform_real_distribution<double> u(-0.05, 0.15);
  for (int i = 0; i < 2000; ++i) {
    const Eigen::Vector3d p(u(rng) * 0.3, u(rng) * 0.3, u(rng));
    EXPECT_EQ(airwaySignedDistance(cone, p) <= 0.0, insideRoundCone(cone.segments[0], p)) << p;
  }
}

class StlFiles : public ::testing::Test {
 protected:
  void SetUp() override {
    dir = fs::temp_directory_path() /
          ("cannula_airway_" + std::to_string(::testing::UnitTest::GetInstance()->random_seed()) +
           "_" + ::testing::UnitTest::GetInstance()->current_test_info()->name());
    fs::remove_all(dir);
    fs::create_directories(dir);
  }
  void TearDown() override { fs::remove_all(dir); }
  fs::path dir;
};

TEST_F(StlFiles, BinaryStlRoundTrip) {
  const TriangleMesh mesh = airwayMesh(tortuousTube(), kTubeResolution);
  const std::string path = (dir / "tube.stl").string();
  writeBinaryStl(mesh, path, 1e-3);
  EXPECT_EQ(fs::file_size(path), 84u + 50u * mesh.triangles.size());
  writeBinaryStl(mesh, path, 1e-3);  // overwrites in place
  MeshInfo info;
  const TriangleMesh back = loadMesh(path, MeshLoadOptions{}, &info);
  EXPECT_EQ(back.triangles.size(), mesh.triangles.size());
  EXPECT_EQ(info.degenerate_dropped, 0u);
  // loadMesh welds the STL's vertices by position: the surface comes back closed, with the
  // generator's vertex count (float rounding merges no two vertices).
  EXPECT_EQ(back.vertices.size(), mesh.vertices.size());
  expectWatertight(back);
  // Same triangles, vertex by vertex, within float precision (in mm).
  for (std::size_t t = 0; t < mesh.triangles.size(); t += 97) {
    for (int k = 0; k < 3; ++k) {
      const Eigen::Vector3d a = mesh.vertices[static_cast<std::size_t>(mesh.triangles[t][k])];
      const Eigen::Vector3d b = back.vertices[static_cast<std::size_t>(back.triangles[t][k])];
      EXPECT_LT((a - b).norm(), 2e-8) << t;
    }
  }
  EXPECT_NEAR(signedVolume(back) / signedVolume(mesh), 1.0, 1e-5);
  // Nothing but the file is left in the directory.
  EXPECT_EQ(std::distance(fs::directory_iterator(dir), fs::directory_iterator()), 1);
}

TEST_F(StlFiles, AtomicWriteToMissingDirectoryThrowsAndLeavesNothing) {
  const TriangleMesh mesh = airwayMesh(tortuousTube(), 2e-3);
  const fs::path path = dir / "missing" / "tube.stl";
  try {
    writeBinaryStl(mesh, path.string(), 1e-3);
    ADD_FAILURE() << "expected cannula::Error";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find(path.string()), std::string::npos) << e.what();
  }
  EXPECT_FALSE(fs::exists(path));
  EXPECT_FALSE(fs::exists(dir / "missing"));
  EXPECT_EQ(std::distance(fs::directory_iterator(dir), fs::directory_iterator()), 0);
}

TEST(ShippedAirways, ScenesLoadWithTheBaseInsideTheLumen) {
  const fs::path airways = fs::path(CANNULA_SOURCE_DIR) / "environments" / "airways";
  for (const char* name : {"bronchial_tree", "tortuous_tube"}) {
    SCOPED_TRACE(name);
    const Scene scene = Scene::load((airways / (std::string(name) + ".yaml")).string());
    EXPECT_TRUE(scene.hasLumen());
    EXPECT_TRUE(scene.baseInsideLumen());
    EXPECT_EQ(scene.lengthUnit(), "mm");
    EXPECT_NEAR((scene.worldFromBase().translation() - Eigen::Vector3d(0, 0, 0.010)).norm(), 0.0,
                1e-12);
    EXPECT_LT(fs::file_size(airways / (std::string(name) + ".stl")), 5u * 1000u * 1000u);
    EXPECT_TRUE(fs::exists(airways / (std::string(name) + "_centreline.csv")));
  }
  // The shipped meshes are what the generator makes today (regenerate them otherwise).
  const TriangleMesh tree = loadMesh((airways / "bronchial_tree.stl").string());
  EXPECT_EQ(tree.triangles.size(), airwayMesh(bronchialTree(), kTreeResolution).triangles.size());
  const TriangleMesh tube = loadMesh((airways / "tortuous_tube.stl").string());
  EXPECT_EQ(tube.triangles.size(), airwayMesh(tortuousTube(), kTubeResolution).triangles.size());
}

}  // namespace
}  // namespace cannula::test

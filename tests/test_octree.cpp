#include <octomap/AbstractOcTree.h>
#include <octomap/OcTree.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <functional>
#include <iostream>
#include <iterator>
#include <limits>
#include <memory>
#include <random>
#include <set>
#include <sstream>
#include <tuple>

#include "cannula/environment/collision.hpp"
#include "cannula/environment/octree.hpp"
#include "cannula/environment/scene.hpp"
#include "test_helpers.hpp"

namespace cannula::test {
namespace {

namespace fs = std::filesystem;
using namespace cannula::environment;
using Eigen::Vector3d;

class OctreeFiles : public ::testing::Test {
 protected:
  void SetUp() override {
    dir = fs::temp_directory_path() /
          ("cannula_octree_" + std::to_string(::testing::UnitTest::GetInstance()->random_seed()) +
           "_" + ::testing::UnitTest::GetInstance()->current_test_info()->name());
    fs::remove_all(dir);
    fs::create_directories(dir);
  }
  void TearDown() override { fs::remove_all(dir); }

  std::string file(const std::string& name, const std::string& body) {
    const fs::path p = dir / name;
    std::ofstream(p, std::ios::binary) << body;
    return p.string();
  }
  std::string asciiPly(const std::string& name, const std::vector<Vector3d>& points) {
    std::ostringstream s;
    s.precision(17);
    s << "ply\nformat ascii 1.0\ncomment test\nelement vertex " << points.size()
      << "\nproperty float x\nproperty float y\nproperty float z\nproperty uchar red\n"
      << "end_header\n";
    for (const Vector3d& p : points) s << p.x() << ' ' << p.y() << ' ' << p.z() << " 7\n";
    return file(name, s.str());
  }
  void expectRefused(const std::function<void()>& f, const std::string& fragment,
                     const std::string& name) {
    try {
      f();
      ADD_FAILURE() << "expected a refusal containing '" << fragment << "'";
    } catch (const Error& e) {
      EXPECT_NE(std::string(e.what()).find(fragment), std::string::npos) << e.what();
      EXPECT_NE(std::string(e.what()).find(name), std::string::npos) << e.what();
    }
  }

  fs::path dir;
};

CapsuleChain oneCapsule(const Vector3d& a, const Vector3d& b, double r) {
  CapsuleChain chain;
  Capsule c;
  c.a = a;
  c.b = b;
  c.radius = r;
  c.s_begin = 0.0;
  c.s_end = (b - a).norm();
  chain.capsules.push_back(c);
  return chain;
}

OctreeLoadOptions cloudOptions(double resolution) {
  OctreeLoadOptions o;
  o.resolution = resolution;
  return o;
}

TEST(Octree, OneVoxelAgainstACapsuleAtKnownDistances) {
  const double res = 1e-3, r = 0.4e-3;
  const OctreeObstacle octree =
      OctreeObstacle::fromPoints({Vector3d(2.3e-3, -1.2e-3, 5.6e-3)}, cloudOptions(res));
  EXPECT_EQ(octree.occupiedVoxels(), 1u);
  EXPECT_DOUBLE_EQ(octree.resolution(), res);
  const Vector3d lo = octree.occupiedMin(), hi = octree.occupiedMax();
  EXPECT_TRUE(near(hi - lo, Vector3d::Constant(res), 1e-12));
  EXPECT_TRUE((lo.array() <= Eigen::Array3d(2.3e-3, -1.2e-3, 5.6e-3)).all());
  EXPECT_TRUE((hi.array() >= Eigen::Array3d(2.3e-3, -1.2e-3, 5.6e-3)).all());
  const Vector3d centre = 0.5 * (lo + hi);
  CollisionChecker checker({}, {&octree});
  const Eigen::Isometry3d I = Eigen::Isometry3d::Identity();
  // Face: a capsule along x above the cube's top face.
  for (double gap : {2e-3, 0.5e-3, 0.05e-3, 0.01e-3}) {
    const double z = hi.z() + gap + r;
    const CapsuleChain chain = oneCapsule(Vector3d(centre.x() - 5e-3, centre.y(), z),
                                          Vector3d(centre.x() + 5e-3, centre.y(), z), r);
    EXPECT_FALSE(checker.collides(chain, I)) << gap;
    const ClearanceResult c = checker.clearance(chain, I);
    EXPECT_FALSE(c.in_collision);
    EXPECT_NEAR(c.clearance, gap, 1e-6) << gap;
    EXPECT_EQ(c.closest_capsule, 0);
    EXPECT_NEAR(c.point_on_obstacle.z(), hi.z(), 1e-6);
    EXPECT_NEAR(c.point_on_robot.z(), hi.z() + gap, 1e-6);
  }
  // Edge: a vertical capsule beside the cube's (+x, +y) edge.
  for (double gap : {1e-3, 0.2e-3}) {
    const Vector3d off = Vector3d(1, 1, 0).normalized() * (gap + r);
    const Vector3d p(hi.x() + off.x(), hi.y() + off.y(), centre.z());
    const CapsuleChain chain = oneCapsule(p - Vector3d(0, 0, 4e-3), p + Vector3d(0, 0, 4e-3), r);
    EXPECT_FALSE(checker.collides(chain, I));
    EXPECT_NEAR(checker.clearance(chain, I).clearance, gap, 1e-6) << gap;
  }
  // Penetrating and touching: collision, with the capsule named in the contacts.
  for (double gap : {-0.1e-3, -0.6e-3}) {
    const double z = hi.z() + gap + r;
    const CapsuleChain chain = oneCapsule(Vector3d(centre.x() - 5e-3, centre.y(), z),
                                          Vector3d(centre.x() + 5e-3, centre.y(), z), r);
    EXPECT_TRUE(checker.collides(chain, I)) << gap;
    const ClearanceResult c = checker.clearance(chain, I);
    EXPECT_TRUE(c.in_collision);
    EXPECT_EQ(c.clearance, 0.0);
    ASSERT_EQ(c.contacts.size(), 1u);
    EXPECT_EQ(c.contacts[0].capsule, 0);
  }
  EXPECT_GT(checker.queries(), 0u);
}

/// Distance from point x to the box [lo, hi].
double pointBoxDistance(const Vector3d& x, const Vector3d& lo, const Vector3d& hi) {
  return (x - x.cwiseMax(lo).cwiseMin(hi)).norm();
}

/// Brute force: the distance between segment pq and the box [lo, hi], by dense sampling and then
/// a golden-section refinement (the distance is convex along the segment) around the best sample.
double sampledSegmentBoxDistance(const Vector3d& p, const Vector3d& q, const Vector3d& lo,
                                 const Vector3d& hi, int samples) {
  const auto f = [&](double t) { return pointBoxDistance(p + t * (q - p), lo, hi); };
  int best = 0;
  double best_value = f(0.0);
  for (int k = 1; k <= samples; ++k) {
    const double v = f(static_cast<double>(k) / samples);
    if (v < best_value) best_value = v, best = k;
  }
  double a = std::max(0.0, (best - 1.0) / samples), b = std::min(1.0, (best + 1.0) / samples);
  const double g = 0.5 * (std::sqrt(5.0) - 1.0);
  for (int it = 0; it < 200 && b - a > 0.0; ++it) {
    const double c = b - g * (b - a), d = a + g * (b - a);
    if (f(c) < f(d)) {
      b = d;
    } else {
      a = c;
    }
  }
  return std::min({best_value, f(a), f(b), f(0.5 * (a + b))});
}

Eigen::Isometry3d somePose(std::mt19937& rng, double reach) {
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  Eigen::Isometry3d pose = Eigen::Isometry3d::Identity();
  pose.linear() =
      Eigen::Quaterniond(u(rng), u(rng), u(rng), u(rng)).normalized().toRotationMatrix();
  pose.translation() = reach * Vector3d(u(rng), u(rng), u(rng));
  return pose;
}

TEST(Octree, SegmentBoxDistanceMatchesDenseSampling) {
  // One voxel at a random pose: the clearance plus the radius is the segment-box distance.
  std::mt19937 rng(7);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  const double res = 1e-3, r = 1e-6;
  OctreeLoadOptions o = cloudOptions(res);
  o.transform = somePose(rng, 5e-3);
  const OctreeObstacle octree = OctreeObstacle::fromPoints({Vector3d(0.5e-3, 0.5e-3, 0.5e-3)}, o);
  const Vector3d lo = octree.occupiedMin(), hi = octree.occupiedMax();
  const Eigen::Isometry3d tree_from_world = octree.worldFromTree().inverse();
  const Vector3d centre = octree.worldFromTree() * (0.5 * (lo + hi));
  CollisionChecker checker({}, {&octree});
  const Eigen::Isometry3d I = Eigen::Isometry3d::Identity();
  int measured = 0;
  for (int trial = 0; trial < 400; ++trial) {
    // End points within 3 mm of the voxel; some segments degenerate, some axis-aligned.
    Vector3d a = centre + 3e-3 * Vector3d(u(rng), u(rng), u(rng));
    Vector3d b = centre + 3e-3 * Vector3d(u(rng), u(rng), u(rng));
    if (trial % 10 == 0) b = a;
    if (trial % 10 == 1) b = a + octree.worldFromTree().linear() * Vector3d(0, 0, 4e-3);
    const double exact =
        sampledSegmentBoxDistance(tree_from_world * a, tree_from_world * b, lo, hi, 20000);
    if (exact < 1e-5) continue;  // touching: FCL's collision test decides
    const CapsuleChain chain = oneCapsule(a, b, r);
    const ClearanceResult c = checker.clearance(chain, I);
    ASSERT_FALSE(c.in_collision) << trial;
    EXPECT_NEAR(c.clearance + r, exact, 1e-12) << trial;
    EXPECT_EQ(c.closest_capsule, 0);
    // The points: on the voxel, on the capsule's surface, the clearance apart.
    const Vector3d local = tree_from_world * c.point_on_obstacle;
    EXPECT_LT(pointBoxDistance(local, lo, hi), 1e-15) << trial;
    EXPECT_NEAR((c.point_on_robot - c.point_on_obstacle).norm(), c.clearance, 1e-12) << trial;
    const Vector3d ab = b - a;
    const double t = ab.squaredNorm() > 0.0
                         ? std::clamp((c.point_on_robot - a).dot(ab) / ab.squaredNorm(), 0.0, 1.0)
                         : 0.0;
    EXPECT_NEAR((c.point_on_robot - (a + t * ab)).norm(), r, 1e-12) << trial;
    ++measured;
  }
  EXPECT_GT(measured, 300);
}

TEST(Octree, ClearanceMatchesABruteForceOverTheVoxels) {
  std::mt19937 rng(11);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  std::uniform_int_distribution<int> cell(-10, 9);
  const double res = 1e-3;
  // About 2000 distinct voxels of [-10, 10) mm^3, one point near each one's centre.
  std::set<std::tuple<int, int, int>> keys;
  while (keys.size() < 2000) keys.emplace(cell(rng), cell(rng), cell(rng));
  std::vector<Vector3d> points;
  std::vector<std::pair<Vector3d, Vector3d>> boxes;
  for (const auto& [i, j, k] : keys) {
    const Vector3d lo = res * Vector3d(i, j, k);
    points.push_back(lo +
                     res * Vector3d(0.5 + 0.3 * u(rng), 0.5 + 0.3 * u(rng), 0.5 + 0.3 * u(rng)));
    boxes.emplace_back(lo, lo + Vector3d::Constant(res));
  }
  OctreeLoadOptions o = cloudOptions(res);
  o.transform = somePose(rng, 20e-3);
  const OctreeObstacle octree = OctreeObstacle::fromPoints(points, o);
  ASSERT_EQ(octree.occupiedVoxels(), 2000u);
  const Eigen::Isometry3d tree_from_world = octree.worldFromTree().inverse();
  CollisionChecker checker({}, {&octree});
  // The base pose: the chains are given in a base frame.
  const Eigen::Isometry3d world_from_base = somePose(rng, 1e-3);
  int measured = 0;
  for (int trial = 0; trial < 40; ++trial) {
    // A chain of 5 capsules starting 14 to 20 mm from the cloud's centre (tree frame), 3 mm steps.
    CapsuleChain chain;
    Vector3d x = Vector3d(u(rng), u(rng), u(rng)).normalized() * (14e-3 + 3e-3 * (u(rng) + 1));
    double s = 0.0;
    for (int k = 0; k < 5; ++k) {
      const Vector3d y = x + 3e-3 * Vector3d(u(rng), u(rng), u(rng)).normalized();
      Capsule cap;
      cap.a = world_from_base.inverse() * (octree.worldFromTree() * x);
      cap.b = world_from_base.inverse() * (octree.worldFromTree() * y);
      cap.radius = 0.2e-3 + 0.1e-3 * k;
      cap.s_begin = s;
      cap.s_end = s += 3e-3;
      chain.capsules.push_back(cap);
      x = y;
    }
    // Brute force over every capsule and every occupied voxel.
    double expected = std::numeric_limits<double>::infinity();
    int expected_capsule = -1;
    for (std::size_t k = 0; k < chain.capsules.size(); ++k) {
      const Capsule& cap = chain.capsules[k];
      const Vector3d p = tree_from_world * (world_from_base * cap.a);
      const Vector3d q = tree_from_world * (world_from_base * cap.b);
      for (const auto& [lo, hi] : boxes) {
        // Cheap cull: the box's distance to the segment's box bounds it from below.
        const Vector3d slo = p.cwiseMin(q), shi = p.cwiseMax(q);
        const double cull = (lo - shi).cwiseMax(slo - hi).cwiseMax(0.0).norm();
        if (cull - cap.radius >= expected) continue;
        const double dist = sampledSegmentBoxDistance(p, q, lo, hi, 64) - cap.radius;
        if (dist < expected) expected = dist, expected_capsule = static_cast<int>(k);
      }
    }
    if (expected < 1e-5) continue;  // touching: FCL's collision test decides
    const ClearanceResult c = checker.clearance(chain, world_from_base);
    ASSERT_FALSE(c.in_collision) << trial;
    EXPECT_NEAR(c.clearance, expected, 1e-12) << trial;
    EXPECT_EQ(c.closest_capsule, expected_capsule) << trial;
    EXPECT_NEAR((c.point_on_robot - c.point_on_obstacle).norm(), c.clearance, 1e-12) << trial;
    const Capsule& cap = chain.capsules[c.closest_capsule];
    EXPECT_GE(c.closest_arc_length, cap.s_begin);
    EXPECT_LE(c.closest_arc_length, cap.s_end);
    // The obstacle's point lies on an occupied voxel.
    const Vector3d local = tree_from_world * c.point_on_obstacle;
    double on_voxel = std::numeric_limits<double>::infinity();
    for (const auto& [lo, hi] : boxes)
      on_voxel = std::min(on_voxel, pointBoxDistance(local, lo, hi));
    EXPECT_LT(on_voxel, 1e-12) << trial;
    ++measured;
  }
  EXPECT_GT(measured, 10);
}

TEST(Octree, ContactsNameTheCapsuleAndTransformsApply) {
  const double res = 1e-3, r = 0.3e-3;
  OctreeLoadOptions o = cloudOptions(res);
  o.metres_per_unit = 1e-3;  // points in mm
  Eigen::Isometry3d world_from_file = Eigen::Isometry3d::Identity();
  world_from_file.translation() = Vector3d(10e-3, 0, 0);
  world_from_file.linear() = Eigen::AngleAxisd(0.3, Vector3d::UnitZ()).toRotationMatrix();
  o.transform = world_from_file;
  const OctreeObstacle octree = OctreeObstacle::fromPoints({Vector3d(0.5, 0.5, 0.5)}, o);
  EXPECT_EQ(octree.occupiedVoxels(), 1u);
  EXPECT_TRUE(near(octree.occupiedMin(), Vector3d::Zero(), 1e-9));
  EXPECT_TRUE(near(octree.occupiedMax(), Vector3d::Constant(1e-3), 1e-9));
  // The voxel [0, 1 mm]^3 of the file frame, at world_from_file. A chain of three capsules
  // along the file frame's x axis, 0.2 mm above the voxel: only the middle one is near it.
  CapsuleChain chain;
  for (int k = 0; k < 3; ++k) {
    const double x0 = -4.5e-3 + 3e-3 * k;
    chain.capsules.push_back(oneCapsule(world_from_file * Vector3d(x0, 0.5e-3, 1.2e-3 + r),
                                        world_from_file * Vector3d(x0 + 3e-3, 0.5e-3, 1.2e-3 + r),
                                        r)
                                 .capsules[0]);
    chain.capsules.back().s_begin = 3e-3 * k;
    chain.capsules.back().s_end = 3e-3 * (k + 1);
  }
  CollisionChecker checker({}, {&octree});
  const Eigen::Isometry3d I = Eigen::Isometry3d::Identity();
  EXPECT_FALSE(checker.collides(chain, I));
  ClearanceResult c = checker.clearance(chain, I);
  EXPECT_NEAR(c.clearance, 0.2e-3, 1e-6);
  EXPECT_EQ(c.closest_capsule, 1);
  EXPECT_NEAR(c.closest_arc_length, 4.5e-3 + 0.5e-3, 0.5e-3 + 1e-6);
  // Lowered by 0.3 mm into the voxel: the middle capsule alone is in contact.
  for (Capsule& cap : chain.capsules) {
    cap.a -= world_from_file.linear() * Vector3d(0, 0, 0.3e-3);
    cap.b -= world_from_file.linear() * Vector3d(0, 0, 0.3e-3);
  }
  EXPECT_TRUE(checker.collides(chain, I));
  c = checker.clearance(chain, I);
  EXPECT_TRUE(c.in_collision);
  ASSERT_EQ(c.contacts.size(), 1u);
  EXPECT_EQ(c.contacts[0].capsule, 1);
  EXPECT_DOUBLE_EQ(c.contacts[0].arc_length, 4.5e-3);
  // The contact point lies on (or in) the voxel.
  const Vector3d local = world_from_file.inverse() * c.contacts[0].point;
  EXPECT_TRUE((local.array() >= -1e-6).all() && (local.array() <= 1e-3 + 1e-6).all())
      << local.transpose();
}

TEST(Octree, MeshesAndOctreesTogether) {
  const OctreeObstacle octree = OctreeObstacle::fromPoints({Vector3d(0, 0, 0)}, cloudOptions(1e-3));
  TriangleMesh triangle;
  triangle.vertices = {Vector3d(-1, -1, 0.05), Vector3d(1, -1, 0.05), Vector3d(0, 1, 0.05)};
  triangle.triangles = {{0, 1, 2}};
  const MeshObstacle mesh(triangle, "plane");
  CollisionChecker checker({&mesh}, {&octree});
  const Eigen::Isometry3d I = Eigen::Isometry3d::Identity();
  // 3 mm from the octree's voxel, 40 mm from the triangle.
  const double z = octree.occupiedMax().z() + 3e-3 + 1e-4;
  const CapsuleChain chain = oneCapsule(Vector3d(-2e-3, 0, z), Vector3d(2e-3, 0, z), 1e-4);
  EXPECT_NEAR(checker.clearance(chain, I).clearance, 3e-3, 1e-6);
  // The old constructor still checks meshes only.
  CollisionChecker meshes_only({&mesh});
  EXPECT_NEAR(meshes_only.clearance(chain, I).clearance, 0.05 - z - 1e-4, 1e-9);
  EXPECT_THROW(CollisionChecker({}, {nullptr}), Error);
}

TEST_F(OctreeFiles, BinaryAndFullTreeFilesRoundTrip) {
  std::vector<Vector3d> points;
  for (int i = 0; i < 20; ++i) points.emplace_back(0.7 * i, 0.3 * i * i / 10.0, -0.4 * i);
  const OctreeObstacle built = OctreeObstacle::fromPoints(points, cloudOptions(0.5));
  ASSERT_EQ(built.occupiedVoxels(), 20u);
  for (const char* ext : {".bt", ".ot"}) {
    const std::string path = (dir / (std::string("tree") + ext)).string();
    built.write(path);
    const OctreeObstacle back = OctreeObstacle::load(path);
    EXPECT_EQ(back.occupiedVoxels(), built.occupiedVoxels()) << ext;
    EXPECT_DOUBLE_EQ(back.resolution(), 0.5) << ext;
    EXPECT_TRUE(near(back.occupiedMin(), built.occupiedMin(), 1e-12)) << ext;
    EXPECT_TRUE(near(back.occupiedMax(), built.occupiedMax(), 1e-12)) << ext;
    // The same file read as millimetres: the same voxels, scaled about the origin.
    OctreeLoadOptions mm;
    mm.metres_per_unit = 1e-3;
    const OctreeObstacle scaled = OctreeObstacle::load(path, mm);
    EXPECT_EQ(scaled.occupiedVoxels(), built.occupiedVoxels()) << ext;
    EXPECT_NEAR(scaled.resolution(), 0.5e-3, 1e-15) << ext;
    EXPECT_TRUE(near(scaled.occupiedMin(), built.occupiedMin() * 1e-3, 1e-12)) << ext;
    EXPECT_TRUE(near(scaled.occupiedMax(), built.occupiedMax() * 1e-3, 1e-12)) << ext;
    expectRefused([&] { OctreeObstacle::load(path, cloudOptions(0.1)); }, "resolution", path);
    // Two trees in one file: refused, not read as the first.
    std::string bytes;
    {
      std::ifstream in(path, std::ios::binary);
      bytes.assign(std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>());
    }
    const std::string twice = file(std::string("twice") + ext, bytes + bytes);
    expectRefused([&] { OctreeObstacle::load(twice); }, "bytes follow the tree's last node", twice);
    // Header values that are no resolution or node count, named as such.
    const std::size_t res_at = bytes.find("res ");
    ASSERT_NE(res_at, std::string::npos);
    const std::size_t res_end = bytes.find('\n', res_at);
    for (const char* bad : {"nan", "-0.5", "0.5x"}) {
      const std::string hostile =
          file(std::string("res_bad") + ext,
               bytes.substr(0, res_at) + "res " + bad + bytes.substr(res_end));
      expectRefused(
          [&] { OctreeObstacle::load(hostile); },
          std::string("res: expected a voxel edge between 1e-9 and 1e3 m, got '") + bad + "'",
          hostile);
    }
    const std::size_t size_at = bytes.find("size ");
    ASSERT_NE(size_at, std::string::npos);
    const std::size_t size_end = bytes.find('\n', size_at);
    const std::string negative =
        file(std::string("size_bad") + ext,
             bytes.substr(0, size_at) + "size -5" + bytes.substr(size_end));
    expectRefused([&] { OctreeObstacle::load(negative); },
                  "size: expected a number of nodes, got '-5'", negative);
  }
  // A folder named like a tree file is not "no such file".
  const std::filesystem::path folder = dir / "folder.bt";
  std::filesystem::create_directories(folder);
  expectRefused([&] { OctreeObstacle::load(folder.string()); }, "not a regular file",
                folder.string());
}

TEST_F(OctreeFiles, PointCloudsLoadWithTheExpectedVoxelCount) {
  // A 4 x 3 x 2 grid of points 1 mm apart, each point twice: 24 voxels of 1 mm.
  std::vector<Vector3d> points;
  for (int i = 0; i < 4; ++i)
    for (int j = 0; j < 3; ++j)
      for (int k = 0; k < 2; ++k) {
        points.emplace_back(i + 0.5, j + 0.5, k + 0.5);
        points.emplace_back(i + 0.25, j + 0.75, k + 0.5);
      }
  OctreeLoadOptions o = cloudOptions(1e-3);
  o.metres_per_unit = 1e-3;
  const OctreeObstacle ply = OctreeObstacle::load(asciiPly("grid.ply", points), o);
  EXPECT_EQ(ply.occupiedVoxels(), 24u);
  EXPECT_TRUE(near(ply.occupiedMin(), Vector3d::Zero(), 1e-9));
  EXPECT_TRUE(near(ply.occupiedMax(), Vector3d(4e-3, 3e-3, 2e-3), 1e-9));
  // At 2 mm: 2 x 2 x 1 voxels.
  o.resolution = 2e-3;
  EXPECT_EQ(OctreeObstacle::load(asciiPly("grid2.ply", points), o).occupiedVoxels(), 4u);
  // The same points as .xyz and as binary little-endian PLY (double x, float y z, an extra int).
  std::ostringstream xyz;
  xyz << "# x y z\n";
  for (const Vector3d& p : points) xyz << p.x() << ' ' << p.y() << ' ' << p.z() << " 1 2\n";
  o.resolution = 1e-3;
  EXPECT_EQ(OctreeObstacle::load(file("grid.xyz", xyz.str()), o).occupiedVoxels(), 24u);
  std::string bin = "ply\nformat binary_little_endian 1.0\nelement vertex " +
                    std::to_string(points.size()) +
                    "\nproperty double x\nproperty int id\nproperty float y\nproperty float z\n"
                    "end_header\n";
  for (const Vector3d& p : points) {
    const double x = p.x();
    const int id = 3;
    const float y = static_cast<float>(p.y()), z = static_cast<float>(p.z());
    bin.append(reinterpret_cast<const char*>(&x), 8);
    bin.append(reinterpret_cast<const char*>(&id), 4);
    bin.append(reinterpret_cast<const char*>(&y), 4);
    bin.append(reinterpret_cast<const char*>(&z), 4);
  }
  EXPECT_EQ(OctreeObstacle::load(file("grid_bin.ply", bin), o).occupiedVoxels(), 24u);
}

TEST_F(OctreeFiles, Refusals) {
  const std::string missing = (dir / "nothere.bt").string();
  expectRefused([&] { OctreeObstacle::load(missing); }, "no such file", missing);
  const std::string ply = asciiPly("one.ply", {Vector3d(1, 2, 3)});
  expectRefused([&] { OctreeObstacle::load(ply, cloudOptions(0.0)); }, "resolution", ply);
  expectRefused([&] { OctreeObstacle::load(ply, cloudOptions(-1.0)); }, "resolution", ply);
  expectRefused([&] { OctreeObstacle::load(ply); }, "resolution", ply);
  const std::string empty = asciiPly("empty.ply", {});
  expectRefused([&] { OctreeObstacle::load(empty, cloudOptions(1.0)); }, "empty", empty);
  const std::string nan = asciiPly(
      "nan.ply", {Vector3d(1, 2, 3), Vector3d(std::numeric_limits<double>::quiet_NaN(), 0, 0)});
  expectRefused([&] { OctreeObstacle::load(nan, cloudOptions(1.0)); }, "point 1", nan);
  const std::string far = asciiPly("far.ply", {Vector3d(1e9, 0, 0)});
  expectRefused([&] { OctreeObstacle::load(far, cloudOptions(1.0)); }, "range", far);
  // Tokens that only begin with a number (std::stod alone read 50 and 1.5 and went on).
  const std::string half_xyz = file("half.xyz", "0 0 1\n0 0 50abc\n");
  expectRefused([&] { OctreeObstacle::load(half_xyz, cloudOptions(1.0)); },
                "line 2: bad number '50abc'", half_xyz);
  const std::string half_xyz2 = file("half2.xyz", "1.5e 2 60\n");
  expectRefused([&] { OctreeObstacle::load(half_xyz2, cloudOptions(1.0)); },
                "line 1: bad number '1.5e'", half_xyz2);
  const std::string half_ply =
      file("half.ply",
           "ply\nformat ascii 1.0\nelement vertex 2\nproperty float x\nproperty float y\n"
           "property float z\nend_header\n1 2 3\n4 2mm 6\n");
  expectRefused([&] { OctreeObstacle::load(half_ply, cloudOptions(1.0)); },
                "PLY vertex 1: bad number '2mm'", half_ply);
  const std::string junk = file("junk.bt", "not an octree at all\n");
  expectRefused([&] { OctreeObstacle::load(junk); }, "", junk);
  const std::string no_ply = file("junk.ply", "solid x\n");
  expectRefused([&] { OctreeObstacle::load(no_ply, cloudOptions(1.0)); }, "PLY", no_ply);
  const std::string other = file("cloud.pcd", "x");
  expectRefused([&] { OctreeObstacle::load(other, cloudOptions(1.0)); }, "unknown", other);
  // An OctoMap file of another tree type, and an OcTree without any node.
  const std::string color =
      file("color.ot", "# Octomap OcTree file\nid ColorOcTree\nsize 0\nres 0.1\ndata\n");
  expectRefused([&] { OctreeObstacle::load(color); }, "expected an OcTree", color);
  const std::string none =
      file("none.ot", "# Octomap OcTree file\nid OcTree\nsize 0\nres 0.1\ndata\n");
  expectRefused([&] { OctreeObstacle::load(none); }, "no occupied voxel", none);
  // Resolutions whose 2^16-voxel key range overflows or underflows the coordinates.
  for (const char* res : {"1e305", "1e-310", "5000"}) {
    const std::string hostile =
        file(std::string("res_") + res + ".ot",
             std::string("# Octomap OcTree file\nid OcTree\nsize 0\nres ") + res + "\ndata\n");
    expectRefused([&] { OctreeObstacle::load(hostile); }, "between 1e-9 and 1e3 m", hostile);
  }
  OctreeLoadOptions bad_unit = cloudOptions(1.0);
  bad_unit.metres_per_unit = 0.0;
  expectRefused([&] { OctreeObstacle::load(ply, bad_unit); }, "metres_per_unit", ply);
}

TEST_F(OctreeFiles, NothingIsPrinted) {
  // OctoMap's own readers and writers print progress on stderr; the library prints nothing,
  // on success or failure. Both streams are captured at the file descriptor (fprintf included).
  testing::internal::CaptureStdout();
  testing::internal::CaptureStderr();
  std::vector<Vector3d> points;
  for (int i = 0; i < 50; ++i) points.emplace_back(0.3 * i, 0.1 * i * i / 10.0, -0.2 * i);
  const OctreeObstacle built = OctreeObstacle::fromPoints(points, cloudOptions(0.25));
  std::size_t loaded = 0;
  for (const char* ext : {".bt", ".ot"}) {
    const std::string path = (dir / (std::string("quiet") + ext)).string();
    built.write(path);
    loaded += OctreeObstacle::load(path).occupiedVoxels();
    // Truncated: the header and part of the nodes.
    std::ifstream in(path, std::ios::binary);
    const std::string whole((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
    const std::string cut = file(std::string("cut") + ext, whole.substr(0, whole.size() - 7));
    EXPECT_THROW(OctreeObstacle::load(cut), Error) << ext;
  }
  EXPECT_THROW(OctreeObstacle::load(file("junk.bt", "not an octree\n")), Error);
  EXPECT_THROW(OctreeObstacle::load(file("junk.ot", "# Octomap OcTree file\nid OcTree\n")), Error);
  EXPECT_THROW(OctreeObstacle::load(file("bad.ot",
                                         "# Octomap OcTree file\nid OcTree\nsize 3\n"
                                         "res 0.1\nwhat 1\ndata\n")),
               Error);
  EXPECT_THROW(built.write((dir / "no_such_dir" / "t.bt").string()), Error);
  EXPECT_THROW(OctreeObstacle::fromPoints({Vector3d(1e9, 0, 0)}, cloudOptions(1.0)), Error);
  // Queries: a collision and a clearance.
  CollisionChecker checker({}, {&built});
  const Eigen::Isometry3d I = Eigen::Isometry3d::Identity();
  const bool hit = checker.collides(oneCapsule(points[3], points[4], 0.1), I);
  const double clear =
      checker.clearance(oneCapsule(Vector3d(0, 0, 50), Vector3d(1, 0, 50), 0.1), I).clearance;
  const std::string out = testing::internal::GetCapturedStdout();
  const std::string err = testing::internal::GetCapturedStderr();
  EXPECT_EQ(out, "");
  EXPECT_EQ(err, "");
  EXPECT_EQ(loaded, 2 * built.occupiedVoxels());
  EXPECT_TRUE(hit);
  EXPECT_GT(clear, 40.0);
}

TEST_F(OctreeFiles, FilesOfOctoMapsOwnWritersLoadAndOursReadInOctoMap) {
  // The file format is OctoMap's: a tree written by OctoMap's writeBinary / write loads here, and
  // the files written here read back in OctoMap with the same nodes.
  octomap::OcTree tree(0.5);
  for (int i = 0; i < 30; ++i)
    tree.updateNode(octomap::point3d(0.4f * i, 0.1f * i, -0.3f * i), true);
  tree.updateNode(octomap::point3d(-3.0f, -3.0f, -3.0f), false);  // a free voxel too
  tree.updateInnerOccupancy();
  std::size_t occupied = 0;
  for (auto it = tree.begin_leafs(); it != tree.end_leafs(); ++it)
    if (tree.isNodeOccupied(*it)) ++occupied;
  {
    std::ofstream bt(dir / "octomap.bt", std::ios::binary);
    tree.writeBinaryConst(bt);
    std::ofstream ot(dir / "octomap.ot", std::ios::binary);
    tree.write(ot);
  }
  for (const char* ext : {".bt", ".ot"}) {
    const OctreeObstacle ours =
        OctreeObstacle::load((dir / (std::string("octomap") + ext)).string());
    EXPECT_EQ(ours.occupiedVoxels(), occupied) << ext;
    EXPECT_DOUBLE_EQ(ours.resolution(), 0.5) << ext;
    const std::string back = (dir / (std::string("back") + ext)).string();
    ours.write(back);
    std::ifstream in(back, std::ios::binary);
    std::unique_ptr<octomap::OcTree> read;
    if (std::string(ext) == ".bt") {
      read = std::make_unique<octomap::OcTree>(0.1);
      ASSERT_TRUE(read->readBinary(in)) << ext;
    } else {
      read.reset(dynamic_cast<octomap::OcTree*>(octomap::AbstractOcTree::read(in)));
      ASSERT_NE(read, nullptr) << ext;
    }
    EXPECT_EQ(read->size(), tree.size()) << ext;
    EXPECT_DOUBLE_EQ(read->getResolution(), 0.5) << ext;
    std::size_t read_occupied = 0;
    for (auto it = read->begin_leafs(); it != read->end_leafs(); ++it)
      if (read->isNodeOccupied(*it)) ++read_occupied;
    EXPECT_EQ(read_occupied, occupied) << ext;
  }
}

class OctreeScenes : public OctreeFiles {
 protected:
  std::string writeScene(const std::string& body) {
    return file("scene.yaml", std::string("length_unit: mm\nrobot: ") + CANNULA_SOURCE_DIR +
                                  "/environments/robots/seed_prototype.yaml\n" + body);
  }
};

TEST_F(OctreeScenes, AnOctreeInTheWayCollides) {
  // A 5 x 5 x 5 mm block of points around the seed's tip at full overlap.
  const Scene bare = Scene::load(writeScene(""));
  KinematicsData d(bare.robot());
  forwardKinematics(bare.robot(), d, fullOverlap());
  const Vector3d tip = d.link_frames.back().translation() * 1e3;  // mm (base = world)
  std::ostringstream xyz;
  for (int i = -2; i <= 2; ++i)
    for (int j = -2; j <= 2; ++j)
      for (int k = -2; k <= 2; ++k)
        xyz << tip.x() + i << ' ' << tip.y() + j << ' ' << tip.z() + k << '\n';
  file("block.xyz", xyz.str());
  const Scene scene = Scene::load(writeScene(
      "environment:\n  - {type: octree, file: block.xyz, resolution: 1, role: obstacle}\n"));
  ASSERT_EQ(scene.octrees().size(), 1u);
  EXPECT_TRUE(scene.walls().empty());
  EXPECT_GE(scene.octrees()[0].occupiedVoxels(), 125u);
  SceneChecker checker(scene);
  EXPECT_FALSE(checker.valid(d));
  const SceneCheck c = checker.check(d);
  EXPECT_TRUE(c.contact.in_collision);
  EXPECT_FALSE(c.contact.contacts.empty());
  // Moved 30 mm away by the entry's transform (and the cloud in m, resolution in m): free.
  file("block_m.xyz", [&] {
    std::ostringstream m;
    m.precision(17);
    std::istringstream in(xyz.str());
    double x, y, z;
    while (in >> x >> y >> z) m << x * 1e-3 << ' ' << y * 1e-3 << ' ' << z * 1e-3 << '\n';
    return m.str();
  }());
  const Scene moved = Scene::load(
      writeScene("environment:\n  - {type: octree, file: block_m.xyz, resolution: 0.001, "
                 "length_unit: m, transform: {position: [0, 30, 0]}, role: obstacle}\n"));
  SceneChecker moved_checker(moved);
  EXPECT_TRUE(moved_checker.valid(d));
  const SceneCheck free = moved_checker.check(d);
  EXPECT_FALSE(free.contact.in_collision);
  EXPECT_GT(free.contact.clearance, 20e-3);
  EXPECT_LT(free.contact.clearance, 30e-3);
  EXPECT_GT(moved_checker.queries(), 0u);
}

TEST_F(OctreeScenes, ASceneWithoutOctreeMakesNone) {
  const Scene scene = Scene::load(writeScene(
      "environment:\n  - {type: box, size: [10, 10, 10], pose: {position: [42, 0, 80]}, role: "
      "obstacle}\n"));
  EXPECT_TRUE(scene.octrees().empty());
  EXPECT_TRUE(Scene::load(writeScene("")).octrees().empty());
}

TEST_F(OctreeScenes, OctreeEntryRefusals) {
  const auto refused = [&](const std::string& body, const std::string& fragment) {
    const std::string path = writeScene(body);
    try {
      Scene::load(path);
      ADD_FAILURE() << "expected a refusal containing '" << fragment << "'";
    } catch (const Error& e) {
      EXPECT_NE(std::string(e.what()).find(fragment), std::string::npos) << e.what();
      EXPECT_NE(std::string(e.what()).find("environment[0]"), std::string::npos) << e.what();
    }
  };
  file("p.xyz", "1 2 3\n");
  OctreeObstacle::fromPoints({Vector3d(1, 2, 3)}, cloudOptions(1.0)).write((dir / "t.bt").string());
  refused("environment:\n  - {type: octree, file: nothere.bt, role: obstacle}\n", "no such file");
  refused("environment:\n  - {type: octree, file: p.xyz, role: obstacle}\n", "resolution");
  refused("environment:\n  - {type: octree, file: p.xyz, resolution: 0, role: obstacle}\n",
          "resolution");
  refused("environment:\n  - {type: octree, file: t.bt, resolution: 1, role: obstacle}\n",
          "resolution");
  refused("environment:\n  - {type: octree, file: t.bt, role: lumen}\n", "lumen");
  refused("environment:\n  - {type: octree, file: t.bt, role: obstacle, colour: red}\n",
          "unknown key");
  const Scene ok =
      Scene::load(writeScene("environment:\n  - {type: octree, file: t.bt, role: obstacle}\n"));
  ASSERT_EQ(ok.octrees().size(), 1u);
  EXPECT_NEAR(ok.octrees()[0].resolution(), 1e-3, 1e-15);  // the scene's mm
}

TEST(OctreeData, RealAirwayWallLoads) {
  // The real airway data lies beside the repository (never in it); skipped when absent.
  const std::string path =
      std::string(CANNULA_SOURCE_DIR) + "/../shared/data/airways/medmpd/patient1/wall_points.ply";
  if (!fs::exists(path)) GTEST_SKIP() << path << " is absent";
  OctreeLoadOptions o;
  o.metres_per_unit = 1e-3;
  o.resolution = 1e-3;
  const OctreeObstacle wall = OctreeObstacle::load(path, o);
  EXPECT_GT(wall.occupiedVoxels(), 0u);
  EXPECT_NEAR(wall.resolution(), 1e-3, 1e-15);
  // A capsule far outside the wall's box has a positive clearance.
  CollisionChecker checker({}, {&wall});
  const Vector3d p = wall.occupiedMax() + Vector3d::Constant(10e-3);
  const ClearanceResult c = checker.clearance(oneCapsule(p, p + Vector3d(0, 0, 5e-3), 1e-3),
                                              Eigen::Isometry3d::Identity());
  EXPECT_FALSE(c.in_collision);
  EXPECT_GT(c.clearance, 9e-3);
}

}  // namespace
}  // namespace cannula::test

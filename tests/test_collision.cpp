/// \file
/// Tests of MeshObstacle and CollisionChecker against closed forms: a capsule backbone inside a
/// straight cylinder mesh (the inscribed polygon's apothem R cos(pi / N) is the exact distance
/// from the axis to every face), a torus-like bend (bounded by the polygon error, the bend's
/// step error and the capsules' sagitta), a box at a known offset, the base pose, and the count
/// of FCL queries (a scene without obstacles makes none).

#include <gtest/gtest.h>

#include <array>
#include <cmath>
#include <cstdio>
#include <limits>
#include <random>
#include <thread>
#include <vector>

#include "cannula/constants.hpp"
#include "cannula/environment/collision.hpp"
#include "cannula/environment/primitives.hpp"
#include "cannula/error.hpp"

namespace {

using cannula::environment::Capsule;
using cannula::environment::CapsuleChain;
using cannula::environment::ClearanceResult;
using cannula::environment::CollisionChecker;
using cannula::environment::MeshObstacle;
using cannula::environment::TriangleMesh;
using Eigen::Vector3d;

using cannula::kPi;
constexpr double kMm = 1e-3;
/// Closed forms hold to rounding; 1e-6 mm is the tolerance the issue asks for.
constexpr double kTol = 1e-9;

/// Capsules of radius r between consecutive points; arc lengths are the chord lengths summed.
CapsuleChain chainThrough(const std::vector<Vector3d>& points, double r) {
  CapsuleChain chain;
  double s = 0.0;
  for (std::size_t i = 0; i + 1 < points.size(); ++i) {
    Capsule c;
    c.a = points[i];
    c.b = points[i + 1];
    c.radius = r;
    c.s_begin = s;
    s += (c.b - c.a).norm();
    c.s_end = s;
    chain.capsules.push_back(c);
  }
  return chain;
}

/// A straight chain from `from` to `to` in `pieces` capsules.
CapsuleChain straightChain(const Vector3d& from, const Vector3d& to, int pieces, double r) {
  std::vector<Vector3d> points;
  for (int i = 0; i <= pieces; ++i) points.push_back(from + (to - from) * (double(i) / pieces));
  return chainThrough(points, r);
}

/// Cylinder of the tests: R = 5 mm, 100 mm long, N = 256 vertices around (at angles 2 pi k / N),
/// open ends. Its faces lie at the apothem R cos(pi / N) from the axis, face k's middle at angle
/// (2 k + 1) pi / N.
constexpr int kN = 256;
constexpr double kR = 5 * kMm, kLength = 100 * kMm, kRadius = 1 * kMm;
const double kApothem = kR * std::cos(kPi / kN);
const Vector3d kFaceMiddle(std::cos(kPi / kN), std::sin(kPi / kN), 0.0);

MeshObstacle cylinder() {
  return MeshObstacle(cannula::environment::cylinderMesh(kR, kLength, kN, 10, false), "cyl");
}

TEST(CollisionChecker, NoObstaclesMakesNoQueries) {
  CollisionChecker checker({});
  const CapsuleChain chain = straightChain({0, 0, 0}, {0, 0, 0.05}, 5, kRadius);
  EXPECT_FALSE(checker.collides(chain, Eigen::Isometry3d::Identity()));
  const ClearanceResult r = checker.clearance(chain, Eigen::Isometry3d::Identity());
  EXPECT_FALSE(r.in_collision);
  EXPECT_EQ(r.clearance, std::numeric_limits<double>::infinity());
  EXPECT_EQ(r.closest_capsule, -1);
  EXPECT_TRUE(r.contacts.empty());
  EXPECT_EQ(checker.queries(), 0u);
}

TEST(CollisionChecker, EmptyChainMakesNoQueries) {
  const MeshObstacle cyl = cylinder();
  CollisionChecker checker({&cyl});
  EXPECT_FALSE(checker.collides({}, Eigen::Isometry3d::Identity()));
  EXPECT_EQ(checker.clearance({}, Eigen::Isometry3d::Identity()).closest_capsule, -1);
  EXPECT_EQ(checker.queries(), 0u);
}

TEST(CollisionChecker, CentredChainInCylinderIsApothemMinusRadius) {
  const MeshObstacle cyl = cylinder();
  CollisionChecker checker({&cyl});
  const CapsuleChain chain = straightChain({0, 0, 10 * kMm}, {0, 0, 60 * kMm}, 5, kRadius);
  EXPECT_FALSE(checker.collides(chain, Eigen::Isometry3d::Identity()));
  const ClearanceResult r = checker.clearance(chain, Eigen::Isometry3d::Identity());
  EXPECT_FALSE(r.in_collision);
  EXPECT_NEAR(r.clearance, kApothem - kRadius, kTol);
  ASSERT_GE(r.closest_capsule, 0);
  ASSERT_LT(r.closest_capsule, 5);
  // The two points are the clearance apart, the robot's on the capsule's surface.
  EXPECT_NEAR((r.point_on_robot - r.point_on_obstacle).norm(), r.clearance, kTol);
  EXPECT_NEAR(Eigen::Vector2d(r.point_on_robot.x(), r.point_on_robot.y()).norm(), kRadius, kTol);
  EXPECT_NEAR(Eigen::Vector2d(r.point_on_obstacle.x(), r.point_on_obstacle.y()).norm(), kApothem,
              kTol);
  // The arc length is that of the robot's point (z - 10 mm here).
  EXPECT_NEAR(r.closest_arc_length, r.point_on_robot.z() - 10 * kMm, kTol);
  EXPECT_GT(checker.queries(), 0u);
}

TEST(CollisionChecker, OffsetTowardsFaceAndVertexMatchPolygonDistance) {
  const MeshObstacle cyl = cylinder();
  CollisionChecker checker({&cyl});
  for (double d_mm : {0.5, 1.0, 2.0, 3.5}) {
    const double d = d_mm * kMm;
    // Towards the middle of face 0: that face's plane is nearest, at apothem - d.
    const Vector3d face = d * kFaceMiddle;
    ClearanceResult r = checker.clearance(
        straightChain(face + Vector3d(0, 0, 10 * kMm), face + Vector3d(0, 0, 60 * kMm), 4, kRadius),
        Eigen::Isometry3d::Identity());
    EXPECT_FALSE(r.in_collision);
    EXPECT_NEAR(r.clearance, kApothem - d - kRadius, kTol) << d_mm;
    // The obstacle's point lies on face 0 (direction pi / N from the axis).
    EXPECT_NEAR(r.point_on_obstacle.head<2>().normalized().dot(kFaceMiddle.head<2>()), 1.0, 1e-12);
    // Towards vertex 0 (angle 0): the two faces beside it are at apothem - d cos(pi / N).
    const Vector3d vertex(d, 0, 0);
    r = checker.clearance(straightChain(vertex + Vector3d(0, 0, 10 * kMm),
                                        vertex + Vector3d(0, 0, 60 * kMm), 4, kRadius),
                          Eigen::Isometry3d::Identity());
    EXPECT_NEAR(r.clearance, kApothem - d * std::cos(kPi / kN) - kRadius, kTol) << d_mm;
  }
}

TEST(CollisionChecker, TiltedChainIsClosestAtItsEnd) {
  const MeshObstacle cyl = cylinder();
  CollisionChecker checker({&cyl});
  // From the axis at z = 10 mm to 2 mm towards face 0 at z = 60 mm: the far end is nearest.
  const double rho = 2 * kMm;
  const CapsuleChain chain =
      straightChain({0, 0, 10 * kMm}, rho * kFaceMiddle + Vector3d(0, 0, 60 * kMm), 5, kRadius);
  const ClearanceResult r = checker.clearance(chain, Eigen::Isometry3d::Identity());
  EXPECT_FALSE(r.in_collision);
  EXPECT_NEAR(r.clearance, kApothem - rho - kRadius, kTol);
  EXPECT_EQ(r.closest_capsule, 4);
  EXPECT_NEAR(r.closest_arc_length, chain.capsules.back().s_end, kTol);
  EXPECT_NEAR(r.point_on_obstacle.z(), 60 * kMm, kTol);
}

TEST(CollisionChecker, PushedIntoTheWallReportsTheCapsulesInContact) {
  const MeshObstacle cyl = cylinder();
  CollisionChecker checker({&cyl});
  // Radial offset towards face 0 grows linearly from 0 at z = 10 mm to 4.5 mm at z = 60 mm, in
  // ten capsules: capsule i reaches rho_i = 0.45 (i + 1) mm. It touches the wall when
  // apothem - rho_i <= r, i.e. rho_i >= 3.99981 mm: capsules 8 (4.05) and 9 (4.5).
  const CapsuleChain chain = straightChain(
      {0, 0, 10 * kMm}, 4.5 * kMm * kFaceMiddle + Vector3d(0, 0, 60 * kMm), 10, kRadius);
  EXPECT_TRUE(checker.collides(chain, Eigen::Isometry3d::Identity()));
  const ClearanceResult r = checker.clearance(chain, Eigen::Isometry3d::Identity());
  EXPECT_TRUE(r.in_collision);
  EXPECT_EQ(r.clearance, 0.0);
  ASSERT_EQ(r.contacts.size(), 2u);
  EXPECT_EQ(r.contacts[0].capsule, 8);
  EXPECT_EQ(r.contacts[1].capsule, 9);
  for (const auto& c : r.contacts) {
    const Capsule& cap = chain.capsules[c.capsule];
    EXPECT_NEAR(c.arc_length, 0.5 * (cap.s_begin + cap.s_end), kTol);
    // The contact point is on the wall, within the capsule.
    const double radial = c.point.head<2>().dot(kFaceMiddle.head<2>());
    EXPECT_NEAR(radial, kApothem, 1e-9);
    EXPECT_GE(c.point.z(), 10 * kMm);
    EXPECT_LE(c.point.z(), 60 * kMm + kRadius);
  }
  // Moved back by 0.6 mm the chain is free, with the closed-form clearance.
  const CapsuleChain back = straightChain(
      {0, 0, 10 * kMm}, 3.9 * kMm * kFaceMiddle + Vector3d(0, 0, 60 * kMm), 10, kRadius);
  EXPECT_FALSE(checker.collides(back, Eigen::Isometry3d::Identity()));
  EXPECT_NEAR(checker.clearance(back, Eigen::Isometry3d::Identity()).clearance,
              kApothem - 3.9 * kMm - kRadius, kTol);
}

TEST(CollisionChecker, CollidesAgreesWithClosedFormOverRandomOffsets) {
  const MeshObstacle cyl = cylinder();
  CollisionChecker checker({&cyl});
  std::mt19937 rng(20240611);
  std::uniform_real_distribution<double> offset(0.0, 4.5 * kMm), angle(0.0, 2 * kPi);
  int hits = 0;
  for (int trial = 0; trial < 200; ++trial) {
    // A sideways offset towards the middle of a random face k.
    const int k = static_cast<int>(angle(rng) / (2 * kPi) * kN) % kN;
    const double phi = (2 * k + 1) * kPi / kN, d = offset(rng);
    const Vector3d shift(d * std::cos(phi), d * std::sin(phi), 0);
    const double expected = kApothem - d - kRadius;
    if (std::abs(expected) < 1e-9) continue;
    const CapsuleChain chain = straightChain(shift + Vector3d(0, 0, 20 * kMm),
                                             shift + Vector3d(0, 0, 80 * kMm), 6, kRadius);
    const bool hit = checker.collides(chain, Eigen::Isometry3d::Identity());
    EXPECT_EQ(hit, expected < 0) << "trial " << trial << " d " << d;
    const ClearanceResult r = checker.clearance(chain, Eigen::Isometry3d::Identity());
    EXPECT_EQ(r.in_collision, hit);
    if (!hit) {
      EXPECT_NEAR(r.clearance, expected, kTol) << "trial " << trial;
    }
    hits += hit;
  }
  EXPECT_GT(hits, 10);
  EXPECT_LT(hits, 190);
}

TEST(CollisionChecker, ZeroLengthCapsuleIsASphere) {
  const MeshObstacle cyl = cylinder();
  CollisionChecker checker({&cyl});
  CapsuleChain chain;
  Capsule c;
  c.a = c.b = 2 * kMm * kFaceMiddle + Vector3d(0, 0, 50 * kMm);
  c.radius = kRadius;
  c.s_begin = c.s_end = 0.03;
  chain.capsules = {c};
  const ClearanceResult r = checker.clearance(chain, Eigen::Isometry3d::Identity());
  EXPECT_NEAR(r.clearance, kApothem - 2 * kMm - kRadius, kTol);
  EXPECT_EQ(r.closest_arc_length, 0.03);
}

TEST(CollisionChecker, BasePoseMovesTheChain) {
  const MeshObstacle cyl = cylinder();
  CollisionChecker checker({&cyl});
  // In the base frame the chain runs along +x; the base pose turns x onto the world's z and
  // shifts it 1.5 mm towards face 0, 10 mm up.
  const CapsuleChain chain = straightChain({0, 0, 0}, {50 * kMm, 0, 0}, 5, kRadius);
  Eigen::Isometry3d world_from_base =
      Eigen::Translation3d(1.5 * kMm * kFaceMiddle + Vector3d(0, 0, 10 * kMm)) *
      Eigen::AngleAxisd(-kPi / 2, Vector3d::UnitY());
  ASSERT_NEAR((world_from_base.linear() * Vector3d::UnitX() - Vector3d::UnitZ()).norm(), 0, 1e-15);
  ClearanceResult r = checker.clearance(chain, world_from_base);
  EXPECT_NEAR(r.clearance, kApothem - 1.5 * kMm - kRadius, kTol);
  // The points are in the world frame.
  EXPECT_GE(r.point_on_robot.z(), 10 * kMm - kTol);
  EXPECT_LE(r.point_on_robot.z(), 60 * kMm + kTol);
  // Another 2 mm along the same direction: 2 mm less clearance.
  world_from_base.pretranslate(2 * kMm * kFaceMiddle);
  r = checker.clearance(chain, world_from_base);
  EXPECT_NEAR(r.clearance, kApothem - 3.5 * kMm - kRadius, kTol);
  // Out of the tube's end the capsules leave the open cylinder: far from every triangle.
  EXPECT_FALSE(checker.collides(chain, Eigen::Translation3d(0, 0, 200 * kMm) * world_from_base));
}

TEST(CollisionChecker, BentTubeWithinPolygonAndSagittaBounds) {
  // Tube radius 5 mm around a centreline of radius 30 mm bent through 90 degrees.
  const double bend = 30 * kMm, rho = 5 * kMm, angle = kPi / 2;
  const int segments = 256, steps = 256;
  const MeshObstacle tube(cannula::environment::bentTubeMesh(bend, rho, angle, segments, steps),
                          "bend");
  CollisionChecker checker({&tube});
  // Capsules on chords of the centreline (R (1 - cos t), 0, R sin t), t in [0.05, angle - 0.05].
  for (int pieces : {8, 16, 64}) {
    std::vector<Vector3d> points;
    const double t0 = 0.05, t1 = angle - 0.05;
    for (int i = 0; i <= pieces; ++i) {
      const double t = t0 + (t1 - t0) * i / pieces;
      points.emplace_back(bend * (1 - std::cos(t)), 0.0, bend * std::sin(t));
    }
    const CapsuleChain chain = chainThrough(points, kRadius);
    const ClearanceResult r = checker.clearance(chain, Eigen::Isometry3d::Identity());
    ASSERT_FALSE(r.in_collision);
    // Chord midpoints are the sagitta inside the centreline: against the exact torus the
    // clearance would be rho - sagitta - r. The mesh lies inside the torus by at most the
    // polygon error plus the step chords' sagitta at the outer radius (bend + rho).
    const double dt = (t1 - t0) / pieces;
    const double sagitta = bend * (1 - std::cos(dt / 2));
    const double polygon = rho * (1 - std::cos(kPi / segments));
    const double step = (bend + rho) * (1 - std::cos(angle / steps / 2));
    const double exact_torus = rho - sagitta - kRadius;
    EXPECT_LE(r.clearance, exact_torus + kTol) << pieces;
    EXPECT_GE(r.clearance, exact_torus - polygon - step - kTol) << pieces;
    // The closest point is towards the bend's centre (+x side of the centreline).
    const Capsule& c = chain.capsules[r.closest_capsule];
    EXPECT_GE(r.closest_arc_length, c.s_begin);
    EXPECT_LE(r.closest_arc_length, c.s_end);
    EXPECT_FALSE(checker.collides(chain, Eigen::Isometry3d::Identity()));
  }
  // A chain 4.2 mm off the centreline towards the bend's centre touches the inner wall.
  std::vector<Vector3d> points;
  for (int i = 0; i <= 16; ++i) {
    const double t = 0.1 + (angle - 0.2) * i / 16;
    const double radius = bend - 4.2 * kMm;  // distance from the bend's centre (R, 0, 0)
    points.emplace_back(bend - radius * std::cos(t), 0.0, radius * std::sin(t));
  }
  EXPECT_TRUE(checker.collides(chainThrough(points, kRadius), Eigen::Isometry3d::Identity()));
}

TEST(CollisionChecker, BoxAtKnownOffsets) {
  // Box 10 x 20 x 30 mm centred at the origin: faces at x = +-5, y = +-10, z = +-15 mm.
  const MeshObstacle box(cannula::environment::boxMesh(Vector3d(10, 20, 30) * kMm), "box");
  CollisionChecker checker({&box});
  const auto mm = [](double x, double y, double z) { return Vector3d(x * kMm, y * kMm, z * kMm); };
  // Parallel to the +x face, 3 mm away: clearance 3 - 1 mm.
  ClearanceResult r = checker.clearance(straightChain(mm(8, -2, 0), mm(8, 2, 0), 2, kRadius),
                                        Eigen::Isometry3d::Identity());
  EXPECT_NEAR(r.clearance, 2 * kMm, kTol);
  EXPECT_NEAR(r.point_on_obstacle.x(), 5 * kMm, kTol);
  EXPECT_NEAR(r.point_on_robot.x(), 7 * kMm, kTol);
  // Pointing at the +x face from 3 mm: the nearest end is the chain's start.
  const CapsuleChain pointing = straightChain(mm(8, 1, 2), mm(20, 1, 2), 3, kRadius);
  r = checker.clearance(pointing, Eigen::Isometry3d::Identity());
  EXPECT_NEAR(r.clearance, 2 * kMm, kTol);
  EXPECT_EQ(r.closest_capsule, 0);
  EXPECT_NEAR(r.closest_arc_length, 0.0, kTol);
  EXPECT_NEAR((r.point_on_obstacle - mm(5, 1, 2)).norm(), 0.0, kTol);
  // Beside the edge x = 5, y = 10 (parallel to z), 3 and 4 mm off: distance 5 mm to the edge.
  r = checker.clearance(straightChain(mm(8, 14, -5), mm(8, 14, 5), 2, kRadius),
                        Eigen::Isometry3d::Identity());
  EXPECT_NEAR(r.clearance, 4 * kMm, kTol);
  // Diagonal to the corner (5, 10, 15) mm: a point at corner + (1, 2, 2) mm is 3 mm away.
  CapsuleChain ball;
  ball.capsules.resize(1);
  ball.capsules[0].a = ball.capsules[0].b = mm(6, 12, 17);
  ball.capsules[0].radius = 0.5 * kMm;
  r = checker.clearance(ball, Eigen::Isometry3d::Identity());
  EXPECT_NEAR(r.clearance, 2.5 * kMm, kTol);
  // Crossing the +x face: a collision, one contact.
  const CapsuleChain crossing = straightChain(mm(0, 0, 0), mm(10, 0, 0), 1, kRadius);
  EXPECT_TRUE(checker.collides(crossing, Eigen::Isometry3d::Identity()));
  r = checker.clearance(crossing, Eigen::Isometry3d::Identity());
  EXPECT_TRUE(r.in_collision);
  ASSERT_EQ(r.contacts.size(), 1u);
  EXPECT_EQ(r.contacts[0].capsule, 0);
  // Just touching (0.5 um gap) is free, 0.5 um inside collides.
  EXPECT_FALSE(checker.collides(straightChain(mm(6.0005, 0, 0), mm(9, 0, 0), 1, kRadius),
                                Eigen::Isometry3d::Identity()));
  EXPECT_TRUE(checker.collides(straightChain(mm(5.9995, 0, 0), mm(9, 0, 0), 1, kRadius),
                               Eigen::Isometry3d::Identity()));
}

/// Distance from point p to the solid axis-aligned box of half sizes h centred at the origin.
double pointBoxDistance(const Vector3d& p, const Vector3d& h) {
  return (p.cwiseAbs() - h).cwiseMax(0.0).norm();
}

TEST(CollisionChecker, RandomCapsulesAgainstBoxMatchTernarySearch) {
  // Outside a convex solid the distance along a segment is convex in the segment's parameter,
  // so a ternary search on the exact point-box distance gives the segment's distance.
  const Vector3d half = Vector3d(4, 6, 3) * kMm;
  const MeshObstacle box(cannula::environment::boxMesh(2 * half), "box");
  CollisionChecker checker({&box});
  std::mt19937 rng(7);
  std::uniform_real_distribution<double> coord(-12 * kMm, 12 * kMm), rad(0.1 * kMm, 2 * kMm);
  int free = 0, hits = 0;
  for (int trial = 0; trial < 400; ++trial) {
    const Vector3d a(coord(rng), coord(rng), coord(rng)), b(coord(rng), coord(rng), coord(rng));
    // Both ends outside the box: the surface's distance is then the solid's.
    if (pointBoxDistance(a, half) == 0.0 || pointBoxDistance(b, half) == 0.0) continue;
    double lo = 0.0, hi = 1.0;
    const auto f = [&](double t) { return pointBoxDistance(a + t * (b - a), half); };
    for (int it = 0; it < 200; ++it) {
      const double m1 = lo + (hi - lo) / 3, m2 = hi - (hi - lo) / 3;
      if (f(m1) < f(m2)) {
        hi = m2;
      } else {
        lo = m1;
      }
    }
    const double r = rad(rng);
    const double expected = f(0.5 * (lo + hi)) - r;
    if (std::abs(expected) < 1e-9) continue;
    CapsuleChain chain;
    chain.capsules.resize(1);
    chain.capsules[0].a = a;
    chain.capsules[0].b = b;
    chain.capsules[0].radius = r;
    chain.capsules[0].s_end = (b - a).norm();
    const ClearanceResult res = checker.clearance(chain, Eigen::Isometry3d::Identity());
    EXPECT_EQ(res.in_collision, expected < 0) << trial;
    EXPECT_EQ(checker.collides(chain, Eigen::Isometry3d::Identity()), expected < 0) << trial;
    if (expected > 0) {
      EXPECT_NEAR(res.clearance, expected, 1e-12) << trial;
      // The reported points realise the clearance; the obstacle's is on the box's surface.
      EXPECT_NEAR((res.point_on_robot - res.point_on_obstacle).norm(), res.clearance, 1e-12);
      EXPECT_NEAR((res.point_on_obstacle.cwiseAbs() - half).maxCoeff(), 0.0, 1e-15);
      EXPECT_NEAR(pointBoxDistance(res.point_on_robot, half), res.clearance, 1e-12);
      ++free;
    } else {
      ++hits;
    }
  }
  EXPECT_GT(free, 50);
  EXPECT_GT(hits, 50);
}

TEST(CollisionChecker, OneObstacleSharedByThreads) {
  const MeshObstacle cyl = cylinder();
  std::vector<double> results(4, 0.0);
  std::vector<std::thread> threads;
  for (int t = 0; t < 4; ++t) {
    threads.emplace_back([&, t] {
      CollisionChecker checker({&cyl});
      const double d = 0.5 * t * kMm;
      const Vector3d shift = d * kFaceMiddle;
      double worst = 0.0;
      for (int i = 0; i < 50; ++i) {
        const CapsuleChain chain = straightChain(shift + Vector3d(0, 0, (10 + i * 0.1) * kMm),
                                                 shift + Vector3d(0, 0, 60 * kMm), 5, kRadius);
        const double c = checker.clearance(chain, Eigen::Isometry3d::Identity()).clearance;
        worst = std::max(worst, std::abs(c - (kApothem - d - kRadius)));
      }
      results[t] = worst;
    });
  }
  for (auto& th : threads) th.join();
  for (double w : results) EXPECT_LT(w, kTol);
}

TEST(CollisionChecker, SeveralObstaclesTakeTheNearest) {
  TriangleMesh left = cannula::environment::boxMesh(Vector3d(10, 10, 10) * kMm);
  TriangleMesh right = left;
  for (auto& v : left.vertices) v.x() -= 20 * kMm;
  for (auto& v : right.vertices) v.x() += 30 * kMm;
  const MeshObstacle a(left, "left"), b(right, "right");
  CollisionChecker checker({&a, &b});
  // A sphere at x = 0: 15 mm to the left box's face, 25 mm to the right one's.
  CapsuleChain ball;
  ball.capsules.resize(1);
  ball.capsules[0].radius = kRadius;
  EXPECT_NEAR(checker.clearance(ball, Eigen::Isometry3d::Identity()).clearance, 14 * kMm, kTol);
  ball.capsules[0].a = ball.capsules[0].b = Vector3d(12 * kMm, 0, 0);
  EXPECT_NEAR(checker.clearance(ball, Eigen::Isometry3d::Identity()).clearance, 12 * kMm, kTol);
}

TEST(CollisionChecker, ChainLengthMayChangeBetweenCalls) {
  const MeshObstacle cyl = cylinder();
  CollisionChecker checker({&cyl});
  for (int pieces : {3, 12, 1, 7}) {
    const CapsuleChain chain = straightChain(
        {0, 0, 10 * kMm}, 2 * kMm * kFaceMiddle + Vector3d(0, 0, 60 * kMm), pieces, kRadius);
    const ClearanceResult r = checker.clearance(chain, Eigen::Isometry3d::Identity());
    EXPECT_NEAR(r.clearance, kApothem - 2 * kMm - kRadius, kTol) << pieces;
    EXPECT_EQ(r.closest_capsule, pieces - 1);
    EXPECT_FALSE(checker.collides(chain, Eigen::Isometry3d::Identity()));
  }
}

/// Distance from a point inside the axis-aligned box of half sizes h (centred at the origin) to
/// its surface.
double insideBoxDistance(const Vector3d& p, const Vector3d& h) {
  return (h - p.cwiseAbs()).minCoeff();
}

TEST(CollisionChecker, InsideASolidMeshCollides) {
  using cannula::environment::MeshInterior;
  // Box 10 x 20 x 30 mm centred at the origin, closed.
  const Vector3d half = Vector3d(5, 10, 15) * kMm;
  const TriangleMesh mesh = cannula::environment::boxMesh(2 * half);
  const MeshObstacle solid(mesh, "solid box", MeshInterior::Occupied);
  const MeshObstacle wall(mesh, "box wall");  // MeshInterior::Free, the default
  ASSERT_TRUE(solid.closed());
  EXPECT_TRUE(solid.solid());
  EXPECT_FALSE(wall.solid());
  CollisionChecker in_solid({&solid}), in_wall({&wall});
  const Eigen::Isometry3d I = Eigen::Isometry3d::Identity();
  // Wholly inside, from the centre (rays from it along the diagonals meet vertices and edges)
  // to (2, 2, 5) mm, touching no face: its distance to the surface is 3 mm at the far end.
  const Vector3d far_end = Vector3d(2, 2, 5) * kMm;
  const CapsuleChain inside = straightChain(Vector3d::Zero(), far_end, 3, kRadius);
  EXPECT_TRUE(in_solid.collides(inside, I));
  ClearanceResult r = in_solid.clearance(inside, I);
  EXPECT_TRUE(r.in_collision);
  EXPECT_EQ(r.clearance, 0.0);
  ASSERT_EQ(r.contacts.size(), 3u);
  for (int i = 0; i < 3; ++i) {
    EXPECT_EQ(r.contacts[i].capsule, i);
    // The contact point is the capsule's axis start: inside the box, on the axis.
    EXPECT_TRUE((r.contacts[i].point - inside.capsules[i].a).norm() == 0.0);
    EXPECT_GT(insideBoxDistance(r.contacts[i].point, half), 0.0);
  }
  EXPECT_EQ(r.closest_capsule, 0);
  // The lumen's semantics: inside a wall is free, at the closed-form distance to the surface.
  EXPECT_FALSE(in_wall.collides(inside, I));
  r = in_wall.clearance(inside, I);
  EXPECT_FALSE(r.in_collision);
  EXPECT_NEAR(r.clearance, insideBoxDistance(far_end, half) - kRadius, kTol);
  // Outside the solid box, 3 mm off its +x face: free, clearance 3 - 1 mm as for the surface.
  const CapsuleChain outside =
      straightChain(Vector3d(8, -2, 0) * kMm, Vector3d(8, 2, 0) * kMm, 2, kRadius);
  EXPECT_FALSE(in_solid.collides(outside, I));
  r = in_solid.clearance(outside, I);
  EXPECT_FALSE(r.in_collision);
  EXPECT_NEAR(r.clearance, 2 * kMm, kTol);
  EXPECT_NEAR(r.point_on_obstacle.x(), 5 * kMm, kTol);
  // Crossing a face: surface contacts as before.
  const CapsuleChain crossing =
      straightChain(Vector3d::Zero(), Vector3d(10, 0, 0) * kMm, 1, kRadius);
  EXPECT_TRUE(in_solid.collides(crossing, I));
  EXPECT_EQ(in_solid.clearance(crossing, I).contacts.size(), 1u);
  // Two runs of capsules (the second does not start where the first ends): the first outside,
  // the second inside. Only the second run's capsules are in contact.
  CapsuleChain two = outside;
  const CapsuleChain second =
      straightChain(Vector3d(-1, 0, 0) * kMm, Vector3d(1, 0, 0) * kMm, 2, kRadius);
  two.capsules.insert(two.capsules.end(), second.capsules.begin(), second.capsules.end());
  EXPECT_TRUE(in_solid.collides(two, I));
  r = in_solid.clearance(two, I);
  EXPECT_TRUE(r.in_collision);
  ASSERT_EQ(r.contacts.size(), 2u);
  EXPECT_EQ(r.contacts[0].capsule, 2);
  EXPECT_EQ(r.contacts[1].capsule, 3);
  EXPECT_FALSE(in_wall.collides(two, I));
  // Grown capsules (validWithClearance's query) still collide inside.
  CapsuleChain grown = inside;
  for (auto& c : grown.capsules) c.radius = 0.1 * kMm;
  EXPECT_TRUE(in_solid.collides(grown, I));
  // Moved by the base pose out of the box (+20 mm in x): free; its start, now at x = 20 mm, is
  // the nearest point, 20 - 5 - 1 mm from the +x face.
  Eigen::Isometry3d moved = I;
  moved.translation() = Vector3d(20, 0, 0) * kMm;
  EXPECT_FALSE(in_solid.collides(inside, moved));
  EXPECT_NEAR(in_solid.clearance(inside, moved).clearance, 14 * kMm, kTol);
}

TEST(CollisionChecker, OpenObstacleMeshesAreSurfacesOnly) {
  using cannula::environment::MeshInterior;
  // The box without its +z face (the two triangles whose vertices all have z = +15 mm): open,
  // so its inside is free.
  const Vector3d half = Vector3d(5, 10, 15) * kMm;
  TriangleMesh open = cannula::environment::boxMesh(2 * half);
  std::vector<std::array<int, 3>> kept;
  for (const auto& t : open.triangles) {
    bool top = true;
    for (int k : t) top = top && open.vertices[static_cast<std::size_t>(k)].z() > 0.0;
    if (!top) kept.push_back(t);
  }
  ASSERT_EQ(kept.size(), 10u);
  open.triangles = kept;
  const MeshObstacle obstacle(open, "open box", MeshInterior::Occupied);
  EXPECT_FALSE(obstacle.closed());
  EXPECT_FALSE(obstacle.solid());
  CollisionChecker checker({&obstacle});
  const Eigen::Isometry3d I = Eigen::Isometry3d::Identity();
  const Vector3d far_end = Vector3d(2, 2, 5) * kMm;
  const CapsuleChain inside = straightChain(Vector3d::Zero(), far_end, 3, kRadius);
  EXPECT_FALSE(checker.collides(inside, I));
  const ClearanceResult r = checker.clearance(inside, I);
  EXPECT_FALSE(r.in_collision);
  EXPECT_NEAR(r.clearance, insideBoxDistance(far_end, half) - kRadius, kTol);
}

TEST(CollisionChecker, InsideOtherClosedSolids) {
  using cannula::environment::MeshInterior;
  const Eigen::Isometry3d I = Eigen::Isometry3d::Identity();
  // A capped cylinder (R 5 mm, 100 mm): a chain along its axis is inside; the uncapped one is
  // open and leaves it free.
  const MeshObstacle capped(cannula::environment::cylinderMesh(kR, kLength, kN, 10, true), "capped",
                            MeshInterior::Occupied);
  const MeshObstacle uncapped(cannula::environment::cylinderMesh(kR, kLength, kN, 10, false),
                              "uncapped", MeshInterior::Occupied);
  ASSERT_TRUE(capped.solid());
  ASSERT_FALSE(uncapped.solid());
  const CapsuleChain axis = straightChain({0, 0, 10 * kMm}, {0, 0, 60 * kMm}, 5, kRadius);
  CollisionChecker in_capped({&capped}), in_uncapped({&uncapped});
  EXPECT_TRUE(in_capped.collides(axis, I));
  EXPECT_TRUE(in_capped.clearance(axis, I).in_collision);
  EXPECT_FALSE(in_uncapped.collides(axis, I));
  EXPECT_NEAR(in_uncapped.clearance(axis, I).clearance, kApothem - kRadius, kTol);
  // A closed torus (bend radius 40 mm, tube 6 mm, in the x-z plane around (40, 0, 0) mm): a
  // short chain on its centreline collides. One through the hole, along y at the bend's centre,
  // is free: 34 mm from the inner ring of vertices, whose chords come closer by at most
  // 34 (1 - cos(pi / 128)) mm.
  const MeshObstacle torus(cannula::environment::bentTubeMesh(40 * kMm, 6 * kMm, 2 * kPi, 64, 128),
                           "torus", MeshInterior::Occupied);
  ASSERT_TRUE(torus.solid());
  CollisionChecker in_torus({&torus});
  const CapsuleChain on_centreline = straightChain({0, 0, 0}, {0, 0, 2 * kMm}, 2, 0.5 * kMm);
  EXPECT_TRUE(in_torus.collides(on_centreline, I));
  const CapsuleChain hole =
      straightChain({40 * kMm, -1 * kMm, 0}, {40 * kMm, 1 * kMm, 0}, 2, 0.5 * kMm);
  EXPECT_FALSE(in_torus.collides(hole, I));
  const double c = in_torus.clearance(hole, I).clearance;
  EXPECT_LE(c, 33.5 * kMm + kTol);
  EXPECT_GE(c, 34 * kMm * std::cos(kPi / 128) - 0.5 * kMm - kTol);
}

TEST(CollisionChecker, CollidesExactlyWhenTheDistanceIsWithinTheRadius) {
  // The collision test walks the mesh's tree with its own bounding-volume test; the distance
  // (FCL's distance traversal, a separate path) says what it must find: a capsule of radius r
  // collides exactly when its segment's distance to the mesh is at most r.
  const MeshObstacle tube(cannula::environment::bentTubeMesh(30 * kMm, 5 * kMm, kPi, 48, 96),
                          "bend");
  CollisionChecker checker({&tube});
  std::mt19937 rng(2026);
  std::uniform_real_distribution<double> coord(-10 * kMm, 40 * kMm), step(-6 * kMm, 6 * kMm),
      rad(0.0, 4 * kMm);
  int hits = 0, misses = 0;
  for (int trial = 0; trial < 3000; ++trial) {
    const Vector3d a(coord(rng), coord(rng) * 0.4 - 4 * kMm, coord(rng));
    const Vector3d b = a + Vector3d(step(rng), step(rng), step(rng));
    CapsuleChain chain = straightChain(a, b, 1, 0.0);
    const double distance = checker.clearance(chain, Eigen::Isometry3d::Identity()).clearance;
    const double r = rad(rng);
    if (std::abs(distance - r) < 1e-12) continue;
    chain.capsules[0].radius = r;
    const bool expected = distance <= r;
    EXPECT_EQ(checker.collides(chain, Eigen::Isometry3d::Identity()), expected)
        << "distance " << distance << " radius " << r;
    (expected ? hits : misses) += 1;
  }
  EXPECT_GT(hits, 300);
  EXPECT_GT(misses, 300);
}

TEST(CollisionChecker, RefusesBadInput) {
  TriangleMesh empty;
  EXPECT_THROW(MeshObstacle(empty, "empty"), cannula::Error);
  EXPECT_THROW(CollisionChecker({nullptr}), cannula::Error);
  const MeshObstacle cyl = cylinder();
  CollisionChecker checker({&cyl});
  CapsuleChain chain = straightChain({0, 0, 0.01}, {0, 0, 0.02}, 1, kRadius);
  chain.capsules[0].a.x() = std::numeric_limits<double>::quiet_NaN();
  EXPECT_THROW(checker.collides(chain, Eigen::Isometry3d::Identity()), cannula::Error);
  chain = straightChain({0, 0, 0.01}, {0, 0, 0.02}, 1, -1.0);
  EXPECT_THROW(checker.clearance(chain, Eigen::Isometry3d::Identity()), cannula::Error);
}

TEST(CollisionChecker, QueriesAreCounted) {
  const MeshObstacle cyl = cylinder();
  CollisionChecker checker({&cyl});
  const CapsuleChain chain = straightChain({0, 0, 10 * kMm}, {0, 0, 60 * kMm}, 5, kRadius);
  checker.collides(chain, Eigen::Isometry3d::Identity());
  const std::size_t after_collide = checker.queries();
  EXPECT_GE(after_collide, 1u);
  EXPECT_LE(after_collide, 5u);
  checker.clearance(chain, Eigen::Isometry3d::Identity());
  // Free: five distance queries and no collision test.
  EXPECT_EQ(checker.queries(), after_collide + 5u);
  // In collision: the distance queries stop at the first contact, then every capsule is tested.
  const std::size_t before = checker.queries();
  const CapsuleChain touching =
      straightChain(4.5 * kMm * kFaceMiddle + Vector3d(0, 0, 10 * kMm),
                    4.5 * kMm * kFaceMiddle + Vector3d(0, 0, 60 * kMm), 5, kRadius);
  EXPECT_EQ(checker.clearance(touching, Eigen::Isometry3d::Identity()).contacts.size(), 5u);
  EXPECT_LE(checker.queries(), before + 10u);
}

}  // namespace

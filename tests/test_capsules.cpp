// Capsule chains around the backbone (containment, error, refusals) and the analytic meshes of
// primitives.hpp.

#include <algorithm>
#include <cmath>
#include <limits>
#include <map>
#include <utility>
#include <vector>

#include "cannula/environment/capsules.hpp"
#include "cannula/environment/primitives.hpp"
#include "test_helpers.hpp"

namespace cannula::test {
namespace {

using environment::Capsule;
using environment::CapsuleChain;
using environment::TriangleMesh;

double segmentDistance(const Eigen::Vector3d& p, const Eigen::Vector3d& a,
                       const Eigen::Vector3d& b) {
  const Eigen::Vector3d ab = b - a;
  const double len2 = ab.squaredNorm();
  const double t = len2 > 0.0 ? std::clamp((p - a).dot(ab) / len2, 0.0, 1.0) : 0.0;
  return (p - (a + t * ab)).norm();
}

// The backbone piece of positive length containing arc length s (the first one at a boundary).
int linkAt(const RobotModel& model, const KinematicsData& data, double s) {
  const std::vector<Link>& pieces = backbonePieces(model, data);
  for (std::size_t j = 0; j < pieces.size(); ++j) {
    const Link& link = pieces[j];
    if (link.length > 0.0 && s >= link.s_begin - 1e-15 && s <= link.s_begin + link.length + 1e-15)
      return static_cast<int>(j);
  }
  return -1;
}

int outermost(std::uint32_t present) {
  for (int i = 0; i < kMaxTubes; ++i)
    if (present & (1u << i)) return i;
  return -1;
}

// Outer radius of the tube that a capsule wraps (the outermost present at its middle).
double tubeRadiusOf(const RobotModel& model, const KinematicsData& data, const Capsule& c) {
  const int j = linkAt(model, data, 0.5 * (c.s_begin + c.s_end));
  EXPECT_GE(j, 0);
  return 0.5 * model.tube(outermost(backbonePieces(model, data)[j].present)).spec.outer_diameter;
}

// The exact backbone point at arc length s.
Eigen::Vector3d backboneAt(const RobotModel& model, const KinematicsData& data, double s) {
  const int j = linkAt(model, data, s);
  EXPECT_GE(j, 0);
  const Link& piece = backbonePieces(model, data)[j];
  const double ds = std::clamp(s - piece.s_begin, 0.0, piece.length);
  return (data.link_frames[j] * arcTransform(data.link_curvature[j], ds)).translation();
}

double tipArcLength(const RobotModel& model, const KinematicsData& data) {
  const std::vector<Link>& pieces = backbonePieces(model, data);
  return pieces.empty() ? 0.0 : pieces.back().s_begin + pieces.back().length;
}

// The sagitta written with the cosine (independent of the library's formula), in long double
// so that the cancellation in 1 - cos stays below the double rounding of the library's.
double referenceSagitta(double kappa, double c) {
  if (kappa == 0.0) return 0.0;
  if (kappa * c >= 2.0 * kPi) return 2.0 / kappa;  // past a whole circle: the diameter
  const long double k = kappa;
  return static_cast<double>((1.0L - std::cos(0.5L * k * c)) / k);
}

// Every check of the capsule chain that holds for any robot and configuration.
void checkChain(const RobotModel& model, const KinematicsData& data, const CapsuleChain& chain,
                double max_length) {
  const double tip = tipArcLength(model, data);
  if (tip == 0.0) {
    EXPECT_TRUE(chain.capsules.empty());
    return;
  }
  ASSERT_FALSE(chain.capsules.empty());
  // Contiguous cover of [0, tip], in order, each piece no longer than asked.
  EXPECT_EQ(chain.capsules.front().s_begin, 0.0);
  EXPECT_NEAR(chain.capsules.back().s_end, tip, 1e-15);
  EXPECT_TRUE(near(chain.capsules.front().a, data.link_frames.front().translation(), 0.0));
  EXPECT_TRUE(near(chain.capsules.back().b, data.link_frames.back().translation(), 1e-15));
  double largest_sagitta = 0.0;
  for (std::size_t i = 0; i < chain.capsules.size(); ++i) {
    const Capsule& c = chain.capsules[i];
    EXPECT_GT(c.s_end, c.s_begin);
    EXPECT_LE(c.s_end - c.s_begin, max_length * (1.0 + 1e-12));
    if (i > 0) {
      EXPECT_EQ(c.s_begin, chain.capsules[i - 1].s_end) << "gap before capsule " << i;
      EXPECT_TRUE(near(c.a, chain.capsules[i - 1].b, 1e-15)) << "capsule " << i;
    }
    // The end points are on the backbone.
    EXPECT_TRUE(near(c.a, backboneAt(model, data, c.s_begin), 1e-14));
    EXPECT_TRUE(near(c.b, backboneAt(model, data, c.s_end), 1e-14));
    const double tube_radius = tubeRadiusOf(model, data, c);
    const double sagitta = c.radius - tube_radius;
    EXPECT_GE(sagitta, 0.0);
    largest_sagitta = std::max(largest_sagitta, sagitta);
    // The sagitta is that of the piece's arc.
    const int j = linkAt(model, data, 0.5 * (c.s_begin + c.s_end));
    const double kappa = data.link_curvature[j].norm();
    EXPECT_NEAR(sagitta, referenceSagitta(kappa, c.s_end - c.s_begin), 1e-14 * sagitta + 1e-18);
    // Points inside the piece lie within the sagitta of the chord, and the middle one attains
    // it (the bound is tight).
    for (double t : {0.0, 0.01, 0.1, 0.25, 1.0 / 3.0, 0.5, 0.6, 0.9, 0.999, 1.0}) {
      const Eigen::Vector3d p = backboneAt(model, data, c.s_begin + t * (c.s_end - c.s_begin));
      const double d = segmentDistance(p, c.a, c.b);
      EXPECT_LE(d, sagitta + 1e-12) << "capsule " << i << " t " << t;
      if (t == 0.5 && kappa * (c.s_end - c.s_begin) <= 2.0 * kPi) {
        EXPECT_NEAR(d, sagitta, 1e-12);
      }
    }
  }
  EXPECT_NEAR(chain.max_error, largest_sagitta, 1e-16);
  // The densely sampled backbone lies in the capsules that cover its arc length.
  for (const BackbonePoint& point : sampleBackbone(model, data, 2e-4)) {
    int covering = 0;
    for (const Capsule& c : chain.capsules) {
      if (point.s < c.s_begin - 1e-12 || point.s > c.s_end + 1e-12) continue;
      ++covering;
      const double d = segmentDistance(point.frame.translation(), c.a, c.b);
      EXPECT_LE(d, c.radius - tubeRadiusOf(model, data, c) + 1e-12) << "s " << point.s;
    }
    EXPECT_GE(covering, 1) << "s " << point.s;
  }
}

TEST(Capsules, ContainTheBackboneOfRandomConfigurations) {
  for (const RobotSpec& spec : {seedPrototypeSpec(), threeTubeSpec()}) {
    const RobotModel model(spec);
    KinematicsData data(model);
    std::mt19937_64 rng(20261214);
    int checked = 0;
    for (int trial = 0; trial < 25; ++trial) {
      const Configuration q = randomConfiguration(model, rng);
      const FkResult fk = forwardKinematics(model, data, q);
      ASSERT_NE(fk.status, FkStatus::OutsideJointLimits);
      for (double max_length : {1e-3, 7e-3, 30e-3, 1.0}) {
        SCOPED_TRACE(spec.name + " trial " + std::to_string(trial) + " max_length " +
                     std::to_string(max_length));
        const CapsuleChain chain = environment::sweptBackbone(model, data, max_length);
        checkChain(model, data, chain, max_length);
        ++checked;
      }
    }
    EXPECT_EQ(checked, 100);
  }
}

TEST(Capsules, NamedPosesOfTheSeedPrototype) {
  const RobotModel model(seedPrototypeSpec());
  KinematicsData data(model);
  for (const Configuration& q : {fullOverlap(), partialOverlap(), seedPose(0.0, 92.3, 0.0)}) {
    ASSERT_EQ(forwardKinematics(model, data, q).status, FkStatus::Ok);
    for (double max_length : {0.5e-3, 5e-3, 0.2}) {
      const CapsuleChain chain = environment::sweptBackbone(model, data, max_length);
      checkChain(model, data, chain, max_length);
    }
  }
}

RobotSpec oneCurvedTube(double curvature_per_mm) {
  RobotSpec s;
  s.name = "one-curved";
  s.tubes = {makeTube("only", 2.0, 1.0, 10.0, 64.0, curvature_per_mm)};
  return s;
}

// Fully extended: a 10 mm straight link, then a 64 mm arc of curvature 10/m.
TEST(Capsules, ErrorIsTheLargestSagittaAndFallsWithTheSquareOfTheLength) {
  const RobotModel model(oneCurvedTube(0.01));
  KinematicsData data(model);
  Configuration q;
  q.translation = TubeVector::Zero(1);
  q.rotation = TubeVector::Constant(1, 0.3);
  ASSERT_EQ(forwardKinematics(model, data, q).status, FkStatus::Ok);
  const double kappa = 10.0;
  double previous = 0.0;
  for (double max_length : {16e-3, 8e-3, 4e-3, 2e-3, 1e-3}) {
    const CapsuleChain chain = environment::sweptBackbone(model, data, max_length);
    checkChain(model, data, chain, max_length);
    // The pieces of the arc are exactly max_length long (it divides 64 mm).
    EXPECT_NEAR(chain.max_error, referenceSagitta(kappa, max_length), 1e-14 * chain.max_error);
    EXPECT_LE(chain.max_error, kappa * max_length * max_length / 8.0);
    if (previous > 0.0) {
      EXPECT_NEAR(previous / chain.max_error, 4.0, 0.01);
    }
    previous = chain.max_error;
  }
  // The seed prototype: halving a small length divides the error by about 4 (link lengths are
  // not multiples of it, hence the looser bound).
  const RobotModel seed(seedPrototypeSpec());
  KinematicsData seed_data(seed);
  ASSERT_EQ(forwardKinematics(seed, seed_data, partialOverlap()).status, FkStatus::Ok);
  const double e1 = environment::sweptBackbone(seed, seed_data, 1e-3).max_error;
  const double e2 = environment::sweptBackbone(seed, seed_data, 0.5e-3).max_error;
  EXPECT_GT(e1, 0.0);
  EXPECT_NEAR(e1 / e2, 4.0, 0.4);
}

// Pieces longer than a whole turn of the arc (curvature 200/m: a circle is 31 mm) still contain
// it, with the diameter as their bound.
TEST(Capsules, PiecesLongerThanACircle) {
  const RobotModel model(oneCurvedTube(0.2));
  KinematicsData data(model);
  Configuration q;
  q.translation = TubeVector::Zero(1);
  q.rotation = TubeVector::Constant(1, -1.0);
  ASSERT_EQ(forwardKinematics(model, data, q).status, FkStatus::Ok);
  for (double max_length : {1.0, 40e-3, 31e-3, 20e-3, 5e-3}) {
    SCOPED_TRACE("max_length " + std::to_string(max_length));
    const CapsuleChain chain = environment::sweptBackbone(model, data, max_length);
    checkChain(model, data, chain, max_length);
    EXPECT_LE(chain.max_error, 2.0 / 200.0 * (1.0 + 1e-15));
  }
  EXPECT_NEAR(environment::sweptBackbone(model, data, 1.0).max_error, 2.0 / 200.0, 1e-15);
}

TEST(Capsules, CountIsExactAndTinyLengthsAreRefusedBeforeAllocating) {
  const RobotModel model(seedPrototypeSpec());
  KinematicsData data(model);
  std::mt19937_64 rng(11);
  for (int trial = 0; trial < 20; ++trial) {
    ASSERT_EQ(forwardKinematics(model, data, randomConfiguration(model, rng)).status, FkStatus::Ok);
    for (const double c : {5e-3, 2e-3, 7e-4})
      EXPECT_EQ(environment::capsuleCount(model, data, c),
                static_cast<double>(environment::sweptBackbone(model, data, c).capsules.size()));
  }
  double length = 0.0;
  for (const Link& piece : backbonePieces(model, data)) length += piece.length;
  if (length > 0.0) {
    EXPECT_GE(environment::capsuleCount(model, data, 1e-12), length / 1e-12);
    EXPECT_THROW(environment::sweptBackbone(model, data, 1e-9), Error);
  }
}

TEST(Capsules, CapsuleLengthForErrorRoundTrip) {
  for (double kappa : {1e-12, 1e-6, 0.1, 5.0, 13.8, 100.0, 1e3}) {
    for (double error : {1e-12, 1e-9, 1e-6, 1e-5, 1e-4, 1e-3, 1e-2}) {
      SCOPED_TRACE("kappa " + std::to_string(kappa) + " error " + std::to_string(error));
      const double c = environment::capsuleLengthForError(kappa, error);
      ASSERT_TRUE(std::isfinite(c));
      ASSERT_GT(c, 0.0);
      if (0.5 * kappa * error >= 1.0) {
        EXPECT_DOUBLE_EQ(c, 2.0 * kPi / kappa);  // any length does: the whole circle
        continue;
      }
      const double half = std::sin(0.25 * kappa * c);
      const double sagitta = 2.0 * half * half / kappa;
      EXPECT_LE(sagitta, error * (1.0 + 1e-15));
      EXPECT_GE(sagitta, error * (1.0 - 1e-9));
      if (kappa * c < 1e-2) {
        EXPECT_NEAR(c, std::sqrt(8.0 * error / kappa), 1e-4 * c);
      }
    }
  }
  EXPECT_EQ(environment::capsuleLengthForError(0.0, 1e-4), std::numeric_limits<double>::infinity());
  // Used as the capsule length, it keeps the chain's error below the bound.
  const RobotModel model(oneCurvedTube(0.01));
  KinematicsData data(model);
  Configuration q;
  q.translation = TubeVector::Zero(1);
  q.rotation = TubeVector::Zero(1);
  ASSERT_EQ(forwardKinematics(model, data, q).status, FkStatus::Ok);
  for (double error : {1e-6, 1e-5, 1e-4}) {
    const double c = environment::capsuleLengthForError(10.0, error);
    const CapsuleChain chain = environment::sweptBackbone(model, data, c);
    EXPECT_LE(chain.max_error, error * (1.0 + 1e-14));
    checkChain(model, data, chain, c);
  }
  for (double bad : {0.0, -1e-3, std::nan(""), std::numeric_limits<double>::infinity()})
    EXPECT_THROW(environment::capsuleLengthForError(1.0, bad), Error);
  EXPECT_THROW(environment::capsuleLengthForError(-1.0, 1e-3), Error);
  EXPECT_THROW(environment::capsuleLengthForError(std::nan(""), 1e-3), Error);
}

RobotSpec straightTwoTubes() {
  RobotSpec s;
  s.name = "straight";
  s.tubes = {makeTube("outer", 2.39, 2.01, 100.0, 60.0, 0.0),
             makeTube("inner", 1.60, 0.0, 200.0, 85.0, 0.0)};
  return s;
}

TEST(Capsules, StraightRobotHasTheTubeRadiiAndNoError) {
  const RobotModel model(straightTwoTubes());
  KinematicsData data(model);
  std::mt19937_64 rng(7);
  for (int trial = 0; trial < 20; ++trial) {
    ASSERT_EQ(forwardKinematics(model, data, randomConfiguration(model, rng)).status, FkStatus::Ok);
    const CapsuleChain chain = environment::sweptBackbone(model, data, 10e-3);
    checkChain(model, data, chain, 10e-3);
    EXPECT_EQ(chain.max_error, 0.0);
    for (const Capsule& c : chain.capsules) {
      EXPECT_EQ(c.radius, tubeRadiusOf(model, data, c));
      EXPECT_EQ((c.b - c.a).head<2>().norm(), 0.0);  // along the z axis
    }
  }
}

TEST(Capsules, RadiusIsThatOfTheOutermostTubePresent) {
  // Straight: exact radii on each side of the outer tube's distal end.
  {
    const RobotModel model(straightTwoTubes());
    KinematicsData data(model);
    TubeVector ends(2);
    ends << 50e-3, 120e-3;
    ASSERT_EQ(forwardKinematics(model, data, model.configurationFromExtensions(ends)).status,
              FkStatus::Ok);
    const CapsuleChain chain = environment::sweptBackbone(model, data, 7e-3);
    ASSERT_FALSE(chain.capsules.empty());
    for (const Capsule& c : chain.capsules) {
      if (c.s_end <= 50e-3 + 1e-15) {
        EXPECT_EQ(c.radius, 0.5 * 2.39e-3);
      } else {
        EXPECT_GE(c.s_begin, 50e-3 - 1e-15);
        EXPECT_EQ(c.radius, 0.5 * 1.60e-3);
      }
    }
    EXPECT_EQ(chain.capsules.back().radius, 0.8e-3);
  }
  // The seed prototype in its partial-overlap pose: the wire alone beyond s = 92.3 mm.
  {
    const RobotModel model(seedPrototypeSpec());
    KinematicsData data(model);
    ASSERT_EQ(forwardKinematics(model, data, partialOverlap()).status, FkStatus::Ok);
    const double max_length = 2e-3;
    const CapsuleChain chain = environment::sweptBackbone(model, data, max_length);
    const double largest_kappa = 13.8;  // the wire's precurvature bounds every link's
    const double bound = largest_kappa * max_length * max_length / 8.0;
    int wire_alone = 0;
    for (const Capsule& c : chain.capsules) {
      const double r = c.s_begin >= 92.3e-3 - 1e-12 ? 0.8e-3 : 1.195e-3;
      if (r == 0.8e-3) ++wire_alone;
      EXPECT_GE(c.radius, r);
      EXPECT_LE(c.radius, r + bound);
    }
    EXPECT_EQ(wire_alone, static_cast<int>(std::ceil(40.7e-3 / max_length - 1e-9)));
  }
}

TEST(Capsules, FullyRetractedRobotGivesAnEmptyChain) {
  const RobotModel model(seedPrototypeSpec());
  KinematicsData data(model);
  const Configuration q = model.configurationFromExtensions(TubeVector::Zero(2));
  ASSERT_NE(forwardKinematics(model, data, q).status, FkStatus::OutsideJointLimits);
  ASSERT_EQ(data.link_frames.size(), backbonePieces(model, data).size() + 1);
  std::size_t positive = 0;
  for (const Link& link : backbonePieces(model, data)) positive += link.length > 0.0;
  ASSERT_EQ(positive, 0u);
  const CapsuleChain chain = environment::sweptBackbone(model, data, 1e-3);
  EXPECT_TRUE(chain.capsules.empty());
  EXPECT_EQ(chain.max_error, 0.0);
}

TEST(Capsules, Refusals) {
  const RobotModel model(seedPrototypeSpec());
  KinematicsData data(model);
  // No shape computed yet.
  EXPECT_THROW(environment::sweptBackbone(model, data, 1e-3), Error);
  ASSERT_EQ(forwardKinematics(model, data, fullOverlap()).status, FkStatus::Ok);
  for (double bad : {0.0, -1e-3, std::nan(""), std::numeric_limits<double>::infinity(),
                     -std::numeric_limits<double>::infinity()})
    EXPECT_THROW(environment::sweptBackbone(model, data, bad), Error) << bad;
  EXPECT_THROW(environment::sweptBackbone(model, data, 1e-300), Error);  // too many pieces
  EXPECT_NO_THROW(environment::sweptBackbone(model, data, 1e-3));
  // A shape that does not match the links.
  data.link_frames.pop_back();
  EXPECT_THROW(environment::sweptBackbone(model, data, 1e-3), Error);
}

// --- primitives ---------------------------------------------------------------------------

double signedVolume(const TriangleMesh& mesh) {
  double six_v = 0.0;
  for (const auto& t : mesh.triangles)
    six_v += mesh.vertices[t[0]].dot(mesh.vertices[t[1]].cross(mesh.vertices[t[2]]));
  return six_v / 6.0;
}

// Directed edge counts: a closed, consistently wound surface has every directed edge once and
// its reverse once.
bool isClosedAndConsistent(const TriangleMesh& mesh) {
  std::map<std::pair<int, int>, int> directed;
  for (const auto& t : mesh.triangles)
    for (int e = 0; e < 3; ++e) ++directed[{t[e], t[(e + 1) % 3]}];
  for (const auto& [edge, count] : directed) {
    if (count != 1) return false;
    const auto reverse = directed.find({edge.second, edge.first});
    if (reverse == directed.end() || reverse->second != 1) return false;
  }
  return true;
}

// Edges used by one triangle only.
int boundaryEdges(const TriangleMesh& mesh) {
  std::map<std::pair<int, int>, int> undirected;
  for (const auto& t : mesh.triangles)
    for (int e = 0; e < 3; ++e) {
      const int a = t[e], b = t[(e + 1) % 3];
      ++undirected[{std::min(a, b), std::max(a, b)}];
    }
  int boundary = 0;
  for (const auto& [edge, count] : undirected) {
    EXPECT_LE(count, 2);
    boundary += count == 1;
  }
  return boundary;
}

void expectNoDegenerateTriangle(const TriangleMesh& mesh, double scale) {
  for (const auto& t : mesh.triangles) {
    for (int i : t) {
      ASSERT_GE(i, 0);
      ASSERT_LT(i, static_cast<int>(mesh.vertices.size()));
    }
    const Eigen::Vector3d n = (mesh.vertices[t[1]] - mesh.vertices[t[0]])
                                  .cross(mesh.vertices[t[2]] - mesh.vertices[t[0]]);
    EXPECT_GT(n.norm(), 1e-9 * scale * scale);
  }
}

TEST(Primitives, CylinderMesh) {
  const double R = 3e-3, L = 40e-3;
  for (int segments : {3, 8, 64}) {
    for (int rings : {1, 5}) {
      for (bool capped : {false, true}) {
        SCOPED_TRACE("segments " + std::to_string(segments) + " rings " + std::to_string(rings) +
                     (capped ? " capped" : " open"));
        const TriangleMesh mesh = environment::cylinderMesh(R, L, segments, rings, capped);
        const std::size_t lateral = static_cast<std::size_t>(segments) * (rings + 1);
        ASSERT_EQ(mesh.vertices.size(), lateral + (capped ? 2 : 0));
        ASSERT_EQ(mesh.triangles.size(),
                  static_cast<std::size_t>(segments * rings * 2 + (capped ? 2 * segments : 0)));
        for (std::size_t v = 0; v < lateral; ++v) {
          const Eigen::Vector3d& p = mesh.vertices[v];
          EXPECT_NEAR(std::hypot(p.x(), p.y()), R, 1e-15 * R);
          EXPECT_GE(p.z(), 0.0);
          EXPECT_LE(p.z(), L);
        }
        EXPECT_EQ(mesh.vertices.front().z(), 0.0);
        EXPECT_EQ(mesh.vertices[lateral - 1].z(), L);
        expectNoDegenerateTriangle(mesh, R);
        // Outward: every lateral triangle's normal points away from the axis.
        for (std::size_t t = 0; t < static_cast<std::size_t>(segments * rings * 2); ++t) {
          const auto& tri = mesh.triangles[t];
          const Eigen::Vector3d n = (mesh.vertices[tri[1]] - mesh.vertices[tri[0]])
                                        .cross(mesh.vertices[tri[2]] - mesh.vertices[tri[0]]);
          const Eigen::Vector3d centroid =
              (mesh.vertices[tri[0]] + mesh.vertices[tri[1]] + mesh.vertices[tri[2]]) / 3.0;
          EXPECT_GT(n.x() * centroid.x() + n.y() * centroid.y(), 0.0);
        }
        if (capped) {
          EXPECT_TRUE(isClosedAndConsistent(mesh));
          EXPECT_EQ(boundaryEdges(mesh), 0);
          // The inscribed prism: N/2 R^2 sin(2 pi / N) L, below pi R^2 L by the polygon error.
          const double prism = 0.5 * segments * R * R * std::sin(2.0 * kPi / segments) * L;
          const double volume = signedVolume(mesh);
          EXPECT_NEAR(volume, prism, 1e-12 * prism);
          EXPECT_GT(volume, 0.0);
          EXPECT_LE(volume, kPi * R * R * L);
          const double polygon_error = 1.0 - std::cos(kPi / segments);
          EXPECT_GE(volume, kPi * R * R * L * (1.0 - 2.0 * polygon_error));
        } else {
          EXPECT_EQ(boundaryEdges(mesh), 2 * segments);
        }
      }
    }
  }
  EXPECT_THROW(environment::cylinderMesh(0.0, L, 8, 1, true), Error);
  EXPECT_THROW(environment::cylinderMesh(R, -L, 8, 1, true), Error);
  EXPECT_THROW(environment::cylinderMesh(std::nan(""), L, 8, 1, true), Error);
  EXPECT_THROW(environment::cylinderMesh(R, std::numeric_limits<double>::infinity(), 8, 1, true),
               Error);
  EXPECT_THROW(environment::cylinderMesh(R, L, 2, 1, true), Error);
  EXPECT_THROW(environment::cylinderMesh(R, L, 8, 0, true), Error);
}

// Distance from p to the centreline circle: radius R about (R, 0, 0) in the x-z plane.
double distanceToBendCircle(const Eigen::Vector3d& p, double R) {
  return std::hypot(std::hypot(p.x() - R, p.z()) - R, p.y());
}

TEST(Primitives, BentTubeMesh) {
  const double R = 50e-3, r = 8e-3;
  for (double angle : {0.3, kPi / 2.0, kPi, 2.0 * kPi}) {
    const int segments = 24, steps = 30;
    SCOPED_TRACE("angle " + std::to_string(angle));
    const TriangleMesh mesh = environment::bentTubeMesh(R, r, angle, segments, steps);
    const bool closed = angle == 2.0 * kPi;
    ASSERT_EQ(mesh.vertices.size(),
              static_cast<std::size_t>(segments * (closed ? steps : steps + 1)));
    ASSERT_EQ(mesh.triangles.size(), static_cast<std::size_t>(segments * steps * 2));
    for (const Eigen::Vector3d& p : mesh.vertices) {
      EXPECT_NEAR(distanceToBendCircle(p, R), r, 1e-14 * r);
      // Within the bend's angular range, measured from the start at the origin.
      double theta = std::atan2(p.z(), R - p.x());
      if (theta < -1e-12) theta += 2.0 * kPi;
      EXPECT_GE(theta, -1e-12);
      EXPECT_LE(theta, angle + 1e-12);
    }
    // The first circle is the tube's cross-section at the origin, normal to +z.
    for (int k = 0; k < segments; ++k) {
      EXPECT_EQ(mesh.vertices[k].z(), 0.0);
      EXPECT_NEAR(mesh.vertices[k].head<2>().norm(), r, 1e-15 * r * 10);
    }
    expectNoDegenerateTriangle(mesh, r);
    // Outward: normals point away from the centreline.
    for (const auto& tri : mesh.triangles) {
      const Eigen::Vector3d n = (mesh.vertices[tri[1]] - mesh.vertices[tri[0]])
                                    .cross(mesh.vertices[tri[2]] - mesh.vertices[tri[0]]);
      const Eigen::Vector3d centroid =
          (mesh.vertices[tri[0]] + mesh.vertices[tri[1]] + mesh.vertices[tri[2]]) / 3.0;
      Eigen::Vector3d radial(centroid.x() - R, 0.0, centroid.z());
      const Eigen::Vector3d on_centreline = Eigen::Vector3d(R, 0.0, 0.0) + R * radial.normalized();
      EXPECT_GT(n.dot(centroid - on_centreline), 0.0);
    }
    if (closed) {
      // A torus: closed, and its volume is Pappus's 2 pi^2 R r^2 less the polygon error.
      EXPECT_TRUE(isClosedAndConsistent(mesh));
      const double torus = 2.0 * kPi * kPi * R * r * r;
      const double volume = signedVolume(mesh);
      EXPECT_GT(volume, 0.0);
      EXPECT_LE(volume, torus);
      EXPECT_GE(volume, torus * (1.0 - 2.0 * (1.0 - std::cos(kPi / segments)) -
                                 2.0 * (1.0 - std::cos(kPi / steps))));
    } else {
      EXPECT_EQ(boundaryEdges(mesh), 2 * segments);
    }
  }
  EXPECT_THROW(environment::bentTubeMesh(R, R, 1.0, 8, 4), Error);
  EXPECT_THROW(environment::bentTubeMesh(R, 2 * R, 1.0, 8, 4), Error);
  EXPECT_THROW(environment::bentTubeMesh(R, 0.0, 1.0, 8, 4), Error);
  EXPECT_THROW(environment::bentTubeMesh(-R, r, 1.0, 8, 4), Error);
  EXPECT_THROW(environment::bentTubeMesh(R, r, 0.0, 8, 4), Error);
  EXPECT_THROW(environment::bentTubeMesh(R, r, 7.0, 8, 4), Error);
  EXPECT_THROW(environment::bentTubeMesh(R, r, std::nan(""), 8, 4), Error);
  EXPECT_THROW(environment::bentTubeMesh(R, r, 1.0, 2, 4), Error);
  EXPECT_THROW(environment::bentTubeMesh(R, r, 1.0, 8, 0), Error);
}

TEST(Primitives, BoxMesh) {
  const Eigen::Vector3d size(0.01, 0.02, 0.05);
  const TriangleMesh mesh = environment::boxMesh(size);
  ASSERT_EQ(mesh.vertices.size(), 8u);
  ASSERT_EQ(mesh.triangles.size(), 12u);
  for (const Eigen::Vector3d& p : mesh.vertices) EXPECT_TRUE(near(p.cwiseAbs(), 0.5 * size, 0.0));
  expectNoDegenerateTriangle(mesh, 0.01);
  EXPECT_TRUE(isClosedAndConsistent(mesh));
  EXPECT_NEAR(signedVolume(mesh), size.prod(), 1e-15 * size.prod());
  // Outward: each face's normal points away from the centre.
  for (const auto& tri : mesh.triangles) {
    const Eigen::Vector3d n = (mesh.vertices[tri[1]] - mesh.vertices[tri[0]])
                                  .cross(mesh.vertices[tri[2]] - mesh.vertices[tri[0]]);
    const Eigen::Vector3d centroid =
        (mesh.vertices[tri[0]] + mesh.vertices[tri[1]] + mesh.vertices[tri[2]]) / 3.0;
    EXPECT_GT(n.dot(centroid), 0.0);
  }
  EXPECT_THROW(environment::boxMesh(Eigen::Vector3d(0.0, 1.0, 1.0)), Error);
  EXPECT_THROW(environment::boxMesh(Eigen::Vector3d(1.0, -1.0, 1.0)), Error);
  EXPECT_THROW(environment::boxMesh(Eigen::Vector3d(1.0, 1.0, std::nan(""))), Error);
}

}  // namespace
}  // namespace cannula::test

// The OMPL state space over the tube joints: the laws of a metric space with interpolation
// (OMPL's own sanity checks and ours), bounds, sampler and weights.
#include <gtest/gtest.h>
#include <ompl/base/ScopedState.h>
#include <ompl/util/RandomNumbers.h>

#include <cmath>
#include <random>

#include "cannula/error.hpp"
#include "cannula/kinematics/sampling.hpp"
#include "cannula/planning/state_space.hpp"
#include "test_helpers.hpp"

namespace cannula::test {
namespace {

using kinematics::Configuration;
using kinematics::RobotModel;
using planning::JointStateSpace;
namespace ob = ompl::base;

// OMPL's samplers draw their seeds from one global generator: fix it before any is made, so
// every run of this program draws the same states.
const bool kSeeded = [] {
  ompl::RNG::setSeed(7);
  return true;
}();

class StateSpaceLaws : public ::testing::TestWithParam<int> {
 protected:
  RobotModel model() const {
    return RobotModel(GetParam() == 2 ? seedPrototypeSpec() : threeTubeSpec());
  }
};

TEST_P(StateSpaceLaws, PassOmplsSanityChecks) {
  const RobotModel m = model();
  auto space = std::make_shared<JointStateSpace>(m);
  space->setup();
  EXPECT_NO_THROW(space->sanityChecks());
}

TEST_P(StateSpaceLaws, DistanceIsAMetricAndInterpolationIsLinear) {
  const RobotModel m = model();
  auto space = std::make_shared<JointStateSpace>(m);
  space->setup();
  ob::StateSamplerPtr sampler = space->allocDefaultStateSampler();
  ob::ScopedState<> a(space), b(space), c(space), mid(space);
  for (int k = 0; k < 500; ++k) {
    sampler->sampleUniform(a.get());
    sampler->sampleUniform(b.get());
    sampler->sampleUniform(c.get());
    const double ab = space->distance(a.get(), b.get());
    EXPECT_EQ(space->distance(a.get(), a.get()), 0.0);
    EXPECT_GT(ab, 0.0);
    EXPECT_DOUBLE_EQ(ab, space->distance(b.get(), a.get()));
    EXPECT_LE(ab, space->distance(a.get(), c.get()) + space->distance(c.get(), b.get()) + 1e-15);
    EXPECT_LE(ab, space->getMaximumExtent() * (1 + 1e-12));
    space->interpolate(a.get(), b.get(), 0.0, mid.get());
    EXPECT_EQ(space->distance(mid.get(), a.get()), 0.0);
    space->interpolate(a.get(), b.get(), 1.0, mid.get());
    EXPECT_LE(space->distance(mid.get(), b.get()), 1e-15);  // a + (b - a) rounds
    const double t = (k % 9 + 1) / 10.0;
    space->interpolate(a.get(), b.get(), t, mid.get());
    EXPECT_NEAR(space->distance(a.get(), mid.get()), t * ab, 1e-12);
    EXPECT_NEAR(space->distance(mid.get(), b.get()), (1 - t) * ab, 1e-12);
    // The joint limits are convex: the straight motion stays inside.
    EXPECT_TRUE(space->satisfiesBounds(mid.get()));
  }
}

TEST_P(StateSpaceLaws, SamplerDrawsOnlyInsideTheTelescopingLimitsAndCoversThem) {
  const RobotModel m = model();
  auto space = std::make_shared<JointStateSpace>(m);
  space->setup();
  ob::StateSamplerPtr sampler = space->allocDefaultStateSampler();
  ob::ScopedState<> s(space), near(space);
  const int n = m.tubeCount();
  // Coverage in the sampler's own coordinates: each tube's share of the extension the limits
  // leave it (f_i in [0, 1]) and each rotation; both ends of every range are drawn.
  std::vector<double> lo(2 * n, 1e9), hi(2 * n, -1e9);
  for (int k = 0; k < 4000; ++k) {
    sampler->sampleUniform(s.get());
    const Configuration q = space->toConfiguration(s.get());
    ASSERT_TRUE(m.checkLimits(q).ok) << m.checkLimits(q).message;
    double previous_end = 0.0, previous_length = 0.0;
    for (int i = 0; i < n; ++i) {
      const double length = m.tube(i).length;
      const double end = q.translation[i] + length;
      const double room = i == 0 ? length : length - previous_length;
      const double f = room > 0.0 ? (end - previous_end) / room : 0.5;
      lo[2 * i] = std::min(lo[2 * i], f);
      hi[2 * i] = std::max(hi[2 * i], f);
      lo[2 * i + 1] = std::min(lo[2 * i + 1], q.rotation[i]);
      hi[2 * i + 1] = std::max(hi[2 * i + 1], q.rotation[i]);
      previous_end = end;
      previous_length = length;
    }
    sampler->sampleUniformNear(near.get(), s.get(), 0.05);
    EXPECT_TRUE(space->satisfiesBounds(near.get()));
    sampler->sampleGaussian(near.get(), s.get(), 0.05);
    EXPECT_TRUE(space->satisfiesBounds(near.get()));
  }
  const ob::RealVectorBounds& b = space->getBounds();
  for (int i = 0; i < n; ++i) {
    EXPECT_LT(lo[2 * i], 0.01) << "tube " << i;
    EXPECT_GT(hi[2 * i], 0.99) << "tube " << i;
    const double span = b.high[2 * i + 1] - b.low[2 * i + 1];
    EXPECT_LT(lo[2 * i + 1] - b.low[2 * i + 1], 0.01 * span) << "tube " << i;
    EXPECT_LT(b.high[2 * i + 1] - hi[2 * i + 1], 0.01 * span) << "tube " << i;
  }
}

// The deployment path from a retracted start extends the tubes in order: turned first, then each
// tube's distal end never moves back, tube k reaches its goal at vertex k + 2 with the tubes
// inside it flush, and every vertex is inside the limits.
TEST_P(StateSpaceLaws, DeploymentPathExtendsTheTubesInOrder) {
  const RobotModel m = model();
  const int n = m.tubeCount();
  std::mt19937_64 rng(3);
  Configuration start = m.configurationFromExtensions(kinematics::TubeVector::Zero(n));
  for (int trial = 0; trial < 100; ++trial) {
    const Configuration goal = kinematics::randomConfiguration(m, rng);
    const std::vector<Configuration> path = planning::deploymentPath(m, start, goal);
    ASSERT_GE(path.size(), 2u);
    ASSERT_LE(path.size(), static_cast<std::size_t>(n + 2));
    EXPECT_EQ(path.front().toVector(), start.toVector());
    EXPECT_EQ(path.back().toVector(), goal.toVector());
    auto ends = [&](const Configuration& q) {
      kinematics::TubeVector e(n);
      for (int i = 0; i < n; ++i) e[i] = q.translation[i] + m.tube(i).length;
      return e;
    };
    for (std::size_t v = 0; v < path.size(); ++v) {
      EXPECT_TRUE(m.checkLimits(path[v]).ok) << m.checkLimits(path[v]).message;
      if (v == 0) continue;
      EXPECT_NE(path[v].toVector(), path[v - 1].toVector()) << "a repeated vertex";
      EXPECT_EQ(path[v].rotation, goal.rotation) << "turned at the first step";
      EXPECT_TRUE(((ends(path[v]) - ends(path[v - 1])).array() >= -1e-15).all())
          << "a tube retracts at vertex " << v;
    }
    // With a random goal no two stages coincide: start, turned, one vertex per tube.
    ASSERT_EQ(path.size(), static_cast<std::size_t>(n + 2));
    for (int k = 0; k < n; ++k) {
      const kinematics::TubeVector e = ends(path[k + 2]), g = ends(goal);
      for (int j = 0; j < n; ++j)
        EXPECT_NEAR(e[j], j <= k ? g[j] : g[k], 1e-15) << "stage " << k << ", tube " << j;
    }
  }
  Configuration outside = start;
  outside.translation[0] = 1.0;
  EXPECT_THROW(planning::deploymentPath(m, outside, start), Error);
}

// With bias 1 and no spread, every draw lies on a deployment path; with a spread, the draws
// stay inside the limits and leave the paths.
TEST_P(StateSpaceLaws, DeploymentSamplerDrawsOnTheDeploymentPaths) {
  const RobotModel m = model();
  auto space = std::make_shared<JointStateSpace>(m);
  space->setup();
  std::mt19937_64 rng(5);
  const Configuration start =
      m.configurationFromExtensions(kinematics::TubeVector::Zero(m.tubeCount()));
  const std::vector<Configuration> goals = {kinematics::randomConfiguration(m, rng),
                                            kinematics::randomConfiguration(m, rng)};
  std::vector<std::vector<Configuration>> paths;
  for (const Configuration& g : goals) paths.push_back(planning::deploymentPath(m, start, g));
  // Distance (joint coordinates, Euclidean) from q to the nearest segment of the paths.
  auto offPaths = [&](const Configuration& q) {
    const kinematics::JointVector x = q.toVector();
    double best = 1e9;
    for (const auto& p : paths)
      for (std::size_t i = 1; i < p.size(); ++i) {
        const kinematics::JointVector a = p[i - 1].toVector(), d = p[i].toVector() - a;
        const double t = std::clamp((x - a).dot(d) / d.squaredNorm(), 0.0, 1.0);
        best = std::min(best, (x - a - t * d).norm());
      }
    return best;
  };
  planning::DeploymentSampler on(space.get(), start, goals, 1.0, 0.0);
  planning::DeploymentSampler spread(space.get(), start, goals, 1.0, 2e-3);
  ob::ScopedState<> s(space);
  int off = 0;
  for (int k = 0; k < 500; ++k) {
    on.sampleUniform(s.get());
    ASSERT_TRUE(space->satisfiesBounds(s.get()));
    EXPECT_LT(offPaths(space->toConfiguration(s.get())), 1e-12);
    spread.sampleUniform(s.get());
    ASSERT_TRUE(space->satisfiesBounds(s.get()));
    off += offPaths(space->toConfiguration(s.get())) > 1e-4;
  }
  EXPECT_GT(off, 400);
  EXPECT_THROW(planning::DeploymentSampler(space.get(), start, goals, 1.5, 0.0), Error);
  EXPECT_THROW(planning::DeploymentSampler(space.get(), start, goals, 0.5, -1.0), Error);
}

INSTANTIATE_TEST_SUITE_P(Robots, StateSpaceLaws, ::testing::Values(2, 3));

TEST(StateSpace, RotationsAreRealNumbersWithWindup) {
  const RobotModel m(seedPrototypeSpec());
  auto space = std::make_shared<JointStateSpace>(m);
  ob::ScopedState<> a(space), b(space);
  Configuration q = m.midConfiguration();
  space->fromConfiguration(q, a.get());
  q.rotation[1] += 2 * kPi;
  space->fromConfiguration(q, b.get());
  // alpha and alpha + 2 pi are different states (SO2 would call them equal).
  EXPECT_NEAR(space->distance(a.get(), b.get()), 2 * kPi * space->rotationWeights()[1], 1e-12);
  // Without rotation limits the bounds are the default range, +-2 pi.
  EXPECT_EQ(space->getBounds().high[1], 2 * kPi);
  EXPECT_EQ(space->getBounds().low[3], -2 * kPi);
  // With them, the robot's limits (+-1080 degrees).
  kinematics::RobotSpec spec = seedPrototypeSpec();
  for (auto& t : spec.tubes) {
    t.rotation_min = -6 * kPi;
    t.rotation_max = 6 * kPi;
  }
  const RobotModel limited(spec);
  JointStateSpace wide(limited);
  EXPECT_EQ(wide.getBounds().high[1], 6 * kPi);
  EXPECT_EQ(wide.getBounds().low[3], -6 * kPi);
  EXPECT_NEAR(space->getBounds().low[0], -m.tube(0).length, 1e-15);
  EXPECT_EQ(space->getBounds().high[2], 0.0);
  const Configuration back = space->toConfiguration(b.get());
  EXPECT_EQ(back.rotation[1], q.rotation[1]);
  EXPECT_EQ(back.translation[0], q.translation[0]);
}

TEST(StateSpace, RotationWeightIsTheLateralOffsetOfTheCurvedEnd) {
  const RobotModel m(seedPrototypeSpec());
  JointStateSpace space(m);
  // One curved section each: (1 - cos(kappa l)) / kappa, in metres per radian.
  const double k0 = 9.9, l0 = 0.0923, k1 = 13.8, l1 = 0.085;
  EXPECT_NEAR(space.rotationWeights()[0], (1 - std::cos(k0 * l0)) / k0, 1e-15);
  EXPECT_NEAR(space.rotationWeights()[1], (1 - std::cos(k1 * l1)) / k1, 1e-15);
}

TEST(StateSpace, BoundsAreTheJointLimitsAndEnforcingProjectsIntoThem) {
  const RobotModel m(threeTubeSpec());
  auto space = std::make_shared<JointStateSpace>(m);
  ob::ScopedState<> s(space);
  Configuration q = m.midConfiguration();
  // The middle tube's carriage ahead of the outer tube's breaks the telescoping order, though
  // every coordinate is inside its box.
  q.translation[1] = q.translation[0] + 1e-3;
  space->fromConfiguration(q, s.get());
  EXPECT_FALSE(m.checkLimits(q).ok);
  EXPECT_FALSE(space->satisfiesBounds(s.get()));
  space->enforceBounds(s.get());
  EXPECT_TRUE(space->satisfiesBounds(s.get()));
  EXPECT_TRUE(m.checkLimits(space->toConfiguration(s.get())).ok);
  s[1] = std::nan("");
  EXPECT_FALSE(space->satisfiesBounds(s.get()));
}

TEST(StateSpace, RefusesBadOptions) {
  const RobotModel m(threeTubeSpec());
  JointStateSpace::Options o;
  o.min_rotation_weight = 0.0;
  EXPECT_THROW(JointStateSpace(m, o), Error);
  o = {};
  o.default_rotation_range = std::nan("");
  EXPECT_THROW(JointStateSpace(m, o), Error);
}

}  // namespace
}  // namespace cannula::test

namespace cannula::test {
namespace {

TEST(StateSpace, TheDefaultProjectionIsTheSameInEverySpace) {
  // OMPL's own draws its matrix from the process-wide generator: two spaces in one process got
  // two different projections (and KPIECE two different grids for one seed).
  const RobotModel m(threeTubeSpec());
  auto a = std::make_shared<JointStateSpace>(m);
  auto b = std::make_shared<JointStateSpace>(m);
  a->setup();
  b->setup();
  const ob::ProjectionEvaluatorPtr pa = a->getDefaultProjection();
  const ob::ProjectionEvaluatorPtr pb = b->getDefaultProjection();
  ASSERT_EQ(pa->getDimension(), 2u);  // max(2, ceil(ln 6))
  ob::ScopedState<> s(a);
  Eigen::VectorXd xa(2), xb(2);
  for (int k = 0; k < 6; ++k) {
    for (unsigned j = 0; j < a->getDimension(); ++j) s[j] = 0.01 * (k + 1) * (j + 1);
    pa->project(s.get(), xa);
    pb->project(s.get(), xb);
    EXPECT_EQ(xa, xb);
  }
  // Not degenerate: the two projected coordinates of distinct states differ.
  s.random();
  pa->project(s.get(), xa);
  EXPECT_GT(xa.norm(), 0.0);
}

}  // namespace
}  // namespace cannula::test

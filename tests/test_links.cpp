#include "test_helpers.hpp"

namespace cannula::test {
namespace {

TEST(Links, SeedFullOverlapHasThePapersThreeLinks) {
  const RobotModel model(seedPrototypeSpec());
  std::vector<Link> links;
  computeLinks(model, fullOverlap().translation, links);
  ASSERT_EQ(links.size(), 3u);
  EXPECT_NEAR(links[0].length, 10.0e-3, 1e-12);
  EXPECT_NEAR(links[1].length, 82.3e-3, 1e-12);
  EXPECT_NEAR(links[2].length, 2.7e-3, 1e-12);
  // Link 1: tube curved, wire straight; link 2: both curved; link 3: wire alone.
  EXPECT_EQ(links[0].present, 3u);
  EXPECT_DOUBLE_EQ(links[0].curvature[0], 9.9);
  EXPECT_DOUBLE_EQ(links[0].curvature[1], 0.0);
  EXPECT_DOUBLE_EQ(links[1].curvature[1], 13.8);
  EXPECT_EQ(links[2].present, 2u);
  EXPECT_DOUBLE_EQ(links[2].stiffness_sum, model.tube(1).bending_stiffness);
}

TEST(Links, SeedPartialOverlap) {
  const RobotModel model(seedPrototypeSpec());
  std::vector<Link> links;
  computeLinks(model, partialOverlap().translation, links);
  ASSERT_EQ(links.size(), 3u);
  EXPECT_NEAR(links[0].length, 48.0e-3, 1e-12);
  EXPECT_NEAR(links[1].length, 44.3e-3, 1e-12);
  EXPECT_NEAR(links[2].length, 40.7e-3, 1e-12);
}

// Properties over random valid configurations: links tile [0, tip] in order, each tube is
// present exactly where it is outside the actuation unit, and K_j is the sum over present tubes.
TEST(Links, TileTheBackboneOnRandomConfigurations) {
  for (const RobotSpec& spec : {seedPrototypeSpec(), threeTubeSpec()}) {
    const RobotModel model(spec);
    std::mt19937_64 rng(7);
    std::vector<Link> links;
    for (int trial = 0; trial < 500; ++trial) {
      const Configuration q = randomConfiguration(model, rng);
      ASSERT_TRUE(model.checkLimits(q).ok) << model.checkLimits(q).message;
      computeLinks(model, q.translation, links);
      const int n = model.tubeCount();
      const double tip = q.translation[n - 1] + model.tube(n - 1).length;
      double s = 0.0;
      for (const Link& link : links) {
        EXPECT_NEAR(link.s_begin, s, 1e-15);
        EXPECT_GE(link.length, 0.0);
        double k_sum = 0.0;
        for (int i = 0; i < n; ++i) {
          const double mid = link.s_begin + 0.5 * link.length - q.translation[i];
          const bool inside = mid >= 0.0 && mid < model.tube(i).length;
          if (link.length > 0.0) {
            EXPECT_EQ(((link.present >> i) & 1u) != 0, inside);
          }
          if ((link.present >> i) & 1u) k_sum += model.tube(i).bending_stiffness;
        }
        EXPECT_DOUBLE_EQ(link.stiffness_sum, k_sum);
        s = link.s_begin + link.length;
      }
      EXPECT_NEAR(s, tip, 1e-12);
    }
  }
}

TEST(Links, CoincidingTransitionsGiveZeroLengthLinksThatCostNothing) {
  const RobotModel model(seedPrototypeSpec());
  // The wire's curve starts exactly where the tube ends (s = 92.3 mm): both transitions coincide.
  Configuration q = seedPose(92.3, 0.0, 85.0);
  std::vector<Link> links;
  computeLinks(model, q.translation, links);
  double total = 0.0;
  for (const Link& l : links) total += l.length;
  EXPECT_NEAR(total, 177.3e-3, 1e-12);
  KinematicsData data(model);
  const FkResult fk = forwardKinematics(model, data, q);
  EXPECT_EQ(fk.status, FkStatus::Ok);
  EXPECT_TRUE(fk.tip.matrix().allFinite());
}

TEST(Links, FullyRetractedRobotHasNoLinksAndItsTipIsTheBase) {
  const RobotModel model(threeTubeSpec());
  Configuration q;
  q.translation.resize(3);
  for (int i = 0; i < 3; ++i) q.translation[i] = -model.tube(i).length;
  q.rotation = TubeVector::Constant(3, 0.3);
  ASSERT_TRUE(model.checkLimits(q).ok);
  KinematicsData data(model);
  const FkResult fk = forwardKinematics(model, data, q);
  EXPECT_EQ(fk.status, FkStatus::Ok);
  EXPECT_TRUE(data.links.empty());
  EXPECT_TRUE(near(fk.tip.translation(), Eigen::Vector3d::Zero(), 0.0));
  EXPECT_TRUE(near(fk.psi, q.rotation, 1e-14));
}

TEST(JointLimits, TelescopingOrderAndLengthsAreEnforced) {
  const RobotModel model(seedPrototypeSpec());
  Configuration q = fullOverlap();
  EXPECT_TRUE(model.checkLimits(q).ok);
  Configuration pushed = q;
  pushed.translation[0] = 1e-3;  // proximal end past the base
  EXPECT_FALSE(model.checkLimits(pushed).ok);
  Configuration behind = q;
  behind.translation[0] = -0.19;  // distal end behind the base
  EXPECT_FALSE(model.checkLimits(behind).ok);
  Configuration inside = q;
  inside.translation[1] = -0.25;  // wire end at 53.5 mm, inside the tube (ends at 92.3 mm)
  const LimitCheck c = model.checkLimits(inside);
  EXPECT_FALSE(c.ok);
  EXPECT_NE(c.message.find("inside tube 0"), std::string::npos) << c.message;
  KinematicsData data(model);
  EXPECT_EQ(forwardKinematics(model, data, inside).status, FkStatus::OutsideJointLimits);
}

TEST(JointLimits, NanAndWrongSizesThrowNamingTheInput) {
  const RobotModel model(seedPrototypeSpec());
  Configuration q = fullOverlap();
  q.rotation[1] = std::nan("");
  KinematicsData data(model);
  try {
    forwardKinematics(model, data, q);
    FAIL() << "expected cannula::Error";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("rotation[1]"), std::string::npos) << e.what();
  }
  Configuration short_q;
  short_q.translation = TubeVector::Zero(1);
  short_q.rotation = TubeVector::Zero(1);
  EXPECT_THROW(forwardKinematics(model, data, short_q), Error);
}

TEST(JointLimits, MidConfigurationIsHalfwayAlongEveryTravel) {
  const RobotModel model(threeTubeSpec());  // lengths 160, 240, 310 mm
  const Configuration q = model.midConfiguration();
  EXPECT_TRUE(model.checkLimits(q).ok);
  // Distal ends at 80, 80 + 40 and 120 + 35 mm.
  EXPECT_NEAR(q.translation[0] + 0.160, 0.080, 1e-15);
  EXPECT_NEAR(q.translation[1] + 0.240, 0.120, 1e-15);
  EXPECT_NEAR(q.translation[2] + 0.310, 0.155, 1e-15);
  EXPECT_TRUE(near(q.rotation, TubeVector::Zero(3), 0.0));
}

TEST(Configuration, VectorRoundTripUsesTheInterleavedOrder) {
  Configuration q;
  q.translation.resize(3);
  q.rotation.resize(3);
  q.translation << -1, -2, -3;
  q.rotation << 4, 5, 6;
  const JointVector v = q.toVector();
  ASSERT_EQ(v.size(), 6);
  EXPECT_EQ(v[0], -1);
  EXPECT_EQ(v[1], 4);
  EXPECT_EQ(v[5], 6);
  const Configuration back = Configuration::fromVector(v);
  EXPECT_EQ(back.translation, q.translation);
  EXPECT_EQ(back.rotation, q.rotation);
  EXPECT_THROW(Configuration::fromVector(JointVector::Zero(3)), Error);
}

TEST(RobotModel, RefusesInvalidPhysicsNamingTheTube) {
  auto expectRefused = [](RobotSpec spec, const std::string& fragment) {
    try {
      RobotModel m(std::move(spec));
      ADD_FAILURE() << "expected refusal containing '" << fragment << "'";
    } catch (const Error& e) {
      EXPECT_NE(std::string(e.what()).find(fragment), std::string::npos) << e.what();
    }
  };
  RobotSpec s = seedPrototypeSpec();
  s.tubes[0].inner_diameter = 2.5e-3;
  expectRefused(s, "inner_diameter");
  s = seedPrototypeSpec();
  s.tubes[1].outer_diameter = 2.2e-3;  // does not fit in ID 2.01
  expectRefused(s, "nests");
  s = seedPrototypeSpec();
  s.tubes[1].sections[0].length = 10e-3;  // wire shorter than the tube
  expectRefused(s, "length");
  s = seedPrototypeSpec();
  s.tubes[0].youngs_modulus = -1.0;
  expectRefused(s, "youngs_modulus");
  s = seedPrototypeSpec();
  s.tubes[0].sections[1].curvature = std::nan("");
  expectRefused(s, "curvature");
  s = seedPrototypeSpec();
  s.tubes[0].sections = {{0.1, 5.0}};  // curved from the proximal end, no transmission length
  s.tubes[1].sections = {{0.2, 5.0}};
  expectRefused(s, "transmission_length");
  s = seedPrototypeSpec();
  s.tubes[0].rotation_min = 0.2;  // a range without the untwisted rest
  s.tubes[0].rotation_max = 6.0;
  expectRefused(s, "contains 0");
  s.tubes[0].rotation_min = 0.0;  // ... at its edge it holds
  EXPECT_NO_THROW(RobotModel{s});
  expectRefused(RobotSpec{}, "at least one tube");
}

}  // namespace
}  // namespace cannula::test

// cannula::design: the design space reader, the design vector (catalogue, nesting, strain
// limit, round trip through a robot file), the objective, and the search on a problem whose
// optimum is known (one curved tube in a torus-shaped lumen: the best curvature is 1/R).
#include <gtest/gtest.h>
#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <fstream>
#include <iterator>
#include <random>

#include "cannula/design/design.hpp"
#include "cannula/environment/scene.hpp"
#include "cannula/error.hpp"
#include "cannula/io/design_space_file.hpp"
#include "cannula/io/robot_file.hpp"
#include "cannula/kinematics/forward_kinematics.hpp"
#include "design_fixture.hpp"

namespace {

using namespace cannula;
using design::Design;
using design::DesignSpace;

std::string errorOf(const std::string& yaml) {
  try {
    io::parseDesignSpace(yaml, "space.yaml");
  } catch (const Error& e) {
    return e.what();
  }
  return "";
}

std::string replaced(std::string s, const std::string& from, const std::string& to) {
  const std::size_t at = s.find(from);
  EXPECT_NE(at, std::string::npos) << from;
  if (at != std::string::npos) s.replace(at, from.size(), to);
  return s;
}

/// One curved tube, two sizes.
const char* kOneTube = R"(name: one-tube
youngs_modulus: 58.0e9
poisson_ratio: 0.35
strain_limit: 0.06
nesting_gap: 0.1
catalogue:
  - [0.51, 0.38]
  - [0.64, 0.48]
tubes:
  - name: tube
    curved: true
    curvature: [5, 80]
    curved_length: [40, 40]
    length: [40, 40]
    transmission_length: 500
    rotation_limits_deg: [-180, 180]
)";

TEST(DesignSpaceFile, ShippedDefaultSpaceLoads) {
  const DesignSpace s = io::loadDesignSpace(std::string(CANNULA_SOURCE_DIR) +
                                            "/environments/design/bronchoscope_3tube.yaml");
  EXPECT_EQ(s.tubes.size(), 3u);
  for (const io::TubeBounds& t : s.tubes) EXPECT_TRUE(t.curved) << t.name;
  EXPECT_DOUBLE_EQ(s.strain_limit, 0.06);
  // The sheath may take its whole curvature range at the channel's size (2.0 mm): strain
  // kappa * OD / 2 within the limit, so the strain clamp never narrows it.
  double largest = 0.0;
  for (const io::TubeSize& t : s.catalogue) largest = std::max(largest, t.outer_diameter);
  EXPECT_LE(s.tubes[0].curvature_max * largest / 2.0, s.strain_limit + 1e-12);
  EXPECT_GE(io::longestNestingChain(s.catalogue, s.nesting_gap), 3);
  // Every catalogue size a superelastic hypotube size: OD 0.2-2.0 mm, walls 0.05-0.2 mm.
  for (const io::TubeSize& t : s.catalogue) {
    EXPECT_GE(t.outer_diameter, 0.2e-3);
    EXPECT_LE(t.outer_diameter, 2.0e-3 + 1e-12);
    const double wall = 0.5 * (t.outer_diameter - t.inner_diameter);
    EXPECT_GE(wall, 0.05e-3 - 1e-12);
    EXPECT_LE(wall, 0.2e-3 + 1e-12);
  }
  // The built-in copy is the same space.
  const DesignSpace& b = design::defaultDesignSpace();
  ASSERT_EQ(b.catalogue.size(), s.catalogue.size());
  EXPECT_EQ(b.tubes[2].curvature_max, s.tubes[2].curvature_max);
  EXPECT_TRUE(b.tubes[0].curved);
  EXPECT_EQ(b.tubes[0].curvature_max, s.tubes[0].curvature_max);
  EXPECT_NE(b.source.find("built in"), std::string::npos);
}

TEST(DesignSpaceFile, SizesThatNestExactlyAtTheGapNestWhateverTheRounding) {
  // Written in mm, 1.35 inside 1.45 with a gap of 0.1 lands a rounding short in m
  // (1.45e-3 - 0.1e-3 < 1.35e-3 in doubles); the reader refused such a catalogue as nesting 2
  // deep while the design decoder accepted the pair. One rule for both now.
  const std::vector<io::TubeSize> catalogue = {
      {2.0e-3, 1.75e-3}, {1.65e-3, 1.45e-3}, {1.35e-3, 1.2e-3}};
  ASSERT_FALSE(1.35e-3 <= 1.45e-3 - 0.1e-3);  // the rounding this test is about
  EXPECT_TRUE(io::nestsInside(catalogue[2], catalogue[1], 0.1e-3));
  EXPECT_EQ(io::longestNestingChain(catalogue, 0.1e-3), 3);
  // A real shortfall still counts: with a gap of 0.1001 mm only 1.35 inside 2.0 nests.
  EXPECT_EQ(io::longestNestingChain(catalogue, 0.1001e-3), 2);
}

TEST(DesignSpaceFile, ShippedFourTubeSpaceLoads) {
  const DesignSpace s = io::loadDesignSpace(std::string(CANNULA_SOURCE_DIR) +
                                            "/environments/design/bronchoscope_4tube.yaml");
  const DesignSpace& three = design::defaultDesignSpace();
  ASSERT_EQ(s.tubes.size(), 4u);
  EXPECT_FALSE(s.tubes[0].curved);
  for (std::size_t i = 1; i < 4; ++i) EXPECT_TRUE(s.tubes[i].curved);
  EXPECT_GE(io::longestNestingChain(s.catalogue, s.nesting_gap), 4);
  // The default space's material, limits and catalogue; its middle and inner tubes' bounds for
  // the second and third, and its sheath's lengths for the (straight) sheath.
  EXPECT_EQ(s.youngs_modulus, three.youngs_modulus);
  EXPECT_EQ(s.poisson_ratio, three.poisson_ratio);
  EXPECT_EQ(s.strain_limit, three.strain_limit);
  EXPECT_EQ(s.nesting_gap, three.nesting_gap);
  ASSERT_EQ(s.catalogue.size(), three.catalogue.size());
  for (std::size_t j = 0; j < s.catalogue.size(); ++j) {
    EXPECT_EQ(s.catalogue[j].outer_diameter, three.catalogue[j].outer_diameter);
    EXPECT_EQ(s.catalogue[j].inner_diameter, three.catalogue[j].inner_diameter);
  }
  EXPECT_EQ(s.tubes[0].length_min, three.tubes[0].length_min);
  for (std::size_t i = 0; i < 3; ++i) {
    EXPECT_EQ(s.tubes[i].length_max, three.tubes[i].length_max);
    EXPECT_EQ(s.tubes[i].transmission_length, three.tubes[i].transmission_length);
  }
  for (std::size_t i = 1; i < 3; ++i) {
    EXPECT_EQ(s.tubes[i].curvature_max, three.tubes[i].curvature_max);
    EXPECT_EQ(s.tubes[i].curved_length_max, three.tubes[i].curved_length_max);
  }
  EXPECT_EQ(design::designDimension(s), 16);
}

TEST(DesignSpaceFile, ShippedTipArcSpaceLoads) {
  const DesignSpace s = io::loadDesignSpace(
      std::string(CANNULA_SOURCE_DIR) + "/environments/design/bronchoscope_3tube_tip_arcs.yaml");
  const DesignSpace& three = design::defaultDesignSpace();
  ASSERT_EQ(s.tubes.size(), 3u);
  // The default space but for the tip arcs of the middle and inner tubes.
  EXPECT_EQ(s.strain_limit, three.strain_limit);
  EXPECT_EQ(s.nesting_gap, three.nesting_gap);
  ASSERT_EQ(s.catalogue.size(), three.catalogue.size());
  for (std::size_t i = 0; i < 3; ++i) {
    const io::TubeBounds& t = s.tubes[i];
    const io::TubeBounds& d = three.tubes[i];
    EXPECT_EQ(t.curvature_min, d.curvature_min);
    EXPECT_EQ(t.curvature_max, d.curvature_max);
    EXPECT_EQ(t.curved_length_max, d.curved_length_max);
    EXPECT_EQ(t.length_min, d.length_min);
    EXPECT_EQ(t.length_max, d.length_max);
    EXPECT_EQ(t.transmission_length, d.transmission_length);
    EXPECT_EQ(t.tip_arc, i > 0) << t.name;
    if (t.tip_arc) {
      // Either sign, as far as the first arc bends.
      EXPECT_EQ(t.tip_curvature_max, d.curvature_max);
      EXPECT_EQ(t.tip_curvature_min, -d.curvature_max);
      EXPECT_EQ(t.tip_length_min, 3e-3);
      EXPECT_EQ(t.tip_length_max, 40e-3);
    }
  }
  EXPECT_EQ(design::designDimension(s), 16);
  EXPECT_EQ(design::designDimension(three), 12);
}

// README's design-space example is a space the reader takes.
TEST(DesignSpaceFile, ReadmeExampleLoads) {
  std::ifstream in(std::string(CANNULA_SOURCE_DIR) + "/README.md");
  const std::string readme((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  const std::string open = "```yaml\nname: bronchoscope-3tube\n";
  const std::size_t at = readme.find(open);
  ASSERT_NE(at, std::string::npos);
  const std::size_t from = at + std::string("```yaml\n").size();
  const std::size_t end = readme.find("```", from);
  ASSERT_NE(end, std::string::npos);
  const DesignSpace s = io::parseDesignSpace(readme.substr(from, end - from), "README.md");
  ASSERT_EQ(s.tubes.size(), 1u);
  EXPECT_TRUE(s.tubes[0].tip_arc);
  EXPECT_EQ(s.tubes[0].tip_curvature_min, -150.0);
}

/// kOneTube with a tip arc on its tube.
std::string oneTubeWithTipArc(const std::string& arc) {
  return replaced(kOneTube, "    rotation_limits_deg: [-180, 180]\n",
                  "    rotation_limits_deg: [-180, 180]\n" + arc);
}

TEST(DesignSpaceFile, ReadsAndRefusesTipArcs) {
  const std::string arc = "    tip_arc:\n      curvature: [-60, 40]\n      length: [2.5, 10]\n";
  const DesignSpace s = io::parseDesignSpace(oneTubeWithTipArc(arc), "t.yaml");
  ASSERT_TRUE(s.tubes[0].tip_arc);
  EXPECT_EQ(s.tubes[0].tip_curvature_min, -60.0);  // 1/m
  EXPECT_EQ(s.tubes[0].tip_curvature_max, 40.0);
  EXPECT_EQ(s.tubes[0].tip_length_min, 2.5e-3);  // mm, decimal shift: exact
  EXPECT_EQ(s.tubes[0].tip_length_max, 10e-3);
  EXPECT_NO_THROW(io::requireValid(s));
  EXPECT_FALSE(io::parseDesignSpace(kOneTube, "t.yaml").tubes[0].tip_arc);
  auto expectError = [](const std::string& yaml, const std::string& part) {
    const std::string e = errorOf(yaml);
    EXPECT_NE(e.find(part), std::string::npos) << e;
  };
  // On a straight tube, an unknown key, bad ranges, a tip longer than any tube.
  expectError(replaced(replaced(oneTubeWithTipArc(arc), "curved: true", "curved: false"),
                       "    curvature: [5, 80]\n    curved_length: [40, 40]\n", ""),
              "tubes[0].tip_arc: a tip arc needs a tube that may be curved");
  expectError(oneTubeWithTipArc(arc + "      twist: 1\n"), "tubes[0].tip_arc.twist: unknown key");
  expectError(replaced(oneTubeWithTipArc(arc), "[-180, 180]", "[10, 180]"),
              "tubes[0].rotation_limits_deg: expected a range that contains 0");
  expectError(oneTubeWithTipArc("    tip_arc: [1, 2]\n"), "tubes[0].tip_arc: expected a map");
  expectError(oneTubeWithTipArc(replaced(arc, "[-60, 40]", "[40, -60]")),
              "tubes[0].tip_arc.curvature: expected min <= max");
  expectError(oneTubeWithTipArc(replaced(arc, "[2.5, 10]", "[0, 10]")),
              "tubes[0].tip_arc.length[0]");
  expectError(
      oneTubeWithTipArc(replaced(arc, "[2.5, 10]", "[45, 50]")),
      "tubes[0].tip_arc.length[0]: the shortest tip arc (45 mm) is longer than the longest");
  expectError(oneTubeWithTipArc("    tip_arc:\n      length: [2.5, 10]\n"),
              "tubes[0].tip_arc.curvature: missing");
  // Spaces made in code follow the same rules.
  DesignSpace bad = s;
  bad.tubes[0].tip_length_min = 0.0;
  EXPECT_THROW(io::requireValid(bad), Error);
  bad = s;
  bad.tubes[0].tip_arc = false;  // bounds left behind
  EXPECT_THROW(io::requireValid(bad), Error);
}

TEST(DesignSpaceFile, ReadsUnitsAndFields) {
  const DesignSpace s = io::parseDesignSpace(kOneTube, "t.yaml");
  ASSERT_EQ(s.tubes.size(), 1u);
  EXPECT_EQ(s.catalogue[0].outer_diameter, 0.51e-3);  // mm, decimal shift: exact
  EXPECT_EQ(s.nesting_gap, 0.1e-3);
  EXPECT_EQ(s.tubes[0].curvature_max, 80.0);  // 1/m
  EXPECT_EQ(s.tubes[0].length_min, 40e-3);
  EXPECT_EQ(s.tubes[0].transmission_length, 0.5);
  EXPECT_NEAR(s.tubes[0].rotation_max, 3.14159265358979323846, 1e-15);
}

TEST(DesignSpaceFile, RefusesWithKeyPaths) {
  const std::string ok = kOneTube;
  EXPECT_EQ(errorOf(ok), "");
  // Unknown keys, top level and per tube.
  EXPECT_NE(errorOf(ok + "colour: red\n").find("space.yaml: colour: unknown key"),
            std::string::npos)
      << errorOf(ok + "colour: red\n");
  EXPECT_NE(errorOf(replaced(ok, "    curved: true", "    curved: true\n    stiff: 1"))
                .find("tubes[0].stiff"),
            std::string::npos);
  // Bad bounds: min > max, a negative curvature, a non-positive length, a wrong pair.
  EXPECT_NE(errorOf(replaced(ok, "curvature: [5, 80]", "curvature: [80, 5]"))
                .find("tubes[0].curvature: expected min <= max"),
            std::string::npos);
  EXPECT_NE(errorOf(replaced(ok, "curvature: [5, 80]", "curvature: [-5, 80]"))
                .find("tubes[0].curvature[0]"),
            std::string::npos);
  EXPECT_NE(errorOf(replaced(ok, "    length: [40, 40]", "    length: [0, 40]"))
                .find("tubes[0].length[0]"),
            std::string::npos);
  EXPECT_NE(
      errorOf(replaced(ok, "    length: [40, 40]", "    length: [40]")).find("tubes[0].length"),
      std::string::npos);
  // A smallest curvature that bends even the thinnest tube (OD 0.51 mm) beyond the 6 % strain
  // limit (at most 0.12 / 0.51 mm = 235.3 1/m): no design could keep it (it was accepted, and
  // the design clamped below it); just below that bound is a space.
  EXPECT_NE(errorOf(replaced(ok, "curvature: [5, 80]", "curvature: [240, 300]"))
                .find("tubes[0].curvature: the smallest curvature, 240 1/m, bends even the "
                      "thinnest catalogue tube (OD 0.51 mm) beyond the strain limit 6 %, which "
                      "allows at most 235.294 1/m"),
            std::string::npos)
      << errorOf(replaced(ok, "curvature: [5, 80]", "curvature: [240, 300]"));
  EXPECT_EQ(errorOf(replaced(ok, "curvature: [5, 80]", "curvature: [235, 300]")), "");
  // A curved tube needs a curvature range; a straight one may not have one.
  EXPECT_NE(
      errorOf(replaced(ok, "    curvature: [5, 80]\n", "")).find("tubes[0].curvature: missing"),
      std::string::npos);
  EXPECT_NE(errorOf(replaced(ok, "curved: true", "curved: false")).find("tubes[0].curvature"),
            std::string::npos);
  // Catalogue: ID >= OD, a duplicate, a quoted number.
  EXPECT_NE(errorOf(replaced(ok, "[0.51, 0.38]", "[0.51, 0.60]")).find("catalogue[0][1]"),
            std::string::npos);
  EXPECT_NE(errorOf(replaced(ok, "[0.64, 0.48]", "[0.51, 0.38]")).find("listed twice"),
            std::string::npos);
  EXPECT_NE(errorOf(replaced(ok, "[0.51, 0.38]", "[\"0.51\", 0.38]")).find("catalogue[0][0]"),
            std::string::npos);
  // Two tubes from a catalogue that cannot nest two deep; an inner tube shorter at most.
  const std::string two = ok + R"(  - name: inner
    curved: false
    length: [10, 30]
    transmission_length: 500
)";
  EXPECT_NE(errorOf(two).find("tubes[1].length[1]"), std::string::npos) << errorOf(two);
  EXPECT_NE(
      errorOf(replaced(two, "length: [10, 30]", "length: [10, 40]")).find("tubes[1].length[1]"),
      std::string::npos);
  const std::string two_long = replaced(two, "length: [10, 30]", "length: [10, 50]");
  EXPECT_NE(errorOf(two_long).find("catalogue: its sizes nest at most 1 deep"), std::string::npos)
      << errorOf(two_long);
  EXPECT_EQ(errorOf(replaced(two_long, "  - [0.64, 0.48]", "  - [0.64, 0.48]\n  - [0.30, 0.20]")),
            "");
}

/// Random design vectors (up to 10 % outside the bounds) decode to robots of the space: catalogue
/// sizes that nest with the gap, curvatures within the strain limit and the bounds, lengths within
/// the bounds and telescoping, a valid RobotModel, a robot file that reads back bit for bit, and
/// encode -> decode the identity. `s.strain_limit` is lowered to 0.03 so that it binds for the
/// larger sizes.
void expectDecodedDesignsValid(DesignSpace s) {
  SCOPED_TRACE(s.source);
  s.strain_limit = 0.03;
  const auto bounds = design::designBounds(s);
  std::mt19937_64 rng(3);
  for (int k = 0; k < 500; ++k) {
    std::vector<double> x(bounds.first.size());
    for (std::size_t j = 0; j < x.size(); ++j)
      x[j] = std::uniform_real_distribution<double>(
          bounds.first[j] - 0.1 * (bounds.second[j] - bounds.first[j]),
          bounds.second[j] + 0.1 * (bounds.second[j] - bounds.first[j]))(rng);
    const Design d = design::decodeDesign(s, x);
    ASSERT_EQ(d.tubes.size(), s.tubes.size());
    for (std::size_t i = 0; i < d.tubes.size(); ++i) {
      const design::TubeDesign& t = d.tubes[i];
      const io::TubeSize& c = s.catalogue.at(static_cast<std::size_t>(t.size));
      EXPECT_EQ(t.outer_diameter, c.outer_diameter);
      EXPECT_EQ(t.inner_diameter, c.inner_diameter);
      EXPECT_LE(t.strain(), s.strain_limit + 1e-12);
      EXPECT_GE(t.curvature, 0.0);
      if (!s.tubes[i].tip_arc) {
        EXPECT_EQ(t.tip_curvature, 0.0);
        EXPECT_EQ(t.tip_length, 0.0);
      } else if (t.tip_length > 0.0) {
        EXPECT_NE(t.tip_curvature, 0.0);
        EXPECT_GE(t.tip_length, s.tubes[i].tip_length_min - 1e-12);
        EXPECT_LE(t.tip_length, s.tubes[i].tip_length_max + 1e-12);
        EXPECT_LE(t.tip_curvature, s.tubes[i].tip_curvature_max + 0.05);
        EXPECT_GE(t.tip_curvature, s.tubes[i].tip_curvature_min - 0.05);
      } else {
        EXPECT_EQ(t.tip_curvature, 0.0);  // no tip arc: both 0
      }
      if (!s.tubes[i].curved) {
        EXPECT_EQ(t.curvature, 0.0);
      } else if (t.curvature > 0.0) {
        // Rounded to 0.1 1/m; the strain limit may bind below the space's minimum.
        EXPECT_GE(
            t.curvature,
            std::min(s.tubes[i].curvature_min, 2.0 * s.strain_limit / t.outer_diameter) - 0.1);
        EXPECT_LE(t.curvature, s.tubes[i].curvature_max + 0.05);
      }
      EXPECT_LE(t.curved_length + t.tip_length, t.length + 1e-12);
      EXPECT_GE(t.length, s.tubes[i].length_min - 1e-12);
      EXPECT_LE(t.length, s.tubes[i].length_max + 1e-12);
      if (i > 0) {
        EXPECT_LE(t.outer_diameter, d.tubes[i - 1].inner_diameter - s.nesting_gap + 1e-12);
        EXPECT_GE(t.length, d.tubes[i - 1].length);
      }
    }
    // Always a valid robot, and its robot file reads back to the same robot, bit for bit.
    const kinematics::RobotSpec spec = design::robotSpec(s, d);
    EXPECT_NO_THROW(kinematics::RobotModel{spec});
    const kinematics::RobotSpec back =
        io::parseRobotSpec(design::robotYaml(s, d, {"a comment"}), "designed.yaml");
    ASSERT_EQ(back.tubes.size(), spec.tubes.size());
    for (std::size_t i = 0; i < spec.tubes.size(); ++i) {
      EXPECT_EQ(back.tubes[i].outer_diameter, spec.tubes[i].outer_diameter);
      EXPECT_EQ(back.tubes[i].inner_diameter, spec.tubes[i].inner_diameter);
      EXPECT_EQ(*back.tubes[i].transmission_length, *spec.tubes[i].transmission_length);
      ASSERT_EQ(back.tubes[i].sections.size(), spec.tubes[i].sections.size());
      for (std::size_t j = 0; j < spec.tubes[i].sections.size(); ++j) {
        EXPECT_EQ(back.tubes[i].sections[j].length, spec.tubes[i].sections[j].length);
        EXPECT_EQ(back.tubes[i].sections[j].curvature, spec.tubes[i].sections[j].curvature);
      }
    }
    // encode -> decode is the identity on decoded designs, and the robot (its spec, its file
    // read back) gives its design back.
    const std::vector<double> encoded = design::encodeDesign(s, d);
    EXPECT_EQ(design::decodeDesign(s, encoded).key(), d.key());
    for (std::size_t j = 0; j < encoded.size(); ++j) {  // where the search works
      EXPECT_GE(encoded[j], bounds.first[j]) << j;
      EXPECT_LE(encoded[j], bounds.second[j]) << j;
    }
    // (The same robot: a tube with one positive arc can be the design of a first arc or of a
    // tip arc alone.)
    for (const kinematics::RobotSpec& given : {spec, back}) {
      const kinematics::RobotSpec again =
          design::robotSpec(s, design::designOfRobot(s, given, "designed.yaml"));
      ASSERT_EQ(again.tubes.size(), spec.tubes.size());
      for (std::size_t i = 0; i < spec.tubes.size(); ++i) {
        EXPECT_EQ(again.tubes[i].outer_diameter, spec.tubes[i].outer_diameter);
        ASSERT_EQ(again.tubes[i].sections.size(), spec.tubes[i].sections.size());
        for (std::size_t j = 0; j < spec.tubes[i].sections.size(); ++j) {
          EXPECT_EQ(again.tubes[i].sections[j].length, spec.tubes[i].sections[j].length);
          EXPECT_EQ(again.tubes[i].sections[j].curvature, spec.tubes[i].sections[j].curvature);
        }
      }
    }
  }
}

TEST(DesignVector, RespectsCatalogueNestingStrainAndLengths) {
  expectDecodedDesignsValid(design::defaultDesignSpace());
  expectDecodedDesignsValid(io::loadDesignSpace(std::string(CANNULA_SOURCE_DIR) +
                                                "/environments/design/bronchoscope_4tube.yaml"));
  expectDecodedDesignsValid(io::loadDesignSpace(
      std::string(CANNULA_SOURCE_DIR) + "/environments/design/bronchoscope_3tube_tip_arcs.yaml"));
}

// designOfRobot across spaces: a design of the default space is a robot of the tip-arc space
// (the same space with tip arcs it does not use), and the same design there; a robot using a tip
// arc is no robot of the default space.
TEST(DesignVector, DesignOfRobotAcceptsARobotOfASmallerSpace) {
  const DesignSpace small = design::defaultDesignSpace();
  const DesignSpace large = io::loadDesignSpace(
      std::string(CANNULA_SOURCE_DIR) + "/environments/design/bronchoscope_3tube_tip_arcs.yaml");
  const auto b = design::designBounds(small);
  std::mt19937_64 rng(11);
  for (int k = 0; k < 200; ++k) {
    std::vector<double> x(b.first.size());
    for (std::size_t j = 0; j < x.size(); ++j)
      x[j] = std::uniform_real_distribution<double>(b.first[j], b.second[j])(rng);
    const Design d = design::decodeDesign(small, x);
    const Design in_large = design::designOfRobot(large, design::robotSpec(small, d));
    EXPECT_EQ(in_large.key(), d.key());
    // And its vector in the larger space, as a search seeds it, decodes to it.
    EXPECT_EQ(design::decodeDesign(large, design::encodeDesign(large, in_large)).key(), d.key());
  }
  std::vector<double> x = design::encodeDesign(
      large,
      design::designOfRobot(large, design::robotSpec(small, design::decodeDesign(small, b.first))));
  const std::size_t inner_tip = x.size() - 2;  // the inner tube's tip curvature and length
  x[inner_tip] = -120.0;
  x[inner_tip + 1] = 0.02;
  const Design hooked = design::decodeDesign(large, x);
  ASSERT_NE(hooked.tubes[2].tip_length, 0.0);
  EXPECT_EQ(design::designOfRobot(large, design::robotSpec(large, hooked)).key(), hooked.key());
  // An inner tube that is one gentle arc, 5 1/m over its 40 mm: below the first arc's bounds
  // ([10, 200] 1/m), within the tip arc's ([-200, 200] 1/m, [3, 40] mm): the design of a tip arc
  // over the whole tube (which leaves the first arc no length). With a straight part before
  // it, the space has no such robot (every design there has a first arc of 10 1/m or more).
  kinematics::RobotSpec gentle = design::robotSpec(large, hooked);
  ASSERT_EQ(hooked.tubes[2].length, 0.04);
  gentle.tubes[2].sections = {{0.04, 5.0}};
  const Design tip_only = design::designOfRobot(large, gentle, "gentle.yaml");
  EXPECT_EQ(tip_only.tubes[2].curvature, 0.0);
  EXPECT_EQ(tip_only.tubes[2].tip_curvature, 5.0);
  EXPECT_EQ(tip_only.tubes[2].tip_length, 0.04);
  gentle.tubes[2].sections = {{0.02, 0.0}, {0.02, 5.0}};
  EXPECT_THROW((void)design::designOfRobot(large, gentle, "gentle.yaml"), Error);
  try {
    (void)design::designOfRobot(small, design::robotSpec(large, hooked), "hooked.yaml");
    ADD_FAILURE() << "a tip arc accepted by a space without tip arcs";
  } catch (const Error& e) {
    const std::string m = e.what();
    EXPECT_NE(m.find("hooked.yaml: not a robot of the design space"), std::string::npos) << m;
    EXPECT_NE(m.find("tubes[2]"), std::string::npos) << m;
    EXPECT_NE(m.find("not of the space's form"), std::string::npos) << m;
  }
}

TEST(DesignVector, DesignOfRobotRefusesRobotsOutsideTheSpaceNamingTheDifference) {
  const DesignSpace s = design::defaultDesignSpace();
  const auto b = design::designBounds(s);
  std::vector<double> mid(b.first.size());
  for (std::size_t j = 0; j < mid.size(); ++j) mid[j] = 0.5 * (b.first[j] + b.second[j]);
  const Design d = design::decodeDesign(s, mid);
  const kinematics::RobotSpec good = design::robotSpec(s, d);
  ASSERT_EQ(design::designOfRobot(s, good).key(), d.key());
  ASSERT_GT(d.tubes[2].curvature, 0.0);
  const auto refusal = [&](const kinematics::RobotSpec& r) {
    try {
      (void)design::designOfRobot(s, r, "r.yaml");
    } catch (const Error& e) {
      return std::string(e.what());
    }
    return std::string("accepted");
  };
  const auto expectRefused = [&](const kinematics::RobotSpec& r,
                                 const std::vector<std::string>& parts) {
    const std::string m = refusal(r);
    EXPECT_EQ(m.rfind("r.yaml: not a robot of the design space " + s.source + ": ", 0), 0u) << m;
    for (const std::string& part : parts) EXPECT_NE(m.find(part), std::string::npos) << m;
  };
  kinematics::RobotSpec r = good;
  r.tubes.pop_back();
  expectRefused(r, {"2 tubes, the space has 3"});
  r = good;
  r.tubes[1].outer_diameter += 0.01e-3;
  expectRefused(r, {"tubes[1]", "is not a size of the catalogue"});
  r = good;
  std::swap(r.tubes[1].outer_diameter, r.tubes[2].outer_diameter);  // sizes that do not nest
  std::swap(r.tubes[1].inner_diameter, r.tubes[2].inner_diameter);
  expectRefused(r, {"does not nest"});
  r = good;
  r.tubes[2].sections.back().curvature = s.tubes[2].curvature_max + 5.0;  // beyond the bounds
  expectRefused(r, {"tubes[2]", "sections [", "the nearest design of the space is"});
  r = good;
  r.tubes[2].sections.back().length += 0.03e-3;  // off the 0.1 mm grid
  expectRefused(r, {"tubes[2]", "sections ["});
  r = good;
  r.tubes[2].sections.back().curvature = -r.tubes[2].sections.back().curvature;
  expectRefused(r, {"tubes[2]", "not of the space's form"});
  r = good;
  r.tubes[2].sections.push_back({0.001, 0.0});  // straight after the arc
  expectRefused(r, {"tubes[2]", "not of the space's form"});
  r = good;
  r.tubes[0].youngs_modulus *= 1.01;
  expectRefused(r, {"tubes[0]", "material"});
  r = good;
  r.tubes[1].transmission_length = *r.tubes[1].transmission_length + 0.01;
  expectRefused(r, {"tubes[1]", "transmission_length"});
  r = good;
  r.tubes[1].rotation_max = 1.0;
  expectRefused(r, {"tubes[1]", "rotation limits"});
  r = good;
  r.torsion = kinematics::TorsionModel::Rigid;
  expectRefused(r, {"torsion"});
  r = good;
  r.tubes[0].name = "renamed";  // names are not compared
  EXPECT_EQ(design::designOfRobot(s, r).key(), d.key());
}

TEST(DesignVector, StrainLimitClampsTheCurvature) {
  DesignSpace s = io::parseDesignSpace(design_fixture::kTorusSpaceYaml, "t.yaml");
  s.strain_limit = 0.01;  // 0.64 mm OD: kappa <= 31.25 1/m
  const Design d = design::decodeDesign(s, {0.5, 0.0, 0.0, 0.01, 0.99, 80.0, 0.045, 0.045});
  EXPECT_EQ(d.tubes[1].outer_diameter, 0.64e-3);
  EXPECT_LE(d.tubes[1].curvature, 31.25);
  EXPECT_GE(d.tubes[1].curvature, 31.1);
  EXPECT_THROW(design::decodeDesign(s, {0.5, 10.0}), Error);
}

/// A tube straight - arc - tip arc, against the closed form of two planar arcs: the robot of the
/// decoded design, fully extended and unturned, ends where the arcs put it.
TEST(DesignVector, TipArcShapesTheTube) {
  const DesignSpace s = io::parseDesignSpace(
      replaced(
          oneTubeWithTipArc("    tip_arc:\n      curvature: [-80, 80]\n      length: [2, 30]\n"),
          "curved_length: [40, 40]", "curved_length: [5, 40]"),
      "t.yaml");
  ASSERT_EQ(design::designDimension(s), 6);
  // 0.51 mm OD (the first of two open sizes); arc 10 mm at 50 1/m, then 10 mm at -40 1/m.
  const Design d = design::decodeDesign(s, {0.2, 50.0, 0.010, 0.040, -40.0, 0.010});
  const design::TubeDesign& t = d.tubes[0];
  EXPECT_EQ(t.outer_diameter, 0.51e-3);
  EXPECT_EQ(t.curvature, 50.0);
  EXPECT_EQ(t.tip_curvature, -40.0);
  EXPECT_EQ(t.tip_length, 10e-3);
  EXPECT_EQ(t.curved_length, 10e-3);
  const kinematics::RobotSpec spec = design::robotSpec(s, d);
  ASSERT_EQ(spec.tubes[0].sections.size(), 3u);
  EXPECT_DOUBLE_EQ(spec.tubes[0].sections[0].length, 20e-3);
  EXPECT_EQ(spec.tubes[0].sections[1].curvature, 50.0);
  EXPECT_EQ(spec.tubes[0].sections[2].curvature, -40.0);
  EXPECT_DOUBLE_EQ(spec.tubes[0].sections[2].length, 10e-3);

  const kinematics::RobotModel model(spec);
  kinematics::KinematicsData data(model);
  kinematics::Configuration q;
  q.translation = kinematics::TubeVector::Zero(1);
  q.rotation = kinematics::TubeVector::Zero(1);
  const kinematics::FkResult fk = kinematics::forwardKinematics(model, data, q);
  ASSERT_EQ(fk.status, kinematics::FkStatus::Ok);
  // In the x-z plane: 20 mm straight, 0.5 rad round towards +x, then 0.4 rad back.
  const double k1 = 50.0, k2 = -40.0, c = 10e-3, a = k1 * c;
  const double x1 = (1.0 - std::cos(a)) / k1, z1 = 20e-3 + std::sin(a) / k1;
  const double xl = (1.0 - std::cos(k2 * c)) / k2, zl = std::sin(k2 * c) / k2;
  const Eigen::Vector3d expected(x1 + xl * std::cos(a) + zl * std::sin(a), 0.0,
                                 z1 - xl * std::sin(a) + zl * std::cos(a));
  EXPECT_LT((fk.tip.translation() - expected).norm(), 1e-9) << fk.tip.translation().transpose();
  // The tip points 0.1 rad from z towards +x.
  EXPECT_NEAR(std::atan2(fk.tip.linear()(0, 2), fk.tip.linear()(2, 2)), a + k2 * c, 1e-9);

  // Decoding rules: the strain limit clamps the tip arc's magnitude and keeps its sign; a tip
  // curvature that rounds to 0 leaves no tip arc, and the first arc may then take the whole
  // tube; a tip arc takes its length before the first arc does.
  DesignSpace tight = s;
  tight.strain_limit = 0.01;  // 0.51 mm: |kappa| <= 39.2 1/m
  const design::TubeDesign clamped =
      design::decodeDesign(tight, {0.2, 50.0, 0.010, 0.040, -80.0, 0.010}).tubes[0];
  EXPECT_LT(clamped.tip_curvature, -39.1);
  EXPECT_LE(clamped.strain(), 0.01 + 1e-12);
  const design::TubeDesign none =
      design::decodeDesign(s, {0.2, 50.0, 0.040, 0.040, 0.04, 0.010}).tubes[0];
  EXPECT_EQ(none.tip_curvature, 0.0);
  EXPECT_EQ(none.tip_length, 0.0);
  EXPECT_EQ(none.curved_length, 40e-3);
  EXPECT_EQ(design::robotSpec(s, design::decodeDesign(s, {0.2, 50.0, 0.040, 0.040, 0.04, 0.010}))
                .tubes[0]
                .sections.size(),
            1u);
  const design::TubeDesign long_tip =
      design::decodeDesign(s, {0.2, 50.0, 0.040, 0.040, 30.0, 0.030}).tubes[0];
  EXPECT_EQ(long_tip.tip_length, 30e-3);
  EXPECT_EQ(long_tip.curved_length, 10e-3);
  // Designs that differ only in their tip arc are different robots (cache keys).
  EXPECT_NE(design::decodeDesign(s, {0.2, 50.0, 0.010, 0.040, -40.0, 0.010}).key(),
            design::decodeDesign(s, {0.2, 50.0, 0.010, 0.040, 40.0, 0.010}).key());
}

class TorusDesign : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    dir_ = new std::string(design_fixture::tempDir("design_test"));
    const std::string stl = design_fixture::torusStl(*dir_);
    space_ = new DesignSpace(io::parseDesignSpace(design_fixture::kTorusSpaceYaml, "torus.yaml"));
    io::SceneSpec spec;
    spec.source = "torus";
    spec.length_unit = "mm";
    spec.metres_per_unit = 1e-3;
    spec.robot = design::robotSpec(
        *space_, design::decodeDesign(*space_, {0.5, 0.0, 0.0, 0.01, 0.5, 40.0, 0.045, 0.045}));
    io::SceneEntry e;
    e.type = io::SceneEntry::Type::Mesh;
    e.role = io::SceneRole::Lumen;
    e.name = "torus";
    e.file = stl;
    e.length_unit = "mm";
    e.metres_per_unit = 1e-3;
    spec.environment.push_back(e);
    scene_ = new environment::Scene(spec);
  }
  static void TearDownTestSuite() {
    delete scene_;
    delete space_;
    std::filesystem::remove_all(*dir_);
    delete dir_;
  }
  static design::ObjectiveOptions options(int jobs) {
    design::ObjectiveOptions o;
    o.jobs = jobs;
    o.plan_iterations = 400;
    return o;
  }
  /// Curvatures near 1/R only: every design solves a task or more.
  static DesignSpace narrowSpace() {
    return io::parseDesignSpace(
        replaced(design_fixture::kTorusSpaceYaml, "curvature: [5, 80]", "curvature: [34, 48]"),
        "narrow.yaml");
  }
  /// A search of population 8 and seed 5 ended by `generations`.
  static design::SearchOptions seededSearch(int generations) {
    design::SearchOptions so;
    so.population = 8;
    so.generations = generations;
    so.time = 0.0;
    so.seed = 5;
    return so;
  }
  static Design withCurvature(double kappa) {
    return design::decodeDesign(*space_, {0.0, 0.0, 0.0, 0.01, 0.0, kappa, 0.045, 0.045});
  }
  static std::string* dir_;
  static DesignSpace* space_;
  static environment::Scene* scene_;
};
std::string* TorusDesign::dir_ = nullptr;
DesignSpace* TorusDesign::space_ = nullptr;
environment::Scene* TorusDesign::scene_ = nullptr;

TEST_F(TorusDesign, ObjectivePeaksAtTheLumensCurvature) {
  ASSERT_TRUE(scene_->withBase(Eigen::Isometry3d::Identity()).baseInsideLumen());
  design::Objective objective(*scene_, design_fixture::torusTasks(), *space_, options(2));
  EXPECT_TRUE(objective.excludedTasks().empty());
  const design::Evaluation best = objective.evaluate(withCurvature(40.0));
  EXPECT_EQ(best.solved, 3);
  for (const design::TaskOutcome& o : best.tasks) {
    EXPECT_EQ(o.stage, design::TaskStage::Solved) << o.id;
    EXPECT_GE(o.min_margin, planning::ValidityOptions().min_margin);
    // At least the planner's clearance, at most what the lumen leaves around the thinner tube.
    EXPECT_GE(o.min_clearance, planning::ValidityOptions().clearance);
    EXPECT_LE(o.min_clearance, design_fixture::kLumenRadius - 0.51e-3 / 2);
  }
  // Far from 1/R the arc leaves the circle: the farther targets are out of reach.
  const design::Evaluation off = objective.evaluate(withCurvature(20.0));
  EXPECT_LT(off.solved, 3);
  EXPECT_LT(off.score, best.score);
  EXPECT_LT(objective.evaluate(withCurvature(38.0)).score, best.score);
  EXPECT_LT(objective.evaluate(withCurvature(55.0)).score, best.score);
  // Cached: the same design again costs no evaluation.
  const int before = objective.evaluations();
  EXPECT_EQ(objective.evaluate(withCurvature(40.0)).score, best.score);
  EXPECT_EQ(objective.evaluations(), before);
  EXPECT_EQ(objective.cacheHits(), 1);
}

TEST_F(TorusDesign, ObjectiveDoesNotDependOnTheThreadCount) {
  design::Objective one(*scene_, design_fixture::torusTasks(), *space_, options(1));
  design::Objective two(*scene_, design_fixture::torusTasks(), *space_, options(3));
  for (double kappa : {38.0, 41.5}) {
    const design::Evaluation a = one.evaluate(withCurvature(kappa));
    const design::Evaluation b = two.evaluate(withCurvature(kappa));
    EXPECT_EQ(a.score, b.score) << kappa;
    ASSERT_EQ(a.tasks.size(), b.tasks.size());
    for (std::size_t i = 0; i < a.tasks.size(); ++i) {
      EXPECT_EQ(a.tasks[i].stage, b.tasks[i].stage);
      EXPECT_EQ(a.tasks[i].min_clearance, b.tasks[i].min_clearance);
    }
  }
}

TEST_F(TorusDesign, TargetsOutsideTheLumenAreOutForEveryDesign) {
  std::vector<io::PlanningTask> tasks = design_fixture::torusTasks();
  io::PlanningTask outside;
  outside.id = "outside";
  outside.target = design_fixture::onCircle(60.0) + Eigen::Vector3d(0, 2.3e-3, 0);  // 1 mm beyond r
  tasks.push_back(outside);
  // 0.1 mm inside the wall: in the lumen, but no tube of the catalogue fits there with the
  // clearance.
  io::PlanningTask near = outside;
  near.id = "near";
  near.target = design_fixture::onCircle(60.0) + Eigen::Vector3d(0, 1.2e-3, 0);
  tasks.push_back(near);
  design::Objective objective(*scene_, tasks, *space_, options(2));
  ASSERT_EQ(objective.excludedTasks(), (std::vector<int>{3, 4}));
  const design::Evaluation e = objective.evaluate(withCurvature(40.0));
  EXPECT_EQ(e.tasks[3].stage, design::TaskStage::TargetOutsideLumen);
  EXPECT_NEAR(e.tasks[3].target_wall_distance, -1e-3, 0.05e-3);
  EXPECT_EQ(e.tasks[4].stage, design::TaskStage::TargetNearWall);
  EXPECT_STREQ(design::toString(e.tasks[4].stage), "target_near_wall");
  EXPECT_NEAR(e.tasks[4].target_wall_distance, 0.1e-3, 0.05e-3);
  EXPECT_EQ(e.solved, 3);
}

TEST_F(TorusDesign, FurthestOutcomesAreTheBestStageOfAnyDesignEvaluated) {
  std::vector<io::PlanningTask> tasks = design_fixture::torusTasks();
  io::PlanningTask outside;
  outside.id = "outside";
  outside.target = design_fixture::onCircle(60.0) + Eigen::Vector3d(0, 2.3e-3, 0);
  tasks.push_back(outside);
  design::Objective objective(*scene_, tasks, *space_, options(2));
  // Before any evaluation: the screening (the excluded task's stage; the others not reached).
  std::vector<design::TaskOutcome> f = objective.furthestOutcomes();
  ASSERT_EQ(f.size(), 4u);
  EXPECT_EQ(f[3].stage, design::TaskStage::TargetOutsideLumen);
  for (int i = 0; i < 3; ++i) {
    EXPECT_EQ(f[i].stage, design::TaskStage::OutOfReach);
    EXPECT_TRUE(std::isinf(f[i].closest_tip_distance));
  }
  // Two designs; per task the later stage of the two (the closer tip among out-of-reach ones,
  // the larger clearance among solved ones), whichever order they come in.
  const design::Evaluation a = objective.evaluate(withCurvature(20.0));
  const design::Evaluation b = objective.evaluate(withCurvature(40.0));
  const auto expected = [&](std::size_t i) {
    const design::TaskOutcome& x = a.tasks[i];
    const design::TaskOutcome& y = b.tasks[i];
    if (x.stage != y.stage) return static_cast<int>(x.stage) > static_cast<int>(y.stage) ? x : y;
    if (x.stage == design::TaskStage::OutOfReach)
      return x.closest_tip_distance <= y.closest_tip_distance ? x : y;
    if (x.stage == design::TaskStage::Solved) return x.min_clearance >= y.min_clearance ? x : y;
    return x;
  };
  f = objective.furthestOutcomes();
  ASSERT_LT(a.solved, b.solved);  // the two differ, so the maximum is not one design's outcome
  for (std::size_t i = 0; i < 4; ++i) {
    EXPECT_EQ(f[i].stage, expected(i).stage) << i;
    EXPECT_EQ(f[i].closest_tip_distance, expected(i).closest_tip_distance) << i;
    EXPECT_EQ(f[i].min_clearance, expected(i).min_clearance) << i;
  }
  design::Objective reversed(*scene_, tasks, *space_, options(1));
  reversed.evaluate(withCurvature(40.0));
  reversed.evaluate(withCurvature(20.0));
  const std::vector<design::TaskOutcome> g = reversed.furthestOutcomes();
  for (std::size_t i = 0; i < 4; ++i) {
    EXPECT_EQ(g[i].stage, f[i].stage) << i;
    EXPECT_EQ(g[i].closest_tip_distance, f[i].closest_tip_distance) << i;
  }
  // A robot given for comparison is not a design of the space: it changes nothing.
  design::Objective fresh(*scene_, tasks, *space_, options(1));
  fresh.evaluate(std::make_shared<const kinematics::RobotModel>(
      design::robotSpec(*space_, withCurvature(40.0))));
  for (const design::TaskOutcome& o : fresh.furthestOutcomes())
    EXPECT_NE(o.stage, design::TaskStage::Solved);
}

TEST_F(TorusDesign, SecondaryTasksBreakTiesAndLeaveThePrimaryOutcomesAlone) {
  const std::vector<io::PlanningTask> all = design_fixture::torusTasks();
  const std::vector<io::PlanningTask> primary(all.begin(), all.begin() + 1);  // arc50
  std::vector<io::PlanningTask> secondary(all.begin() + 1, all.end());        // arc65, arc80
  io::PlanningTask outside;
  outside.id = "outside";
  outside.target = design_fixture::onCircle(60.0) + Eigen::Vector3d(0, 2.3e-3, 0);
  secondary.push_back(outside);
  design::Objective both(*scene_, primary, *space_, options(2), secondary);
  EXPECT_EQ(both.tasks().size(), 1u);
  EXPECT_EQ(both.secondaryTasks().size(), 3u);
  EXPECT_EQ(both.excludedTasks(), std::vector<int>{3});  // indices run on into the secondary ones
  // The primary tasks alone, and the secondary ones as primary tasks with the seeds they get
  // after the one primary task (seed + 7919 i).
  design::Objective alone(*scene_, primary, *space_, options(2));
  design::ObjectiveOptions shifted = options(2);
  shifted.seed += 7919u;
  design::Objective others(*scene_, secondary, *space_, shifted);

  std::vector<design::Evaluation> evaluations;
  for (double kappa : {20.0, 40.0, 44.0, 46.0, 48.0}) {
    const Design d = withCurvature(kappa);
    const design::Evaluation e = both.evaluate(d);
    const design::Evaluation p = alone.evaluate(d);
    const design::Evaluation q = others.evaluate(d);
    ASSERT_EQ(e.tasks.size(), 1u);
    ASSERT_EQ(e.secondary.size(), 3u);
    EXPECT_EQ(e.tasks[0].stage, p.tasks[0].stage) << kappa;
    EXPECT_EQ(e.tasks[0].min_clearance, p.tasks[0].min_clearance) << kappa;
    EXPECT_EQ(e.solved, p.solved) << kappa;
    EXPECT_EQ(e.min_clearance, p.min_clearance) << kappa;
    for (std::size_t i = 0; i < 3; ++i) {
      EXPECT_EQ(e.secondary[i].stage, q.tasks[i].stage) << kappa << " " << i;
      EXPECT_EQ(e.secondary[i].closest_tip_distance, q.tasks[i].closest_tip_distance) << kappa;
    }
    EXPECT_EQ(e.secondary_solved, q.solved) << kappa;
    EXPECT_EQ(e.secondary[2].stage, design::TaskStage::TargetOutsideLumen);
    // score = solved + (s + t) / (n + 1) with the tie-break t in [0, 0.501): the integer part
    // is the primary count, the fraction orders by the secondary count first.
    EXPECT_EQ(std::floor(e.score), e.solved) << kappa;
    const double fraction = (e.score - e.solved) * 4.0;
    EXPECT_GE(fraction, e.secondary_solved) << kappa;
    EXPECT_LT(fraction, e.secondary_solved + 0.501) << kappa;
    evaluations.push_back(e);
  }
  // Designs of equal primary count that solve more secondary tasks score higher, whatever
  // their clearance; such pairs exist among these (past 1/R the arc leaves the circle, the
  // farther targets first).
  int pairs = 0;
  for (const design::Evaluation& a : evaluations)
    for (const design::Evaluation& b : evaluations)
      if (a.solved == b.solved && a.secondary_solved > b.secondary_solved) {
        EXPECT_GT(a.score, b.score);
        ++pairs;
      }
  EXPECT_GT(pairs, 0);
  // The furthest outcomes cover the secondary tasks too, after the primary ones.
  const std::vector<design::TaskOutcome> f = both.furthestOutcomes();
  ASSERT_EQ(f.size(), 4u);
  EXPECT_EQ(f[0].id, "arc50");
  EXPECT_EQ(f[3].id, "outside");
}

TEST_F(TorusDesign, SearchFindsTheCurvatureOfTheLumenDeterministically) {
  design::SearchOptions so = seededSearch(6);
  design::Objective a(*scene_, design_fixture::torusTasks(), *space_, options(2));
  const design::SearchResult ra = design::searchDesign(a, so);
  EXPECT_EQ(ra.evaluation.solved, 3);
  EXPECT_NEAR(ra.design.tubes[1].curvature, 1.0 / design_fixture::kBendRadius, 5.0);
  EXPECT_EQ(ra.stopped_by, "generations");
  EXPECT_EQ(ra.generations, 6);
  EXPECT_EQ(ra.fitness_calls, 8 * 7);
  EXPECT_EQ(ra.furthest.size(), ra.evaluation.tasks.size());
  for (std::size_t i = 0; i < ra.furthest.size(); ++i)  // the best design is one of them
    EXPECT_GE(static_cast<int>(ra.furthest[i].stage),
              static_cast<int>(ra.evaluation.tasks[i].stage));
  // The same seed, a fresh objective (no shared cache) and another thread count: the same design.
  design::Objective b(*scene_, design_fixture::torusTasks(), *space_, options(1));
  const design::SearchResult rb = design::searchDesign(b, so);
  EXPECT_EQ(rb.design.key(), ra.design.key());
  EXPECT_EQ(rb.evaluation.score, ra.evaluation.score);
  // Catalogue and strain limit.
  const design::TubeDesign& t = ra.design.tubes[1];
  EXPECT_EQ(t.outer_diameter,
            space_->catalogue.at(static_cast<std::size_t>(t.size)).outer_diameter);
  EXPECT_LE(t.curvature * t.outer_diameter / 2, space_->strain_limit);
}

TEST_F(TorusDesign, StopRequestEndsAnEvaluationInsideItsStagesUncached) {
  const Design d = withCurvature(40.0);
  design::Objective reference(*scene_, design_fixture::torusTasks(), *space_, options(1));
  const design::Evaluation full = reference.evaluate(d);
  ASSERT_EQ(full.solved, 3);
  // A request that never comes: the same evaluation, polled far more often than once per task
  // and stage (inside the goal search and the planner).
  design::Objective quiet(*scene_, design_fixture::torusTasks(), *space_, options(1));
  int polls = 0;
  const design::Evaluation same = quiet.evaluate(d, 0, [&] {
    ++polls;
    return false;
  });
  EXPECT_FALSE(same.interrupted);
  EXPECT_EQ(same.score, full.score);
  EXPECT_EQ(same.solved, full.solved);
  EXPECT_GT(polls, 3 * static_cast<int>(full.tasks.size()));
  // A request half-way: interrupted, neither counted nor cached; evaluated again without one it
  // is the full evaluation.
  design::Objective stopped(*scene_, design_fixture::torusTasks(), *space_, options(1));
  int calls = 0;
  const design::Evaluation cut = stopped.evaluate(d, 0, [&] { return ++calls > polls / 2; });
  EXPECT_TRUE(cut.interrupted);
  EXPECT_EQ(cut.solved, 0);
  EXPECT_TRUE(cut.tasks.empty());
  EXPECT_EQ(stopped.evaluations(), 0);
  const design::Evaluation again = stopped.evaluate(d);
  EXPECT_FALSE(again.interrupted);
  EXPECT_EQ(again.score, full.score);
  EXPECT_EQ(stopped.evaluations(), 1);
  EXPECT_EQ(stopped.cacheHits(), 0);
}

TEST_F(TorusDesign, SearchStoppedInsideAGenerationReturnsTheGenerationsCompleted) {
  // The search of 3 generations, and the same search asked to stop a few polls into its
  // fourth generation (inside an evaluation: the first poll after a generation is the loop's).
  design::Objective three(*scene_, design_fixture::torusTasks(), *space_, options(1));
  const design::SearchResult r3 = design::searchDesign(three, seededSearch(3));
  ASSERT_EQ(r3.generations, 3);
  design::SearchOptions so = seededSearch(6);
  int reported = -1, polls_after = 0;
  so.progress = [&](const design::SearchProgress& p) { reported = p.generation; };
  so.should_stop = [&] { return reported >= 3 && ++polls_after > 5; };
  design::Objective cut(*scene_, design_fixture::torusTasks(), *space_, options(1));
  const design::SearchResult r = design::searchDesign(cut, so);
  EXPECT_EQ(r.stopped_by, "stopped");
  EXPECT_EQ(r.generations, 3);
  EXPECT_EQ(reported, 3);  // no generation reported after the stop
  EXPECT_GT(polls_after, 5);
  EXPECT_EQ(r.design.key(), r3.design.key());
  EXPECT_EQ(r.evaluation.score, r3.evaluation.score);
  ASSERT_EQ(r.population.size(), r3.population.size());
  for (std::size_t i = 0; i < r.population.size(); ++i)
    EXPECT_EQ(r.population[i].key(), r3.population[i].key()) << i;
  // Stopped during the initial population: no design.
  design::Objective early(*scene_, design_fixture::torusTasks(), *space_, options(1));
  design::SearchOptions first = seededSearch(6);
  int polls = 0;
  first.should_stop = [&] { return ++polls > 5; };
  const design::SearchResult r0 = design::searchDesign(early, first);
  EXPECT_EQ(r0.stopped_by, "stopped");
  EXPECT_EQ(r0.generations, 0);
  EXPECT_TRUE(r0.population.empty());
  EXPECT_TRUE(r0.design.tubes.empty());
}

TEST_F(TorusDesign, RacedEvaluationEqualsTheFullOneOrStopsBelowItsBound) {
  const std::vector<io::PlanningTask> all = design_fixture::torusTasks();
  const std::vector<io::PlanningTask> primary(all.begin(), all.end());
  const std::vector<io::PlanningTask> secondary(all.begin() + 1, all.end());
  const int n = static_cast<int>(primary.size());
  int pruned_seen = 0;
  for (double kappa : {20.0, 38.0, 40.0, 46.0}) {
    const Design d = withCurvature(kappa);
    design::Objective reference(*scene_, primary, *space_, options(2), secondary);
    const design::Evaluation full = reference.evaluate(d);
    EXPECT_FALSE(full.pruned);
    EXPECT_EQ(full.solved_upper_bound, full.solved);
    for (int bound = 0; bound <= n + 1; ++bound) {
      // A fresh objective each time: no cache between the bounds.
      design::Objective raced(*scene_, primary, *space_, options(2), secondary);
      const design::Evaluation e = raced.evaluate(d, bound);
      if (bound <= full.solved) {  // the bound is met: the full evaluation, to the bit
        EXPECT_FALSE(e.pruned) << kappa << " " << bound;
        EXPECT_EQ(e.score, full.score) << kappa << " " << bound;
        EXPECT_EQ(e.secondary_solved, full.secondary_solved);
        for (std::size_t i = 0; i < e.tasks.size(); ++i) {
          EXPECT_EQ(e.tasks[i].stage, full.tasks[i].stage) << kappa << " " << bound << " " << i;
          EXPECT_EQ(e.tasks[i].min_clearance, full.tasks[i].min_clearance);
          EXPECT_EQ(e.tasks[i].goal_states, full.tasks[i].goal_states);
        }
        for (std::size_t i = 0; i < e.secondary.size(); ++i)
          EXPECT_EQ(e.secondary[i].stage, full.secondary[i].stage);
        EXPECT_EQ(raced.prunedEvaluations(), 0);
        continue;
      }
      // Out of reach: stopped, scoring below the bound (below any design that meets it), with
      // bounds that hold the true count.
      ++pruned_seen;
      EXPECT_TRUE(e.pruned) << kappa << " " << bound;
      EXPECT_EQ(raced.prunedEvaluations(), 1);
      EXPECT_EQ(e.score, e.solved);
      EXPECT_LT(e.score, bound);
      EXPECT_LE(e.solved, full.solved);
      EXPECT_GE(e.solved_upper_bound, full.solved);
      EXPECT_LT(e.solved_upper_bound, bound);
      for (const design::TaskOutcome& o : e.secondary)
        EXPECT_EQ(o.stage, design::TaskStage::Skipped);
      // What it decided, it decided right; what it left open shows a stage the full evaluation
      // got past (reached: a later stage than out of reach; goals found: planned after).
      const std::vector<design::TaskOutcome> f = raced.furthestOutcomes();
      for (std::size_t i = 0; i < e.tasks.size(); ++i) {
        const design::TaskStage got = e.tasks[i].stage, truth = full.tasks[i].stage;
        EXPECT_EQ(f[i].stage, got) << i;  // one design: its outcomes are the furthest
        if (got == design::TaskStage::Reached) {
          EXPECT_GT(static_cast<int>(truth), static_cast<int>(design::TaskStage::OutOfReach));
        } else if (got == design::TaskStage::GoalsFound) {
          EXPECT_GT(static_cast<int>(truth), static_cast<int>(design::TaskStage::NoGoal));
          EXPECT_EQ(e.tasks[i].goal_states, full.tasks[i].goal_states);
        } else {
          EXPECT_EQ(got, truth) << kappa << " " << bound << " " << i;
          EXPECT_EQ(e.tasks[i].closest_tip_distance, full.tasks[i].closest_tip_distance);
        }
      }
      // Cached while the bound stays out of reach; a lower bound evaluates it again, in full.
      const int before = raced.evaluations();
      EXPECT_TRUE(raced.evaluate(d, bound).pruned);
      EXPECT_EQ(raced.evaluations(), before);
      const design::Evaluation again = raced.evaluate(d, 0);
      EXPECT_EQ(raced.evaluations(), before + 1);
      EXPECT_FALSE(again.pruned);
      EXPECT_EQ(again.score, full.score);
      EXPECT_EQ(raced.evaluate(d, bound).score, full.score);  // now a full entry: a hit
      EXPECT_EQ(raced.evaluations(), before + 1);
    }
  }
  EXPECT_GT(pruned_seen, 0);
  design::Objective objective(*scene_, primary, *space_, options(1));
  EXPECT_THROW(objective.evaluate(withCurvature(40.0), -1), Error);
  EXPECT_STREQ(design::toString(design::TaskStage::Skipped), "skipped");
  EXPECT_STREQ(design::toString(design::TaskStage::Reached), "reached");
  EXPECT_STREQ(design::toString(design::TaskStage::GoalsFound), "goals_found");
}

TEST_F(TorusDesign, SearchTakesTheSameStepsWithAndWithoutRacing) {
  // Curvatures near 1/R, where every design solves a task or more: the population's weakest
  // soon solves some, and trials that solve fewer lose early.
  const DesignSpace narrow = narrowSpace();
  design::SearchOptions so = seededSearch(8);
  design::Objective raced(*scene_, design_fixture::torusTasks(), narrow, options(2));
  const design::SearchResult a = design::searchDesign(raced, so);
  so.prune = false;
  design::Objective full(*scene_, design_fixture::torusTasks(), narrow, options(2));
  const design::SearchResult b = design::searchDesign(full, so);
  EXPECT_EQ(a.design.key(), b.design.key());
  EXPECT_EQ(a.evaluation.score, b.evaluation.score);
  // Every member of the final population, to the bit: no decision of the search differed.
  ASSERT_EQ(a.population.size(), 8u);
  ASSERT_EQ(b.population.size(), 8u);
  for (std::size_t i = 0; i < 8; ++i) {
    EXPECT_EQ(a.population[i].key(), b.population[i].key()) << i;
    EXPECT_EQ(a.population_scores[i], b.population_scores[i]) << i;
  }
  // A pruned design met again under a bound within its reach is evaluated again.
  EXPECT_GE(a.evaluations, b.evaluations);
  EXPECT_EQ(b.pruned, 0);
  EXPECT_GT(a.pruned, 0) << a.evaluations;  // trials did lose early
  EXPECT_EQ(a.pruned, raced.prunedEvaluations());
}

TEST_F(TorusDesign, StalledSearchRestartsAroundItsBestDesign) {
  // In the narrowed space the search soon solves all 3 tasks and can gain no more: with
  // restart_after = 2 it must restart every 2 generations from then on, keeping the best.
  const DesignSpace narrow = narrowSpace();
  design::SearchOptions so = seededSearch(9);
  so.restart_after = 2;
  std::vector<design::SearchProgress> log;
  so.progress = [&](const design::SearchProgress& p) { log.push_back(p); };
  design::Objective a(*scene_, design_fixture::torusTasks(), narrow, options(2));
  const design::SearchResult ra = design::searchDesign(a, so);
  ASSERT_EQ(log.size(), 10u);
  // The rule, replayed on the progress: a restart exactly when the best design has solved no
  // more tasks for restart_after generations since the last gain or restart (none after the
  // last generation); the best never gets worse.
  std::pair<int, int> best{log[0].best_solved, log[0].best_secondary_solved};
  int since = 0, restarts = 0;
  for (std::size_t g = 1; g < log.size(); ++g) {
    const std::pair<int, int> c{log[g].best_solved, log[g].best_secondary_solved};
    EXPECT_GE(log[g].best_score, log[g - 1].best_score) << g;
    if (c > best) {
      best = c;
      since = static_cast<int>(g);
    } else if (static_cast<int>(g) - since >= so.restart_after && g < 9) {
      ++restarts;
      since = static_cast<int>(g);
    }
    EXPECT_EQ(log[g].restarts, restarts) << g;
  }
  EXPECT_GT(ra.restarts, 0);
  EXPECT_EQ(ra.restarts, restarts);
  // Each restart draws population - 1 new designs; a design as good as the best is among the
  // final members (the best itself, or the trial that tied it and took its slot: sade replaces
  // a member by a trial at least as good, while pagmo's champion stays the first found).
  EXPECT_EQ(ra.fitness_calls, 8 * 10 + 7 * ra.restarts);
  ASSERT_EQ(ra.population.size(), 8u);
  ASSERT_EQ(ra.population_scores.size(), 8u);
  bool kept = false;
  for (std::size_t i = 0; i < ra.population.size(); ++i)
    kept = kept || ra.population[i].key() == ra.design.key() ||
           ra.population_scores[i] == ra.evaluation.score;
  EXPECT_TRUE(kept);
  for (const double score : ra.population_scores) EXPECT_LE(score, ra.evaluation.score);
  EXPECT_EQ(ra.evaluation.solved, 3);
  // Deterministic: the same seed, a fresh objective, another thread count.
  design::Objective b(*scene_, design_fixture::torusTasks(), narrow, options(1));
  so.progress = nullptr;
  const design::SearchResult rb = design::searchDesign(b, so);
  EXPECT_EQ(rb.restarts, ra.restarts);
  ASSERT_EQ(rb.population.size(), 8u);
  for (std::size_t i = 0; i < 8; ++i) {
    EXPECT_EQ(rb.population[i].key(), ra.population[i].key()) << i;
    EXPECT_EQ(rb.population_scores[i], ra.population_scores[i]) << i;
  }
  // 0: never.
  so.restart_after = 0;
  so.generations = 5;
  design::Objective c(*scene_, design_fixture::torusTasks(), narrow, options(2));
  EXPECT_EQ(design::searchDesign(c, so).restarts, 0);
}

// SearchOptions::initial: a design given to the search is in its initial population (the
// best of generation 0 is at least as good), is never lost, and the search stays deterministic;
// designs that do not fit are refused.
TEST_F(TorusDesign, InitialDesignsJoinThePopulationAndAreNeverLost) {
  const Design best = withCurvature(1.0 / design_fixture::kBendRadius);
  design::Objective probe(*scene_, design_fixture::torusTasks(), *space_, options(2));
  const design::Evaluation e = probe.evaluate(best);
  ASSERT_EQ(e.solved, 3);
  design::SearchOptions so = seededSearch(1);
  std::vector<design::SearchProgress> log;
  so.progress = [&](const design::SearchProgress& p) { log.push_back(p); };
  design::Objective a(*scene_, design_fixture::torusTasks(), *space_, options(2));
  const design::SearchResult drawn = design::searchDesign(a, so);
  ASSERT_EQ(log.size(), 2u);
  // Without it, this seed's drawn population solves fewer at generation 0 (so the check below
  // can fail).
  EXPECT_LT(log[0].best_solved, 3);
  log.clear();
  so.initial = {withCurvature(10.0), best};
  design::Objective b(*scene_, design_fixture::torusTasks(), *space_, options(2));
  const design::SearchResult seeded = design::searchDesign(b, so);
  ASSERT_EQ(log.size(), 2u);
  EXPECT_EQ(log[0].best_solved, 3);
  EXPECT_GE(log[0].best_score, e.score);
  EXPECT_GE(seeded.evaluation.score, e.score);
  EXPECT_EQ(seeded.fitness_calls, drawn.fitness_calls);  // the same population size
  // The same seed and initial designs, a fresh objective and one thread: the same search.
  so.progress = nullptr;
  design::Objective c(*scene_, design_fixture::torusTasks(), *space_, options(1));
  const design::SearchResult again = design::searchDesign(c, so);
  ASSERT_EQ(again.population.size(), seeded.population.size());
  for (std::size_t i = 0; i < again.population.size(); ++i)
    EXPECT_EQ(again.population[i].key(), seeded.population[i].key()) << i;
  // More initial designs than the population; a design the space cannot make.
  so.initial.assign(9, best);
  EXPECT_THROW(design::searchDesign(c, so), Error);
  Design wild = best;
  wild.tubes[1].curvature = 300.0;  // beyond the space's [5, 80] 1/m
  so.initial = {wild};
  try {
    (void)design::searchDesign(c, so);
    ADD_FAILURE() << "a design outside the space accepted";
  } catch (const Error& err) {
    EXPECT_NE(std::string(err.what()).find("initial[0]: not a design of the space"),
              std::string::npos)
        << err.what();
  }
}

TEST_F(TorusDesign, SearchRefusesUnboundedOrTinyRuns) {
  design::Objective objective(*scene_, design_fixture::torusTasks(), *space_, options(1));
  design::SearchOptions so;
  so.time = 0.0;
  so.generations = 0;
  EXPECT_THROW(design::searchDesign(objective, so), Error);
  so.generations = 1;
  so.population = 5;
  EXPECT_THROW(design::searchDesign(objective, so), Error);
  so.population = 8;
  so.restart_after = -1;
  EXPECT_THROW(design::searchDesign(objective, so), Error);
}

// A space whose robots no robot file holds (a modulus of 1e300 Pa) is refused when the objective
// is made, naming the space, not after a search by the robot file's read-back; one written in GPa
// (58 Pa) is accepted with a warning naming the modulus, and the torus space has none.
TEST_F(TorusDesign, SpacesAreCheckedAsTheRobotFilesTheyMake) {
  EXPECT_TRUE(design::checkSpaceRobots(*space_).empty());
  const DesignSpace huge = io::parseDesignSpace(
      replaced(design_fixture::kTorusSpaceYaml, "youngs_modulus: 58.0e9", "youngs_modulus: 1e300"),
      "huge.yaml");
  try {
    design::Objective objective(*scene_, design_fixture::torusTasks(), huge, options(1));
    ADD_FAILURE() << "a space of 1e300 Pa tubes was accepted";
  } catch (const Error& e) {
    const std::string m = e.what();
    EXPECT_EQ(m.rfind("huge.yaml: the robot of its lower bounds is refused: ", 0), 0u) << m;
    EXPECT_NE(m.find("youngs_modulus"), std::string::npos) << m;
  }
  const DesignSpace gpa = io::parseDesignSpace(
      replaced(design_fixture::kTorusSpaceYaml, "youngs_modulus: 58.0e9", "youngs_modulus: 58"),
      "gpa.yaml");
  const std::vector<std::string> w = design::checkSpaceRobots(gpa);
  ASSERT_FALSE(w.empty());
  EXPECT_NE(w.front().find("Young"), std::string::npos) << w.front();
}

// Tasks none of which any robot can solve (two targets beyond the wall, one too near it) are a
// wrong input, refused before a design is tried, naming each reason's count and first task. One
// open task among them is enough to search.
TEST_F(TorusDesign, SearchRefusesTasksThatAreAllOutBeforeAnyDesign) {
  io::PlanningTask outside;
  outside.id = "outside";
  outside.target = design_fixture::onCircle(60.0) + Eigen::Vector3d(0, 2.3e-3, 0);
  io::PlanningTask beyond = outside;
  beyond.id = "beyond";
  beyond.target = design_fixture::onCircle(90.0) + Eigen::Vector3d(0, 3e-3, 0);
  io::PlanningTask near = outside;
  near.id = "near";
  near.target = design_fixture::onCircle(60.0) + Eigen::Vector3d(0, 1.2e-3, 0);
  design::Objective all_out(*scene_, {outside, beyond, near}, *space_, options(1));
  ASSERT_EQ(all_out.excludedTasks().size(), 3u);
  design::SearchOptions so;
  so.generations = 1;
  so.population = 7;
  try {
    design::searchDesign(all_out, so);
    ADD_FAILURE() << "searched tasks that no robot can solve";
  } catch (const Error& e) {
    const std::string m = e.what();
    EXPECT_NE(m.find("every one of the 3 tasks is out"), std::string::npos) << m;
    EXPECT_NE(m.find("target_outside_lumen in 2 (first: outside)"), std::string::npos) << m;
    EXPECT_NE(m.find("target_near_wall in 1 (first: near)"), std::string::npos) << m;
  }
  EXPECT_EQ(all_out.evaluations(), 0) << "no design was tried";
  std::vector<io::PlanningTask> one_open = {outside, near, design_fixture::torusTasks().front()};
  design::Objective open(*scene_, one_open, *space_, options(1));
  EXPECT_EQ(design::searchDesign(open, so).evaluation.tasks.size(), 3u);
}

}  // namespace

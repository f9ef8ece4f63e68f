/// \file
/// Tests of the `cannula` command-line tool: runs the built binary (CANNULA_CLI) on the shipped
/// robot files and on small robots written here, parses its JSON and checks it against values
/// derived independently (closed forms, docs/model.md formulas) or computed in-process by the
/// library.

#include <gtest/gtest.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <regex>
#include <set>
#include <sstream>
#include <string>
#include <vector>

#include "cannula/constants.hpp"
#include "cannula/error.hpp"
#include "cannula/io/robot_file.hpp"
#include "cannula/kinematics/stability.hpp"
#include "cli_runner.hpp"

namespace {

namespace fs = std::filesystem;
using json = nlohmann::json;
using Result = cannula::test::CliResult;

using cannula::kPi;
const std::string kSeed = CANNULA_SOURCE_DIR "/environments/robots/seed_prototype.yaml";
const std::string kThreeTube = CANNULA_SOURCE_DIR "/environments/robots/three_tube.yaml";

/// The seed prototype (docs/model.md section 7, as written in seed_prototype.yaml), in mm.
constexpr double kOd1 = 2.39, kId1 = 2.01, kOd2 = 1.60;
constexpr double kStraight1 = 93.5, kCurved1 = 92.3, kKappa1 = 0.0099;
constexpr double kStraight2 = 218.5, kCurved2 = 85.0, kKappa2 = 0.0138;
constexpr double kE = 58.0e9, kNu = 0.35;
/// "Full overlap": outer tube curved alone 10 mm, both 82.3 mm, wire alone 2.7 mm.
const std::string kFullOverlap = "-93.5,-208.5";

class Cli : public cannula::test::CliTest {
 protected:
  /// Files in the temp dir whose name contains `part`.
  int countFilesContaining(const std::string& part) const {
    int n = 0;
    for (const auto& e : fs::directory_iterator(dir_)) {
      if (e.path().filename().string().find(part) != std::string::npos) ++n;
    }
    return n;
  }
};

/// Second moment of area of a tube (mm^4).
double secondMoment(double od, double id) {
  return kPi / 64.0 * (std::pow(od, 4) - std::pow(id, 4));
}

double degToRad(double d) { return d * kPi / 180.0; }

/// A planar chain of circular arcs in the x-z plane (start along z, bending towards +x).
struct Planar {
  double x = 0.0, z = 0.0, theta = 0.0;  ///< theta: tangent angle from z towards x
  void arc(double kappa, double length) {
    const double a = kappa * length;
    const double dx = kappa == 0.0 ? 0.0 : (1.0 - std::cos(a)) / kappa;  // in the local frame
    const double dz = kappa == 0.0 ? length : std::sin(a) / kappa;
    x += std::cos(theta) * dx + std::sin(theta) * dz;
    z += -std::sin(theta) * dx + std::cos(theta) * dz;
    theta += a;
  }
};

/// Max |a_i - b_i| over a JSON array and a vector.
double maxDiff(const json& a, const std::vector<double>& b) {
  EXPECT_EQ(a.size(), b.size());
  double m = 0.0;
  for (std::size_t i = 0; i < b.size() && i < a.size(); ++i) {
    m = std::max(m, std::abs(a[i].get<double>() - b[i]));
  }
  return m;
}

// --- general --------------------------------------------------------------------------------

TEST_F(Cli, VersionHelpAndUsageErrors) {
  const Result version = run({"--version"});
  EXPECT_EQ(version.code, 0);
  EXPECT_NE(version.out.find("cannula"), std::string::npos);

  const Result help = run({"fk", "--help"});
  EXPECT_EQ(help.code, 0);
  EXPECT_NE(help.out.find("Exit codes: 0 ok; 2 invalid input"), std::string::npos) << help.out;

  EXPECT_EQ(run({}).code, 2);  // a subcommand is required
  const Result unknown = run({"nosuchcommand"});
  EXPECT_EQ(unknown.code, 2);
  EXPECT_NE(unknown.err.find("unknown subcommand 'nosuchcommand'"), std::string::npos)
      << unknown.err;
  EXPECT_NE(unknown.err.find("plan"), std::string::npos) << unknown.err;  // the list
  const Result top = run({"--help"});
  EXPECT_NE(top.out.find("10 plan, tasks, design: interrupted"), std::string::npos) << top.out;
  EXPECT_EQ(run({"fk", "--robot", kSeed, "--translation", kFullOverlap}).code, 2);  // no rotation
  EXPECT_EQ(
      run({"fk", "--robot", kSeed, "--translation", kFullOverlap, "--rotation", "0,0", "--bogus"})
          .code,
      2);
  // --from-psi needs --from-rotation.
  EXPECT_EQ(run({"fk", "--robot", kSeed, "--translation", kFullOverlap, "--rotation", "0,0",
                 "--from-psi", "0,0"})
                .code,
            2);
}

TEST_F(Cli, TextOutputWithoutJson) {
  const Result r =
      run({"fk", "--robot", kSeed, "--translation", kFullOverlap, "--rotation", "0,0"});
  EXPECT_EQ(r.code, 0) << r.err;
  EXPECT_NE(r.out.find("status: ok"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("tip position (mm)"), std::string::npos) << r.out;
  EXPECT_FALSE(json::accept(r.out));
}

// --- fk ---------------------------------------------------------------------------------------

/// A robot whose curved sections are proximal: with them inside the actuation unit only
/// straight parts are out, so the tip is on the z axis whatever the rotations.
constexpr const char* kStraightTipRobot = R"(name: straight-tip
length_unit: mm
torsion: transmission
tubes:
  - name: outer
    outer_diameter: 2.39
    inner_diameter: 2.01
    youngs_modulus: 58.0e9
    poisson_ratio: 0.35
    sections:
      - {length: 50.0, curvature: 0.0}
      - {length: 40.0, curvature: 0.01}
      - {length: 30.0, curvature: 0.0}
  - name: wire
    outer_diameter: 1.60
    inner_diameter: 0.0
    youngs_modulus: 58.0e9
    poisson_ratio: 0.35
    sections:
      - {length: 100.0, curvature: 0.0}
      - {length: 30.0, curvature: 0.02}
      - {length: 40.0, curvature: 0.0}
)";

TEST_F(Cli, FkWithOnlyStraightPartsOutPutsTheTipOnTheAxis) {
  const fs::path robot = write("straight.yaml", kStraightTipRobot);
  // Outer tube spans [-100, 20] mm (curved part at [-50, -10]); wire [-140, 30] (curved at
  // [-40, -10]): out of the unit are 20 mm of both straight and 10 mm of the wire's.
  for (const std::string rotation : {"0,0", "30,-45"}) {
    SCOPED_TRACE(rotation);
    const json j = runJson(
        {"fk", "--robot", robot.string(), "--translation", "-100,-140", "--rotation", rotation});
    ASSERT_EQ(j.value("status", ""), "ok");
    EXPECT_EQ(j["length_unit"], "mm");
    EXPECT_LT(maxDiff(j["tip"]["position"], {0.0, 0.0, 30.0}), 1e-12);
    // No curved overlap out: no interaction, psi = alpha, and the tip frame is the base frame
    // rolled by the wire's angle.
    const double a1 = rotation == "0,0" ? 0.0 : 30.0, a2 = rotation == "0,0" ? 0.0 : -45.0;
    EXPECT_LT(maxDiff(j["psi_deg"], {a1, a2}), 1e-9);
    const double c = std::cos(degToRad(a2)), s = std::sin(degToRad(a2));
    const json& rot = j["tip"]["rotation"];
    ASSERT_EQ(rot.size(), 3u);
    EXPECT_LT(maxDiff(rot[0], {c, -s, 0.0}), 1e-12);
    EXPECT_LT(maxDiff(rot[1], {s, c, 0.0}), 1e-12);
    EXPECT_LT(maxDiff(rot[2], {0.0, 0.0, 1.0}), 1e-12);
    EXPECT_NEAR(j["stability_margin"].get<double>(), 1.0, 1e-12);
    EXPECT_TRUE(j["stable"].get<bool>());
    EXPECT_FALSE(j["snapped"].get<bool>());
    EXPECT_TRUE(j["snaps"].empty());
    double total = 0.0;
    for (const json& link : j["links"]) {
      EXPECT_EQ(link["curvature"].get<double>(), 0.0);
      total += link["length"].get<double>();
    }
    EXPECT_NEAR(total, 30.0, 1e-12);
  }
}

TEST_F(Cli, FkOfTheWireAloneIsOneCircularArc) {
  // Outer tube fully retracted (distal end at s = 0), the wire's 85 mm curve out from s = 0,
  // turned by 90 deg: one arc of curvature 0.0138/mm bending towards +y.
  const json j =
      runJson({"fk", "--robot", kSeed, "--translation", "-185.8,-218.5", "--rotation", "0,90"});
  ASSERT_EQ(j.value("status", ""), "ok");
  const double a = kKappa2 * kCurved2;
  EXPECT_LT(
      maxDiff(j["tip"]["position"], {0.0, (1.0 - std::cos(a)) / kKappa2, std::sin(a) / kKappa2}),
      1e-9);
  // The tip's z axis is the arc's end tangent.
  const json& rot = j["tip"]["rotation"];
  EXPECT_LT(
      maxDiff(json::array({rot[0][2], rot[1][2], rot[2][2]}), {0.0, std::sin(a), std::cos(a)}),
      1e-12);
  EXPECT_LT(maxDiff(j["psi_deg"], {0.0, 90.0}), 1e-9);
  EXPECT_FALSE(j["snapped"].get<bool>());
  bool found = false;
  for (const json& link : j["links"]) {
    if (link["length"].get<double>() > 1.0) {
      found = true;
      EXPECT_NEAR(link["curvature"].get<double>(), kKappa2, 1e-12);
      EXPECT_NEAR(link["bending_plane_deg"].get<double>(), 90.0, 1e-9);
      EXPECT_NEAR(link["length"].get<double>(), kCurved2, 1e-9);
    }
  }
  EXPECT_TRUE(found);
}

TEST_F(Cli, FkAtFullOverlapUntwistedIsThreePlanarArcs) {
  const json j =
      runJson({"fk", "--robot", kSeed, "--translation", kFullOverlap, "--rotation", "0,0"});
  ASSERT_EQ(j.value("status", ""), "ok");
  // Both precurvatures in the x-z plane: each link bends with the stiffness-weighted mean of
  // the curvatures present (E cancels).
  const double k1 = secondMoment(kOd1, kId1), k2 = secondMoment(kOd2, 0.0);
  Planar p;
  p.arc(k1 * kKappa1 / (k1 + k2), 10.0);
  p.arc((k1 * kKappa1 + k2 * kKappa2) / (k1 + k2), 82.3);
  p.arc(kKappa2, 2.7);
  EXPECT_LT(maxDiff(j["tip"]["position"], {p.x, 0.0, p.z}), 1e-9);
  EXPECT_NEAR(j["stability_margin"].get<double>(), 1.0, 1e-9);
  EXPECT_FALSE(j["snapped"].get<bool>());
}

TEST_F(Cli, FkLengthsAreInTheFileUnit) {
  const std::string body = R"(torsion: transmission
tubes:
  - name: tube
    outer_diameter: OD1
    inner_diameter: ID1
    youngs_modulus: 58.0e9
    poisson_ratio: 0.35
    sections:
      - {length: S1, curvature: 0.0}
      - {length: C1, curvature: K1}
  - name: wire
    outer_diameter: OD2
    inner_diameter: 0.0
    youngs_modulus: 58.0e9
    poisson_ratio: 0.35
    sections:
      - {length: S2, curvature: 0.0}
      - {length: C2, curvature: K2}
)";
  auto fill = [&](std::vector<std::pair<std::string, std::string>> values, const char* unit) {
    std::string text = std::string("name: units\nlength_unit: ") + unit + "\n" + body;
    for (const auto& [key, value] : values) {
      const std::size_t at = text.find(key);
      text.replace(at, key.size(), value);
    }
    return text;
  };
  const fs::path mm = write("mm.yaml", fill({{"OD1", "2.39"},
                                             {"ID1", "2.01"},
                                             {"S1", "93.5"},
                                             {"C1", "92.3"},
                                             {"K1", "0.0099"},
                                             {"OD2", "1.60"},
                                             {"S2", "218.5"},
                                             {"C2", "85.0"},
                                             {"K2", "0.0138"}},
                                            "mm"));
  const fs::path m = write("m.yaml", fill({{"OD1", "0.00239"},
                                           {"ID1", "0.00201"},
                                           {"S1", "0.0935"},
                                           {"C1", "0.0923"},
                                           {"K1", "9.9"},
                                           {"OD2", "0.00160"},
                                           {"S2", "0.2185"},
                                           {"C2", "0.085"},
                                           {"K2", "13.8"}},
                                          "m"));
  const json a = runJson(
      {"fk", "--robot", mm.string(), "--translation", kFullOverlap, "--rotation", "0,-120"});
  const json b = runJson(
      {"fk", "--robot", m.string(), "--translation", "-0.0935,-0.2085", "--rotation", "0,-120"});
  ASSERT_EQ(a.value("status", ""), "ok");
  ASSERT_EQ(b.value("status", ""), "ok");
  EXPECT_EQ(a["length_unit"], "mm");
  EXPECT_EQ(b["length_unit"], "m");
  for (int i = 0; i < 3; ++i) {
    EXPECT_NEAR(a["tip"]["position"][i].get<double>(),
                1000.0 * b["tip"]["position"][i].get<double>(), 1e-9);
  }
  ASSERT_EQ(a["links"].size(), b["links"].size());
  for (std::size_t k = 0; k < a["links"].size(); ++k) {
    EXPECT_NEAR(a["links"][k]["length"].get<double>(),
                1000.0 * b["links"][k]["length"].get<double>(), 1e-9);
    EXPECT_NEAR(a["links"][k]["curvature"].get<double>(),
                b["links"][k]["curvature"].get<double>() / 1000.0, 1e-12);
  }
  // The 1.0 mm spacing is 0.001 m: the same number of backbone points.
  const json sa = runJson({"fk", "--robot", mm.string(), "--translation", kFullOverlap,
                           "--rotation", "0,0", "--backbone-spacing", "1.0"});
  const json sb = runJson({"fk", "--robot", m.string(), "--translation", "-0.0935,-0.2085",
                           "--rotation", "0,0", "--backbone-spacing", "0.001"});
  EXPECT_EQ(sa["backbone"].size(), sb["backbone"].size());
}

TEST_F(Cli, LimitMessagesSpeakTheUsersUnitsAndCountTubesFromOne) {
  // The options are in mm and degrees, tubes 1-based: so are the refusals (exit 3).
  const Result r =
      run({"fk", "--robot", kSeed, "--translation", kFullOverlap, "--rotation", "0,5000"});
  EXPECT_EQ(r.code, 3) << r.out << r.err;
  const std::string all = r.out + r.err;
  EXPECT_NE(all.find("tube 2 ("), std::string::npos) << all;
  EXPECT_NE(all.find("rotation 5000 deg: outside its limits ["), std::string::npos) << all;
  EXPECT_EQ(all.find(" rad"), std::string::npos) << all;
  const Result t = run({"fk", "--robot", kSeed, "--translation", "50,100", "--rotation", "0,0"});
  EXPECT_EQ(t.code, 3) << t.out << t.err;
  const std::string tall = t.out + t.err;
  EXPECT_NE(tall.find("tube 1 ("), std::string::npos) << tall;
  EXPECT_NE(tall.find("translation 50 mm:"), std::string::npos) << tall;
  EXPECT_NE(tall.find("(expected <= 0 mm)"), std::string::npos) << tall;
}

// Valid but implausible values (a unit slip) are accepted with a warning on stderr and in the
// JSON's `warnings`; the shipped files raise none.
TEST_F(Cli, ImplausibleValuesAreAcceptedWithAWarning) {
  const std::string seed = cannula::test::readWholeFile(kSeed);
  std::string gpa = seed;  // 58 GPa written as 58
  for (std::size_t at = gpa.find("youngs_modulus: 58.0e9"); at != std::string::npos;
       at = gpa.find("youngs_modulus: 58.0e9", at))
    gpa.replace(at, 22, "youngs_modulus: 58");
  const std::string gpa_file = write("gpa.yaml", gpa).string();
  const Result m = run(
      {"fk", "--robot", gpa_file, "--translation", kFullOverlap, "--rotation", "0,0", "--json"});
  EXPECT_EQ(m.code, 0) << m.err;
  // Named by its file: a scene's robot is read from a file of its own.
  EXPECT_NE(m.err.find("cannula: warning: " + gpa_file +
                       ": tube 1 ('tube'): Young's modulus 58 Pa is below 1 GPa"),
            std::string::npos)
      << m.err;
  const json mj = json::parse(m.out);
  ASSERT_TRUE(mj.contains("warnings")) << m.out;
  EXPECT_EQ(mj["warnings"].size(), 2u);  // both tubes
  // A shear modulus in GPa (21.5 written for 21.5e9), and a negative Poisson ratio (G > E / 2).
  const auto one_tube = [&](const std::string& name, const std::string& modulus) {
    return write(name,
                 "name: t\nlength_unit: mm\ntorsion: transmission\ntubes:\n  - {name: tube, "
                 "outer_diameter: "
                 "2.39, inner_diameter: 2.01, youngs_modulus: 58.0e9, " +
                     modulus +
                     ", sections: [{length: 93.5, curvature: 0}, {length: 92.3, "
                     "curvature: 0.0099}]}\n")
        .string();
  };
  // fk on the tube: it runs (exit 0), and its stderr holds the warnings.
  const auto fk_stderr = [&](const std::string& name, const std::string& modulus) {
    const Result r =
        run({"fk", "--robot", one_tube(name, modulus), "--translation=-100", "--rotation", "0"});
    EXPECT_EQ(r.code, 0) << name << ": " << r.err;
    return r.err;
  };
  const std::string g = fk_stderr("shear.yaml", "shear_modulus: 21.5");
  EXPECT_NE(g.find("tube 1 ('tube'): shear modulus 21.5 Pa is below 0.5 GPa"), std::string::npos)
      << g;
  const std::string n = fk_stderr("auxetic.yaml", "poisson_ratio: -0.5");
  EXPECT_NE(n.find("tube 1 ('tube'): shear modulus 5.8e+10 Pa is above half of Young's"),
            std::string::npos)
      << n;
  const std::string plain = fk_stderr("plain.yaml", "poisson_ratio: 0.35");
  EXPECT_EQ(plain.find("warning"), std::string::npos) << plain;
  // A curvature of 9.9 1/mm (meant 9.9 1/m): 2.39 mm * 9.9 / 2 = 1183 % strain.
  std::string bent = seed;
  bent.replace(bent.find("curvature: 0.0099"), 17, "curvature: 9.9");
  const Result c = run({"fk", "--robot", write("bent.yaml", bent).string(), "--translation",
                        kFullOverlap, "--rotation", "0,0"});
  EXPECT_NE(c.err.find("tube 1 ('tube'), section 2: curvature 9.9 1/mm"), std::string::npos)
      << c.err;
  EXPECT_NE(c.err.find("above 10 %"), std::string::npos) << c.err;
  // A lumen mesh in mm declared in m: a thousand times the robot's size.
  const std::string dir = std::string(CANNULA_SOURCE_DIR) + "/environments/airways/";
  const fs::path scene = write(
      "metres.yaml", "length_unit: mm\nrobot: " + std::string(CANNULA_SOURCE_DIR) +
                         "/environments/robots/three_tube.yaml\nenvironment:\n  - {type: mesh, "
                         "file: " +
                         dir + "tortuous_tube.stl, length_unit: m, role: lumen}\n");
  const Result s = run({"check", "--scene", scene.string(), "--translation", "-100,-150,-200",
                        "--rotation", "0,0,0", "--json"});
  EXPECT_NE(s.err.find("the lumen mesh (wall 1 of 1): its extent"), std::string::npos) << s.err;
  ASSERT_TRUE(json::accept(s.out)) << s.out;
  EXPECT_EQ(json::parse(s.out)["warnings"].size(), 1u);
  // The shipped robots and scenes: no warning.
  for (const char* r : {"seed_prototype", "seed_prototype_cosserat", "three_tube", "bronchial"}) {
    // (The robot loads, and is checked, before the too short --translation is refused.)
    const Result ok = run({"fk", "--robot",
                           std::string(CANNULA_SOURCE_DIR) + "/environments/robots/" + r + ".yaml",
                           "--translation", "0", "--rotation", "0"});
    EXPECT_EQ(ok.err.find("warning"), std::string::npos) << r << ": " << ok.err;
  }
  for (const char* sc :
       {"bronchial_tree.yaml", "bronchial_tree_bronchial.yaml", "tortuous_tube.yaml"}) {
    const Result ok =
        run({"check", "--scene", dir + sc, "--translation", "0,0,0", "--rotation", "0,0,0"});
    EXPECT_EQ(ok.err.find("warning"), std::string::npos) << sc << ": " << ok.err;
  }
}

TEST_F(Cli, NumbersOutOfRangeAndStrayCommasAreNamed) {
  // A number beyond a double's range is not "not a number"; a trailing comma is pointed out.
  const Result big =
      run({"fk", "--robot", kSeed, "--translation", "1e400,-100", "--rotation", "0,0"});
  EXPECT_EQ(big.code, 2);
  EXPECT_NE(big.err.find("--translation: '1e400' (entry 1 of 2) is out of range"),
            std::string::npos)
      << big.err;
  const Result comma =
      run({"fk", "--robot", kSeed, "--translation=-50,-100,", "--rotation", "0,0"});
  EXPECT_EQ(comma.code, 2);
  EXPECT_NE(comma.err.find("got 3 (the last one empty: a comma at the end?)"), std::string::npos)
      << comma.err;
}

TEST_F(Cli, TinySpacingsAreRefusedInTheUsersUnit) {
  // Far below any use: refused with the limit and a spacing that works, in mm (not an int
  // overflow giving a few points, nor an allocation that exhausts the memory).
  for (const char* spacing : {"1e-9", "1e-6"}) {
    const Result r = run({"fk", "--robot", kSeed, "--translation", kFullOverlap, "--rotation",
                          "0,-90", "--backbone-spacing", spacing});
    EXPECT_EQ(r.code, 2) << r.out << r.err;
    EXPECT_NE(r.err.find(std::string("--backbone-spacing ") + spacing + " mm: gives"),
              std::string::npos)
        << r.err;
    EXPECT_NE(r.err.find("give at least"), std::string::npos) << r.err;
  }
  const Result c =
      run({"check", "--scene",
           std::string(CANNULA_SOURCE_DIR) + "/environments/airways/tortuous_tube.yaml",
           "--translation", "-100,-150,-200", "--rotation", "0,0,0", "--capsule-length", "1e-6"});
  EXPECT_EQ(c.code, 2) << c.out << c.err;
  EXPECT_NE(c.err.find("--capsule-length 1e-6 mm: gives"), std::string::npos) << c.err;
  EXPECT_EQ(c.err.find("max_capsule_length"), std::string::npos) << c.err;
}

TEST_F(Cli, FkBackboneRunsFromTheBaseToTheTip) {
  const json j = runJson({"fk", "--robot", kSeed, "--translation", kFullOverlap, "--rotation",
                          "0,-90", "--backbone-spacing", "5"});
  ASSERT_EQ(j.value("status", ""), "ok");
  const json& bb = j["backbone"];
  ASSERT_GE(bb.size(), 20u);  // 95 mm at <= 5 mm
  EXPECT_EQ(bb.front()["s"].get<double>(), 0.0);
  EXPECT_LT(maxDiff(bb.front()["position"], {0.0, 0.0, 0.0}), 1e-15);
  EXPECT_NEAR(bb.back()["s"].get<double>(), 95.0, 1e-9);
  std::vector<double> tip;
  for (const json& v : j["tip"]["position"]) tip.push_back(v.get<double>());
  EXPECT_LT(maxDiff(bb.back()["position"], tip), 1e-12);
  for (std::size_t k = 1; k < bb.size(); ++k) {
    const double ds = bb[k]["s"].get<double>() - bb[k - 1]["s"].get<double>();
    EXPECT_GE(ds, 0.0);
    EXPECT_LE(ds, 5.0 + 1e-9);
    double chord2 = 0.0;
    for (int i = 0; i < 3; ++i) {
      const double d = bb[k]["position"][i].get<double>() - bb[k - 1]["position"][i].get<double>();
      chord2 += d * d;
    }
    EXPECT_LE(std::sqrt(chord2), ds + 1e-9);  // a chord is never longer than its arc
  }
  EXPECT_TRUE(j.contains("backbone"));
  const json plain =
      runJson({"fk", "--robot", kSeed, "--translation", kFullOverlap, "--rotation", "0,-90"});
  EXPECT_FALSE(plain.contains("backbone"));
}

TEST_F(Cli, FkTurnsFromRestAndReportsTheSnap) {
  const json bif = runJson({"bifurcation", "--robot", kSeed, "--translation", kFullOverlap});
  const double snap_deg = bif["snap_relative_rotation_deg"].get<double>();  // about 259 deg
  ASSERT_GT(snap_deg, 250.0);
  ASSERT_LT(snap_deg, 270.0);

  // Turning the wire to -250 deg stays on the untwisted branch; to -300 deg passes the snap.
  const json before =
      runJson({"fk", "--robot", kSeed, "--translation", kFullOverlap, "--rotation", "0,-250"});
  ASSERT_EQ(before.value("status", ""), "ok");
  EXPECT_FALSE(before["snapped"].get<bool>());
  EXPECT_TRUE(before["stable"].get<bool>());
  const json after =
      runJson({"fk", "--robot", kSeed, "--translation", kFullOverlap, "--rotation", "0,-300"});
  ASSERT_EQ(after.value("status", ""), "ok");
  ASSERT_TRUE(after["snapped"].get<bool>());
  ASSERT_EQ(after["snaps"].size(), 1u);
  EXPECT_NEAR(after["snaps"][0]["relative_rotation_deg"].get<double>(), snap_deg, 0.1);

  // Continuing from the state at -250 deg gives the same snap and the same final state.
  std::ostringstream psi;
  psi.precision(17);
  psi << before["psi_deg"][0].get<double>() << "," << before["psi_deg"][1].get<double>();
  const json continued =
      runJson({"fk", "--robot", kSeed, "--translation", kFullOverlap, "--rotation", "0,-300",
               "--from-rotation", "0,-250", "--from-psi", psi.str()});
  ASSERT_EQ(continued.value("status", ""), "ok");
  ASSERT_EQ(continued["snaps"].size(), 1u);
  EXPECT_NEAR(continued["snaps"][0]["relative_rotation_deg"].get<double>(), snap_deg, 0.1);
  std::vector<double> final_psi;
  for (const json& v : after["psi_deg"]) final_psi.push_back(v.get<double>());
  EXPECT_LT(maxDiff(continued["psi_deg"], final_psi), 1e-6);

  // Turning back from the snapped state by 10 deg does not snap again, and the unsnapped state
  // at the same rotations is a different one: the robot remembers its path.
  std::ostringstream psi_after;
  psi_after.precision(17);
  psi_after << after["psi_deg"][0].get<double>() << "," << after["psi_deg"][1].get<double>();
  const json back = runJson({"fk", "--robot", kSeed, "--translation", kFullOverlap, "--rotation",
                             "0,-250", "--from-rotation", "0,-300", "--from-psi", psi_after.str()});
  ASSERT_EQ(back.value("status", ""), "ok");
  EXPECT_FALSE(back["snapped"].get<bool>());
  const double relative_back = back["psi_deg"][0].get<double>() - back["psi_deg"][1].get<double>();
  const double relative_before =
      before["psi_deg"][0].get<double>() - before["psi_deg"][1].get<double>();
  EXPECT_GT(std::abs(relative_back - relative_before), 90.0);
}

TEST_F(Cli, FkOfAThreeTubeRobot) {
  const json j = runJson(
      {"fk", "--robot", kThreeTube, "--translation", "-100,-170,-230", "--rotation", "0,0,0"});
  ASSERT_EQ(j.value("status", ""), "ok");
  EXPECT_EQ(j["psi_deg"].size(), 3u);
  EXPECT_GT(j["tip"]["position"][2].get<double>(), 0.0);
  EXPECT_NEAR(j["tip"]["position"][1].get<double>(), 0.0, 1e-9);  // planar when untwisted
  const Result wrong =
      run({"fk", "--robot", kThreeTube, "--translation", "-100,-170", "--rotation", "0,0,0"});
  EXPECT_EQ(wrong.code, 2);
  EXPECT_NE(
      wrong.err.find("--translation: expected 3 comma-separated numbers (one per tube), got 2"),
      std::string::npos)
      << wrong.err;
  EXPECT_EQ(run({"bifurcation", "--robot", kThreeTube, "--translation", "-100,-170,-230"}).code, 2);
}

// --- bifurcation -------------------------------------------------------------------------------

TEST_F(Cli, BifurcationAgreesWithTheLibraryAndTheClosedForm) {
  const json j = runJson({"bifurcation", "--robot", kSeed, "--translation", kFullOverlap});
  ASSERT_EQ(j.value("status", ""), "ok");

  // In-process, same robot and translations (SI).
  const cannula::kinematics::RobotModel model = cannula::io::loadRobot(kSeed);
  cannula::kinematics::Configuration q;
  q.translation.resize(2);
  q.translation << -0.0935, -0.2085;
  q.rotation = cannula::kinematics::TubeVector::Zero(2);
  const cannula::kinematics::TwoTubeBifurcation b =
      cannula::kinematics::twoTubeBifurcation(model, q);
  EXPECT_NEAR(j["lambda"].get<double>(), b.lambda, 1e-12 * b.lambda);
  EXPECT_NEAR(j["beta"].get<double>(), b.beta, 1e-12 * std::abs(b.beta));
  // Lengths in the file's unit (mm), as length_unit and the units object say.
  EXPECT_EQ(j["length_unit"], "mm");
  EXPECT_EQ(j["units"]["curved_overlap"], "mm");
  EXPECT_NEAR(j["curved_overlap"].get<double>(), b.curved_overlap * 1e3, 1e-12);
  EXPECT_NEAR(j["cessation_overlap"].get<double>(), b.cessation_overlap * 1e3, 1e-12);
  EXPECT_NEAR(j["interaction_weight"].get<double>(), b.interaction_weight, 1e-15);
  ASSERT_TRUE(b.snap_relative_rotation.has_value());
  EXPECT_NEAR(j["snap_relative_rotation_deg"].get<double>(), *b.snap_relative_rotation * 180 / kPi,
              1e-9);

  // docs/model.md sections 3 and 5, from the file's numbers: W = l c3, c_i = G J_i / L_i,
  // lambda = W (1/c_1 + 1/c_2), D_alpha* = arccos(-1/lambda) + sqrt(lambda^2 - 1).
  const double mm = 1e-3;
  const double i1 = secondMoment(kOd1, kId1) * std::pow(mm, 4);
  const double i2 = secondMoment(kOd2, 0.0) * std::pow(mm, 4);
  const double k1 = kE * i1, k2 = kE * i2, g = kE / (2.0 * (1.0 + kNu));
  const double c1 = g * 2.0 * i1 / (kStraight1 * mm), c2 = g * 2.0 * i2 / (kStraight2 * mm);
  const double c3 = k1 * k2 * (kKappa1 / mm) * (kKappa2 / mm) / (k1 + k2);
  const double l = 82.3 * mm;
  const double lambda = l * c3 * (1.0 / c1 + 1.0 / c2);
  EXPECT_NEAR(j["curved_overlap"].get<double>(), l / mm, 1e-9);
  EXPECT_NEAR(j["interaction_weight"].get<double>(), l * c3, 1e-9 * l * c3);
  EXPECT_NEAR(j["lambda"].get<double>(), lambda, 1e-9 * lambda);
  EXPECT_NEAR(j["beta"].get<double>(), -lambda / l, 1e-9 * lambda / l);
  EXPECT_NEAR(j["cessation_overlap"].get<double>(), l / lambda / mm, 1e-9 * l / lambda / mm);
  const double snap = std::acos(-1.0 / lambda) + std::sqrt(lambda * lambda - 1.0);
  EXPECT_NEAR(j["snap_relative_rotation_deg"].get<double>(), snap * 180.0 / kPi, 1e-6);
  EXPECT_NEAR(j["snap_relative_angle_deg"].get<double>(), std::acos(-1.0 / lambda) * 180.0 / kPi,
              1e-6);
}

TEST_F(Cli, BifurcationBelowTheCessationOverlapHasNoSnap) {
  // Wire curved from s = 72.3 mm: a curved overlap of 20 mm, below 1/|beta| (about 29.7 mm).
  const json full = runJson({"bifurcation", "--robot", kSeed, "--translation", kFullOverlap});
  const json j = runJson({"bifurcation", "--robot", kSeed, "--translation", "-93.5,-146.2"});
  ASSERT_EQ(j.value("status", ""), "ok");
  EXPECT_NEAR(j["curved_overlap"].get<double>(), 20.0, 1e-9);
  // lambda is proportional to the overlap (constant curvatures).
  EXPECT_NEAR(j["lambda"].get<double>(), full["lambda"].get<double>() * 20.0 / 82.3, 1e-9);
  EXPECT_LT(j["lambda"].get<double>(), 1.0);
  EXPECT_TRUE(j["snap_relative_rotation_deg"].is_null());
  // ... and turning the wire a full turn there does not snap.
  const json sweep =
      runJson({"sweep", "--robot", kSeed, "--translation", "-93.5,-146.2", "--rotation-from", "0,0",
               "--rotation-to", "0,-360", "--steps", "36"});
  ASSERT_EQ(sweep.value("status", ""), "ok");
  EXPECT_TRUE(sweep["snaps"].empty());
}

TEST_F(Cli, BifurcationWithoutACurvedOverlapSaysBetaIsUndefined) {
  // Both tubes retracted until no curved sections overlap: lambda 0, beta undefined (the text
  // printed "nan" and "inf"); the JSON keeps null for both.
  const Result r = run({"bifurcation", "--robot", kSeed, "--translation=-92.3,-92.3"});
  ASSERT_EQ(r.code, 0) << r.err;
  EXPECT_NE(r.out.find("beta (1/m): undefined: no curved overlap"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("cessation overlap: undefined: no curved overlap"), std::string::npos)
      << r.out;
  EXPECT_EQ(r.out.find("nan"), std::string::npos) << r.out;
  EXPECT_EQ(r.out.find("inf"), std::string::npos) << r.out;
  const json j = runJson({"bifurcation", "--robot", kSeed, "--translation=-92.3,-92.3"});
  EXPECT_EQ(j["curved_overlap"].get<double>(), 0.0);
  EXPECT_TRUE(j["beta"].is_null());
  EXPECT_TRUE(j["cessation_overlap"].is_null());
}

// --- sweep -----------------------------------------------------------------------------------

// With three tubes no single difference of rotations says where a snap is (the middle tube may
// drive it): the snap gives the rotations and no relative rotation, in the JSON and the text.
TEST_F(Cli, AThreeTubeSnapHasNoRelativeRotation) {
  const std::vector<std::string> args = {
      "sweep",
      "--robot",
      std::string(CANNULA_SOURCE_DIR) + "/environments/robots/three_tube.yaml",
      "--translation",
      "-60,-100,-150",
      "--rotation-from",
      "0,0,0",
      "--rotation-to",
      "0,-360,0",
      "--steps",
      "5"};
  const json j = runJson(args);
  ASSERT_EQ(j.value("status", ""), "ok") << j.dump(1);
  ASSERT_FALSE(j["snaps"].empty()) << j.dump(1);
  EXPECT_TRUE(j["snaps"][0]["relative_rotation_deg"].is_null()) << j.dump(1);
  const Result t = run(args);
  EXPECT_EQ(t.out.find("(relative "), std::string::npos) << t.out;
}

TEST_F(Cli, SweepAtFullOverlapSnapsOnceWhereTheClosedFormSays) {
  const json bif = runJson({"bifurcation", "--robot", kSeed, "--translation", kFullOverlap});
  const int steps = 72;
  const json j =
      runJson({"sweep", "--robot", kSeed, "--translation", kFullOverlap, "--rotation-from", "0,0",
               "--rotation-to", "0,-360", "--steps", std::to_string(steps)});
  ASSERT_EQ(j.value("status", ""), "ok");
  ASSERT_EQ(j["snaps"].size(), 1u);
  const json& snap = j["snaps"][0];
  EXPECT_NEAR(snap["relative_rotation_deg"].get<double>(),
              bif["snap_relative_rotation_deg"].get<double>(), 0.1);
  EXPECT_NEAR(snap["rotation_deg"][0].get<double>(), 0.0, 1e-9);
  EXPECT_NEAR(snap["rotation_deg"][1].get<double>(),
              -bif["snap_relative_rotation_deg"].get<double>(), 0.1);
  EXPECT_NEAR(snap["t"].get<double>(), bif["snap_relative_rotation_deg"].get<double>() / 360.0,
              0.1 / 360.0);
  EXPECT_LT(snap["margin_before"].get<double>(), 0.05);  // a fold: the Hessian is singular
  // At the snap the relative angle is arccos(-1/lambda) (docs/model.md section 5); it then jumps.
  const double relative_before =
      snap["psi_before_deg"][0].get<double>() - snap["psi_before_deg"][1].get<double>();
  const double relative_after =
      snap["psi_after_deg"][0].get<double>() - snap["psi_after_deg"][1].get<double>();
  EXPECT_NEAR(relative_before, bif["snap_relative_angle_deg"].get<double>(), 1.0);
  EXPECT_GT(std::abs(relative_after - relative_before), 90.0);

  const json& samples = j["samples"];
  ASSERT_EQ(samples.size(), static_cast<std::size_t>(steps + 1));
  for (int k = 0; k <= steps; ++k) {
    EXPECT_NEAR(samples[k]["t"].get<double>(), static_cast<double>(k) / steps, 1e-12);
    EXPECT_NEAR(samples[k]["rotation_deg"][1].get<double>(), -360.0 * k / steps, 1e-9);
    EXPECT_GT(samples[k]["stability_margin"].get<double>(), 0.0);
    EXPECT_EQ(samples[k]["tip"]["position"].size(), 3u);
  }
  // The first sample is the untwisted state: the fk tip at zero rotation.
  const json fk =
      runJson({"fk", "--robot", kSeed, "--translation", kFullOverlap, "--rotation", "0,0"});
  std::vector<double> tip;
  for (const json& v : fk["tip"]["position"]) tip.push_back(v.get<double>());
  EXPECT_LT(maxDiff(samples[0]["tip"]["position"], tip), 1e-9);
}

// --- landscape ----------------------------------------------------------------------------------

TEST_F(Cli, LandscapeWritesTheGridAndFindsTheUntwistedMinimum) {
  const fs::path out = dir_ / "landscape.csv";
  std::ofstream(out) << "stale content\n";  // replaced
  const int grid = 21;
  const json j =
      runJson({"landscape", "--robot", kSeed, "--translation", kFullOverlap, "--rotation", "0,0",
               "--grid", std::to_string(grid), "--out", out.string()});
  ASSERT_EQ(j.value("status", ""), "ok");
  EXPECT_EQ(countFilesContaining(".tmp-"), 0);

  std::ifstream in(out);
  std::string line;
  ASSERT_TRUE(std::getline(in, line));
  EXPECT_EQ(line, "psi1_deg,psi2_deg,energy_J");
  int rows = 0;
  double lowest = INFINITY;
  while (std::getline(in, line)) {
    ++rows;
    std::istringstream s(line);
    double a = NAN, b = NAN, e = NAN;
    char c1 = 0, c2 = 0;
    ASSERT_TRUE(s >> a >> c1 >> b >> c2 >> e) << line;
    EXPECT_EQ(c1, ',');
    EXPECT_EQ(c2, ',');
    EXPECT_GE(a, -180.0 - 1e-9);
    EXPECT_LE(a, 180.0 + 1e-9);
    EXPECT_TRUE(std::isfinite(e));
    lowest = std::min(lowest, e);
  }
  EXPECT_EQ(rows, grid * grid);

  ASSERT_GE(j["minimum_count"].get<int>(), 1);
  EXPECT_EQ(j["minima"].size(), j["minimum_count"].get<std::size_t>());
  // At alpha = 0 the untwisted state psi = 0 is a minimum with U = -W (the twist terms vanish
  // and U = -1/2 sum_{i != k} W_ik cos(0)), and no grid point is lower.
  const json bif = runJson({"bifurcation", "--robot", kSeed, "--translation", kFullOverlap});
  const double w = bif["interaction_weight"].get<double>();
  bool untwisted = false;
  for (const json& m : j["minima"]) {
    EXPECT_GT(m["stability_margin"].get<double>(), 0.0);
    if (std::abs(m["psi_deg"][0].get<double>()) < 1e-6 &&
        std::abs(m["psi_deg"][1].get<double>()) < 1e-6) {
      untwisted = true;
      EXPECT_NEAR(m["energy_J"].get<double>(), -w, 1e-9 * w);
    }
  }
  EXPECT_TRUE(untwisted);
  EXPECT_NEAR(lowest, -w, 1e-9 * w);
}

TEST_F(Cli, LandscapeBeforeTheSnapHasTwoMinima) {
  // At D_alpha = 250 deg (< 259 deg) both the twisted branch and the one past the snap exist.
  const fs::path out = dir_ / "twisted.csv";
  const json j = runJson({"landscape", "--robot", kSeed, "--translation", kFullOverlap,
                          "--rotation", "0,-250", "--grid", "41", "--out", out.string()});
  ASSERT_EQ(j.value("status", ""), "ok");
  EXPECT_GE(j["minimum_count"].get<int>(), 2);
  // One of them is the state fk reaches from rest.
  const json fk =
      runJson({"fk", "--robot", kSeed, "--translation", kFullOverlap, "--rotation", "0,-250"});
  std::vector<double> psi;
  for (const json& v : fk["psi_deg"]) psi.push_back(v.get<double>());
  bool found = false;
  for (const json& m : j["minima"]) found = found || maxDiff(m["psi_deg"], psi) < 1e-5;
  EXPECT_TRUE(found);
}

// --- invalid input and joint limits --------------------------------------------------------------

TEST_F(Cli, BadInputExitsTwoAndNamesTheOption) {
  struct Case {
    std::vector<std::string> args;
    std::string expected;
  };
  const std::vector<Case> cases = {
      {{"fk", "--robot", kSeed, "--translation", "nan,-208.5", "--rotation", "0,0"},
       "--translation"},
      {{"fk", "--robot", kSeed, "--translation", "-93.5,-208.5,0", "--rotation", "0,0"},
       "--translation: expected 2 comma-separated numbers (one per tube), got 3"},
      {{"fk", "--robot", kSeed, "--translation", "-93.5,x", "--rotation", "0,0"}, "--translation"},
      {{"fk", "--robot", kSeed, "--translation", "-93.5,", "--rotation", "0,0"}, "--translation"},
      {{"fk", "--robot", kSeed, "--translation", kFullOverlap, "--rotation", "0,inf"},
       "--rotation"},
      {{"fk", "--robot", kSeed, "--translation", kFullOverlap, "--rotation", "0"},
       "--rotation: expected 2"},
      {{"fk", "--robot", kSeed, "--translation", kFullOverlap, "--rotation", "0,0",
        "--backbone-spacing", "0"},
       "--backbone-spacing"},
      {{"fk", "--robot", kSeed, "--translation", kFullOverlap, "--rotation", "0,0",
        "--from-rotation", "0,0", "--from-psi", "1,nan"},
       "--from-psi"},
      {{"sweep", "--robot", kSeed, "--translation", kFullOverlap, "--rotation-from", "0,0",
        "--rotation-to", "0,-360", "--steps", "0"},
       "--steps"},
      {{"sweep", "--robot", kSeed, "--translation", kFullOverlap, "--rotation-from", "0,0",
        "--rotation-to", "0,NaN", "--steps", "10"},
       "--rotation-to"},
      {{"bifurcation", "--robot", kSeed, "--translation", "1e999,0"}, "--translation"},
  };
  for (const Case& c : cases) {
    const Result r = run(c.args);
    EXPECT_EQ(r.code, 2) << c.expected << "\n" << r.err;
    EXPECT_NE(r.err.find("cannula: error: "), std::string::npos) << r.err;
    EXPECT_NE(r.err.find(c.expected), std::string::npos) << r.err;
    EXPECT_TRUE(r.out.empty()) << r.out;
  }

  const std::string missing = (dir_ / "no_such_robot.yaml").string();
  const Result r =
      run({"fk", "--robot", missing, "--translation", kFullOverlap, "--rotation", "0,0", "--json"});
  EXPECT_EQ(r.code, 2);
  EXPECT_NE(r.err.find(missing), std::string::npos) << r.err;
}

TEST_F(Cli, LandscapeWithBadInputLeavesNoFile) {
  const fs::path out = dir_ / "bad.csv";
  const std::vector<std::vector<std::string>> cases = {
      {"--translation", "nan,-208.5", "--rotation", "0,0", "--grid", "11"},
      {"--translation", "-93.5", "--rotation", "0,0", "--grid", "11"},
      {"--translation", kFullOverlap, "--rotation", "0,0", "--grid", "2"},
      {"--translation", kFullOverlap, "--rotation", "0,0", "--grid", "11", "--range-deg", "nan"},
      {"--translation", kFullOverlap, "--rotation", "0,0", "--grid", "11", "--range-deg", "-5"},
      {"--translation", kFullOverlap, "--rotation", "0,0", "--grid", "11", "--range-deg", "3600.5"},
      {"--translation", kFullOverlap, "--rotation", "0,0", "--grid", "11", "--range-deg", "1e300"},
  };
  for (const auto& extra : cases) {
    std::vector<std::string> args = {"landscape", "--robot", kSeed, "--out", out.string()};
    args.insert(args.end(), extra.begin(), extra.end());
    const Result r = run(args);
    EXPECT_EQ(r.code, 2) << r.err;
    EXPECT_NE(r.err.find("cannula: error: --"), std::string::npos) << r.err;
    EXPECT_FALSE(fs::exists(out));
  }
  // The widest window itself is taken.
  const Result widest =
      run({"landscape", "--robot", kSeed, "--translation", kFullOverlap, "--rotation", "0,0",
           "--grid", "5", "--range-deg", "3600", "--out", out.string()});
  EXPECT_EQ(widest.code, 0) << widest.err;
  EXPECT_TRUE(fs::remove(out));
  const std::string missing = (dir_ / "missing.yaml").string();
  const Result r = run({"landscape", "--robot", missing, "--translation", kFullOverlap,
                        "--rotation", "0,0", "--grid", "11", "--out", out.string()});
  EXPECT_EQ(r.code, 2);
  EXPECT_NE(r.err.find(missing), std::string::npos) << r.err;
  EXPECT_FALSE(fs::exists(out));

  // An unwritable destination: an error naming --out, and no temporary file left behind.
  const fs::path nodir = dir_ / "no_such_dir" / "x.csv";
  const Result w = run({"landscape", "--robot", kSeed, "--translation", kFullOverlap, "--rotation",
                        "0,0", "--grid", "11", "--out", nodir.string()});
  EXPECT_EQ(w.code, 2);
  EXPECT_NE(w.err.find("--out"), std::string::npos) << w.err;
  const Result d = run({"landscape", "--robot", kSeed, "--translation", kFullOverlap, "--rotation",
                        "0,0", "--grid", "11", "--out", dir_.string()});
  EXPECT_EQ(d.code, 2);
  EXPECT_NE(d.err.find("--out"), std::string::npos) << d.err;
  EXPECT_EQ(countFilesContaining(".tmp-"), 0);
}

TEST_F(Cli, OutsideTheJointLimitsExitsThree) {
  // The wire's carriage in front of the outer tube's.
  const std::string bad = "-93.5,-50";
  const json j = runJson({"fk", "--robot", kSeed, "--translation", bad, "--rotation", "0,0"}, 3);
  EXPECT_EQ(j.value("status", ""), "outside_joint_limits");
  EXPECT_FALSE(j.value("message", "").empty());
  EXPECT_FALSE(j.contains("tip"));

  const Result text = run({"fk", "--robot", kSeed, "--translation", bad, "--rotation", "0,0"});
  EXPECT_EQ(text.code, 3);
  EXPECT_NE(text.err.find("outside the joint limits"), std::string::npos) << text.err;

  // Rotation limits ([-1080, 1080] deg in the seed file).
  EXPECT_EQ(
      run({"fk", "--robot", kSeed, "--translation", kFullOverlap, "--rotation", "0,1100"}).code, 3);
  EXPECT_EQ(run({"fk", "--robot", kSeed, "--translation", kFullOverlap, "--rotation", "0,0",
                 "--from-rotation", "0,-1100"})
                .code,
            3);
  const json sweep =
      runJson({"sweep", "--robot", kSeed, "--translation", kFullOverlap, "--rotation-from", "0,0",
               "--rotation-to", "0,-1100", "--steps", "10"},
              3);
  EXPECT_EQ(sweep.value("status", ""), "outside_joint_limits");
  const json bif = runJson({"bifurcation", "--robot", kSeed, "--translation", bad}, 3);
  EXPECT_EQ(bif.value("status", ""), "outside_joint_limits");

  const fs::path out = dir_ / "outside.csv";
  const Result land = run({"landscape", "--robot", kSeed, "--translation", bad, "--rotation", "0,0",
                           "--grid", "11", "--out", out.string()});
  EXPECT_EQ(land.code, 3);
  EXPECT_FALSE(fs::exists(out));
}

// --- io::lengthUnitOf ----------------------------------------------------------------------------

TEST_F(Cli, LengthUnitOfReadsTheKeyAndNamesTheFileOnErrors) {
  EXPECT_EQ(cannula::io::lengthUnitOf(kSeed), "mm");
  EXPECT_EQ(cannula::io::lengthUnitOf(kThreeTube), "mm");
  EXPECT_EQ(cannula::io::lengthUnitOf(write("in.yaml", "length_unit: in\n").string()), "in");

  auto message = [](const std::string& path) {
    try {
      cannula::io::lengthUnitOf(path);
    } catch (const cannula::Error& e) {
      return std::string(e.what());
    }
    return std::string("no error");
  };
  const std::string no_key = write("no_key.yaml", "name: x\n").string();
  EXPECT_NE(message(no_key).find(no_key), std::string::npos);
  EXPECT_NE(message(no_key).find("length_unit"), std::string::npos);
  const std::string unknown = write("unknown.yaml", "length_unit: furlong\n").string();
  EXPECT_NE(message(unknown).find(unknown), std::string::npos);
  EXPECT_NE(message(unknown).find("furlong"), std::string::npos);
  const std::string list = write("list.yaml", "length_unit: [mm]\n").string();
  EXPECT_NE(message(list).find(list), std::string::npos);
  const std::string broken = write("broken.yaml", "length_unit: [mm\n").string();
  EXPECT_NE(message(broken).find(broken), std::string::npos);
  const std::string missing = (dir_ / "missing.yaml").string();
  EXPECT_NE(message(missing).find(missing), std::string::npos);
}

// --- check ---------------------------------------------------------------------------------

TEST_F(Cli, CheckReportsCollisionClearanceAndTheBase) {
  const std::string robot =
      std::string(CANNULA_SOURCE_DIR) + "/environments/robots/seed_prototype.yaml";
  auto scene = [&](const std::string& name, const std::string& env) {
    return write(name, "length_unit: mm\nrobot: " + robot + "\nenvironment:\n" + env).string();
  };
  // At full overlap, untwisted, the tip is at (42.4, 0, 80.3) mm: a box around it collides.
  std::vector<std::string> args = {
      "check",
      "--scene",
      scene("hit.yaml",
            "  - {type: box, size: [10, 10, 10], pose: {position: [42, 0, 80]}, role: "
            "obstacle}\n"),
      "--translation",
      "-93.5,-208.5",
      "--rotation",
      "0,0"};
  json j = runJson(args, 11);  // an invalid configuration (exit 0 before it had a code)
  EXPECT_EQ(j["in_collision"], true);
  EXPECT_EQ(j["valid"], false);
  EXPECT_FALSE(j["contacts"].empty());
  {
    // The text says where: the contacts' arc lengths (near the tip, s = 95 mm) and a point
    // inside the box.
    const Result t = run(args);
    EXPECT_EQ(t.code, 11);
    const std::size_t at = t.out.find("contact: ");
    ASSERT_NE(at, std::string::npos) << t.out;
    EXPECT_NE(t.out.find(" mm from the base; the first at (", at), std::string::npos) << t.out;
    const double s_first = j["contacts"][0]["arc_length"].get<double>();
    EXPECT_GT(s_first, 70.0);
    EXPECT_LE(s_first, 95.0 + 1e-9);
    const json p = j["contacts"][0]["point"];
    EXPECT_NEAR(p[0].get<double>(), 42.0, 5.0 + 1.2);
    EXPECT_NEAR(p[2].get<double>(), 80.0, 5.0 + 1.2);
  }
  // A wall whose face is 25 mm beyond the tip along +x: the tip is the closest point.
  args[2] = scene("near.yaml",
                  "  - {type: box, size: [10, 100, 100], pose: {position: [72.4, 0, 80.3]}, "
                  "role: obstacle}\n");
  j = runJson(args);
  EXPECT_EQ(j["in_collision"], false);
  ASSERT_TRUE(j["clearance"].is_number());
  EXPECT_GT(j["clearance"].get<double>(), 0.0);
  EXPECT_LT(j["clearance"].get<double>(), 67.4 - 42.4);
  EXPECT_NEAR(j["closest_arc_length"].get<double>(), 95.0, 1.0);
  EXPECT_NE(run(args).out.find("(closest at arc length "), std::string::npos);
  // A box holding the whole robot touches no capsule, but an obstacle box is solid: in
  // collision, clearance 0.
  args[2] = scene("inside.yaml", "  - {type: box, size: [600, 600, 600], role: obstacle}\n");
  j = runJson(args, 11);
  EXPECT_EQ(j["in_collision"], true);
  EXPECT_EQ(j["valid"], false);
  EXPECT_FALSE(j["contacts"].empty());
  // No environment: nothing to touch, clearance null (infinite), base inside (no lumen).
  args[2] = scene("empty.yaml", "  []\n");
  j = runJson(args);
  EXPECT_EQ(j["in_collision"], false);
  EXPECT_EQ(j["base_inside"], true);
  EXPECT_TRUE(j["clearance"].is_null());
  EXPECT_EQ(j["walls"], 0);
  // A refused scene: exit 2, the entry named.
  args[2] = scene("bad.yaml", "  - {type: mesh, file: missing.stl, role: lumen}\n");
  const Result r = run(args);
  EXPECT_EQ(r.code, 2);
  EXPECT_NE(r.err.find("environment[0].file"), std::string::npos) << r.err;
}

// An invalid configuration exits 11 with its result printed (text and JSON); a scene without a
// lumen or without obstacles says so instead of "base inside the lumen: yes" and "inf mm".
TEST_F(Cli, CheckExitsWithItsCodeOnAnInvalidConfigurationAndSaysWhatTheSceneLacks) {
  const std::string robot =
      std::string(CANNULA_SOURCE_DIR) + "/environments/robots/seed_prototype.yaml";
  auto scene = [&](const std::string& name, const std::string& env) {
    return write(name, "length_unit: mm\nrobot: " + robot + "\nenvironment:\n" + env).string();
  };
  std::vector<std::string> args = {
      "check",      "--scene", scene("empty.yaml", "  []\n"), "--translation", "-93.5,-208.5",
      "--rotation", "0,0"};
  // No environment: valid, exit 0; no lumen line claiming "yes", no infinite clearance.
  Result r = run(args);
  EXPECT_EQ(r.code, 0) << r.err;
  EXPECT_NE(r.out.find("valid: yes\n"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("base inside the lumen: no lumen declared\n"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("clearance: no obstacles in the scene\n"), std::string::npos) << r.out;
  EXPECT_EQ(r.out.find("inf"), std::string::npos) << r.out;
  EXPECT_EQ(r.out.find("lumen: yes"), std::string::npos) << r.out;
  json j = runJson(args);
  EXPECT_EQ(j["valid"], true);
  EXPECT_EQ(j["base_inside"], true);  // as before: no lumen to be outside of
  EXPECT_EQ(j["has_lumen"], false);
  EXPECT_TRUE(j["clearance"].is_null());
  // A box around the tip: invalid, exit 11, the result printed all the same; the clearance is a
  // figure in the scene's unit.
  args[2] = scene("hit.yaml",
                  "  - {type: box, size: [10, 10, 10], pose: {position: [42, 0, 80]}, role: "
                  "obstacle}\n");
  r = run(args);
  EXPECT_EQ(r.code, 11) << r.err;
  EXPECT_NE(r.out.find("valid: no (in_collision: the backbone touches the scene)\n"),
            std::string::npos)
      << r.out;
  EXPECT_NE(r.out.find("in collision: yes\n"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("base inside the lumen: no lumen declared\n"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find(" mm\n"), std::string::npos) << r.out;
  EXPECT_EQ(r.out.find("no obstacles"), std::string::npos) << r.out;
  j = runJson(args, 11);
  EXPECT_EQ(j["status"], "ok");
  EXPECT_EQ(j["valid"], false);
  EXPECT_EQ(j["has_lumen"], false);
  ASSERT_TRUE(j["clearance"].is_number());
  // A scene with a lumen: the line says whether the base is inside it.
  const std::string tube =
      std::string(CANNULA_SOURCE_DIR) + "/environments/airways/tortuous_tube.yaml";
  r = run({"check", "--scene", tube, "--translation", "-100,-150,-200", "--rotation", "0,0,0"});
  EXPECT_TRUE(r.code == 0 || r.code == 11) << r.err;
  EXPECT_NE(r.out.find("base inside the lumen: yes\n"), std::string::npos) << r.out;
  j = runJson({"check", "--scene", tube, "--translation", "-100,-150,-200", "--rotation", "0,0,0"},
              r.code);
  EXPECT_EQ(j["has_lumen"], true);
  EXPECT_EQ(j["base_inside"], true);
  EXPECT_EQ(r.code, j["valid"] == true ? 0 : 11);
  // The code is in check's help footer.
  const Result help = run({"check", "--help"});
  EXPECT_NE(help.out.find("11 invalid: in collision, within --clearance"), std::string::npos)
      << help.out;
}

// check judges a state as plan does: a state 0.13 mm from the tortuous tube's wall touches
// nothing (collision_free) but is within plan's 0.2 mm clearance, so check says invalid (exit
// 11, too_close) where plan refuses it as a start (exit 5); with --clearance 0.1 both take it.
TEST_F(Cli, CheckJudgesAStateAsPlanDoes) {
  const std::string tube =
      std::string(CANNULA_SOURCE_DIR) + "/environments/airways/tortuous_tube.yaml";
  const std::vector<std::string> state = {"--translation=-130.562,-204.12,-266.225",
                                          "--rotation=8.505,21.671,-2.824"};
  std::vector<std::string> args = {"check", "--scene", tube};
  args.insert(args.end(), state.begin(), state.end());
  json j = runJson(args, 11);
  EXPECT_EQ(j["collision_free"], true) << j.dump(2);
  EXPECT_EQ(j["valid"], false);
  EXPECT_EQ(j["state_status"], "too_close");
  const double clearance = j["clearance"].get<double>();
  EXPECT_GT(clearance, 0.0);
  EXPECT_LT(clearance, 0.2);
  EXPECT_NE(j["state_message"].get<std::string>().find("within the required clearance of 0.2 mm"),
            std::string::npos)
      << j.dump(2);
  EXPECT_EQ(j["checked_against"]["clearance"], 0.2);
  EXPECT_EQ(j["checked_against"]["min_margin"], 0.05);
  const Result text = run(args);
  EXPECT_EQ(text.code, 11);
  EXPECT_NE(text.out.find("valid: no (too_close: the backbone comes "), std::string::npos)
      << text.out;
  std::vector<std::string> plan = {"plan",     "--scene", tube,
                                   "--target", "0,0,22",  "--time",
                                   "1",        "--out",   (dir_ / "p.json").string()};
  std::vector<std::string> start = {"--start-translation=-130.562,-204.12,-266.225",
                                    "--start-rotation=8.505,21.671,-2.824"};
  plan.insert(plan.end(), start.begin(), start.end());
  EXPECT_EQ(runJson(plan, 5)["status"], "start_invalid");
  // A clearance below the state's: valid for both (plan then goes on past the start).
  args.insert(args.end(), {"--clearance", "0.1"});
  j = runJson(args, 0);
  EXPECT_EQ(j["valid"], true) << j.dump(2);
  EXPECT_EQ(j["state_status"], "valid");
  plan.insert(plan.end(), {"--clearance", "0.1"});
  plan.push_back("--json");
  const Result past = run(plan);
  EXPECT_TRUE(past.code == 0 || past.code == 6 || past.code == 7) << past.err;
  ASSERT_TRUE(json::accept(past.out)) << past.out;
  EXPECT_NE(json::parse(past.out)["status"], "start_invalid") << past.out;
  // Options out of range are refused by name.
  args.back() = "-1";
  const Result bad = run(args);
  EXPECT_EQ(bad.code, 2);
  EXPECT_NE(bad.err.find("--clearance"), std::string::npos) << bad.err;
}

TEST_F(Cli, ArgumentsThatAreNotUtf8StillGiveOneJsonObject) {
  // A byte that is not UTF-8 in an option (found by fuzzing the command line): the refusal
  // quotes it, and the JSON writes it as U+FFFD instead of failing to print.
  const Result r =
      run({"fk", "--robot", kSeed, "--translation", "-50,\x82", "--rotation", "0,0", "--json"});
  EXPECT_EQ(r.code, 2) << r.err;
  const json j = json::parse(r.out);  // throws (fails the test) unless one JSON document
  EXPECT_EQ(j["status"], "invalid_input");
  EXPECT_NE(j["message"].get<std::string>().find("\xEF\xBF\xBD"), std::string::npos) << r.out;
  // A parse error of CLI11's (an unknown option that is not UTF-8) likewise.
  const Result u = run({"fk", "--\xff", "--json"});
  EXPECT_EQ(u.code, 2);
  EXPECT_EQ(json::parse(u.out)["status"], "invalid_input");
  // A trajectory whose recorded command line holds such a byte (a file name may) is written
  // and reads back.
  const std::string out = (dir_ / "t\xff.json").string();
  const std::string scene =
      std::string(CANNULA_SOURCE_DIR) + "/environments/airways/tortuous_tube.yaml";
  const Result p = run({"plan", "--scene", scene, "--target", "0,0,22", "--iterations", "5000",
                        "--out", out, "--json"});
  ASSERT_EQ(p.code, 0) << p.err;
  EXPECT_EQ(json::parse(p.out)["status"], "solved");
  const Result v = run({"validate", "--scene", scene, "--trajectory", out, "--json"});
  EXPECT_EQ(v.code, 0) << v.err;
}

/// The exit codes a --help footer names: on the line of "Exit codes: ", each number right after
/// it or after ", ", "; " or "(" and followed by a space or a colon ("5 plan: ...", "(1: ...").
std::set<int> footerCodes(const std::string& help) {
  std::set<int> codes;
  const std::size_t start = help.find("Exit codes: ");
  if (start == std::string::npos) return codes;
  const std::string line = help.substr(start + 12, help.find('\n', start) - start - 12);
  static const std::regex code("(^|, |; |\\()([0-9]+)[ :]");
  for (auto it = std::sregex_iterator(line.begin(), line.end(), code); it != std::sregex_iterator();
       ++it)
    codes.insert(std::stoi((*it)[2]));
  return codes;
}

TEST_F(Cli, EveryOptionIsTypedAndEachCommandListsItsOwnExitCodes) {
  // What each subcommand can end with (exit_codes.hpp), 1 (internal error) always.
  const std::vector<std::pair<std::vector<std::string>, std::set<int>>> commands = {
      {{"fk"}, {0, 1, 2, 3, 4}},
      {{"sweep"}, {0, 1, 2, 3, 4}},
      {{"bifurcation"}, {0, 1, 2, 3}},
      {{"landscape"}, {0, 1, 2, 3}},
      {{"ik"}, {0, 1, 2, 4}},
      {{"check"}, {0, 1, 2, 3, 4, 11}},
      {{"export"}, {0, 1, 2, 3, 4}},
      {{"view"}, {0, 1, 2, 3, 4}},
      {{"plan"}, {0, 1, 2, 5, 6, 7, 10}},
      {{"validate"}, {0, 1, 2, 8}},
      {{"tasks"}, {0, 1, 2, 10, 12}},
      {{"parameters"}, {0, 1, 2}},
      {{"calibrate", "shape"}, {0, 1, 2, 9}},
      {{"calibrate", "bifurcation"}, {0, 1, 2, 9}},
      {{"design"}, {0, 1, 2, 10}},
  };
  for (const auto& [words, codes] : commands) {
    std::vector<std::string> args = words;
    args.push_back("--help");
    const Result help = run(args);
    ASSERT_EQ(help.code, 0) << words.front();
    // CLI11 says TEXT for an option read as text; every option says what it takes instead.
    EXPECT_EQ(help.out.find(" TEXT"), std::string::npos) << help.out;
    EXPECT_EQ(footerCodes(help.out), codes) << help.out;
  }
  // The tool's own footer lists every code.
  EXPECT_EQ(footerCodes(run({"--help"}).out),
            (std::set<int>{0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12}));
  // Numbers say whether they are integers.
  const Result sweep = run({"sweep", "--help"});
  EXPECT_NE(sweep.out.find("--steps INT"), std::string::npos) << sweep.out;
  EXPECT_NE(run({"plan", "--help"}).out.find("--time FLOAT"), std::string::npos);
}

}  // namespace

/// \file
/// Tests of `cannula ik`: runs the built binary (CANNULA_CLI) on the shipped robot files, parses
/// its JSON and checks the answers in-process: the target tips come from forward kinematics of
/// known configurations, and every returned configuration is driven from the default seed by
/// continuation (followPath) and its tip recomputed, independently of the solver.

#include <gtest/gtest.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <optional>
#include <sstream>
#include <string>
#include <vector>

#include "cannula/constants.hpp"
#include "cannula/io/robot_file.hpp"
#include "cannula/kinematics/forward_kinematics.hpp"
#include "cannula/kinematics/robot_model.hpp"
#include "cannula/kinematics/stability.hpp"
#include "cli_runner.hpp"

namespace {

namespace fs = std::filesystem;
namespace ck = cannula::kinematics;
using json = nlohmann::json;
using Result = cannula::test::CliResult;

using cannula::kPi;
const std::string kSeed = CANNULA_SOURCE_DIR "/environments/robots/seed_prototype.yaml";
const std::string kThreeTube = CANNULA_SOURCE_DIR "/environments/robots/three_tube.yaml";

/// The default seed of `cannula ik` (every tube extended halfway), from the tube lengths in the
/// robot files: seed prototype 185.8 and 303.5 mm, three-tube 160, 240 and 310 mm; distal ends
/// e_0 = L_0 / 2, e_i = e_{i-1} + (L_i - L_{i-1}) / 2, translations p_i = e_i - L_i (mm).
const std::vector<double> kSeedHalfway = {92.9 - 185.8, 151.75 - 303.5};
const std::vector<double> kThreeTubeHalfway = {80.0 - 160.0, 120.0 - 240.0, 155.0 - 310.0};

/// Default tolerances: 1e-6 m (in mm) and 1e-4 rad.
constexpr double kToleranceMm = 1e-3;
constexpr double kDirectionToleranceRad = 1e-4;

/// Round-trip decimal text of a number.
std::string text(double v) {
  char buffer[64];
  std::snprintf(buffer, sizeof buffer, "%.17g", v);
  return buffer;
}

/// "a,b,c" of the numbers.
std::string list(const std::vector<double>& v) {
  std::string s;
  for (double x : v) s += (s.empty() ? "" : ",") + text(x);
  return s;
}

ck::TubeVector tubeVector(const std::vector<double>& v, double scale) {
  ck::TubeVector t(static_cast<int>(v.size()));
  for (std::size_t i = 0; i < v.size(); ++i) t[static_cast<int>(i)] = v[i] * scale;
  return t;
}

/// A JSON array of numbers times `scale`.
ck::TubeVector tubeVector(const json& a, double scale) {
  ck::TubeVector t(static_cast<int>(a.size()));
  for (std::size_t i = 0; i < a.size(); ++i) t[static_cast<int>(i)] = a[i].get<double>() * scale;
  return t;
}

Eigen::Vector3d vector3(const json& a, double scale) {
  return Eigen::Vector3d(a.at(0).get<double>(), a.at(1).get<double>(), a.at(2).get<double>()) *
         scale;
}

/// A configuration from translations (mm) and rotations (deg).
ck::Configuration configuration(const std::vector<double>& translation_mm,
                                const std::vector<double>& rotation_deg) {
  return ck::Configuration{tubeVector(translation_mm, 1e-3), tubeVector(rotation_deg, kPi / 180)};
}

/// The tip (m) of q in the state turned from rest.
Eigen::Isometry3d tipFromRest(const ck::RobotModel& model, const ck::Configuration& q) {
  const ck::PathResult path = ck::turnFromRest(model, q);
  EXPECT_EQ(path.status, ck::PathStatus::Completed) << path.message;
  ck::KinematicsData data(model);
  data.psi = path.final_psi;
  data.has_solution = true;
  const ck::FkResult fk = ck::forwardKinematics(model, data, q);
  EXPECT_EQ(fk.status, ck::FkStatus::Ok) << fk.message;
  return fk.tip;
}

/// What the robot does when driven along the straight joint motion from `seed` (state turned
/// from rest) to the configuration of an ik answer (mm, deg): the path and the tip there.
struct Reached {
  ck::PathResult path;
  ck::FkResult fk;
};

Reached reachFrom(const ck::RobotModel& model, const ck::Configuration& seed, const json& answer) {
  const ck::Configuration q{tubeVector(answer.at("translation"), 1e-3),
                            tubeVector(answer.at("rotation_deg"), kPi / 180)};
  Reached r;
  r.path = ck::followPath(model, seed, std::nullopt, q);
  ck::KinematicsData data(model);
  data.psi = r.path.final_psi;
  data.has_solution = true;
  r.fk = ck::forwardKinematics(model, data, q);
  return r;
}

class CliIk : public cannula::test::CliTest {
 protected:
};

/// A robot file, its default seed (mm) and configurations whose tips the tests aim at.
struct Case {
  std::string robot;
  std::vector<double> seed_mm;
  std::vector<std::vector<double>> translations_mm, rotations_deg;
};

std::vector<Case> cases() {
  return {
      {kSeed, kSeedHalfway, {{-80.0, -130.0}, {-100.0, -160.0}}, {{20.0, -30.0}, {-45.0, 60.0}}},
      {kThreeTube,
       kThreeTubeHalfway,
       {{-70.0, -110.0, -140.0}, {-90.0, -125.0, -160.0}},
       {{10.0, -20.0, 30.0}, {-30.0, 40.0, 15.0}}},
  };
}

/// The checks every converged position answer passes: within tolerance by its own account,
/// and the robot driven from the seed to it reaches the target (recomputed here).
void expectReaches(const ck::RobotModel& model, const ck::Configuration& seed, const json& j,
                   const Eigen::Vector3d& target_m) {
  ASSERT_EQ(j.value("status", ""), "converged") << j.dump();
  EXPECT_EQ(j["length_unit"], "mm");
  EXPECT_EQ(j["message"], "");
  EXPECT_GE(j["position_error"].get<double>(), 0.0);
  EXPECT_LE(j["position_error"].get<double>(), kToleranceMm);
  EXPECT_NEAR((vector3(j["tip"]["position"], 1e-3) - target_m).norm(),
              j["position_error"].get<double>() * 1e-3, 1e-12);
  EXPECT_GE(j["iterations"].get<int>(), 0);
  EXPECT_GE(j["restarts"].get<int>(), 0);
  EXPECT_GE(j["time_us"].get<double>(), 0.0);

  const Reached r = reachFrom(model, seed, j);
  ASSERT_EQ(r.path.status, ck::PathStatus::Completed) << r.path.message;
  EXPECT_TRUE(r.path.snaps.empty());
  EXPECT_LT((r.path.final_psi - tubeVector(j["psi_deg"], kPi / 180)).cwiseAbs().maxCoeff(), 1e-6);
  ASSERT_EQ(r.fk.status, ck::FkStatus::Ok) << r.fk.message;
  EXPECT_TRUE(r.fk.stable);
  EXPECT_LE((r.fk.tip.translation() - target_m).norm(), kToleranceMm * 1e-3 + 1e-9);
  EXPECT_LT((r.fk.tip.translation() - vector3(j["tip"]["position"], 1e-3)).norm(), 1e-9);
}

// --- single targets ---------------------------------------------------------------------------

/// With --json an invalid input (exit 2) is one JSON object on stdout saying so, whose message
/// is the one on stderr.
void expectInvalidInputJson(const Result& r, const std::string& command) {
  ASSERT_TRUE(json::accept(r.out)) << r.out;
  const json j = json::parse(r.out);
  EXPECT_EQ(j.value("status", ""), "invalid_input");
  EXPECT_EQ(j.value("command", ""), command);
  EXPECT_NE(r.err.find("cannula: error: " + j.value("message", "?")), std::string::npos)
      << r.err << "\n"
      << r.out;
}

TEST_F(CliIk, ReachesTipsOfKnownConfigurationsOnBothRobots) {
  for (const Case& c : cases()) {
    const ck::RobotModel model = cannula::io::loadRobot(c.robot);
    ASSERT_EQ(cannula::io::lengthUnitOf(c.robot), "mm");
    const ck::Configuration seed = configuration(c.seed_mm, std::vector<double>(c.seed_mm.size()));
    ASSERT_TRUE(model.checkLimits(seed).ok);
    for (std::size_t k = 0; k < c.translations_mm.size(); ++k) {
      SCOPED_TRACE(c.robot + " configuration " + std::to_string(k));
      const ck::Configuration q = configuration(c.translations_mm[k], c.rotations_deg[k]);
      ASSERT_TRUE(model.checkLimits(q).ok) << model.checkLimits(q).message;
      const Eigen::Vector3d target = tipFromRest(model, q).translation();
      // A generous budget: convergence must not depend on the machine's load.
      const json j = runJson({"ik", "--robot", c.robot, "--target",
                              list({target.x() * 1e3, target.y() * 1e3, target.z() * 1e3}),
                              "--time-budget-ms", "20000"},
                             0);
      EXPECT_EQ(j["command"], "ik");
      EXPECT_NEAR(j["position_tolerance"].get<double>(), kToleranceMm, 1e-18);
      EXPECT_TRUE(j["direction_error_deg"].is_null());
      expectReaches(model, seed, j, target);
    }
  }
}

TEST_F(CliIk, FiniteDifferenceJacobianAndAnExplicitSeed) {
  const ck::RobotModel model = cannula::io::loadRobot(kThreeTube);
  const std::vector<double> seed_translation = {-60.0, -100.0, -130.0},
                            seed_rotation = {5.0, -10.0, 20.0};
  const ck::Configuration seed = configuration(seed_translation, seed_rotation);
  const Eigen::Vector3d target =
      tipFromRest(model, configuration({-70.0, -110.0, -140.0}, {10.0, -20.0, 30.0})).translation();
  const json j =
      runJson({"ik", "--robot", kThreeTube, "--target",
               list({target.x() * 1e3, target.y() * 1e3, target.z() * 1e3}), "--seed-translation",
               list(seed_translation), "--seed-rotation", list(seed_rotation), "--jacobian", "fd",
               "--time-budget-ms", "20000", "--rng-seed", "7"},
              0);
  expectReaches(model, seed, j, target);
}

TEST_F(CliIk, ToleranceIsInTheFileUnit) {
  const ck::RobotModel model = cannula::io::loadRobot(kSeed);
  const Eigen::Vector3d target =
      tipFromRest(model, configuration({-80.0, -130.0}, {20.0, -30.0})).translation();
  const json j = runJson({"ik", "--robot", kSeed, "--target",
                          list({target.x() * 1e3, target.y() * 1e3, target.z() * 1e3}),
                          "--tolerance", "0.05", "--time-budget-ms", "20000"},
                         0);
  ASSERT_EQ(j.value("status", ""), "converged") << j.dump();
  EXPECT_EQ(j["position_tolerance"].get<double>(), 0.05);
  EXPECT_LE(j["position_error"].get<double>(), 0.05);
}

TEST_F(CliIk, DirectionTargetsAreMetWithinTheDirectionTolerance) {
  for (const Case& c : cases()) {
    SCOPED_TRACE(c.robot);
    const ck::RobotModel model = cannula::io::loadRobot(c.robot);
    const ck::Configuration seed = configuration(c.seed_mm, std::vector<double>(c.seed_mm.size()));
    const Eigen::Isometry3d tip =
        tipFromRest(model, configuration(c.translations_mm[0], c.rotations_deg[0]));
    const Eigen::Vector3d target = tip.translation();
    const Eigen::Vector3d direction = tip.linear().col(2);
    // Any non-zero length: three times the unit tangent.
    const json j =
        runJson({"ik", "--robot", c.robot, "--target",
                 list({target.x() * 1e3, target.y() * 1e3, target.z() * 1e3}), "--direction",
                 list({3 * direction.x(), 3 * direction.y(), 3 * direction.z()}),
                 "--time-budget-ms", "20000"},
                0);
    expectReaches(model, seed, j, target);
    const double tolerance_deg = kDirectionToleranceRad * 180 / kPi;
    EXPECT_NEAR(j["direction_tolerance_deg"].get<double>(), tolerance_deg, 1e-15);
    ASSERT_TRUE(j["direction_error_deg"].is_number()) << j.dump();
    EXPECT_GE(j["direction_error_deg"].get<double>(), 0.0);
    EXPECT_LE(j["direction_error_deg"].get<double>(), tolerance_deg);
    // Recomputed: the tangent of the tip the robot reaches.
    const Reached r = reachFrom(model, seed, j);
    const Eigen::Vector3d z = r.fk.tip.linear().col(2);
    EXPECT_LE(std::atan2(z.cross(direction).norm(), z.dot(direction)),
              kDirectionToleranceRad + 1e-9);
  }
}

TEST_F(CliIk, ALooseDirectionToleranceFreesThePosition) {
  // Without a direction this target is reached with the tip tangent about 28 degrees off +x; no
  // configuration reaches it pointing along +x. With a 30 degree tolerance on +x the position is
  // brought home, the tangent within the 30 degrees.
  const ck::RobotModel model = cannula::io::loadRobot(kThreeTube);
  const Eigen::Vector3d target(47.12e-3, 5.29e-3, 91.78e-3);
  const json j =
      runJson({"ik", "--robot", kThreeTube, "--target", "47.12,5.29,91.78", "--direction", "1,0,0",
               "--direction-tolerance-deg", "30", "--max-restarts", "20"},
              0);
  EXPECT_EQ(j["status"], "converged") << j.dump();
  EXPECT_NEAR(j["direction_tolerance_deg"].get<double>(), 30.0, 1e-12);
  const Reached r = reachFrom(model, model.midConfiguration(), j);
  EXPECT_LT((r.fk.tip.translation() - target).norm(), 1e-6);
  const Eigen::Vector3d z = r.fk.tip.linear().col(2);
  const double off = std::atan2(z.cross(Eigen::Vector3d::UnitX()).norm(), z.x());
  EXPECT_LE(off, 30.0 * kPi / 180.0 + 1e-9);
  EXPECT_NEAR(j["direction_error_deg"].get<double>(), off * 180.0 / kPi, 1e-6);
  // The tolerance is an angle of at most 180 degrees.
  const Result big = run({"ik", "--robot", kThreeTube, "--target", "47.12,5.29,91.78",
                          "--direction", "1,0,0", "--direction-tolerance-deg", "200"});
  EXPECT_EQ(big.code, 2);
  EXPECT_NE(big.err.find("--direction-tolerance-deg: expected at most 180"), std::string::npos)
      << big.err;
}

TEST_F(CliIk, UnreachableTargetIsNotConvergedWithTheClosestTip) {
  const json j = runJson({"ik", "--robot", kSeed, "--target", "0,0,2000"}, 4);
  ASSERT_EQ(j.value("status", ""), "not_converged") << j.dump();
  EXPECT_FALSE(j["message"].get<std::string>().empty());
  const double error = j["position_error"].get<double>();
  EXPECT_TRUE(std::isfinite(error));
  EXPECT_GT(error, 0.0);
  // The robot is 303.5 mm long: the target is at least 2000 - 303.5 mm away.
  EXPECT_GE(error, 2000.0 - 303.5);
  EXPECT_NEAR((vector3(j["tip"]["position"], 1.0) - Eigen::Vector3d(0.0, 0.0, 2000.0)).norm(),
              error, 1e-9);
  EXPECT_EQ(j["translation"].size(), 2u);
  EXPECT_EQ(j["rotation_deg"].size(), 2u);
  EXPECT_EQ(j["psi_deg"].size(), 2u);
}

// --max-restarts: a restart budget instead of the wall clock. An unreachable target spends it
// all, and two runs (on a machine whose load may differ) give the same configuration.
TEST_F(CliIk, MaxRestartsMakesTheAnswerReproducible) {
  const std::vector<std::string> args = {"ik",       "--robot",        kThreeTube, "--target",
                                         "0,0,2000", "--max-restarts", "25"};
  const json a = runJson(args, 4);
  const json b = runJson(args, 4);
  ASSERT_EQ(a.value("status", ""), "not_converged") << a.dump();
  EXPECT_EQ(a["restarts"].get<int>(), 25);
  EXPECT_EQ(b["restarts"].get<int>(), 25);
  EXPECT_EQ(a["translation"], b["translation"]);
  EXPECT_EQ(a["rotation_deg"], b["rotation_deg"]);
  EXPECT_EQ(a["position_error"], b["position_error"]);
  const Result bad =
      run({"ik", "--robot", kThreeTube, "--target", "0,0,2000", "--max-restarts", "-1", "--json"});
  EXPECT_EQ(bad.code, 2);
  EXPECT_NE(bad.err.find("--max-restarts"), std::string::npos) << bad.err;
}

TEST_F(CliIk, TextOutputWithoutJson) {
  const Result r =
      run({"ik", "--robot", kSeed, "--target", "10,0,150", "--time-budget-ms", "20000"});
  EXPECT_EQ(r.code, 0) << r.err;
  EXPECT_NE(r.out.find("status: converged"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("translation (mm)"), std::string::npos) << r.out;
  EXPECT_FALSE(json::accept(r.out));
}

// --- batch --------------------------------------------------------------------------------------

TEST_F(CliIk, BatchReportsEveryRowInOrder) {
  const ck::RobotModel model = cannula::io::loadRobot(kSeed);
  const ck::Configuration seed = configuration(kSeedHalfway, {0.0, 0.0});
  const std::vector<ck::Configuration> qs = {configuration({-80.0, -130.0}, {20.0, -30.0}),
                                             configuration({-100.0, -160.0}, {-45.0, 60.0}),
                                             configuration({-60.0, -140.0}, {90.0, 10.0})};
  std::vector<Eigen::Vector3d> targets;
  for (const ck::Configuration& q : qs) targets.push_back(tipFromRest(model, q).translation());
  auto row = [](const Eigen::Vector3d& t) {
    return list({t.x() * 1e3, t.y() * 1e3, t.z() * 1e3}) + "\n";
  };
  const fs::path csv = write("targets.csv",
                             "# three good rows, a bad one, an unreachable one\n"
                             "x,y,z\n" +
                                 row(targets[0]) + "\n" + row(targets[1]) + "# comment\n" +
                                 "1.0,abc,3.0\n" + row(targets[2]) + "0,0,2000\n");
  const Result r = run(
      {"ik", "--robot", kSeed, "--targets", csv.string(), "--time-budget-ms", "20000", "--json"});
  EXPECT_EQ(r.code, 4) << r.err;
  std::vector<json> lines;
  std::istringstream in(r.out);
  for (std::string line; std::getline(in, line);) {
    ASSERT_TRUE(json::accept(line)) << line;
    lines.push_back(json::parse(line));
  }
  ASSERT_EQ(lines.size(), 5u) << r.out;
  const std::vector<std::string> statuses = {"converged", "converged", "invalid_input", "converged",
                                             "not_converged"};
  for (std::size_t k = 0; k < lines.size(); ++k) {
    SCOPED_TRACE("row " + std::to_string(k + 1));
    EXPECT_EQ(lines[k]["row"], static_cast<int>(k) + 1);
    EXPECT_EQ(lines[k]["status"], statuses[k]);
    EXPECT_EQ(lines[k]["length_unit"], "mm");
  }
  expectReaches(model, seed, lines[0], targets[0]);
  expectReaches(model, seed, lines[1], targets[1]);
  expectReaches(model, seed, lines[3], targets[2]);
  const std::string message = lines[2]["message"];
  EXPECT_NE(message.find("row 3"), std::string::npos) << message;
  EXPECT_NE(message.find("column 2"), std::string::npos) << message;
  EXPECT_NE(message.find("abc"), std::string::npos) << message;
  EXPECT_TRUE(lines[2]["translation"].is_null());
  EXPECT_TRUE(lines[2]["position_error"].is_null());
  const double error = lines[4]["position_error"].get<double>();
  EXPECT_TRUE(std::isfinite(error));
  EXPECT_GT(error, 0.0);

  // A header and nothing after it: nothing to solve, refused (it read "0 of 0 converged", 0).
  const Result empty = run({"ik", "--robot", kSeed, "--targets",
                            write("empty.csv", "x,y,z\n# none yet\n").string(), "--json"});
  EXPECT_EQ(empty.code, 2) << empty.out;
  EXPECT_NE(empty.err.find("no target rows after the header"), std::string::npos) << empty.err;
  EXPECT_EQ(json::parse(empty.out)["status"], "invalid_input") << empty.out;

  // Every row converged: exit 0; directions; blank lines and CRLF.
  const Eigen::Isometry3d tip = tipFromRest(model, qs[0]);
  const Eigen::Vector3d d = tip.linear().col(2);
  const fs::path good = write("good.csv", "x,y,z,dx,dy,dz\r\n" +
                                              list({targets[0].x() * 1e3, targets[0].y() * 1e3,
                                                    targets[0].z() * 1e3, d.x(), d.y(), d.z()}) +
                                              "\r\n\r\n");
  const Result ok = run(
      {"ik", "--robot", kSeed, "--targets", good.string(), "--time-budget-ms", "20000", "--json"});
  EXPECT_EQ(ok.code, 0) << ok.err << ok.out;
  const json only = json::parse(ok.out);
  EXPECT_EQ(only["row"], 1);
  expectReaches(model, seed, only, targets[0]);
  EXPECT_LE(only["direction_error_deg"].get<double>(), kDirectionToleranceRad * 180 / kPi);
}

TEST_F(CliIk, BatchRowErrorsNameTheRowAndColumn) {
  const fs::path csv = write("bad.csv",
                             "x,y,z,dx,dy,dz\n"
                             "10,0,150,0,0,0\n"    // zero direction
                             "10,0,150\n"          // wrong column count
                             "10,0,nan,0,0,1\n");  // NaN
  const Result r = run({"ik", "--robot", kSeed, "--targets", csv.string(), "--json"});
  EXPECT_EQ(r.code, 4) << r.err;
  std::istringstream in(r.out);
  std::vector<json> lines;
  for (std::string line; std::getline(in, line);) lines.push_back(json::parse(line));
  ASSERT_EQ(lines.size(), 3u) << r.out;
  const std::vector<std::string> parts = {"dx,dy,dz", "columns", "column 3"};
  for (std::size_t k = 0; k < 3; ++k) {
    EXPECT_EQ(lines[k]["status"], "invalid_input");
    EXPECT_EQ(lines[k]["row"], static_cast<int>(k) + 1);
    const std::string message = lines[k]["message"];
    EXPECT_NE(message.find("row " + std::to_string(k + 1)), std::string::npos) << message;
    EXPECT_NE(message.find(parts[k]), std::string::npos) << message;
  }
}

// --- bad input ----------------------------------------------------------------------------------

TEST_F(CliIk, BadInputIsAnErrorNamingTheOption) {
  // NaN in --target: an error naming --target, nothing on stdout.
  for (const std::string target : {"nan,0,150", "10,0,inf", "10,0", "10,0,150,1", ""}) {
    SCOPED_TRACE(target);
    const Result r = run({"ik", "--robot", kSeed, "--target", target, "--json"});
    EXPECT_EQ(r.code, 2);
    EXPECT_NE(r.err.find("--target"), std::string::npos) << r.err;
    expectInvalidInputJson(r, "ik");
  }

  // A zero direction: status invalid_input (JSON still printed), exit 2.
  const json zero =
      runJson({"ik", "--robot", kSeed, "--target", "10,0,150", "--direction", "0,0,0"}, 2);
  EXPECT_EQ(zero.value("status", ""), "invalid_input");
  EXPECT_NE(zero.value("message", "").find("--direction"), std::string::npos) << zero.dump();
  EXPECT_TRUE(zero["tip"].is_null());
  EXPECT_TRUE(zero["position_error"].is_null());

  // The seed: both or neither, one entry per tube, within the limits.
  Result r =
      run({"ik", "--robot", kSeed, "--target", "10,0,150", "--seed-translation", "-90,-150"});
  EXPECT_EQ(r.code, 2);
  EXPECT_NE(r.err.find("--seed-rotation"), std::string::npos) << r.err;
  r = run({"ik", "--robot", kSeed, "--target", "10,0,150", "--seed-rotation", "0,0"});
  EXPECT_EQ(r.code, 2);
  EXPECT_NE(r.err.find("--seed-translation"), std::string::npos) << r.err;
  r = run({"ik", "--robot", kSeed, "--target", "10,0,150", "--seed-translation", "-90",
           "--seed-rotation", "0,0"});
  EXPECT_EQ(r.code, 2);
  EXPECT_NE(r.err.find("--seed-translation"), std::string::npos) << r.err;
  r = run({"ik", "--robot", kSeed, "--target", "10,0,150", "--seed-translation", "10,-150",
           "--seed-rotation", "0,0"});
  EXPECT_EQ(r.code, 2);
  EXPECT_NE(r.err.find("--seed-translation"), std::string::npos) << r.err;

  // Options.
  for (const std::vector<std::string>& extra : {std::vector<std::string>{"--tolerance", "0"},
                                                {"--tolerance", "-1"},
                                                {"--direction-tolerance-deg", "nan"},
                                                {"--time-budget-ms", "0"},
                                                {"--jacobian", "numeric"},
                                                {"--rng-seed", "-1"},
                                                {"--rng-seed", "1.5"}}) {
    SCOPED_TRACE(extra[0] + " " + extra[1]);
    std::vector<std::string> args = {"ik", "--robot", kSeed, "--target", "10,0,150"};
    args.insert(args.end(), extra.begin(), extra.end());
    r = run(args);
    EXPECT_EQ(r.code, 2);
    EXPECT_NE(r.err.find(extra[0]), std::string::npos) << r.err;
  }

  // Exactly one of --target and --targets; --direction only with --target.
  EXPECT_EQ(run({"ik", "--robot", kSeed}).code, 2);
  const fs::path csv = write("t.csv", "x,y,z\n10,0,150\n");
  EXPECT_EQ(run({"ik", "--robot", kSeed, "--target", "10,0,150", "--targets", csv.string()}).code,
            2);
  EXPECT_EQ(run({"ik", "--robot", kSeed, "--targets", csv.string(), "--direction", "0,0,1"}).code,
            2);
}

TEST_F(CliIk, UnreadableTargetsFileOrBadHeaderIsAnErrorNamingTheFile) {
  const std::string missing = (dir_ / "no_such_targets.csv").string();
  Result r = run({"ik", "--robot", kSeed, "--targets", missing, "--json"});
  EXPECT_EQ(r.code, 2);
  EXPECT_NE(r.err.find(missing), std::string::npos) << r.err;
  expectInvalidInputJson(r, "ik");

  for (const std::string contents : {"", "# only a comment\n\n", "x,y\n1,2\n", "a,b,c\n1,2,3\n",
                                     "x,y,z,dx\n1,2,3,4\n", "10,0,150\n"}) {
    SCOPED_TRACE(contents);
    const fs::path csv = write("header.csv", contents);
    r = run({"ik", "--robot", kSeed, "--targets", csv.string(), "--json"});
    EXPECT_EQ(r.code, 2);
    EXPECT_NE(r.err.find(csv.string()), std::string::npos) << r.err;
    expectInvalidInputJson(r, "ik");
  }

  r = run({"ik", "--robot", kSeed, "--targets", dir_.string()});
  EXPECT_EQ(r.code, 2);
  EXPECT_NE(r.err.find(dir_.string()), std::string::npos) << r.err;
}

TEST_F(CliIk, HelpDocumentsTheSeedAndTheTargetsFormat) {
  const Result help = run({"ik", "--help"});
  EXPECT_EQ(help.code, 0);
  for (const char* part :
       {"--targets", "x,y,z,dx,dy,dz", "halfway", "invalid_input", "Exit codes"}) {
    EXPECT_NE(help.out.find(part), std::string::npos) << part << "\n" << help.out;
  }
}

}  // namespace

// `cannula plan` and `cannula validate` end to end.
#include <gtest/gtest.h>
#include <sys/wait.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <string>
#include <utility>
#include <vector>

#include "cli_runner.hpp"

namespace {

using cannula::test::CliTest;
using cannula::test::readWholeFile;
using json = nlohmann::json;
namespace fs = std::filesystem;

const std::string kScene =
    std::string(CANNULA_SOURCE_DIR) + "/environments/airways/tortuous_tube.yaml";

// Exit codes (src/cli/commands.hpp).
constexpr int kUsage = 2, kUnreachable = 6, kNoPath = 7, kInvalid = 8;

class CliPlan : public CliTest {};

TEST_F(CliPlan, PlansAReachableTargetAndValidateAcceptsIt) {
  const std::string out = (dir_ / "traj.json").string(), csv = (dir_ / "traj.csv").string();
  const json s = runJson(
      {"plan", "--scene", kScene, "--target", "0,0,22", "--time", "5", "--out", out, "--csv", csv});
  ASSERT_EQ(s.value("status", ""), "solved") << s.dump(2);
  ASSERT_TRUE(fs::exists(out));
  ASSERT_TRUE(fs::exists(csv));
  for (const char* key : {"status", "message", "planner", "times_s", "path_length", "vertices",
                          "waypoints", "duration_s", "min_clearance", "min_margin", "files"}) {
    EXPECT_TRUE(s.contains(key)) << key;
  }
  EXPECT_EQ(s["planner"], "deploy");
  EXPECT_EQ(s["units"]["path_length"], "mm (joint-space metric)");
  EXPECT_TRUE(s["failure"].is_null()) << "a solved plan has no failure";
  EXPECT_EQ(s["files"]["json"], out);
  EXPECT_EQ(s["files"]["csv"], csv);
  // The summary agrees with the file (the file is SI, the summary in the scene's mm).
  const json f = json::parse(readWholeFile(out));
  EXPECT_EQ(f["format"], "cannula-trajectory");
  EXPECT_EQ(f["length_unit"], "mm");
  EXPECT_EQ(s["waypoints"], f["waypoints"].size());
  EXPECT_EQ(s["duration_s"].get<double>(), f["summary"]["duration_s"].get<double>());
  EXPECT_NEAR(s["min_clearance"].get<double>(), 1e3 * f["summary"]["min_clearance_m"].get<double>(),
              1e-9);
  EXPECT_EQ(s["min_margin"].get<double>(), f["summary"]["min_margin"].get<double>());
  const json& last = f["waypoints"].back();
  const json target = json::array({0.0, 0.0, 0.022});
  double err = 0.0;
  for (int i = 0; i < 3; ++i) {
    err += std::pow(last["tip"]["position_m"][i].get<double>() - target[i].get<double>(), 2);
  }
  EXPECT_LE(std::sqrt(err), 1e-3 + 1e-9);  // default tolerance 1 mm
  // CSV: header + one row per waypoint.
  const std::string text = readWholeFile(csv);
  EXPECT_EQ(text.rfind("time_s,", 0), 0u);
  EXPECT_EQ(static_cast<std::size_t>(std::count(text.begin(), text.end(), '\n')),
            f["waypoints"].size() + 1);

  const json v = runJson({"validate", "--scene", kScene, "--trajectory", out});
  EXPECT_EQ(v["status"], "valid") << v.dump(2);
  EXPECT_EQ(v["valid"], true);

  // A tampered file (one rotation changed) is refused with the invalid code and the waypoint.
  json bad = f;
  const std::size_t k = bad["waypoints"].size() / 2;
  bad["waypoints"][k]["rotation_rad"][0] =
      bad["waypoints"][k]["rotation_rad"][0].get<double>() + 0.5;
  const fs::path tampered = write("tampered.json", bad.dump());
  const json r =
      runJson({"validate", "--scene", kScene, "--trajectory", tampered.string()}, kInvalid);
  EXPECT_EQ(r["valid"], false);
  EXPECT_TRUE(r["waypoint"].is_number()) << r.dump(2);
  // Text mode: the reason on stderr, same code.
  const auto t = run({"validate", "--scene", kScene, "--trajectory", tampered.string()});
  EXPECT_EQ(t.code, kInvalid);
  EXPECT_NE(t.err.find("waypoint"), std::string::npos) << t.err;
}

// A file name whose extension is not the format written is a warning (the file is written all
// the same: the name is the user's).
TEST_F(CliPlan, BackbonePointsArePlannedRecordedAndValidated) {
  // plan --backbone writes every waypoint's points and their spacing; validate samples them
  // again: the file passes as written and fails with one point moved or its spacing dropped.
  const std::string out = (dir_ / "bb.json").string();
  const json s = runJson(
      {"plan", "--scene", kScene, "--target", "0,0,22", "--time", "5", "--backbone", "--out", out});
  ASSERT_EQ(s.value("status", ""), "solved") << s.dump(2);
  json f = json::parse(readWholeFile(out));
  EXPECT_EQ(f["backbone_spacing_m"], 0.002);
  for (const json& w : f["waypoints"]) ASSERT_FALSE(w["backbone_m"].empty());
  EXPECT_EQ(runJson({"validate", "--scene", kScene, "--trajectory", out})["status"], "valid");
  json moved = f;
  json& points = moved["waypoints"].back()["backbone_m"];
  points[points.size() / 2][0] = points[points.size() / 2][0].get<double>() + 1e-4;
  EXPECT_EQ(runJson({"validate", "--scene", kScene, "--trajectory",
                     write("moved.json", moved.dump()).string()},
                    kInvalid)["status"],
            "state_mismatch");
  f.erase("backbone_spacing_m");
  EXPECT_EQ(runJson({"validate", "--scene", kScene, "--trajectory",
                     write("unspaced.json", f.dump()).string()},
                    kInvalid)["status"],
            "malformed");
}

TEST_F(CliPlan, OutputNamesOfAnotherFormatAreAWarning) {
  const std::string out = (dir_ / "trajectory.csv").string(), csv = (dir_ / "t.json").string();
  const json j = runJson({"plan", "--scene", kScene, "--target", "0,0,22", "--iterations", "5000",
                          "--out", out, "--csv", csv});
  ASSERT_EQ(j.value("status", ""), "solved") << j.dump(2);
  ASSERT_EQ(j["warnings"].size(), 2u) << j.dump(2);
  EXPECT_EQ(j["warnings"][0], "--out " + out +
                                  ": the file written is a JSON trajectory (--csv writes the "
                                  "CSV) (.json expected)");
  EXPECT_EQ(j["warnings"][1], "--csv " + csv + ": the file written is CSV (.csv expected)");
  EXPECT_TRUE(json::accept(readWholeFile(out)));
  // Upper-case extensions are the same format: no warning.
  const json k = runJson({"plan", "--scene", kScene, "--target", "0,0,22", "--iterations", "5000",
                          "--out", (dir_ / "T.JSON").string()});
  EXPECT_FALSE(k.contains("warnings")) << k.dump(2);
}

TEST_F(CliPlan, ValidateSpeaksTheScenesUnits) {
  // The tortuous tube's scene is in mm: every limit, speed and difference validate reports is
  // in mm and degrees, tubes from 1, whatever unit the file stores (SI).
  const std::string out = (dir_ / "traj.json").string();
  ASSERT_EQ(runJson({"plan", "--scene", kScene, "--target", "0,0,22", "--iterations", "5000",
                     "--out", out})
                .value("status", ""),
            "solved");
  const json f = json::parse(readWholeFile(out));
  const auto message = [&](std::vector<std::string> extra) {
    std::vector<std::string> args = {"validate", "--scene", kScene, "--trajectory", out};
    args.insert(args.end(), extra.begin(), extra.end());
    return runJson(args, kInvalid)["message"].get<std::string>();
  };
  const auto rad = [](const std::string& m) { return m.find("rad") != std::string::npos; };
  // --max-speed 1 is 1 mm/s: the limit reads back as typed.
  std::string m = message({"--max-speed", "1"});
  EXPECT_NE(m.find("above the limit 1 mm/s"), std::string::npos) << m;
  m = message({"--max-acceleration", "0.5"});
  EXPECT_NE(m.find("above the limit 0.5 mm/s^2"), std::string::npos) << m;
  m = message({"--max-rotation-speed", "0.25"});
  EXPECT_NE(m.find("above the limit 0.25 deg/s"), std::string::npos) << m;
  EXPECT_FALSE(rad(m)) << m;
  // A rotation 100 rad past its recorded value: outside the limits, in degrees, tube 1.
  json bad = f;
  bad["waypoints"][3]["rotation_rad"][0] =
      bad["waypoints"][3]["rotation_rad"][0].get<double>() + 100;
  const std::string rotated = write("rotated.json", bad.dump()).string();
  m = runJson({"validate", "--scene", kScene, "--trajectory", rotated}, kInvalid)["message"];
  EXPECT_NE(m.find("tube 1 ('outer') rotation"), std::string::npos) << m;
  EXPECT_NE(m.find("deg: outside its limits [-1080, 1080] deg"), std::string::npos) << m;
  // psi off by 0.01 rad = 0.572958 deg.
  bad = f;
  bad["waypoints"][3]["psi_rad"][0] = bad["waypoints"][3]["psi_rad"][0].get<double>() + 0.01;
  const std::string twisted = write("twisted.json", bad.dump()).string();
  m = runJson({"validate", "--scene", kScene, "--trajectory", twisted}, kInvalid)["message"];
  EXPECT_NE(m.find("by 0.572958 deg"), std::string::npos) << m;
  // A clearance between the path's least and its start's: the motion that fails is named by
  // its waypoints and their times (s, as in the file), with the clearance found and the one
  // required, in mm.
  const double least = 1e3 * f["summary"]["min_clearance_m"].get<double>();
  const double start = 1e3 * f["waypoints"][0]["clearance_m"].get<double>();
  ASSERT_GT(start - least, 0.01) << "the start is the closest point: nothing to name";
  const double required = 0.5 * (least + start);
  const json c = runJson(
      {"validate", "--scene", kScene, "--trajectory", out, "--clearance", std::to_string(required)},
      kInvalid);
  EXPECT_EQ(c["status"], "invalid_motion") << c.dump(2);
  const int at = c["waypoint"].get<int>();
  ASSERT_GE(at, 1) << c.dump(2);
  m = c["message"].get<std::string>();
  const std::string where = "between waypoints " + std::to_string(at - 1) + " (t = ";
  const std::size_t w = m.find(where);
  ASSERT_NE(w, std::string::npos) << m;
  EXPECT_NEAR(std::stod(m.substr(w + where.size())), f["waypoints"][at - 1]["time_s"].get<double>(),
              1e-5)
      << m;
  const std::string to = " s) and " + std::to_string(at) + " (t = ";
  const std::size_t e = m.find(to, w);
  ASSERT_NE(e, std::string::npos) << m;
  EXPECT_NEAR(std::stod(m.substr(e + to.size())), f["waypoints"][at]["time_s"].get<double>(), 1e-5)
      << m;
  const std::string comes = "the backbone comes ";
  const std::size_t b = m.find(comes);
  ASSERT_NE(b, std::string::npos) << m;
  const double found = std::stod(m.substr(b + comes.size()));
  EXPECT_GE(found, least - 1e-6) << m;  // no point of the path is closer than its least
  EXPECT_LE(found, required) << m;
  EXPECT_NE(m.find(" mm from the scene, within the required clearance of "), std::string::npos)
      << m;
}

TEST_F(CliPlan, ValidateChecksAgainstWhatTheFileWasMadeWith) {
  // Timed with twice the default speed and acceleration and planned with a 0.3 mm clearance:
  // validate takes the file's limits and its record's clearance unless told otherwise.
  const std::string out = (dir_ / "fast.json").string();
  ASSERT_EQ(
      runJson({"plan", "--scene", kScene, "--target", "0,0,22", "--iterations", "5000",
               "--clearance", "0.3", "--max-speed", "20", "--max-acceleration", "40",
               "--max-rotation-speed", "180", "--max-rotation-acceleration", "360", "--out", out})
          .value("status", ""),
      "solved");
  const json v = runJson({"validate", "--scene", kScene, "--trajectory", out});
  ASSERT_TRUE(v.value("valid", false)) << v.dump(1);
  const json& used = v["checked_against"];
  EXPECT_DOUBLE_EQ(used["clearance"].get<double>(), 0.3);
  EXPECT_DOUBLE_EQ(used["max_speed"].get<double>(), 20.0);
  EXPECT_DOUBLE_EQ(used["max_acceleration"].get<double>(), 40.0);
  EXPECT_DOUBLE_EQ(used["min_margin"].get<double>(), 0.05);
  EXPECT_EQ(used["source"]["clearance"], "file");
  EXPECT_EQ(used["source"]["max_speed"], "file");
  // Its limits are looser than plan's defaults: a warning for each of the four, none for the
  // clearance (stricter) or the margin (the default); given as options, none.
  ASSERT_EQ(v["warnings"].size(), 4u) << v.dump(1);
  EXPECT_EQ(v["warnings"][0],
            "the file's own speed limit 20 mm/s is looser than plan's default 10 mm/s, and is "
            "what it is checked against (--max-speed checks against another)");
  EXPECT_NE(v["warnings"][3].get<std::string>().find(
                "rotation acceleration limit 360 deg/s^2 is looser than plan's default 180 "
                "deg/s^2"),
            std::string::npos)
      << v.dump(1);
  const json as_given = runJson({"validate", "--scene", kScene, "--trajectory", out, "--max-speed",
                                 "20", "--max-acceleration", "40", "--max-rotation-speed", "180",
                                 "--max-rotation-acceleration", "360"});
  EXPECT_FALSE(as_given.contains("warnings")) << as_given.dump(1);
  // The text says what it was checked against.
  const cannula::test::CliResult text = run({"validate", "--scene", kScene, "--trajectory", out});
  EXPECT_NE(text.out.find("checked against: clearance 0.3 mm, min margin 0.05, max speed 20 "
                          "mm/s, max acceleration 40 mm/s^2, max rotation speed 180 deg/s"),
            std::string::npos)
      << text.out;
  // The plan's default limits, given as options, find it too fast (it was timed for 20 mm/s).
  const json slow = runJson({"validate", "--scene", kScene, "--trajectory", out, "--max-speed",
                             "10", "--max-acceleration", "20", "--max-rotation-speed", "90",
                             "--max-rotation-acceleration", "180"},
                            kInvalid);
  EXPECT_NE(slow["status"].get<std::string>().find("limit"), std::string::npos) << slow.dump(1);
  EXPECT_EQ(slow["checked_against"]["source"]["max_acceleration"], "option");
  // A record asking for more clearance than the path keeps is held to it.
  json f = json::parse(readWholeFile(out));
  const double kept = f["summary"]["min_clearance_m"].get<double>();
  f["plan"]["clearance_m"] = kept + 0.1e-3;
  const std::string strict = write("strict.json", f.dump()).string();
  const json held = runJson({"validate", "--scene", kScene, "--trajectory", strict}, kInvalid);
  EXPECT_FALSE(held.value("valid", true));
  EXPECT_NEAR(held["checked_against"]["clearance"].get<double>(), 1e3 * kept + 0.1, 1e-9);
  // ... and an option below it accepts the path again.
  EXPECT_TRUE(
      runJson({"validate", "--scene", kScene, "--trajectory", strict, "--clearance", "0.25"})
          .value("valid", false));
  // A record edited to ask for no clearance and no margin passes, but says so.
  f["plan"]["clearance_m"] = 0.0;
  f["plan"]["min_margin"] = 0.0;
  const std::string bare = write("bare.json", f.dump()).string();
  const json lax = runJson({"validate", "--scene", kScene, "--trajectory", bare});
  EXPECT_TRUE(lax.value("valid", false)) << lax.dump(1);
  ASSERT_GE(lax["warnings"].size(), 2u) << lax.dump(1);
  EXPECT_EQ(lax["warnings"][0].get<std::string>().rfind(
                "the file's own clearance 0 mm is looser than plan's default 0.2 mm", 0),
            0u)
      << lax.dump(1);
  EXPECT_EQ(lax["warnings"][1].get<std::string>().rfind(
                "the file's own stability margin 0 is looser than plan's default 0.05", 0),
            0u)
      << lax.dump(1);
  // A target tolerance widened to 10 m accepts a last waypoint anywhere: said too.
  json wide = json::parse(readWholeFile(out));
  wide["plan"]["target"]["tolerance_m"] = 10.0;
  const json far = runJson(
      {"validate", "--scene", kScene, "--trajectory", write("wide.json", wide.dump()).string()});
  ASSERT_TRUE(far.contains("warnings")) << far.dump(1);
  const std::string tolerance =
      "the file's own target tolerance 10000 mm is looser than plan's default 1 mm";
  EXPECT_TRUE(std::any_of(far["warnings"].begin(), far["warnings"].end(), [&](const json& w) {
    return w.get<std::string>().rfind(tolerance, 0) == 0;
  })) << far.dump(1);
  // A negative clearance or margin, or a margin above 1, is refused by the reader, naming the
  // file's key, not warned of first and refused under an option's name.
  for (const auto& [key, value] :
       std::vector<std::pair<std::string, double>>{{"clearance_m", -5.0},
                                                   {"min_margin", -5.0},
                                                   {"min_margin", 2.0},
                                                   {"max_capsule_length_m", 0.0}}) {
    json bad = json::parse(readWholeFile(out));
    bad["plan"][key] = value;
    const std::string file = write("bad_" + key + ".json", bad.dump()).string();
    const auto r = run({"validate", "--scene", kScene, "--trajectory", file});
    EXPECT_EQ(r.code, 2) << key << r.err;
    EXPECT_NE(r.err.find(file + ": plan." + key + ": expected"), std::string::npos) << r.err;
    EXPECT_EQ(r.err.find("looser"), std::string::npos) << r.err;
  }
}

TEST_F(CliPlan, AnIterationBudgetThatRunsOutIsNamedAsSuch) {
  // One planner iteration: goals are found, no path; the explanation names the iteration budget
  // (it named the safety net's 3600 s, which was not what ended the query).
  const std::string scene =
      std::string(CANNULA_SOURCE_DIR) + "/environments/airways/bronchial_tree_bronchial.yaml";
  const json j = runJson(
      {"plan", "--scene", scene, "--target=-23.546,-4.941,170.494", "--planner", "rrtconnect",
       "--iterations", "1", "--goal-attempts", "5", "--out", (dir_ / "t.json").string()},
      kNoPath);
  ASSERT_EQ(j["failure"]["reason"], "no_path_in_time") << j.dump(1);
  const std::string why = j["failure"]["explanation"];
  EXPECT_NE(why.find("within the budget of 1 planner iterations"), std::string::npos) << why;
  EXPECT_EQ(why.find("3600"), std::string::npos) << why;
}

TEST_F(CliPlan, TheTrajectoryRecordsItsQueryAndValidateChecksIt) {
  // The scene, its robot and mesh copied, so that one can change after planning.
  const fs::path airways = fs::path(CANNULA_SOURCE_DIR) / "environments" / "airways";
  fs::create_directories(dir_ / "airways");
  fs::create_directories(dir_ / "robots");
  fs::copy_file(airways / "tortuous_tube.yaml", dir_ / "airways" / "tortuous_tube.yaml");
  fs::copy_file(airways / "tortuous_tube.stl", dir_ / "airways" / "tortuous_tube.stl");
  fs::copy_file(airways / ".." / "robots" / "three_tube.yaml", dir_ / "robots" / "three_tube.yaml");
  const std::string scene = (dir_ / "airways" / "tortuous_tube.yaml").string();
  const std::string out = (dir_ / "traj.json").string();
  const std::vector<std::string> args = {
      "plan", "--scene",     scene, "--target",     "0,0,22", "--tolerance",
      "0.5",  "--seed",      "7",   "--iterations", "5000",   "--time",
      "60",   "--clearance", "0.3", "--out",        out};
  ASSERT_EQ(runJson(args).value("status", ""), "solved");
  const json f = json::parse(readWholeFile(out));
  ASSERT_TRUE(f.contains("plan")) << f.dump(1).substr(0, 400);
  const json& p = f["plan"];
  EXPECT_EQ(p["target"]["position_m"], json::array({0.0, 0.0, 0.022}));
  EXPECT_EQ(p["target"]["tolerance_m"], 0.0005);
  EXPECT_TRUE(p["target"]["direction"].is_null());
  EXPECT_EQ(p["seed"], 7);
  EXPECT_EQ(p["planner"], "deploy");
  EXPECT_EQ(p["time_s"], 60.0);
  EXPECT_EQ(p["max_iterations"], 5000);
  EXPECT_EQ(p["goal_attempts"], 200);
  EXPECT_EQ(p["clearance_m"], 0.0003);
  json typed = args;  // runJson adds --json
  typed.push_back("--json");
  EXPECT_EQ(p["command_line"], typed);
  EXPECT_EQ(p["software"].get<std::string>().rfind("cannula ", 0), 0u);
  ASSERT_EQ(p["files"].size(), 3u);
  EXPECT_EQ(p["files"][0]["role"], "scene");
  EXPECT_EQ(p["files"][0]["path"], scene);
  EXPECT_EQ(p["files"][1]["role"], "robot");
  EXPECT_EQ(p["files"][2]["role"], "environment[0]");
  for (const json& file : p["files"]) EXPECT_EQ(file["sha256"].get<std::string>().size(), 64u);

  // Unchanged: valid, the target checked, no warning.
  json v = runJson({"validate", "--scene", scene, "--trajectory", out});
  EXPECT_EQ(v["valid"], true) << v.dump(2);
  EXPECT_EQ(v["target_checked"], true);
  EXPECT_FALSE(v.contains("warnings")) << v.dump(2);
  // The robot file edited (a comment: the same robot): still valid, with a warning naming it.
  { std::ofstream(dir_ / "robots" / "three_tube.yaml", std::ios::app) << "# edited\n"; }
  v = runJson({"validate", "--scene", scene, "--trajectory", out});
  EXPECT_EQ(v["valid"], true) << v.dump(2);
  ASSERT_TRUE(v.contains("warnings")) << v.dump(2);
  ASSERT_EQ(v["warnings"].size(), 1u);
  EXPECT_NE(v["warnings"][0].get<std::string>().find("three_tube.yaml: the file differs"),
            std::string::npos)
      << v.dump(2);
  // Checked against another scene: a copy of the scene under another name is no difference; a
  // robot file of other contents is named with both paths; a mesh entry the recorded scene had
  // not is named too. The edited robot file stays a warning of its own.
  const std::string copy = (dir_ / "airways" / "copy.yaml").string();
  fs::copy_file(scene, copy);
  v = runJson({"validate", "--scene", copy, "--trajectory", out});
  ASSERT_EQ(v["warnings"].size(), 1u) << v.dump(2);
  EXPECT_NE(v["warnings"][0].get<std::string>().find("three_tube.yaml: the file differs"),
            std::string::npos)
      << v.dump(2);
  fs::copy_file(dir_ / "robots" / "three_tube.yaml", dir_ / "robots" / "other.yaml");
  { std::ofstream(dir_ / "robots" / "other.yaml", std::ios::app) << "# another\n"; }
  const std::string other =
      write("airways/other.yaml",
            "length_unit: mm\n"
            "robot: ../robots/other.yaml\n"
            "base_pose: {position: [0, 0, 10], rotation_rpy_deg: [0, 0, 0]}\n"
            "environment:\n"
            "  - {type: mesh, file: tortuous_tube.stl, role: lumen}\n"
            "  - {type: box, size: [1, 1, 1], pose: {position: [0, 0, 500]},\n"
            "     role: obstacle}\n"
            "  - {type: mesh, file: tortuous_tube.stl, role: obstacle,\n"
            "     transform: {position: [0, 0, 900]}}\n")
          .string();
  v = runJson({"validate", "--scene", other, "--trajectory", out});
  EXPECT_EQ(v["valid"], true) << v.dump(2);
  const std::string other_robot = fs::weakly_canonical(dir_ / "robots" / "other.yaml").string();
  const std::string recorded_robot = p["files"][1]["path"].get<std::string>();
  ASSERT_EQ(v["warnings"].size(), 3u) << v.dump(2);
  EXPECT_EQ(v["warnings"][0].get<std::string>().rfind(
                "scene: checked against " + fs::weakly_canonical(other).string(), 0),
            0u)
      << v.dump(2);
  EXPECT_EQ(v["warnings"][1].get<std::string>().rfind(
                "robot: checked against " + other_robot + " (sha256 ", 0),
            0u)
      << v.dump(2);
  EXPECT_NE(v["warnings"][1].get<std::string>().find("planned with " + recorded_robot),
            std::string::npos)
      << v.dump(2);
  EXPECT_NE(v["warnings"][2].get<std::string>().find(
                "environment[2] " +
                fs::weakly_canonical(dir_ / "airways" / "tortuous_tube.stl").string() +
                ": in the scene checked against, not in the one planned with"),
            std::string::npos)
      << v.dump(2);
  // export and view of the trajectory in that scene warn the same way.
  for (const auto& [command, file] :
       {std::pair<std::string, std::string>{"export", "end.stl"}, {"view", "end.html"}}) {
    const json e =
        runJson({command, "--scene", other, "--trajectory", out, "--out", (dir_ / file).string()});
    EXPECT_EQ(e["warnings"], v["warnings"]) << command << ": " << e.dump(2);
  }
  // The recorded target moved 2 mm: target_missed at the last waypoint.
  json moved = f;
  moved["plan"]["target"]["position_m"][2] = 0.024;
  const std::string moved_file = write("moved.json", moved.dump()).string();
  v = runJson({"validate", "--scene", scene, "--trajectory", moved_file}, kInvalid);
  EXPECT_EQ(v["status"], "target_missed") << v.dump(2);
  EXPECT_EQ(v["waypoint"], f["waypoints"].size() - 1);
  EXPECT_NE(v["message"].get<std::string>().find("mm from the recorded target, beyond its "
                                                 "tolerance of 0.5 mm"),
            std::string::npos)
      << v.dump(2);
}

TEST_F(CliPlan, IterationsMakeThePlanDeterministic) {
  const std::string a = (dir_ / "a.json").string(), b = (dir_ / "b.json").string();
  const auto args = [&](const std::string& out, const std::string& planner) {
    return std::vector<std::string>{"plan",   "--scene",      kScene,  "--target",
                                    "0,0,22", "--planner",    planner, "--seed",
                                    "3",      "--iterations", "3000",  "--goal-attempts",
                                    "30",     "--out",        out,     "--no-simplify"};
  };
  for (const std::string planner : {"rrtconnect", "kpiece", "stride"}) {
    ASSERT_EQ(runJson(args(a, planner)).value("status", ""), "solved") << planner;
    ASSERT_EQ(runJson(args(b, planner)).value("status", ""), "solved") << planner;
    EXPECT_EQ(json::parse(readWholeFile(a))["waypoints"],
              json::parse(readWholeFile(b))["waypoints"])
        << planner;
  }
  ASSERT_EQ(runJson(args(a, "rrtconnect")).value("status", ""), "solved");
  const json fa = json::parse(readWholeFile(a));
  EXPECT_EQ(fa["plan"]["max_iterations"], 3000);
  EXPECT_EQ(fa["plan"]["goal_attempts"], 30);
  EXPECT_EQ(fa["plan"]["time_s"], 3600.0);  // the safety net's default
  // --goal-attempts belongs to the deterministic mode; counts are checked.
  EXPECT_EQ(
      run({"plan", "--scene", kScene, "--target", "0,0,22", "--goal-attempts", "3", "--out", a})
          .code,
      kUsage);
  const auto bad =
      run({"plan", "--scene", kScene, "--target", "0,0,22", "--iterations", "0", "--out", a});
  EXPECT_EQ(bad.code, kUsage);
  EXPECT_NE(bad.err.find("--iterations"), std::string::npos) << bad.err;
}

TEST_F(CliPlan, KpieceRepeatsItselfInTheDeterministicMode) {
  // kpiece also draws from a generator OMPL keeps to itself (its grid's), seeded from the clock
  // unless plan sets OMPL's seed first: in this deep synthetic task, one of three runs took
  // another path before it did.
  const std::string src = CANNULA_SOURCE_DIR;
  const std::string scene = (dir_ / "deep.yaml").string();
  {
    std::ofstream f(scene);
    f << "length_unit: mm\nrobot: " << src << "/environments/robots/bronchial.yaml\n"
      << "base_pose:\n  matrix:\n"
      << "    - [0.9063077878754368, 0.0, -0.4226182599419152, -13.777355]\n"
      << "    - [0.0, 1.0, 0.0, 0.0]\n"
      << "    - [0.4226182599419152, 0.0, 0.9063077878754368, 149.545634]\n"
      << "    - [0.0, 0.0, 0.0, 1.0]\n"
      << "environment:\n  - {type: mesh, file: " << src
      << "/environments/airways/bronchial_tree.stl, length_unit: mm, role: lumen}\n";
  }
  json first;
  for (int k = 0; k < 4; ++k) {
    const std::string out = (dir_ / ("k" + std::to_string(k) + ".json")).string();
    ASSERT_EQ(runJson({"plan", "--scene", scene, "--target=-26.154,-11.51,181.182", "--planner",
                       "kpiece", "--seed", "1", "--iterations", "3000", "--goal-attempts", "30",
                       "--no-simplify", "--out", out})
                  .value("status", ""),
              "solved");
    const json w = json::parse(readWholeFile(out))["waypoints"];
    if (k == 0)
      first = w;
    else
      EXPECT_EQ(w, first) << "run " << k;
  }
}

TEST_F(CliPlan, ExportWritesTheTubesOfATrajectorysState) {
  const std::string traj = (dir_ / "traj.json").string();
  // Deterministic, so that a loaded machine cannot make the plan fail.
  const json planned = runJson(
      {"plan", "--scene", kScene, "--target", "0,0,22", "--iterations", "5000", "--out", traj});
  ASSERT_EQ(planned.value("status", ""), "solved") << planned.dump(2);
  const json f = json::parse(readWholeFile(traj));
  const double duration = f["summary"]["duration_s"].get<double>();
  const std::string stl = (dir_ / "robot.stl").string();
  const json e = runJson({"export", "--scene", kScene, "--trajectory", traj, "--time",
                          json(duration).dump(), "--out", stl});
  ASSERT_EQ(e["status"], "ok") << e.dump(2);
  // The last waypoint's joints, in mm and degrees.
  const json& last = f["waypoints"].back();
  for (int i = 0; i < 3; ++i)
    EXPECT_NEAR(e["translation"][i].get<double>(), 1e3 * last["translation_m"][i].get<double>(),
                1e-9);
  // Binary STL: an 80-byte header, the triangle count, 50 bytes per triangle; every tube out of
  // the base is in it.
  const std::string bytes = readWholeFile(stl);
  ASSERT_GE(bytes.size(), 84u);
  std::uint32_t count = 0;
  std::memcpy(&count, bytes.data() + 80, 4);
  std::size_t triangles = 0;
  for (const json& t : e["tubes"]) triangles += t["triangles"].get<std::size_t>();
  EXPECT_EQ(count, triangles);
  EXPECT_EQ(bytes.size(), 84u + 50u * count);
  EXPECT_EQ(e["tubes"].size(), 3u);
  // A time past the end, an unknown format, a missing folder: refused, nothing written.
  for (const std::vector<std::string>& bad :
       {std::vector<std::string>{"--trajectory", traj, "--time", "1e6", "--out",
                                 (dir_ / "a.stl").string()},
        std::vector<std::string>{"--translation", "-100,-180,-250", "--rotation", "0,0,0", "--out",
                                 (dir_ / "a.vtk").string()},
        std::vector<std::string>{"--translation", "-100,-180,-250", "--rotation", "0,0,0", "--out",
                                 (dir_ / "no" / "a.glb").string()}}) {
    std::vector<std::string> args = {"export", "--scene", kScene};
    args.insert(args.end(), bad.begin(), bad.end());
    const auto r = run(args);
    EXPECT_EQ(r.code, kUsage) << r.err;
    EXPECT_FALSE(fs::exists(bad.back())) << bad.back();
  }
  // The trajectory's start is fully retracted: nothing to draw, said of --time, not of --out.
  const std::string start = (dir_ / "start.stl").string();
  const auto r0 =
      run({"export", "--scene", kScene, "--trajectory", traj, "--time", "0", "--out", start});
  EXPECT_EQ(r0.code, kUsage) << r0.err;
  EXPECT_NE(r0.err.find("--time 0 s: no tube is out of the base"), std::string::npos) << r0.err;
  EXPECT_EQ(r0.err.find(start), std::string::npos) << r0.err;
  EXPECT_FALSE(fs::exists(start));
  // A trajectory of another robot is refused, not drawn with this one's tubes.
  json other = f;
  other["robot"] = "another-robot";
  const std::string other_file = write("other.json", other.dump()).string();
  const auto o = run({"export", "--scene", kScene, "--trajectory", other_file, "--out",
                      (dir_ / "o.stl").string()});
  EXPECT_EQ(o.code, kUsage);
  EXPECT_NE(o.err.find("robot: expected 'three-tube'"), std::string::npos) << o.err;
  // Sizes are refused in the scene's unit before the mesh is made: too many rings, or too many
  // vertices once --segments multiplies them.
  const std::string big = (dir_ / "big.stl").string();
  for (const auto& [extra, what] :
       {std::pair{std::vector<std::string>{"--spacing", "0.00001"}, "rings, more than the limit"},
        std::pair{std::vector<std::string>{"--spacing", "0.02", "--segments", "1024"},
                  "mesh vertices, more than the limit"}}) {
    std::vector<std::string> args = {"export",        "--scene",        kScene,
                                     "--translation", "-100,-180,-250", "--rotation",
                                     "0,0,0",         "--out",          big};
    args.insert(args.end(), extra.begin(), extra.end());
    const auto r = run(args);
    EXPECT_EQ(r.code, kUsage) << r.err;
    EXPECT_NE(r.err.find("--spacing " + extra[1] + " mm: gives "), std::string::npos) << r.err;
    EXPECT_NE(r.err.find(what), std::string::npos) << r.err;
    EXPECT_FALSE(fs::exists(big));
  }
}

// An output path that names an input (the scene, its mesh, its robot, the trajectory read) or
// another output is refused before any work, whatever its spelling, and every file is left as
// it was; so is an output folder that takes no new file, even when the other output could be
// written (both files or neither).
TEST_F(CliPlan, AnOutputThatIsAnInputIsRefusedAndNothingIsLost) {
  const fs::path airways = dir_ / "airways", robots = dir_ / "robots";
  fs::create_directories(airways);
  fs::create_directories(robots);
  const std::string src = std::string(CANNULA_SOURCE_DIR) + "/environments/";
  fs::copy_file(src + "airways/tortuous_tube.yaml", airways / "tortuous_tube.yaml");
  fs::copy_file(src + "airways/tortuous_tube.stl", airways / "tortuous_tube.stl");
  fs::copy_file(src + "robots/three_tube.yaml", robots / "three_tube.yaml");
  fs::copy_file(src + "robots/seed_prototype.yaml", robots / "seed_prototype.yaml");
  const std::string scene = (airways / "tortuous_tube.yaml").string();
  const std::vector<fs::path> inputs = {airways / "tortuous_tube.yaml",
                                        airways / "tortuous_tube.stl", robots / "three_tube.yaml",
                                        robots / "seed_prototype.yaml"};
  std::vector<std::string> before;
  for (const fs::path& f : inputs) before.push_back(readWholeFile(f.string()));
  const auto unchanged = [&] {
    for (std::size_t k = 0; k < inputs.size(); ++k)
      EXPECT_EQ(readWholeFile(inputs[k].string()), before[k]) << inputs[k];
  };

  const std::string traj = (dir_ / "traj.json").string();
  const std::vector<std::string> plan = {"plan",   "--scene",      scene, "--target",
                                         "0,0,22", "--iterations", "5000"};
  const auto with = [](std::vector<std::string> a, const std::vector<std::string>& more) {
    a.insert(a.end(), more.begin(), more.end());
    return a;
  };
  for (const std::vector<std::string>& outs :
       {std::vector<std::string>{"--out", scene},
        std::vector<std::string>{"--out", (airways / ".." / "robots" / "three_tube.yaml").string()},
        std::vector<std::string>{"--out", traj, "--csv", (dir_ / "." / "traj.json").string()}}) {
    const auto r = run(with(plan, outs));
    EXPECT_EQ(r.code, kUsage) << r.err;
    EXPECT_NE(r.err.find("may not"), std::string::npos) << r.err;
    unchanged();
    EXPECT_FALSE(fs::exists(traj));
  }
  // A folder that takes no file (/proc), beside an existing JSON: neither is written.
  const std::string keep = write("keep.json", "old").string();
  const auto p = run(with(plan, {"--out", keep, "--csv", "/proc/keep.csv"}));
  EXPECT_EQ(p.code, kUsage) << p.err;
  EXPECT_NE(p.err.find("--csv: cannot write into the directory '/proc'"), std::string::npos)
      << p.err;
  EXPECT_EQ(readWholeFile(keep), "old");

  ASSERT_EQ(runJson(with(plan, {"--out", traj})).value("status", ""), "solved");
  const auto e = run({"export", "--scene", scene, "--trajectory", traj, "--out",
                      (airways / "tortuous_tube.stl").string()});
  EXPECT_EQ(e.code, kUsage) << e.err;
  EXPECT_NE(e.err.find("environment[0]"), std::string::npos) << e.err;
  const std::string traj_bytes = readWholeFile(traj);
  const auto t = run({"export", "--scene", scene, "--trajectory", traj, "--out", traj});
  EXPECT_EQ(t.code, kUsage) << t.err;
  EXPECT_EQ(readWholeFile(traj), traj_bytes);
  const auto l = run({"landscape", "--robot", (robots / "seed_prototype.yaml").string(),
                      "--translation", "0,0", "--rotation", "0,0", "--grid", "5", "--out",
                      (robots / "seed_prototype.yaml").string()});
  EXPECT_EQ(l.code, kUsage) << l.err;
  unchanged();
}

// Without --time, export draws the trajectory's end (the robot deployed): a planned
// trajectory starts fully retracted, where there is no surface to write.
TEST_F(CliPlan, ExportDrawsTheTrajectorysEndByDefault) {
  const std::string traj = (dir_ / "traj.json").string();
  ASSERT_EQ(runJson({"plan", "--scene", kScene, "--target", "0,0,22", "--iterations", "5000",
                     "--out", traj})
                .value("status", ""),
            "solved");
  const json f = json::parse(readWholeFile(traj));
  const json e = runJson(
      {"export", "--scene", kScene, "--trajectory", traj, "--out", (dir_ / "robot.stl").string()});
  ASSERT_EQ(e.value("status", ""), "ok") << e.dump(2);
  EXPECT_EQ(e["time_s"].get<double>(), f["summary"]["duration_s"].get<double>());
  const json& last = f["waypoints"].back();
  for (int i = 0; i < 3; ++i)
    EXPECT_NEAR(e["translation"][i].get<double>(), 1e3 * last["translation_m"][i].get<double>(),
                1e-9);
}

// A scene given by a relative path: the record names its files absolutely, so validating from
// another working directory finds them unchanged (it warned "cannot be read now").
TEST_F(CliPlan, ARecordMadeWithRelativePathsValidatesFromAnyFolder) {
  const fs::path airways = fs::path(CANNULA_SOURCE_DIR) / "environments" / "airways";
  fs::create_directories(dir_ / "work" / "airways");
  fs::create_directories(dir_ / "work" / "robots");
  fs::create_directories(dir_ / "elsewhere");
  fs::copy_file(airways / "tortuous_tube.yaml", dir_ / "work" / "airways" / "tortuous_tube.yaml");
  fs::copy_file(airways / "tortuous_tube.stl", dir_ / "work" / "airways" / "tortuous_tube.stl");
  fs::copy_file(airways / ".." / "robots" / "three_tube.yaml",
                dir_ / "work" / "robots" / "three_tube.yaml");
  const auto in = [&](const fs::path& folder, const std::string& args) {
    const std::string command = "cd " + cannula::test::shellQuote(folder.string()) + " && " +
                                cannula::test::shellQuote(CANNULA_CLI) + " " + args + " 2>&1";
    std::string output;
    FILE* pipe = ::popen(command.c_str(), "r");
    char buffer[512];
    while (pipe != nullptr && std::fgets(buffer, sizeof buffer, pipe) != nullptr) output += buffer;
    const int status = pipe != nullptr ? ::pclose(pipe) : -1;
    return std::pair{WIFEXITED(status) ? WEXITSTATUS(status) : -1, output};
  };
  const auto [plan_code, plan_out] =
      in(dir_ / "work",
         "plan --scene airways/tortuous_tube.yaml --target 0,0,22 --iterations "
         "5000 --out traj.json --quiet");
  ASSERT_EQ(plan_code, 0) << plan_out;
  const json f = json::parse(readWholeFile((dir_ / "work" / "traj.json").string()));
  for (const json& file : f["plan"]["files"])
    EXPECT_TRUE(fs::path(file["path"].get<std::string>()).is_absolute()) << file.dump();
  const auto [code, out] = in(dir_ / "elsewhere",
                              "validate --scene ../work/airways/tortuous_tube.yaml --trajectory "
                              "../work/traj.json");
  EXPECT_EQ(code, 0) << out;
  EXPECT_EQ(out.find("cannot be read"), std::string::npos) << out;
  EXPECT_EQ(out.find("warning"), std::string::npos) << out;
}

// In a scene that declares no obstacles, plan and validate say so, as check does, instead of
// "min clearance inf mm".
TEST_F(CliPlan, ASceneWithoutObstaclesSaysSoInsteadOfAnInfiniteClearance) {
  const std::string scene =
      write("empty.yaml", "length_unit: mm\nrobot: " + std::string(CANNULA_SOURCE_DIR) +
                              "/environments/robots/three_tube.yaml\n"
                              "base_pose: {position: [0, 0, 10], rotation_rpy_deg: [0, 0, 0]}\n"
                              "environment: []\n")
          .string();
  const std::string traj = (dir_ / "traj.json").string();
  const auto p = run({"plan", "--scene", scene, "--target", "0,0,22", "--iterations", "3000",
                      "--out", traj, "--quiet"});
  ASSERT_EQ(p.code, 0) << p.err;
  EXPECT_NE(p.out.find("no obstacles in the scene"), std::string::npos) << p.out;
  EXPECT_EQ(p.out.find("inf"), std::string::npos) << p.out;
  const auto v = run({"validate", "--scene", scene, "--trajectory", traj});
  ASSERT_EQ(v.code, 0) << v.err;
  EXPECT_NE(v.out.find("no obstacles in the scene"), std::string::npos) << v.out;
  EXPECT_EQ(v.out.find("inf"), std::string::npos) << v.out;
}

TEST_F(CliPlan, ATargetFarBeyondTheAirwayGetsItsDistanceNotInfinity) {
  // So far that the squared distance overflows a double: the distance is still finite and
  // right (to the lumen's extent, nothing at this scale), and the text says it with an exponent.
  const std::string out = (dir_ / "traj.json").string();
  const json s = runJson(
      {"plan", "--scene", kScene, "--target=1e300,1e300,-1e300", "--time", "1", "--out", out},
      kUnreachable);
  ASSERT_TRUE(s["failure"].is_object()) << s.dump(2);
  EXPECT_EQ(s["failure"]["reason"], "target_outside_lumen") << s.dump(2);
  const double d = s["failure"]["target_wall_distance_m"].get<double>();
  EXPECT_NEAR(d / (std::sqrt(3.0) * 1e297), 1.0, 1e-12) << d;
  const auto t =
      run({"plan", "--scene", kScene, "--target=1e300,0,0", "--time", "1", "--out", out});
  EXPECT_EQ(t.code, kUnreachable);
  EXPECT_NE(t.err.find("the target lies 1e+300 mm outside the lumen"), std::string::npos) << t.err;
  EXPECT_EQ(t.err.find("inf"), std::string::npos) << t.err;
  EXPECT_FALSE(fs::exists(out));
}

TEST_F(CliPlan, UnreachableTargetExitsWithItsCodeAndWritesNothing) {
  const std::string out = (dir_ / "traj.json").string();
  const json s =
      runJson({"plan", "--scene", kScene, "--target", "500,500,500", "--time", "1", "--out", out},
              kUnreachable);
  EXPECT_EQ(s["status"], "unreachable") << s.dump(2);
  EXPECT_EQ(s["failure"]["reason"], "target_outside_lumen") << s.dump(2);
  EXPECT_TRUE(s["files"]["json"].is_null());
  EXPECT_FALSE(fs::exists(out));
  for (const auto& e : fs::directory_iterator(dir_)) {
    EXPECT_EQ(e.path().filename().string().find("traj"), std::string::npos) << e.path();
  }
}

// A goal search with no time left finds no goal, while the diagnosis (200 IK queries in the
// deterministic mode) finds valid ones: the target is reachable and the time ran out, so the
// status is no_path (exit 7), not unreachable (exit 6); its message speaks the scene's unit.
TEST_F(CliPlan, AGoalSearchOutOfTimeIsNoPathNotUnreachable) {
  const std::string airways = std::string(CANNULA_SOURCE_DIR) + "/environments/airways/";
  const std::string out = (dir_ / "traj.json").string();
  const json mm = runJson(
      {"plan", "--scene", airways + "bronchial_tree_bronchial.yaml",
       "--target=-23.546,-4.941,170.494", "--iterations", "100", "--time", "1e-6", "--out", out},
      kNoPath);
  EXPECT_EQ(mm["status"], "no_path") << mm.dump(2);
  EXPECT_EQ(mm["failure"]["reason"], "no_path_in_time");
  EXPECT_GT(mm["failure"]["valid_goals"].get<int>(), 0);
  EXPECT_NE(mm["message"].get<std::string>().find("within 1 mm ("), std::string::npos) << mm;
  EXPECT_FALSE(fs::exists(out));
  // The same scene in cm.
  const fs::path cm = write("tree_cm.yaml", "length_unit: cm\nrobot: " + airways +
                                                "../robots/bronchial.yaml\nbase_pose:\n"
                                                "  matrix:\n"
                                                "    - [0.906307788, 0, -0.42261826, -1.3777355]\n"
                                                "    - [0, 1, 0, 0]\n"
                                                "    - [0.42261826, 0, 0.906307788, 14.9545634]\n"
                                                "    - [0, 0, 0, 1]\nenvironment:\n"
                                                "  - {type: mesh, file: " +
                                                airways +
                                                "bronchial_tree.stl, length_unit: mm, role: "
                                                "lumen}\n");
  const json c = runJson({"plan", "--scene", cm.string(), "--target=-2.3546,-0.4941,17.0494",
                          "--iterations", "100", "--time", "1e-6", "--out", out},
                         kNoPath);
  EXPECT_NE(c["message"].get<std::string>().find("within 0.1 cm ("), std::string::npos) << c;
}

/// An ASCII STL of the box [-10, 10] x [-10, 10] x [-10, 190] (mm), outward normals.
std::string boxLumenStl() {
  const double lo[3] = {-10, -10, -10}, hi[3] = {10, 10, 190};
  const auto v = [&](int i) {
    return std::to_string(i & 1 ? hi[0] : lo[0]) + " " + std::to_string(i & 2 ? hi[1] : lo[1]) +
           " " + std::to_string(i & 4 ? hi[2] : lo[2]);
  };
  // Each face as a quad of corner indices (bit 0: x, bit 1: y, bit 2: z), counter-clockwise
  // seen from outside.
  const int quads[6][4] = {{0, 2, 3, 1}, {4, 5, 7, 6}, {0, 1, 5, 4},
                           {2, 6, 7, 3}, {0, 4, 6, 2}, {1, 3, 7, 5}};
  std::string out = "solid lumen\n";
  for (const auto& q : quads)
    for (const auto& t :
         {std::array<int, 3>{q[0], q[1], q[2]}, std::array<int, 3>{q[0], q[2], q[3]}})
      out += "facet normal 0 0 0\nouter loop\nvertex " + v(t[0]) + "\nvertex " + v(t[1]) +
             "\nvertex " + v(t[2]) + "\nendloop\nendfacet\n";
  return out + "endsolid lumen\n";
}

TEST_F(CliPlan, AFailedPlanSaysWhyInTextAndJson) {
  write("lumen.stl", boxLumenStl());
  const std::string scene =
      write("box.yaml", "length_unit: mm\nrobot: " + std::string(CANNULA_SOURCE_DIR) +
                            "/environments/robots/bronchial.yaml\nbase_pose: {position: [0, 0, 0],"
                            " rotation_rpy_deg: [0, 0, 0]}\nenvironment:\n  - {type: mesh, file: "
                            "lumen.stl, length_unit: mm, role: lumen}\n")
          .string();
  const std::string out = (dir_ / "traj.json").string();
  // 3 mm beyond the wall x = 10 mm: its distance to the box is 3 mm.
  const json s =
      runJson({"plan", "--scene", scene, "--target", "13,0,50", "--out", out}, kUnreachable);
  EXPECT_EQ(s["status"], "unreachable") << s.dump(2);
  ASSERT_TRUE(s["failure"].is_object()) << s.dump(2);
  const json& f = s["failure"];
  EXPECT_EQ(f["reason"], "target_outside_lumen");
  EXPECT_NEAR(f["target_wall_distance_m"].get<double>(), 3e-3, 1e-9);
  EXPECT_EQ(f["target_inside"], false);
  EXPECT_NE(f["explanation"].get<std::string>().find("3 mm outside the lumen"), std::string::npos)
      << f.dump(2);
  for (const char* key : {"closest_tip_m", "closest_tip_distance_m", "min_penetration_m",
                          "penetration_arc_length_m", "penetration_tube", "penetration_point_m"})
    EXPECT_TRUE(f[key].is_null()) << key;
  EXPECT_EQ(f["ik_queries"], 0);
  // Deployments are diagnosed only when the planner ran out of time.
  ASSERT_TRUE(f["deployments"].is_array()) << f.dump(2);
  EXPECT_TRUE(f["deployments"].empty());
  EXPECT_FALSE(fs::exists(out));
  // Text: the reason and the explanation on stderr, the same exit code.
  const auto t = run({"plan", "--scene", scene, "--target", "13,0,50", "--out", out});
  EXPECT_EQ(t.code, kUnreachable);
  EXPECT_NE(t.err.find("why: target_outside_lumen: the target lies 3 mm outside the lumen"),
            std::string::npos)
      << t.err;

  // 0.1 mm inside the same wall, with a 0.1 mm tolerance: in the lumen, but no tip within the
  // tolerance can keep the inner tube's radius plus the 0.2 mm clearance from the wall. A
  // reason of its own, the side in the JSON.
  const json n = runJson(
      {"plan", "--scene", scene, "--target", "9.9,0,50", "--tolerance", "0.1", "--out", out},
      kUnreachable);
  ASSERT_TRUE(n["failure"].is_object()) << n.dump(2);
  EXPECT_EQ(n["failure"]["reason"], "target_near_wall") << n.dump(2);
  EXPECT_EQ(n["failure"]["target_inside"], true);
  EXPECT_NEAR(n["failure"]["target_wall_distance_m"].get<double>(), 0.1e-3, 1e-9);
  EXPECT_EQ(n["failure"]["ik_queries"], 0);
  EXPECT_FALSE(fs::exists(out));

  // Beyond the robot's 100 mm on the axis (inside the lumen): out of reach, with the closest
  // tip at least 150 - 100 mm from the target.
  const json r =
      runJson({"plan", "--scene", scene, "--target", "0,0,150", "--time", "0.5", "--out", out},
              kUnreachable);
  const json& g = r["failure"];
  EXPECT_EQ(g["reason"], "out_of_reach") << r.dump(2);
  EXPECT_GE(g["closest_tip_distance_m"].get<double>(), 0.05 - 1e-9);
  ASSERT_TRUE(g["closest_tip_m"].is_array());
  EXPECT_EQ(g["closest_tip_m"].size(), 3u);
  EXPECT_GT(g["ik_queries"].get<int>(), 0);
  EXPECT_TRUE(g["target_inside"].is_null());
}

TEST_F(CliPlan, TheFailureNamesTheTouchingTubeAsItsTextDoes) {
  // A solid box 8-12 mm past the base (z 18-22 mm). The first start ends the outer tube at
  // z = 15 mm and runs the middle one through the box; the second ends the outer tube inside
  // it. The explanation and the JSON name the same tube, by its 1-based number and its name.
  const fs::path scene =
      write("box.yaml", "length_unit: mm\nrobot: " + std::string(CANNULA_SOURCE_DIR) +
                            "/environments/robots/three_tube.yaml\n"
                            "base_pose: {position: [0, 0, 10]}\nenvironment:\n"
                            "  - {type: box, size: [10, 10, 4], pose: {position: [0, 0, "
                            "20]}, role: obstacle}\n");
  const std::string out = (dir_ / "traj.json").string();
  std::vector<int> tubes;
  for (const char* start : {"-155,-220,-290", "-140,-220,-290"}) {
    const json s = runJson({"plan", "--scene", scene.string(), "--target", "0,0,60",
                            "--start-translation", start, "--out", out},
                           5);
    const json& f = s["failure"];
    ASSERT_EQ(f["reason"], "start_invalid") << s.dump(2);
    ASSERT_TRUE(f["penetration_tube"].is_number_integer()) << f.dump(2);
    const int tube = f["penetration_tube"].get<int>();
    const char* names[] = {"outer", "middle", "inner"};
    ASSERT_GE(tube, 1);
    ASSERT_LE(tube, 3);
    EXPECT_EQ(f["penetration_tube_name"], names[tube - 1]);
    const std::string phrase =
        "tube " + std::to_string(tube) + " (" + f["penetration_tube_name"].get<std::string>() + ")";
    EXPECT_NE(f["explanation"].get<std::string>().find(phrase), std::string::npos) << f.dump(2);
    tubes.push_back(tube);
  }
  EXPECT_EQ(tubes, (std::vector<int>{2, 1}));
}

TEST_F(CliPlan, BadInputIsAUsageErrorAndWritesNothing) {
  const std::string out = (dir_ / "traj.json").string();
  auto r = run(
      {"plan", "--scene", (dir_ / "missing.yaml").string(), "--target", "0,0,22", "--out", out});
  EXPECT_EQ(r.code, kUsage);
  EXPECT_NE(r.err.find("missing.yaml"), std::string::npos) << r.err;
  EXPECT_FALSE(fs::exists(out));
  r = run({"plan", "--scene", kScene, "--target", "0,0", "--out", out});
  EXPECT_EQ(r.code, kUsage);
  EXPECT_NE(r.err.find("--target"), std::string::npos) << r.err;
  r = run({"plan", "--scene", kScene, "--target", "0,0,22", "--planner", "nope", "--out", out});
  EXPECT_EQ(r.code, kUsage);
  EXPECT_NE(r.err.find("--planner: expected one of rrtconnect, "), std::string::npos) << r.err;
  // The planner's name is checked before the scene loads: a bad name with a missing scene is
  // refused for the name (no mesh is read for a query that cannot run).
  r = run({"plan", "--scene", (dir_ / "missing.yaml").string(), "--target", "0,0,22", "--planner",
           "nope", "--out", out});
  EXPECT_EQ(r.code, kUsage);
  EXPECT_NE(r.err.find("--planner"), std::string::npos) << r.err;
  EXPECT_EQ(r.err.find("missing.yaml"), std::string::npos) << r.err;
  r = run({"plan", "--scene", kScene, "--target", "0,0,22", "--out",
           (dir_ / "no_such_dir" / "t.json").string()});
  EXPECT_EQ(r.code, kUsage);
  EXPECT_FALSE(fs::exists(out));
  // A file name longer than the folder takes: refused before the planning, which it used to
  // run to the end and then fail to write.
  r = run({"plan", "--scene", kScene, "--target", "0,0,22", "--out",
           (dir_ / (std::string(300, 't') + ".json")).string()});
  EXPECT_EQ(r.code, kUsage);
  EXPECT_NE(r.err.find("--out: the file name"), std::string::npos) << r.err;
  EXPECT_EQ(r.err.find("plan: sampling"), std::string::npos) << "planned first: " << r.err;
  // With --json the refusal is also one JSON object on stdout (every outcome is), as is a
  // parse error of the command line itself.
  r = run({"plan", "--scene", (dir_ / "missing.yaml").string(), "--target", "0,0,22", "--out", out,
           "--json"});
  EXPECT_EQ(r.code, kUsage);
  ASSERT_TRUE(nlohmann::json::accept(r.out)) << r.out;
  EXPECT_EQ(nlohmann::json::parse(r.out)["status"], "invalid_input");
  EXPECT_NE(nlohmann::json::parse(r.out)["message"].get<std::string>().find("missing.yaml"),
            std::string::npos);
  r = run({"plan", "--scene", kScene, "--json"});  // --target and --out missing
  EXPECT_EQ(r.code, kUsage);
  ASSERT_TRUE(nlohmann::json::accept(r.out)) << r.out;
  EXPECT_EQ(nlohmann::json::parse(r.out)["command"], "plan");
  // validate: a malformed or missing file is a usage error.
  const fs::path junk = write("junk.json", "{\"format\": \"cannula-trajectory\"}");
  r = run({"validate", "--scene", kScene, "--trajectory", junk.string()});
  EXPECT_EQ(r.code, kUsage);
  EXPECT_NE(r.err.find("junk.json"), std::string::npos) << r.err;
  r = run({"validate", "--scene", kScene, "--trajectory", (dir_ / "none.json").string()});
  EXPECT_EQ(r.code, kUsage);
}

}  // namespace

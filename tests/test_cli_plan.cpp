// `cannula plan` and `cannula validate` end to end.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <nlohmann/json.hpp>
#include <string>

#include "cli_runner.hpp"

namespace {

using cannula::test::CliTest;
using cannula::test::readWholeFile;
using json = nlohmann::json;
namespace fs = std::filesystem;

const std::string kScene =
    std::string(CANNULA_SOURCE_DIR) + "/environments/airways/tortuous_tube.yaml";

// Exit codes (src/cli/commands.hpp).
constexpr int kUsage = 2, kUnreachable = 6, kInvalid = 8;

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

TEST_F(CliPlan, UnreachableTargetExitsWithItsCodeAndWritesNothing) {
  const std::string out = (dir_ / "traj.json").string();
  const json s =
      runJson({"plan", "--scene", kScene, "--target", "500,500,500", "--time", "1", "--out", out},
              kUnreachable);
  EXPECT_EQ(s["status"], "unreachable") << s.dump(2);
  EXPECT_TRUE(s["files"]["json"].is_null());
  EXPECT_FALSE(fs::exists(out));
  for (const auto& e : fs::directory_iterator(dir_)) {
    EXPECT_EQ(e.path().filename().string().find("traj"), std::string::npos) << e.path();
  }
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
  r = run({"plan", "--scene", kScene, "--target", "0,0,22", "--out",
           (dir_ / "no_such_dir" / "t.json").string()});
  EXPECT_EQ(r.code, kUsage);
  EXPECT_FALSE(fs::exists(out));
  // validate: a malformed or missing file is a usage error.
  const fs::path junk = write("junk.json", "{\"format\": \"cannula-trajectory\"}");
  r = run({"validate", "--scene", kScene, "--trajectory", junk.string()});
  EXPECT_EQ(r.code, kUsage);
  EXPECT_NE(r.err.find("junk.json"), std::string::npos) << r.err;
  r = run({"validate", "--scene", kScene, "--trajectory", (dir_ / "none.json").string()});
  EXPECT_EQ(r.code, kUsage);
}

}  // namespace

// `cannula tasks` end to end on reduced copies of the shipped synthetic task file: the summary
// files agree with each other and with the trajectories, `cannula validate` accepts every
// trajectory with the scene file written beside it, refused input writes nothing, and SIGINT
// ends the run with the finished tasks written.
#include <fcntl.h>
#include <gtest/gtest.h>
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <filesystem>
#include <nlohmann/json.hpp>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

#include "cli_runner.hpp"

namespace {

using cannula::test::CliTest;
using cannula::test::readWholeFile;
using json = nlohmann::json;
namespace fs = std::filesystem;
using Clock = std::chrono::steady_clock;

const std::string kAirways = std::string(CANNULA_SOURCE_DIR) + "/environments/airways";
const std::string kRobot = std::string(CANNULA_SOURCE_DIR) + "/environments/robots/bronchial.yaml";

// Exit codes (src/cli/exit_codes.hpp).
constexpr int kOk = 0, kUsage = 2, kInterrupted = 10, kUnsolved = 12;

/// The cells of RFC 4180 CSV text, row by row (quoted cells may hold commas, quotes, newlines).
std::vector<std::vector<std::string>> parseQuotedCsv(const std::string& text) {
  std::vector<std::vector<std::string>> rows(1);
  std::string cell;
  bool quoted = false, any = false;
  for (std::size_t i = 0; i < text.size(); ++i) {
    const char c = text[i];
    if (quoted) {
      if (c == '"' && i + 1 < text.size() && text[i + 1] == '"') {
        cell += '"';
        ++i;
      } else if (c == '"') {
        quoted = false;
      } else {
        cell += c;
      }
    } else if (c == '"') {
      quoted = true;
    } else if (c == ',') {
      rows.back().push_back(cell);
      cell.clear();
    } else if (c == '\n') {
      rows.back().push_back(cell);
      cell.clear();
      rows.emplace_back();
    } else {
      cell += c;
    }
    any = true;
  }
  if (!any) return {};
  if (!cell.empty() || !rows.back().empty()) rows.back().push_back(cell);
  if (rows.back().empty()) rows.pop_back();
  return rows;
}

class CliTasks : public CliTest {
 protected:
  /// The shipped task file's tasks with these ids, in this order; a task given as "<id>@far"
  /// is that task with its target moved 0.5 m away (outside the lumen), "<id>@behind" with its
  /// target 40 mm behind the base (in the lumen, out of reach).
  fs::path taskFile(const std::vector<std::string>& ids, bool with_mesh = true) const {
    const json shipped = json::parse(readWholeFile(kAirways + "/bronchial_tree_tasks.json"));
    json doc = {{"units", "mm"}, {"tasks", json::array()}};
    if (with_mesh) doc["mesh"] = kAirways + "/bronchial_tree.stl";
    for (const std::string& wanted : ids) {
      const std::size_t at = wanted.find('@');
      const std::string id = wanted.substr(0, at);
      bool found = false;
      for (const json& t : shipped["tasks"]) {
        if (t["id"] != id) continue;
        json copy = t;
        if (at != std::string::npos && wanted.substr(at) == "@behind") {
          // 40 mm behind the base along its axis: inside the lumen (back up the airway), but
          // the tubes only extend forwards, so out of reach and not refused by the target check.
          copy["id"] = id + "_behind";
          json target = json::array();
          for (int r = 0; r < 3; ++r)
            target.push_back(t["base_pose"][r][3].get<double>() -
                             40.0 * t["base_pose"][r][2].get<double>());
          copy["target"] = target;
        } else if (at != std::string::npos) {
          copy["id"] = id + "_far";
          copy["target"] = {500.0, 500.0, 500.0};
        }
        doc["tasks"].push_back(copy);
        found = true;
      }
      EXPECT_TRUE(found) << id;
    }
    return write("tasks.json", doc.dump(1));
  }

  static std::vector<json> jsonLines(const std::string& text) {
    std::vector<json> rows;
    std::istringstream in(text);
    for (std::string line; std::getline(in, line);) rows.push_back(json::parse(line));
    return rows;
  }
};

const std::string kQuick = "tree_right_main_gen2_s2";  // solved in a fraction of a second

TEST_F(CliTasks, SummaryFilesAgreeAndValidateAcceptsEveryTrajectory) {
  const fs::path tasks = taskFile({kQuick, kQuick + "@far", "tree_left_main_gen2_s17"});
  const fs::path out = dir_ / "out";
  const json s = runJson({"tasks", "--tasks", tasks.string(), "--robot", kRobot, "--out-dir",
                          out.string(), "--time", "1", "--jobs", "2", "--seed", "3", "--quiet"},
                         kUnsolved);
  EXPECT_EQ(s.value("command", ""), "tasks");
  EXPECT_EQ(s.value("tasks", 0), 3);
  EXPECT_EQ(s.value("status", ""), "some_unsolved");

  const std::vector<json> lines = jsonLines(readWholeFile(out / "summary.jsonl"));
  const auto csv = parseQuotedCsv(readWholeFile(out / "summary.csv"));
  ASSERT_EQ(lines.size(), 3u);
  ASSERT_EQ(csv.size(), 4u);  // the header and one row per task
  const std::vector<std::string>& header = csv[0];
  for (const char* column :
       {"id", "status", "reason", "explanation", "plan_time_s", "min_clearance_mm", "min_margin",
        "target_error_mm", "goal_states", "trajectory", "scene", "seed"}) {
    EXPECT_NE(std::find(header.begin(), header.end(), column), header.end()) << column;
  }
  const std::vector<std::string> ids = {kQuick, kQuick + "_far", "tree_left_main_gen2_s17"};
  int solved = 0;
  for (std::size_t i = 0; i < 3; ++i) {
    const json& j = lines[i];
    const std::vector<std::string>& row = csv[i + 1];
    ASSERT_EQ(row.size(), header.size()) << i;
    EXPECT_EQ(j["id"], ids[i]);
    EXPECT_EQ(j["index"], i);
    // Every CSV cell is the JSON line's value (strings as they are, numbers as JSON writes
    // them, null as an empty cell).
    for (std::size_t k = 0; k < header.size(); ++k) {
      const json& v = j[header[k]];
      const std::string expected = v.is_null()     ? ""
                                   : v.is_string() ? v.get<std::string>()
                                                   : v.dump();
      EXPECT_EQ(row[k], expected) << ids[i] << " " << header[k];
    }
    const std::string scene = (out / j["scene"].get<std::string>()).string();
    EXPECT_TRUE(fs::exists(scene)) << scene;
    if (j["status"] != "solved") {
      EXPECT_TRUE(j["trajectory"].is_null());
      EXPECT_NE(j["reason"], "none");
      EXPECT_FALSE(j["explanation"].get<std::string>().empty());
      EXPECT_TRUE(j.contains("failure"));
      EXPECT_TRUE(j["target_error_mm"].is_null());
      continue;
    }
    ++solved;
    EXPECT_EQ(j["reason"], "none");
    const fs::path traj = out / j["trajectory"].get<std::string>();
    ASSERT_TRUE(fs::exists(traj)) << traj;
    // The summary's figures agree with the trajectory file (SI) and the task's target.
    const json f = json::parse(readWholeFile(traj));
    EXPECT_EQ(f["format"], "cannula-trajectory");
    const json& last = f["waypoints"].back()["tip"]["position_m"];
    const json task = json::parse(readWholeFile(tasks))["tasks"][i];
    double err = 0.0;
    for (int c = 0; c < 3; ++c)
      err += std::pow(last[c].get<double>() * 1e3 - task["target"][c].get<double>(), 2);
    EXPECT_NEAR(j["target_error_mm"].get<double>(), std::sqrt(err), 1e-6);
    EXPECT_LE(std::sqrt(err), 1.0 + 1e-9);  // default tolerance 1 mm
    EXPECT_GT(j["min_clearance_mm"].get<double>(), 0.0);
    EXPECT_NEAR(j["min_clearance_mm"].get<double>(),
                1e3 * f["summary"]["min_clearance_m"].get<double>(), 1e-9);
    // `cannula validate` re-checks it in the scene written beside it.
    const json v = runJson({"validate", "--scene", scene, "--trajectory", traj.string()});
    EXPECT_EQ(v["status"], "valid") << ids[i] << ": " << v.dump(2);
  }
  EXPECT_EQ(s.value("solved", -1), solved);
  EXPECT_EQ(lines[1]["status"], "unreachable") << lines[1].dump(2);  // 0.5 m away
  EXPECT_GE(solved, 1);
}

TEST_F(CliTasks, AllSolvedExitsZeroWithProgressLines) {
  const fs::path tasks = taskFile({kQuick});
  const fs::path out = dir_ / "out";
  // A trajectory left in the folder by an earlier run is replaced.
  fs::create_directories(out);
  std::ofstream(out / (kQuick + ".trajectory.json")) << "stale\n";
  const auto r = run({"tasks", "--tasks", tasks.string(), "--robot", kRobot, "--out-dir",
                      out.string(), "--time", "2", "--jobs", "1"});
  EXPECT_EQ(r.code, kOk) << r.err;
  EXPECT_NE(r.err.find("[1/1] " + kQuick + ": solved in "), std::string::npos) << r.err;
  EXPECT_NE(r.out.find("solved 1 of 1"), std::string::npos) << r.out;
  EXPECT_EQ(json::parse(readWholeFile(out / (kQuick + ".trajectory.json")))["format"],
            "cannula-trajectory");
  const auto quiet = run({"tasks", "--tasks", tasks.string(), "--robot", kRobot, "--out-dir",
                          out.string(), "--time", "2", "--quiet"});
  EXPECT_EQ(quiet.code, kOk) << quiet.err;
  EXPECT_EQ(quiet.err.find("[1/1]"), std::string::npos) << quiet.err;
  // Nothing was warned of: the column is there, empty.
  EXPECT_TRUE(jsonLines(readWholeFile(out / "summary.jsonl"))[0]["warnings"].is_null());
}

TEST_F(CliTasks, TheSummaryKeepsWhatTheRunWarnedOf) {
  // The shipped mesh is in mm; read as metres it is a thousand times too large (the tasks plan
  // in airways a thousand times their size), which the run warns of once on stderr. Every row of
  // both summary files keeps the warning, so a table read later shows what its figures were planned
  // in.
  const fs::path tasks = taskFile({kQuick, "tree_left_main_gen2_s17"});
  const fs::path out = dir_ / "out";
  const auto r = run({"tasks", "--tasks", tasks.string(), "--robot", kRobot, "--out-dir",
                      out.string(), "--time", "1", "--mesh-unit", "m", "--quiet"});
  EXPECT_TRUE(r.code == kOk || r.code == kUnsolved) << r.code << r.err;
  const std::string warning = "a mesh in another length unit than the one declared?";
  EXPECT_NE(r.err.find(warning), std::string::npos) << r.err;
  const std::vector<json> lines = jsonLines(readWholeFile(out / "summary.jsonl"));
  const auto csv = parseQuotedCsv(readWholeFile(out / "summary.csv"));
  ASSERT_EQ(lines.size(), 2u);
  ASSERT_EQ(csv.size(), 3u);
  const auto column = std::find(csv[0].begin(), csv[0].end(), "warnings");
  ASSERT_NE(column, csv[0].end());
  for (std::size_t i = 0; i < 2; ++i) {
    const json& w = lines[i]["warnings"];
    ASSERT_TRUE(w.is_array()) << lines[i].dump();
    ASSERT_EQ(w.size(), 1u) << w.dump();
    EXPECT_NE(w[0].get<std::string>().find(warning), std::string::npos) << w.dump();
    EXPECT_EQ(csv[i + 1][static_cast<std::size_t>(column - csv[0].begin())], w.dump());
  }
}

TEST_F(CliTasks, RefusedInputWritesNothing) {
  const fs::path good = taskFile({kQuick});
  const fs::path out = dir_ / "out";
  const auto refused = [&](std::vector<std::string> args, const std::string& expected) {
    args.insert(args.begin(), "tasks");
    const auto r = run(args);
    EXPECT_EQ(r.code, kUsage) << r.err;
    EXPECT_NE(r.err.find(expected), std::string::npos) << r.err << " (expected " << expected << ")";
    EXPECT_FALSE(fs::exists(out)) << "written for: " << r.err;
  };
  const std::vector<std::string> rest = {"--robot", kRobot, "--out-dir", out.string()};
  const auto with = [&](std::vector<std::string> a) {
    a.insert(a.end(), rest.begin(), rest.end());
    return a;
  };
  {
    json doc = json::parse(readWholeFile(good));
    doc["tasks"][0]["base_pose"][2][2] = -doc["tasks"][0]["base_pose"][2][2].get<double>();
    const fs::path mirror = write("mirror.json", doc.dump());
    refused(with({"--tasks", mirror.string()}), "tasks[0].base_pose");
  }
  refused(with({"--tasks", (dir_ / "none.json").string()}), "none.json");
  refused(with({"--tasks", good.string(), "--mesh", (dir_ / "none.stl").string()}), "--mesh");
  {
    const fs::path no_mesh = dir_ / "no_mesh.json";
    json doc = json::parse(readWholeFile(good));
    doc.erase("mesh");
    write("no_mesh.json", doc.dump());
    refused(with({"--tasks", no_mesh.string()}), "--mesh");
  }
  refused(with({"--tasks", good.string(), "--time", "0"}), "--time");
  refused(with({"--tasks", good.string(), "--planner", "none"}), "--planner");
  refused(with({"--tasks", good.string(), "--jobs", "many"}), "--jobs");
  refused({"--tasks", good.string(), "--robot", (dir_ / "none.yaml").string(), "--out-dir",
           out.string()},
          "--robot");
  // A name the system refuses (longer than NAME_MAX) is a usage error naming the option, not
  // an internal error; a folder the run would have made above it is not left behind.
  const std::string too_long(300, 'a');
  refused({"--tasks", good.string(), "--robot", (dir_ / (too_long + ".yaml")).string(), "--out-dir",
           out.string()},
          "--robot: cannot read");
  {
    const auto r = run({"tasks", "--tasks", good.string(), "--robot", kRobot, "--out-dir",
                        (out / "sub" / too_long).string()});
    EXPECT_EQ(r.code, kUsage) << r.err;
    EXPECT_NE(r.err.find("--out-dir: cannot create the directory"), std::string::npos) << r.err;
    EXPECT_FALSE(fs::exists(out)) << "a folder was left behind";
  }
  // The task file kept in the output folder under a name the run writes.
  {
    fs::create_directories(out);
    const fs::path inside = out / "summary.jsonl";
    fs::copy_file(good, inside);
    const std::string text = readWholeFile(inside);
    const auto r =
        run({"tasks", "--tasks", inside.string(), "--robot", kRobot, "--out-dir", out.string()});
    EXPECT_EQ(r.code, kUsage) << r.err;
    EXPECT_NE(r.err.find("is also --tasks"), std::string::npos) << r.err;
    EXPECT_EQ(readWholeFile(inside), text);
    fs::remove_all(out);
  }
  // An existing folder's files are left as they were.
  fs::create_directories(out);
  std::ofstream(out / "summary.csv") << "old\n";
  const auto r = run(with({"tasks", "--tasks", good.string(), "--time", "0"}));
  EXPECT_EQ(r.code, kUsage);
  EXPECT_EQ(readWholeFile(out / "summary.csv"), "old\n");
  EXPECT_EQ(std::distance(fs::directory_iterator(out), fs::directory_iterator()), 1);
  // A file where the folder should be.
  const fs::path file = write("a_file", "x");
  const auto f =
      run({"tasks", "--tasks", good.string(), "--robot", kRobot, "--out-dir", file.string()});
  EXPECT_EQ(f.code, kUsage);
  EXPECT_EQ(readWholeFile(file), "x");
}

// Output names the run could not write are refused before any task is planned: a folder
// where a later task's scene file goes (it used to plan every task, write the first one's
// files and then fail), and a task id too long for a file name is cut to a stem that fits.
TEST_F(CliTasks, OutputNamesAreCheckedBeforeThePlanning) {
  const fs::path tasks = taskFile({kQuick, "tree_left_main_gen2_s17"});
  const fs::path out = dir_ / "out";
  fs::create_directories(out / "tree_left_main_gen2_s17.scene.yaml");
  const auto r = run({"tasks", "--tasks", tasks.string(), "--robot", kRobot, "--out-dir",
                      out.string(), "--time", "2"});
  EXPECT_EQ(r.code, kUsage) << r.err;
  EXPECT_NE(r.err.find("tree_left_main_gen2_s17.scene.yaml' is a directory"), std::string::npos)
      << r.err;
  EXPECT_EQ(r.err.find("[1/2]"), std::string::npos) << "planned before refusing: " << r.err;
  EXPECT_EQ(std::distance(fs::directory_iterator(out), fs::directory_iterator()), 1);
  fs::remove_all(out);

  json doc = json::parse(readWholeFile(taskFile({kQuick})));
  const std::string long_id(300, 'y');
  doc["tasks"][0]["id"] = long_id;
  const fs::path long_tasks = write("long.json", doc.dump());
  const auto l = run({"tasks", "--tasks", long_tasks.string(), "--robot", kRobot, "--out-dir",
                      out.string(), "--time", "5"});
  EXPECT_EQ(l.code, kOk) << l.err;
  const std::string stem(160, 'y');
  EXPECT_TRUE(fs::exists(out / (stem + ".trajectory.json")));
  EXPECT_TRUE(fs::exists(out / (stem + ".scene.yaml")));
  const std::vector<json> rows = jsonLines(readWholeFile(out / "summary.jsonl"));
  ASSERT_EQ(rows.size(), 1u);
  EXPECT_EQ(rows[0]["id"], long_id);
  EXPECT_EQ(rows[0]["trajectory"], stem + ".trajectory.json");
}

TEST_F(CliTasks, SigintWritesTheFinishedTasksAndMarksTheRestInterrupted) {
  const fs::path tasks = taskFile({kQuick, kQuick + "@behind", "tree_left_main_gen2_s17"});
  const fs::path out = dir_ / "out";
  const pid_t pid = start({"tasks", "--tasks", tasks.string(), "--robot", kRobot, "--out-dir",
                           out.string(), "--time", "600", "--jobs", "1"});
  ASSERT_GT(pid, 0);
  // Once the first task is reported, the second (out of reach: 600 s of goal sampling) runs.
  const Clock::time_point end = Clock::now() + std::chrono::seconds(120);
  bool reported = false;
  int status = 0;
  while (Clock::now() < end && !reported) {
    reported = readWholeFile(err_).find("[1/3]") != std::string::npos;
    if (::waitpid(pid, &status, WNOHANG) == pid) break;
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  }
  if (!reported) {
    ::kill(pid, SIGKILL);
    ::waitpid(pid, &status, 0);
    FAIL() << "no progress line; stderr: " << readWholeFile(err_);
  }
  std::this_thread::sleep_for(std::chrono::milliseconds(300));
  ASSERT_EQ(::kill(pid, SIGINT), 0);
  const Clock::time_point sent = Clock::now();
  while (::waitpid(pid, &status, WNOHANG) != pid) {
    if (Clock::now() - sent > std::chrono::seconds(60)) {
      ::kill(pid, SIGKILL);
      ::waitpid(pid, &status, 0);
      FAIL() << "did not stop within 60 s of SIGINT";
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  }
  ASSERT_TRUE(WIFEXITED(status));
  EXPECT_EQ(WEXITSTATUS(status), kInterrupted) << readWholeFile(err_);
  const std::vector<json> lines = jsonLines(readWholeFile(out / "summary.jsonl"));
  ASSERT_EQ(lines.size(), 3u);
  EXPECT_EQ(lines[0]["status"], "solved") << lines[0].dump(2);
  EXPECT_TRUE(fs::exists(out / lines[0]["trajectory"].get<std::string>()));
  EXPECT_EQ(lines[1]["status"], "interrupted") << lines[1].dump(2);
  EXPECT_EQ(lines[2]["status"], "interrupted") << lines[2].dump(2);
  EXPECT_EQ(lines[2]["reason"], "interrupted");
  EXPECT_EQ(parseQuotedCsv(readWholeFile(out / "summary.csv")).size(), 4u);
  EXPECT_NE(readWholeFile(out_).find("interrupted by SIGINT"), std::string::npos)
      << readWholeFile(out_);
}

}  // namespace

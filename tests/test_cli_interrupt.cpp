// `cannula plan` interrupted by SIGINT or SIGTERM: before a path is found the run stops promptly
// with exit code 10 (kExitInterrupted, src/cli/exit_codes.hpp), a pre-existing output file is left
// byte for byte as it was, and no temporary file is left next to it; after one (an anytime planner
// improving it) the best path found is validated and written, exit 0.
#include <fcntl.h>
#include <gtest/gtest.h>
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <filesystem>
#include <nlohmann/json.hpp>
#include <string>
#include <thread>
#include <vector>

#include "cli_runner.hpp"

namespace {

using cannula::test::CliTest;
using cannula::test::readWholeFile;
namespace fs = std::filesystem;
using Clock = std::chrono::steady_clock;

const std::string kScene =
    std::string(CANNULA_SOURCE_DIR) + "/environments/airways/tortuous_tube.yaml";
constexpr int kInterrupted = 10;

class CliInterrupt : public CliTest {
 protected:
  /// Waits until stderr contains `text` (true) or the child has exited or `limit` passed.
  bool waitForStderr(pid_t pid, const std::string& text, std::chrono::seconds limit) {
    const Clock::time_point end = Clock::now() + limit;
    while (Clock::now() < end) {
      if (readWholeFile(err_).find(text) != std::string::npos) return true;
      int status = 0;
      if (::waitpid(pid, &status, WNOHANG) == pid) {
        exited_ = true;
        status_ = status;
        return false;
      }
      std::this_thread::sleep_for(std::chrono::milliseconds(20));
    }
    return false;
  }

  /// Waits for the child to exit (killing it after `limit`); returns its exit code, -1 if it
  /// did not exit normally.
  int waitForExit(pid_t pid, std::chrono::seconds limit) {
    const Clock::time_point end = Clock::now() + limit;
    int status = 0;
    while (!exited_) {
      if (::waitpid(pid, &status, WNOHANG) == pid) {
        exited_ = true;
        status_ = status;
        break;
      }
      if (Clock::now() > end) {
        ::kill(pid, SIGKILL);
        ::waitpid(pid, &status, 0);
        ADD_FAILURE() << "cannula plan did not stop within " << limit.count() << " s of the signal";
        return -1;
      }
      std::this_thread::sleep_for(std::chrono::milliseconds(20));
    }
    return WIFEXITED(status_) ? WEXITSTATUS(status_) : -1;
  }

  /// Names of the files of the temp directory that look like atomic-write temporaries.
  std::vector<std::string> temporaries() const {
    std::vector<std::string> found;
    for (const fs::directory_entry& e : fs::directory_iterator(dir_)) {
      const std::string name = e.path().filename().string();
      if (name.find(".tmp-") != std::string::npos) found.push_back(name);
    }
    return found;
  }

  /// Runs `plan` with `args`, sends `signal_number` once stderr shows `phase`, and checks the
  /// outcome: exit 10, the old trajectory file unchanged, no temporary files, no CSV written.
  void interruptDuring(const std::vector<std::string>& plan_args, const std::string& phase,
                       int signal_number, const std::string& scene = kScene) {
    const fs::path out = dir_ / "traj.json", csv = dir_ / "traj.csv";
    const std::string old_contents = "{\"previous\": \"trajectory\", \"kept\": true}\n";
    write("traj.json", old_contents);
    std::vector<std::string> args = {"plan", "--scene", scene};
    args.insert(args.end(), plan_args.begin(), plan_args.end());
    for (const std::string& s : {std::string("--out"), out.string(), std::string("--csv"),
                                 csv.string(), std::string("--json")})
      args.push_back(s);
    const pid_t pid = start(args);
    ASSERT_GT(pid, 0);
    const bool reached = waitForStderr(pid, phase, std::chrono::seconds(120));
    if (!reached) {
      if (!exited_) ::kill(pid, SIGKILL);
      waitForExit(pid, std::chrono::seconds(10));
      FAIL() << "the plan never reached '" << phase << "'; stderr: " << readWholeFile(err_)
             << "\nstdout: " << readWholeFile(out_);
    }
    // Let it get going in that phase, then interrupt.
    std::this_thread::sleep_for(std::chrono::milliseconds(300));
    const Clock::time_point sent = Clock::now();
    ASSERT_EQ(::kill(pid, signal_number), 0);
    const int code = waitForExit(pid, std::chrono::seconds(60));
    const double stop_seconds = std::chrono::duration<double>(Clock::now() - sent).count();
    EXPECT_EQ(code, kInterrupted) << "stderr: " << readWholeFile(err_)
                                  << "\nstdout: " << readWholeFile(out_);
    EXPECT_LT(stop_seconds, 30.0);
    EXPECT_EQ(readWholeFile(out), old_contents);  // the old file, byte for byte
    EXPECT_FALSE(fs::exists(csv));
    EXPECT_TRUE(temporaries().empty()) << temporaries().front();
    // The JSON summary says what happened and that nothing was written.
    const nlohmann::json j = nlohmann::json::parse(readWholeFile(out_), nullptr, false);
    ASSERT_FALSE(j.is_discarded()) << readWholeFile(out_);
    EXPECT_EQ(j.value("status", ""), "interrupted") << j.dump();
    EXPECT_TRUE(j["files"]["json"].is_null()) << j.dump();
    EXPECT_NE(j.value("message", "").find(signal_number == SIGINT ? "SIGINT" : "SIGTERM"),
              std::string::npos)
        << j.dump();
  }

  bool exited_ = false;
  int status_ = 0;
};

// rrtstar keeps improving a found path until its budget is spent: a long budget keeps it in
// OMPL's planning loop when the signal arrives, after its progress line reports a path. The best
// path is kept: validated, written (JSON and CSV), exit 0, interrupted: true, and the file passes
// validate.
TEST_F(CliInterrupt, SigintAfterAPathWasFoundWritesTheBestOne) {
  const fs::path out = dir_ / "traj.json", csv = dir_ / "traj.csv";
  write("traj.json", "old\n");
  const pid_t pid =
      start({"plan", "--scene", kScene, "--target", "0,0,22", "--planner", "rrtstar", "--time",
             "600", "--progress", "--out", out.string(), "--csv", csv.string(), "--json"});
  ASSERT_GT(pid, 0);
  if (!waitForStderr(pid, " found, the best ", std::chrono::seconds(120))) {
    if (!exited_) ::kill(pid, SIGKILL);
    waitForExit(pid, std::chrono::seconds(10));
    FAIL() << "no progress line reported a path; stderr: " << readWholeFile(err_);
  }
  const Clock::time_point sent = Clock::now();
  ASSERT_EQ(::kill(pid, SIGINT), 0);
  const int code = waitForExit(pid, std::chrono::seconds(60));
  EXPECT_LT(std::chrono::duration<double>(Clock::now() - sent).count(), 30.0);
  ASSERT_EQ(code, 0) << "stderr: " << readWholeFile(err_) << "\nstdout: " << readWholeFile(out_);
  const nlohmann::json j = nlohmann::json::parse(readWholeFile(out_));
  EXPECT_EQ(j["status"], "solved") << j.dump(2);
  EXPECT_EQ(j["interrupted"], true) << j.dump(2);
  EXPECT_EQ(j["files"]["json"], out.string());
  EXPECT_TRUE(fs::exists(csv));
  EXPECT_TRUE(temporaries().empty());
  EXPECT_NE(readWholeFile(err_).find("keeping the best path found so far"), std::string::npos)
      << readWholeFile(err_);
  const cannula::test::CliResult v =
      run({"validate", "--scene", kScene, "--trajectory", out.string()});
  EXPECT_EQ(v.code, 0) << v.err;
}

// --quiet: no phase and no progress line; --progress and --quiet exclude each other.
TEST_F(CliInterrupt, QuietPrintsNoProgress) {
  const fs::path out = dir_ / "traj.json";
  const cannula::test::CliResult r = run({"plan", "--scene", kScene, "--target", "0,0,22", "--time",
                                          "5", "--quiet", "--out", out.string()});
  ASSERT_EQ(r.code, 0) << r.err;
  EXPECT_EQ(r.err, "");
  // Without --quiet, and with --progress, the planning phase reports once per second (rrtstar
  // plans until its budget is spent: 5 s leave it more than a second after the goal sampling,
  // also in an instrumented build).
  const cannula::test::CliResult p =
      run({"plan", "--scene", kScene, "--target", "0,0,22", "--planner", "rrtstar", "--time", "5",
           "--progress", "--out", out.string()});
  // Solved, or (in a slow instrumented build) out of time: the progress lines are there either way.
  ASSERT_TRUE(p.code == 0 || p.code == 7) << p.err;
  EXPECT_NE(p.err.find(" s of 5.0 s: "), std::string::npos) << p.err;
  EXPECT_NE(p.err.find(" goal states, "), std::string::npos) << p.err;
  EXPECT_EQ(run({"plan", "--scene", kScene, "--target", "0,0,22", "--progress", "--quiet", "--out",
                 out.string()})
                .code,
            2);
}

// A target behind a plate across the lumen (on its centreline) keeps the goal sampler (IK queries)
// busy for most of the budget (a target outside the lumen would end the query before any IK query).
TEST_F(CliInterrupt, SigtermWhileSamplingGoalsLeavesTheOldFile) {
  const std::string airway = std::string(CANNULA_SOURCE_DIR) + "/environments/airways/";
  const fs::path plugged =
      write("plugged.yaml",
            "length_unit: mm\nrobot: " + airway +
                "../robots/three_tube.yaml\nbase_pose: {position: [0, 0, 10], rotation_rpy_deg: "
                "[0, 0, 0]}\nenvironment:\n  - {type: mesh, file: " +
                airway +
                "tortuous_tube.stl, length_unit: mm, role: lumen}\n  - {type: box, size: [30, 30, "
                "2], pose: {position: [0, 0, 30]}, role: obstacle}\n");
  interruptDuring({"--target", "3.19,0,37.54", "--time", "600"}, "sampling goal configurations",
                  SIGTERM, plugged.string());
}

// Without a signal the same kind of run completes and replaces the file (the check above is not
// vacuous: the old contents are really overwritten by a run that is not interrupted).
TEST_F(CliInterrupt, UninterruptedRunReplacesTheFile) {
  write("traj.json", "old\n");
  const fs::path out = dir_ / "traj.json";
  const cannula::test::CliResult r =
      run({"plan", "--scene", kScene, "--target", "0,0,22", "--time", "5", "--out", out.string()});
  ASSERT_EQ(r.code, 0) << r.err;
  const nlohmann::json f = nlohmann::json::parse(readWholeFile(out));
  EXPECT_EQ(f["format"], "cannula-trajectory");
  EXPECT_TRUE(temporaries().empty());
}

}  // namespace

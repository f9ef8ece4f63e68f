// `cannula design` end to end on the torus problem of design_fixture.hpp: the robot file it
// writes loads with the robot reader and records the space, the seed, the score and every task;
// --json; refused input writes nothing.
#include <gtest/gtest.h>

#include <algorithm>
#include <nlohmann/json.hpp>

#include "cannula/design/design.hpp"
#include "cannula/io/robot_file.hpp"
#include "cli_runner.hpp"
#include "design_fixture.hpp"

namespace {

using cannula::test::CliTest;
using cannula::test::readWholeFile;

class CliDesign : public CliTest {
 protected:
  void SetUp() override {
    CliTest::SetUp();
    stl_ = design_fixture::torusStl(dir_.string());
    tasks_ = (dir_ / "tasks.json").string();
    std::ofstream(tasks_) << design_fixture::torusTaskJson();
    space_ = (dir_ / "space.yaml").string();
    std::ofstream(space_) << design_fixture::kTorusSpaceYaml;
  }
  std::vector<std::string> args(const std::string& out) const {
    return {"design", "--tasks", tasks_, "--mesh", stl_, "--space",       space_, "--out",
            out,      "--seed",  "3",    "--time", "0",  "--generations", "2",    "--population",
            "7",      "--jobs",  "2"};
  }
  std::string stl_, tasks_, space_;
};

TEST_F(CliDesign, WritesARobotFileThatLoadsAndRecordsTheRun) {
  const std::string out = (dir_ / "designed.yaml").string();
  const nlohmann::json j = runJson(args(out));
  ASSERT_TRUE(std::filesystem::exists(out));
  const cannula::kinematics::RobotModel model = cannula::io::loadRobot(out);
  ASSERT_EQ(model.tubeCount(), 2);
  const std::string text = readWholeFile(out);
  EXPECT_NE(text.find("# Design space: " + space_ + " (torus-sheath-and-tube)"), std::string::npos)
      << text;
  EXPECT_NE(text.find("# Seed: 3;"), std::string::npos) << text;
  EXPECT_NE(text.find("# Score: "), std::string::npos) << text;
  for (const char* id : {"arc50", "arc65", "arc80"})
    EXPECT_NE(text.find(std::string("#   ") + id + ": "), std::string::npos) << id;

  EXPECT_EQ(j["command"], "design");
  EXPECT_EQ(j["status"], "ok");
  EXPECT_EQ(j["seed"], 3);
  EXPECT_EQ(j["generations"], 2);
  EXPECT_EQ(j["stopped_by"], "generations");
  ASSERT_EQ(j["tasks"].size(), 3u);
  int solved = 0;
  for (const auto& t : j["tasks"]) solved += t["solved"].get<bool>() ? 1 : 0;
  EXPECT_EQ(j["score"]["solved"], solved);
  EXPECT_EQ(j["score"]["tasks"], 3);
  ASSERT_EQ(j["design"].size(), 2u);
  // The written robot is the design of the summary.
  const auto& tube = j["design"][1];
  EXPECT_NEAR(model.tube(1).spec.outer_diameter * 1e3, tube["outer_diameter_mm"].get<double>(),
              1e-12);
  EXPECT_NEAR(model.tube(1).spec.sections.back().curvature, tube["curvature_per_m"].get<double>(),
              1e-9);
  EXPECT_GT(j["evaluations"].get<int>(), 0);
  // The history: the initial population and each generation, the best never getting worse and
  // ending at the written design's score.
  ASSERT_EQ(j["history"].size(), 3u);
  for (std::size_t g = 0; g < j["history"].size(); ++g) {
    const auto& h = j["history"][g];
    EXPECT_EQ(h["generation"].get<int>(), static_cast<int>(g));
    if (g > 0) {
      EXPECT_GE(h["best_score"].get<double>(), j["history"][g - 1]["best_score"].get<double>());
      EXPECT_GE(h["evaluations"].get<int>(), j["history"][g - 1]["evaluations"].get<int>());
    }
  }
  EXPECT_EQ(j["history"].back()["best_solved"], j["score"]["solved"]);
  // The evidence for unsolved tasks: per task the furthest stage of any design evaluated, never
  // short of the written design's; the robot file lists it for the tasks the design leaves.
  if (solved < 3) {
    EXPECT_NE(text.find("# Unsolved tasks, the furthest any of the " +
                        std::to_string(j["evaluations"].get<int>()) + " designs evaluated got:"),
              std::string::npos)
        << text;
  }
  ASSERT_EQ(j["furthest"].size(), 3u);
  const std::vector<std::string> order = {"base_outside_lumen",
                                          "target_outside_lumen",
                                          "target_near_wall",
                                          "out_of_reach",
                                          "start_invalid",
                                          "no_goal",
                                          "no_path",
                                          "validation_failed",
                                          "solved"};
  const auto rank = [&](const nlohmann::json& t) {
    return std::find(order.begin(), order.end(), t["stage"].get<std::string>()) - order.begin();
  };
  for (std::size_t i = 0; i < 3; ++i) {
    EXPECT_EQ(j["furthest"][i]["id"], j["tasks"][i]["id"]);
    EXPECT_GE(rank(j["furthest"][i]), rank(j["tasks"][i]));
    EXPECT_LT(rank(j["furthest"][i]), static_cast<long>(order.size()));
  }
  EXPECT_EQ(text.find("# Unsolved tasks, the furthest any of the ") != std::string::npos,
            solved < 3)
      << text;

  // Same seed, same design: the file is the same except the search time.
  const std::string again = (dir_ / "again.yaml").string();
  const nlohmann::json k = runJson(args(again));
  EXPECT_EQ(k["design"], j["design"]);
  EXPECT_EQ(k["score"], j["score"]);
  EXPECT_EQ(j["restart_after"], cannula::design::SearchOptions{}.restart_after);
  // The objective's counts default to the library's.
  EXPECT_EQ(j["goal_attempts"], cannula::design::ObjectiveOptions{}.goal_attempts);
  EXPECT_EQ(j["goal_restarts"], cannula::design::ObjectiveOptions{}.goal_restarts);
  EXPECT_EQ(j["plan_iterations"], cannula::design::ObjectiveOptions{}.plan_iterations);
  EXPECT_EQ(j["restarts"], 0);  // 2 generations: too few to stall

  // --restart-after 1: the JSON, its history and the robot file agree on the restarts.
  std::vector<std::string> r1 = args((dir_ / "restarted.yaml").string());
  r1.insert(r1.end(), {"--restart-after", "1"});
  const nlohmann::json r = runJson(r1);
  EXPECT_EQ(r["restart_after"], 1);
  const int restarts = r["restarts"].get<int>();
  EXPECT_GE(restarts, 0);
  EXPECT_LE(restarts, 1);  // none after the last generation
  EXPECT_EQ(r["history"].back()["restarts"], restarts);
  EXPECT_GE(r["score"]["value"].get<double>(), j["history"][1]["best_score"].get<double>());
  EXPECT_NE(readWholeFile((dir_ / "restarted.yaml").string())
                .find(std::to_string(restarts) + " restarts (after 1 generations without a gain)"),
            std::string::npos);
}

// A space with a tip arc: the summary gives it, and the robot file is the summary's tube
// (straight - arc - tip arc, lengths adding up to the tube's).
TEST_F(CliDesign, TipArcsAreDesignedWrittenAndSummarised) {
  std::string text = design_fixture::kTorusSpaceYaml;
  const std::string last = "    transmission_length: 550\n    rotation_limits_deg: [-180, 180]\n";
  ASSERT_NE(text.find(last), std::string::npos);
  text.replace(text.find(last), last.size(),
               last + "    tip_arc:\n      curvature: [-60, -20]\n      length: [5, 15]\n");
  std::ofstream(space_) << text;
  const std::string out = (dir_ / "designed.yaml").string();
  const nlohmann::json j = runJson(args(out));
  const cannula::kinematics::RobotModel model = cannula::io::loadRobot(out);
  ASSERT_EQ(j["design"].size(), 2u);
  EXPECT_FALSE(j["design"][0].contains("tip_length_mm"));  // the straight sheath has none
  const auto& tube = j["design"][1];
  ASSERT_TRUE(tube.contains("tip_length_mm"));
  const auto& sections = model.tube(1).spec.sections;
  const double tip_mm = tube["tip_length_mm"].get<double>();
  double total = 0.0;
  for (const auto& sec : sections) total += sec.length * 1e3;
  EXPECT_NEAR(total, tube["length_mm"].get<double>(), 1e-9);
  EXPECT_NEAR(
      tube["straight_length_mm"].get<double>() + tube["curved_length_mm"].get<double>() + tip_mm,
      tube["length_mm"].get<double>(), 1e-9);
  // Tip curvatures of [-60, -20] 1/m never round to 0: every design has its tip arc.
  EXPECT_GE(tip_mm, 5.0 - 1e-9);
  EXPECT_LE(tip_mm, 15.0 + 1e-9);
  EXPECT_NEAR(sections.back().length * 1e3, tip_mm, 1e-9);
  EXPECT_NEAR(sections.back().curvature, tube["tip_curvature_per_m"].get<double>(), 1e-9);
  EXPECT_LE(tube["tip_curvature_per_m"].get<double>(), -20.0);
  EXPECT_NE(readWholeFile(out).find("# tip arc: -"), std::string::npos) << readWholeFile(out);
  EXPECT_LE(tube["strain"].get<double>(), 0.06 + 1e-12);
}

TEST_F(CliDesign, SecondaryTasksAreScoredAndRecorded) {
  // The first task as the task file, the other two as secondary tasks.
  nlohmann::json all = nlohmann::json::parse(design_fixture::torusTaskJson());
  nlohmann::json primary = all, secondary = all;
  primary["tasks"] = nlohmann::json::array({all["tasks"][0]});
  secondary["tasks"] = nlohmann::json::array({all["tasks"][1], all["tasks"][2]});
  secondary["mesh"] = stl_;  // the same airway: accepted
  std::ofstream(tasks_) << primary.dump();
  const std::string second = (dir_ / "secondary.json").string();
  std::ofstream(second) << secondary.dump();
  const std::string out = (dir_ / "designed.yaml").string();
  std::vector<std::string> a = args(out);
  a.insert(a.end(), {"--secondary-tasks", second});
  const nlohmann::json j = runJson(a);
  ASSERT_EQ(j["tasks"].size(), 1u);
  ASSERT_EQ(j["secondary"].size(), 2u);
  EXPECT_EQ(j["secondary_tasks_file"], second);
  int solved = 0;
  for (const auto& t : j["secondary"]) solved += t["solved"].get<bool>() ? 1 : 0;
  EXPECT_EQ(j["score"]["secondary_solved"], solved);
  EXPECT_EQ(j["score"]["secondary_tasks"], 2);
  EXPECT_EQ(std::floor(j["score"]["value"].get<double>()), j["score"]["solved"].get<double>());
  EXPECT_EQ(j["furthest"].size(), 3u);
  EXPECT_EQ(j["history"].back()["best_secondary_solved"], solved);
  const std::string text = readWholeFile(out);
  EXPECT_NE(text.find("# Secondary tasks of " + second +
                      " (they break ties): " + std::to_string(solved) + " of 2 solved:"),
            std::string::npos)
      << text;
  for (const char* id : {"arc65", "arc80"})
    EXPECT_NE(text.find(std::string("#   ") + id + ": "), std::string::npos) << id;

  // Secondary tasks in another airway are refused before anything is written.
  secondary["mesh"] = (dir_ / "tasks.json").string();  // an existing file that is not the mesh
  std::ofstream(second) << secondary.dump();
  const std::string refused = (dir_ / "refused.yaml").string();
  std::vector<std::string> b = args(refused);
  b.insert(b.end(), {"--secondary-tasks", second});
  const cannula::test::CliResult r = run(b);
  EXPECT_EQ(r.code, 2) << r.err;
  EXPECT_NE(r.err.find("--secondary-tasks: " + second + " names the airway"), std::string::npos)
      << r.err;
  EXPECT_FALSE(std::filesystem::exists(refused));
  // So are ids that are also in the task file.
  secondary["mesh"] = stl_;
  secondary["tasks"][0]["id"] = all["tasks"][0]["id"];
  std::ofstream(second) << secondary.dump();
  const cannula::test::CliResult d = run(b);
  EXPECT_EQ(d.code, 2) << d.err;
  EXPECT_NE(d.err.find("the task id arc50 is also in " + tasks_), std::string::npos) << d.err;
  EXPECT_FALSE(std::filesystem::exists(refused));
}

// --init: a robot file of the space joins the initial population, so the search is at least
// as good as that robot from generation 0 on; the run records it; a robot of another space is
// refused before anything is written.
TEST_F(CliDesign, InitStartsTheSearchFromARobotFile) {
  const std::string first = (dir_ / "first.yaml").string();
  (void)runJson(args(first));
  const std::string out = (dir_ / "second.yaml").string();
  std::vector<std::string> a = args(out);
  a[std::find(a.begin(), a.end(), "--seed") - a.begin() + 1] = "11";
  a.insert(a.end(), {"--init", first, "--compare", first, "--json"});
  const nlohmann::json j = runJson(a);
  ASSERT_EQ(j["init"].size(), 1u);
  EXPECT_EQ(j["init"][0], first);
  const double given = j["compare"]["score"]["value"].get<double>();
  ASSERT_FALSE(j["history"].empty());
  EXPECT_GE(j["history"][0]["best_score"].get<double>(), given);
  EXPECT_GE(j["history"][0]["best_solved"].get<int>(), j["compare"]["score"]["solved"].get<int>());
  EXPECT_GE(j["score"]["value"].get<double>(), given);
  const std::string text = readWholeFile(out);
  EXPECT_NE(
      text.find("# Initial population: " + first + " (--init), and 6 designs drawn from the seed."),
      std::string::npos)
      << text;

  const std::string refused = (dir_ / "refused.yaml").string();
  std::vector<std::string> other = args(refused);
  const std::string robot = std::string(CANNULA_SOURCE_DIR) + "/environments/robots/bronchial.yaml";
  other.insert(other.end(), {"--init", robot});
  const cannula::test::CliResult r = run(other);
  EXPECT_EQ(r.code, 2) << r.err;
  EXPECT_NE(r.err.find("--init " + robot + ": not a robot of the design space " + space_),
            std::string::npos)
      << r.err;
  std::vector<std::string> many = args(refused);
  for (int k = 0; k < 8; ++k) many.insert(many.end(), {"--init", first});
  const cannula::test::CliResult m = run(many);
  EXPECT_EQ(m.code, 2) << m.err;
  EXPECT_NE(m.err.find("--init: 8 robot files for a population of 7"), std::string::npos) << m.err;
  EXPECT_FALSE(std::filesystem::exists(refused));
}

TEST_F(CliDesign, RefusedInputWritesNothing) {
  const std::string out = (dir_ / "designed.yaml").string();
  std::ofstream(space_, std::ios::app) << "colour: red\n";
  const cannula::test::CliResult r = run(args(out));
  EXPECT_EQ(r.code, 2) << r.err;
  EXPECT_NE(r.err.find("colour: unknown key"), std::string::npos) << r.err;
  EXPECT_FALSE(std::filesystem::exists(out));

  std::vector<std::string> a = args((dir_ / "missing_dir" / "x.yaml").string());
  a[6] = space_ + ".none";
  const cannula::test::CliResult m = run(a);
  EXPECT_EQ(m.code, 2);
  EXPECT_NE(m.err.find("no such directory"), std::string::npos) << m.err;

  std::vector<std::string> neg = args(out);
  neg.insert(neg.end(), {"--restart-after", "-1"});
  std::ofstream(space_) << design_fixture::kTorusSpaceYaml;  // the valid space again
  const cannula::test::CliResult n = run(neg);
  EXPECT_EQ(n.code, 2);
  EXPECT_NE(n.err.find("--restart-after"), std::string::npos) << n.err;
  EXPECT_FALSE(std::filesystem::exists(out));

  // A task file whose bases all lie outside the airway (moved 500 mm): refused before the
  // search, each reason counted, nothing written.
  std::string moved = design_fixture::torusTaskJson();
  for (std::size_t at = moved.find("[[1,0,0,0]"); at != std::string::npos;
       at = moved.find("[[1,0,0,0]", at))
    moved.replace(at, 10, "[[1,0,0,500]");
  std::vector<std::string> outside = args(out);
  outside[2] = write("outside.json", moved).string();
  const cannula::test::CliResult o = run(outside);
  EXPECT_EQ(o.code, 2) << o.err;
  EXPECT_NE(
      o.err.find("tasks is out for any robot before a design is tried (base_outside_lumen in "),
      std::string::npos)
      << o.err;
  EXPECT_EQ(o.err.find("generation"), std::string::npos) << "no search ran: " << o.err;
  EXPECT_FALSE(std::filesystem::exists(out));

  std::vector<std::string> restarts = args(out);
  restarts.insert(restarts.end(), {"--goal-restarts", "-1"});
  const cannula::test::CliResult g = run(restarts);
  EXPECT_EQ(g.code, 2);
  EXPECT_NE(g.err.find("--goal-restarts"), std::string::npos) << g.err;
  EXPECT_FALSE(std::filesystem::exists(out));
}

}  // namespace

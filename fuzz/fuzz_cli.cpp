// libFuzzer target: the command line. The input picks a subcommand and fills its numeric and
// list options (every one a user types: translations, rotations, sizes, tolerances, counts,
// limits) with numbers the fuzzer makes: ordinary values, the extremes (0, -0, 1e-300, 1e300,
// 1e400, inf, nan, 2^63), list lengths from none to many, and raw text. The files the command
// reads are shipped examples or small fixtures written at start-up; its outputs go to a scratch
// folder. Every run is the tool's own code (cannula::cli::run) with --json.
//
// A finding is: a crash or sanitizer report, an internal error (exit 1, an exception other than
// cannula::Error), stdout that is not one JSON object with a "status", an exit 0 whose JSON holds
// a null where a result belongs (a non-finite number reported as ok), and, through libFuzzer's
// limits, an input that runs past the timeout or allocates past the memory limit: every size a
// user controls must be refused before it costs that much. Budgets that are wall-clock time by
// definition (plan/tasks/design --time, ik --time-budget-ms) are fixed small, not fuzzed; counts
// the work grows with by definition (sweep --steps, landscape --grid, ik --max-restarts) get
// small counts or values past their range. `design` is left out: its smallest search (7
// designs, 4 goal attempts, 200 iterations) takes 0.3 s optimised but 15 s instrumented, past
// the time limit; its options are counts checked by tests/test_cli_design.cpp.

#include <fuzzer/FuzzedDataProvider.h>

#include <cstddef>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <iostream>
#include <nlohmann/json.hpp>
#include <sstream>
#include <string>
#include <vector>

#include "fuzz_support.hpp"
#include "run.hpp"

namespace {

/// An option the fuzzer fills: its name and the value used when the fuzzer leaves it out
/// (nullptr: left out). A budget (a count the work grows with by definition: sweep steps, grid
/// points, design population) gets small counts or values past its accepted range, so that a run
/// stays within libFuzzer's time limit while the range checks are still fuzzed.
struct Option {
  const char* name;
  const char* fallback;
  bool budget = false;
};

/// A subcommand: its words, the arguments every run gets (files; "@" is replaced by the scratch
/// folder), and the options the fuzzer fills.
struct Command {
  std::vector<std::string> words;
  std::vector<std::string> fixed;
  std::vector<Option> options;
};

const cannula::fuzz::Scratch& scratch() {
  static const cannula::fuzz::Scratch s("cli");
  return s;
}

std::string source(const char* relative) {
  return std::string(CANNULA_SOURCE_DIR) + "/" + relative;
}

// A closed box from (-20, -20, -5) to (20, 20, 200) mm: the lumen of the fixture scene; the
// robot's base at (0, 0, 10) lies inside.
const char* const kLumen =
    "v -20 -20 -5\nv 20 -20 -5\nv 20 20 -5\nv -20 20 -5\n"
    "v -20 -20 200\nv 20 -20 200\nv 20 20 200\nv -20 20 200\n"
    "f 1 3 2\nf 1 4 3\nf 5 6 7\nf 5 7 8\nf 1 2 6\nf 1 6 5\n"
    "f 2 3 7\nf 2 7 6\nf 3 4 8\nf 3 8 7\nf 4 1 5\nf 4 5 8\n";

const std::vector<Command>& commands() {
  static const std::vector<Command> table = [] {
    const std::string seed_robot = source("environments/robots/seed_prototype.yaml");
    std::vector<Command> t;
    t.push_back({{"fk"},
                 {"--robot", seed_robot},
                 {{"--translation", "-50,-100"},
                  {"--rotation", "0,90"},
                  {"--from-rotation", nullptr},
                  {"--from-psi", nullptr},
                  {"--backbone-spacing", nullptr}}});
    t.push_back({{"sweep"},
                 {"--robot", seed_robot},
                 {{"--translation", "-50,-100"},
                  {"--rotation-from", "0,0"},
                  {"--rotation-to", "0,360"},
                  {"--steps", "20", true}}});
    t.push_back({{"bifurcation"}, {"--robot", seed_robot}, {{"--translation", "-50,-100"}}});
    t.push_back({{"landscape"},
                 {"--robot", seed_robot, "--out", "@/landscape.csv"},
                 {{"--translation", "-50,-100"},
                  {"--rotation", "0,90"},
                  {"--grid", "11", true},
                  {"--range-deg", nullptr}}});
    t.push_back({{"ik"},
                 {"--robot", seed_robot, "--time-budget-ms", "20"},
                 {{"--target", "10,-5,120"},
                  {"--direction", nullptr},
                  {"--seed-translation", nullptr},
                  {"--seed-rotation", nullptr},
                  {"--tolerance", nullptr},
                  {"--direction-tolerance-deg", nullptr},
                  {"--rng-seed", nullptr},
                  {"--max-restarts", nullptr, true}}});
    t.push_back({{"check"},
                 {"--scene", "@/scene.yaml"},
                 {{"--translation", "-100,-170,-260"},
                  {"--rotation", "0,0,0"},
                  {"--capsule-length", nullptr}}});
    t.push_back({{"export"},
                 {"--scene", "@/scene.yaml", "--out", "@/robot.stl"},
                 {{"--translation", "-100,-180,-250"},
                  {"--rotation", "0,0,0"},
                  {"--segments", nullptr, true},
                  {"--spacing", nullptr}}});
    t.push_back(
        {{"export"},
         {"--scene", "@/scene.yaml", "--trajectory", "@/fixture.json", "--out", "@/robot.glb"},
         {{"--time", nullptr}, {"--segments", nullptr, true}, {"--spacing", nullptr}}});
    t.push_back({{"view"},
                 {"--scene", "@/scene.yaml", "--out", "@/view.html"},
                 {{"--translation", "-100,-180,-250"},
                  {"--rotation", "0,0,0"},
                  {"--spacing", nullptr},
                  {"--view-direction", nullptr}}});
    t.push_back(
        {{"view"},
         {"--scene", "@/scene.yaml", "--trajectory", "@/fixture.json", "--out", "@/view.html"},
         {{"--spacing", nullptr}, {"--view-direction", nullptr}}});
    const std::vector<Option> limit_options = {
        {"--max-speed", nullptr},          {"--max-acceleration", nullptr},
        {"--max-rotation-speed", nullptr}, {"--max-rotation-acceleration", nullptr},
        {"--clearance", nullptr},          {"--min-margin", nullptr}};
    Command plan{{"plan"},
                 {"--scene", "@/scene.yaml", "--time", "0.05", "--out", "@/plan.json", "--csv",
                  "@/plan.csv"},
                 {{"--target", "0,0,30"},
                  {"--tolerance", nullptr},
                  {"--direction", nullptr},
                  {"--angle-tolerance", nullptr},
                  {"--seed", nullptr},
                  {"--start-translation", nullptr},
                  {"--start-rotation", nullptr}}};
    plan.options.insert(plan.options.end(), limit_options.begin(), limit_options.end());
    t.push_back(plan);
    Command validate{
        {"validate"}, {"--scene", "@/scene.yaml", "--trajectory", "@/fixture.json"}, limit_options};
    t.push_back(validate);
    t.push_back({{"parameters"}, {"--robot", seed_robot}, {{"--tubes", nullptr}}});
    t.push_back(
        {{"calibrate", "bifurcation"}, {"--data", "@/snaps.csv"}, {{"--confidence", nullptr}}});
    t.push_back({{"calibrate", "shape"},
                 {"--robot", seed_robot, "--data", source("fuzz/corpus/calibration_csv/shape.bin")},
                 {{"--rotation-radius", nullptr}}});
    t.push_back(
        {{"tasks"},
         {"--tasks", "@/tasks.json", "--robot", source("environments/robots/bronchial.yaml"),
          "--mesh", "@/lumen.obj", "--out-dir", "@/tasks", "--time", "0.05", "--quiet"},
         {{"--seed", nullptr},
          {"--jobs", nullptr},
          {"--tolerance", nullptr},
          {"--planner", nullptr}}});
    return t;
  }();
  return table;
}

/// One number as text: mostly ordinary, often an extreme, sometimes raw text.
std::string number(FuzzedDataProvider& in) {
  static const char* const kExtremes[] = {"0",
                                          "-0",
                                          "1",
                                          "-1",
                                          "1e-9",
                                          "1e-300",
                                          "5e-324",
                                          "1e300",
                                          "-1e300",
                                          "1e400",
                                          "inf",
                                          "-inf",
                                          "nan",
                                          "1e6",
                                          "1e9",
                                          "2147483648",
                                          "4294967297",
                                          "9223372036854775808",
                                          "18446744073709551616",
                                          "-2147483649",
                                          "0x10",
                                          " 1",
                                          "1e",
                                          ""};
  switch (in.ConsumeIntegralInRange<int>(0, 3)) {
    case 0:
      return kExtremes[in.ConsumeIntegralInRange<std::size_t>(
          0, sizeof kExtremes / sizeof kExtremes[0] - 1)];
    case 1:
      return std::to_string(in.ConsumeIntegralInRange<long long>(-100000, 100000));
    case 2: {
      std::ostringstream s;
      s.precision(17);
      s << in.ConsumeFloatingPoint<double>();
      return s.str();
    }
    default:
      return in.ConsumeRandomLengthString(24);
  }
}

/// A budget's value: a small count, or one each command refuses (past its range, not a count).
std::string budget(FuzzedDataProvider& in) {
  static const char* const kRefused[] = {"0",         "-1",         "nan", "1e400", "2.5",
                                         "100000001", "4294967297", "",    "1e6x",  "-2147483649"};
  if (in.ConsumeBool()) return std::to_string(in.ConsumeIntegralInRange<int>(1, 20));
  return kRefused[in.ConsumeIntegralInRange<std::size_t>(0,
                                                         sizeof kRefused / sizeof kRefused[0] - 1)];
}

/// A list of numbers, comma-separated: usually as long as the robot has tubes.
std::string list(FuzzedDataProvider& in) {
  const int n = in.ConsumeBool() ? in.ConsumeIntegralInRange<int>(2, 3)
                                 : in.ConsumeIntegralInRange<int>(0, 12);
  std::string out;
  for (int i = 0; i < n; ++i) out += (i == 0 ? "" : ",") + number(in);
  return out;
}

/// `text` with "@" replaced by the scratch folder.
std::string resolve(const std::string& text, const std::string& dir) {
  return text.size() >= 2 && text[0] == '@' && text[1] == '/' ? dir + text.substr(1) : text;
}

/// Checks that an exit 0 reports no null where a value belongs: a NaN or infinity written into
/// the JSON becomes null. Keys that may be null by their documentation are skipped.
void requireValues(const nlohmann::json& j, const std::string& where) {
  static const char* const kMayBeNull[] = {
      "failure", "csv", "direction_error_deg", "waypoint", "message", "json", "trajectory",
      "compare", "reason", "explanation", "clearance", "min_clearance", "snap", "snaps",
      "arc_length", "closest_point", "direction",
      // null by design: no snap (lambda < 1), no closest capsule, a design task's figures that
      // belong to another outcome, a single tube's relative rotation
      "snap_relative_rotation_deg", "snap_relative_angle_deg", "closest_arc_length",
      "closest_tip_mm", "min_clearance_mm", "target_wall_distance_mm", "plan_time_s",
      "relative_rotation_deg", "penetration_tube", "penetration_tube_name",
      // beta without a curved overlap (undefined), its cessation overlap (infinite)
      "beta", "cessation_overlap"};
  if (j.is_object()) {
    for (auto it = j.begin(); it != j.end(); ++it) {
      bool skip = false;
      for (const char* k : kMayBeNull) skip = skip || it.key() == k;
      if (skip) continue;
      if (it->is_null()) {
        std::fprintf(stderr, "finding: exit 0 with a null at %s/%s:\n%s\n", where.c_str(),
                     it.key().c_str(), j.dump(1).c_str());
        std::abort();
      }
      requireValues(*it, where + "/" + it.key());
    }
  } else if (j.is_array()) {
    for (const nlohmann::json& e : j) requireValues(e, where + "[]");
  }
}

/// Runs the command line `args` (program name first) with stdout and stderr captured.
int runCaptured(const std::vector<std::string>& args, std::string& out) {
  std::vector<const char*> argv;
  for (const std::string& a : args) argv.push_back(a.c_str());
  std::ostringstream captured, errors;
  std::streambuf* const old_out = std::cout.rdbuf(captured.rdbuf());
  std::streambuf* const old_err = std::cerr.rdbuf(errors.rdbuf());
  const int code = cannula::cli::run(static_cast<int>(argv.size()), argv.data());
  std::cout.rdbuf(old_out);
  std::cerr.rdbuf(old_err);
  out = captured.str();
  return code;
}

std::string joined(const std::vector<std::string>& args) {
  std::string s;
  for (const std::string& a : args) s += (s.empty() ? "" : " ") + ("'" + a + "'");
  return s;
}

}  // namespace

extern "C" int LLVMFuzzerInitialize(int*, char***) {
  const cannula::fuzz::Scratch& s = scratch();
  s.write("lumen.obj", kLumen);
  s.write("robot.yaml", cannula::fuzz::sourceFile("environments/robots/three_tube.yaml"));
  const std::string scene =
      s.write("scene.yaml",
              "length_unit: mm\nrobot: robot.yaml\n"
              "base_pose: {position: [0, 0, 10]}\n"
              "environment:\n"
              "  - {type: mesh, file: lumen.obj, length_unit: mm, role: lumen}\n"
              "  - {type: box, size: [6, 6, 6], pose: {position: [12, 0, 90]},"
              " role: obstacle}\n");
  s.write("snaps.csv", "overlap_mm,angle_deg\n45,250.5\n51,240.25\n57,233\n63,228.5\n");
  s.write("tasks.json",
          "{\"units\": \"mm\", \"tasks\": [{\"id\": \"a\", \"base_pose\": [[1,0,0,0],[0,1,0,0],"
          "[0,0,1,10],[0,0,0,1]], \"target\": [0, 0, 30]}]}");
  // The trajectory validate re-checks: a plan in the fixture scene, deterministic (a loaded
  // machine must not make it fail: the run would stop before fuzzing, with no input to show).
  const std::string dir = s.folder();
  std::string out;
  const std::vector<std::string> args = {
      "cannula", "plan",         "--scene", scene,   "--target",
      "0,0,30",  "--iterations", "5000",    "--out", dir + "/fixture.json"};
  if (runCaptured(args, out) != 0) {
    std::fprintf(stderr, "fuzz harness: the fixture plan failed: %s\n", out.c_str());
    std::abort();
  }
  return 0;
}

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  FuzzedDataProvider in(data, size);
  const std::vector<Command>& table = commands();
  const Command& c = table[in.ConsumeIntegralInRange<std::size_t>(0, table.size() - 1)];
  const std::string folder = scratch().folder();

  std::vector<std::string> args = {"cannula"};
  args.insert(args.end(), c.words.begin(), c.words.end());
  for (const std::string& f : c.fixed) args.push_back(resolve(f, folder));
  for (const Option& o : c.options) {
    // Left out, the fallback (for a required option), a single number or a list.
    switch (in.ConsumeIntegralInRange<int>(0, 3)) {
      case 0:
        if (o.fallback != nullptr) args.insert(args.end(), {o.name, o.fallback});
        break;
      case 1:
        args.insert(args.end(), {o.name, o.budget ? budget(in) : number(in)});
        break;
      default:
        args.insert(args.end(), {o.name, o.budget ? budget(in) : list(in)});
        break;
    }
  }
  args.push_back("--json");

  // CANNULA_FUZZ_PRINT=1 prints each command line (to reproduce a finding by hand).
  static const bool print = std::getenv("CANNULA_FUZZ_PRINT") != nullptr;
  if (print) std::fprintf(stderr, "command: %s\n", joined(args).c_str());
  std::string out;
  const int code = runCaptured(args, out);
  if (code == 1) {
    std::fprintf(stderr, "finding: internal error (exit 1) for %s\n", joined(args).c_str());
    std::abort();
  }
  nlohmann::json j;
  try {
    j = nlohmann::json::parse(out);
  } catch (const nlohmann::json::exception& e) {
    std::fprintf(stderr, "finding: stdout is not one JSON object (%s) for %s:\n%s\n", e.what(),
                 joined(args).c_str(), out.c_str());
    std::abort();
  }
  if (!j.is_object() || !j.contains("status")) {
    std::fprintf(stderr, "finding: stdout has no status for %s:\n%s\n", joined(args).c_str(),
                 out.c_str());
    std::abort();
  }
  if (code == 0) requireValues(j, c.words.back());
  return 0;
}

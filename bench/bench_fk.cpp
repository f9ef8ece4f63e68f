/// \file
/// Google Benchmark: run time of the forward kinematics (see bench/README.md).
///
///   fk/<robot>/<torsion>/warm   forwardKinematics (limits, links, equilibrium, margin, shape)
///                               along a closed random path, one KinematicsData reused: each
///                               call warm-starts from the previous configuration's solution
///   fk/<robot>/<torsion>/cold   the same calls with data.reset() before each (psi0 = alpha)
///   parts/three_tube/...        the pieces of one 3-tube FK call under transmission torsion:
///                               links + torsion problem, equilibrium (warm and cold), stability
///                               margin, shape
///
/// Usage: bench_fk [--robots-dir DIR] [Google Benchmark flags]
/// DIR defaults to environments/robots of the source tree. Counters: newton_iters is the mean
/// number of Newton iterations per call, not_converged the fraction of calls that failed.

#include <benchmark/benchmark.h>

#include <cstdio>
#include <deque>
#include <exception>
#include <string>
#include <vector>

#include "bench_common.hpp"
#include "cannula/kinematics/equilibrium.hpp"
#include "cannula/kinematics/forward_kinematics.hpp"
#include "cannula/kinematics/jacobian.hpp"
#include "cannula/kinematics/links.hpp"

namespace {

namespace ck = cannula::kinematics;

constexpr std::size_t kPathLength = 4096;  // about 4 s of a 1 kHz controller
constexpr std::uint64_t kPathSeed = 20261214;

/// A robot under one torsion model and the path its benchmarks query.
struct Case {
  std::string robot;    // file stem, e.g. "three_tube"
  std::string torsion;  // "transmission" or "rigid"
  ck::RobotModel model;
  std::vector<ck::Configuration> path;
};

void setCounters(benchmark::State& state, double iterations, double failures) {
  state.counters["newton_iters"] =
      benchmark::Counter(iterations, benchmark::Counter::kAvgIterations);
  state.counters["not_converged"] =
      benchmark::Counter(failures, benchmark::Counter::kAvgIterations);
}

void benchFk(benchmark::State& state, const Case* c, bool warm) {
  ck::KinematicsData data(c->model);
  // One lap first: the timed calls then start in the state a controller would be in.
  for (const ck::Configuration& q : c->path) ck::forwardKinematics(c->model, data, q);
  std::size_t i = 0;
  double iterations = 0, failures = 0;
  for (auto _ : state) {
    if (!warm) data.reset();
    const ck::FkResult r = ck::forwardKinematics(c->model, data, c->path[i]);
    benchmark::DoNotOptimize(r.tip);
    iterations += r.iterations;
    failures += r.status != ck::FkStatus::Ok;
    if (++i == c->path.size()) i = 0;
  }
  setCounters(state, iterations, failures);
}

/// The intermediate results of a warm-started lap, for the benchmarks of the parts.
struct Lap {
  std::vector<std::vector<ck::Link>> links;
  std::vector<ck::TorsionProblem> problems;
  std::vector<ck::TubeVector> psi;  // the equilibrium at each configuration
};

Lap recordLap(const Case& c) {
  ck::KinematicsData data(c.model);
  for (const ck::Configuration& q : c.path) ck::forwardKinematics(c.model, data, q);
  Lap lap;
  for (const ck::Configuration& q : c.path) {
    const ck::FkResult r = ck::forwardKinematics(c.model, data, q);
    lap.links.push_back(data.links);
    lap.problems.push_back(data.problem);
    lap.psi.push_back(r.psi);
  }
  return lap;
}

void benchLinksProblem(benchmark::State& state, const Case* c) {
  ck::KinematicsData data(c->model);
  std::size_t i = 0;
  for (auto _ : state) {
    const ck::Configuration& q = c->path[i];
    ck::computeLinks(c->model, q.translation, data.links);
    ck::buildTorsionProblem(c->model, data.links, q.rotation, data.problem);
    benchmark::DoNotOptimize(data.problem.W.data());
    benchmark::ClobberMemory();
    if (++i == c->path.size()) i = 0;
  }
}

void benchEquilibrium(benchmark::State& state, const Lap* lap, bool warm) {
  const std::size_t n = lap->problems.size();
  std::size_t i = 0;
  double iterations = 0, failures = 0;
  for (auto _ : state) {
    const ck::TorsionProblem& problem = lap->problems[i];
    const ck::TubeVector& start = warm ? lap->psi[i == 0 ? n - 1 : i - 1] : problem.alpha;
    const ck::SolveResult r = ck::solveEquilibrium(problem, start);
    benchmark::DoNotOptimize(r.psi);
    iterations += r.iterations;
    failures += r.status != ck::SolveStatus::Converged;
    if (++i == n) i = 0;
  }
  setCounters(state, iterations, failures);
}

void benchMargin(benchmark::State& state, const Lap* lap) {
  std::size_t i = 0;
  for (auto _ : state) {
    const double margin = ck::stabilityMargin(lap->problems[i], lap->psi[i]);
    benchmark::DoNotOptimize(margin);
    if (++i == lap->psi.size()) i = 0;
  }
}

void benchShape(benchmark::State& state, const Case* c, Lap* lap) {
  ck::KinematicsData data(c->model);
  std::size_t i = 0;
  for (auto _ : state) {
    data.links.swap(lap->links[i]);  // O(1): the links of configuration i, without a copy
    const Eigen::Isometry3d tip = ck::computeShape(c->model, data, lap->psi[i]);
    benchmark::DoNotOptimize(tip);
    data.links.swap(lap->links[i]);
    if (++i == lap->psi.size()) i = 0;
  }
}

/// The tip Jacobian (base frame) after a warm FK call on the path, analytic or by central
/// finite differences; the FK call is not timed (PauseTiming would dominate: instead the FK
/// state of every configuration is recorded once and restored).
void benchJacobian(benchmark::State& state, const Case* c, bool analytic) {
  ck::KinematicsData data(c->model);
  for (const ck::Configuration& q : c->path) ck::forwardKinematics(c->model, data, q);
  std::vector<ck::KinematicsData> states;
  states.reserve(c->path.size());
  for (const ck::Configuration& q : c->path) {
    ck::forwardKinematics(c->model, data, q);
    states.push_back(data);
  }
  std::size_t i = 0;
  ck::Jacobian j;
  for (auto _ : state) {
    if (analytic) {
      ck::tipJacobian(c->model, states[i], ck::Frame::Base, j);
    } else {
      j = ck::tipJacobianFiniteDifference(c->model, c->path[i], states[i].psi, ck::Frame::Base);
    }
    benchmark::DoNotOptimize(j.data());
    benchmark::ClobberMemory();
    if (++i == c->path.size()) i = 0;
  }
}

}  // namespace

int main(int argc, char** argv) {
  std::deque<Case> cases;  // stable addresses for the registered benchmarks
  std::deque<Lap> laps;
  try {
    const std::string dir =
        cannula::bench::takeFlag(argc, argv, "robots-dir", cannula::bench::defaultRobotsDir());
    benchmark::Initialize(&argc, argv);
    if (benchmark::ReportUnrecognizedArguments(argc, argv)) return 1;
    cannula::bench::PathOptions path_options;
    path_options.closed = true;
    for (const char* robot : {"seed_prototype", "three_tube"}) {
      const std::string file = dir + "/" + robot + ".yaml";
      const ck::RobotModel transmission =
          cannula::bench::loadRobotAs(file, ck::TorsionModel::Transmission);
      const std::vector<ck::Configuration> path =
          cannula::bench::randomPath(transmission, kPathLength, kPathSeed, path_options);
      cases.push_back({robot, "transmission", transmission, path});
      cases.push_back(
          {robot, "rigid", cannula::bench::loadRobotAs(file, ck::TorsionModel::Rigid), path});
    }
    for (const Case& c : cases)
      for (const bool warm : {true, false})
        benchmark::RegisterBenchmark(
            ("fk/" + c.robot + "/" + c.torsion + (warm ? "/warm" : "/cold")).c_str(), benchFk, &c,
            warm);
    const Case* three = nullptr;
    for (const Case& c : cases)
      if (c.robot == "three_tube" && c.torsion == "transmission") three = &c;
    laps.push_back(recordLap(*three));
    Lap* lap = &laps.back();
    benchmark::RegisterBenchmark("parts/three_tube/links_and_problem", benchLinksProblem, three);
    benchmark::RegisterBenchmark("parts/three_tube/equilibrium/warm", benchEquilibrium, lap, true);
    benchmark::RegisterBenchmark("parts/three_tube/equilibrium/cold", benchEquilibrium, lap, false);
    benchmark::RegisterBenchmark("parts/three_tube/margin", benchMargin, lap);
    benchmark::RegisterBenchmark("parts/three_tube/shape", benchShape, three, lap);
    for (const Case& c : cases) {
      if (c.torsion != "transmission") continue;
      benchmark::RegisterBenchmark(("jacobian/" + c.robot + "/analytic").c_str(), benchJacobian, &c,
                                   true);
      benchmark::RegisterBenchmark(("jacobian/" + c.robot + "/finite_differences").c_str(),
                                   benchJacobian, &c, false);
    }
    benchmark::AddCustomContext("robots_dir", dir);
    benchmark::AddCustomContext("path",
                                "closed random path, " + std::to_string(three->path.size()) +
                                    " configurations (3-tube), steps <= 0.5 mm and 1 deg, seed " +
                                    std::to_string(kPathSeed));
  } catch (const std::exception& e) {
    std::fprintf(stderr, "bench_fk: %s\n", e.what());
    return 2;
  }
  benchmark::RunSpecifiedBenchmarks();
  benchmark::Shutdown();
  return 0;
}

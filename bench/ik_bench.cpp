/// \file
/// IK benchmark: random reachable targets (the tips of random valid configurations, in the
/// state reached from the seed along a straight motion) for every shipped robot: success rate,
/// median and 95th-percentile time, final error, with the analytic and the finite-difference
/// Jacobian; then error against run time over a tolerance sweep.
///
///     ik_bench [--targets N] [--sweep-targets M] [--robots-dir DIR] [--csv FILE]
///
/// Success: status converged with position error <= 1e-5 m within the 5 ms budget. The seed is
/// every tube extended halfway, rotations zero, in its state turned from rest.

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <ctime>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <thread>

#include "bench_common.hpp"
#include "cannula/kinematics/forward_kinematics.hpp"
#include "cannula/kinematics/inverse_kinematics.hpp"
#include "cannula/kinematics/stability.hpp"

namespace {

using cannula::bench::cpuModel;
using cannula::bench::quantile;

using namespace cannula;
using namespace cannula::kinematics;

struct Row {
  std::string robot, jacobian;
  double tolerance = 0;
  int targets = 0;
  double success = 0, mean_us = 0, median_us = 0, p95_us = 0, median_err = 0, max_err = 0,
         iterations = 0;
};

Row run(const std::string& name, const RobotModel& model, const std::vector<IkTarget>& targets,
        const Configuration& seed, const TubeVector& seed_psi, JacobianMethod method,
        double tolerance) {
  IkOptions options;
  options.jacobian = method;
  options.position_tolerance = tolerance;
  const IkSolver solver(model, options);
  std::vector<double> times, errors;
  int ok = 0;
  long iterations = 0;
  for (const IkTarget& t : targets) {
    const IkResult r = solver.solve(t, seed, seed_psi);
    times.push_back(r.time);
    errors.push_back(r.position_error);
    iterations += r.iterations;
    if (r.status == IkStatus::Converged && r.position_error <= std::max(tolerance, 1e-5)) ++ok;
  }
  Row row;
  row.robot = name;
  row.jacobian = method == JacobianMethod::Analytic ? "analytic" : "finite differences";
  row.tolerance = tolerance;
  row.targets = static_cast<int>(targets.size());
  row.success = 100.0 * ok / static_cast<double>(targets.size());
  double total = 0.0;
  for (double t : times) total += t;
  row.mean_us = total / static_cast<double>(times.size()) * 1e6;
  row.median_us = quantile(times, 0.5) * 1e6;
  row.p95_us = quantile(times, 0.95) * 1e6;
  row.median_err = quantile(errors, 0.5);
  row.max_err = quantile(errors, 1.0);
  row.iterations = static_cast<double>(iterations) / static_cast<double>(targets.size());
  return row;
}

}  // namespace

int main(int argc, char** argv) {
  try {
    const int n_targets = std::stoi(bench::takeFlag(argc, argv, "targets", "10000"));
    const int n_sweep = std::stoi(bench::takeFlag(argc, argv, "sweep-targets", "2000"));
    const std::string dir = bench::takeFlag(argc, argv, "robots-dir", bench::defaultRobotsDir());
    const std::string csv = bench::takeFlag(argc, argv, "csv", "");
    std::vector<std::pair<std::string, std::string>> robots = {
        {"seed prototype (2 tubes)", dir + "/seed_prototype.yaml"},
        {"three_tube (3 tubes)", dir + "/three_tube.yaml"}};
    std::vector<Row> rows;
    for (const auto& [name, path] : robots) {
      const RobotModel model = io::loadRobot(path);
      const Configuration seed = model.midConfiguration();
      const TubeVector seed_psi = turnFromRest(model, seed).final_psi;
      std::mt19937_64 rng(2026);
      std::vector<IkTarget> targets;
      KinematicsData data(model);
      while (static_cast<int>(targets.size()) < n_targets) {
        const Configuration q = randomConfiguration(model, rng);
        const PathResult path = followPath(model, seed, seed_psi, q);
        if (path.status != PathStatus::Completed) continue;
        data.psi = path.final_psi;
        data.has_solution = true;
        const FkResult fk = forwardKinematics(model, data, q);
        if (fk.status != FkStatus::Ok) continue;
        IkTarget t;
        t.position = fk.tip.translation();
        targets.push_back(t);
      }
      rows.push_back(run(name, model, targets, seed, seed_psi, JacobianMethod::Analytic, 1e-6));
      const int n_fd = std::min(n_targets, std::max(1, n_targets / 5));
      const std::vector<IkTarget> fd_targets(targets.begin(), targets.begin() + n_fd);
      rows.push_back(
          run(name, model, fd_targets, seed, seed_psi, JacobianMethod::FiniteDifference, 1e-6));
      const std::vector<IkTarget> sweep(targets.begin(),
                                        targets.begin() + std::min(n_sweep, n_targets));
      for (double tol : {1e-3, 1e-4, 1e-5, 1e-7, 1e-8, 1e-9})
        rows.push_back(run(name, model, sweep, seed, seed_psi, JacobianMethod::Analytic, tol));
    }
    std::time_t now = std::time(nullptr);
    char date[32];
    std::strftime(date, sizeof date, "%Y-%m-%d", std::gmtime(&now));
    std::printf("IK on random reachable targets, %s, %u hardware threads, %s\n\n", date,
                std::thread::hardware_concurrency(), cpuModel().c_str());
    std::printf(
        "| robot | Jacobian | tolerance (m) | targets | success (%%) | mean (us) | median (us) | "
        "p95 (us) | "
        "median error (m) | max error (m) | iterations/query |\n");
    std::printf("|---|---|---|---|---|---|---|---|---|---|---|\n");
    for (const Row& r : rows)
      std::printf("| %s | %s | %.0e | %d | %.2f | %.1f | %.1f | %.1f | %.2e | %.2e | %.1f |\n",
                  r.robot.c_str(), r.jacobian.c_str(), r.tolerance, r.targets, r.success, r.mean_us,
                  r.median_us, r.p95_us, r.median_err, r.max_err, r.iterations);
    if (!csv.empty()) {
      std::ofstream out(csv);
      out << "robot,jacobian,tolerance_m,targets,success_percent,mean_us,median_us,p95_us,"
             "median_error_m,"
             "max_error_m,iterations_per_query\n";
      for (const Row& r : rows)
        out << '"' << r.robot << "\"," << r.jacobian << ',' << r.tolerance << ',' << r.targets
            << ',' << r.success << ',' << r.mean_us << ',' << r.median_us << ',' << r.p95_us << ','
            << r.median_err << ',' << r.max_err << ',' << r.iterations << '\n';
    }
    return 0;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "ik_bench: %s\n", e.what());
    return 2;
  }
}

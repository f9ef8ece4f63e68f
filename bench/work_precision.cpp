/// \file
/// Work-precision study of the torsion equilibrium solvers (see bench/README.md).
///
/// For each robot: M configurations along a random path (steps <= 0.5 mm and 1 deg, the way a
/// 1 kHz controller queries), a reference chain (Newton at tolerance 1e-15, 200 iterations,
/// each solve started from the previous reference), then for each method the whole chain is
/// timed (median of R repetitions, steady_clock), each method warm-starting from its own
/// previous answer, and compared with the reference.
///
/// Columns: equilibrium = q -> psi (links, torsion problem and the solve; the torsionless model
/// needs none of it); FK = q -> tip (equilibrium plus links where not already made, plus the
/// shape). Neither includes the joint-limit check or the stability margin (bench_fk's fk/...
/// benchmarks do). Errors: per configuration max_i |psi_i - psi_ref_i| (rad), and the tip
/// position error |p - p_ref| (m), both shapes from computeShape.
///
/// Usage: work_precision [--robots-dir DIR] [--csv FILE] [--configs M] [--repetitions R]
///                       [--seed S] [--rotation-range-deg D] [--jacobian-csv FILE]
///
/// --jacobian-csv: also the work-precision of the tip Jacobians (base frame) at 500
/// configurations of each robot's path (every (M / 500)-th, equilibria solved to 1e-14): the
/// analytic tipJacobian and central finite differences (tipJacobianFiniteDifference) at steps
/// 1e-3 .. 1e-8 (m and rad), against a Richardson extrapolation of finite differences at
/// 1e-5 and 5e-6 (truncation O(h^4); round-off of the tip over h, about 1e-11 relative; wrong
/// where a step crosses a section boundary, where FK is not smooth, or a snap). Error:
/// max |J - J_ref| / max |J_ref| per configuration, median, 95th percentile (nearest rank) and
/// max over the configurations; time: mean per call (steady_clock over all configurations).
/// Columns: robot,method,step,time_ns,err_median,err_p95,err_max,configs

#include <unistd.h>

#include <Eigen/Cholesky>
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <ctime>
#include <exception>
#include <fstream>
#include <functional>
#include <string>
#include <utility>
#include <vector>

#include "bench_common.hpp"
#include "cannula/kinematics/equilibrium.hpp"
#include "cannula/kinematics/forward_kinematics.hpp"
#include "cannula/kinematics/jacobian.hpp"
#include "cannula/kinematics/links.hpp"

namespace {

using cannula::bench::cpuModel;

namespace ck = cannula::kinematics;

/// A jump of the reference psi between consecutive configurations larger than this (rad) is
/// counted as a snap; a method whose psi is further than this from the reference is on another
/// branch there.
constexpr double kBranchThreshold = 0.1;

/// What one method produced along the chain.
struct Chain {
  std::vector<ck::TubeVector> psi;
  std::vector<Eigen::Vector3d> tip;  // m; filled by the FK runs
  long iterations = 0;
  long failures = 0;  // NotConverged
};

struct Row {
  std::string robot, method, setting, label;
  double time_equilibrium_ns = 0, time_fk_ns = 0;
  double psi_err_max = 0, psi_err_median = 0, tip_err_max = 0;
  double mean_iterations = 0;
  long failures = 0, off_branch = 0, unstable = 0;
};

double median(std::vector<double> v) {
  std::sort(v.begin(), v.end());
  const std::size_t n = v.size();
  return n % 2 ? v[n / 2] : 0.5 * (v[n / 2 - 1] + v[n / 2]);
}

/// One method: how to run its chain (with or without the shape) and what it produced.
struct Method {
  Row row;
  std::function<void(Chain&, bool)> run;
  Chain eq, fk;                      // outputs of the last equilibrium-only and FK runs
  std::vector<double> eq_ns, fk_ns;  // time per configuration of each repetition
};

/// Time per configuration (ns) of one run of the whole chain.
double timeRun(Method& method, bool shape, std::size_t m) {
  Chain& chain = shape ? method.fk : method.eq;
  chain.iterations = 0;
  chain.failures = 0;
  const auto t0 = std::chrono::steady_clock::now();
  method.run(chain, shape);
  const auto t1 = std::chrono::steady_clock::now();
  return std::chrono::duration<double, std::nano>(t1 - t0).count() / static_cast<double>(m);
}

double memoryGiB() {
  std::ifstream in("/proc/meminfo");
  std::string key;
  double kib = 0;
  while (in >> key) {
    if (key == "MemTotal:") {
      in >> kib;
      return kib / (1024.0 * 1024.0);
    }
    in.ignore(1 << 10, '\n');
  }
  return 0;
}

std::string now() {
  const std::time_t t = std::time(nullptr);
  char text[64];
  std::strftime(text, sizeof text, "%Y-%m-%d %H:%M UTC", std::gmtime(&t));
  return text;
}

double infDistance(const ck::TubeVector& a, const ck::TubeVector& b) {
  return (a - b).cwiseAbs().maxCoeff();
}

/// Runs every method on one robot and appends a row per method.
void study(const std::string& robot, const std::string& file, std::size_t m, int repetitions,
           std::uint64_t seed, double rotation_half_range, std::vector<Row>& rows) {
  const ck::RobotModel model = cannula::bench::loadRobotAs(file, ck::TorsionModel::Transmission);
  cannula::bench::PathOptions path_options;
  path_options.rotation_half_range = rotation_half_range;
  const std::vector<ck::Configuration> path =
      cannula::bench::randomPath(model, m, seed, path_options);
  ck::KinematicsData data(model);

  // The reference chain, with its own quality checks.
  ck::SolverOptions reference_options;
  reference_options.tolerance = 1e-15;
  reference_options.max_iterations = 200;
  std::vector<ck::TubeVector> psi_ref(m);
  std::vector<Eigen::Vector3d> tip_ref(m);
  long ref_not_converged = 0, ref_unstable = 0, snaps = 0;
  double ref_residual = 0;  // largest Newton step left at the reference (rad)
  for (std::size_t i = 0; i < m; ++i) {
    const ck::Configuration& q = path[i];
    const ck::SolveResult r =
        ck::solveAt(model, data, q, i == 0 ? q.rotation : psi_ref[i - 1], reference_options);
    psi_ref[i] = r.psi;
    ref_not_converged += r.status != ck::SolveStatus::Converged;
    const Eigen::LLT<ck::TubeMatrix> llt(ck::hessian(data.problem, r.psi));
    if (llt.info() != Eigen::Success) {
      ++ref_unstable;
    } else {
      const ck::TubeVector step = llt.solve(ck::gradient(data.problem, r.psi));
      ref_residual = std::max(ref_residual, step.cwiseAbs().maxCoeff());
    }
    if (i > 0 && infDistance(psi_ref[i], psi_ref[i - 1]) > kBranchThreshold) ++snaps;
    tip_ref[i] = ck::computeShape(model, data, r.psi).translation();
  }
  std::printf(
      "- %s: %zu configurations; reference: %ld not converged to 1e-15 within 200 iterations "
      "(round-off), %ld not a stable minimum, largest remaining Newton step %.1e rad, %ld snaps "
      "(psi jumps > %.1f rad between consecutive configurations)\n",
      robot.c_str(), m, ref_not_converged, ref_unstable, ref_residual, snaps, kBranchThreshold);

  auto evaluate = [&](Row row, double eq_ns, double fk_ns, const Chain& eq_chain,
                      const Chain& fk_chain) {
    row.robot = robot;
    row.time_equilibrium_ns = eq_ns;
    row.time_fk_ns = fk_ns;
    std::vector<double> err(m);
    for (std::size_t i = 0; i < m; ++i) {
      err[i] = infDistance(eq_chain.psi[i], psi_ref[i]);
      row.psi_err_max = std::max(row.psi_err_max, err[i]);
      row.off_branch += err[i] > kBranchThreshold;
      row.tip_err_max = std::max(row.tip_err_max, (fk_chain.tip[i] - tip_ref[i]).norm());
      // Is the answer a stable minimum (positive definite Hessian)?
      ck::computeLinks(model, path[i].translation, data.links);
      ck::buildTorsionProblem(model, data.links, path[i].rotation, data.problem);
      const Eigen::LLT<ck::TubeMatrix> llt(ck::hessian(data.problem, eq_chain.psi[i]));
      row.unstable += llt.info() != Eigen::Success;
    }
    row.psi_err_median = median(err);
    row.mean_iterations = static_cast<double>(eq_chain.iterations) / static_cast<double>(m);
    row.failures = eq_chain.failures;
    rows.push_back(row);
  };
  std::vector<Method> methods;
  auto add = [&](const char* method, std::string setting, std::string label,
                 std::function<void(Chain&, bool)> run) {
    Method entry;
    entry.row.method = method;
    entry.row.setting = std::move(setting);
    entry.row.label = std::move(label);
    entry.run = std::move(run);
    for (Chain* c : {&entry.eq, &entry.fk}) {
      c->psi.resize(m);
      c->tip.resize(m);
    }
    methods.push_back(std::move(entry));
  };

  // Newton, as forwardKinematics chains it: from the previous answer when it converged.
  const std::pair<double, const char*> tolerances[] = {{1e-2, "1e-2"},   {1e-4, "1e-4"},
                                                       {1e-6, "1e-6"},   {1e-8, "1e-8"},
                                                       {1e-10, "1e-10"}, {1e-12, "1e-12"}};
  for (const auto& [tolerance, setting] : tolerances) {
    ck::SolverOptions options;
    options.tolerance = tolerance;
    const bool is_default = tolerance == ck::SolverOptions{}.tolerance;
    add("newton", setting, std::string("Newton, tol ") + setting + (is_default ? " (default)" : ""),
        [&, options](Chain& out, bool shape) {
          ck::TubeVector previous;
          bool has = false;
          for (std::size_t i = 0; i < m; ++i) {
            const ck::Configuration& q = path[i];
            const ck::SolveResult r =
                ck::solveAt(model, data, q, has ? previous : q.rotation, options);
            has = r.status == ck::SolveStatus::Converged;
            if (has) previous = r.psi;
            out.failures += !has;
            out.iterations += r.iterations;
            out.psi[i] = r.psi;
            if (shape) out.tip[i] = ck::computeShape(model, data, r.psi).translation();
          }
        });
  }

  // The seed's 5th-order Taylor method (2 tubes), chaining its own previous psi_1.
  if (model.tubeCount() == 2) {
    add("seed_taylor", "order5", "seed Taylor (5th order)", [&](Chain& out, bool shape) {
      double previous = path[0].rotation[0];
      for (std::size_t i = 0; i < m; ++i) {
        const ck::Configuration& q = path[i];
        ck::computeLinks(model, q.translation, data.links);
        ck::buildTorsionProblem(model, data.links, q.rotation, data.problem);
        const ck::SolveResult r = ck::solveSeedTaylor(data.problem, previous);
        previous = r.psi[0];
        out.failures += r.status != ck::SolveStatus::Converged;
        out.iterations += r.iterations;
        out.psi[i] = r.psi;
        if (shape) out.tip[i] = ck::computeShape(model, data, r.psi).translation();
      }
    });
  }

  // Torsionless: psi = alpha.
  add("torsionless", "none", "torsionless (psi = alpha)", [&](Chain& out, bool shape) {
    for (std::size_t i = 0; i < m; ++i) {
      const ck::Configuration& q = path[i];
      out.psi[i] = q.rotation;
      if (shape) {
        ck::computeLinks(model, q.translation, data.links);
        out.tip[i] = ck::computeShape(model, data, q.rotation).translation();
      }
    }
  });

  // Repetitions interleaved over the methods, so that a slow spell of the machine spreads over
  // all of them instead of biasing one.
  for (int r = 0; r < repetitions; ++r)
    for (Method& method : methods) {
      method.eq_ns.push_back(timeRun(method, false, m));
      method.fk_ns.push_back(timeRun(method, true, m));
    }
  for (const Method& method : methods)
    evaluate(method.row, median(method.eq_ns), median(method.fk_ns), method.eq, method.fk);
}

/// The Jacobian study of --jacobian-csv (see the file comment).
void jacobianStudy(const std::string& robot, const std::string& file, std::size_t m,
                   std::uint64_t seed, double rotation_half_range, std::FILE* out) {
  const ck::RobotModel model = cannula::bench::loadRobotAs(file, ck::TorsionModel::Transmission);
  cannula::bench::PathOptions path_options;
  path_options.rotation_half_range = rotation_half_range;
  const std::vector<ck::Configuration> path =
      cannula::bench::randomPath(model, m, seed, path_options);
  const std::size_t stride = std::max<std::size_t>(1, m / 500);
  ck::KinematicsData data(model);
  ck::SolverOptions tight;
  tight.tolerance = 1e-14;
  struct Point {
    ck::Configuration q;
    ck::TubeVector psi;
    ck::Jacobian reference;
  };
  std::vector<Point> points;
  ck::FiniteDifferenceOptions fd;
  fd.solver = tight;
  auto finite = [&](const Point& p, double h) {
    fd.translation_step = h;
    fd.rotation_step = h;
    return ck::tipJacobianFiniteDifference(model, p.q, p.psi, ck::Frame::Base, fd);
  };
  for (std::size_t i = 0; i < path.size(); ++i) {
    const ck::FkResult fk = ck::forwardKinematics(model, data, path[i], tight);
    if (i % stride != 0 || fk.status != ck::FkStatus::Ok || !fk.stable) continue;
    Point p{path[i], fk.psi, {}};
    const ck::Jacobian coarse = finite(p, 1e-5), fine = finite(p, 5e-6);
    p.reference = (4.0 * fine - coarse) / 3.0;
    points.push_back(p);
  }
  auto relative = [](const ck::Jacobian& J, const ck::Jacobian& ref) {
    return (J - ref).cwiseAbs().maxCoeff() / std::max(ref.cwiseAbs().maxCoeff(), 1e-300);
  };
  auto row = [&](const char* method, const char* step,
                 const std::function<ck::Jacobian(const Point&)>& jacobian) {
    std::vector<double> err;
    const auto t0 = std::chrono::steady_clock::now();
    for (const Point& p : points) err.push_back(relative(jacobian(p), p.reference));
    const auto t1 = std::chrono::steady_clock::now();
    const double ns = std::chrono::duration<double, std::nano>(t1 - t0).count() /
                      static_cast<double>(std::max<std::size_t>(1, points.size()));
    std::sort(err.begin(), err.end());
    const double worst = err.empty() ? 0.0 : err.back();
    const double p95 =
        err.empty() ? 0.0 : err[static_cast<std::size_t>(std::ceil(0.95 * err.size())) - 1];
    std::fprintf(out, "%s,%s,%s,%.1f,%.6e,%.6e,%.6e,%zu\n", robot.c_str(), method, step, ns,
                 median(err), p95, worst, points.size());
  };
  // Analytic: FK at the stored equilibrium (no solve left to do) plus tipJacobian, timed together
  // with the FK so that the row compares with the finite differences' own solves; the FK part
  // alone is timed as "fk_only".
  row("fk_only", "none", [&](const Point& p) {
    data.psi = p.psi;
    data.has_solution = true;
    ck::forwardKinematics(model, data, p.q, tight);
    return p.reference;
  });
  row("analytic", "none", [&](const Point& p) {
    data.psi = p.psi;
    data.has_solution = true;
    ck::forwardKinematics(model, data, p.q, tight);
    ck::Jacobian J;
    ck::tipJacobian(model, data, ck::Frame::Base, J);
    return J;
  });
  for (const char* step : {"1e-3", "1e-4", "1e-5", "1e-6", "1e-7", "1e-8"}) {
    const double h = std::stod(step);
    row("finite_differences", step, [&](const Point& p) { return finite(p, h); });
  }
}

}  // namespace

int main(int argc, char** argv) {
  try {
    namespace cb = cannula::bench;
    const std::string dir = cb::takeFlag(argc, argv, "robots-dir", cb::defaultRobotsDir());
    const std::string csv = cb::takeFlag(argc, argv, "csv", "");
    const long m = std::stol(cb::takeFlag(argc, argv, "configs", "20000"));
    const int repetitions = std::stoi(cb::takeFlag(argc, argv, "repetitions", "5"));
    const std::uint64_t seed = std::stoull(cb::takeFlag(argc, argv, "seed", "20261214"));
    const double range_deg = std::stod(cb::takeFlag(argc, argv, "rotation-range-deg", "180"));
    const std::string jacobian_csv = cb::takeFlag(argc, argv, "jacobian-csv", "");
    if (argc > 1) throw cannula::Error(std::string("unknown argument: ") + argv[1]);
    if (m < 2 || repetitions < 1 || !(range_deg >= 0))
      throw cannula::Error("--configs >= 2, --repetitions >= 1, --rotation-range-deg >= 0");

#ifdef NDEBUG
    const char* build = "NDEBUG";
#else
    const char* build = "assertions on (not a Release build: timings are not representative)";
#endif
    std::printf("# Work-precision of the torsion equilibrium\n\n");
    std::printf("- date: %s\n", now().c_str());
    std::printf("- machine: %ld cores (nproc), %.1f GiB, CPU \"%s\"\n",
                sysconf(_SC_NPROCESSORS_ONLN), memoryGiB(), cpuModel().c_str());
    std::printf("- compiler: %s, %s\n", __VERSION__, build);
    std::printf(
        "- path: random waypoints (rotations within +-%.0f deg), steps <= 0.5 mm and 1 deg, "
        "seed %llu; times: median of %d repetitions of the whole chain, per configuration\n",
        range_deg, static_cast<unsigned long long>(seed), repetitions);

    std::vector<Row> rows;
    for (const char* robot : {"seed_prototype", "three_tube"})
      study(robot, dir + "/" + robot + ".yaml", static_cast<std::size_t>(m), repetitions, seed,
            range_deg * cb::kPi / 180, rows);

    std::printf(
        "\n| robot | method | equilibrium (ns/call) | FK (ns/call) | mean iterations | "
        "not converged | psi err max (rad) | psi err median (rad) | off branch | not a minimum | "
        "tip err max (m) |\n|---|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|\n");
    for (const Row& r : rows)
      std::printf("| %s | %s | %.0f | %.0f | %.2f | %ld | %.1e | %.1e | %ld | %ld | %.1e |\n",
                  r.robot.c_str(), r.label.c_str(), r.time_equilibrium_ns, r.time_fk_ns,
                  r.mean_iterations, r.failures, r.psi_err_max, r.psi_err_median, r.off_branch,
                  r.unstable, r.tip_err_max);
    std::printf(
        "\nAll columns count or measure the %ld configurations of each robot. off branch: where "
        "psi is more than %.1f rad from the reference (another equilibrium branch); not a "
        "minimum: where the Hessian at the answer is not positive definite.\n",
        m, kBranchThreshold);

    if (!csv.empty()) {
      std::FILE* f = std::fopen(csv.c_str(), "w");
      if (!f) throw cannula::Error(csv + ": expected a writable CSV path, got an error");
      std::fprintf(f,
                   "robot,method,setting,time_equilibrium_ns,time_fk_ns,psi_err_max_rad,"
                   "psi_err_median_rad,tip_err_max_m\n");
      for (const Row& r : rows)
        std::fprintf(f, "%s,%s,%s,%.1f,%.1f,%.6e,%.6e,%.6e\n", r.robot.c_str(), r.method.c_str(),
                     r.setting.c_str(), r.time_equilibrium_ns, r.time_fk_ns, r.psi_err_max,
                     r.psi_err_median, r.tip_err_max);
      std::fclose(f);
    }
    if (!jacobian_csv.empty()) {
      std::FILE* f = std::fopen(jacobian_csv.c_str(), "w");
      if (!f) throw cannula::Error(jacobian_csv + ": expected a writable CSV path, got an error");
      std::fprintf(f, "robot,method,step,time_ns,err_median,err_p95,err_max,configs\n");
      for (const char* robot : {"seed_prototype", "three_tube"})
        jacobianStudy(robot, dir + "/" + robot + ".yaml", static_cast<std::size_t>(m), seed,
                      range_deg * cb::kPi / 180, f);
      std::fclose(f);
    }
    return 0;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "work_precision: %s\n", e.what());
    return 2;
  }
}

/// \file
/// The Cosserat model (cosserat.hpp): error against run time for its integrator settings, the
/// cost of its analytic Jacobian, and how far its tip is from the seed model's over the
/// workspace of the shipped robots (see bench/README.md, "Cosserat").
///
/// For each robot (seed_prototype, three_tube, bronchial; each loaded with torsion: cosserat):
/// M configurations along a random path (steps <= 0.5 mm and 1 deg, rotations within +-pi: the
/// way a 1 kHz controller queries), a reference chain at 640 steps per radian with steps of at
/// most 0.5 mm, Newton tolerance 1e-14, each solve warm-started from the previous one. Then for
/// each setting (steps_per_radian) the chain is timed with forwardKinematics warm-started from
/// its own previous answer (median of R repetitions, steady_clock; the joint-limit check, the
/// stability margin and the shape are included: a complete FK call), and its tip positions
/// compared with the reference's. Configurations where the chain's psi is more than 0.1 rad from
/// the reference's (another branch after a snap) are counted, not compared.
///
/// Jacobian: the mean time of tipJacobian (analytic, base frame) over the path at the default
/// setting, against the mean warm FK time there.
///
/// Model difference: the seed (transmission) model's tip along the same path (its own warm
/// chain) against the Cosserat reference: median, 95th percentile and max of |p_seed - p_cos|
/// where both are on the same branch (psi within 1 rad).
///
/// Usage: cosserat_bench [--robots-dir DIR] [--csv FILE] [--diff-csv FILE] [--configs M]
///                       [--repetitions R] [--seed S]
/// Settings: the default (15 steps per radian, steps <= 10 mm), max_step alone (5, 20 mm)
/// and steps_per_radian alone (2 to 40 with max_step 1 m, i.e. unbounded).
/// CSV columns: robot,steps_per_radian,max_step_m,fk_ns,jacobian_ns,err_median,err_p95,
/// err_max,compared,other_branch. Model-difference CSV:
/// robot,diff_median,diff_p95,diff_max,compared, other_branch.

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <ctime>
#include <exception>
#include <fstream>
#include <string>
#include <vector>

#include "bench_common.hpp"
#include "cannula/kinematics/forward_kinematics.hpp"
#include "cannula/kinematics/jacobian.hpp"

namespace {

namespace ck = cannula::kinematics;
using cannula::bench::quantile;

constexpr double kBranchThreshold = 0.1;
/// The two models' psi differ by tenths of a radian on the same branch; a branch jump is ~pi.
constexpr double kModelBranchThreshold = 1.0;

ck::RobotModel cosseratRobot(const std::string& path, double steps, double max_step) {
  ck::RobotSpec spec = cannula::io::parseRobotSpec(cannula::bench::readFile(path), path);
  spec.torsion = ck::TorsionModel::Cosserat;
  spec.cosserat.steps_per_radian = steps;
  spec.cosserat.max_step = max_step;
  return ck::RobotModel(spec);
}

struct Chain {
  std::vector<Eigen::Vector3d> tips;
  std::vector<ck::TubeVector> psi;
  double ns_per_call = 0.0;
};

Chain runChain(const ck::RobotModel& model, const std::vector<ck::Configuration>& path,
               const ck::SolverOptions& solver, int repetitions) {
  Chain out;
  std::vector<double> times;
  for (int r = 0; r < repetitions; ++r) {
    ck::KinematicsData data(model);
    std::vector<Eigen::Vector3d> tips;
    std::vector<ck::TubeVector> psi;
    tips.reserve(path.size());
    psi.reserve(path.size());
    const auto t0 = std::chrono::steady_clock::now();
    for (const ck::Configuration& q : path) {
      const ck::FkResult fk = ck::forwardKinematics(model, data, q, solver);
      tips.push_back(fk.tip.translation());
      psi.push_back(fk.psi);
    }
    const auto t1 = std::chrono::steady_clock::now();
    times.push_back(std::chrono::duration<double, std::nano>(t1 - t0).count() /
                    static_cast<double>(path.size()));
    out.tips = std::move(tips);
    out.psi = std::move(psi);
  }
  out.ns_per_call = quantile(times, 0.5);
  return out;
}

struct Comparison {
  std::vector<double> errors;
  int other_branch = 0;
};

Comparison compare(const Chain& a, const Chain& ref, double threshold) {
  Comparison c;
  for (std::size_t k = 0; k < ref.tips.size(); ++k) {
    if ((a.psi[k] - ref.psi[k]).cwiseAbs().maxCoeff() > threshold) {
      ++c.other_branch;
      continue;
    }
    c.errors.push_back((a.tips[k] - ref.tips[k]).norm());
  }
  return c;
}

double jacobianNs(const ck::RobotModel& model, const std::vector<ck::Configuration>& path) {
  ck::KinematicsData data(model);
  ck::Jacobian J;
  double total = 0.0;
  int calls = 0;
  for (const ck::Configuration& q : path) {
    const ck::FkResult fk = ck::forwardKinematics(model, data, q);
    if (!fk.stable || fk.status != ck::FkStatus::Ok) continue;
    const auto t0 = std::chrono::steady_clock::now();
    const bool ok = ck::tipJacobian(model, data, ck::Frame::Base, J);
    const auto t1 = std::chrono::steady_clock::now();
    if (!ok) continue;
    total += std::chrono::duration<double, std::nano>(t1 - t0).count();
    ++calls;
  }
  return calls > 0 ? total / calls : std::nan("");
}

}  // namespace

int main(int argc, char** argv) {
  try {
    const std::string dir =
        cannula::bench::takeFlag(argc, argv, "robots-dir", cannula::bench::defaultRobotsDir());
    const std::string csv_path = cannula::bench::takeFlag(argc, argv, "csv", "");
    const std::string diff_path = cannula::bench::takeFlag(argc, argv, "diff-csv", "");
    const auto configs = static_cast<std::size_t>(
        std::stoul(cannula::bench::takeFlag(argc, argv, "configs", "2000")));
    const int repetitions = std::stoi(cannula::bench::takeFlag(argc, argv, "repetitions", "5"));
    const auto seed =
        static_cast<std::uint64_t>(std::stoull(cannula::bench::takeFlag(argc, argv, "seed", "7")));
    if (argc > 1) throw cannula::Error(std::string("unknown argument: ") + argv[1]);

    std::ofstream csv, diff;
    if (!csv_path.empty()) {
      csv.open(csv_path);
      csv << "robot,steps_per_radian,max_step_m,fk_ns,jacobian_ns,err_median,err_p95,err_max,"
             "compared,"
             "other_branch\n";
    }
    if (!diff_path.empty()) {
      diff.open(diff_path);
      diff << "robot,diff_median,diff_p95,diff_max,compared,other_branch\n";
    }
    std::printf("# cosserat_bench, %s, %zu configurations, %d repetitions\n",
                cannula::bench::cpuModel().c_str(), configs, repetitions);
    ck::SolverOptions reference_solver;
    reference_solver.tolerance = 1e-14;
    reference_solver.max_iterations = 200;
    for (const char* name : {"seed_prototype", "three_tube", "bronchial"}) {
      const std::string path = dir + "/" + name + ".yaml";
      const ck::RobotModel defaults = cosseratRobot(path, 15.0, 0.01);
      const std::vector<ck::Configuration> qs = cannula::bench::randomPath(defaults, configs, seed);
      const Chain ref = runChain(cosseratRobot(path, 640.0, 0.5e-3), qs, reference_solver, 1);
      std::printf("\n%s (Cosserat; reference 640 steps/rad, steps <= 0.5 mm)\n", name);
      std::printf("%8s %8s %10s %12s %12s %12s %12s %8s %6s\n", "steps", "max_mm", "fk_ns",
                  "jacobian_ns", "err_med_m", "err_p95_m", "err_max_m", "compared", "other");
      // (steps per radian, max step in m): the default, max_step alone, steps_per_radian alone.
      const std::pair<double, double> settings[] = {
          {15.0, 0.01}, {15.0, 0.005}, {15.0, 0.02}, {2.0, 1.0},  {3.0, 1.0},
          {5.0, 1.0},   {10.0, 1.0},   {15.0, 1.0},  {20.0, 1.0}, {40.0, 1.0}};
      for (const auto& [steps, max_step] : settings) {
        const ck::RobotModel model = cosseratRobot(path, steps, max_step);
        const Chain chain = runChain(model, qs, {}, repetitions);
        const Comparison c = compare(chain, ref, kBranchThreshold);
        const bool is_default = steps == 15.0 && max_step == 0.01;
        const double jac = is_default ? jacobianNs(model, qs) : std::nan("");
        std::printf("%8.0f %8.3f %10.0f %12.0f %12.3g %12.3g %12.3g %8zu %6d\n", steps,
                    max_step * 1e3, chain.ns_per_call, jac, quantile(c.errors, 0.5),
                    quantile(c.errors, 0.95), quantile(c.errors, 1.0), c.errors.size(),
                    c.other_branch);
        if (csv.is_open())
          csv << name << ',' << steps << ',' << max_step << ',' << chain.ns_per_call << ',' << jac
              << ',' << quantile(c.errors, 0.5) << ',' << quantile(c.errors, 0.95) << ','
              << quantile(c.errors, 1.0) << ',' << c.errors.size() << ',' << c.other_branch << '\n';
      }
      const ck::RobotModel seed_model =
          cannula::bench::loadRobotAs(path, ck::TorsionModel::Transmission);
      const Chain seed_chain = runChain(seed_model, qs, {}, 1);
      const Comparison d = compare(seed_chain, ref, kModelBranchThreshold);
      std::printf(
          "seed model vs Cosserat tip: median %.3g m, p95 %.3g m, max %.3g m "
          "(%zu compared, %d on another branch)\n",
          quantile(d.errors, 0.5), quantile(d.errors, 0.95), quantile(d.errors, 1.0),
          d.errors.size(), d.other_branch);
      if (diff.is_open())
        diff << name << ',' << quantile(d.errors, 0.5) << ',' << quantile(d.errors, 0.95) << ','
             << quantile(d.errors, 1.0) << ',' << d.errors.size() << ',' << d.other_branch << '\n';
    }
    return 0;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "cosserat_bench: %s\n", e.what());
    return 2;
  }
}

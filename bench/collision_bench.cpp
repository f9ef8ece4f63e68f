/// \file
/// Collision benchmark: CollisionChecker::collides and ::clearance of the three-tube robot's
/// capsule backbone against airway meshes, at capsule lengths 0.5, 1, 2, 4 and 8 mm.
///
///     collision_bench [--airways DIR] [--robot FILE] [--configs N] [--free-configs M]
///                     [--free-draws D] [--repeats R] [--csv FILE]
///
/// Meshes: the real airways DIR/medmpd/patient1..5/airway.stl (mm, RAS; the Med-MPD data, which
/// is never copied into the repository: the folder is read where it lies, by default
/// CANNULA_SOURCE_DIR/../shared/data/airways, and left out with a message when absent), then a
/// synthetic mesh: environments/airways/bronchial_tree.stl (mm) when present, else a bent tube
/// (bentTubeMesh: 40 mm bend radius, 6 mm tube radius, 120 degrees, 256 x 512).
///
/// Base poses: every task's base_pose in the patient's tasks.json (mm -> m); for the synthetic
/// mesh the base pose of environments/airways/bronchial_tree.yaml when that scene loads, else the
/// identity (the bent tube starts at the origin along +z, like the robot).
///
/// Per mesh, two sample sets. "random": N random configurations (randomConfiguration, seed 2026;
/// those whose forward kinematics does not converge are redrawn), configuration i at base pose
/// i mod (number of poses). Nearly all of them leave the airways (the robot reaches up to 310 mm),
/// so "free" adds up to M collision-free ones (--free-configs M, default 200; seed 2027, draw j at
/// pose j mod (number of poses), kept when the 0.5 mm chain does not collide; at most
/// --free-draws draws, default 200000): the states a planner keeps. For each sample, the capsule
/// chain at every capsule length (same configurations and poses for all lengths, lengths
/// interleaved per sample). Each sample's time per call is the steady_clock time of R consecutive
/// calls divided by R, the smallest of 3 such batches (after one untimed call; R = --repeats,
/// default 10); median and 95th percentile over the samples. One MeshObstacle and one
/// CollisionChecker per mesh.

#include <algorithm>
#include <cctype>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <ctime>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <limits>
#include <random>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

#include "bench_common.hpp"
#include "cannula/environment/capsules.hpp"
#include "cannula/environment/collision.hpp"
#include "cannula/environment/mesh.hpp"
#include "cannula/environment/primitives.hpp"
#include "cannula/environment/scene.hpp"
#include "cannula/io/robot_file.hpp"
#include "cannula/kinematics/forward_kinematics.hpp"
#include "cannula/kinematics/sampling.hpp"

namespace {

using cannula::bench::cpuModel;
using cannula::bench::quantile;

namespace fs = std::filesystem;
using namespace cannula;
using namespace cannula::environment;
using namespace cannula::kinematics;
using Clock = std::chrono::steady_clock;

constexpr double kCapsuleLengthsMm[] = {0.5, 1.0, 2.0, 4.0, 8.0};
constexpr int kLengths = sizeof(kCapsuleLengthsMm) / sizeof(kCapsuleLengthsMm[0]);

struct MeshCase {
  std::string name;
  TriangleMesh mesh;
  std::vector<Eigen::Isometry3d> poses;  // world <- base, m
};

struct Row {
  std::string mesh, set;
  std::size_t triangles = 0;
  int poses = 0, samples = 0;
  double build_ms = 0;
  double length_mm = 0;
  double capsules_median = 0, max_error_mm = 0, collision_percent = 0;
  double collides_median_us = 0, collides_p95_us = 0, clearance_median_us = 0, clearance_p95_us = 0,
         sweep_median_us = 0;
  double free_clearance_median_mm = 0;  // median clearance of the collision-free samples
  int disagreements = 0;                // collides() != clearance().in_collision
};

/// Every "base_pose" of a tasks.json: 4 rows of 4 numbers, translation in mm (returned in m).
std::vector<Eigen::Isometry3d> readBasePoses(const std::string& path) {
  std::ifstream in(path);
  if (!in) throw Error(path + ": expected a readable tasks.json, got an error opening it");
  std::ostringstream buffer;
  buffer << in.rdbuf();
  const std::string text = buffer.str();
  std::vector<Eigen::Isometry3d> poses;
  const std::string key = "\"base_pose\"";
  for (std::size_t at = text.find(key); at != std::string::npos; at = text.find(key, at + 1)) {
    const char* p = text.c_str() + at + key.size();
    double v[16];
    for (double& x : v) {
      while (*p != '\0' &&
             !(std::isdigit(static_cast<unsigned char>(*p)) || *p == '-' || *p == '+' || *p == '.'))
        ++p;
      char* end = nullptr;
      x = std::strtod(p, &end);
      if (end == p) throw Error(path + ": expected 16 numbers after \"base_pose\", got fewer");
      p = end;
    }
    Eigen::Matrix4d m;
    for (int r = 0; r < 4; ++r)
      for (int c = 0; c < 4; ++c) m(r, c) = v[4 * r + c];
    const Eigen::Matrix3d rot = m.topLeftCorner<3, 3>();
    if ((rot.transpose() * rot - Eigen::Matrix3d::Identity()).norm() > 1e-4 ||
        rot.determinant() < 0 || m.row(3) != Eigen::RowVector4d(0, 0, 0, 1))
      throw Error(path + ": expected a rigid 4x4 base_pose, got another matrix");
    Eigen::Isometry3d pose = Eigen::Isometry3d::Identity();
    pose.linear() = Eigen::Quaterniond(rot).normalized().toRotationMatrix();
    pose.translation() = 1e-3 * m.block<3, 1>(0, 3);
    poses.push_back(pose);
  }
  if (poses.empty()) throw Error(path + ": expected at least one base_pose, got none");
  return poses;
}

/// Per-call time (s) of `call`: after one untimed call, the smallest over kBatches batches of
/// the mean of `repeats` consecutive calls (the minimum drops batches that another process
/// preempted on a loaded machine).
constexpr int kBatches = 3;
template <typename F>
double perCall(int repeats, F&& call) {
  call();
  double best = std::numeric_limits<double>::infinity();
  for (int b = 0; b < kBatches; ++b) {
    const auto t0 = Clock::now();
    for (int r = 0; r < repeats; ++r) call();
    const auto t1 = Clock::now();
    best = std::min(best, std::chrono::duration<double>(t1 - t0).count() / repeats);
  }
  return best;
}

struct Sample {
  Configuration q;
  int pose = 0;
};

/// Up to `count` samples: random configurations whose forward kinematics converges, sample i at
/// base pose i mod (number of poses); with `free_only` only those whose 0.5 mm capsule chain
/// is collision-free (rejection, at most `max_draws` draws).
std::vector<Sample> drawSamples(const MeshCase& mc, const RobotModel& model,
                                CollisionChecker& checker, int count, std::uint64_t seed,
                                bool free_only, long max_draws, long* draws_out) {
  std::mt19937_64 rng(seed);
  KinematicsData data(model);
  std::vector<Sample> samples;
  long draws = 0;
  while (static_cast<int>(samples.size()) < count && draws < max_draws) {
    ++draws;
    Sample s;
    s.q = randomConfiguration(model, rng);
    // Free samples cycle the poses per draw, so that a pose with little room cannot stall.
    const long k = free_only ? draws - 1 : static_cast<long>(samples.size());
    s.pose = static_cast<int>(k % static_cast<long>(mc.poses.size()));
    data.reset();
    if (forwardKinematics(model, data, s.q).status != FkStatus::Ok) continue;
    if (free_only &&
        checker.collides(sweptBackbone(model, data, kCapsuleLengthsMm[0] * 1e-3), mc.poses[s.pose]))
      continue;
    samples.push_back(std::move(s));
  }
  *draws_out = draws;
  return samples;
}

std::vector<Row> benchSamples(const MeshCase& mc, const std::string& set, double build_ms,
                              const RobotModel& model, CollisionChecker& checker,
                              const std::vector<Sample>& set_samples, int repeats) {
  KinematicsData data(model);
  std::vector<std::vector<double>> collide_t(kLengths), clear_t(kLengths), sweep_t(kLengths),
      capsules(kLengths), free_clearance(kLengths);
  std::vector<double> max_error(kLengths, 0.0);
  std::vector<int> hits(kLengths, 0), disagree(kLengths, 0);
  volatile bool sink = false;
  const int samples = static_cast<int>(set_samples.size());
  for (const Sample& s : set_samples) {
    data.reset();
    const FkResult fk = forwardKinematics(model, data, s.q);
    if (fk.status != FkStatus::Ok) throw Error("forward kinematics changed its answer");
    const Eigen::Isometry3d& pose = mc.poses[s.pose];
    for (int l = 0; l < kLengths; ++l) {
      const double c = kCapsuleLengthsMm[l] * 1e-3;
      CapsuleChain chain;
      sweep_t[l].push_back(
          perCall(std::max(1, repeats / 4), [&] { chain = sweptBackbone(model, data, c); }));
      capsules[l].push_back(static_cast<double>(chain.capsules.size()));
      max_error[l] = std::max(max_error[l], chain.max_error);
      bool hit = false;
      collide_t[l].push_back(perCall(repeats, [&] { hit = checker.collides(chain, pose); }));
      sink = sink ^ hit;
      ClearanceResult res;
      clear_t[l].push_back(perCall(repeats, [&] { res = checker.clearance(chain, pose); }));
      if (hit) ++hits[l];
      if (hit != res.in_collision) ++disagree[l];
      if (!res.in_collision) free_clearance[l].push_back(res.clearance);
    }
  }
  std::vector<Row> rows;
  for (int l = 0; l < kLengths; ++l) {
    Row r;
    r.mesh = mc.name;
    r.set = set;
    r.triangles = mc.mesh.triangles.size();
    r.poses = static_cast<int>(mc.poses.size());
    r.samples = samples;
    r.build_ms = build_ms;
    r.length_mm = kCapsuleLengthsMm[l];
    r.capsules_median = quantile(capsules[l], 0.5);
    r.max_error_mm = max_error[l] * 1e3;
    r.collision_percent = samples > 0 ? 100.0 * hits[l] / samples : std::nan("");
    r.collides_median_us = quantile(collide_t[l], 0.5) * 1e6;
    r.collides_p95_us = quantile(collide_t[l], 0.95) * 1e6;
    r.clearance_median_us = quantile(clear_t[l], 0.5) * 1e6;
    r.clearance_p95_us = quantile(clear_t[l], 0.95) * 1e6;
    r.sweep_median_us = quantile(sweep_t[l], 0.5) * 1e6;
    r.free_clearance_median_mm = quantile(free_clearance[l], 0.5) * 1e3;
    r.disagreements = disagree[l];
    rows.push_back(r);
  }
  return rows;
}

}  // namespace

int main(int argc, char** argv) {
  try {
    const std::string src = CANNULA_SOURCE_DIR;
    const std::string airways =
        bench::takeFlag(argc, argv, "airways", src + "/../shared/data/airways");
    const std::string robot_path =
        bench::takeFlag(argc, argv, "robot", bench::defaultRobotsDir() + "/three_tube.yaml");
    const int n_configs = std::stoi(bench::takeFlag(argc, argv, "configs", "200"));
    const int repeats = std::stoi(bench::takeFlag(argc, argv, "repeats", "10"));
    const int n_free = std::stoi(bench::takeFlag(argc, argv, "free-configs", "200"));
    const long free_draws = std::stol(bench::takeFlag(argc, argv, "free-draws", "200000"));
    const std::string csv = bench::takeFlag(argc, argv, "csv", "");
    if (argc > 1) throw Error(std::string("unknown argument ") + argv[1]);
    if (n_configs < 1 || repeats < 1 || n_free < 0 || free_draws < 0)
      throw Error(
          "--configs and --repeats must be positive, --free-configs and --free-draws not negative");

    const RobotModel model = io::loadRobot(robot_path);
    MeshLoadOptions mm;
    mm.metres_per_unit = 1e-3;

    std::vector<MeshCase> cases;
    std::string notes;
    const fs::path medmpd = fs::path(airways) / "medmpd";
    if (!fs::is_directory(medmpd)) {
      notes += "Real airway data not found at " + medmpd.string() +
               " (pass --airways DIR): benchmarking the synthetic mesh only.\n";
    } else {
      for (int p = 1; p <= 5; ++p) {
        const fs::path dir = medmpd / ("patient" + std::to_string(p));
        if (!fs::exists(dir / "airway.stl") || !fs::exists(dir / "tasks.json")) {
          notes += "Missing " + dir.string() + "/{airway.stl,tasks.json}: patient left out.\n";
          continue;
        }
        MeshCase mc;
        mc.name = "patient" + std::to_string(p);
        mc.mesh = loadMesh((dir / "airway.stl").string(), mm);
        mc.poses = readBasePoses((dir / "tasks.json").string());
        cases.push_back(std::move(mc));
      }
    }
    {
      MeshCase mc;
      const fs::path tree = fs::path(src) / "environments/airways/bronchial_tree.stl";
      const fs::path scene = fs::path(src) / "environments/airways/bronchial_tree.yaml";
      if (fs::exists(tree)) {
        mc.name = "synthetic bronchial_tree.stl";
        mc.mesh = loadMesh(tree.string(), mm);
        Eigen::Isometry3d pose = Eigen::Isometry3d::Identity();
        if (fs::exists(scene)) {
          try {
            pose = Scene::load(scene.string()).worldFromBase();
            mc.name += " (scene base pose)";
          } catch (const std::exception& e) {
            notes += std::string("Scene ") + scene.string() +
                     " did not load (identity base pose used): " + e.what() + "\n";
            mc.name += " (identity base pose)";
          }
        } else {
          mc.name += " (identity base pose)";
        }
        mc.poses = {pose};
      } else {
        mc.name = "synthetic bent tube 40/6 mm, 120 deg";
        mc.mesh = bentTubeMesh(0.040, 0.006, 2.0 * bench::kPi / 3.0, 256, 512);
        mc.poses = {Eigen::Isometry3d::Identity()};
      }
      cases.push_back(std::move(mc));
    }

    std::vector<Row> rows;
    for (const MeshCase& mc : cases) {
      std::fprintf(stderr, "collision_bench: %s (%zu triangles, %zu base poses)...\n",
                   mc.name.c_str(), mc.mesh.triangles.size(), mc.poses.size());
      const auto b0 = Clock::now();
      const MeshObstacle obstacle(mc.mesh, mc.name);
      const double build_ms = std::chrono::duration<double>(Clock::now() - b0).count() * 1e3;
      CollisionChecker checker({&obstacle});
      long draws = 0;
      const std::vector<Sample> random =
          drawSamples(mc, model, checker, n_configs, 2026, false, 100L * n_configs, &draws);
      const std::vector<Row> r =
          benchSamples(mc, "random", build_ms, model, checker, random, repeats);
      rows.insert(rows.end(), r.begin(), r.end());
      if (n_free > 0) {
        const std::vector<Sample> free =
            drawSamples(mc, model, checker, n_free, 2027, true, free_draws, &draws);
        notes += mc.name + ": " + std::to_string(free.size()) +
                 " collision-free configurations in " + std::to_string(draws) + " draws.\n";
        if (!free.empty()) {
          const std::vector<Row> f =
              benchSamples(mc, "free", build_ms, model, checker, free, repeats);
          rows.insert(rows.end(), f.begin(), f.end());
        }
      }
    }

    std::time_t now = std::time(nullptr);
    char date[32];
    std::strftime(date, sizeof date, "%Y-%m-%d", std::gmtime(&now));
    std::printf(
        "Collision and clearance of %s (capsule backbone) against airway meshes, %s, "
        "nproc %u, %s\n",
        fs::path(robot_path).filename().string().c_str(), date, std::thread::hardware_concurrency(),
        cpuModel().c_str());
    std::printf(
        "%d random configurations per mesh (seed 2026), up to %d collision-free ones (seed 2027, "
        "at most %ld draws); per sample the fastest of 3 batches of %d calls\n\n",
        n_configs, n_free, free_draws, repeats);
    if (!notes.empty()) std::printf("%s\n", notes.c_str());
    std::printf(
        "| mesh | set | samples | triangles | base poses | BVH build (ms) | capsule length (mm) | "
        "capsules "
        "(median) | max error (mm) | collision rate (%%) | collides median (us) | collides p95 "
        "(us) | clearance median (us) | clearance p95 (us) | sweep median (us) | free clearance "
        "median (mm) |\n");
    std::printf("|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|\n");
    for (const Row& r : rows)
      std::printf(
          "| %s | %s | %d | %zu | %d | %.1f | %.1f | %.0f | %.4f | %.1f | %.1f | %.1f | %.1f | "
          "%.1f | "
          "%.1f "
          "| %.2f |\n",
          r.mesh.c_str(), r.set.c_str(), r.samples, r.triangles, r.poses, r.build_ms, r.length_mm,
          r.capsules_median, r.max_error_mm, r.collision_percent, r.collides_median_us,
          r.collides_p95_us, r.clearance_median_us, r.clearance_p95_us, r.sweep_median_us,
          r.free_clearance_median_mm);
    int disagreements = 0;
    for (const Row& r : rows) disagreements += r.disagreements;
    if (disagreements > 0)
      std::printf("\nWARNING: collides() and clearance().in_collision disagreed %d times\n",
                  disagreements);
    if (!csv.empty()) {
      std::ofstream out(csv);
      if (!out) throw Error(csv + ": expected a writable CSV file, got an error opening it");
      out << "mesh,set,triangles,base_poses,samples,bvh_build_ms,capsule_length_mm,capsules_median,"
             "max_error_mm,collision_percent,collides_median_us,collides_p95_us,"
             "clearance_median_us,clearance_p95_us,sweep_median_us,free_clearance_median_mm,"
             "disagreements\n";
      for (const Row& r : rows)
        out << '"' << r.mesh << "\"," << r.set << ',' << r.triangles << ',' << r.poses << ','
            << r.samples << ',' << r.build_ms << ',' << r.length_mm << ',' << r.capsules_median
            << ',' << r.max_error_mm << ',' << r.collision_percent << ',' << r.collides_median_us
            << ',' << r.collides_p95_us << ',' << r.clearance_median_us << ',' << r.clearance_p95_us
            << ',' << r.sweep_median_us << ',' << r.free_clearance_median_mm << ','
            << r.disagreements << '\n';
    }
    return 0;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "collision_bench: %s\n", e.what());
    return 2;
  }
}

#pragma once
/// \file
/// Helpers shared by the benchmark programs: robot files and the random joint paths they query.
///
/// A path imitates a controller at 1 kHz: it runs along straight segments between random
/// waypoints (randomConfiguration), sampled so that between consecutive configurations no
/// translation moves by more than 0.5 mm and no rotation by more than 1 degree; the joint that
/// moves most over a segment moves exactly that much per step. The joint limits are a convex set,
/// so every point of a segment between two valid waypoints is valid (each one is checked).

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <fstream>
#include <random>
#include <sstream>
#include <string>
#include <utility>
#include <vector>

#include "cannula/constants.hpp"
#include "cannula/error.hpp"
#include "cannula/io/robot_file.hpp"
#include "cannula/kinematics/robot_model.hpp"
#include "cannula/kinematics/sampling.hpp"

#ifndef CANNULA_SOURCE_DIR
#define CANNULA_SOURCE_DIR "."
#endif

namespace cannula::bench {

using cannula::kPi;

/// The CPU model as /proc/cpuinfo names it (for the report headers).
inline std::string cpuModel() {
  std::ifstream in("/proc/cpuinfo");
  std::string line;
  while (std::getline(in, line))
    if (line.rfind("model name", 0) == 0) return line.substr(line.find(':') + 2);
  return "unknown CPU";
}

/// The q-quantile (0..1, nearest rank) of v; NaN when v is empty.
inline double quantile(std::vector<double> v, double q) {
  if (v.empty()) return std::nan("");
  std::sort(v.begin(), v.end());
  const auto k = static_cast<std::size_t>(q * static_cast<double>(v.size() - 1) + 0.5);
  return v[std::min(k, v.size() - 1)];
}

/// environments/robots of the source tree the program was built from.
inline std::string defaultRobotsDir() {
  return std::string(CANNULA_SOURCE_DIR) + "/environments/robots";
}

/// Removes "--NAME VALUE" or "--NAME=VALUE" from argv (so that Google Benchmark does not see it)
/// and returns VALUE, or `fallback` when the flag is absent. Throws cannula::Error when the flag
/// has no value.
inline std::string takeFlag(int& argc, char** argv, const char* name, std::string fallback) {
  const std::string flag = std::string("--") + name;
  std::string value = std::move(fallback);
  int out = 1;
  for (int i = 1; i < argc; ++i) {
    const std::string arg = argv[i];
    if (arg == flag) {
      if (i + 1 >= argc) throw Error(flag + ": expected a value, got none");
      value = argv[++i];
    } else if (arg.rfind(flag + "=", 0) == 0) {
      value = arg.substr(flag.size() + 1);
    } else {
      argv[out++] = argv[i];
    }
  }
  argc = out;
  argv[argc] = nullptr;
  return value;
}

inline std::string readFile(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw Error(path + ": expected a readable robot file, got an error opening it");
  std::ostringstream text;
  text << in.rdbuf();
  return text.str();
}

/// The robot in `path` with its torsion model replaced by `torsion`.
inline kinematics::RobotModel loadRobotAs(const std::string& path,
                                          kinematics::TorsionModel torsion) {
  kinematics::RobotSpec spec = io::parseRobotSpec(readFile(path), path);
  spec.torsion = torsion;
  return kinematics::RobotModel(std::move(spec));
}

struct PathOptions {
  double max_translation_step = 0.5e-3;  ///< m per step
  double max_rotation_step = kPi / 180;  ///< rad per step
  /// Waypoint rotations are uniform in [-half range, half range] (rad), within the limits.
  double rotation_half_range = kPi;
  /// Closed: after at least `count` configurations the path returns to its first one (the last
  /// configuration is one step before the first), so cycling through it never jumps.
  bool closed = false;
};

/// `count` configurations along a random path (at least `count` when closed), deterministic
/// for a given seed. Throws cannula::Error if a configuration breaks a joint limit (a bug).
inline std::vector<kinematics::Configuration> randomPath(const kinematics::RobotModel& model,
                                                         std::size_t count, std::uint64_t seed,
                                                         const PathOptions& options = {}) {
  using kinematics::Configuration;
  std::mt19937_64 rng(seed);
  const int n = model.tubeCount();
  std::vector<Configuration> path;
  path.reserve(count + 4096);
  path.push_back(kinematics::randomConfiguration(model, rng, options.rotation_half_range));
  const Configuration first = path.front();
  auto segment = [&](const Configuration& a, const Configuration& b, bool include_end) {
    double steps = 1.0;
    for (int i = 0; i < n; ++i) {
      steps = std::max(steps, std::ceil(std::abs(b.translation[i] - a.translation[i]) /
                                        options.max_translation_step));
      steps = std::max(
          steps, std::ceil(std::abs(b.rotation[i] - a.rotation[i]) / options.max_rotation_step));
    }
    const int k_end = static_cast<int>(steps) - (include_end ? 0 : 1);
    for (int k = 1; k <= k_end; ++k) {
      const double t = k / steps;
      Configuration q;
      q.translation = a.translation + t * (b.translation - a.translation);
      q.rotation = a.rotation + t * (b.rotation - a.rotation);
      const kinematics::LimitCheck check = model.checkLimits(q);
      if (!check.ok) throw Error("random path: configuration breaks a limit: " + check.message);
      path.push_back(std::move(q));
    }
  };
  while (path.size() < count) {
    const Configuration from = path.back();
    segment(from, kinematics::randomConfiguration(model, rng, options.rotation_half_range), true);
  }
  if (options.closed) {
    const Configuration from = path.back();
    segment(from, first, false);
  } else {
    path.resize(count);
  }
  return path;
}

}  // namespace cannula::bench

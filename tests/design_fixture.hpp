#pragma once
// The synthetic design problem of test_design and test_cli_design: a torus-shaped lumen (a tube
// of radius r around a circle of radius R, built in code and written as an STL file), the base
// on the circle with its z axis along it, targets on the circle. A straight sheath and a tube
// curved along its whole length reach them without touching the wall only near the curvature
// 1/R, where the tube follows the circle and its clearance is largest.
#include <Eigen/Geometry>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <string>
#include <vector>

#include "cannula/environment/primitives.hpp"
#include "cannula/io/design_space_file.hpp"
#include "cannula/io/task_file.hpp"

namespace design_fixture {

constexpr double kBendRadius = 25e-3;    // R (m): the best curvature is 1/R = 40 1/m
constexpr double kLumenRadius = 1.3e-3;  // r (m)
inline const std::vector<double> kTargetAngles = {50.0, 65.0, 80.0};  // deg along the circle

/// Writes `mesh` (m) as an ASCII STL file in mm.
inline void writeStl(const cannula::environment::TriangleMesh& mesh, const std::string& path) {
  std::ofstream f(path);
  f << "solid torus\n";
  char buf[256];
  for (const auto& t : mesh.triangles) {
    const Eigen::Vector3d a = mesh.vertices[static_cast<std::size_t>(t[0])];
    const Eigen::Vector3d b = mesh.vertices[static_cast<std::size_t>(t[1])];
    const Eigen::Vector3d c = mesh.vertices[static_cast<std::size_t>(t[2])];
    const Eigen::Vector3d n = (b - a).cross(c - a).normalized();
    std::snprintf(buf, sizeof buf, " facet normal %.9g %.9g %.9g\n  outer loop\n", n.x(), n.y(),
                  n.z());
    f << buf;
    for (const Eigen::Vector3d& v : {a, b, c}) {
      std::snprintf(buf, sizeof buf, "   vertex %.9g %.9g %.9g\n", v.x() * 1e3, v.y() * 1e3,
                    v.z() * 1e3);
      f << buf;
    }
    f << "  endloop\n endfacet\n";
  }
  f << "endsolid torus\n";
}

/// A fresh directory under the system's temporary directory.
inline std::string tempDir(const std::string& name) {
  const std::filesystem::path dir = std::filesystem::temp_directory_path() /
                                    ("cannula_" + name + "_" + std::to_string(::getpid()));
  std::filesystem::create_directories(dir);
  return dir.string();
}

/// The torus lumen, closed (angle 2 pi), written to `dir`/torus.stl; returns the path.
inline std::string torusStl(const std::string& dir) {
  const cannula::environment::TriangleMesh mesh = cannula::environment::bentTubeMesh(
      kBendRadius, kLumenRadius, 2.0 * 3.14159265358979323846, 24, 120);
  const std::string path = dir + "/torus.stl";
  writeStl(mesh, path);
  return path;
}

/// The point of the centre circle at `deg` degrees from the base (m).
inline Eigen::Vector3d onCircle(double deg) {
  const double a = deg * 3.14159265358979323846 / 180.0;
  return {kBendRadius * (1.0 - std::cos(a)), 0.0, kBendRadius * std::sin(a)};
}

inline std::vector<cannula::io::PlanningTask> torusTasks() {
  std::vector<cannula::io::PlanningTask> tasks;
  for (double deg : kTargetAngles) {
    cannula::io::PlanningTask t;
    t.id = "arc" + std::to_string(static_cast<int>(deg));
    t.target = onCircle(deg);
    tasks.push_back(t);
  }
  return tasks;
}

/// The task file of torusTasks() (JSON, mm).
inline std::string torusTaskJson() {
  std::string s = "{\"units\": \"mm\", \"tasks\": [";
  bool first = true;
  char buf[256];
  for (const cannula::io::PlanningTask& t : torusTasks()) {
    std::snprintf(buf, sizeof buf,
                  "%s{\"id\": \"%s\", \"base_pose\": [[1,0,0,0],[0,1,0,0],[0,0,1,0],[0,0,0,1]], "
                  "\"target\": [%.9g, %.9g, %.9g]}",
                  first ? "" : ", ", t.id.c_str(), t.target.x() * 1e3, t.target.y() * 1e3,
                  t.target.z() * 1e3);
    s += buf;
    first = false;
  }
  return s + "]}";
}

/// A straight sheath (fixed length) and one tube curved along its whole (fixed) length,
/// curvature in [5, 80] 1/m. The catalogue leaves the sheath one size and the tube two.
inline const char* kTorusSpaceYaml = R"(name: torus-sheath-and-tube
youngs_modulus: 58.0e9
poisson_ratio: 0.35
strain_limit: 0.06
nesting_gap: 0.1
catalogue:
  - [1.07, 0.89]
  - [0.64, 0.48]
  - [0.51, 0.38]
tubes:
  - name: sheath
    curved: false
    length: [10, 10]
    transmission_length: 500
    rotation_limits_deg: [-180, 180]
  - name: tube
    curved: true
    curvature: [5, 80]
    curved_length: [45, 45]
    length: [45, 45]
    transmission_length: 550
    rotation_limits_deg: [-180, 180]
)";

}  // namespace design_fixture

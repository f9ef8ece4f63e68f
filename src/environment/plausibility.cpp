#include "cannula/environment/plausibility.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <sstream>

namespace cannula::environment {

namespace {

constexpr double kMinModulus = 1e9;       ///< Pa
constexpr double kMaxStrain = 0.10;       ///< kappa * OD / 2
constexpr double kMaxScaleRatio = 100.0;  ///< mesh extent against the longest tube, either way
/// An octree's voxel edge below this share of the thinnest tube's outer diameter.
constexpr double kMinVoxelShare = 0.1;

std::string tubeName(const kinematics::RobotModel& model, int i) {
  return "tube " + std::to_string(i + 1) + " ('" + model.tube(i).spec.name + "')";
}

/// robotWarnings without the source.
std::vector<std::string> robotSentences(const kinematics::RobotModel& model,
                                        const std::string& unit, double metres_per_unit) {
  std::vector<std::string> out;
  for (int i = 0; i < model.tubeCount(); ++i) {
    const kinematics::TubeSpec& t = model.tube(i).spec;
    if (t.youngs_modulus < kMinModulus) {
      std::ostringstream s;
      s << tubeName(model, i) << ": Young's modulus " << t.youngs_modulus
        << " Pa is below 1 GPa (nitinol is about 50-80 GPa): a value in GPa written where Pa "
           "are expected?";
      out.push_back(s.str());
    } else if (t.shear_modulus < kMinModulus / 2.0) {
      // The shear modulus too (given, or made from a Poisson ratio: a negative ratio makes G
      // above E / 2, which no tube metal has); not again when Young's modulus already slipped.
      std::ostringstream s;
      s << tubeName(model, i) << ": shear modulus " << t.shear_modulus
        << " Pa is below 0.5 GPa (nitinol is about 20-30 GPa): a value in GPa written where Pa "
           "are expected?";
      out.push_back(s.str());
    } else if (t.shear_modulus > t.youngs_modulus / 2.0 * (1.0 + 1e-12)) {
      std::ostringstream s;
      s << tubeName(model, i) << ": shear modulus " << t.shear_modulus
        << " Pa is above half of Young's modulus (" << t.youngs_modulus / 2.0
        << " Pa): a negative Poisson ratio, which no tube metal has (nitinol's is about 0.3)";
      out.push_back(s.str());
    }
    for (std::size_t k = 0; k < t.sections.size(); ++k) {
      const double strain = std::abs(t.sections[k].curvature) * t.outer_diameter / 2.0;
      if (strain > kMaxStrain) {
        std::ostringstream s;
        s << tubeName(model, i) << ", section " << k + 1 << ": curvature "
          << std::abs(t.sections[k].curvature) * metres_per_unit << " 1/" << unit
          << " bends an outer diameter of " << t.outer_diameter / metres_per_unit << " " << unit
          << " to a strain of " << strain * 100.0
          << " % (kappa OD / 2), above 10 % (nitinol recovers 6-8 %): a curvature in another "
             "unit?";
        out.push_back(s.str());
      }
    }
  }
  return out;
}

}  // namespace

std::vector<std::string> robotWarnings(const kinematics::RobotModel& model, const std::string& unit,
                                       double metres_per_unit, const std::string& source) {
  std::vector<std::string> out = robotSentences(model, unit, metres_per_unit);
  if (!source.empty())
    for (std::string& s : out) s = source + ": " + s;
  return out;
}

std::vector<std::string> sceneWarnings(const Scene& scene, const std::string& unit,
                                       double metres_per_unit) {
  std::vector<std::string> out =
      robotWarnings(scene.robot(), unit, metres_per_unit, scene.spec().robot_file);
  // What drop_degenerate removed: the mesh checked is not the file's.
  for (std::size_t i = 0; i < scene.walls().size() && i < scene.degenerateDropped().size(); ++i) {
    if (const std::size_t n = scene.degenerateDropped()[i]; n > 0) {
      std::ostringstream s;
      s << scene.walls()[i].name() << ": " << n << " degenerate triangle" << (n == 1 ? "" : "s")
        << " (zero area) dropped from the mesh file (drop_degenerate)";
      out.push_back(s.str());
    }
  }
  double longest = 0.0;
  for (const kinematics::Tube& t : scene.robot().tubes()) longest = std::max(longest, t.length);
  if (!(longest > 0.0)) return out;
  // Lumen walls only: an obstacle (a nodule, a small box) may well be tiny beside the robot.
  for (std::size_t i = 0; i < scene.walls().size(); ++i) {
    if (i >= scene.roles().size() || scene.roles()[i] != Role::Lumen) continue;
    const TriangleMesh& m = scene.walls()[i].mesh();
    if (m.vertices.empty()) continue;
    Eigen::AlignedBox3d box;
    for (const Eigen::Vector3d& v : m.vertices) box.extend(v);
    const double extent = box.diagonal().norm();
    const double ratio = extent / longest;
    if (ratio >= kMaxScaleRatio || ratio <= 1.0 / kMaxScaleRatio) {
      std::ostringstream s;
      s << "the lumen mesh (wall " << i + 1 << " of " << scene.walls().size() << "): its extent "
        << extent / metres_per_unit << " " << unit << " is " << ratio
        << " times the robot's longest tube (" << longest / metres_per_unit << " " << unit
        << "): a mesh in another length unit than the one declared?";
      out.push_back(s.str());
    }
  }
  // Octrees: the voxel edge against the tubes (an occupancy map's resolution is its scale).
  double thinnest = std::numeric_limits<double>::infinity();
  for (const kinematics::Tube& t : scene.robot().tubes())
    thinnest = std::min(thinnest, t.spec.outer_diameter);
  for (std::size_t i = 0; i < scene.octrees().size(); ++i) {
    const OctreeObstacle& o = scene.octrees()[i];
    const double edge = o.resolution();
    const bool fine = edge<kMinVoxelShare * thinnest, coarse = edge> longest;
    if (!fine && !coarse) continue;
    std::ostringstream s;
    s << o.name() << " (octree " << i + 1 << " of " << scene.octrees().size()
      << "): its voxel edge " << edge / metres_per_unit << " " << unit << " is "
      << (fine ? "below a tenth of the thinnest tube's outer diameter ("
               : "above the robot's longest tube (")
      << (fine ? thinnest : longest) / metres_per_unit << " " << unit
      << "): an octree in another length unit than the one declared (OctoMap files are usually "
         "in metres: length_unit: m on its entry)?";
    out.push_back(s.str());
  }
  return out;
}

}  // namespace cannula::environment

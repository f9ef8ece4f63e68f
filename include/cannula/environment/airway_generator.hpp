#pragma once
/// \file
/// Deterministic synthetic airways: a bronchial tree after Weibel's model A and a tortuous single
/// tube, as centrelines of round cones and as watertight triangle meshes.
///
/// Frame and units (m): the entrance of the airway (where a bronchoscope or robot enters) is at
/// the origin and the airway starts along +z. The tree's trachea runs from (0, 0, 0) to
/// (0, 0, trachea length); the first (main bronchi) branching is in the x-z plane, right main
/// bronchus towards -x, left towards +x; each further generation branches in a plane turned by
/// 90 degrees about the parent axis. The tortuous tube starts at the origin along +z, straight
/// for `straight_start`.
///
/// The model (bronchialTree): Weibel E.R., "Morphometry of the Human Lung", Springer 1963,
/// model A (regular dichotomy), per-generation diameters 18, 12.2, 8.3, 5.6, 4.5 mm and lengths
/// 120, 47.6, 19.0, 7.6, 12.7 mm for generations 0 (trachea) to 4. The table is used as is (it is
/// not the homothety ratio 2^(-1/3) ~ 0.794; Weibel's diameters shrink by about 0.68 per
/// generation for generations 0-3 and 0.80 from 3 to 4). Every segment has the constant radius of
/// its generation (radius_a == radius_b).

#include <Eigen/Core>
#include <cstdint>
#include <string>
#include <vector>

#include "cannula/environment/mesh.hpp"

namespace cannula::environment {

/// A round cone: the convex hull of the spheres of radius radius_a at a and radius_b at b (m).
struct AirwaySegment {
  Eigen::Vector3d a = Eigen::Vector3d::Zero();
  Eigen::Vector3d b = Eigen::Vector3d::Zero();
  double radius_a = 0.0;
  double radius_b = 0.0;
  int generation = 0;  ///< 0 for the trachea (or the single tube), +1 per branching
};

/// An airway centreline: the union of its segments' round cones is the lumen.
struct AirwayTree {
  std::vector<AirwaySegment> segments;
};

struct BronchialTreeOptions {
  /// Deepest generation generated (0 = trachea only); at most diameters.size() - 1.
  int generations = 4;
  /// Per-generation diameters and lengths (m), Weibel 1963 model A, generation 0 first.
  std::vector<double> diameters = {0.018, 0.0122, 0.0083, 0.0056, 0.0045};
  std::vector<double> lengths = {0.120, 0.0476, 0.0190, 0.0076, 0.0127};
  /// Angles (deg) of the main bronchi from the trachea axis: the right one is steeper.
  double right_main_angle_deg = 25.0;
  double left_main_angle_deg = 40.0;
  /// Angle (deg) of each child from its parent's axis for generations >= 2 ...
  double branch_angle_deg = 35.0;
  /// ... plus a deterministic perturbation uniform in [-asymmetry, +asymmetry] (deg) per child,
  /// drawn from std::mt19937_64(seed) in depth-first order.
  double asymmetry_deg = 5.0;
  std::uint64_t seed = 1;
};

struct TortuousTubeOptions {
  double radius = 0.006;           ///< m, constant along the tube
  double length = 0.150;           ///< m, arc length of the centreline
  double min_bend_radius = 0.025;  ///< m, the smallest radius of curvature (at each bend's peak)
  double straight_start = 0.015;   ///< m, straight along +z from the origin before the first bend
  int bends = 3;                   ///< bends of curvature min_bend_radius^-1 sin^2 in the rest
  double step = 0.002;             ///< m, centreline segment length (>= 2 mm keeps meshes small)
  /// Each bend's plane turns by 90 degrees plus a deterministic angle uniform in
  /// [-plane_jitter, +plane_jitter] (deg) from std::mt19937_64(seed).
  double plane_jitter_deg = 20.0;
  std::uint64_t seed = 1;
};

/// The bronchial tree: 2^(generations + 1) - 1 segments, depth-first (parent before children,
/// the right child before the left). Deterministic for given options. Throws cannula::Error on
/// generations outside [0, diameters.size() - 1], tables of different sizes, non-positive or
/// non-finite sizes or non-finite angles.
AirwayTree bronchialTree(const BronchialTreeOptions& options = {});

/// A single tube of constant radius around a smooth space curve of the given arc length: straight
/// for straight_start, then `bends` bends whose curvature rises and falls as sin^2 up to
/// 1 / min_bend_radius, each in a plane turned about the tangent from the previous one. Sampled
/// every `step` into generation-0 segments. Throws cannula::Error on bad sizes (non-positive,
/// min_bend_radius <= radius, straight_start >= length) or bends < 1.
AirwayTree tortuousTube(const TortuousTubeOptions& options = {});

/// The signed distance (m) from `point` to the union of the tree's round cones: negative inside.
/// Exact outside and at the surface; inside it is the largest of the segments' own depths.
double airwaySignedDistance(const AirwayTree& tree, const Eigen::Vector3d& point);

/// A watertight, outward-oriented (counter-clockwise seen from outside) triangle surface of the
/// union of the tree's round cones: marching tetrahedra (6 Kuhn tetrahedra per cube) on the
/// signed distance sampled on a grid of spacing `resolution` (m) over the bounding box plus a
/// margin, vertices welded by grid edge, so every edge is shared by exactly two triangles.
/// Sample values within resolution * 1e-3 of zero are pushed outward to that value, so no vertex
/// coincides with a grid node and no triangle is degenerate (the surface moves by at most that).
/// The ends of the tree are closed by the round cones' spherical caps. Throws cannula::Error on
/// an empty tree, invalid segments (non-finite, non-positive radius, |radius_a - radius_b| >=
/// length for a proper cone) or a resolution that is not positive or would need more than 4e8
/// grid nodes.
TriangleMesh airwayMesh(const AirwayTree& tree, double resolution = 5e-4);

/// Writes `mesh` (m) as a binary STL in units of metres_per_unit (1e-3: mm), atomically: into a
/// temporary file in the same directory, then std::rename onto `path`. On failure the temporary
/// file is removed, `path` is left as it was, and cannula::Error naming `path` is thrown.
void writeBinaryStl(const TriangleMesh& mesh, const std::string& path,
                    double metres_per_unit = 1e-3);

}  // namespace cannula::environment

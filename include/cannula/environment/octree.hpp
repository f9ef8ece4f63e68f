#pragma once
/// \file
/// Occupancy obstacles: OctoMap trees read from .bt / .ot files or built from point clouds
/// (OctoMap and FCL behind a pimpl: no header of theirs here).
///
/// Units and frames: OctoMap files are unitless. A tree read from a file is scaled to metres on
/// load by `metres_per_unit` (octomap's setResolution: every voxel key keeps its place, so the
/// scaling is about the file's origin and exact). A point cloud's points are scaled the same way
/// and each one marks the voxel (edge `resolution`, m) that contains it occupied. The tree's
/// frame is the file's frame in metres; `transform` is world <- file (m), applied as the pose of
/// the FCL object (the voxels stay axis-aligned in the file frame).
///
/// Occupancy: a voxel is occupied when OctoMap says so (log-odds at or above the tree's
/// occupancy threshold); free and unknown space are not obstacles.
///
/// Output: nothing is printed. OctoMap's own file functions print progress to stderr, so the
/// file headers are read and written here and only OctoMap's node (de)serialisers are called.
///
/// Thread safety: an OctreeObstacle is immutable after construction and shared read-only.

#include <Eigen/Geometry>
#include <memory>
#include <string>
#include <vector>

namespace cannula::environment {

namespace detail {
struct ObstacleAccess;  // the library's own access to the obstacles' implementations
}  // namespace detail

struct OctreeLoadOptions {
  /// Metres per file unit (1e-3 for a file in millimetres).
  double metres_per_unit = 1.0;
  /// Voxel edge (m) for point clouds (required, > 0); must be 0 (unset) for .bt / .ot files,
  /// whose resolution is in the file.
  double resolution = 0.0;
  /// world <- file (m, after scaling).
  Eigen::Isometry3d transform = Eigen::Isometry3d::Identity();
};

/// An OctoMap occupancy tree turned into an fcl::OcTree once.
class OctreeObstacle {
 public:
  /// Reads `path` by its extension: .bt (OctoMap's binary tree file, as
  /// octomap::OcTree::readBinary reads it), .ot (OctoMap's full tree file, as
  /// octomap::AbstractOcTree::read reads it; must hold an OcTree), .ply (ascii or binary, a
  /// `vertex` element with float or double x, y, z) or .xyz (text, one "x y z" per line; extra
  /// columns and lines starting with '#' ignored). Throws cannula::Error naming the file:
  /// unreadable file, unknown extension, not an OcTree, a resolution given for a tree file or
  /// missing / not positive for a point cloud, a non-finite point or one outside the octree's range
  /// (+-32768 voxels), no occupied voxel, metres_per_unit not positive and finite.
  static OctreeObstacle load(const std::string& path, const OctreeLoadOptions& options = {});
  /// Each point (file units) marks its voxel occupied (octomap updateNode(point, true), then
  /// updateInnerOccupancy). `name` names the source in errors. Throws as load().
  static OctreeObstacle fromPoints(const std::vector<Eigen::Vector3d>& points,
                                   const OctreeLoadOptions& options,
                                   const std::string& name = "points");

  ~OctreeObstacle();
  /// Copies share the one immutable implementation (copying is cheap).
  OctreeObstacle(const OctreeObstacle&);
  OctreeObstacle& operator=(const OctreeObstacle&);
  OctreeObstacle(OctreeObstacle&&) noexcept;
  OctreeObstacle& operator=(OctreeObstacle&&) noexcept;

  /// Occupied voxels of the finest resolution (a pruned leaf counts for all the voxels it
  /// covers).
  std::size_t occupiedVoxels() const;
  /// Voxel edge at the finest level (m).
  double resolution() const;
  /// world <- tree frame (m).
  const Eigen::Isometry3d& worldFromTree() const;
  /// Smallest and largest corner of the occupied voxels' box (tree frame, m).
  Eigen::Vector3d occupiedMin() const;
  Eigen::Vector3d occupiedMax() const;
  const std::string& name() const;
  /// Whether some voxel of the finest resolution that is not occupied (free or unknown space)
  /// comes within `radius` (m) of `point` (world frame): the voxels whose cube lies within
  /// radius of the point, each looked up in the tree; a voxel beyond the tree's key range is
  /// free. False when every one of them is occupied: the point lies more than radius deep in
  /// the occupied region. Cost: up to (2 ceil(radius / resolution) + 3)^3 lookups. Throws
  /// cannula::Error on a non-finite point, a radius not finite and >= 0, or more than 1e6
  /// lookups.
  bool freeSpaceWithin(const Eigen::Vector3d& point, double radius) const;
  /// One occupied leaf of the tree: a cube of edge `size` (m) centred at `centre` (tree frame,
  /// m). A pruned leaf covers several voxels of the finest resolution.
  struct Leaf {
    Eigen::Vector3d centre;
    double size = 0.0;
  };
  /// The occupied leaves (what a picture of the tree draws), in the tree's own order. Throws
  /// cannula::Error, before allocating, when there are more than `max_leaves`.
  std::vector<Leaf> occupiedLeaves(std::size_t max_leaves) const;
  /// Writes the tree (in metres, tree frame; the transform is not stored) as .bt (the format of
  /// OctoMap's writeBinary: occupied / free bits only) or .ot (OctoMap's write: full log-odds),
  /// by extension, atomically (io::writeFileAtomically: readers see the old file or the new).
  /// Throws cannula::Error when the extension is neither or the file cannot be written.
  void write(const std::string& path) const;

 private:
  struct Impl;  // OctoMap's tree and FCL's objects (src/environment/octree_impl.hpp)
  friend struct detail::ObstacleAccess;
  OctreeObstacle();
  std::shared_ptr<Impl> impl_;  // immutable once built; shared by copies
};

}  // namespace cannula::environment

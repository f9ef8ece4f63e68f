#pragma once
/// \file
/// Collision and clearance between the capsule backbone and meshes or occupancy octrees (FCL
/// behind a pimpl: no FCL header here).
///
/// Frames: a MeshObstacle is in the world frame; an OctreeObstacle carries its world <- tree
/// pose; capsules are in the robot base frame; the checker takes the base pose (world <- base)
/// per call.
///
/// Octrees: collision goes through FCL's own shape-octree path (fcl::OcTree<double> against
/// fcl::Capsuled, fcl::collide: each occupied leaf voxel tested as a box with libccd's GJK), so
/// collision is "the capsule touches an occupied voxel cube", to GJK's tolerance (about 1e-6 m).
/// The clearance (free space) is an exact nearest-first search on the octomap tree: best-first
/// over the nodes by the distance between the capsule's axis segment and the node's cube (tree
/// frame), occupied nodes only, stopping once no node can beat the best voxel found (the bound
/// shared across the chain's capsules). It is the exact segment-to-voxel-cube distance minus the
/// radius, to rounding (tests: 1e-12 m against a brute force over all voxels). Free and unknown
/// voxels are not obstacles. Cost (patient1's airway wall, 35k voxels of 1 mm, one core):
/// collides() a few microseconds; clearance() tests octree contacts first (tens of microseconds
/// in collision); in free space the search took 0.07 ms for a 40-capsule chain 4 mm from the
/// wall (FCL's depth-first octree distance: 1 ms).

/// Meshes: collision walks the mesh's FCL bounding-volume tree (BVHModel<OBBRSS>) capsule by
/// capsule, testing each node's OBB against the capsule directly (the segment against the box
/// grown by the radius) and each leaf by the exact segment-triangle distance, stopping at the
/// first contact; no FCL broadphase and no per-call allocation. The clearance uses FCL's
/// distance traversal on the same tree with the exact capsule-triangle distance at the leaves.
///
/// Thread safety: MeshObstacle and OctreeObstacle are immutable and shared; each thread uses its
/// own CollisionChecker (it holds the capsules' FCL objects and the walks' storage).

#include <Eigen/Geometry>
#include <memory>
#include <vector>

#include "cannula/environment/capsules.hpp"
#include "cannula/environment/mesh.hpp"
#include "cannula/environment/octree.hpp"

namespace cannula::environment {

namespace detail {
struct ObstacleAccess;  // the library's own access to the obstacles' implementations
}  // namespace detail

/// What the inside of a mesh is to the robot.
enum class MeshInterior {
  /// Surface only: the robot may be inside (a lumen's wall). Collision is touching a triangle.
  Free,
  /// A solid obstacle: when the mesh is closed (isClosed: watertight, consistently oriented) its
  /// inside counts as occupied, so a capsule wholly inside it collides. An open mesh keeps the
  /// surface-only semantics (it bounds no solid).
  Occupied,
};

/// A mesh turned into an FCL BVHModel<OBBRSS> once. Copies share the one immutable
/// implementation (copying is cheap: several scenes may hold the same wall).
class MeshObstacle {
 public:
  /// Throws cannula::Error when the mesh fails validateMesh. The default, MeshInterior::Free,
  /// is the surface-only wall of a lumen; Scene makes its obstacle meshes and boxes Occupied.
  explicit MeshObstacle(TriangleMesh mesh, std::string name = "mesh",
                        MeshInterior interior = MeshInterior::Free);
  ~MeshObstacle();
  MeshObstacle(const MeshObstacle&);
  MeshObstacle& operator=(const MeshObstacle&);
  MeshObstacle(MeshObstacle&&) noexcept;
  MeshObstacle& operator=(MeshObstacle&&) noexcept;
  const TriangleMesh& mesh() const;
  const std::string& name() const;
  MeshInterior interior() const;
  /// isClosed(mesh()), recorded at construction.
  bool closed() const;
  /// Whether the inside collides: interior() is Occupied and the mesh is closed.
  bool solid() const;

 private:
  struct Impl;  // FCL's objects (src/environment/mesh_obstacle_impl.hpp)
  friend struct detail::ObstacleAccess;
  std::shared_ptr<Impl> impl_;  // immutable once built; shared by copies
};

struct CapsuleContact {
  int capsule = -1;         ///< index into the chain
  double arc_length = 0.0;  ///< m, where along the backbone (middle of the capsule's part)
  Eigen::Vector3d point = Eigen::Vector3d::Zero();  ///< world frame (m)
};

struct ClearanceResult {
  bool in_collision = false;
  /// Smallest distance between the capsules and the obstacles (m); 0 when in collision (FCL's
  /// penetration depth on meshes and octrees is not reliable, so none is reported).
  double clearance = 0.0;
  double closest_arc_length = 0.0;  ///< m, arc length on the backbone of the closest point
  int closest_capsule = -1;
  Eigen::Vector3d point_on_robot = Eigen::Vector3d::Zero();     ///< world frame
  Eigen::Vector3d point_on_obstacle = Eigen::Vector3d::Zero();  ///< world frame
  std::vector<CapsuleContact> contacts;  ///< capsules in contact (in collision only)
};

/// Per-thread checker of one capsule chain against a set of mesh and octree obstacles.
class CollisionChecker {
 public:
  /// Throws cannula::Error on a null obstacle. The obstacles must outlive the checker.
  explicit CollisionChecker(std::vector<const MeshObstacle*> obstacles);
  CollisionChecker(std::vector<const MeshObstacle*> meshes,
                   std::vector<const OctreeObstacle*> octrees);
  ~CollisionChecker();
  /// True when any capsule touches or penetrates any obstacle. A capsule touches a mesh when
  /// its segment comes within its radius of some triangle (exact closed form, no GJK
  /// tolerance). A capsule wholly inside a solid mesh (MeshObstacle::solid: Occupied and closed)
  /// collides too: when no capsule touches any mesh, the start point of each connected run of
  /// capsules (a capsule whose start is not the previous one's end begins a run; a
  /// sweptBackbone chain is one run) is tested against each solid mesh whose box holds it, by
  /// its winding number (windingNumber, |w| >= 1/2: exact for a closed mesh away from the
  /// surface, no ray cast; O(triangles) per test). A run touching no surface is wholly inside or
  /// wholly outside, so one point decides it. Inside a Free or an open mesh, touching no
  /// triangle, is free. Stops at the first contact. Throws cannula::Error on a non-finite
  /// capsule or pose, or a negative radius.
  bool collides(const CapsuleChain& chain, const Eigen::Isometry3d& world_from_base);
  /// Clearance, closest point and contacts. The clearance is exact to rounding against the mesh
  /// (the mesh's own polygon error against the surface it samples is the caller's to allow for).
  /// In collision, `contacts` holds one entry per capsule in contact, its point the obstacle's
  /// point nearest the capsule's axis (for an octree: FCL's contact point with the voxel; for a
  /// capsule wholly inside a solid mesh: the capsule's axis start, a point of the solid on the
  /// axis). A chain inside a solid mesh is in collision with clearance 0, as for any collision
  /// (no penetration depth is reported); outside it the clearance is the distance to its
  /// surface. Without obstacles or capsules: clearance +infinity, closest_capsule -1, and no FCL
  /// query.
  ClearanceResult clearance(const CapsuleChain& chain, const Eigen::Isometry3d& world_from_base);
  /// Number of capsule-obstacle queries made so far (FCL's, and the walks of a mesh's tree;
  /// to prove a scene pays only for what it declares).
  std::size_t queries() const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace cannula::environment

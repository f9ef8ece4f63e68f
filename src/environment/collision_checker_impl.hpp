#pragma once
/// \file
/// CollisionChecker's implementation, shared by collision.cpp (placement, collides, clearance)
/// and collision_octree.cpp (the octree queries). Private header, not installed.

#include <fcl/geometry/shape/capsule.h>
#include <fcl/narrowphase/collision_object.h>
#include <fcl/narrowphase/collision_request.h>
#include <fcl/narrowphase/collision_result.h>
#include <fcl/narrowphase/distance_request.h>
#include <fcl/narrowphase/distance_result.h>
#include <octomap/OcTree.h>

#include <Eigen/Geometry>
#include <cmath>
#include <limits>
#include <memory>
#include <vector>

#include "cannula/environment/collision.hpp"
#include "capsule_triangle_solver.hpp"
#include "collision_mesh_walk.hpp"
#include "mesh_obstacle_impl.hpp"
#include "octree_impl.hpp"

namespace cannula::environment {

namespace detail {

/// One capsule of the chain as an FCL object (geometry and pose updated per call).
struct CapsuleSlot {
  std::shared_ptr<fcl::Capsuled> geometry = std::make_shared<fcl::Capsuled>(1.0, 1.0);
  fcl::CollisionObjectd object{geometry};
  Eigen::Vector3d a = Eigen::Vector3d::Zero(),
                  b = Eigen::Vector3d::Zero();  ///< segment in world frame
  double radius = 0.0;
  Eigen::AlignedBox3d box;  ///< the capsule's world-frame box (culling)
  /// The capsule's exact bounding volume (world frame): FCL's computeBV would fit one to 36
  /// points of an enclosing polytope (an allocation and an eigen decomposition per query, and a
  /// looser volume, so weaker culling).
  fcl::OBBRSSd bv;
};

}  // namespace detail

struct CollisionChecker::Impl {
  std::vector<const MeshObstacle*> obstacles;
  std::vector<const MeshObstacle*> solids;  ///< the obstacles whose inside collides
  std::vector<const OctreeObstacle*> octrees;
  std::vector<std::unique_ptr<detail::CapsuleSlot>> slots;
  std::size_t active = 0;   ///< capsules of the current chain (slots may hold more)
  bool fcl_placed = false;  ///< the slots' FCL objects match the current chain
  std::vector<int> stack;   ///< the mesh walk's storage (kept across calls)
  std::size_t queries = 0;
  std::size_t last_closest = 0;  ///< closest capsule of the last clearance (tried first)
  std::vector<char> visited;     ///< capsules measured in this clearance call
  detail::CapsuleTriangleSolver solver;
  fcl::CollisionRequestd collide_request{1, false};
  fcl::CollisionResultd collide_result;
  fcl::CollisionRequestd octree_contact_request{1, true};
  fcl::DistanceRequestd distance_request{true, false, 0.0, 0.0};
  fcl::DistanceResultd distance_result;

  /// A node of the octree search: its cube's distance to the capsule's segment (a lower bound
  /// for every voxel below it).
  struct OctreeEntry {
    double bound;
    const octomap::OcTreeNode* node;
    octomap::OcTreeKey key;
    unsigned depth;
    bool operator>(const OctreeEntry& other) const { return bound > other.bound; }
  };
  std::vector<OctreeEntry> heap;  ///< the search's priority queue (storage kept across calls)
  /// The nearest voxel found so far: clearance (segment-voxel distance minus radius) and points
  /// in the world frame.
  struct OctreeBest {
    double clearance = std::numeric_limits<double>::infinity();
    Eigen::Vector3d on_robot = Eigen::Vector3d::Zero(), on_obstacle = Eigen::Vector3d::Zero();
  };

  /// The nearest obstacle found so far by one clearance call: its clearance (m; +infinity
  /// before any), the capsule (-1 before any) and whether it is an octree's voxel (`octree`
  /// then holds the points) or a mesh's triangle (distance_result holds the points).
  struct Nearest {
    double clearance = std::numeric_limits<double>::infinity();
    bool is_octree = false;
    int capsule = -1;
    OctreeBest octree;
  };

  /// Places the chain's capsules in the world frame (segments, radii and boxes; checks them).
  void place(const CapsuleChain& chain, const Eigen::Isometry3d& world_from_base);
  /// Sets the slots' FCL objects (pose, geometry, bounding volume) for the placed chain: only
  /// the FCL queries need them (distances, octrees), so collides() on meshes does without.
  void placeFcl();
  /// Whether `point` lies inside the solid mesh `obstacle` (its box first, then its winding
  /// number).
  static bool insideSolid(const MeshObstacle& obstacle, const Eigen::Vector3d& point) {
    const detail::MeshObstacleImpl& m = detail::implOf(obstacle);
    if (!m.box.contains(point)) return false;
    return std::abs(windingNumber(m.mesh, point)) >= 0.5;
  }
  /// For a chain touching no mesh surface: the first capsule inside a solid mesh (tested at the
  /// start of each connected run of capsules), or -1.
  int firstInsideSolid() const {
    for (const MeshObstacle* obstacle : solids) {
      for (std::size_t i = 0; i < active; ++i) {
        if (i > 0 && slots[i]->a == slots[i - 1]->b) continue;  // same run: same answer
        if (insideSolid(*obstacle, slots[i]->a)) return static_cast<int>(i);
      }
    }
    return -1;
  }
  /// Exact capsule-mesh collision (capsuleTouchesMesh, after a cull by the boxes); the first
  /// contact's triangle index in `triangle`.
  bool collideOne(const detail::CapsuleSlot& slot, const MeshObstacle& obstacle, int* triangle) {
    const detail::MeshObstacleImpl& m = detail::implOf(obstacle);
    if (!m.box.intersects(slot.box)) return false;
    ++queries;
    return detail::capsuleTouchesMesh(m, slot.a, slot.b, slot.radius, stack, triangle);
  }
  /// Capsule-octree collision through FCL (no query when the capsule's world AABB misses the
  /// occupied voxels' box); FCL's contact point in `point` when given.
  bool collideOctree(const detail::CapsuleSlot& slot, const OctreeObstacle& octree,
                     Eigen::Vector3d* point);
  /// Exact nearest occupied voxel of `octree` to the capsule, searched only where it would beat
  /// `bound` (a clearance, m) and `best.clearance`; updates `best` and returns true when found.
  bool nearestVoxel(const detail::CapsuleSlot& slot, const OctreeObstacle& octree, double bound,
                    OctreeBest& best);
  /// Whether any of the first n capsules touches an octree (FCL's collision test).
  bool anyOctreeContact(std::size_t n);
  /// The clearance of capsule i to every mesh (FCL's distance traversal, pruned by the best so
  /// far) and octree (nearestVoxel), once per call (visited), until a contact (clearance <= 0).
  void measure(std::size_t i, Nearest& nearest);
  /// measure() over the first n capsules, in the order that prunes best: the previous call's
  /// closest capsule, every kStride-th capsule, then the rest outwards from the closest so far.
  void measureChain(std::size_t n, Nearest& nearest);
  /// In collision: one contact per capsule of the chain that touches a mesh, an octree or lies
  /// inside a solid mesh, at the capsule's middle arc length. Fills `out` (in_collision and the
  /// first contact as the closest point) and returns true when there is one.
  bool collectContacts(const CapsuleChain& chain, ClearanceResult& out);
  /// Out of collision: the clearance, closest capsule, points and arc length of `nearest`.
  void reportNearest(const CapsuleChain& chain, const Nearest& nearest, ClearanceResult& out) const;
  /// Whether the capsule's world AABB overlaps the octree's occupied box.
  static bool near(const detail::CapsuleSlot& slot, const OctreeObstacle& octree) {
    const fcl::AABBd& box = slot.object.getAABB();
    const Eigen::AlignedBox3d& w = detail::implOf(octree).world_box;
    return (box.min_.array() <= w.max().array()).all() &&
           (box.max_.array() >= w.min().array()).all();
  }
};

}  // namespace cannula::environment

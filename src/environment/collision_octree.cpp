/// \file
/// CollisionChecker's octree queries (collision.hpp): collision through FCL's own shape-octree
/// traversal (fcl::collide between the capsule and the fcl::OcTree, after a cull by the world
/// box of the occupied voxels), and the clearance as an exact nearest-first search on the octomap
/// tree itself: a best-first traversal keyed by the exact distance between the capsule's axis
/// segment and each node's cube (in the tree frame), expanding occupied nodes only and stopping
/// once the best lower bound is no better than the best voxel found so far (shared across the
/// capsules of the chain).

#include <fcl/narrowphase/collision.h>

#include <algorithm>
#include <functional>
#include <vector>

#include "closest_points.hpp"
#include "collision_checker_impl.hpp"

namespace cannula::environment {

using Vec3 = Eigen::Vector3d;

bool CollisionChecker::Impl::collideOctree(const detail::CapsuleSlot& slot,
                                           const OctreeObstacle& octree, Vec3* point) {
  if (!near(slot, octree)) return false;
  ++queries;
  collide_result.clear();
  const fcl::CollisionRequestd& request =
      point != nullptr ? octree_contact_request : collide_request;
  fcl::collide(detail::implOf(octree).object.get(), &slot.object, request, collide_result);
  if (!collide_result.isCollision()) return false;
  if (point != nullptr) *point = collide_result.getContact(0).pos;
  return true;
}

bool CollisionChecker::Impl::nearestVoxel(const detail::CapsuleSlot& slot,
                                          const OctreeObstacle& octree, double bound,
                                          OctreeBest& best) {
  const detail::OctreeObstacleImpl& o = detail::implOf(octree);
  const octomap::OcTree& tree = *o.tree;
  const octomap::OcTreeNode* root = tree.getRoot();
  if (root == nullptr || !tree.isNodeOccupied(root)) return false;
  // Rigid: distances in the tree frame are world distances.
  const Eigen::Isometry3d tree_from_world = o.world_from_tree.inverse();
  const Vec3 p = tree_from_world * slot.a, q = tree_from_world * slot.b;
  const double r = slot.geometry->radius;
  double limit = std::min(bound, best.clearance);
  Vec3 on_segment = Vec3::Zero(), on_box = Vec3::Zero();  // set by segmentBoxDistance
  // A capsule whose bound (its distance to the occupied voxels' box) is no better is skipped.
  if (detail::segmentBoxDistance(p, q, o.min, o.max, on_segment, on_box) - r >= limit) return false;
  ++queries;
  const unsigned tree_depth = tree.getTreeDepth();
  const auto cube = [&](const octomap::OcTreeKey& key, unsigned depth, Vec3& lo, Vec3& hi) {
    const double half = 0.5 * tree.getNodeSize(depth);
    const Vec3 centre(tree.keyToCoord(key[0], depth), tree.keyToCoord(key[1], depth),
                      tree.keyToCoord(key[2], depth));
    lo = centre.array() - half;
    hi = centre.array() + half;
  };
  bool found = false;
  Vec3 best_segment = Vec3::Zero(), best_box = Vec3::Zero();
  // A node: a leaf is measured at once (its cube is a voxel, or a pruned block of voxels), an
  // inner node is queued by its cube's distance.
  const auto visit = [&](const octomap::OcTreeNode* node, const octomap::OcTreeKey& key,
                         unsigned depth) {
    Vec3 lo, hi;
    cube(key, depth, lo, hi);
    const double distance = detail::segmentBoxDistance(p, q, lo, hi, on_segment, on_box);
    if (distance - r >= limit) return;
    if (!tree.nodeHasChildren(node)) {
      limit = distance - r;
      best_segment = on_segment;
      best_box = on_box;
      found = true;
      return;
    }
    heap.push_back({distance, node, key, depth});
    std::push_heap(heap.begin(), heap.end(), std::greater<>());
  };
  heap.clear();
  const octomap::OcTreeKey root_key(tree_depth > 0 ? 1u << (tree_depth - 1) : 0,
                                    tree_depth > 0 ? 1u << (tree_depth - 1) : 0,
                                    tree_depth > 0 ? 1u << (tree_depth - 1) : 0);
  visit(root, root_key, 0);
  while (!heap.empty() && heap.front().bound - r < limit) {
    std::pop_heap(heap.begin(), heap.end(), std::greater<>());
    const OctreeEntry e = heap.back();
    heap.pop_back();
    const unsigned depth = e.depth + 1;
    const octomap::key_type offset =
        static_cast<octomap::key_type>(tree_depth > depth ? 1u << (tree_depth - depth - 1) : 0);
    for (unsigned i = 0; i < 8; ++i) {
      if (!tree.nodeChildExists(e.node, i)) continue;
      const octomap::OcTreeNode* child = tree.getNodeChild(e.node, i);
      if (!tree.isNodeOccupied(child)) continue;
      octomap::OcTreeKey key;
      octomap::computeChildKey(i, offset, e.key, key);
      visit(child, key, depth);
    }
  }
  if (!found) return false;
  const double distance = (best_box - best_segment).norm();
  const Vec3 surface = distance > 0.0
                           ? Vec3(best_segment + (r / distance) * (best_box - best_segment))
                           : best_segment;
  best.clearance = limit;
  best.on_robot = o.world_from_tree * surface;
  best.on_obstacle = o.world_from_tree * best_box;
  return true;
}

bool CollisionChecker::Impl::anyOctreeContact(std::size_t n) {
  bool contact = false;
  for (const OctreeObstacle* octree : octrees) {
    for (std::size_t i = 0; i < n && !contact; ++i) {
      contact = collideOctree(*slots[i], *octree, nullptr);
    }
  }
  return contact;
}

}  // namespace cannula::environment

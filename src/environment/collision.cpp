/// \file
/// Capsule chain against mesh obstacles with FCL (cannula::environment).
///
/// FCL's own capsule-triangle tests go through generic GJK (libccd): an allocation per triangle
/// and an accuracy of about its distance tolerance (1e-6 m, a micrometre at our scale). Here
/// FCL's bounding-volume tree (BVHModel<OBBRSS>) is kept, but the leaf test (one capsule against
/// one triangle) is the exact closed form: the distance between the capsule's segment and the
/// triangle, minus the radius. So clearances are exact to rounding, and collision is
/// "segment-triangle distance <= radius".
///
/// Collision (collides, and the contacts of clearance) walks the tree itself: per capsule, after
/// a cull by the world boxes, a depth-first walk testing each node's OBB by the separating axes
/// of the capsule's segment and the OBB grown by the radius (2 matrix-vector products and 6 axis
/// tests; FCL's mesh-shape traversal tests an OBB around the capsule against the node's OBB:
/// 2 matrix products and 15 axes, through its broadphase manager, whose update rebalanced and
/// allocated on every call). collides() became 4.5 to 12 times faster on the real airways,
/// median and 95th percentile (bench/README.md, "collision_bench"). Distances keep FCL's
/// distance traversal.
///
/// Meshes are surfaces, except solid ones (MeshInterior::Occupied and closed): when no capsule
/// touches any triangle, a capsule can still be wholly inside a solid mesh. A connected run of
/// capsules that touches no surface is wholly inside or wholly outside each solid, so the start
/// of each run is tested, by the winding number of the mesh about it (skipped when the point is
/// outside the mesh's box). Lumen walls (MeshInterior::Free) and open meshes are surfaces only.
///
/// Octrees (OctreeObstacle): collision uses FCL's own shape-octree traversal, the clearance an
/// exact nearest-first search on the octomap tree (collision_octree.cpp).
///
/// The pieces: the closest-point routines (closest_points.hpp), the mesh-tree walk
/// (collision_mesh_walk.cpp), the exact leaf tests of FCL's distance traversal
/// (capsule_triangle_solver.hpp), MeshObstacle (mesh_obstacle.cpp), the octree queries
/// (collision_octree.cpp); here, the capsules' placement, collides() and clearance().

#include "cannula/environment/collision.hpp"

#include <fcl/narrowphase/detail/traversal/collision_node.h>
#include <fcl/narrowphase/distance.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <memory>
#include <string>
#include <utility>
#include <vector>

#include "cannula/error.hpp"
#include "closest_points.hpp"
#include "collision_checker_impl.hpp"

namespace cannula::environment {

using Vec3 = Eigen::Vector3d;

namespace {

/// Sets `bv` to the capsule of radius r around segment ab with frame `rotation` (its third
/// column along b - a).
void capsuleBoundingVolume(const Vec3& a, const Vec3& b, double r, const Eigen::Matrix3d& rotation,
                           fcl::OBBRSSd& bv) {
  // Columns (along the axis, across, across): a right-handed frame.
  Eigen::Matrix3d axes;
  axes.col(0) = rotation.col(2);
  axes.col(1) = rotation.col(0);
  axes.col(2) = rotation.col(1);
  const double length = (b - a).norm();
  bv.obb.axis = axes;
  bv.obb.To = 0.5 * (a + b);
  bv.obb.extent = Vec3(0.5 * length + r, r, r);
  bv.rss.axis = axes;
  bv.rss.To = a;  // the rectangle's minimum corner
  bv.rss.l[0] = length;
  bv.rss.l[1] = 0.0;
  bv.rss.r = r;
}

/// What fcl::detail::initialize does for oriented mesh-shape nodes, with the capsule's exact
/// bounding volume instead of computeBV's fit.
template <typename Node, typename Request, typename Result>
void setUpNode(Node& node, const detail::Bvh& model, const fcl::Transform3d& model_pose,
               const detail::CapsuleSlot& slot, const detail::CapsuleTriangleSolver& solver,
               const Request& request, Result& result) {
  node.request = request;
  node.result = &result;
  node.model1 = &model;
  node.tf1 = model_pose;
  node.model2 = slot.geometry.get();
  node.tf2 = slot.object.getTransform();
  node.nsolver = &solver;
  node.model2_bv = slot.bv;
  node.vertices = model.vertices;
  node.tri_indices = model.tri_indices;
}

}  // namespace

void CollisionChecker::Impl::place(const CapsuleChain& chain,
                                   const Eigen::Isometry3d& world_from_base) {
  const std::size_t n = chain.capsules.size();
  if (!world_from_base.matrix().allFinite()) {
    throw Error("CollisionChecker: world_from_base: expected finite entries, got a non-finite one");
  }
  for (std::size_t i = 0; i < n; ++i) {
    const Capsule& c = chain.capsules[i];
    if (!c.a.allFinite() || !c.b.allFinite() || !(c.radius >= 0.0) || !std::isfinite(c.radius)) {
      throw Error("CollisionChecker: capsule " + std::to_string(i) +
                  ": expected finite end points and a finite radius >= 0");
    }
  }
  while (slots.size() < n) slots.push_back(std::make_unique<detail::CapsuleSlot>());
  active = n;
  fcl_placed = false;
  for (std::size_t i = 0; i < n; ++i) {
    const Capsule& c = chain.capsules[i];
    detail::CapsuleSlot& slot = *slots[i];
    slot.a = world_from_base * c.a;
    slot.b = world_from_base * c.b;
    slot.radius = c.radius;
    const Vec3 grow = Vec3::Constant(c.radius);
    slot.box = Eigen::AlignedBox3d(slot.a.cwiseMin(slot.b) - grow, slot.a.cwiseMax(slot.b) + grow);
  }
}

void CollisionChecker::Impl::placeFcl() {
  if (fcl_placed) return;
  for (std::size_t i = 0; i < active; ++i) {
    detail::CapsuleSlot& slot = *slots[i];
    const Vec3 axis = slot.b - slot.a;
    const double length = axis.norm();
    fcl::Transform3d tf = fcl::Transform3d::Identity();
    if (length > 0.0) {
      tf.linear() =
          Eigen::Quaterniond::FromTwoVectors(Vec3::UnitZ(), axis / length).toRotationMatrix();
    }
    tf.translation() = 0.5 * (slot.a + slot.b);
    slot.geometry->radius = slot.radius;
    slot.geometry->lz = length;
    slot.geometry->computeLocalAABB();
    slot.object.setTransform(tf);
    slot.object.computeAABB();
    capsuleBoundingVolume(slot.a, slot.b, slot.radius, tf.linear(), slot.bv);
  }
  fcl_placed = true;
}

CollisionChecker::CollisionChecker(std::vector<const MeshObstacle*> obstacles)
    : CollisionChecker(std::move(obstacles), {}) {}

CollisionChecker::CollisionChecker(std::vector<const MeshObstacle*> obstacles,
                                   std::vector<const OctreeObstacle*> octrees)
    : impl_(std::make_unique<Impl>()) {
  for (std::size_t i = 0; i < octrees.size(); ++i) {
    if (octrees[i] == nullptr) {
      throw Error("CollisionChecker: octree " + std::to_string(i) +
                  ": expected an octree, got null");
    }
  }
  impl_->octrees = std::move(octrees);
  for (std::size_t i = 0; i < obstacles.size(); ++i) {
    if (obstacles[i] == nullptr) {
      throw Error("CollisionChecker: obstacle " + std::to_string(i) +
                  ": expected a mesh, got null");
    }
  }
  impl_->obstacles = std::move(obstacles);
  for (const MeshObstacle* obstacle : impl_->obstacles)
    if (obstacle->solid()) impl_->solids.push_back(obstacle);
}

CollisionChecker::~CollisionChecker() = default;

std::size_t CollisionChecker::queries() const { return impl_->queries; }

bool CollisionChecker::collides(const CapsuleChain& chain,
                                const Eigen::Isometry3d& world_from_base) {
  Impl& d = *impl_;
  if ((d.obstacles.empty() && d.octrees.empty()) || chain.capsules.empty()) return false;
  d.place(chain, world_from_base);
  // Capsule by capsule against each mesh (a cull by the boxes, then the walk of the mesh's
  // tree), stopping at the first contact.
  for (const MeshObstacle* obstacle : d.obstacles) {
    for (std::size_t i = 0; i < d.active; ++i) {
      if (d.collideOne(*d.slots[i], *obstacle, nullptr)) return true;
    }
  }
  if (d.firstInsideSolid() >= 0) return true;
  if (!d.octrees.empty()) d.placeFcl();
  for (const OctreeObstacle* octree : d.octrees) {
    for (std::size_t i = 0; i < d.active; ++i) {
      if (d.collideOctree(*d.slots[i], *octree, nullptr)) return true;
    }
  }
  return false;
}

void CollisionChecker::Impl::measure(std::size_t i, Nearest& nearest) {
  if (visited[i] || nearest.clearance <= 0.0) return;
  visited[i] = 1;
  fcl::DistanceResultd& result = distance_result;
  const detail::CapsuleSlot& slot = *slots[i];
  for (const MeshObstacle* obstacle : obstacles) {
    // FCL prunes with result.min_distance: the best so far, octrees included.
    result.min_distance = std::min(result.min_distance, nearest.clearance);
    ++queries;
    detail::DistanceNode node;
    const auto& impl = detail::implOf(*obstacle);
    setUpNode(node, *impl.model, impl.object->getTransform(), slot, solver, distance_request,
              result);
    fcl::detail::distance(&node);
    if (result.min_distance < nearest.clearance) {
      nearest.clearance = result.min_distance;
      nearest.is_octree = false;
      nearest.capsule = static_cast<int>(i);
    }
    if (nearest.clearance <= 0.0) return;
  }
  for (const OctreeObstacle* octree : octrees) {
    if (nearestVoxel(slot, *octree, nearest.clearance, nearest.octree)) {
      nearest.clearance = nearest.octree.clearance;
      nearest.is_octree = true;
      nearest.capsule = static_cast<int>(i);
    }
    if (nearest.clearance <= 0.0) return;
  }
}

void CollisionChecker::Impl::measureChain(std::size_t n, Nearest& nearest) {
  // A small bound early prunes most traversals near their roots, so the order matters: the
  // previous call's closest capsule (along a motion it is likely close again), then every
  // kStride-th capsule, then the rest outwards from the closest so far (distances vary smoothly
  // along the chain).
  constexpr std::size_t kStride = 6;
  measure(last_closest < n ? last_closest : 0, nearest);
  for (std::size_t i = kStride / 2; i < n; i += kStride) measure(i, nearest);
  const std::size_t centre = nearest.capsule < 0 ? 0 : static_cast<std::size_t>(nearest.capsule);
  for (std::size_t k = 1; k < n; ++k) {
    if (centre + k < n) measure(centre + k, nearest);
    if (k <= centre) measure(centre - k, nearest);
  }
  if (nearest.capsule >= 0) last_closest = static_cast<std::size_t>(nearest.capsule);
}

bool CollisionChecker::Impl::collectContacts(const CapsuleChain& chain, ClearanceResult& out) {
  const std::size_t n = chain.capsules.size();
  for (std::size_t i = 0; i < n; ++i) {
    const detail::CapsuleSlot& slot = *slots[i];
    for (const MeshObstacle* obstacle : obstacles) {
      int triangle = -1;
      if (!collideOne(slot, *obstacle, &triangle)) continue;
      CapsuleContact contact;
      contact.capsule = static_cast<int>(i);
      contact.arc_length = 0.5 * (chain.capsules[i].s_begin + chain.capsules[i].s_end);
      const auto& t = obstacle->mesh().triangles[triangle];
      const auto& v = obstacle->mesh().vertices;
      Vec3 on_segment;
      detail::closestSegmentTriangle(slot.a, slot.b, v[t[0]], v[t[1]], v[t[2]], on_segment,
                                     contact.point);
      out.contacts.push_back(contact);
      break;
    }
    if (!out.contacts.empty() && out.contacts.back().capsule == static_cast<int>(i)) continue;
    for (const OctreeObstacle* octree : octrees) {
      Vec3 point;
      if (!collideOctree(slot, *octree, &point)) continue;
      CapsuleContact contact;
      contact.capsule = static_cast<int>(i);
      contact.arc_length = 0.5 * (chain.capsules[i].s_begin + chain.capsules[i].s_end);
      contact.point = point;
      out.contacts.push_back(contact);
      break;
    }
    if (!out.contacts.empty() && out.contacts.back().capsule == static_cast<int>(i)) continue;
    // Touching no surface, the capsule is wholly inside or outside each solid.
    for (const MeshObstacle* obstacle : solids) {
      if (!insideSolid(*obstacle, slot.a)) continue;
      CapsuleContact contact;
      contact.capsule = static_cast<int>(i);
      contact.arc_length = 0.5 * (chain.capsules[i].s_begin + chain.capsules[i].s_end);
      contact.point = slot.a;
      out.contacts.push_back(contact);
      break;
    }
  }
  if (out.contacts.empty()) return false;
  out.in_collision = true;
  out.clearance = 0.0;
  out.closest_capsule = out.contacts.front().capsule;
  out.closest_arc_length = out.contacts.front().arc_length;
  out.point_on_obstacle = out.contacts.front().point;
  out.point_on_robot = out.contacts.front().point;
  return true;
}

void CollisionChecker::Impl::reportNearest(const CapsuleChain& chain, const Nearest& nearest,
                                           ClearanceResult& out) const {
  const detail::CapsuleSlot& slot = *slots[nearest.capsule];
  out.clearance = std::max(0.0, nearest.clearance);
  out.closest_capsule = nearest.capsule;
  if (nearest.is_octree) {
    out.point_on_robot = nearest.octree.on_robot;
    out.point_on_obstacle = nearest.octree.on_obstacle;
  } else {
    // FCL may order the pair either way: the robot's point is the one of the capsule geometry.
    const fcl::DistanceResultd& result = distance_result;
    const int robot = result.o1 == slot.geometry.get() ? 0 : 1;
    out.point_on_robot = result.nearest_points[robot];
    out.point_on_obstacle = result.nearest_points[1 - robot];
  }
  const Vec3 axis = slot.b - slot.a;
  const double length2 = axis.squaredNorm();
  const double t =
      length2 > 0.0 ? std::clamp((out.point_on_robot - slot.a).dot(axis) / length2, 0.0, 1.0) : 0.5;
  const Capsule& c = chain.capsules[nearest.capsule];
  out.closest_arc_length = c.s_begin + t * (c.s_end - c.s_begin);
}

ClearanceResult CollisionChecker::clearance(const CapsuleChain& chain,
                                            const Eigen::Isometry3d& world_from_base) {
  Impl& d = *impl_;
  ClearanceResult out;
  out.clearance = std::numeric_limits<double>::infinity();
  if ((d.obstacles.empty() && d.octrees.empty()) || chain.capsules.empty()) return out;
  d.place(chain, world_from_base);
  d.placeFcl();
  const std::size_t n = chain.capsules.size();

  // Distances: one best distance shared by every query, so each traversal is pruned by the best
  // found so far (FCL compares its bounding-volume lower bounds with min_distance; the octree
  // search, its cubes' distances).
  d.distance_result.clear();
  Impl::Nearest nearest;
  d.visited.assign(n, 0);
  // Octree contacts are tested first (FCL's collision test, cheap) and, when there is one, no
  // distance is computed.
  const bool octree_contact = d.anyOctreeContact(n);
  if (!octree_contact) {
    d.measureChain(n, nearest);
    if (nearest.capsule < 0) return out;  // cannot happen with a non-empty mesh or octree
  }
  // No surface touched: the chain may still be inside a solid mesh.
  const bool inside_solid = !octree_contact && nearest.clearance > 0.0 && d.firstInsideSolid() >= 0;

  if (octree_contact || nearest.clearance <= 0.0 || inside_solid) {
    if (d.collectContacts(chain, out)) return out;
    // Touching to rounding (distance 0, yet the squared test says apart): free, clearance 0.
    if (nearest.capsule < 0) {
      // The octree contact test and its contact-point variant disagreed (rounding): measure.
      d.measureChain(n, nearest);
      if (nearest.capsule < 0) return out;
    }
  }
  d.reportNearest(chain, nearest, out);
  return out;
}

}  // namespace cannula::environment

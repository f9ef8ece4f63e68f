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
/// Octrees (OctreeObstacle): collision uses FCL's own shape-octree traversal (fcl::collide between
/// the capsule and the fcl::OcTree, after a cull by the world box of the occupied voxels). The
/// clearance is an exact nearest-first search on the octomap tree itself: a best-first traversal
/// keyed by the exact distance between the capsule's axis segment and each node's cube (in the
/// tree frame), expanding occupied nodes only and stopping once the best lower bound is no
/// better than the best voxel found so far (shared across the capsules of the chain).

#include "cannula/environment/collision.hpp"

#include <fcl/geometry/bvh/BVH_model.h>
#include <fcl/geometry/shape/capsule.h>
#include <fcl/narrowphase/collision.h>
#include <fcl/narrowphase/collision_object.h>
#include <fcl/narrowphase/collision_request.h>
#include <fcl/narrowphase/collision_result.h>
#include <fcl/narrowphase/detail/traversal/collision_node.h>
#include <fcl/narrowphase/detail/traversal/distance/mesh_shape_distance_traversal_node.h>
#include <fcl/narrowphase/distance.h>
#include <fcl/narrowphase/distance_request.h>
#include <fcl/narrowphase/distance_result.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <functional>
#include <limits>
#include <type_traits>
#include <vector>

#include "cannula/error.hpp"
#include "octree_impl.hpp"

namespace cannula::environment {
namespace {

using Vec3 = Eigen::Vector3d;

/// Closest point to p on triangle abc (Ericson, Real-Time Collision Detection, 5.1.5).
Vec3 closestPointOnTriangle(const Vec3& p, const Vec3& a, const Vec3& b, const Vec3& c) {
  const Vec3 ab = b - a, ac = c - a, ap = p - a;
  const double d1 = ab.dot(ap), d2 = ac.dot(ap);
  if (d1 <= 0.0 && d2 <= 0.0) return a;
  const Vec3 bp = p - b;
  const double d3 = ab.dot(bp), d4 = ac.dot(bp);
  if (d3 >= 0.0 && d4 <= d3) return b;
  const double vc = d1 * d4 - d3 * d2;
  if (vc <= 0.0 && d1 >= 0.0 && d3 <= 0.0) return a + (d1 / (d1 - d3)) * ab;
  const Vec3 cp = p - c;
  const double d5 = ab.dot(cp), d6 = ac.dot(cp);
  if (d6 >= 0.0 && d5 <= d6) return c;
  const double vb = d5 * d2 - d1 * d6;
  if (vb <= 0.0 && d2 >= 0.0 && d6 <= 0.0) return a + (d2 / (d2 - d6)) * ac;
  const double va = d3 * d6 - d5 * d4;
  if (va <= 0.0 && (d4 - d3) >= 0.0 && (d5 - d6) >= 0.0) {
    return b + ((d4 - d3) / ((d4 - d3) + (d5 - d6))) * (c - b);
  }
  const double denom = 1.0 / (va + vb + vc);
  return a + ab * (vb * denom) + ac * (vc * denom);
}

/// Closest points of segments p1q1 and p2q2 (Ericson 5.1.9); returns the squared distance.
double closestSegmentSegment(const Vec3& p1, const Vec3& q1, const Vec3& p2, const Vec3& q2,
                             Vec3& c1, Vec3& c2) {
  const Vec3 d1 = q1 - p1, d2 = q2 - p2, r = p1 - p2;
  const double a = d1.squaredNorm(), e = d2.squaredNorm(), f = d2.dot(r);
  double s = 0.0, t = 0.0;
  if (a <= 0.0 && e <= 0.0) {
    c1 = p1;
    c2 = p2;
    return (c1 - c2).squaredNorm();
  }
  if (a <= 0.0) {
    t = std::clamp(f / e, 0.0, 1.0);
  } else {
    const double c = d1.dot(r);
    if (e <= 0.0) {
      s = std::clamp(-c / a, 0.0, 1.0);
    } else {
      const double b = d1.dot(d2);
      const double denom = a * e - b * b;
      s = denom > 0.0 ? std::clamp((b * f - c * e) / denom, 0.0, 1.0) : 0.0;
      t = (b * s + f) / e;
      if (t < 0.0) {
        t = 0.0;
        s = std::clamp(-c / a, 0.0, 1.0);
      } else if (t > 1.0) {
        t = 1.0;
        s = std::clamp((b - c) / a, 0.0, 1.0);
      }
    }
  }
  c1 = p1 + s * d1;
  c2 = p2 + t * d2;
  return (c1 - c2).squaredNorm();
}

/// Closest points of segment pq and triangle abc: `on_segment`, `on_triangle`; returns the
/// squared distance (0 when the segment pierces the triangle).
double closestSegmentTriangle(const Vec3& p, const Vec3& q, const Vec3& a, const Vec3& b,
                              const Vec3& c, Vec3& on_segment, Vec3& on_triangle) {
  const Vec3 n = (b - a).cross(c - a);
  const double dp = n.dot(p - a), dq = n.dot(q - a);
  if (((dp <= 0.0 && dq >= 0.0) || (dp >= 0.0 && dq <= 0.0)) && dp != dq) {
    const Vec3 x = p + (dp / (dp - dq)) * (q - p);
    // Inside when x is on the inner side of every edge.
    const bool inside = n.dot((b - a).cross(x - a)) >= 0.0 && n.dot((c - b).cross(x - b)) >= 0.0 &&
                        n.dot((a - c).cross(x - c)) >= 0.0;
    if (inside) {
      on_segment = x;
      on_triangle = x;
      return 0.0;
    }
  }
  Vec3 best_s = p, best_t = closestPointOnTriangle(p, a, b, c);
  double best = (best_s - best_t).squaredNorm();
  {
    const Vec3 t = closestPointOnTriangle(q, a, b, c);
    const double d = (q - t).squaredNorm();
    if (d < best) best = d, best_s = q, best_t = t;
  }
  const Vec3* edges[3][2] = {{&a, &b}, {&b, &c}, {&c, &a}};
  for (const auto& edge : edges) {
    Vec3 cs, ct;
    const double d = closestSegmentSegment(p, q, *edge[0], *edge[1], cs, ct);
    if (d < best) best = d, best_s = cs, best_t = ct;
  }
  on_segment = best_s;
  on_triangle = best_t;
  return best;
}

/// Closest points of segment pq and the axis-aligned box [lo, hi]: `on_segment`, `on_box`; returns
/// the distance (0 when they meet). Exact to rounding: the squared distance to the box is a
/// convex piecewise quadratic along the segment, its pieces bounded where a coordinate crosses a
/// face plane; each piece's minimum is its clamped stationary point.
double segmentBoxDistance(const Vec3& p, const Vec3& q, const Vec3& lo, const Vec3& hi,
                          Vec3& on_segment, Vec3& on_box) {
  const Vec3 d = q - p;
  double ts[8];
  int n = 0;
  ts[n++] = 0.0;
  for (int i = 0; i < 3; ++i) {
    if (d[i] == 0.0) continue;
    for (const double plane : {lo[i], hi[i]}) {
      const double t = (plane - p[i]) / d[i];
      if (t > 0.0 && t < 1.0) ts[n++] = t;
    }
  }
  ts[n++] = 1.0;
  for (int k = 2; k < n - 1; ++k) {  // insertion sort of the crossings (at most 6)
    for (int j = k; j > 1 && ts[j] < ts[j - 1]; --j) std::swap(ts[j], ts[j - 1]);
  }
  double best = std::numeric_limits<double>::infinity();
  for (int k = 0; k + 1 < n; ++k) {
    const double t0 = ts[k], t1 = ts[k + 1], mid = 0.5 * (t0 + t1);
    // On this piece each coordinate stays below, inside or above its slab.
    double num = 0.0, den = 0.0;
    for (int i = 0; i < 3; ++i) {
      const double x = p[i] + mid * d[i];
      const double plane = x < lo[i] ? lo[i] : x > hi[i] ? hi[i] : x;
      if (plane == x) continue;
      num += d[i] * (p[i] - plane);
      den += d[i] * d[i];
    }
    const double t = den > 0.0 ? std::clamp(-num / den, t0, t1) : t0;
    const Vec3 x = p + t * d;
    const Vec3 c = x.cwiseMax(lo).cwiseMin(hi);
    const double d2 = (x - c).squaredNorm();
    if (d2 < best) {
      best = d2;
      on_segment = x;
      on_box = c;
      if (d2 == 0.0) break;
    }
  }
  return std::sqrt(best);
}

/// The narrow phase FCL's mesh-shape traversal nodes call at their leaves, for capsules only:
/// exact capsule-triangle tests (see the file comment).
struct CapsuleTriangleSolver {
  using S = double;

  static void segment(const fcl::Capsuled& capsule, const fcl::Transform3d& tf, Vec3& p, Vec3& q) {
    const Vec3 half = (0.5 * capsule.lz) * tf.linear().col(2);
    p = tf.translation() - half;
    q = tf.translation() + half;
  }

  template <typename Shape>
  bool shapeTriangleIntersect(const Shape& s, const fcl::Transform3d& tf1, const Vec3& P1,
                              const Vec3& P2, const Vec3& P3, const fcl::Transform3d& tf2,
                              Vec3* contact_points = nullptr, double* penetration_depth = nullptr,
                              Vec3* normal = nullptr) const {
    return shapeTriangleIntersect(s, tf1, tf2 * P1, tf2 * P2, tf2 * P3, contact_points,
                                  penetration_depth, normal);
  }

  template <typename Shape>
  bool shapeTriangleIntersect(const Shape& s, const fcl::Transform3d& tf, const Vec3& P1,
                              const Vec3& P2, const Vec3& P3, Vec3* contact_points = nullptr,
                              double* penetration_depth = nullptr, Vec3* normal = nullptr) const {
    static_assert(std::is_same_v<Shape, fcl::Capsuled>, "only capsules are tested here");
    Vec3 p, q, on_segment, on_triangle;
    segment(s, tf, p, q);
    const double d2 = closestSegmentTriangle(p, q, P1, P2, P3, on_segment, on_triangle);
    if (d2 > s.radius * s.radius) return false;
    if (contact_points != nullptr) *contact_points = on_triangle;
    const double d = std::sqrt(d2);
    if (penetration_depth != nullptr) *penetration_depth = s.radius - d;
    if (normal != nullptr) {
      *normal = d > 0.0 ? Vec3((on_triangle - on_segment) / d)
                        : Vec3((P2 - P1).cross(P3 - P1).normalized());
    }
    return true;
  }

  template <typename Shape>
  bool shapeTriangleDistance(const Shape& s, const fcl::Transform3d& tf1, const Vec3& P1,
                             const Vec3& P2, const Vec3& P3, const fcl::Transform3d& tf2,
                             double* dist, Vec3* p1, Vec3* p2) const {
    return shapeTriangleDistance(s, tf1, tf2 * P1, tf2 * P2, tf2 * P3, dist, p1, p2);
  }

  /// dist: capsule-triangle distance (negative inside); p1 on the capsule, p2 on the triangle.
  template <typename Shape>
  bool shapeTriangleDistance(const Shape& s, const fcl::Transform3d& tf, const Vec3& P1,
                             const Vec3& P2, const Vec3& P3, double* dist, Vec3* p1,
                             Vec3* p2) const {
    static_assert(std::is_same_v<Shape, fcl::Capsuled>, "only capsules are measured here");
    Vec3 p, q, on_segment, on_triangle;
    segment(s, tf, p, q);
    const double d = std::sqrt(closestSegmentTriangle(p, q, P1, P2, P3, on_segment, on_triangle));
    if (dist != nullptr) *dist = d - s.radius;
    if (p1 != nullptr) {
      *p1 = d > 0.0 ? Vec3(on_segment + (s.radius / d) * (on_triangle - on_segment)) : on_segment;
    }
    if (p2 != nullptr) *p2 = on_triangle;
    return true;
  }
};

using Bvh = fcl::BVHModel<fcl::OBBRSSd>;
using DistanceNode =
    fcl::detail::MeshShapeDistanceTraversalNodeOBBRSS<fcl::Capsuled, CapsuleTriangleSolver>;

}  // namespace

// --- MeshObstacle -------------------------------------------------------------------------------

struct MeshObstacle::Impl {
  TriangleMesh mesh;
  std::string name;
  MeshInterior interior = MeshInterior::Free;
  bool closed = false;
  Eigen::AlignedBox3d box;  ///< the vertices' box (world frame)
  /// Triangle t's corners, packed in FCL's primitive order (a leaf's primitive id is t).
  std::vector<std::array<Vec3, 3>> corners;
  std::shared_ptr<Bvh> model;
  std::unique_ptr<fcl::CollisionObjectd> object;  ///< identity pose: the mesh is in world frame
};

MeshObstacle::MeshObstacle(TriangleMesh mesh, std::string name, MeshInterior interior)
    : impl_(std::make_unique<Impl>()) {
  validateMesh(mesh, name, false);
  impl_->mesh = std::move(mesh);
  impl_->name = std::move(name);
  impl_->interior = interior;
  impl_->closed = isClosed(impl_->mesh);
  impl_->box.setEmpty();
  for (const Vec3& v : impl_->mesh.vertices) impl_->box.extend(v);
  const TriangleMesh& m = impl_->mesh;
  impl_->corners.reserve(m.triangles.size());
  for (const auto& t : m.triangles) {
    impl_->corners.push_back({m.vertices[static_cast<std::size_t>(t[0])],
                              m.vertices[static_cast<std::size_t>(t[1])],
                              m.vertices[static_cast<std::size_t>(t[2])]});
  }
  std::vector<fcl::Vector3d> vertices(m.vertices.begin(), m.vertices.end());
  std::vector<fcl::Triangle> triangles;
  triangles.reserve(m.triangles.size());
  for (const auto& t : m.triangles) triangles.emplace_back(t[0], t[1], t[2]);
  impl_->model = std::make_shared<Bvh>();
  if (impl_->model->beginModel(static_cast<int>(triangles.size()),
                               static_cast<int>(vertices.size())) != fcl::BVH_OK ||
      impl_->model->addSubModel(vertices, triangles) != fcl::BVH_OK ||
      impl_->model->endModel() != fcl::BVH_OK) {
    throw Error(impl_->name + ": FCL could not build the bounding-volume hierarchy");
  }
  impl_->model->computeLocalAABB();
  impl_->object = std::make_unique<fcl::CollisionObjectd>(impl_->model);
  impl_->object->computeAABB();
}

MeshObstacle::~MeshObstacle() = default;
MeshObstacle::MeshObstacle(MeshObstacle&&) noexcept = default;
MeshObstacle& MeshObstacle::operator=(MeshObstacle&&) noexcept = default;
const TriangleMesh& MeshObstacle::mesh() const { return impl_->mesh; }
const std::string& MeshObstacle::name() const { return impl_->name; }
MeshInterior MeshObstacle::interior() const { return impl_->interior; }
bool MeshObstacle::closed() const { return impl_->closed; }
bool MeshObstacle::solid() const {
  return impl_->interior == MeshInterior::Occupied && impl_->closed;
}

// --- CollisionChecker ---------------------------------------------------------------------------

namespace {

/// Whether a capsule (axis midpoint `mid`, half axis `half`, radius r; world frame) may touch
/// anything inside `obb`: the segment against the box grown by r on every side, by the
/// separating axes of a segment and a box (Ericson, Real-Time Collision Detection, 5.3.3: the
/// box's three axes and their cross products with the segment). The grown box holds every
/// point within r of the box, so the test is conservative; against rounding the bounds carry a
/// relative slack of 1e-9 and the box a margin `slack` (m) for a flat box (a leaf's triangle)
/// and a capsule of radius 0.
inline bool capsuleMayTouchObb(const Vec3& mid, const Vec3& half, double r, double slack,
                               const fcl::OBBd& obb) {
  constexpr double kSlack = 1.0 + 1e-9;
  const Vec3 m = obb.axis.transpose() * (mid - obb.To);
  const Vec3 e = (obb.extent.array() + r) * kSlack + slack;
  const Vec3 d = obb.axis.transpose() * half;
  const Vec3 ad = d.cwiseAbs() * kSlack;
  if (std::abs(m.x()) > e.x() + ad.x() || std::abs(m.y()) > e.y() + ad.y() ||
      std::abs(m.z()) > e.z() + ad.z())
    return false;
  if (std::abs(m.y() * d.z() - m.z() * d.y()) > (e.y() * ad.z() + e.z() * ad.y()) * kSlack)
    return false;
  if (std::abs(m.z() * d.x() - m.x() * d.z()) > (e.x() * ad.z() + e.z() * ad.x()) * kSlack)
    return false;
  if (std::abs(m.x() * d.y() - m.y() * d.x()) > (e.x() * ad.y() + e.y() * ad.x()) * kSlack)
    return false;
  return true;
}

/// Whether the capsule (segment pq, radius r, world frame) touches a triangle of the mesh: a
/// depth-first walk of FCL's bounding-volume tree (its OBBs, tested by capsuleMayTouchObb),
/// the leaves by the exact segment-triangle distance (as CapsuleTriangleSolver). Stops at the
/// first contact and puts its triangle in `triangle`. `stack` is the walk's storage.
bool capsuleTouchesMesh(const MeshObstacle::Impl& mesh, const Vec3& p, const Vec3& q, double r,
                        std::vector<int>& stack, int* triangle) {
  const fcl::BVNode<fcl::OBBRSSd>* nodes = &mesh.model->getBV(0);
  const Vec3 mid = 0.5 * (p + q), half = 0.5 * (q - p);
  const double r2 = r * r;
  // Rounding of the coordinates' differences: far below a micrometre at any world scale.
  const double slack = 1e-12 * (1.0 + mid.cwiseAbs().maxCoeff() + half.norm());
  stack.clear();
  stack.push_back(0);
  while (!stack.empty()) {
    const fcl::BVNode<fcl::OBBRSSd>& node = nodes[stack.back()];
    stack.pop_back();
    if (!capsuleMayTouchObb(mid, half, r, slack, node.bv.obb)) continue;
    if (node.first_child < 0) {  // a leaf: one triangle
      const int t = -(node.first_child + 1);
      const std::array<Vec3, 3>& c = mesh.corners[static_cast<std::size_t>(t)];
      Vec3 on_segment, on_triangle;
      if (closestSegmentTriangle(p, q, c[0], c[1], c[2], on_segment, on_triangle) <= r2) {
        if (triangle != nullptr) *triangle = t;
        return true;
      }
      continue;
    }
    stack.push_back(node.first_child + 1);
    stack.push_back(node.first_child);
  }
  return false;
}

/// One capsule of the chain as an FCL object (geometry and pose updated per call).
struct CapsuleSlot {
  std::shared_ptr<fcl::Capsuled> geometry = std::make_shared<fcl::Capsuled>(1.0, 1.0);
  fcl::CollisionObjectd object{geometry};
  Vec3 a = Vec3::Zero(), b = Vec3::Zero();  ///< segment in world frame
  double radius = 0.0;
  Eigen::AlignedBox3d box;  ///< the capsule's world-frame box (culling)
  /// The capsule's exact bounding volume (world frame): FCL's computeBV would fit one to 36
  /// points of an enclosing polytope (an allocation and an eigen decomposition per query, and a
  /// looser volume, so weaker culling).
  fcl::OBBRSSd bv;
};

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
void setUpNode(Node& node, const Bvh& model, const fcl::Transform3d& model_pose,
               const CapsuleSlot& slot, const CapsuleTriangleSolver& solver, const Request& request,
               Result& result) {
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

struct CollisionChecker::Impl {
  std::vector<const MeshObstacle*> obstacles;
  std::vector<const MeshObstacle*> solids;  ///< the obstacles whose inside collides
  std::vector<const OctreeObstacle*> octrees;
  std::vector<std::unique_ptr<CapsuleSlot>> slots;
  std::size_t active = 0;   ///< capsules of the current chain (slots may hold more)
  bool fcl_placed = false;  ///< the slots' FCL objects match the current chain
  std::vector<int> stack;   ///< the mesh walk's storage (kept across calls)
  std::size_t queries = 0;
  std::size_t last_closest = 0;  ///< closest capsule of the last clearance (tried first)
  std::vector<char> visited;     ///< capsules measured in this clearance call
  CapsuleTriangleSolver solver;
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
    Vec3 on_robot = Vec3::Zero(), on_obstacle = Vec3::Zero();
  };

  /// Places the chain's capsules in the world frame (segments, radii and boxes; checks them).
  void place(const CapsuleChain& chain, const Eigen::Isometry3d& world_from_base);
  /// Sets the slots' FCL objects (pose, geometry, bounding volume) for the placed chain: only
  /// the FCL queries need them (distances, octrees), so collides() on meshes does without.
  void placeFcl();
  /// Whether `point` lies inside the solid mesh `obstacle` (its box first, then its winding
  /// number).
  static bool insideSolid(const MeshObstacle& obstacle, const Vec3& point) {
    const MeshObstacle::Impl& m = obstacle.impl();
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
  bool collideOne(const CapsuleSlot& slot, const MeshObstacle& obstacle, int* triangle) {
    const MeshObstacle::Impl& m = obstacle.impl();
    if (!m.box.intersects(slot.box)) return false;
    ++queries;
    return capsuleTouchesMesh(m, slot.a, slot.b, slot.radius, stack, triangle);
  }
  /// Capsule-octree collision through FCL (no query when the capsule's world AABB misses the
  /// occupied voxels' box); FCL's contact point in `point` when given.
  bool collideOctree(const CapsuleSlot& slot, const OctreeObstacle& octree, Vec3* point);
  /// Exact nearest occupied voxel of `octree` to the capsule, searched only where it would beat
  /// `bound` (a clearance, m) and `best.clearance`; updates `best` and returns true when found.
  bool nearestVoxel(const CapsuleSlot& slot, const OctreeObstacle& octree, double bound,
                    OctreeBest& best);
  /// Whether the capsule's world AABB overlaps the octree's occupied box.
  static bool near(const CapsuleSlot& slot, const OctreeObstacle& octree) {
    const fcl::AABBd& box = slot.object.getAABB();
    const Eigen::AlignedBox3d& w = octree.impl().world_box;
    return (box.min_.array() <= w.max().array()).all() &&
           (box.max_.array() >= w.min().array()).all();
  }
};

bool CollisionChecker::Impl::collideOctree(const CapsuleSlot& slot, const OctreeObstacle& octree,
                                           Vec3* point) {
  if (!near(slot, octree)) return false;
  ++queries;
  collide_result.clear();
  const fcl::CollisionRequestd& request =
      point != nullptr ? octree_contact_request : collide_request;
  fcl::collide(octree.impl().object.get(), &slot.object, request, collide_result);
  if (!collide_result.isCollision()) return false;
  if (point != nullptr) *point = collide_result.getContact(0).pos;
  return true;
}

bool CollisionChecker::Impl::nearestVoxel(const CapsuleSlot& slot, const OctreeObstacle& octree,
                                          double bound, OctreeBest& best) {
  const OctreeObstacle::Impl& o = octree.impl();
  const octomap::OcTree& tree = *o.tree;
  const octomap::OcTreeNode* root = tree.getRoot();
  if (root == nullptr || !tree.isNodeOccupied(root)) return false;
  // Rigid: distances in the tree frame are world distances.
  const Eigen::Isometry3d tree_from_world = o.world_from_tree.inverse();
  const Vec3 p = tree_from_world * slot.a, q = tree_from_world * slot.b;
  const double r = slot.geometry->radius;
  double limit = std::min(bound, best.clearance);
  Vec3 on_segment, on_box;
  // A capsule whose bound (its distance to the occupied voxels' box) is no better is skipped.
  if (segmentBoxDistance(p, q, o.min, o.max, on_segment, on_box) - r >= limit) return false;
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
    const double distance = segmentBoxDistance(p, q, lo, hi, on_segment, on_box);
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
  while (slots.size() < n) slots.push_back(std::make_unique<CapsuleSlot>());
  active = n;
  fcl_placed = false;
  for (std::size_t i = 0; i < n; ++i) {
    const Capsule& c = chain.capsules[i];
    CapsuleSlot& slot = *slots[i];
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
    CapsuleSlot& slot = *slots[i];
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

ClearanceResult CollisionChecker::clearance(const CapsuleChain& chain,
                                            const Eigen::Isometry3d& world_from_base) {
  Impl& d = *impl_;
  ClearanceResult out;
  out.clearance = std::numeric_limits<double>::infinity();
  if ((d.obstacles.empty() && d.octrees.empty()) || chain.capsules.empty()) return out;
  d.place(chain, world_from_base);
  d.placeFcl();
  const std::size_t n = chain.capsules.size();

  // Distances first: one best distance shared by every query, so each traversal is pruned by
  // the best found so far (FCL compares its bounding-volume lower bounds with min_distance; the
  // octree search, its cubes' distances). A small bound early prunes most traversals near their
  // roots, so the order matters: the previous call's closest capsule (along a motion it is
  // likely close again), then every kStride-th capsule, then the rest outwards from the closest
  // so far (distances vary smoothly along the chain).
  constexpr std::size_t kStride = 6;
  fcl::DistanceResultd& result = d.distance_result;
  result.clear();
  Impl::OctreeBest octree_best;
  double best_value = std::numeric_limits<double>::infinity();
  bool best_is_octree = false;  ///< the best is octree_best's, not result's (a mesh's)
  d.visited.assign(n, 0);
  int best = -1;
  const auto query = [&](std::size_t i) {
    if (d.visited[i] || best_value <= 0.0) return;
    d.visited[i] = 1;
    const CapsuleSlot& slot = *d.slots[i];
    for (const MeshObstacle* obstacle : d.obstacles) {
      // FCL prunes with result.min_distance: the best so far, octrees included.
      result.min_distance = std::min(result.min_distance, best_value);
      ++d.queries;
      DistanceNode node;
      const auto& impl = obstacle->impl();
      setUpNode(node, *impl.model, impl.object->getTransform(), slot, d.solver, d.distance_request,
                result);
      fcl::detail::distance(&node);
      if (result.min_distance < best_value) {
        best_value = result.min_distance;
        best_is_octree = false;
        best = static_cast<int>(i);
      }
      if (best_value <= 0.0) return;
    }
    for (const OctreeObstacle* octree : d.octrees) {
      if (d.nearestVoxel(slot, *octree, best_value, octree_best)) {
        best_value = octree_best.clearance;
        best_is_octree = true;
        best = static_cast<int>(i);
      }
      if (best_value <= 0.0) return;
    }
  };
  // Octree contacts are tested first (FCL's collision test, cheap) and, when there is one, no
  // distance is computed.
  bool octree_contact = false;
  for (const OctreeObstacle* octree : d.octrees) {
    for (std::size_t i = 0; i < n && !octree_contact; ++i) {
      octree_contact = d.collideOctree(*d.slots[i], *octree, nullptr);
    }
  }
  const auto distances = [&] {
    query(d.last_closest < n ? d.last_closest : 0);
    for (std::size_t i = kStride / 2; i < n; i += kStride) query(i);
    const std::size_t centre = best < 0 ? 0 : static_cast<std::size_t>(best);
    for (std::size_t k = 1; k < n; ++k) {
      if (centre + k < n) query(centre + k);
      if (k <= centre) query(centre - k);
    }
    if (best >= 0) d.last_closest = static_cast<std::size_t>(best);
  };
  if (!octree_contact) {
    distances();
    if (best < 0) return out;  // cannot happen with a non-empty mesh or octree
  }
  // No surface touched: the chain may still be inside a solid mesh.
  const bool inside_solid = !octree_contact && best_value > 0.0 && d.firstInsideSolid() >= 0;

  if (octree_contact || best_value <= 0.0 || inside_solid) {
    // In collision: every capsule touching some obstacle, at the capsule's middle arc length.
    for (std::size_t i = 0; i < n; ++i) {
      const CapsuleSlot& slot = *d.slots[i];
      for (const MeshObstacle* obstacle : d.obstacles) {
        int triangle = -1;
        if (!d.collideOne(slot, *obstacle, &triangle)) continue;
        CapsuleContact contact;
        contact.capsule = static_cast<int>(i);
        contact.arc_length = 0.5 * (chain.capsules[i].s_begin + chain.capsules[i].s_end);
        const auto& t = obstacle->mesh().triangles[triangle];
        const auto& v = obstacle->mesh().vertices;
        Vec3 on_segment;
        closestSegmentTriangle(slot.a, slot.b, v[t[0]], v[t[1]], v[t[2]], on_segment,
                               contact.point);
        out.contacts.push_back(contact);
        break;
      }
      if (!out.contacts.empty() && out.contacts.back().capsule == static_cast<int>(i)) continue;
      for (const OctreeObstacle* octree : d.octrees) {
        Vec3 point;
        if (!d.collideOctree(slot, *octree, &point)) continue;
        CapsuleContact contact;
        contact.capsule = static_cast<int>(i);
        contact.arc_length = 0.5 * (chain.capsules[i].s_begin + chain.capsules[i].s_end);
        contact.point = point;
        out.contacts.push_back(contact);
        break;
      }
      if (!out.contacts.empty() && out.contacts.back().capsule == static_cast<int>(i)) continue;
      // Touching no surface, the capsule is wholly inside or outside each solid.
      for (const MeshObstacle* obstacle : d.solids) {
        if (!Impl::insideSolid(*obstacle, slot.a)) continue;
        CapsuleContact contact;
        contact.capsule = static_cast<int>(i);
        contact.arc_length = 0.5 * (chain.capsules[i].s_begin + chain.capsules[i].s_end);
        contact.point = slot.a;
        out.contacts.push_back(contact);
        break;
      }
    }
    if (!out.contacts.empty()) {
      out.in_collision = true;
      out.clearance = 0.0;
      out.closest_capsule = out.contacts.front().capsule;
      out.closest_arc_length = out.contacts.front().arc_length;
      out.point_on_obstacle = out.contacts.front().point;
      out.point_on_robot = out.contacts.front().point;
      return out;
    }
    // Touching to rounding (distance 0, yet the squared test says apart): free, clearance 0.
    if (best < 0) {
      // The octree contact test and its contact-point variant disagreed (rounding): measure.
      distances();
      if (best < 0) return out;
    }
  }

  const CapsuleSlot& slot = *d.slots[best];
  out.clearance = std::max(0.0, best_value);
  out.closest_capsule = best;
  if (best_is_octree) {
    out.point_on_robot = octree_best.on_robot;
    out.point_on_obstacle = octree_best.on_obstacle;
  } else {
    // FCL may order the pair either way: the robot's point is the one of the capsule geometry.
    const int robot = result.o1 == slot.geometry.get() ? 0 : 1;
    out.point_on_robot = result.nearest_points[robot];
    out.point_on_obstacle = result.nearest_points[1 - robot];
  }
  const Vec3 axis = slot.b - slot.a;
  const double length2 = axis.squaredNorm();
  const double t =
      length2 > 0.0 ? std::clamp((out.point_on_robot - slot.a).dot(axis) / length2, 0.0, 1.0) : 0.5;
  const Capsule& c = chain.capsules[best];
  out.closest_arc_length = c.s_begin + t * (c.s_end - c.s_begin);
  return out;
}

}  // namespace cannula::environment

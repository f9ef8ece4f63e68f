/// \file
/// The collision walk of a mesh's bounding-volume tree (collision_mesh_walk.hpp): per capsule, a
/// depth-first walk testing each node's OBB by the separating axes of the capsule's segment and
/// the OBB grown by the radius (2 matrix-vector products and 6 axis tests; FCL's mesh-shape
/// traversal tests an OBB around the capsule against the node's OBB: 2 matrix products and 15
/// axes), each leaf by the exact segment-triangle distance, stopping at the first contact.

#include "collision_mesh_walk.hpp"

#include <fcl/geometry/bvh/BVH_model.h>

#include <array>
#include <cmath>

#include "closest_points.hpp"

namespace cannula::environment::detail {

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

}  // namespace

bool capsuleTouchesMesh(const MeshObstacleImpl& mesh, const Vec3& p, const Vec3& q, double r,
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

}  // namespace cannula::environment::detail

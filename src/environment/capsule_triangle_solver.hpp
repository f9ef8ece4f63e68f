#pragma once
/// \file
/// The exact capsule-triangle narrow phase that FCL's mesh-shape distance traversal calls at its
/// leaves (private header, not installed). FCL's own capsule-triangle tests go through generic
/// GJK (libccd): an allocation per triangle and an accuracy of about its distance tolerance
/// (1e-6 m); these are the closed forms of closest_points.hpp, exact to rounding.

#include <fcl/geometry/shape/capsule.h>
#include <fcl/narrowphase/detail/traversal/distance/mesh_shape_distance_traversal_node.h>

#include <Eigen/Geometry>
#include <cmath>
#include <type_traits>

#include "closest_points.hpp"

namespace cannula::environment::detail {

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

/// FCL's mesh-shape distance traversal on OBBRSS trees with the exact leaf tests.
using DistanceNode =
    fcl::detail::MeshShapeDistanceTraversalNodeOBBRSS<fcl::Capsuled, CapsuleTriangleSolver>;

}  // namespace cannula::environment::detail

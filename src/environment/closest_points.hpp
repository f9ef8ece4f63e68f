#pragma once
/// \file
/// Exact closest points between segments, triangles and axis-aligned boxes: the leaf tests of the
/// collision and clearance queries (private header, not installed; inline, as they run in the
/// queries' innermost loops). Every routine is frame-free (all arguments in one frame) and in the
/// arguments' length unit.

#include <Eigen/Core>
#include <algorithm>
#include <cmath>
#include <limits>
#include <utility>

namespace cannula::environment::detail {

using Vec3 = Eigen::Vector3d;

/// Closest point to p on triangle abc (Ericson, Real-Time Collision Detection, 5.1.5).
inline Vec3 closestPointOnTriangle(const Vec3& p, const Vec3& a, const Vec3& b, const Vec3& c) {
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
inline double closestSegmentSegment(const Vec3& p1, const Vec3& q1, const Vec3& p2, const Vec3& q2,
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
inline double closestSegmentTriangle(const Vec3& p, const Vec3& q, const Vec3& a, const Vec3& b,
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
inline double segmentBoxDistance(const Vec3& p, const Vec3& q, const Vec3& lo, const Vec3& hi,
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

}  // namespace cannula::environment::detail

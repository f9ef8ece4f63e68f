#pragma once
/// \file
/// Meshes of analytic shapes (m): for tests with closed-form clearances and for synthetic scenes.
/// A polygon of N sides inscribed in a circle of radius r lies inside it by at most
/// r (1 - cos(pi / N)): tests against the analytic shape must allow for that.

#include "cannula/environment/mesh.hpp"

namespace cannula::environment {

/// The lateral surface of the cylinder of radius `radius` around the z axis from z = 0 to
/// z = length, `segments` vertices around (>= 3) and `rings` + 1 circles along (>= 1);
/// with `capped` the two ends are closed by fans around a centre vertex (a closed surface).
/// Vertices lie on the exact cylinder; triangles wind counter-clockwise seen from outside;
/// segments * rings * 2 triangles (+ 2 segments when capped). Throws cannula::Error on
/// non-positive or non-finite sizes, segments < 3 or rings < 1.
TriangleMesh cylinderMesh(double radius, double length, int segments, int rings, bool capped);

/// A tube of radius `tube_radius` around a circular centreline of radius `bend_radius` in the
/// x-z plane that starts at the origin along +z and bends towards +x through `angle` (rad,
/// 0 < angle <= 2 pi), open at both ends: the torus-like bend of an airway. `segments` vertices
/// around each circle (>= 3), `steps` circles along (>= 1); vertices lie exactly at distance
/// tube_radius from the centreline circle (centre (bend_radius, 0, 0)), triangles wind
/// counter-clockwise seen from outside the tube. With angle = 2 pi the last circle is the first
/// (a closed torus, segments * steps vertices). Throws cannula::Error on bad sizes or
/// tube_radius >= bend_radius.
TriangleMesh bentTubeMesh(double bend_radius, double tube_radius, double angle, int segments,
                          int steps);

/// An axis-aligned box centred at the origin with the given full edge lengths (8 vertices,
/// 12 triangles wound counter-clockwise seen from outside). Throws cannula::Error unless every
/// size is positive and finite.
TriangleMesh boxMesh(const Eigen::Vector3d& size);

}  // namespace cannula::environment

#include "cannula/environment/primitives.hpp"

#include <cmath>
#include <limits>
#include <string>

#include "cannula/error.hpp"

namespace cannula::environment {

namespace {

constexpr double kTwoPi = 6.28318530717958647692;

void requirePositive(double value, const char* what) {
  if (!(value > 0.0) || !std::isfinite(value))
    throw Error(std::string(what) + ": expected a positive finite length, got " +
                cannula::numberText(value));
}

void requireCount(int value, int minimum, const char* what) {
  if (value < minimum)
    throw Error(std::string(what) + ": expected at least " + std::to_string(minimum) + ", got " +
                std::to_string(value));
}

// Vertex indices are ints: refuse grids with more vertices than an int holds.
void requireIndexable(long long vertices) {
  if (vertices > std::numeric_limits<int>::max())
    throw Error("mesh resolution: expected at most " +
                std::to_string(std::numeric_limits<int>::max()) + " vertices, got " +
                std::to_string(vertices));
}

// The quad (i, k), (i, k+1), (i+1, k+1), (i+1, k) of a grid of `segments` columns (wrapping
// around) as two triangles; `flip` reverses their winding.
void addQuad(TriangleMesh& mesh, int v00, int v01, int v11, int v10, bool flip) {
  if (flip) {
    mesh.triangles.push_back({v00, v11, v01});
    mesh.triangles.push_back({v00, v10, v11});
  } else {
    mesh.triangles.push_back({v00, v01, v11});
    mesh.triangles.push_back({v00, v11, v10});
  }
}

}  // namespace

TriangleMesh cylinderMesh(double radius, double length, int segments, int rings, bool capped) {
  requirePositive(radius, "cylinder radius");
  requirePositive(length, "cylinder length");
  requireCount(segments, 3, "cylinder segments");
  requireCount(rings, 1, "cylinder rings");
  requireIndexable(static_cast<long long>(segments) * (rings + 1LL) + 2);

  TriangleMesh mesh;
  mesh.vertices.reserve(static_cast<std::size_t>(segments) * (rings + 1) + (capped ? 2 : 0));
  mesh.triangles.reserve(static_cast<std::size_t>(segments) * rings * 2 +
                         (capped ? 2 * segments : 0));
  for (int r = 0; r <= rings; ++r) {
    const double z = r == rings ? length : length * r / rings;
    for (int k = 0; k < segments; ++k) {
      const double phi = kTwoPi * k / segments;
      mesh.vertices.emplace_back(radius * std::cos(phi), radius * std::sin(phi), z);
    }
  }
  const auto index = [segments](int r, int k) { return r * segments + k % segments; };
  // Around +phi then up +z: (e_phi x e_z) = e_r, outward.
  for (int r = 0; r < rings; ++r)
    for (int k = 0; k < segments; ++k)
      addQuad(mesh, index(r, k), index(r, k + 1), index(r + 1, k + 1), index(r + 1, k), false);
  if (capped) {
    const int bottom = static_cast<int>(mesh.vertices.size());
    mesh.vertices.emplace_back(0.0, 0.0, 0.0);
    const int top = bottom + 1;
    mesh.vertices.emplace_back(0.0, 0.0, length);
    for (int k = 0; k < segments; ++k) {
      mesh.triangles.push_back({bottom, index(0, k + 1), index(0, k)});       // normal -z
      mesh.triangles.push_back({top, index(rings, k), index(rings, k + 1)});  // normal +z
    }
  }
  return mesh;
}

TriangleMesh bentTubeMesh(double bend_radius, double tube_radius, double angle, int segments,
                          int steps) {
  requirePositive(bend_radius, "bent tube bend_radius");
  requirePositive(tube_radius, "bent tube tube_radius");
  if (!(tube_radius < bend_radius))
    throw Error("bent tube tube_radius: expected less than bend_radius " +
                cannula::numberText(bend_radius) + ", got " + cannula::numberText(tube_radius));
  if (!(angle > 0.0) || !(angle <= kTwoPi))
    throw Error("bent tube angle: expected in (0, 2 pi] rad, got " + cannula::numberText(angle));
  requireCount(segments, 3, "bent tube segments");
  requireCount(steps, 1, "bent tube steps");
  requireIndexable(static_cast<long long>(segments) * (steps + 1LL));

  // A whole turn closes on itself: the last circle is the first (a torus, no duplicate seam).
  const bool closed = angle == kTwoPi;
  const int circles = closed ? steps : steps + 1;
  TriangleMesh mesh;
  mesh.vertices.reserve(static_cast<std::size_t>(segments) * circles);
  mesh.triangles.reserve(static_cast<std::size_t>(segments) * steps * 2);
  for (int i = 0; i < circles; ++i) {
    const double theta = i == steps ? angle : angle * i / steps;
    const double c = std::cos(theta), s = std::sin(theta);
    // Centreline point (R (1 - cos), 0, R sin) = centre (R, 0, 0) + R e1 with
    // e1 = (-cos, 0, sin) pointing away from the bend's centre; e2 = +y.
    for (int k = 0; k < segments; ++k) {
      const double phi = kTwoPi * k / segments;
      const double rho = bend_radius + tube_radius * std::cos(phi);  // distance from the y axis
      mesh.vertices.emplace_back(bend_radius - rho * c, tube_radius * std::sin(phi), rho * s);
    }
  }
  const auto index = [segments, circles](int i, int k) {
    return (i % circles) * segments + k % segments;
  };
  // Around +phi then along the tangent: e_phi x t points into the tube, so the quads are flipped.
  for (int i = 0; i < steps; ++i)
    for (int k = 0; k < segments; ++k)
      addQuad(mesh, index(i, k), index(i, k + 1), index(i + 1, k + 1), index(i + 1, k), true);
  return mesh;
}

TriangleMesh boxMesh(const Eigen::Vector3d& size) {
  requirePositive(size.x(), "box size x");
  requirePositive(size.y(), "box size y");
  requirePositive(size.z(), "box size z");
  TriangleMesh mesh;
  mesh.vertices.reserve(8);
  // Vertex v = bit 0: +x, bit 1: +y, bit 2: +z.
  for (int v = 0; v < 8; ++v)
    mesh.vertices.emplace_back((v & 1 ? 0.5 : -0.5) * size.x(), (v & 2 ? 0.5 : -0.5) * size.y(),
                               (v & 4 ? 0.5 : -0.5) * size.z());
  mesh.triangles.reserve(12);
  for (int a = 0; a < 3; ++a) {
    // The face normal to axis a spans axes b, c with e_b x e_c = e_a.
    const int b = (a + 1) % 3, c = (a + 2) % 3;
    const auto corner = [&](int side, int in_b, int in_c) {
      return (side << a) | (in_b << b) | (in_c << c);
    };
    for (int side = 0; side < 2; ++side) {
      // (0,0), (1,0), (1,1), (0,1) in (b, c) turns counter-clockwise about +e_a.
      addQuad(mesh, corner(side, 0, 0), corner(side, 1, 0), corner(side, 1, 1), corner(side, 0, 1),
              side == 0);
    }
  }
  return mesh;
}

}  // namespace cannula::environment

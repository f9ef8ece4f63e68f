#pragma once
/// \file
/// Triangle meshes of the world (airway walls, obstacles), loaded through assimp.
/// Part of cannula::environment. No assimp or FCL header is included here.
///
/// Frames and units: a TriangleMesh is in metres, in the world (mesh) frame after the load
/// options' transform. Files declare their own length unit (e.g. "mm" for the airway data); the
/// caller passes it as metres_per_unit.

#include <Eigen/Geometry>
#include <array>
#include <string>
#include <vector>

namespace cannula::environment {

/// An indexed triangle mesh (m). Triangles index `vertices`, counter-clockwise seen from outside
/// for closed surfaces (the orientation is not relied on).
struct TriangleMesh {
  std::vector<Eigen::Vector3d> vertices;
  std::vector<std::array<int, 3>> triangles;
};

struct MeshLoadOptions {
  double metres_per_unit = 1e-3;  ///< the file's length unit in metres (> 0)
  /// Applied after scaling to metres: world = transform * (metres_per_unit * file point).
  Eigen::Isometry3d transform = Eigen::Isometry3d::Identity();
  /// Remove zero-area triangles instead of refusing the mesh (their count is returned).
  bool drop_degenerate = false;
};

struct MeshInfo {
  std::size_t triangles = 0;
  std::size_t vertices = 0;
  std::size_t degenerate_dropped = 0;
  Eigen::AlignedBox3d bounds;  ///< m, world frame
  bool closed = false;         ///< isClosed(mesh): watertight and consistently oriented
};

/// Loads every mesh of a file assimp reads (STL, OBJ, PLY, OFF, ...), merged into one, with
/// aiProcess_Triangulate | aiProcess_JoinIdenticalVertices | aiProcess_PreTransformVertices (so
/// node transforms apply and STL's unwelded vertices are welded). Throws cannula::Error naming
/// the file when it cannot be read, holds no triangle, has a NaN or infinite coordinate, or a
/// degenerate (zero-area) triangle while drop_degenerate is false, or when metres_per_unit is
/// not positive.
TriangleMesh loadMesh(const std::string& path, const MeshLoadOptions& options = {},
                      MeshInfo* info = nullptr);

/// True when the mesh is closed (watertight) and consistently oriented: every edge, a pair of
/// vertex indices, is used by exactly two triangles, once in each direction. (Vertices are
/// compared by index: loadMesh welds identical positions, so a mesh whose facets share
/// positions but not indices is not closed.) Such a mesh bounds a solid.
bool isClosed(const TriangleMesh& mesh);

/// Throws cannula::Error ("mesh: triangle k names vertex i, ...") unless every index of every
/// triangle names a vertex of the mesh. O(triangles).
void requireVertexIndices(const TriangleMesh& mesh);

/// The generalised winding number of `mesh` about `point`: the sum of the triangles' signed
/// solid angles seen from the point (Van Oosterom and Strackee's formula) over 4 pi. For a
/// closed, consistently oriented mesh it is +-1 inside (+1 when the triangles wind
/// counter-clockwise seen from outside) and 0 outside, to rounding, for every point not on the
/// surface: no ray is cast, so there is no grazing or through-a-vertex case. A point on the
/// surface gets a value in between. O(triangles). Throws cannula::Error when a triangle names a
/// vertex outside the mesh (requireVertexIndices; a mesh validateMesh passed never does).
double windingNumber(const TriangleMesh& mesh, const Eigen::Vector3d& point);

/// The checks of loadMesh on a mesh built in memory; `source` names it in messages. Returns the
/// number of degenerate triangles removed (drop_degenerate) or throws.
std::size_t validateMesh(TriangleMesh& mesh, const std::string& source,
                         bool drop_degenerate = false);

}  // namespace cannula::environment

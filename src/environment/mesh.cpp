/// \file
/// Mesh loading through assimp and the checks every mesh passes (cannula::environment).

#include "cannula/environment/mesh.hpp"

#include <assimp/config.h>
#include <assimp/postprocess.h>
#include <assimp/scene.h>

#include <algorithm>
#include <assimp/Importer.hpp>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <utility>
#include <vector>

#include "cannula/error.hpp"

namespace cannula::environment {
namespace {

/// A vertex as text, for messages.
std::string describe(const Eigen::Vector3d& v) {
  std::ostringstream out;
  out.precision(17);
  out << "(" << v.x() << ", " << v.y() << ", " << v.z() << ")";
  return out.str();
}

}  // namespace

std::size_t validateMesh(TriangleMesh& mesh, const std::string& source, bool drop_degenerate) {
  if (mesh.triangles.empty()) {
    throw Error(source + ": expected at least one triangle, got none (" +
                std::to_string(mesh.vertices.size()) + " vertices)");
  }
  for (std::size_t i = 0; i < mesh.vertices.size(); ++i) {
    if (!mesh.vertices[i].allFinite()) {
      throw Error(source + ": vertex " + std::to_string(i) +
                  " has a non-finite coordinate: expected finite numbers, got " +
                  describe(mesh.vertices[i]));
    }
  }
  const long long n = static_cast<long long>(mesh.vertices.size());
  std::size_t dropped = 0;
  std::size_t kept = 0;
  for (std::size_t t = 0; t < mesh.triangles.size(); ++t) {
    const auto& tri = mesh.triangles[t];
    for (int k = 0; k < 3; ++k) {
      if (tri[k] < 0 || tri[k] >= n) {
        throw Error(source + ": triangle " + std::to_string(t) + " indexes vertex " +
                    std::to_string(tri[k]) + ": expected an index in [0, " + std::to_string(n) +
                    ")");
      }
    }
    bool degenerate = tri[0] == tri[1] || tri[1] == tri[2] || tri[0] == tri[2];
    const char* why = "repeats a vertex";
    if (!degenerate) {
      const Eigen::Vector3d& p0 = mesh.vertices[tri[0]];
      const Eigen::Vector3d& p1 = mesh.vertices[tri[1]];
      const Eigen::Vector3d& p2 = mesh.vertices[tri[2]];
      const double longest =
          std::max({(p1 - p0).squaredNorm(), (p2 - p1).squaredNorm(), (p0 - p2).squaredNorm()});
      const double twice_area = (p1 - p0).cross(p2 - p0).norm();
      degenerate = twice_area == 0.0 || twice_area <= 1e-12 * longest;
      why = "has zero area";
    }
    if (degenerate) {
      if (!drop_degenerate) {
        throw Error(source + ": triangle " + std::to_string(t) + " is degenerate (" + why +
                    "); set drop_degenerate to remove such triangles");
      }
      ++dropped;
      continue;
    }
    mesh.triangles[kept++] = tri;
  }
  mesh.triangles.resize(kept);
  if (mesh.triangles.empty()) {
    throw Error(source + ": expected at least one non-degenerate triangle, got none (" +
                std::to_string(dropped) + " degenerate triangles dropped)");
  }
  return dropped;
}

bool isClosed(const TriangleMesh& mesh) {
  if (mesh.triangles.empty()) return false;
  // Each directed edge once, and its reverse once: sort the directed edges and pair them up.
  std::vector<std::pair<int, int>> edges;
  edges.reserve(3 * mesh.triangles.size());
  for (const auto& t : mesh.triangles) {
    for (int k = 0; k < 3; ++k) edges.emplace_back(t[k], t[(k + 1) % 3]);
  }
  std::sort(edges.begin(), edges.end());
  for (std::size_t i = 0; i < edges.size(); ++i) {
    if (i + 1 < edges.size() && edges[i + 1] == edges[i]) return false;  // used twice one way
    const std::pair<int, int> reverse(edges[i].second, edges[i].first);
    if (!std::binary_search(edges.begin(), edges.end(), reverse)) return false;
  }
  return true;
}

void requireVertexIndices(const TriangleMesh& mesh) {
  const auto vertex_count = static_cast<long long>(mesh.vertices.size());
  for (std::size_t k = 0; k < mesh.triangles.size(); ++k)
    for (const int index : mesh.triangles[k])
      if (index < 0 || static_cast<long long>(index) >= vertex_count)
        throw Error("mesh: triangle " + std::to_string(k) + " names vertex " +
                    std::to_string(index) + ", expected an index below the vertex count " +
                    std::to_string(vertex_count));
}

double windingNumber(const TriangleMesh& mesh, const Eigen::Vector3d& point) {
  constexpr double kFourPi = 4.0 * 3.14159265358979323846;
  requireVertexIndices(mesh);
  double sum = 0.0;
  for (const auto& t : mesh.triangles) {
    const Eigen::Vector3d a = mesh.vertices[static_cast<std::size_t>(t[0])] - point;
    const Eigen::Vector3d b = mesh.vertices[static_cast<std::size_t>(t[1])] - point;
    const Eigen::Vector3d c = mesh.vertices[static_cast<std::size_t>(t[2])] - point;
    const double la = a.norm(), lb = b.norm(), lc = c.norm();
    const double numerator = a.dot(b.cross(c));
    const double denominator = la * lb * lc + a.dot(b) * lc + a.dot(c) * lb + b.dot(c) * la;
    sum += 2.0 * std::atan2(numerator, denominator);
  }
  return sum / kFourPi;
}

namespace {

/// True when assimp would read the file as PLY (its extension is .ply, or it starts with "ply")
/// but it has no "end_header": assimp 5.2's PLY header parser never returns on such a file (a
/// truncated header, found by tests/test_fuzz_regressions.cpp; "ply" followed by a NUL instead
/// of a line end, found by fuzz_mesh), so loadMesh refuses it before assimp sees it.
bool plyWithoutEndHeader(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  char magic[3] = {};
  const bool starts_ply =
      in.read(magic, 3) && (std::string(magic, 3) == "ply" || std::string(magic, 3) == "PLY");
  std::string extension = std::filesystem::path(path).extension().string();
  std::transform(extension.begin(), extension.end(), extension.begin(),
                 [](unsigned char c) { return static_cast<char>(std::tolower(c)); });
  if (!starts_ply && extension != ".ply") return false;
  in.clear();
  in.seekg(0);
  const std::string mark = "end_header";
  std::string carry;
  std::string chunk(1 << 16, '\0');
  while (in.read(&chunk[0], static_cast<std::streamsize>(chunk.size())) || in.gcount() > 0) {
    const std::string text = carry + chunk.substr(0, static_cast<std::size_t>(in.gcount()));
    if (text.find(mark) != std::string::npos) return false;
    carry = text.substr(text.size() - std::min(text.size(), mark.size() - 1));
  }
  return true;
}

}  // namespace

TriangleMesh loadMesh(const std::string& path, const MeshLoadOptions& options, MeshInfo* info) {
  if (!(options.metres_per_unit > 0.0) || !std::isfinite(options.metres_per_unit)) {
    std::ostringstream got;
    got << options.metres_per_unit;
    throw Error(path + ": metres_per_unit: expected a positive finite number, got " + got.str());
  }
  if (!options.transform.matrix().allFinite()) {
    throw Error(path + ": transform: expected finite entries, got a non-finite one");
  }
  std::error_code ec;
  if (!std::filesystem::is_regular_file(path, ec)) {
    throw Error(path + ": cannot read the mesh: expected an existing regular file");
  }
  if (plyWithoutEndHeader(path)) {
    throw Error(path + ": cannot read the mesh: a PLY header without end_header (truncated?)");
  }
  Assimp::Importer importer;
  // Only positions matter here. Removing normals, colours and texture coordinates first makes
  // JoinIdenticalVertices weld by position alone (an STL's facet normals would otherwise keep
  // the three copies of a shared vertex apart).
  importer.SetPropertyInteger(AI_CONFIG_PP_RVC_FLAGS,
                              aiComponent_NORMALS | aiComponent_TANGENTS_AND_BITANGENTS |
                                  aiComponent_COLORS | aiComponent_TEXCOORDS);
  // ValidateDataStructure runs first and refuses a scene the importer built inconsistently from
  // a malformed file (e.g. an OFF face without indices), which the later steps would abort on
  // (assimp's ai_assert); found by fuzz/fuzz_mesh.cpp.
  const aiScene* scene = importer.ReadFile(
      path, aiProcess_ValidateDataStructure | aiProcess_RemoveComponent | aiProcess_Triangulate |
                aiProcess_JoinIdenticalVertices | aiProcess_PreTransformVertices);
  if (scene == nullptr) {
    throw Error(path + ": cannot read the mesh: " + importer.GetErrorString());
  }

  TriangleMesh mesh;
  for (unsigned m = 0; m < scene->mNumMeshes; ++m) {
    const aiMesh* in = scene->mMeshes[m];
    if (in == nullptr) continue;
    const int base = static_cast<int>(mesh.vertices.size());
    for (unsigned v = 0; v < in->mNumVertices; ++v) {
      const aiVector3D& p = in->mVertices[v];
      const Eigen::Vector3d file_point(p.x, p.y, p.z);
      // Checked before the transform, which would spread a NaN to every coordinate.
      if (!file_point.allFinite()) {
        throw Error(path + ": vertex " + std::to_string(mesh.vertices.size()) +
                    " has a non-finite coordinate: expected finite numbers, got " +
                    describe(file_point) + " (file units)");
      }
      mesh.vertices.push_back(options.transform * (options.metres_per_unit * file_point));
    }
    for (unsigned f = 0; f < in->mNumFaces; ++f) {
      const aiFace& face = in->mFaces[f];
      if (face.mNumIndices != 3) continue;  // points and lines are not surfaces
      mesh.triangles.push_back({base + static_cast<int>(face.mIndices[0]),
                                base + static_cast<int>(face.mIndices[1]),
                                base + static_cast<int>(face.mIndices[2])});
    }
  }
  // Vertices only used by points or lines are dropped so the counts describe the surface.
  {
    std::vector<int> remap(mesh.vertices.size(), -1);
    std::vector<Eigen::Vector3d> used;
    used.reserve(mesh.vertices.size());
    for (auto& tri : mesh.triangles) {
      for (int& k : tri) {
        if (k < 0 || k >= static_cast<int>(remap.size())) continue;  // caught by validateMesh
        if (remap[k] < 0) {
          remap[k] = static_cast<int>(used.size());
          used.push_back(mesh.vertices[k]);
        }
        k = remap[k];
      }
    }
    if (!mesh.triangles.empty()) mesh.vertices = std::move(used);
  }
  // Vertex and triangle indices in messages are those of the merged, welded mesh.
  const std::size_t dropped = validateMesh(mesh, path, options.drop_degenerate);
  if (info != nullptr) {
    info->triangles = mesh.triangles.size();
    info->vertices = mesh.vertices.size();
    info->degenerate_dropped = dropped;
    info->bounds.setEmpty();
    for (const auto& v : mesh.vertices) info->bounds.extend(v);
    info->closed = isClosed(mesh);
  }
  return mesh;
}

}  // namespace cannula::environment

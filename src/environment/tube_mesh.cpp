/// \file
/// The tubes as closed triangle meshes and their export through assimp (tube_mesh.hpp).

#include "cannula/environment/tube_mesh.hpp"

#include <assimp/scene.h>

#include <algorithm>
#include <assimp/Exporter.hpp>
#include <cmath>
#include <memory>
#include <string>

#include "cannula/constants.hpp"
#include "cannula/error.hpp"
#include "cannula/io/atomic_file.hpp"

namespace cannula::environment {

namespace {

/// The extension of `path` in lower case (".stl"), empty without one.
std::string extensionOf(const std::string& path) {
  const std::size_t slash = path.find_last_of('/');
  const std::size_t dot = path.find_last_of('.');
  if (dot == std::string::npos || (slash != std::string::npos && dot < slash)) return "";
  std::string e = path.substr(dot);
  std::transform(e.begin(), e.end(), e.begin(),
                 [](unsigned char c) { return static_cast<char>(std::tolower(c)); });
  return e;
}

/// assimp's exporter id for an extension of tubeMeshExtensions().
const char* exporterFor(const std::string& extension) {
  if (extension == ".stl") return "stlb";
  if (extension == ".ply") return "ply";
  if (extension == ".obj") return "objnomtl";
  if (extension == ".glb") return "glb2";
  return nullptr;
}

/// All of `surfaces` as one assimp mesh for STL, scaled by 1 / metres_per_unit: every triangle
/// with its own three vertices, each with the triangle's outward unit normal, so that the facet
/// normal the STL exporter writes (the mean of its vertices' normals; without normals, smooth
/// ones generated over shared vertices, which point inwards at the caps of coarse rings) is the
/// facet's own.
aiMesh* flatAssimpMesh(const std::vector<TubeSurface>& surfaces, double metres_per_unit) {
  std::size_t faces = 0;
  for (const TubeSurface& s : surfaces) faces += s.mesh.triangles.size();
  auto mesh = std::make_unique<aiMesh>();
  mesh->mPrimitiveTypes = aiPrimitiveType_TRIANGLE;
  mesh->mMaterialIndex = 0u;
  mesh->mName = aiString("robot");
  mesh->mNumVertices = static_cast<unsigned>(3 * faces);
  mesh->mVertices = new aiVector3D[3 * faces];
  mesh->mNormals = new aiVector3D[3 * faces];
  mesh->mNumFaces = static_cast<unsigned>(faces);
  mesh->mFaces = new aiFace[faces];
  std::size_t f = 0;
  for (const TubeSurface& s : surfaces) {
    for (const std::array<int, 3>& t : s.mesh.triangles) {
      Eigen::Vector3d p[3];
      for (int j = 0; j < 3; ++j)
        p[j] = s.mesh.vertices[static_cast<std::size_t>(t[static_cast<std::size_t>(j)])] /
               metres_per_unit;
      const Eigen::Vector3d n = (p[1] - p[0]).cross(p[2] - p[0]).normalized();
      aiFace& face = mesh->mFaces[f];
      face.mNumIndices = 3;
      face.mIndices = new unsigned[3];
      for (int j = 0; j < 3; ++j) {
        const std::size_t v = 3 * f + static_cast<std::size_t>(j);
        mesh->mVertices[v] =
            aiVector3D(static_cast<ai_real>(p[j].x()), static_cast<ai_real>(p[j].y()),
                       static_cast<ai_real>(p[j].z()));
        mesh->mNormals[v] = aiVector3D(static_cast<ai_real>(n.x()), static_cast<ai_real>(n.y()),
                                       static_cast<ai_real>(n.z()));
        face.mIndices[j] = static_cast<unsigned>(v);
      }
      ++f;
    }
  }
  return mesh.release();
}

/// One assimp mesh of `surfaces` (all of them when `merged`, else the one at `index`), scaled
/// by 1 / metres_per_unit, with per-vertex colours when `colours`.
aiMesh* assimpMesh(const std::vector<TubeSurface>& surfaces, std::size_t index, bool merged,
                   double metres_per_unit, bool colours) {
  std::size_t vertices = 0, faces = 0;
  for (std::size_t k = 0; k < surfaces.size(); ++k) {
    if (!merged && k != index) continue;
    vertices += surfaces[k].mesh.vertices.size();
    faces += surfaces[k].mesh.triangles.size();
  }
  auto mesh = std::make_unique<aiMesh>();
  mesh->mPrimitiveTypes = aiPrimitiveType_TRIANGLE;
  mesh->mMaterialIndex = merged ? 0u : static_cast<unsigned>(index);
  mesh->mName = merged ? aiString("robot") : aiString(surfaces[index].name);
  mesh->mNumVertices = static_cast<unsigned>(vertices);
  mesh->mVertices = new aiVector3D[vertices];
  if (colours) mesh->mColors[0] = new aiColor4D[vertices];
  mesh->mNumFaces = static_cast<unsigned>(faces);
  mesh->mFaces = new aiFace[faces];
  std::size_t v0 = 0, f = 0;
  for (std::size_t k = 0; k < surfaces.size(); ++k) {
    if (!merged && k != index) continue;
    const TubeSurface& s = surfaces[k];
    const std::array<float, 3> c = tubeColour(s.tube);
    for (std::size_t v = 0; v < s.mesh.vertices.size(); ++v) {
      const Eigen::Vector3d p = s.mesh.vertices[v] / metres_per_unit;
      mesh->mVertices[v0 + v] = aiVector3D(static_cast<ai_real>(p.x()), static_cast<ai_real>(p.y()),
                                           static_cast<ai_real>(p.z()));
      if (colours) mesh->mColors[0][v0 + v] = aiColor4D(c[0], c[1], c[2], 1.0f);
    }
    for (const std::array<int, 3>& t : s.mesh.triangles) {
      aiFace& face = mesh->mFaces[f++];
      face.mNumIndices = 3;
      face.mIndices = new unsigned[3];
      for (int j = 0; j < 3; ++j)
        face.mIndices[j] = static_cast<unsigned>(v0 + static_cast<std::size_t>(t[j]));
    }
    v0 += s.mesh.vertices.size();
  }
  return mesh.release();
}

/// The assimp scene to export: one mesh, node and material per tube, or one merged mesh (`flat`:
/// flatAssimpMesh's, for STL).
std::unique_ptr<aiScene> assimpScene(const std::vector<TubeSurface>& surfaces, bool merged,
                                     double metres_per_unit, bool colours, bool flat) {
  auto scene = std::make_unique<aiScene>();
  const std::size_t meshes = merged ? 1 : surfaces.size();
  scene->mRootNode = new aiNode("robot");
  scene->mNumMeshes = static_cast<unsigned>(meshes);
  scene->mMeshes = new aiMesh*[meshes]();
  scene->mNumMaterials = static_cast<unsigned>(meshes);
  scene->mMaterials = new aiMaterial*[meshes]();
  for (std::size_t k = 0; k < meshes; ++k) {
    scene->mMeshes[k] = flat ? flatAssimpMesh(surfaces, metres_per_unit)
                             : assimpMesh(surfaces, k, merged, metres_per_unit, colours);
    auto* material = new aiMaterial();
    scene->mMaterials[k] = material;
    const std::array<float, 3> c = tubeColour(merged ? 0 : surfaces[k].tube);
    const aiColor4D colour(c[0], c[1], c[2], 1.0f);
    material->AddProperty(&colour, 1, AI_MATKEY_COLOR_DIFFUSE);
    material->AddProperty(&colour, 1, AI_MATKEY_BASE_COLOR);
    const aiString name(merged ? std::string("robot") : surfaces[k].name);
    material->AddProperty(&name, AI_MATKEY_NAME);
  }
  // One child node per mesh, named after its tube.
  aiNode* root = scene->mRootNode;
  root->mNumChildren = static_cast<unsigned>(meshes);
  root->mChildren = new aiNode*[meshes];
  for (std::size_t k = 0; k < meshes; ++k) {
    auto* node = new aiNode(merged ? std::string("robot") : surfaces[k].name);
    node->mParent = root;
    node->mNumMeshes = 1;
    node->mMeshes = new unsigned[1]{static_cast<unsigned>(k)};
    root->mChildren[k] = node;
  }
  return scene;
}

}  // namespace

double tubeMeshVertexCount(const kinematics::RobotModel& model,
                           const kinematics::KinematicsData& data, const TubeMeshOptions& options) {
  const double rings = kinematics::backboneSampleCount(model, data, options.max_spacing);
  return rings * model.tubeCount() * (options.segments + 1.0);
}

std::vector<TubeSurface> tubeSurfaces(const kinematics::RobotModel& model,
                                      const kinematics::KinematicsData& data,
                                      const kinematics::Configuration& q,
                                      const Eigen::Isometry3d& world_from_base,
                                      const TubeMeshOptions& options) {
  model.requireConfiguration(q, "tube mesh configuration");
  if (options.segments < 3 || options.segments > 1024)
    throw Error("TubeMeshOptions::segments: expected 3 to 1024, got " +
                std::to_string(options.segments));
  // sampleBackbone checks max_spacing and bounds its own count; the rings are bounded here.
  const double vertices = tubeMeshVertexCount(model, data, options);
  if (!(vertices <= kMaxTubeMeshVertices))
    throw Error("TubeMeshOptions::max_spacing: " + cannula::numberText(options.max_spacing) +
                " m gives about " + cannula::numberText(vertices) + " mesh vertices, more than " +
                cannula::numberText(kMaxTubeMeshVertices));
  const std::vector<kinematics::BackbonePoint> frames =
      kinematics::sampleBackbone(model, data, options.max_spacing);
  const int n = options.segments;
  // The regular n-gon with the circle's area.
  const double area_scale = std::sqrt(2.0 * kPi / (n * std::sin(2.0 * kPi / n)));
  std::vector<TubeSurface> out;
  for (int i = 0; i < model.tubeCount(); ++i) {
    const double end = q.translation[i] + model.tube(i).length;  // distal end's arc length
    if (!(end > 0.0)) continue;
    TubeSurface s;
    s.tube = i;
    s.name =
        model.tube(i).spec.name.empty() ? "tube" + std::to_string(i + 1) : model.tube(i).spec.name;
    const double r = 0.5 * model.tube(i).spec.outer_diameter * area_scale;
    // The frames from s = 0 to the distal end (a sample lies at the end: a piece boundary).
    // Two piece boundaries that nearly coincide (a tube's end and another's curve start a
    // rounding apart) give two frames at the same place: one ring is kept, the later, so that
    // the distal end stays the last; two rings there would make zero-area triangles, and edges
    // that a reader welding equal positions finds shared by six.
    constexpr double kSameRing = 1e-9;  // m
    std::vector<const kinematics::BackbonePoint*> along;
    for (const kinematics::BackbonePoint& f : frames) {
      if (!(f.s <= end + 1e-12)) continue;
      if (!along.empty() && f.s - along.back()->s <= kSameRing)
        along.back() = &f;
      else
        along.push_back(&f);
    }
    if (along.size() < 2) continue;
    TriangleMesh& m = s.mesh;
    for (const kinematics::BackbonePoint* f : along) {
      const Eigen::Isometry3d frame = world_from_base * f->frame;
      for (int j = 0; j < n; ++j) {
        const double theta = 2.0 * kPi * j / n;
        m.vertices.push_back(frame * Eigen::Vector3d(r * std::cos(theta), r * std::sin(theta), 0));
      }
    }
    const int ring_count = static_cast<int>(along.size());
    const auto at = [n](int ring, int j) { return ring * n + (j % n); };
    for (int k = 0; k + 1 < ring_count; ++k) {
      for (int j = 0; j < n; ++j) {
        // Counter-clockwise about the tangent, then along it: the normal points outwards.
        m.triangles.push_back({at(k, j), at(k, j + 1), at(k + 1, j + 1)});
        m.triangles.push_back({at(k, j), at(k + 1, j + 1), at(k + 1, j)});
      }
    }
    // The caps: the proximal one faces back along the tangent, the distal one forwards.
    const int proximal = static_cast<int>(m.vertices.size());
    m.vertices.push_back(world_from_base * along.front()->frame.translation());
    const int distal = static_cast<int>(m.vertices.size());
    m.vertices.push_back(world_from_base * along.back()->frame.translation());
    for (int j = 0; j < n; ++j) {
      m.triangles.push_back({proximal, at(0, j + 1), at(0, j)});
      m.triangles.push_back({distal, at(ring_count - 1, j), at(ring_count - 1, j + 1)});
    }
    out.push_back(std::move(s));
  }
  return out;
}

const std::vector<std::string>& tubeMeshExtensions() {
  static const std::vector<std::string> extensions = {".stl", ".ply", ".obj", ".glb"};
  return extensions;
}

std::array<float, 3> tubeColour(int tube) {
  // Distinct under the common colour-vision deficiencies (Okabe and Ito's palette).
  static const std::array<std::array<float, 3>, 6> palette = {{{0.902f, 0.624f, 0.000f},
                                                               {0.337f, 0.706f, 0.914f},
                                                               {0.000f, 0.620f, 0.451f},
                                                               {0.800f, 0.475f, 0.655f},
                                                               {0.835f, 0.369f, 0.000f},
                                                               {0.000f, 0.447f, 0.698f}}};
  return palette[static_cast<std::size_t>(std::max(tube, 0)) % palette.size()];
}

void requireTubeMeshPath(const std::string& path) {
  const std::string extension = extensionOf(path);
  if (exporterFor(extension) != nullptr) return;
  std::string known;
  for (const std::string& e : tubeMeshExtensions()) known += (known.empty() ? "" : ", ") + e;
  throw Error(path + ": expected a mesh file ending in " + known + ", got '" + extension + "'");
}

void writeTubeMeshes(const std::vector<TubeSurface>& surfaces, const std::string& path,
                     double metres_per_unit) {
  requireTubeMeshPath(path);
  const std::string extension = extensionOf(path);
  const char* format = exporterFor(extension);
  if (surfaces.empty())
    throw Error(path + ": no tube is out of the base: there is no surface to write");
  if (!(metres_per_unit > 0.0) || !std::isfinite(metres_per_unit))
    throw Error(path + ": the length unit must be a positive number of metres");
  // STL and PLY hold one mesh: the tubes merged (PLY keeps their colours per vertex).
  const bool merged = extension == ".stl" || extension == ".ply";
  const std::unique_ptr<aiScene> scene =
      assimpScene(surfaces, merged, metres_per_unit, extension == ".ply", extension == ".stl");
  Assimp::Exporter exporter;
  const aiExportDataBlob* blob = exporter.ExportToBlob(scene.get(), format);
  if (blob == nullptr)
    throw Error(path + ": assimp could not export the mesh: " + exporter.GetErrorString());
  io::writeFileAtomically(path, std::string(static_cast<const char*>(blob->data), blob->size));
}

}  // namespace cannula::environment

/// \file
/// MeshObstacle (collision.hpp): a validated mesh turned into FCL's bounding-volume tree
/// (BVHModel<OBBRSS>) once, with the triangles' corners packed for the collision walk.

#include <fcl/geometry/bvh/BVH_model.h>
#include <fcl/narrowphase/collision_object.h>

#include <memory>
#include <string>
#include <utility>
#include <vector>

#include "cannula/environment/collision.hpp"
#include "cannula/error.hpp"
#include "mesh_obstacle_impl.hpp"

namespace cannula::environment {

using Vec3 = Eigen::Vector3d;
using detail::Bvh;

MeshObstacle::MeshObstacle(TriangleMesh mesh, std::string name, MeshInterior interior)
    : impl_(std::make_shared<Impl>()) {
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
MeshObstacle::MeshObstacle(const MeshObstacle&) = default;
MeshObstacle& MeshObstacle::operator=(const MeshObstacle&) = default;
MeshObstacle::MeshObstacle(MeshObstacle&&) noexcept = default;
MeshObstacle& MeshObstacle::operator=(MeshObstacle&&) noexcept = default;
const TriangleMesh& MeshObstacle::mesh() const { return impl_->mesh; }
const std::string& MeshObstacle::name() const { return impl_->name; }
MeshInterior MeshObstacle::interior() const { return impl_->interior; }
bool MeshObstacle::closed() const { return impl_->closed; }
bool MeshObstacle::solid() const {
  return impl_->interior == MeshInterior::Occupied && impl_->closed;
}
}  // namespace cannula::environment

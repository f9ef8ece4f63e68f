#pragma once
/// \file
/// MeshObstacle's implementation, shared by its construction and the collision queries (private
/// header; obstacle_access.hpp reaches it).

#include <fcl/geometry/bvh/BVH_model.h>
#include <fcl/narrowphase/collision_object.h>

#include <Eigen/Geometry>
#include <array>
#include <memory>
#include <string>
#include <vector>

#include "cannula/environment/collision.hpp"
#include "obstacle_access.hpp"

namespace cannula::environment {

namespace detail {
/// The mesh's bounding-volume tree.
using Bvh = fcl::BVHModel<fcl::OBBRSSd>;
}  // namespace detail

struct MeshObstacle::Impl {
  TriangleMesh mesh;
  std::string name;
  MeshInterior interior = MeshInterior::Free;
  bool closed = false;
  Eigen::AlignedBox3d box;  ///< the vertices' box (world frame)
  /// Triangle t's corners, packed in FCL's primitive order (a leaf's primitive id is t).
  std::vector<std::array<Eigen::Vector3d, 3>> corners;
  std::shared_ptr<detail::Bvh> model;
  std::unique_ptr<fcl::CollisionObjectd> object;  ///< identity pose: the mesh is in world frame
};

}  // namespace cannula::environment

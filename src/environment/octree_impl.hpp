#pragma once
/// \file
/// OctreeObstacle's implementation, shared by octree.cpp and the collision queries (private
/// header; obstacle_access.hpp reaches it).

#include <fcl/geometry/octree/octree.h>
#include <fcl/narrowphase/collision_object.h>
#include <octomap/OcTree.h>

#include <Eigen/Geometry>
#include <memory>
#include <string>

#include "cannula/environment/octree.hpp"
#include "obstacle_access.hpp"

namespace cannula::environment {

struct OctreeObstacle::Impl {
  std::string name;
  std::shared_ptr<octomap::OcTree> tree;  ///< metres, tree frame
  std::shared_ptr<fcl::OcTreed> geometry;
  std::unique_ptr<fcl::CollisionObjectd> object;  ///< pose: world <- tree
  Eigen::Isometry3d world_from_tree = Eigen::Isometry3d::Identity();
  std::size_t occupied = 0;
  Eigen::Vector3d min = Eigen::Vector3d::Zero(), max = Eigen::Vector3d::Zero();  ///< tree frame
  Eigen::AlignedBox3d world_box;  ///< world-frame box around the occupied voxels (culling)
};

}  // namespace cannula::environment

#pragma once
/// \file
/// The implementations behind MeshObstacle and OctreeObstacle, for the environment's own sources
/// (private header: not installed). Their Impl types are private members; this friend names them
/// and reaches them, so that no accessor sits in an installed header.

#include "cannula/environment/collision.hpp"
#include "cannula/environment/octree.hpp"

namespace cannula::environment::detail {

struct ObstacleAccess {
  using Mesh = MeshObstacle::Impl;
  using Octree = OctreeObstacle::Impl;
  static const Mesh& impl(const MeshObstacle& obstacle) { return *obstacle.impl_; }
  static const Octree& impl(const OctreeObstacle& obstacle) { return *obstacle.impl_; }
};

/// MeshObstacle's implementation (defined in mesh_obstacle_impl.hpp).
using MeshObstacleImpl = ObstacleAccess::Mesh;
/// OctreeObstacle's implementation (defined in octree_impl.hpp).
using OctreeObstacleImpl = ObstacleAccess::Octree;

/// The implementation of `obstacle` (immutable after construction, like the obstacle).
inline const MeshObstacleImpl& implOf(const MeshObstacle& obstacle) {
  return ObstacleAccess::impl(obstacle);
}
inline const OctreeObstacleImpl& implOf(const OctreeObstacle& obstacle) {
  return ObstacleAccess::impl(obstacle);
}

}  // namespace cannula::environment::detail

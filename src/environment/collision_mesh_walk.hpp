#pragma once
/// \file
/// The collision walk of a mesh's bounding-volume tree for one capsule (private header, not
/// installed): see collision_mesh_walk.cpp.

#include <Eigen/Core>
#include <vector>

#include "mesh_obstacle_impl.hpp"

namespace cannula::environment::detail {

/// Whether the capsule (segment pq, radius r, world frame, m) touches a triangle of the mesh: a
/// depth-first walk of FCL's bounding-volume tree (its OBBs, tested by the separating axes of
/// the segment and the OBB grown by r), the leaves by the exact segment-triangle distance (as
/// CapsuleTriangleSolver). Stops at the first contact and puts its triangle in `triangle` (when
/// not null). `stack` is the walk's storage (kept by the caller across calls).
bool capsuleTouchesMesh(const MeshObstacleImpl& mesh, const Eigen::Vector3d& p,
                        const Eigen::Vector3d& q, double r, std::vector<int>& stack, int* triangle);

}  // namespace cannula::environment::detail

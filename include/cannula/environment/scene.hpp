#pragma once
/// \file
/// Scenes: a robot, its base pose in the world and the environment it works in (YAML).
///
///     length_unit: mm                  # base_pose position and box sizes/poses
///     robot: robots/seed_prototype.yaml   # paths are relative to the scene file
///     base_pose: {position: [0, 0, 0], rotation_rpy_deg: [0, 0, 0]}   # or matrix: 4x4 rows
///     environment:                     # may be empty or absent
///       - {type: mesh, file: airway.stl, length_unit: mm, role: lumen}   # robot stays inside
///       - {type: mesh, file: nodule.stl, length_unit: mm, role: obstacle}
///       - {type: box, size: [10, 10, 10], pose: {position: [0, 0, 50]}, role: obstacle}
///       - {type: octree, file: occupancy.bt, role: obstacle}             # or .ot
///       - {type: octree, file: wall_points.ply, resolution: 0.5, length_unit: mm, role: obstacle}
///
/// Frames: the world frame is the frame of the meshes; base_pose is world <- robot base (the
/// rotation is R = Rz(yaw) Ry(pitch) Rx(roll) for rotation_rpy_deg = [roll, pitch, yaw]; a
/// `matrix` must be a rigid transform). Mesh entries may add `transform` (same form as
/// base_pose) applied to the mesh after scaling, and `drop_degenerate: true`.
///
/// Octree entries (octree.hpp) read an OctoMap tree (.bt, .ot), scaled by the entry's
/// `length_unit` (default the scene's), or build one from a point cloud (.ply, .xyz: each point
/// marks its voxel occupied); `resolution` (voxel edge, in the entry's length unit) is required
/// for point clouds and refused for tree files. `transform` (world <- file, as for meshes) may
/// follow. An octree is always an obstacle: role lumen is refused.
///
/// Roles: `lumen` meshes are closed surfaces the robot must stay inside (their walls count as
/// obstacles, and the base must lie inside one of them; MeshInterior::Free); `obstacle` geometry
/// must not be touched, and a closed obstacle mesh (MeshObstacle::closed: watertight and
/// consistently oriented) and every box are solid (MeshInterior::Occupied): a robot wholly
/// inside one collides. An open obstacle mesh is a surface only.
/// A scene builds only what it declares: no FCL object without obstacles or lumens, no octree
/// without an octree entry.
///
/// Thread safety: a Scene is immutable after loading; each thread makes its own SceneChecker.

#include <memory>
#include <string>
#include <vector>

#include "cannula/environment/collision.hpp"
#include "cannula/kinematics/robot_model.hpp"

namespace cannula::environment {

enum class Role { Lumen, Obstacle };

class Scene {
 public:
  /// Reads a scene file and everything it names. Throws cannula::Error naming the file, the
  /// entry (environment[i]) and the problem: missing or unreadable files, unknown keys, types or
  /// roles, bad units or poses, a robot file that does not load, an invalid mesh. Nothing is
  /// written anywhere.
  static Scene load(const std::string& path);

  const kinematics::RobotModel& robot() const { return *robot_; }
  const Eigen::Isometry3d& worldFromBase() const { return world_from_base_; }
  const std::string& lengthUnit() const { return length_unit_; }
  double metresPerUnit() const { return metres_per_unit_; }
  /// Every mesh the robot must not touch (lumen walls and obstacles), world frame.
  const std::vector<MeshObstacle>& walls() const { return walls_; }
  const std::vector<Role>& roles() const { return roles_; }
  /// Octree obstacles (empty when the scene declares none), each with its world <- tree pose.
  const std::vector<OctreeObstacle>& octrees() const { return octrees_; }
  bool hasLumen() const;
  /// True when the base frame's origin lies inside a lumen mesh (ray-parity test), or when the
  /// scene declares no lumen.
  bool baseInsideLumen() const { return base_inside_; }

 private:
  std::shared_ptr<const kinematics::RobotModel> robot_;
  Eigen::Isometry3d world_from_base_ = Eigen::Isometry3d::Identity();
  std::string length_unit_ = "m";
  double metres_per_unit_ = 1.0;
  std::vector<MeshObstacle> walls_;
  std::vector<Role> roles_;
  std::vector<OctreeObstacle> octrees_;
  bool base_inside_ = true;
};

/// Whether `point` (world frame, m) lies inside the closed surface `mesh`: the parity of the
/// crossings of three rays in fixed, generic directions, by majority (robust to a ray grazing an
/// edge). Precondition: a closed (watertight) mesh.
bool insideClosedMesh(const TriangleMesh& mesh, const Eigen::Vector3d& point);

/// The result of checking one robot state against a scene.
struct SceneCheck {
  bool base_inside = true;
  ClearanceResult contact;     ///< clearance +inf and no FCL query without walls or octrees
  double capsule_error = 0.0;  ///< m, the capsules' over-approximation (largest sagitta)
  bool valid() const { return base_inside && !contact.in_collision; }
};

/// Per-thread checker of robot states against one scene.
class SceneChecker {
 public:
  /// `max_capsule_length` (m): the capsule resolution (capsules.hpp).
  explicit SceneChecker(const Scene& scene, double max_capsule_length = 2e-3);
  /// Collision, clearance and base test for the shape in `data` (after forwardKinematics).
  SceneCheck check(const kinematics::KinematicsData& data);
  /// Only whether the state is valid (cheaper: stops at the first contact).
  bool valid(const kinematics::KinematicsData& data);
  /// Whether the state is valid with every capsule grown by `clearance` (m, >= 0): true exactly
  /// when the base is inside and the backbone's capsules stay more than `clearance` from every
  /// wall and obstacle. Throws cannula::Error when clearance is negative or not finite.
  bool validWithClearance(const kinematics::KinematicsData& data, double clearance);
  /// True when the scene has walls or octrees (without them no collision query is ever made).
  bool hasObstacles() const;
  std::size_t queries() const { return checker_.queries(); }

 private:
  const Scene& scene_;
  double max_capsule_length_;
  CollisionChecker checker_;
};

}  // namespace cannula::environment

#pragma once
/// \file
/// Scenes: a robot, its base pose in the world and the environment it works in. The file format
/// (YAML) and its rules are those of io::parseSceneSpec (cannula/io/scene_file.hpp); a Scene is
/// built from the io::SceneSpec it returns, or from one made in code.
///
/// Frames: the world frame is the frame of the meshes; worldFromBase() is world <- robot base.
///
/// Octree entries (octree.hpp) read an OctoMap tree (.bt, .ot), scaled by the entry's
/// length unit, or build one from a point cloud (.ply, .xyz: each point marks its voxel
/// occupied) with the entry's resolution. An octree is always an obstacle.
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
#include "cannula/io/scene_file.hpp"
#include "cannula/kinematics/robot_model.hpp"

namespace cannula::environment {

/// What a scene entry is to the robot (Role::Lumen, Role::Obstacle).
using Role = io::SceneRole;

class Scene {
 public:
  /// Builds the scene `spec` describes: loads its robot (spec.robot, or else the file
  /// spec.robot_file), its meshes and octrees, and tests whether the base lies inside a lumen.
  /// Throws cannula::Error "<spec.source>: <entry>: <problem>": "robot: the robot does not
  /// load: ...", "environment[i].file: no such file: <file>", a mesh or octree that does not
  /// load or is invalid, a box so large or far away that its triangles degenerate. Nothing is
  /// written anywhere.
  explicit Scene(const io::SceneSpec& spec);

  /// Reads a scene file and everything it names: Scene(io::loadSceneSpec(path)), each part
  /// built as soon as it is parsed, so that of several problems the first in the file is
  /// reported. Throws cannula::Error naming the file, the entry (environment[i]) and the
  /// problem: missing or unreadable files, unknown or duplicate keys, types or roles, quoted
  /// numbers, bad units or poses, a robot file that does not load, an invalid mesh.
  static Scene load(const std::string& path);

  /// The same scene with another base pose (world <- robot base, m): its walls and octrees are
  /// shared, not reloaded, and whether the base lies inside a lumen is tested anew. What a task
  /// runner uses for many bases in one airway. Throws cannula::Error when the pose is not finite.
  Scene withBase(const Eigen::Isometry3d& world_from_base) const;
  /// The same scene (walls, octrees and base pose shared) with another robot, e.g. a candidate
  /// design. Throws cannula::Error when `robot` is null. The scene's length unit is kept;
  /// `robot_file` names the file the robot was read from, for the record (spec().robot_file;
  /// empty: none).
  Scene withRobot(std::shared_ptr<const kinematics::RobotModel> robot,
                  const std::string& robot_file = "") const;
  /// The robot, shared (what withRobot takes).
  const std::shared_ptr<const kinematics::RobotModel>& robotPtr() const { return robot_; }

  const kinematics::RobotModel& robot() const { return *robot_; }
  const Eigen::Isometry3d& worldFromBase() const { return world_from_base_; }
  const std::string& lengthUnit() const { return length_unit_; }
  double metresPerUnit() const { return metres_per_unit_; }
  /// Every mesh the robot must not touch (lumen walls and obstacles), world frame.
  const std::vector<MeshObstacle>& walls() const { return walls_; }
  const std::vector<Role>& roles() const { return roles_; }
  /// Per wall (as walls()): the degenerate triangles its entry's drop_degenerate removed from
  /// the file (0 for boxes and for meshes read without the option).
  const std::vector<std::size_t>& degenerateDropped() const { return dropped_; }
  /// Octree obstacles (empty when the scene declares none), each with its world <- tree pose.
  const std::vector<OctreeObstacle>& octrees() const { return octrees_; }
  bool hasLumen() const;
  /// True when the base frame's origin lies inside a lumen mesh (ray-parity test), or when the
  /// scene declares no lumen.
  bool baseInsideLumen() const { return base_inside_; }
  /// A description that builds this scene again: its source, length unit, base pose and
  /// environment entries as read (files as the scene resolved them: relative paths stay
  /// relative to the working directory of the reading process), and its robot as a description
  /// in code (spec.robot = robot().spec(), so no robot file is needed; spec.robot_file names the
  /// file the robot was read from, for the record: the spec's robot_file, read or not, or
  /// withRobot's). Scene(spec()) reads the
  /// meshes and octrees from their files again; it equals this scene as long as they are
  /// unchanged.
  io::SceneSpec spec() const;

 private:
  class Builder;  // builds a scene part by part as its file is parsed (scene.cpp)
  Scene() = default;
  /// Loads the robot of `spec` (spec.robot, else spec.robot_file) and takes its length unit.
  void setRobot(const io::SceneSpec& spec);
  /// Builds one environment entry; `source` names the scene in errors.
  void addEntry(const io::SceneEntry& e, const std::string& source);
  /// Takes the base pose and tests whether the base lies inside a lumen.
  void placeBase(const Eigen::Isometry3d& world_from_base);
  /// The last step of either way of building a scene, once its robot and entries are built:
  /// places the base (placeBase) and keeps the spec's source and entries (for spec()).
  void finish(const io::SceneSpec& spec);

  std::shared_ptr<const kinematics::RobotModel> robot_;
  std::string robot_file_;  ///< the file robot_ was read from (empty: given in code)
  Eigen::Isometry3d world_from_base_ = Eigen::Isometry3d::Identity();
  std::string length_unit_ = "m";
  double metres_per_unit_ = 1.0;
  std::vector<MeshObstacle> walls_;
  std::vector<Role> roles_;
  std::vector<std::size_t> dropped_;
  std::vector<OctreeObstacle> octrees_;
  bool base_inside_ = true;
  /// The scene's name in messages and the entries its walls and octrees were built from (what
  /// spec() hands back; shared by the scenes withBase and withRobot make).
  std::string source_ = "<scene>";
  std::shared_ptr<const std::vector<io::SceneEntry>> entries_ =
      std::make_shared<const std::vector<io::SceneEntry>>();
};

/// Whether `point` (world frame, m) lies inside the closed surface `mesh`: the parity of the
/// crossings of three rays in fixed, generic directions, by majority (robust to a ray grazing an
/// edge). Precondition: a closed (watertight) mesh. Throws cannula::Error when a triangle names a
/// vertex outside the mesh (requireVertexIndices).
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
  /// Collision, clearance and base test for the shape in `data` (after forwardKinematics). The
  /// robot is its swept backbone (capsules.hpp); a fully retracted robot, which has none, is the
  /// tips of its tubes at the base (a point capsule of the outermost tube's radius at the base
  /// frame's origin), so a base inside a solid obstacle or against a wall is never valid. The
  /// same holds for valid() and validWithClearance().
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

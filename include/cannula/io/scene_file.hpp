#pragma once
/// \file
/// Reading scene descriptions (YAML) into a plain SceneSpec; environment::Scene is built from one
/// (scene.hpp). Part of the cannula::io target (yaml-cpp private).
///
/// File format (the scene's `length_unit` applies to base_pose positions, box sizes and poses,
/// and every `transform`; paths are relative to the scene file):
///
///     length_unit: mm                  # m | cm | mm | um | in
///     robot: robots/seed_prototype.yaml
///     base_pose: {position: [0, 0, 0], rotation_rpy_deg: [0, 0, 0]}   # or matrix: 4x4 rows
///     environment:                     # may be empty or absent
///       - {type: mesh, file: airway.stl, length_unit: mm, role: lumen}   # robot stays inside
///       - {type: mesh, file: nodule.stl, length_unit: mm, role: obstacle}
///       - {type: box, size: [10, 10, 10], pose: {position: [0, 0, 50]}, role: obstacle}
///       - {type: octree, file: occupancy.bt, role: obstacle}             # or .ot
///       - {type: octree, file: wall_points.ply, resolution: 0.5, length_unit: mm, role: obstacle}
///
/// Keys. Required: length_unit, robot; per entry: type (mesh, box or octree), role (lumen or
/// obstacle), and file (mesh, octree) or size (box: 3 positive edge lengths). Optional: base_pose
/// (default identity); per mesh: length_unit (default the scene's), transform, drop_degenerate
/// (true or false, default false); per box: pose; per octree: length_unit, transform, resolution
/// (required for point clouds, .ply and .xyz; refused for tree files, .bt and .ot; > 0, in the
/// entry's unit). A box or an octree cannot be a lumen. A box's edges are at most 1 km, and every
/// pose's position (base_pose, a box's pose, a mesh's or an octree's transform) lies within 1 km
/// of the origin (anything larger is no scene a robot works in: a box's triangles would lose
/// their precision, and a transform like 1e300 makes every distance infinite).
///
/// Frames: the world frame is the frame of the meshes; base_pose is world <- robot base; a pose
/// is {position: [x, y, z], rotation_rpy_deg: [roll, pitch, yaw]} with R = Rz(yaw) Ry(pitch)
/// Rx(roll), or {matrix: 4x4 rows}, a rigid transform (orthonormal rotation with determinant +1,
/// last row 0 0 0 1) up to kRigidTransformTolerance, re-orthonormalised when read (see
/// rigidTransformFromMatrix: files that round to 6 decimals are accepted). A mesh's or octree's
/// transform is world <- file, applied after scaling.
///
/// Units: positions, sizes and resolutions are converted to metres by multiplying by the unit's
/// metres per unit (not by the decimal shift of robot files: scene figures stay what they were).
///
/// Strict rules (the robot file's, robot_file.hpp): one YAML document; unknown, duplicate and
/// non-string keys are refused; numbers must be plain finite YAML numbers (a quoted "10" is
/// refused), strings non-empty, drop_degenerate a plain true or false. Errors read
/// "<source>: <key path>: <problem>" with key paths like "environment[1].pose.position[2]";
/// YAML syntax errors read "<source>: line L, column C: invalid YAML: <what>".
///
/// parseSceneSpec reads the text only: it opens no file (the robot file, meshes and octrees are
/// read when an environment::Scene is built from the spec).

#include <Eigen/Geometry>
#include <optional>
#include <string>
#include <vector>

#include "cannula/kinematics/robot_model.hpp"

namespace cannula::io {

/// What a scene entry is to the robot.
enum class SceneRole {
  Lumen,    ///< a closed surface the robot must stay inside (its walls are obstacles)
  Obstacle  ///< geometry the robot must not touch
};

/// One entry of a scene's environment, in SI.
struct SceneEntry {
  enum class Type { Mesh, Box, Octree };
  Type type = Type::Mesh;
  SceneRole role = SceneRole::Obstacle;
  /// The entry's name in messages ("environment[i]").
  std::string name;
  /// Mesh, octree: the file, resolved against the scene file's directory (not checked here).
  std::string file;
  /// Mesh, octree: the unit the file's coordinates are in (the scene's when the entry names
  /// none), and its metres per unit.
  std::string length_unit = "m";
  double metres_per_unit = 1.0;
  /// Mesh, octree: world <- file (m), applied after scaling. Box: world <- box (m), the box
  /// centred at the origin of its frame.
  Eigen::Isometry3d transform = Eigen::Isometry3d::Identity();
  /// Box: the edge lengths (m), all > 0.
  Eigen::Vector3d size = Eigen::Vector3d::Zero();
  /// Octree from a point cloud: the voxel edge (m, > 0); 0 for an OctoMap tree file.
  double resolution = 0.0;
  /// Mesh: drop degenerate triangles instead of refusing them (environment::MeshLoadOptions).
  bool drop_degenerate = false;
};

/// A scene description: a robot, its base pose in the world and the environment, in SI.
struct SceneSpec {
  /// Names the scene in error messages (the file's path for a scene file).
  std::string source = "<scene>";
  /// The scene's length unit (for the figures the tools print) and its metres per unit.
  std::string length_unit = "m";
  double metres_per_unit = 1.0;
  /// The robot: a robot file (resolved against the scene file's directory) or, when set, a
  /// description given in code (then robot_file is not read; a Scene keeps it as the record of
  /// where the robot came from).
  std::string robot_file;
  std::optional<kinematics::RobotSpec> robot;
  /// world <- robot base (m).
  Eigen::Isometry3d world_from_base = Eigen::Isometry3d::Identity();
  std::vector<SceneEntry> environment;
};

/// Told of each part of a scene as soon as it is parsed, before the rest of the text is read:
/// for a reader that builds as it parses (environment::Scene::load), so that of several
/// problems the first in file order is reported, whether it is in the text (a bad key in
/// environment[1]) or in what a part names (a mesh of environment[0] that does not load).
class SceneParseObserver {
 public:
  virtual ~SceneParseObserver() = default;
  /// `partial` has its source, length unit and robot file; nothing after the robot is read.
  virtual void onRobot(const SceneSpec& partial) { (void)partial; }
  /// `entry` (the last of partial.environment) is parsed; later entries are not yet read.
  virtual void onEntry(const SceneSpec& partial, const SceneEntry& entry) {
    (void)partial;
    (void)entry;
  }
};

/// How far a 4x4 matrix may be from a rigid transform and still be read as one: the largest
/// deviation measured by rigidTransformDeviation (dimensionless; 1e-5 accepts matrices written
/// with 6 decimals, whose rounding gives deviations of a few 1e-6).
inline constexpr double kRigidTransformTolerance = 1e-5;

/// The deviation of `matrix` (a homogeneous transform, rows of [R t; last row]) from a rigid
/// transform: the largest absolute entry of R^T R - I and of (last row - [0 0 0 1]), where R is
/// the top-left 3x3 block. Dimensionless (the translation column does not enter it). NaN when an
/// entry is not finite.
double rigidTransformDeviation(const Eigen::Matrix4d& matrix);

/// The rigid transform `matrix` stands for: when rigidTransformDeviation(matrix) <=
/// kRigidTransformTolerance and det(R) > 0, the nearest rotation to R in the Frobenius norm
/// (U V^T of R's singular value decomposition, as Eigen's umeyama computes it; orthonormal to
/// rounding, within about the deviation of R) and the translation column unchanged (in the
/// matrix's unit: no conversion). Otherwise throws cannula::Error "<what>: expected a rigid
/// transform (...): its deviation (...) is <d>, above the tolerance 1e-05" (or "...: the
/// rotation's determinant is <det> (a reflection)"), `what` naming the matrix (for instance
/// "<file>: base_pose.matrix"). Thread-safe.
Eigen::Isometry3d rigidTransformFromMatrix(const Eigen::Matrix4d& matrix, const std::string& what);

/// Parses a scene description from YAML text under the rules above; `source` names it in error
/// messages and its directory resolves the relative paths of the robot file and the entries'
/// files. Opens no file. Throws cannula::Error "<source>: <key path>: <problem>". `observer`,
/// when given, is told of the robot and of each entry as they are parsed (exceptions it throws
/// pass through). Thread-safe.
SceneSpec parseSceneSpec(const std::string& yaml_text, const std::string& source = "<scene>",
                         SceneParseObserver* observer = nullptr);

/// Reads the file `path` and parses it (parseSceneSpec with `path` as the source). Throws
/// cannula::Error starting with the path when the file cannot be read or is invalid.
SceneSpec loadSceneSpec(const std::string& path, SceneParseObserver* observer = nullptr);

}  // namespace cannula::io

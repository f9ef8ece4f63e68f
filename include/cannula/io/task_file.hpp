#pragma once
/// \file
/// Planning task files (JSON, in the layout of the Med-MPD lung tasks): one reader for every
/// caller (the `cannula tasks` command, `cannula design`, the planning benchmark).
///
///     {"units": "mm",                      optional: "mm" (default) or "m"
///      "mesh": "airway.stl",               optional: the airway, relative to the task file
///      "tasks": [
///        {"id": "patient1_start1_30mm",    required, unique, non-empty
///         "base_pose": [[r00, r01, r02, x], [r10, r11, r12, y], [r20, r21, r22, z], [0, 0, 0, 1]],
///         "target": [x, y, z],             required: the tip target, world frame
///         ...}]}                           every other key is ignored
///
/// Frames and units: `base_pose` is world <- robot base (the frame of the airway mesh); its
/// rotation is read through io::rigidTransformFromMatrix (within kRigidTransformTolerance of
/// orthonormal, re-orthonormalised; refused beyond), so files written with 6 decimals load.
/// Lengths are in `units` in the file and in metres in what is returned.
#include <Eigen/Geometry>
#include <optional>
#include <string>
#include <vector>

namespace cannula::io {

/// One task: where the robot's base is and where its tip should go.
struct PlanningTask {
  std::string id;
  Eigen::Isometry3d world_from_base = Eigen::Isometry3d::Identity();  ///< m
  Eigen::Vector3d target = Eigen::Vector3d::Zero();                   ///< m, world frame
};

struct TaskFile {
  std::string source;  ///< the file (or the name given to parseTaskFile)
  /// The file's `mesh`, resolved against the file's directory; empty when it names none.
  std::string mesh;
  std::vector<PlanningTask> tasks;  ///< in file order
};

/// Parses a task file's JSON text; `source` names it in messages and its directory resolves
/// `mesh`. Throws cannula::Error "<source>: <key path>: <problem>" (e.g. "tasks[3].base_pose:
/// expected a rigid transform ...") for invalid JSON, a missing or empty `tasks` array, a task
/// without a string id or with an id used twice, a base pose that is not a 4x4 array of finite
/// numbers or not rigid, a target that is not 3 finite numbers, or an unknown unit. Opens no
/// file. Thread-safe.
TaskFile parseTaskFile(const std::string& json_text, const std::string& source = "<tasks>");

/// Reads `path` (io::readTextFile) and parses it. Throws cannula::Error starting with the path.
TaskFile loadTaskFile(const std::string& path);

}  // namespace cannula::io

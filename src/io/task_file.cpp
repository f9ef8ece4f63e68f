#include "cannula/io/task_file.hpp"

#include <cmath>
#include <filesystem>
#include <nlohmann/json.hpp>
#include <set>

#include "cannula/error.hpp"
#include "cannula/io/scene_file.hpp"
#include "cannula/io/text_file.hpp"

namespace cannula::io {
namespace {

using nlohmann::json;

double finiteNumber(const json& value, const std::string& where) {
  if (!value.is_number()) throw Error(where + ": expected a number, got " + value.dump());
  const double x = value.get<double>();
  if (!std::isfinite(x)) throw Error(where + ": expected a finite number, got " + value.dump());
  return x;
}

const json& arrayOf(const json& value, std::size_t size, const std::string& where) {
  if (!value.is_array() || value.size() != size)
    throw Error(where + ": expected an array of " + std::to_string(size) + " entries, got " +
                value.dump().substr(0, 80));
  return value;
}

}  // namespace

TaskFile parseTaskFile(const std::string& json_text, const std::string& source) {
  json doc;
  try {
    doc = json::parse(json_text);
    requireUniqueJsonKeys(json_text, source);
  } catch (const json::parse_error& e) {
    throw Error(source + ": not valid JSON: " + jsonErrorReason(e.what()));
  }
  if (!doc.is_object()) throw Error(source + ": expected a JSON object with a `tasks` array");
  double metres_per_unit = 1e-3;
  if (doc.contains("units")) {
    const json& u = doc["units"];
    if (u == "mm")
      metres_per_unit = 1e-3;
    else if (u == "m")
      metres_per_unit = 1.0;
    else
      throw Error(source + ": units: expected \"mm\" or \"m\", got " + u.dump());
  }
  TaskFile out;
  out.source = source;
  if (doc.contains("mesh")) {
    if (!doc["mesh"].is_string() || doc["mesh"].get<std::string>().empty())
      throw Error(source + ": mesh: expected a non-empty file name");
    const std::filesystem::path mesh = doc["mesh"].get<std::string>();
    out.mesh = (mesh.is_absolute() ? mesh : std::filesystem::path(source).parent_path() / mesh)
                   .lexically_normal()
                   .string();
  }
  if (!doc.contains("tasks") || !doc["tasks"].is_array() || doc["tasks"].empty())
    throw Error(source + ": tasks: expected a non-empty array of tasks");
  std::set<std::string> ids;
  const json& tasks = doc["tasks"];
  for (std::size_t i = 0; i < tasks.size(); ++i) {
    const std::string where = source + ": tasks[" + std::to_string(i) + "]";
    const json& t = tasks[i];
    if (!t.is_object()) throw Error(where + ": expected an object");
    if (!t.contains("id") || !t["id"].is_string() || t["id"].get<std::string>().empty())
      throw Error(where + ".id: expected a non-empty string");
    PlanningTask task;
    task.id = t["id"].get<std::string>();
    if (!ids.insert(task.id).second)
      throw Error(where + ".id: '" + task.id + "' is used by an earlier task");
    if (!t.contains("base_pose")) throw Error(where + ".base_pose: missing");
    const json& rows = arrayOf(t["base_pose"], 4, where + ".base_pose");
    Eigen::Matrix4d m;
    for (int r = 0; r < 4; ++r) {
      const std::string row = where + ".base_pose[" + std::to_string(r) + "]";
      const json& cells = arrayOf(rows[static_cast<std::size_t>(r)], 4, row);
      for (int c = 0; c < 4; ++c)
        m(r, c) =
            finiteNumber(cells[static_cast<std::size_t>(c)], row + "[" + std::to_string(c) + "]");
    }
    task.world_from_base = rigidTransformFromMatrix(m, where + ".base_pose");
    task.world_from_base.translation() *= metres_per_unit;
    if (!t.contains("target")) throw Error(where + ".target: missing");
    const json& target = arrayOf(t["target"], 3, where + ".target");
    for (int k = 0; k < 3; ++k)
      task.target[k] = finiteNumber(target[static_cast<std::size_t>(k)],
                                    where + ".target[" + std::to_string(k) + "]") *
                       metres_per_unit;
    out.tasks.push_back(std::move(task));
  }
  return out;
}

TaskFile loadTaskFile(const std::string& path) {
  return parseTaskFile(readTextFile(path, "task file"), path);
}

}  // namespace cannula::io

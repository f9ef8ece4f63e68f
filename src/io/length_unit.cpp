/// \file
/// lengthUnitOf: the `length_unit` key of a robot file, read on its own (robot_file.hpp).

#include <yaml-cpp/yaml.h>

#include <cerrno>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>
#include <system_error>

#include "cannula/error.hpp"
#include "cannula/io/robot_file.hpp"
#include "file_text.hpp"

namespace cannula::io {

std::string lengthUnitOf(const std::string& path) {
  const std::string text = detail::readTextFile(path, "robot file");
  YAML::Node root;
  try {
    root = YAML::Load(text);
  } catch (const YAML::Exception& e) {
    std::string where;
    if (!e.mark.is_null()) {
      where = "line " + std::to_string(e.mark.line + 1) + ", column " +
              std::to_string(e.mark.column + 1) + ": ";
    }
    throw Error(path + ": " + where + "YAML syntax error: " + e.msg);
  }
  if (!root.IsMap()) {
    throw Error(path + ": length_unit: expected a top-level map with a length_unit key, got " +
                (root.IsNull() ? std::string("an empty document") : std::string("no map")));
  }
  const YAML::Node unit = root["length_unit"];
  if (!unit) throw Error(path + ": length_unit: missing required key");
  if (!unit.IsScalar()) {
    throw Error(path + ": length_unit: expected a unit name (m, cm, mm, um or in), got " +
                (unit.IsSequence() ? "a sequence"
                 : unit.IsMap()    ? "a map"
                                   : "no value"));
  }
  const std::string name = unit.Scalar();
  metresPerUnit(name, path + ": length_unit");  // throws, naming the file, for an unknown unit
  return name;
}

}  // namespace cannula::io

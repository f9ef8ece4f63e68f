#pragma once
/// \file
/// Reading a whole text file, with errors that name it: the one whole-file reader of every
/// cannula file format (robot, scene, CSV, IK targets, trajectory).

#include <string>

namespace cannula::io {

/// The contents of the file at `path`, byte for byte. `what` names the kind of file in the
/// errors ("robot file", "scene file", ...). Throws cannula::Error
/// "<path>: cannot open the <what>: <reason>" when the file cannot be opened, "<path>: cannot
/// read the <what>: it is a directory" for a directory, and "<path>: cannot read the <what>"
/// when reading fails part way.
std::string readTextFile(const std::string& path, const std::string& what);

/// The reason in a JSON parser's message (nlohmann::json's what()) without the library's own tag
/// ("[json.exception.parse_error.101] parse error at line 1, column 1: ..." gives "parse error at
/// line 1, column 1: ..."), for the errors of the JSON readers (task files, trajectories).
std::string jsonErrorReason(const std::string& what);

/// Throws cannula::Error "<source>: <path>: the key '<key>' appears twice in one object" when
/// an object of the JSON text repeats a key (the JSON readers would keep the last silently, as
/// the YAML readers refuse to); <path> names the object ("tasks[2]", "the document"). Malformed
/// JSON is left to the reader's own parse and its message.
void requireUniqueJsonKeys(const std::string& json_text, const std::string& source);

}  // namespace cannula::io

#pragma once
/// \file
/// The strict YAML rules shared by the readers of cannula::io (robot_file.cpp, scene_file.cpp):
/// one document, every map checked for unknown, duplicate and non-string keys, plain (unquoted)
/// finite numbers, non-empty strings. Private to cannula::io (not installed).
///
/// Every refusal is a cannula::Error "<source>: <key path>: <problem>", where the key path looks
/// like "tubes[1].sections[0].length" (or "<source>: <problem>" for the whole document).

#include <yaml-cpp/yaml.h>

#include <initializer_list>
#include <optional>
#include <string>
#include <utility>
#include <vector>

namespace cannula::io::detail {

/// What a node is, for "got ..." in messages: "no value", "'<scalar>'", "a sequence", "a map".
std::string describe(const YAML::Node& node);

/// `text` in single quotes for a message; a text longer than 80 bytes or of several lines by its
/// first 40 bytes (up to its first line break, not inside a UTF-8 character) and its length:
/// "'abc...' (a text of 75229 bytes)", so that a whole file read as one value is not quoted
/// whole.
std::string quotedExcerpt(const std::string& text);

/// "path.key", or "key" when path is empty.
std::string join(const std::string& path, const std::string& key);

/// "path[i]".
std::string indexed(const std::string& path, std::size_t i);

/// A number as written in a file.
struct Number {
  double value = 0.0;  ///< in the file's unit
  std::string text;    ///< the scalar as written, for messages and exact decimal scaling
};

/// A reader of one YAML text under the strict rules; `source` names the text in every message.
class StrictYaml {
 public:
  explicit StrictYaml(std::string source) : source_(std::move(source)) {}

  const std::string& source() const { return source_; }

  /// Throws cannula::Error "<source>: <path>: <problem>" ("<source>: <problem>" for an empty
  /// path).
  [[noreturn]] void fail(const std::string& path, const std::string& problem) const;

  /// The single document of `text`, or nullopt when the text holds no document (empty, or only
  /// comments). Refuses a syntax error ("line L, column C: <syntax_phrase>: <what>") and more
  /// than one document ("expected one YAML document, got 2").
  std::optional<YAML::Node> loadDocument(const std::string& text,
                                         const std::string& syntax_phrase) const;

  /// The entries of a map, checked for unknown, duplicate and non-string keys.
  class Fields {
   public:
    /// Precondition: map.IsMap(). `path` is the map's key path ("" for the top level).
    Fields(const StrictYaml& reader, const YAML::Node& map, std::string path,
           std::initializer_list<const char*> allowed);

    /// The value of `key`, or nullopt when the map has none.
    std::optional<YAML::Node> find(const std::string& key) const;
    /// The value of `key`; refuses "<path.key>: missing required key" when absent.
    YAML::Node require(const std::string& key) const;
    /// The key path of `key` in this map.
    std::string path(const std::string& key) const { return join(path_, key); }

   private:
    const StrictYaml& reader_;
    std::string path_;
    std::vector<std::pair<std::string, YAML::Node>> entries_;
  };

  /// A non-empty string scalar.
  std::string readString(const YAML::Node& node, const std::string& path) const;
  /// A plain finite number (a quoted number or one with a non-numeric tag is refused).
  Number readNumber(const YAML::Node& node, const std::string& path) const;
  /// readNumber, and > 0.
  Number readPositive(const YAML::Node& node, const std::string& path) const;
  /// A plain `true` or `false` (quoted ones are refused).
  bool readBool(const YAML::Node& node, const std::string& path) const;
  /// Refuses anything but a sequence with at least one entry ("a non-empty sequence of <what>").
  void requireNonEmptySequence(const YAML::Node& node, const std::string& path,
                               const char* what) const;

 private:
  std::string source_;
};

}  // namespace cannula::io::detail

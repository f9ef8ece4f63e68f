/// \file
/// The strict YAML rules shared by the readers of cannula::io (yaml_strict.hpp).

#include "yaml_strict.hpp"

#include <yaml-cpp/eventhandler.h>

#include <algorithm>
#include <cctype>
#include <cmath>
#include <sstream>
#include <system_error>

#include "cannula/error.hpp"
#include "cannula/io/length_unit.hpp"

namespace cannula::io::detail {

namespace {

/// Ignores every parser event: for counting documents.
class NoEvents : public YAML::EventHandler {
 public:
  void OnDocumentStart(const YAML::Mark&) override {}
  void OnDocumentEnd() override {}
  void OnNull(const YAML::Mark&, YAML::anchor_t) override {}
  void OnAlias(const YAML::Mark&, YAML::anchor_t) override {}
  void OnScalar(const YAML::Mark&, const std::string&, YAML::anchor_t,
                const std::string&) override {}
  void OnSequenceStart(const YAML::Mark&, const std::string&, YAML::anchor_t,
                       YAML::EmitterStyle::value) override {}
  void OnSequenceEnd() override {}
  void OnMapStart(const YAML::Mark&, const std::string&, YAML::anchor_t,
                  YAML::EmitterStyle::value) override {}
  void OnMapEnd() override {}
};

/// The number of YAML documents in `text`, counting at most `limit`. Not YAML::LoadAll: on some
/// malformed texts (a stray ',' at the top level) yaml-cpp 0.7's parser keeps reporting empty
/// documents without consuming anything, and LoadAll loops until memory runs out (found by
/// fuzz/fuzz_robot_file.cpp). Throws YAML::Exception on a syntax error.
int countDocuments(const std::string& text, int limit) {
  std::istringstream in(text);
  YAML::Parser parser(in);
  NoEvents events;
  int count = 0;
  while (count < limit && parser.HandleNextDocument(events)) ++count;
  return count;
}

std::string listKeys(std::initializer_list<const char*> keys) {
  std::string out;
  for (const char* k : keys) {
    if (!out.empty()) out += ", ";
    out += k;
  }
  return out;
}

}  // namespace

std::string quotedExcerpt(const std::string& text) {
  constexpr std::size_t kShown = 40;
  const std::size_t line_end = text.find('\n');
  if (text.size() <= 2 * kShown && line_end == std::string::npos) return "'" + text + "'";
  // Cut at a character boundary: not inside a UTF-8 sequence (continuation bytes 10xxxxxx).
  std::size_t cut = std::min(kShown, line_end);
  while (cut > 0 && cut < text.size() && (static_cast<unsigned char>(text[cut]) & 0xC0) == 0x80)
    --cut;
  return "'" + text.substr(0, cut) + "...' (a text of " + std::to_string(text.size()) + " bytes)";
}

std::string describe(const YAML::Node& node) {
  switch (node.Type()) {
    case YAML::NodeType::Null:
      return "no value";
    case YAML::NodeType::Scalar:
      return quotedExcerpt(node.Scalar());
    case YAML::NodeType::Sequence:
      return "a sequence";
    case YAML::NodeType::Map:
      return "a map";
    case YAML::NodeType::Undefined:
      break;
  }
  return "nothing";
}

std::string join(const std::string& path, const std::string& key) {
  return path.empty() ? key : path + "." + key;
}

std::string indexed(const std::string& path, std::size_t i) {
  return path + "[" + std::to_string(i) + "]";
}

void StrictYaml::fail(const std::string& path, const std::string& problem) const {
  throw Error(path.empty() ? source_ + ": " + problem : source_ + ": " + path + ": " + problem);
}

std::optional<YAML::Node> StrictYaml::loadDocument(const std::string& text,
                                                   const std::string& syntax_phrase) const {
  int documents = 0;
  YAML::Node root;
  try {
    documents = countDocuments(text, 3);
    if (documents == 1) root = YAML::Load(text);
  } catch (const YAML::Exception& e) {
    std::string where;
    if (!e.mark.is_null()) {
      where = "line " + std::to_string(e.mark.line + 1) + ", column " +
              std::to_string(e.mark.column + 1) + ": ";
    }
    fail("", where + syntax_phrase + ": " + e.msg);
  }
  if (documents == 0) return std::nullopt;
  if (documents > 1) {
    fail("",
         "expected one YAML document, got " + std::string(documents == 2 ? "2" : "more than 2"));
  }
  return root;
}

StrictYaml::Fields::Fields(const StrictYaml& reader, const YAML::Node& map, std::string path,
                           std::initializer_list<const char*> allowed)
    : reader_(reader), path_(std::move(path)) {
  for (auto it = map.begin(); it != map.end(); ++it) {
    // A key that is a sequence or a map ({[0, 50]: 1}) has no name (found by fuzz/fuzz_scene.cpp).
    if (!it->first.IsScalar()) {
      reader_.fail(path_.empty() ? "the top level" : path_,
                   "expected key names, got " + describe(it->first) + " as a key");
    }
    const std::string key = it->first.Scalar();
    bool known = false;
    for (const char* a : allowed) known = known || key == a;
    if (!known) {
      reader_.fail(join(path_, key), "unknown key (expected one of: " + listKeys(allowed) + ")");
    }
    if (find(key)) reader_.fail(join(path_, key), "duplicate key");
    entries_.emplace_back(key, it->second);
  }
}

std::optional<YAML::Node> StrictYaml::Fields::find(const std::string& key) const {
  for (const auto& [k, node] : entries_) {
    if (k == key) return node;
  }
  return std::nullopt;
}

YAML::Node StrictYaml::Fields::require(const std::string& key) const {
  std::optional<YAML::Node> node = find(key);
  if (!node) reader_.fail(join(path_, key), "missing required key");
  return *node;
}

std::string StrictYaml::readString(const YAML::Node& node, const std::string& path) const {
  if (!node.IsScalar()) fail(path, "expected a string, got " + describe(node));
  if (node.Scalar().empty()) fail(path, "expected a non-empty string, got an empty one");
  return node.Scalar();
}

void StrictYaml::requireNonEmptySequence(const YAML::Node& node, const std::string& path,
                                         const char* what) const {
  if (!node.IsSequence()) {
    fail(path, std::string("expected a non-empty sequence of ") + what + ", got " + describe(node));
  }
  if (node.size() == 0) {
    fail(path, std::string("expected a non-empty sequence of ") + what + ", got an empty sequence");
  }
}

Number StrictYaml::readNumber(const YAML::Node& node, const std::string& path) const {
  if (!node.IsScalar()) fail(path, "expected a number, got " + describe(node));
  const std::string& tag = node.Tag();
  if (tag == "!") {
    fail(path, "expected a number, got the quoted string " + quotedExcerpt(node.Scalar()));
  }
  if (tag != "?" && tag != "tag:yaml.org,2002:float" && tag != "tag:yaml.org,2002:int") {
    fail(path, "expected a number, got a value tagged " + tag);
  }
  Number n;
  n.text = node.Scalar();
  std::string lower;
  for (char c : n.text) lower += static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  if (lower == ".nan" || lower == ".inf" || lower == "+.inf" || lower == "-.inf") {
    fail(path, "expected a finite number, got " + n.text);
  }
  const std::errc ec = parseDecimal(n.text, n.value);
  if (ec == std::errc::result_out_of_range) {
    fail(path, "expected a finite number within the range of a double, got " + n.text);
  }
  if (ec != std::errc()) fail(path, "expected a number, got " + quotedExcerpt(n.text));
  if (!std::isfinite(n.value)) fail(path, "expected a finite number, got " + n.text);
  return n;
}

Number StrictYaml::readPositive(const YAML::Node& node, const std::string& path) const {
  Number n = readNumber(node, path);
  if (!(n.value > 0.0)) fail(path, "expected a positive number, got " + n.text);
  return n;
}

bool StrictYaml::readBool(const YAML::Node& node, const std::string& path) const {
  if (!node.IsScalar()) fail(path, "expected true or false, got " + describe(node));
  if (node.Tag() == "!") {
    fail(path, "expected true or false, got the quoted string " + quotedExcerpt(node.Scalar()));
  }
  const std::string& flag = node.Scalar();
  if (flag != "true" && flag != "false") {
    fail(path, "expected true or false, got " + quotedExcerpt(flag));
  }
  return flag == "true";
}

}  // namespace cannula::io::detail

#include "cannula/io/text_file.hpp"

#include <cerrno>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <set>
#include <sstream>
#include <system_error>
#include <vector>

#include "cannula/error.hpp"

namespace cannula::io {

std::string readTextFile(const std::string& path, const std::string& what) {
  std::error_code fs_error;
  if (std::filesystem::is_directory(path, fs_error))
    throw Error(path + ": cannot read the " + what + ": it is a directory");
  std::ifstream in(path, std::ios::binary);
  if (!in) {
    const int err = errno;
    throw Error(path + ": cannot open the " + what + ": " +
                (err != 0 ? std::generic_category().message(err) : std::string("unknown error")));
  }
  std::ostringstream text;
  text << in.rdbuf();
  if (in.bad()) throw Error(path + ": cannot read the " + what);
  return text.str();
}

namespace {

/// A SAX pass that stops at the first key repeated within one object.
class DuplicateKeyFinder : public nlohmann::json_sax<nlohmann::json> {
 public:
  bool null() override { return value(); }
  bool boolean(bool) override { return value(); }
  bool number_integer(number_integer_t) override { return value(); }
  bool number_unsigned(number_unsigned_t) override { return value(); }
  bool number_float(number_float_t, const string_t&) override { return value(); }
  bool string(string_t&) override { return value(); }
  bool binary(binary_t&) override { return value(); }
  bool start_object(std::size_t) override {
    value();
    stack_.push_back({true, {}, "", 0});
    return true;
  }
  bool end_object() override {
    stack_.pop_back();
    return true;
  }
  bool start_array(std::size_t) override {
    value();
    stack_.push_back({false, {}, "", 0});
    return true;
  }
  bool end_array() override {
    stack_.pop_back();
    return true;
  }
  bool key(string_t& k) override {
    Level& level = stack_.back();
    if (!level.keys.insert(k).second) {
      found_ = true;
      duplicate_ = k;
      where_ = path();
      return false;
    }
    level.current = k;
    return true;
  }
  bool parse_error(std::size_t, const std::string&, const nlohmann::detail::exception&) override {
    return false;  // the reader's own parse reports it
  }
  bool found() const { return found_; }
  const std::string& duplicate() const { return duplicate_; }
  const std::string& where() const { return where_; }

 private:
  struct Level {
    bool object;
    std::set<std::string> keys;
    std::string current;            ///< the key being read (objects)
    std::size_t next = 0;           ///< the index of the next element (arrays)
    std::size_t index_of_last = 0;  ///< the index of the element being read (arrays)
  };
  /// Counts a value (or a container's start) as the next element of the array it is in.
  bool value() {
    if (!stack_.empty() && !stack_.back().object)
      stack_.back().index_of_last = stack_.back().next++;
    return true;
  }
  std::string path() const {
    std::string p;
    for (std::size_t i = 0; i + 1 < stack_.size(); ++i) {
      const Level& l = stack_[i];
      if (l.object)
        p += (p.empty() ? "" : ".") + l.current;
      else
        p += "[" + std::to_string(l.index_of_last) + "]";
    }
    return p.empty() ? "the document" : p;
  }
  std::vector<Level> stack_;
  std::string duplicate_, where_;
  bool found_ = false;
};

}  // namespace

void requireUniqueJsonKeys(const std::string& json_text, const std::string& source) {
  DuplicateKeyFinder finder;
  nlohmann::json::sax_parse(json_text, &finder);
  if (finder.found())
    throw Error(source + ": " + finder.where() + ": the key '" + finder.duplicate() +
                "' appears twice in one object");
}

std::string jsonErrorReason(const std::string& what) {
  if (what.rfind("[json.exception.", 0) == 0) {
    const std::size_t end = what.find("] ");
    if (end != std::string::npos) return what.substr(end + 2);
  }
  return what;
}

}  // namespace cannula::io

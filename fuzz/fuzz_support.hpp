#pragma once
// Shared by the libFuzzer targets: a scratch directory private to the process (the parsers take
// file paths), and the one outcome a hostile input may have besides success: a cannula::Error
// whose message names the input. Anything else (a crash, a sanitizer report, another exception
// type, a message that does not name the input) aborts the run as a finding.

#include <unistd.h>

#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <string>
#include <system_error>

#include "cannula/error.hpp"

namespace cannula::fuzz {

/// A directory unique to this process (/tmp/cannula-fuzz-<name>-<pid>), removed at exit.
class Scratch {
 public:
  explicit Scratch(const std::string& name)
      : dir_(std::filesystem::temp_directory_path() /
             ("cannula-fuzz-" + name + "-" + std::to_string(static_cast<long>(::getpid())))) {
    std::filesystem::remove_all(dir_);
    std::filesystem::create_directories(dir_);
  }
  ~Scratch() {
    std::error_code ec;
    std::filesystem::remove_all(dir_, ec);
  }
  Scratch(const Scratch&) = delete;
  Scratch& operator=(const Scratch&) = delete;

  /// The directory's path.
  std::string folder() const { return dir_.string(); }

  /// Writes `size` bytes to the file `name` of the directory and returns its path.
  std::string write(const std::string& name, const std::uint8_t* data, std::size_t size) const {
    const std::filesystem::path p = dir_ / name;
    std::ofstream out(p, std::ios::binary | std::ios::trunc);
    out.write(reinterpret_cast<const char*>(data), static_cast<std::streamsize>(size));
    out.close();
    if (!out) {
      std::fprintf(stderr, "fuzz harness: cannot write %s\n", p.c_str());
      std::abort();
    }
    return p.string();
  }
  std::string write(const std::string& name, const std::string& text) const {
    return write(name, reinterpret_cast<const std::uint8_t*>(text.data()), text.size());
  }

 private:
  std::filesystem::path dir_;
};

/// Runs `f`; a cannula::Error is the expected refusal of bad input, and its message must contain
/// `names` (the input's path). Other exceptions propagate (libFuzzer reports them).
template <class F>
void refusedOrAccepted(const std::string& names, F&& f) {
  try {
    f();
  } catch (const cannula::Error& e) {
    const std::string what = e.what();
    if (what.find(names) == std::string::npos) {
      std::fprintf(stderr, "finding: the error does not name the input '%s': %s\n", names.c_str(),
                   what.c_str());
      std::abort();
    }
  }
}

/// The contents of a file of the source tree (for the fixtures the scene target writes).
inline std::string sourceFile(const std::string& relative) {
  std::ifstream in(std::string(CANNULA_SOURCE_DIR) + "/" + relative, std::ios::binary);
  if (!in) {
    std::fprintf(stderr, "fuzz harness: cannot read %s\n", relative.c_str());
    std::abort();
  }
  return std::string(std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>());
}

}  // namespace cannula::fuzz

#include "cannula/io/text_file.hpp"

#include <cerrno>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <system_error>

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

std::string jsonErrorReason(const std::string& what) {
  if (what.rfind("[json.exception.", 0) == 0) {
    const std::size_t end = what.find("] ");
    if (end != std::string::npos) return what.substr(end + 2);
  }
  return what;
}

}  // namespace cannula::io

/// \file
/// Atomic file writes (see cannula/io/atomic_file.hpp).

#include "cannula/io/atomic_file.hpp"

#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

#include <atomic>
#include <cerrno>
#include <cstdio>
#include <filesystem>
#include <string>
#include <system_error>
#include <utility>
#include <vector>

#include "cannula/error.hpp"

namespace cannula::io {

namespace {

std::atomic<unsigned long> counter{0};

std::string reason(int err) {
  return err != 0 ? std::generic_category().message(err) : std::string("unknown error");
}

/// The directory part of `path` ("." when there is none).
std::string directoryOf(const std::string& path) {
  const std::size_t slash = path.find_last_of('/');
  if (slash == std::string::npos) return ".";
  if (slash == 0) return "/";
  return path.substr(0, slash);
}

/// Writes `contents` into a new temporary file next to `path`, flushed and closed; returns its
/// name. Throws cannula::Error (as writeFileAtomically) with nothing left behind on failure.
std::string writeTemporary(const std::string& path, const std::string& contents) {
  if (path.empty()) throw Error("output file: expected a path, got an empty string");
  const auto fail = [&](const std::string& what, int err) {
    throw Error(path + ": cannot write the file: " + what + ": " + reason(err));
  };
  // Refuse a directory up front (rename would also refuse it, but with a less clear reason).
  struct stat st {};
  if (::stat(path.c_str(), &st) == 0 && S_ISDIR(st.st_mode)) {
    throw Error(path + ": cannot write the file: it is a directory");
  }

  std::string tmp;
  int fd = -1;
  for (int attempt = 0; attempt < 100 && fd < 0; ++attempt) {
    tmp = path + ".tmp-" + std::to_string(static_cast<long>(::getpid())) + "-" +
          std::to_string(counter.fetch_add(1));
    fd = ::open(tmp.c_str(), O_WRONLY | O_CREAT | O_EXCL | O_CLOEXEC, 0666);
    if (fd < 0 && errno != EEXIST) fail("cannot create the temporary file '" + tmp + "'", errno);
  }
  if (fd < 0) fail("cannot create a temporary file next to it", EEXIST);

  const auto abandon = [&](const std::string& what, int err) {
    if (fd >= 0) ::close(fd);
    ::unlink(tmp.c_str());
    fail(what, err);
  };
  const char* data = contents.data();
  std::size_t left = contents.size();
  while (left > 0) {
    const ssize_t n = ::write(fd, data, left);
    if (n < 0) {
      if (errno == EINTR) continue;
      abandon("cannot write the temporary file '" + tmp + "'", errno);
    }
    data += n;
    left -= static_cast<std::size_t>(n);
  }
  if (::fsync(fd) != 0) abandon("cannot flush the temporary file '" + tmp + "'", errno);
  const int fd_to_close = fd;
  fd = -1;
  if (::close(fd_to_close) != 0) abandon("cannot close the temporary file '" + tmp + "'", errno);
  return tmp;
}

/// Renames the temporary file over `path` and syncs the directory entry; on failure removes
/// the temporary file and throws cannula::Error.
void commit(const std::string& tmp, const std::string& path) {
  if (std::rename(tmp.c_str(), path.c_str()) != 0) {
    const int err = errno;
    ::unlink(tmp.c_str());
    throw Error(path + ": cannot write the file: cannot rename '" + tmp +
                "' over it: " + reason(err));
  }
  // Make the rename itself durable; a failure here leaves the new file in place and is ignored
  // (some file systems refuse fsync on directories).
  const int dir = ::open(directoryOf(path).c_str(), O_RDONLY | O_DIRECTORY | O_CLOEXEC);
  if (dir >= 0) {
    (void)::fsync(dir);
    ::close(dir);
  }
}

}  // namespace

void writeFileAtomically(const std::string& path, const std::string& contents) {
  commit(writeTemporary(path, contents), path);
}

void writeFilesAtomically(const std::vector<std::pair<std::string, std::string>>& files) {
  std::vector<std::string> temporaries;
  try {
    for (const auto& [path, contents] : files)
      temporaries.push_back(writeTemporary(path, contents));
  } catch (const Error&) {
    for (const std::string& tmp : temporaries) ::unlink(tmp.c_str());
    throw;
  }
  for (std::size_t i = 0; i < files.size(); ++i) {
    try {
      commit(temporaries[i], files[i].first);
    } catch (const Error&) {
      for (std::size_t k = i + 1; k < files.size(); ++k) ::unlink(temporaries[k].c_str());
      throw;
    }
  }
}

namespace {

/// The longest file name (bytes) the folder of `path` takes: pathconf's, or POSIX's usual 255
/// where the folder does not exist yet or does not say.
std::size_t nameLimit(const std::string& path) {
  namespace fs = std::filesystem;
  std::error_code ec;
  fs::path dir = fs::absolute(path, ec).parent_path();
  while (!ec && !dir.empty() && !fs::exists(dir, ec) && dir != dir.parent_path())
    dir = dir.parent_path();
  const long limit = ec ? -1 : ::pathconf(dir.c_str(), _PC_NAME_MAX);
  return limit > 0 ? static_cast<std::size_t>(limit) : 255;
}

}  // namespace

void requireOutputName(const std::string& path, const std::string& what) {
  namespace fs = std::filesystem;
  const std::string name = fs::path(path).filename().string();
  const std::size_t limit = nameLimit(path);
  if (name.size() > limit)
    throw Error(what + ": the file name '" + name.substr(0, 40) + "...' is " +
                std::to_string(name.size()) + " bytes long, more than the " +
                std::to_string(limit) + " a file name may have there (nothing was written)");
  std::error_code ec;
  if (fs::is_directory(path, ec))
    throw Error(what + ": '" + path + "' is a directory (nothing was written)");
}

bool sameFile(const std::string& a, const std::string& b) {
  namespace fs = std::filesystem;
  std::error_code ec;
  if (fs::exists(a, ec) && fs::exists(b, ec)) {
    const bool same = fs::equivalent(a, b, ec);
    return !ec && same;
  }
  const fs::path ca = fs::weakly_canonical(fs::absolute(a, ec), ec);
  if (ec) return false;
  const fs::path cb = fs::weakly_canonical(fs::absolute(b, ec), ec);
  return !ec && ca == cb;
}

void requireDistinctFiles(const std::vector<NamedPath>& outputs,
                          const std::vector<NamedPath>& inputs) {
  for (std::size_t i = 0; i < outputs.size(); ++i) {
    const NamedPath& out = outputs[i];
    if (out.path.empty()) continue;
    requireOutputName(out.path, out.what);
    for (const NamedPath& in : inputs)
      if (!in.path.empty() && sameFile(out.path, in.path))
        throw Error(out.what + ": '" + out.path + "' is also " + in.what + " ('" + in.path +
                    "'): an output may not overwrite an input (nothing was written)");
    for (std::size_t k = 0; k < i; ++k)
      if (!outputs[k].path.empty() && sameFile(out.path, outputs[k].path))
        throw Error(out.what + ": '" + out.path + "' is also " + outputs[k].what +
                    ": two outputs may not share a file (nothing was written)");
  }
}

}  // namespace cannula::io

#pragma once
/// \file
/// Writing a file so that readers see either the old contents or the new, never a half file.

#include <string>
#include <utility>
#include <vector>

namespace cannula::io {

/// Writes `contents` to `path` atomically: into a new temporary file in the same directory
/// (named `<path>.tmp-<pid>-<counter>`, created exclusively so no other file is overwritten),
/// flushed to disk (fsync), then renamed over `path` (and the directory entry is synced).
///
/// On any failure (the directory is missing or not writable, the disk is full, `path` is a
/// directory, ...) the temporary file is removed, an existing file at `path` is left untouched,
/// and cannula::Error is thrown with the message "<path>: cannot write the file: <reason>".
/// New files get mode 0666 minus the process umask. Thread safe (distinct temporary names per
/// call); concurrent writers of the same `path` leave one complete version.
void writeFileAtomically(const std::string& path, const std::string& contents);

/// Writes several files (path, contents) that belong together, each as writeFileAtomically, in
/// two phases: every temporary file is written and flushed first, and only when all of them are
/// are they renamed over their paths, in order. A failure in the first phase (a directory not
/// writable, the disk full) leaves every existing file untouched and no temporary file behind;
/// only a failed rename (rare: the temporary file lies next to its target) can leave the files
/// before it replaced. Throws cannula::Error as writeFileAtomically.
void writeFilesAtomically(const std::vector<std::pair<std::string, std::string>>& files);

/// Throws cannula::Error naming `what` when the file name of `path` is longer than its folder
/// takes (pathconf's NAME_MAX, 255 where unknown) or `path` is an existing directory: what an
/// atomic write would find only after the work.
void requireOutputName(const std::string& path, const std::string& what);

/// A file a command reads or writes, and what names it to the user ("--out", "the scene's mesh").
struct NamedPath {
  std::string path;
  std::string what;
};

/// Whether two paths name the same file: the same inode when both exist (links and "./"
/// spellings included), else the same normalised absolute path. Never throws.
bool sameFile(const std::string& a, const std::string& b);

/// Throws cannula::Error ("--out: 'x' is also the scene's mesh: ...") when an output would
/// overwrite an input or another output, or cannot be written under its name
/// (requireOutputName); called before any work, so nothing is lost.
void requireDistinctFiles(const std::vector<NamedPath>& outputs,
                          const std::vector<NamedPath>& inputs);

}  // namespace cannula::io

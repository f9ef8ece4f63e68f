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

}  // namespace cannula::io

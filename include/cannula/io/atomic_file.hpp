#pragma once
/// \file
/// Writing a file so that readers see either the old contents or the new, never a half file.

#include <string>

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

}  // namespace cannula::io

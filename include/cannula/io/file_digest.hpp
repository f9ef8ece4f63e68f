#pragma once
/// \file
/// Content digests of input files (SHA-256, through OpenSSL's libcrypto), so a result can record
/// exactly which robot, scene and meshes it was made from: the hex digest equals what
/// `sha256sum FILE` prints.

#include <string>
#include <vector>

namespace cannula::io {

/// One input file a result was made from: what it is to the result, its path as given, and the
/// SHA-256 of its contents.
struct FileDigest {
  std::string role;    ///< "scene", "robot", "environment[i]" (the scene entry), ...
  std::string path;    ///< absolute (sceneFileDigests), or as given
  std::string sha256;  ///< 64 lowercase hex digits
};

/// The SHA-256 of `bytes`, 64 lowercase hex digits.
std::string sha256Hex(const std::string& bytes);

/// The SHA-256 of the file at `path` (read in binary), 64 lowercase hex digits. Throws
/// cannula::Error naming the path when it cannot be read.
std::string fileSha256(const std::string& path);

/// A file a scene file names (or the scene file itself): its role ("scene", "robot",
/// "environment[i]") and its absolute, normalised path.
struct SceneFile {
  std::string role;
  std::string path;
};

/// The scene file and every file it names, as sceneFileDigests lists them, from the scene's text
/// alone (no other file is read). Throws cannula::Error as loadSceneSpec does.
std::vector<SceneFile> sceneFiles(const std::string& scene_path);

/// The digests of a scene file and of every file it names: {"scene", scene_path}, its robot
/// file {"robot", ...} (resolved against the scene's folder), and each mesh or octree entry
/// {"environment[i]", ...}, in that order, each path made absolute and normalised (so that a
/// trajectory's record names the same files from any working directory). Reads the scene's text
/// (loadSceneSpec) and the files; throws cannula::Error as loadSceneSpec does, or naming a file
/// that cannot be read.
std::vector<FileDigest> sceneFileDigests(const std::string& scene_path);

}  // namespace cannula::io

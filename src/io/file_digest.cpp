/// \file
/// SHA-256 digests of files (file_digest.hpp).

#include "cannula/io/file_digest.hpp"

#include <openssl/evp.h>

#include <array>
#include <filesystem>
#include <fstream>
#include <memory>

#include "cannula/error.hpp"
#include "cannula/io/scene_file.hpp"

namespace cannula::io {

namespace {

/// Incremental SHA-256 over OpenSSL's EVP interface.
class Sha256 {
 public:
  Sha256() : context_(EVP_MD_CTX_new(), &EVP_MD_CTX_free) {
    if (!context_ || EVP_DigestInit_ex(context_.get(), EVP_sha256(), nullptr) != 1)
      throw Error("SHA-256: OpenSSL could not start a digest");
  }
  void add(const char* data, std::size_t size) {
    if (EVP_DigestUpdate(context_.get(), data, size) != 1)
      throw Error("SHA-256: OpenSSL could not digest the data");
  }
  std::string hex() {
    std::array<unsigned char, EVP_MAX_MD_SIZE> digest{};
    unsigned int size = 0;
    if (EVP_DigestFinal_ex(context_.get(), digest.data(), &size) != 1)
      throw Error("SHA-256: OpenSSL could not finish the digest");
    static const char* const kDigits = "0123456789abcdef";
    std::string out;
    for (unsigned int i = 0; i < size; ++i) {
      out += kDigits[digest[i] >> 4];
      out += kDigits[digest[i] & 0xf];
    }
    return out;
  }

 private:
  std::unique_ptr<EVP_MD_CTX, decltype(&EVP_MD_CTX_free)> context_;
};

}  // namespace

std::string sha256Hex(const std::string& bytes) {
  Sha256 h;
  h.add(bytes.data(), bytes.size());
  return h.hex();
}

std::string fileSha256(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw Error(path + ": cannot be read (for its SHA-256)");
  Sha256 h;
  std::array<char, 1 << 16> buffer{};
  while (in) {
    in.read(buffer.data(), static_cast<std::streamsize>(buffer.size()));
    h.add(buffer.data(), static_cast<std::size_t>(in.gcount()));
  }
  if (in.bad()) throw Error(path + ": read error (for its SHA-256)");
  return h.hex();
}

std::vector<SceneFile> sceneFiles(const std::string& scene_path) {
  const SceneSpec spec = loadSceneSpec(scene_path);
  // Absolute, so that a record read from another working directory names the same files.
  const auto absolute = [](const std::string& path) {
    std::error_code ec;
    const std::filesystem::path p = std::filesystem::absolute(path, ec);
    return ec ? path : p.lexically_normal().string();
  };
  std::vector<SceneFile> out{{"scene", absolute(scene_path)}};
  if (!spec.robot_file.empty()) out.push_back({"robot", absolute(spec.robot_file)});
  for (const SceneEntry& e : spec.environment) {
    if (!e.file.empty()) out.push_back({e.name, absolute(e.file)});
  }
  return out;
}

std::vector<FileDigest> sceneFileDigests(const std::string& scene_path) {
  std::vector<FileDigest> out;
  for (const SceneFile& f : sceneFiles(scene_path))
    out.push_back({f.role, f.path, fileSha256(f.path)});
  return out;
}

}  // namespace cannula::io

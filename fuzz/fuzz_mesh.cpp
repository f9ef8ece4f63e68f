// libFuzzer target: mesh loading through assimp (environment::loadMesh). The first byte picks
// the file extension (assimp chooses its importer by it) and the options; the rest is the file.

#include <cstddef>
#include <cstdint>
#include <string>

#include "cannula/environment/mesh.hpp"
#include "fuzz_support.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  static const cannula::fuzz::Scratch scratch("mesh");
  if (size < 1) return 0;
  static const char* const kExtensions[] = {"stl", "obj", "ply", "off"};
  const std::uint8_t selector = data[0];
  const std::string path =
      scratch.write(std::string("mesh.") + kExtensions[selector % 4], data + 1, size - 1);
  cannula::environment::MeshLoadOptions options;
  options.drop_degenerate = (selector & 0x4) != 0;
  options.metres_per_unit = (selector & 0x8) != 0 ? 1.0 : 1e-3;
  cannula::fuzz::refusedOrAccepted(path, [&] {
    cannula::environment::MeshInfo info;
    (void)cannula::environment::loadMesh(path, options, &info);
  });
  return 0;
}

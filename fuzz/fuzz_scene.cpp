// libFuzzer target: the scene parser (environment::Scene::load). The input is the scene file;
// next to it lie a robot file (robot.yaml, the shipped three-tube robot), a small closed box
// mesh (lumen.obj, mm) and a small point cloud (points.xyz, mm), which the seeds refer to.

#include <cstddef>
#include <cstdint>
#include <string>

#include "cannula/environment/scene.hpp"
#include "fuzz_support.hpp"

namespace {

// A closed box from (-20, -20, -5) to (20, 20, 200) mm: the base at (0, 0, 10) is inside.
const char* const kLumen =
    "v -20 -20 -5\nv 20 -20 -5\nv 20 20 -5\nv -20 20 -5\n"
    "v -20 -20 200\nv 20 -20 200\nv 20 20 200\nv -20 20 200\n"
    "f 1 3 2\nf 1 4 3\nf 5 6 7\nf 5 7 8\nf 1 2 6\nf 1 6 5\n"
    "f 2 3 7\nf 2 7 6\nf 3 4 8\nf 3 8 7\nf 4 1 5\nf 4 5 8\n";
const char* const kPoints = "30 0 50\n30 1 50\n30 2 50\n-30 0 80\n";

const cannula::fuzz::Scratch& scratch() {
  static const cannula::fuzz::Scratch s("scene");
  return s;
}

}  // namespace

extern "C" int LLVMFuzzerInitialize(int*, char***) {
  const cannula::fuzz::Scratch& s = scratch();
  s.write("robot.yaml", cannula::fuzz::sourceFile("environments/robots/three_tube.yaml"));
  s.write("lumen.obj", kLumen);
  s.write("points.xyz", kPoints);
  return 0;
}

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string path = scratch().write("scene.yaml", data, size);
  // Every error names the scene file (errors about a file it refers to name both).
  cannula::fuzz::refusedOrAccepted(path, [&] { (void)cannula::environment::Scene::load(path); });
  return 0;
}

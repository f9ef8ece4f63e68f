// libFuzzer target: the trajectory reader (planning::readTrajectoryJson) on arbitrary files.

#include <cstddef>
#include <cstdint>
#include <string>

#include "cannula/planning/trajectory.hpp"
#include "fuzz_support.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  static const cannula::fuzz::Scratch scratch("trajectory");
  const std::string path = scratch.write("trajectory.json", data, size);
  cannula::fuzz::refusedOrAccepted(path,
                                   [&] { (void)cannula::planning::readTrajectoryJson(path); });
  return 0;
}

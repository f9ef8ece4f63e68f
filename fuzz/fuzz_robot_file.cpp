// libFuzzer target: the robot description parser (io::loadRobot, parseRobotTolerances,
// lengthUnitOf) on arbitrary file contents.

#include <cstddef>
#include <cstdint>
#include <string>

#include "cannula/io/robot_file.hpp"
#include "fuzz_support.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  static const cannula::fuzz::Scratch scratch("robot_file");
  const std::string path = scratch.write("robot.yaml", data, size);
  cannula::fuzz::refusedOrAccepted(path, [&] { (void)cannula::io::loadRobot(path); });
  cannula::fuzz::refusedOrAccepted(path, [&] { (void)cannula::io::loadRobotTolerances(path); });
  cannula::fuzz::refusedOrAccepted(path, [&] { (void)cannula::io::lengthUnitOf(path); });
  return 0;
}

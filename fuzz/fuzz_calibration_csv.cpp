// libFuzzer target: the CSV readers of `cannula calibrate` (calibration/measurement_files.hpp) and
// what the command does next with what they return. The first byte picks the reader: measured
// snaps (then the bifurcation fit, for small files), measured points of the seed prototype, or
// registration points (then the registration); the rest is the file.

#include <cstddef>
#include <cstdint>
#include <string>
#include <vector>

#include "cannula/calibration/bifurcation_fit.hpp"
#include "cannula/calibration/measurement_files.hpp"
#include "cannula/calibration/shape_fit.hpp"
#include "cannula/io/robot_file.hpp"
#include "fuzz_support.hpp"

namespace {

const cannula::kinematics::RobotModel& seedPrototype() {
  static const cannula::kinematics::RobotModel model = cannula::io::loadRobot(
      std::string(CANNULA_SOURCE_DIR) + "/environments/robots/seed_prototype.yaml");
  return model;
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  static const cannula::fuzz::Scratch scratch("calibration_csv");
  if (size < 1) return 0;
  const std::string path = scratch.write("data.csv", data + 1, size - 1);
  using cannula::fuzz::refusedOrAccepted;
  switch (data[0] % 3) {
    case 0:
      refusedOrAccepted(path, [&] {
        const cannula::calibration::SnapData snaps = cannula::calibration::readSnapData(path);
        // The fit of a valid file reports its status; it throws for nothing the reader accepts.
        if (snaps.measurements.size() <= 64)
          (void)cannula::calibration::fitBifurcation(snaps.measurements);
      });
      break;
    case 1:
      refusedOrAccepted(path,
                        [&] { (void)cannula::calibration::readShapeData(path, seedPrototype()); });
      break;
    default: {
      std::vector<Eigen::Vector3d> base, world;
      refusedOrAccepted(path,
                        [&] { cannula::calibration::readRegistrationData(path, base, world); });
      try {
        (void)cannula::calibration::registerBaseFrame(base, world);
      } catch (const cannula::Error&) {
        // Too few or collinear points: the command prefixes the path (calibrate_commands.cpp).
      }
      break;
    }
  }
  return 0;
}

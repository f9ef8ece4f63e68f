/// \file
/// Example: forward kinematics of the seed prototype at its "full overlap" pose (docs/model.md
/// section 7): the outer tube curved alone over 10 mm, both tubes curved over 82.3 mm, the wire
/// curved alone over 2.7 mm, rotations zero.
///
/// Usage: example_fk <path to environments/robots/seed_prototype.yaml>
/// Prints the tip position (m, robot base frame) and the stability margin (dimensionless).

#include <cstdio>
#include <exception>

#include "cannula/io/robot_file.hpp"
#include "cannula/kinematics.hpp"

int main(int argc, char** argv) {
  if (argc != 2) {
    std::fprintf(stderr,
                 "usage: %s ROBOT.yaml\n"
                 "  e.g. %s environments/robots/seed_prototype.yaml (a 2-tube robot)\n",
                 argv[0], argv[0]);
    return 2;
  }
  try {
    namespace ck = cannula::kinematics;
    const ck::RobotModel model = cannula::io::loadRobot(argv[1]);
    if (model.tubeCount() != 2) {
      std::fprintf(stderr, "%s: expected a 2-tube robot, got %d tubes\n", argv[1],
                   model.tubeCount());
      return 2;
    }
    // Full overlap: distal ends at s = 92.3 mm (outer tube) and 95.0 mm (wire). With the seed's
    // tubes (straight parts 93.5 mm and 218.5 mm) that is p = (-93.5 mm, -208.5 mm).
    ck::TubeVector distal_ends(2);
    distal_ends << 0.0923, 0.0950;  // m
    const ck::Configuration q = model.configurationFromExtensions(distal_ends);

    ck::KinematicsData data(model);  // reuse it for further calls: warm start, no allocation
    const ck::FkResult fk = ck::forwardKinematics(model, data, q);
    if (fk.status != ck::FkStatus::Ok) {
      std::fprintf(stderr, "fk: %s: %s\n", ck::toString(fk.status), fk.message.c_str());
      return 3;
    }
    const Eigen::Vector3d tip = fk.tip.translation();
    std::printf("translation p = (%.4f, %.4f) m, rotation alpha = (0, 0) rad\n", q.translation[0],
                q.translation[1]);
    std::printf("tip position (m): %.6f %.6f %.6f\n", tip.x(), tip.y(), tip.z());
    std::printf("stability margin: %.6f (%s)\n", fk.stability_margin,
                fk.stable ? "stable" : "unstable");
    return 0;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "error: %s\n", e.what());
    return 2;
  }
}

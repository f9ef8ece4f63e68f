/// \file
/// Example: an inverse-kinematics query from a tip target. Loads a robot, computes the tip of a
/// reachable configuration (so the target is known to be reachable), then asks the solver for
/// it from the robot's mid configuration, on the branch reached without a snap.
///
/// Usage: example_ik_query [ROBOT.yaml]   (default environments/robots/three_tube.yaml, run from
/// the repository root). Prints the target, the solution (mm, deg) and the errors. Units: SI
/// inside, printed in mm and degrees; the target is in the robot base frame.

#include <cstdio>
#include <exception>
#include <string>

#include "cannula/io/robot_file.hpp"
#include "cannula/kinematics.hpp"
#include "cannula/kinematics/inverse_kinematics.hpp"

int main(int argc, char** argv) {
  const std::string path = argc > 1 ? argv[1] : "environments/robots/three_tube.yaml";
  try {
    namespace ck = cannula::kinematics;
    const ck::RobotModel model = cannula::io::loadRobot(path);
    // A target: the tip of a configuration between the mid one and full extension, turned.
    ck::Configuration reference = model.midConfiguration();
    for (int i = 0; i < model.tubeCount(); ++i) reference.rotation[i] = 0.3 * (i + 1);
    ck::KinematicsData data(model);
    const ck::PathResult turned = ck::turnFromRest(model, reference);
    data.psi = turned.final_psi;
    data.has_solution = true;
    const Eigen::Vector3d target = ck::forwardKinematics(model, data, reference).tip.translation();

    const ck::IkSolver solver(model);
    const ck::Configuration seed = model.midConfiguration();
    const ck::PathResult seed_state = ck::turnFromRest(model, seed);
    ck::IkTarget goal;
    goal.position = target;
    const ck::IkResult r = solver.solve(goal, seed, seed_state.final_psi);

    std::printf("robot %s, target (%.3f, %.3f, %.3f) mm in the base frame\n", model.name().c_str(),
                1e3 * target.x(), 1e3 * target.y(), 1e3 * target.z());
    std::printf("status %s after %d iterations (%d restarts)\n", ck::toString(r.status),
                r.iterations, r.restarts);
    for (int i = 0; i < model.tubeCount(); ++i) {
      std::printf("  %-8s translation %9.3f mm  rotation %9.3f deg\n",
                  model.tube(i).spec.name.c_str(), 1e3 * r.q.translation[i],
                  r.q.rotation[i] * 180.0 / 3.14159265358979323846);
    }
    std::printf("position error %.3g mm\n", 1e3 * r.position_error);
    return r.status == ck::IkStatus::Converged ? 0 : 1;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "example_ik_query: %s\n", e.what());
    return 2;
  }
}

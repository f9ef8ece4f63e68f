// Uses cannula::environment: loads a shipped scene (mesh lumen, robot file) and checks the robot,
// each tube 2 mm further out than the one around it, against it: valid, clear of the airway
// wall.
#include <cannula/environment/scene.hpp>
#include <cannula/kinematics.hpp>
#include <cmath>
#include <cstdio>
#include <exception>

int main() {
  using namespace cannula;
  try {
    const environment::Scene scene =
        environment::Scene::load(CANNULA_DATA_DIR "/airways/bronchial_tree_bronchial.yaml");
    const kinematics::RobotModel& robot = scene.robot();
    kinematics::TubeVector ends(robot.tubeCount());
    for (int i = 0; i < robot.tubeCount(); ++i) ends[i] = 2e-3 * (i + 1);  // m
    const kinematics::Configuration q = robot.configurationFromExtensions(ends);
    kinematics::KinematicsData data(robot);
    const kinematics::FkResult fk = kinematics::forwardKinematics(robot, data, q);
    if (fk.status != kinematics::FkStatus::Ok) {
      std::printf("forward kinematics: %s\n", kinematics::toString(fk.status));
      return 1;
    }
    environment::SceneChecker checker(scene);
    const environment::SceneCheck check = checker.check(data);
    std::printf("walls %zu, valid %d, clearance %.4g m\n", scene.walls().size(),
                check.valid() ? 1 : 0, check.contact.clearance);
    return scene.walls().size() == 1 && check.valid() && check.contact.clearance > 0.0 &&
                   std::isfinite(check.contact.clearance)
               ? 0
               : 1;
  } catch (const std::exception& e) {
    std::printf("error: %s\n", e.what());
    return 1;
  }
}

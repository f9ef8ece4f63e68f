// Uses cannula::planning: a joint-space query on a shipped scene with a small time budget, from
// the retracted robot to a slightly deployed state. The query must be accepted (a valid request,
// a valid start); whether a path is found in the time is not asked.
#include <cannula/planning/planner.hpp>
#include <cstdio>
#include <exception>

int main() {
  using namespace cannula;
  try {
    const environment::Scene scene =
        environment::Scene::load(CANNULA_DATA_DIR "/airways/bronchial_tree_bronchial.yaml");
    planning::PlanRequest request;
    request.start = planning::retractedConfiguration(scene.robot());
    kinematics::Configuration goal = request.start;
    goal.translation.array() += 1e-3;  // every tube 1 mm further out
    request.joint_goal = goal;
    request.time = 0.2;
    const planning::PlanResult result = planning::plan(scene, request);
    std::printf("status %s (%s), %zu path vertices\n", planning::toString(result.status),
                result.message.c_str(), result.path.size());
    return result.status == planning::PlanStatus::InvalidInput ||
                   result.status == planning::PlanStatus::StartInvalid
               ? 1
               : 0;
  } catch (const std::exception& e) {
    std::printf("error: %s\n", e.what());
    return 1;
  }
}

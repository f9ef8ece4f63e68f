/// \file
/// Example: plan a snap-free motion through a shipped airway scene, time it, export it (JSON and
/// CSV) and validate the exported file independently.
///
/// Usage: example_plan_airway [SCENE.yaml [x y z]]   (default: the shipped synthetic bronchial
/// tree with the bronchial robot, environments/airways/bronchial_tree_bronchial.yaml, and the
/// target of its first task, (-23.546, -4.941, 170.494) mm, in a generation-2 bronchus; run from
/// the repository root). The target is in the scene's world frame and length unit. Writes
/// plan_airway.json and plan_airway.csv in the current directory (SI units, see
/// planning/trajectory.hpp).

#include <cstdio>
#include <cstdlib>
#include <exception>
#include <string>

#include "cannula/environment/scene.hpp"
#include "cannula/planning/planner.hpp"
#include "cannula/planning/trajectory.hpp"

int main(int argc, char** argv) {
  namespace cp = cannula::planning;
  const std::string path =
      argc > 1 ? argv[1] : "environments/airways/bronchial_tree_bronchial.yaml";
  try {
    const cannula::environment::Scene scene = cannula::environment::Scene::load(path);
    const double unit = scene.metresPerUnit();
    cp::PlanRequest request;
    request.start = cp::retractedConfiguration(scene.robot());
    request.target.position =
        argc > 4
            ? Eigen::Vector3d(std::atof(argv[2]), std::atof(argv[3]), std::atof(argv[4])) * unit
            : Eigen::Vector3d(-23.546e-3, -4.941e-3, 170.494e-3);
    request.time = 5.0;
    const cp::PlanResult r = cp::plan(scene, request, [](const std::string& line) {
      std::fprintf(stderr, "  %s\n", line.c_str());
    });
    if (r.status != cp::PlanStatus::Solved) {
      std::fprintf(stderr, "not solved: %s: %s\n", cp::toString(r.status), r.message.c_str());
      return 1;
    }
    cp::TrajectoryOptions options;
    options.world_from_base = scene.worldFromBase();
    cp::Trajectory t =
        cp::timeParametrize(scene.robot(), r.check, r.path, cp::JointLimits{}, options);
    t.scene = path;
    t.length_unit = scene.lengthUnit();
    t.planner = r.planner;
    cp::writeTrajectoryJson(t, "plan_airway.json");
    cp::writeTrajectoryCsv(t, "plan_airway.csv");
    std::printf(
        "solved in %.3f s: %zu vertices, %zu waypoints, %.2f s long, min clearance %.3f %s\n",
        r.total_time, r.path.size(), t.waypoints.size(), t.duration, t.min_clearance / unit,
        scene.lengthUnit().c_str());

    const cp::Trajectory back = cp::readTrajectoryJson("plan_airway.json");
    const cp::TrajectoryCheck c =
        cp::validateTrajectory(scene, back, request.validity, cp::JointLimits{});
    std::printf("plan_airway.json re-validated: %s%s%s\n", cp::toString(c.status),
                c.valid() ? "" : ": ", c.message.c_str());
    return c.valid() ? 0 : 1;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "example_plan_airway: %s\n", e.what());
    return 2;
  }
}

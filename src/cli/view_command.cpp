/// \file
/// `cannula view`: the scene, its robot and a trajectory (or one configuration) as one
/// self-contained HTML page (planning/viewer.hpp: what the page shows and the decisions behind
/// it), written atomically.

#include <algorithm>
#include <cmath>
#include <iostream>
#include <memory>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>

#include "cannula/environment/plausibility.hpp"
#include "cannula/environment/scene.hpp"
#include "cannula/error.hpp"
#include "cannula/io/atomic_file.hpp"
#include "cannula/io/file_digest.hpp"
#include "cannula/kinematics/forward_kinematics.hpp"
#include "cannula/planning/trajectory.hpp"
#include "cannula/planning/viewer.hpp"
#include "cli_util.hpp"
#include "command_support.hpp"
#include "commands.hpp"

namespace cannula::cli {

namespace {

/// What the page draws of the scene: its mesh triangles and octree leaves, or that it has none.
std::string obstaclesText(const planning::ViewPage& page) {
  if (page.triangles == 0 && page.octree_leaves == 0) return "no obstacles in the scene";
  std::string s;
  if (page.triangles > 0) s = std::to_string(page.triangles) + " triangles";
  if (page.octree_leaves > 0)
    s += (s.empty() ? "" : ", ") + std::to_string(page.octree_leaves) + " octree leaves";
  return s;
}

using json = nlohmann::json;
using kinematics::Configuration;

struct ViewArgs {
  std::string scene, trajectory, translation, rotation, out, spacing, direction;
  bool json = false;
};

int runView(const ViewArgs& a) {
  const environment::Scene scene = environment::Scene::load(a.scene);
  const kinematics::RobotModel& model = scene.robot();
  const LengthScale scale = LengthScale::of(scene.lengthUnit(), a.scene + ": length_unit");
  warn(environment::sceneWarnings(scene, scale.unit, scale.metres));
  const int n = model.tubeCount();
  planning::ViewOptions options;
  std::optional<Number> spacing;
  if (!a.spacing.empty()) {
    spacing = parsePositive(a.spacing, "--spacing");
    options.backbone_spacing = scale.toMetres(spacing->text, spacing->value);
  }
  if (!a.direction.empty()) {
    const std::vector<Number> v = parseList(a.direction, "--view-direction", 3, "coordinate");
    const Eigen::Vector3d d(v[0].value, v[1].value, v[2].value);
    if (!(d.cwiseAbs().maxCoeff() > 0.0))
      throw Error("--view-direction: expected a non-zero direction, got '" + a.direction + "'");
    options.view_direction = d;
  }
  // Refused before any work: a name that is not a page, a folder that does not exist.
  requireWritableDirectory(a.out, "--out");
  try {
    planning::requireViewPath(a.out);
  } catch (const Error& e) {
    throw Error(std::string("--out: ") + e.what());
  }
  std::vector<NamedPath> inputs = sceneInputs(a.scene, "--scene");
  inputs.push_back({a.trajectory, "--trajectory"});
  requireDistinctFiles({{a.out, "--out"}}, inputs);
  // Too many backbone points, in the user's unit before anything is computed: per state
  // (sampleBackbone's limit) and per page (the trajectory's states); the spacing suggested
  // satisfies both.
  const Number spacing_given = spacing ? *spacing
                                       : Number{fmt(scale.fromMetres(options.backbone_spacing)),
                                                scale.fromMetres(options.backbone_spacing)};
  const auto requirePoints = [&](std::size_t states) {
    requireAtMost({{[&](double l) { return planning::viewPointBound(model, 1, l); },
                    kinematics::kMaxBackboneSamples, "backbone points per state at most"},
                   {[&](double l) { return planning::viewPointBound(model, states, l); },
                    planning::kMaxViewPoints, "backbone points at most"}},
                  spacing_given, options.backbone_spacing, "--spacing", scale);
  };

  json j = {{"command", "view"}, {"scene", a.scene}, {"length_unit", scale.unit}};
  planning::ViewPage page;
  if (!a.trajectory.empty()) {
    const planning::Trajectory t = planning::readTrajectoryJson(a.trajectory);
    planning::requireTrajectoryOf(t, model, a.trajectory);
    // As validate: where the scene's files differ from those the trajectory was planned with.
    if (t.record) warn(planning::recordedFileChanges(t, io::sceneFileDigests(a.scene)));
    requirePoints(t.waypoints.size());
    options.title = a.scene + ", " + a.trajectory;
    try {
      page = planning::trajectoryView(scene, t, options);
    } catch (const Error& e) {
      // The library's messages about the trajectory say "trajectory: ...": the file's name
      // instead. Others (three.js missing, the scene's octree) are passed on as they are.
      const std::string m = e.what();
      const std::string about = "trajectory: ";
      if (m.compare(0, about.size(), about) == 0)
        throw Error(a.trajectory + ": " + m.substr(about.size()));
      throw;
    }
    j["trajectory"] = a.trajectory;
    j["duration_s"] = t.duration;
  } else {
    kinematics::Configuration q;
    q.translation = parseLengths(a.translation, "--translation", n, scale);
    q.rotation = parseAngles(a.rotation, "--rotation", n);
    j["translation"] = lengths(q.translation, scale);
    j["rotation_deg"] = degrees(q.rotation);
    requirePoints(1);
    // Turned from rest, as check does.
    kinematics::KinematicsData data(model);
    kinematics::FkResult fk;
    if (const int code = solveState(model, q, std::nullopt, scale, j, a.json, data, fk);
        code != kExitOk)
      return code;
    options.title = a.scene;
    page = planning::stateView(scene, q, data, fk.stability_margin, options);
  }
  io::writeFileAtomically(a.out, page.html);

  j["status"] = "ok";
  j["file"] = a.out;
  j["bytes"] = page.html.size();
  j["states"] = page.states;
  j["backbone_points"] = page.backbone_points;
  j["triangles"] = page.triangles;
  j["octree_leaves"] = page.octree_leaves;
  j["min_clearance"] =
      std::isfinite(page.min_clearance) ? json(scale.fromMetres(page.min_clearance)) : json();
  j["min_margin"] = page.min_margin;
  if (a.json) {
    emit(j);
  } else {
    std::cout << "wrote " << a.out << " (" << page.html.size() / 1024 << " KiB): " << page.states
              << (page.states == 1 ? " state" : " states") << ", " << obstaclesText(page)
              << "; open it in a browser\n";
  }
  return kExitOk;
}

}  // namespace

void registerViewCommand(CLI::App& app, Action& action) {
  auto args = std::make_shared<ViewArgs>();
  CLI::App* sub = app.add_subcommand(
      "view",
      "Write one self-contained HTML page (three.js inlined, opens offline) that shows the "
      "scene's airway (see-through, with a cut-away), obstacles, the tubes with their radii and "
      "colours, the target and the base frame, and a trajectory animated with play/pause and a "
      "time slider (or one configuration turned from rest to --translation/--rotation), with the "
      "point of least clearance marked and plots of clearance and stability margin over time.");
  sub->footer(exitCodesText({{kExitOk, "written"},
                             {kExitUsage, "invalid input or usage (nothing written)"},
                             {kExitOutsideLimits},
                             {kExitNotConverged, "the equilibrium solver did not converge"},
                             {kExitInternal}}));
  addSceneStateOptions(*sub, args->scene, args->trajectory, args->translation, args->rotation);
  sub->add_option("--out", args->out, "page to write (.html)")->required();
  sub->add_option("--spacing", args->spacing,
                  "largest distance between backbone points (length unit; default 1 mm)");
  sub->add_option("--view-direction", args->direction,
                  "direction the camera looks along at first (world frame; default: across the "
                  "scene's thinnest extent)");
  sub->add_flag("--json", args->json, kJsonHelp);
  sub->callback([args, &action] {
    if (args->trajectory.empty() && args->translation.empty())
      throw CLI::ValidationError("view", "give --trajectory or --translation and --rotation");
    action = [args] { return runView(*args); };
  });
}

}  // namespace cannula::cli

/// \file
/// `cannula export`: the tubes of one configuration (given, or a trajectory's at a time) as
/// closed meshes in the scene's world frame and unit (environment/tube_mesh.hpp).

#include <algorithm>
#include <iostream>
#include <memory>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>

#include "cannula/environment/plausibility.hpp"
#include "cannula/environment/scene.hpp"
#include "cannula/environment/tube_mesh.hpp"
#include "cannula/error.hpp"
#include "cannula/io/file_digest.hpp"
#include "cannula/kinematics/forward_kinematics.hpp"
#include "cannula/planning/trajectory.hpp"
#include "cli_util.hpp"
#include "command_support.hpp"
#include "commands.hpp"

namespace cannula::cli {

namespace {

using json = nlohmann::json;
using kinematics::Configuration;

struct ExportArgs {
  std::string scene, trajectory, time, translation, rotation, out, segments, spacing;
  bool json = false;
};

int runExport(const ExportArgs& a) {
  const environment::Scene scene = environment::Scene::load(a.scene);
  const kinematics::RobotModel& model = scene.robot();
  const LengthScale scale = LengthScale::of(scene.lengthUnit(), a.scene + ": length_unit");
  warn(environment::sceneWarnings(scene, scale.unit, scale.metres));
  const int n = model.tubeCount();
  environment::TubeMeshOptions options;
  if (!a.segments.empty()) options.segments = parseInteger(a.segments, "--segments", 3, 1024);
  std::optional<Number> spacing;
  if (!a.spacing.empty()) {
    spacing = parsePositive(a.spacing, "--spacing");
    options.max_spacing = scale.toMetres(spacing->text, spacing->value);
  }
  // Refused before any work: an extension no exporter writes, a folder that does not exist.
  environment::requireTubeMeshPath(a.out);
  requireWritableDirectory(a.out, "--out");
  std::vector<NamedPath> inputs = sceneInputs(a.scene, "--scene");
  inputs.push_back({a.trajectory, "--trajectory"});
  requireDistinctFiles({{a.out, "--out"}}, inputs);

  json j = {{"command", "export"}, {"scene", a.scene}, {"length_unit", scale.unit}};
  Configuration q;
  std::optional<kinematics::TubeVector> psi;  // from the trajectory; nullopt: turned from rest
  kinematics::KinematicsData data(model);
  if (!a.trajectory.empty()) {
    const planning::Trajectory t = planning::readTrajectoryJson(a.trajectory);
    planning::requireTrajectoryOf(t, model, a.trajectory);
    // As validate: where the scene's files differ from those the trajectory was planned with.
    if (t.record) warn(planning::recordedFileChanges(t, io::sceneFileDigests(a.scene)));
    // Default: the trajectory's end, the robot deployed (a planned trajectory starts fully
    // retracted, where no tube is out of the base and there is no surface to write).
    double time = t.duration;
    if (!a.time.empty()) {
      const Number tn = parseFinite(a.time, "--time", "");
      if (tn.value < 0.0 || tn.value > t.duration)
        throw Error("--time: expected a time from 0 to the trajectory's duration " +
                    fmt(t.duration) + " s, got '" + tn.text + "'");
      time = tn.value;
    }
    const planning::TrajectoryState state = planning::trajectoryStateAt(t, time);
    q = state.q;
    psi = state.psi;
    j["trajectory"] = a.trajectory;
    j["time_s"] = time;
  } else {
    q.translation = parseLengths(a.translation, "--translation", n, scale);
    q.rotation = parseAngles(a.rotation, "--rotation", n);
  }
  j["translation"] = lengths(q.translation, scale);
  j["rotation_deg"] = degrees(q.rotation);
  // A trajectory's state from its psi; a given configuration turned from rest, as check does.
  kinematics::FkResult fk;
  if (const int code = solveState(model, q, psi, scale, j, a.json, data, fk); code != kExitOk)
    return code;
  // Refused in the user's unit before the mesh is made (the default spacing too: --segments
  // multiplies the count).
  const Number spacing_given = spacing ? *spacing
                                       : Number{fmt(scale.fromMetres(options.max_spacing)),
                                                scale.fromMetres(options.max_spacing)};
  requireAtMost({{[&](double l) { return kinematics::backboneSampleCount(model, data, l); },
                  kinematics::kMaxBackboneSamples, "rings"},
                 {[&](double l) {
                    environment::TubeMeshOptions o = options;
                    o.max_spacing = l;
                    return environment::tubeMeshVertexCount(model, data, o);
                  },
                  environment::kMaxTubeMeshVertices, "mesh vertices"}},
                spacing_given, options.max_spacing, "--spacing", scale);
  const std::vector<environment::TubeSurface> surfaces =
      environment::tubeSurfaces(model, data, q, scene.worldFromBase(), options);
  // Nothing to draw is the configuration's doing, not the output file's: said in its terms.
  if (surfaces.empty()) {
    if (!a.trajectory.empty() && a.time.empty())
      throw Error(a.trajectory + ": no tube is out of the base at the trajectory's end (t = " +
                  fmt(j["time_s"].get<double>()) +
                  " s, the default --time): there is no surface to write; give a --time at "
                  "which a tube is out");
    if (!a.trajectory.empty())
      throw Error("--time " + fmt(j["time_s"].get<double>()) +
                  " s: no tube is out of the base at this time of the trajectory (the robot is "
                  "retracted): there is no surface to write; give another --time (default: the "
                  "trajectory's end)");
    throw Error(
        "--translation: every tube is retracted behind the base: there is no surface to "
        "write");
  }
  environment::writeTubeMeshes(surfaces, a.out, scene.metresPerUnit());

  j["status"] = "ok";
  j["file"] = a.out;
  json tubes = json::array();
  for (const environment::TubeSurface& s : surfaces)
    tubes.push_back({{"tube", s.tube + 1},
                     {"name", s.name},
                     {"vertices", s.mesh.vertices.size()},
                     {"triangles", s.mesh.triangles.size()}});
  j["tubes"] = tubes;
  j["psi_deg"] = degrees(fk.psi);
  if (a.json) {
    emit(j);
  } else {
    std::cout << "wrote " << a.out << ": " << surfaces.size() << " tube"
              << (surfaces.size() == 1 ? "" : "s") << " (";
    for (std::size_t k = 0; k < surfaces.size(); ++k)
      std::cout << (k ? ", " : "") << surfaces[k].name << " " << surfaces[k].mesh.triangles.size()
                << " triangles";
    std::cout << ") in the scene's world frame, " << scale.unit << '\n';
  }
  return kExitOk;
}

}  // namespace

void registerExportCommand(CLI::App& app, Action& action) {
  auto args = std::make_shared<ExportArgs>();
  CLI::App* sub = app.add_subcommand(
      "export",
      "Write the tubes of a configuration (turned from rest to --translation/--rotation, or a "
      "trajectory's at --time) as closed triangle meshes, one per tube with its outer radius, in "
      "the scene's world frame and length unit, through assimp: .stl (binary, one solid), .ply "
      "(colour per vertex), .obj (a group per tube) or .glb (glTF 2, a node and a coloured "
      "material per tube). They open in 3D Slicer, ParaView, MeshLab or Blender beside the "
      "airway.");
  sub->footer(exitCodesText({{kExitOk, "written"},
                             {kExitUsage, "invalid input or usage (nothing written)"},
                             {kExitOutsideLimits},
                             {kExitNotConverged, "the equilibrium solver did not converge"},
                             {kExitInternal}}));
  CLI::Option* trajectory =
      addSceneStateOptions(*sub, args->scene, args->trajectory, args->translation, args->rotation);
  sub->add_option("--time", args->time,
                  "time along the trajectory (s; default: its end, the robot deployed)")
      ->needs(trajectory);
  sub->add_option("--out", args->out, "mesh file to write: .stl, .ply, .obj or .glb")->required();
  sub->add_option("--segments", args->segments,
                  "vertices around each ring (3 to 1024; default 32)");
  sub->add_option("--spacing", args->spacing,
                  "largest distance between rings along the backbone (length unit; default 1 mm)");
  sub->add_flag("--json", args->json, "print one JSON object on stdout instead of text");
  sub->callback([args, &action] {
    if (args->trajectory.empty() && args->translation.empty())
      throw CLI::ValidationError("export",
                                 "give --trajectory [--time] or --translation and --rotation");
    action = [args] { return runExport(*args); };
  });
}

}  // namespace cannula::cli

/// \file
/// `cannula view`: the scene, its robot and a trajectory (or one configuration) as one
/// self-contained HTML page (view_page.hpp): the airway see-through with a cut-away, obstacles,
/// the tubes with their radii and colours, the target, the base frame, the point of least
/// clearance at each state, and plots of clearance and stability margin over time.
///
/// Decisions: the states shown are the trajectory's waypoints (the page shows, at time t, the
/// last waypoint at or before t; the waypoints are the states the planner checked, dense enough
/// to look continuous), each recomputed from its q and psi (forward kinematics warm-started at
/// psi, as validate does), its clearance and closest points from the scene's own SceneChecker at
/// the capsule length the trajectory was planned with. Lengths in the page are in the scene's
/// unit and its world frame.

#include <algorithm>
#include <cctype>
#include <cmath>
#include <iostream>
#include <memory>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>

#include "cannula/constants.hpp"
#include "cannula/environment/plausibility.hpp"
#include "cannula/environment/scene.hpp"
#include "cannula/environment/tube_mesh.hpp"
#include "cannula/error.hpp"
#include "cannula/io/atomic_file.hpp"
#include "cannula/kinematics/forward_kinematics.hpp"
#include "cannula/planning/trajectory.hpp"
#include "cli_util.hpp"
#include "command_support.hpp"
#include "commands.hpp"
#include "view_page.hpp"

namespace cannula::cli {

namespace {

using json = nlohmann::json;
using kinematics::Configuration;

/// The most backbone points a page holds over all its states (about 50 MB of page).
constexpr double kMaxViewPoints = 3e6;
/// The most octree leaves a page draws.
constexpr std::size_t kMaxViewLeaves = 2000000;

struct ViewArgs {
  std::string scene, trajectory, translation, rotation, out, spacing, direction;
  bool json = false;
};

/// The states of the page, in the scene's unit (view_page.hpp's "states").
struct ViewStates {
  std::vector<double> times;
  std::vector<std::uint32_t> offsets{0};
  std::vector<float> points, clearance, margin, closest_robot, closest_obstacle;
  std::vector<std::uint32_t> ends;
};

void push(std::vector<float>& out, const Eigen::Vector3d& p, double metres_per_unit) {
  for (int k = 0; k < 3; ++k) out.push_back(static_cast<float>(p[k] / metres_per_unit));
}

json matrix(const Eigen::Isometry3d& pose, double metres_per_unit) {
  json rows = json::array();
  for (int r = 0; r < 4; ++r) {
    json row = json::array();
    for (int c = 0; c < 4; ++c)
      row.push_back(c == 3 && r < 3 ? pose(r, c) / metres_per_unit : pose(r, c));
    rows.push_back(row);
  }
  return rows;
}

/// Appends the state whose shape is in `data` (after forwardKinematics at q).
void addState(const environment::Scene& scene, const Configuration& q,
              kinematics::KinematicsData& data, double margin, double time, double spacing,
              environment::SceneChecker& checker, ViewStates& s) {
  const kinematics::RobotModel& model = scene.robot();
  const double u = scene.metresPerUnit();
  const std::vector<kinematics::BackbonePoint> frames =
      kinematics::sampleBackbone(model, data, spacing);
  if (static_cast<double>(s.points.size() / 3 + frames.size()) > kMaxViewPoints)
    throw Error("view: the states hold more than " + fmt(kMaxViewPoints) +
                " backbone points; give a larger --spacing");
  for (const kinematics::BackbonePoint& f : frames)
    push(s.points, scene.worldFromBase() * f.frame.translation(), u);
  s.offsets.push_back(static_cast<std::uint32_t>(s.points.size() / 3));
  for (int i = 0; i < model.tubeCount(); ++i) {
    const double end = q.translation[i] + model.tube(i).length;  // distal end's arc length
    std::uint32_t n = 0;
    if (end > 0.0)
      for (const kinematics::BackbonePoint& f : frames) n += f.s <= end + 1e-12 ? 1 : 0;
    s.ends.push_back(n);
  }
  const environment::SceneCheck c = checker.check(data);
  s.times.push_back(time);
  s.clearance.push_back(static_cast<float>(c.contact.clearance / u));
  s.margin.push_back(static_cast<float>(margin));
  push(s.closest_robot, c.contact.point_on_robot, u);
  push(s.closest_obstacle, c.contact.point_on_obstacle, u);
}

/// The scene's meshes and octrees (view_page.hpp's "meshes", "octrees"); counts their
/// triangles and leaves.
void environmentJson(const environment::Scene& scene, json& meshes_out, json& octrees_out,
                     std::size_t& triangles, std::size_t& leaves) {
  const double u = scene.metresPerUnit();
  triangles = 0;
  leaves = 0;
  for (std::size_t k = 0; k < scene.walls().size(); ++k) {
    const environment::TriangleMesh& m = scene.walls()[k].mesh();
    std::vector<float> positions;
    positions.reserve(3 * m.vertices.size());
    for (const Eigen::Vector3d& v : m.vertices) push(positions, v, u);
    std::vector<std::uint32_t> indices;
    indices.reserve(3 * m.triangles.size());
    for (const std::array<int, 3>& t : m.triangles)
      for (int j : t) indices.push_back(static_cast<std::uint32_t>(j));
    triangles += m.triangles.size();
    meshes_out.push_back(
        {{"name", scene.walls()[k].name()},
         {"role", scene.roles()[k] == environment::Role::Lumen ? "lumen" : "obstacle"},
         {"triangles", m.triangles.size()},
         {"positions", base64Floats(positions)},
         {"indices", base64Indices(indices)}});
  }
  for (const environment::OctreeObstacle& o : scene.octrees()) {
    std::vector<float> centres, sizes;
    for (const environment::OctreeObstacle::Leaf& leaf : o.occupiedLeaves(kMaxViewLeaves)) {
      push(centres, leaf.centre, u);
      sizes.push_back(static_cast<float>(leaf.size / u));
    }
    leaves += sizes.size();
    octrees_out.push_back({{"name", o.name()},
                           {"world_from_tree", matrix(o.worldFromTree(), u)},
                           {"centres", base64Floats(centres)},
                           {"sizes", base64Floats(sizes)}});
  }
}

/// Throws cannula::Error naming the option unless `path` ends in .html or .htm (any case).
void requireHtmlPath(const std::string& path) {
  std::string lower = path;
  for (char& c : lower) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  const auto ends = [&lower](const std::string& e) {
    return lower.size() > e.size() && lower.compare(lower.size() - e.size(), e.size(), e) == 0;
  };
  if (!ends(".html") && !ends(".htm"))
    throw Error("--out: expected a page ending in .html, got '" + path + "'");
}

int runView(const ViewArgs& a) {
  const environment::Scene scene = environment::Scene::load(a.scene);
  const kinematics::RobotModel& model = scene.robot();
  const LengthScale scale = LengthScale::of(scene.lengthUnit(), a.scene + ": length_unit");
  warn(environment::sceneWarnings(scene, scale.unit, scale.metres));
  const int n = model.tubeCount();
  double spacing = 1e-3;
  if (!a.spacing.empty()) {
    const Number given = parsePositive(a.spacing, "--spacing");
    spacing = scale.toMetres(given.text, given.value);
  }
  json direction = nullptr;
  if (!a.direction.empty()) {
    const std::vector<Number> v = parseList(a.direction, "--view-direction", 3, "coordinate");
    const Eigen::Vector3d d(v[0].value, v[1].value, v[2].value);
    if (!(d.cwiseAbs().maxCoeff() > 0.0))
      throw Error("--view-direction: expected a non-zero direction, got '" + a.direction + "'");
    direction = {d.x(), d.y(), d.z()};
  }
  // Refused before any work: a name that is not a page, a folder that does not exist.
  requireHtmlPath(a.out);
  requireWritableDirectory(a.out, "--out");

  json j = {{"command", "view"}, {"scene", a.scene}, {"length_unit", scale.unit}};
  planning::ValidityOptions validity;
  std::optional<planning::TipTarget> target;
  ViewStates states;
  kinematics::KinematicsData data(model);
  if (!a.trajectory.empty()) {
    const planning::Trajectory t = planning::readTrajectoryJson(a.trajectory);
    requireSceneRobot(t, model, a.trajectory);
    if (t.record) {
      validity = t.record->validity;
      target = t.record->target;
    }
    environment::SceneChecker checker(scene, validity.max_capsule_length);
    for (std::size_t k = 0; k < t.waypoints.size(); ++k) {
      const planning::Waypoint& w = t.waypoints[k];
      data.psi = w.psi;
      data.has_solution = true;
      const kinematics::FkResult fk = kinematics::forwardKinematics(model, data, w.q);
      if (fk.status != kinematics::FkStatus::Ok) {
        j["waypoint"] = k;
        return reportNotConverged(j,
                                  a.trajectory + ": waypoint " + std::to_string(k) +
                                      ": the equilibrium does not converge from its psi (" +
                                      fk.message + "); validate tells what is wrong with it",
                                  a.json);
      }
      addState(scene, w.q, data, fk.stability_margin, w.time, spacing, checker, states);
    }
    j["trajectory"] = a.trajectory;
    j["duration_s"] = t.duration;
  } else {
    Configuration q;
    q.translation = parseLengths(a.translation, "--translation", n, scale);
    q.rotation = parseAngles(a.rotation, "--rotation", n);
    j["translation"] = lengths(q.translation, scale);
    j["rotation_deg"] = degrees(q.rotation);
    kinematics::FkResult fk;
    if (const int code = solveState(model, q, std::nullopt, scale, j, a.json, data, fk);
        code != kExitOk)
      return code;
    environment::SceneChecker checker(scene, validity.max_capsule_length);
    addState(scene, q, data, fk.stability_margin, 0.0, spacing, checker, states);
  }

  const double u = scene.metresPerUnit();
  json tubes = json::array();
  double length = 0.0;
  for (int i = 0; i < n; ++i) {
    const kinematics::Tube& tube = model.tube(i);
    const std::array<float, 3> c = environment::tubeColour(i);
    tubes.push_back(
        {{"name", tube.spec.name.empty() ? "tube" + std::to_string(i + 1) : tube.spec.name},
         {"radius", 0.5 * tube.spec.outer_diameter / u},
         {"colour", {c[0], c[1], c[2]}}});
    length = std::max(length, tube.length / u);
  }
  json meshes = json::array(), octrees = json::array();
  std::size_t triangles = 0, leaves = 0;
  environmentJson(scene, meshes, octrees, triangles, leaves);
  json target_json = nullptr;
  if (target) {
    const Eigen::Vector3d p = target->position / u;
    target_json = {{"position", {p.x(), p.y(), p.z()}}, {"tolerance", target->tolerance / u}};
    if (target->direction) {
      const Eigen::Vector3d d = target->direction->normalized();
      target_json["direction"] = {d.x(), d.y(), d.z()};
      target_json["angular_tolerance_deg"] = target->angular_tolerance * 180.0 / kPi;
    } else {
      target_json["direction"] = nullptr;
    }
  }
  const std::size_t count = states.times.size();
  const json page_data = {
      {"format", "cannula-view"},
      {"version", 1},
      {"title", a.trajectory.empty() ? a.scene : a.scene + ", " + a.trajectory},
      {"length_unit", scale.unit},
      {"world_from_base", matrix(scene.worldFromBase(), u)},
      {"camera_direction", direction},
      {"robot", {{"name", model.name()}, {"length", length}, {"tubes", tubes}}},
      {"meshes", meshes},
      {"octrees", octrees},
      {"target", target_json},
      {"limits", {{"clearance", validity.clearance / u}, {"min_margin", validity.min_margin}}},
      {"states",
       {{"count", count},
        {"times", base64Doubles(states.times)},
        {"offsets", base64Indices(states.offsets)},
        {"points", base64Floats(states.points)},
        {"ends", base64Indices(states.ends)},
        {"clearance", base64Floats(states.clearance)},
        {"margin", base64Floats(states.margin)},
        {"closest_robot", base64Floats(states.closest_robot)},
        {"closest_obstacle", base64Floats(states.closest_obstacle)}}}};
  const std::string page = viewerPage(page_data);
  io::writeFileAtomically(a.out, page);

  double min_clearance = INFINITY, min_margin = INFINITY;
  for (std::size_t k = 0; k < count; ++k) {
    min_clearance = std::min(min_clearance, static_cast<double>(states.clearance[k]));
    min_margin = std::min(min_margin, static_cast<double>(states.margin[k]));
  }
  j["status"] = "ok";
  j["file"] = a.out;
  j["bytes"] = page.size();
  j["states"] = count;
  j["backbone_points"] = states.points.size() / 3;
  j["triangles"] = triangles;
  j["octree_leaves"] = leaves;
  j["min_clearance"] = std::isfinite(min_clearance) ? json(min_clearance) : json(nullptr);
  j["min_margin"] = min_margin;
  if (a.json) {
    emit(j);
  } else {
    std::cout << "wrote " << a.out << " (" << page.size() / 1024 << " KiB): " << count
              << (count == 1 ? " state" : " states") << ", " << triangles
              << " triangles; open it in a browser\n";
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
  sub->add_option("--scene", args->scene, "scene file (YAML)")->required();
  auto* trajectory = sub->add_option("--trajectory", args->trajectory,
                                     "trajectory file (JSON, from cannula plan)");
  auto* translation = sub->add_option("--translation", args->translation,
                                      "translations, one per tube (the scene's length unit)")
                          ->excludes(trajectory);
  sub->add_option("--rotation", args->rotation, "rotations, one per tube (deg)")
      ->needs(translation)
      ->excludes(trajectory);
  translation->needs(sub->get_option("--rotation"));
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

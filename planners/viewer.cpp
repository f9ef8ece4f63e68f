/// \file
/// The pages of a trajectory or one state (viewer.hpp): the data the page draws, in the scene's
/// unit (view_page.hpp's layout), and the page around it (view_page.cpp, generated).

#include "cannula/planning/viewer.hpp"

#include <algorithm>
#include <array>
#include <cctype>
#include <cmath>
#include <filesystem>
#include <limits>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "cannula/constants.hpp"
#include "cannula/environment/tube_mesh.hpp"
#include "cannula/error.hpp"
#include "view_page.hpp"

namespace cannula::planning {

namespace {

using json = nlohmann::json;

/// The most octree leaves a page draws.
constexpr std::size_t kMaxViewLeaves = 2000000;
/// m: backbone samples closer than this to the previous one are one point of the page (a tube
/// ending where another does leaves two samples that round together), and a distal end at
/// most this far out of the base is still inside it.
constexpr double kSamePoint = 1e-9;

/// The states of a page, in the scene's unit (view_page.hpp's "states").
struct ViewStates {
  std::vector<double> times;
  std::vector<std::uint32_t> offsets{0};
  std::vector<float> points, clearance, margin, closest_robot, closest_obstacle;
  std::vector<std::uint32_t> ends;
  double min_clearance = std::numeric_limits<double>::infinity();
  double min_margin = std::numeric_limits<double>::infinity();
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

void requireOptions(const ViewOptions& o) {
  if (!(o.backbone_spacing > 0.0) || !std::isfinite(o.backbone_spacing))
    throw Error("view options: backbone_spacing: expected a positive length (m), got " +
                cannula::numberText(o.backbone_spacing));
  if (o.view_direction && !(o.view_direction->allFinite() && o.view_direction->norm() > 0.0))
    throw Error("view options: view_direction: expected a finite non-zero direction");
}

void requirePointBound(const kinematics::RobotModel& model, std::size_t states, double spacing) {
  // One state's samples first (sampleBackbone's own limit), then the page's.
  const double one = viewPointBound(model, 1, spacing);
  if (!(one <= kinematics::kMaxBackboneSamples))
    throw Error("view options: backbone_spacing " + cannula::numberText(spacing) + " m: up to " +
                std::to_string(static_cast<long long>(one)) +
                " backbone points per state, more than " +
                std::to_string(static_cast<long long>(kinematics::kMaxBackboneSamples)));
  const double bound = viewPointBound(model, states, spacing);
  if (!(bound <= kMaxViewPoints))
    throw Error("view options: backbone_spacing " + cannula::numberText(spacing) +
                " m: " + std::to_string(states) + " states of up to " +
                std::to_string(static_cast<long long>(bound / static_cast<double>(states))) +
                " backbone points each, more than " +
                std::to_string(static_cast<long long>(kMaxViewPoints)) + " in all");
}

/// Appends the state whose shape is on `data` (after forwardKinematics at q).
void addState(const environment::Scene& scene, const kinematics::Configuration& q,
              const kinematics::KinematicsData& data, double margin, double time, double spacing,
              environment::SceneChecker& checker, ViewStates& s) {
  const kinematics::RobotModel& model = scene.robot();
  const double u = scene.metresPerUnit();
  std::vector<kinematics::BackbonePoint> frames;
  for (kinematics::BackbonePoint& f : kinematics::sampleBackbone(model, data, spacing)) {
    if (!frames.empty() && f.s - frames.back().s <= kSamePoint) continue;
    frames.push_back(std::move(f));
  }
  for (const kinematics::BackbonePoint& f : frames)
    push(s.points, scene.worldFromBase() * f.frame.translation(), u);
  s.offsets.push_back(static_cast<std::uint32_t>(s.points.size() / 3));
  for (int i = 0; i < model.tubeCount(); ++i) {
    const double end = q.translation[i] + model.tube(i).length;  // distal end's arc length
    std::uint32_t n = 0;
    if (end > kSamePoint)
      for (const kinematics::BackbonePoint& f : frames) n += f.s <= end + kSamePoint ? 1 : 0;
    s.ends.push_back(n);
  }
  const environment::SceneCheck c = checker.check(data);
  s.times.push_back(time);
  s.clearance.push_back(static_cast<float>(c.contact.clearance / u));
  s.margin.push_back(static_cast<float>(margin));
  push(s.closest_robot, c.contact.point_on_robot, u);
  push(s.closest_obstacle, c.contact.point_on_obstacle, u);
  s.min_clearance = std::min(s.min_clearance, c.contact.clearance);
  s.min_margin = std::min(s.min_margin, margin);
}

/// The page of `states` with the target of `record` (if any).
ViewPage page(const environment::Scene& scene, const ViewStates& states,
              const std::optional<PlanRecord>& record, const ViewOptions& options) {
  const kinematics::RobotModel& model = scene.robot();
  const double u = scene.metresPerUnit();
  ViewPage out;
  json tubes = json::array();
  double length = 0.0;
  for (int i = 0; i < model.tubeCount(); ++i) {
    const kinematics::Tube& tube = model.tube(i);
    const std::array<float, 3> c = environment::tubeColour(i);
    tubes.push_back(
        {{"name", tube.spec.name.empty() ? "tube" + std::to_string(i + 1) : tube.spec.name},
         {"radius", 0.5 * tube.spec.outer_diameter / u},
         {"colour", {c[0], c[1], c[2]}}});
    length = std::max(length, tube.length / u);
  }
  json meshes = json::array(), octrees = json::array();
  for (std::size_t k = 0; k < scene.walls().size(); ++k) {
    const environment::TriangleMesh& m = scene.walls()[k].mesh();
    std::vector<float> positions;
    positions.reserve(3 * m.vertices.size());
    for (const Eigen::Vector3d& v : m.vertices) push(positions, v, u);
    std::vector<std::uint32_t> indices;
    indices.reserve(3 * m.triangles.size());
    for (const std::array<int, 3>& t : m.triangles)
      for (int j : t) indices.push_back(static_cast<std::uint32_t>(j));
    out.triangles += m.triangles.size();
    meshes.push_back({{"name", scene.walls()[k].name()},
                      {"role", scene.roles()[k] == environment::Role::Lumen ? "lumen" : "obstacle"},
                      {"triangles", m.triangles.size()},
                      {"positions", detail::base64Floats(positions)},
                      {"indices", detail::base64Indices(indices)}});
  }
  for (const environment::OctreeObstacle& o : scene.octrees()) {
    std::vector<float> centres, sizes;
    for (const environment::OctreeObstacle::Leaf& leaf :
         o.occupiedLeaves(kMaxViewLeaves - out.octree_leaves)) {
      push(centres, leaf.centre, u);
      sizes.push_back(static_cast<float>(leaf.size / u));
    }
    out.octree_leaves += sizes.size();
    octrees.push_back({{"name", o.name()},
                       {"world_from_tree", matrix(o.worldFromTree(), u)},
                       {"centres", detail::base64Floats(centres)},
                       {"sizes", detail::base64Floats(sizes)}});
  }
  json target = nullptr;
  ValidityOptions validity;
  if (record) {
    validity = record->validity;
    const Eigen::Vector3d p = record->target.position / u;
    target = {{"position", {p.x(), p.y(), p.z()}}, {"tolerance", record->target.tolerance / u}};
    if (record->target.direction) {
      const Eigen::Vector3d d = record->target.direction->normalized();
      target["direction"] = {d.x(), d.y(), d.z()};
      target["angular_tolerance_deg"] = record->target.angular_tolerance * 180.0 / kPi;
    } else {
      target["direction"] = nullptr;
    }
  }
  json direction = nullptr;
  if (options.view_direction) {
    // Scaled before normalising: a direction of huge entries (1e308) would overflow to (0, 0, 0).
    const Eigen::Vector3d& v = *options.view_direction;
    const Eigen::Vector3d d = (v / v.cwiseAbs().maxCoeff()).normalized();
    direction = {d.x(), d.y(), d.z()};
  }
  const json data = {
      {"format", "cannula-view"},
      {"version", 1},
      {"title", options.title},
      {"length_unit", scene.lengthUnit()},
      {"world_from_base", matrix(scene.worldFromBase(), u)},
      {"camera_direction", direction},
      {"robot", {{"name", model.name()}, {"length", length}, {"tubes", tubes}}},
      {"meshes", meshes},
      {"octrees", octrees},
      {"target", target},
      {"limits", {{"clearance", validity.clearance / u}, {"min_margin", validity.min_margin}}},
      {"states",
       {{"count", states.times.size()},
        {"times", detail::base64Doubles(states.times)},
        {"offsets", detail::base64Indices(states.offsets)},
        {"points", detail::base64Floats(states.points)},
        {"ends", detail::base64Indices(states.ends)},
        {"clearance", detail::base64Floats(states.clearance)},
        {"margin", detail::base64Floats(states.margin)},
        {"closest_robot", detail::base64Floats(states.closest_robot)},
        {"closest_obstacle", detail::base64Floats(states.closest_obstacle)}}}};
  out.html = detail::viewerPage(data);
  out.states = states.times.size();
  out.backbone_points = states.points.size() / 3;
  out.min_clearance = states.min_clearance;
  out.min_margin = states.min_margin;
  return out;
}

}  // namespace

void requireViewPath(const std::string& path) {
  std::string lower = path;
  for (char& c : lower) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  const auto ends = [&lower](const std::string& e) {
    return lower.size() > e.size() && lower.compare(lower.size() - e.size(), e.size(), e) == 0;
  };
  const std::string name = std::filesystem::path(lower).filename().string();
  if (name == ".html" || name == ".htm")
    throw Error(path + ": expected a page name before the extension (such as view.html)");
  if (!ends(".html") && !ends(".htm"))
    throw Error(path + ": expected a page name ending in .html or .htm");
  const std::filesystem::path folder = std::filesystem::path(path).parent_path();
  std::error_code ec;
  if (!folder.empty() && !std::filesystem::is_directory(folder, ec))
    throw Error(path + ": no such folder: " + folder.string());
}

double viewPointBound(const kinematics::RobotModel& model, std::size_t states, double spacing) {
  if (!(spacing > 0.0) || !std::isfinite(spacing))
    throw Error("view options: backbone_spacing: expected a positive length (m), got " +
                cannula::numberText(spacing));
  double longest = 0.0;
  for (int i = 0; i < model.tubeCount(); ++i) longest = std::max(longest, model.tube(i).length);
  return static_cast<double>(states) * (longest / spacing + 2.0);
}

ViewPage trajectoryView(const environment::Scene& scene, const Trajectory& t,
                        const ViewOptions& options) {
  const kinematics::RobotModel& model = scene.robot();
  requireOptions(options);
  requireTrajectoryOf(t, model, "trajectory");
  if (t.waypoints.empty()) throw Error("trajectory: no waypoint to show");
  requirePointBound(model, t.waypoints.size(), options.backbone_spacing);
  const ValidityOptions validity = t.record ? t.record->validity : ValidityOptions{};
  environment::SceneChecker checker(scene, validity.max_capsule_length);
  kinematics::KinematicsData data(model);
  ViewStates states;
  for (std::size_t k = 0; k < t.waypoints.size(); ++k) {
    const Waypoint& w = t.waypoints[k];
    model.requireConfiguration(w.q, ("trajectory: waypoint " + std::to_string(k)).c_str());
    if (w.psi.size() != model.tubeCount() || !w.psi.allFinite())
      throw Error("trajectory: waypoint " + std::to_string(k) + ": expected " +
                  std::to_string(model.tubeCount()) +
                  " finite equilibrium angles psi; validate tells what is wrong with the file");
    data.psi = w.psi;
    data.has_solution = true;
    const kinematics::FkResult fk = kinematics::forwardKinematics(model, data, w.q);
    if (fk.status != kinematics::FkStatus::Ok)
      throw Error("trajectory: waypoint " + std::to_string(k) + ": expected a converged " +
                  "equilibrium from its psi, got " + kinematics::toString(fk.status) + " (" +
                  fk.message + "); validate tells what is wrong with the file");
    addState(scene, w.q, data, fk.stability_margin, w.time, options.backbone_spacing, checker,
             states);
  }
  return page(scene, states, t.record, options);
}

ViewPage stateView(const environment::Scene& scene, const kinematics::Configuration& q,
                   const kinematics::KinematicsData& data, double stability_margin,
                   const ViewOptions& options) {
  const kinematics::RobotModel& model = scene.robot();
  requireOptions(options);
  model.requireConfiguration(q, "view configuration");
  requirePointBound(model, 1, options.backbone_spacing);
  environment::SceneChecker checker(scene, ValidityOptions{}.max_capsule_length);
  ViewStates states;
  addState(scene, q, data, stability_margin, 0.0, options.backbone_spacing, checker, states);
  return page(scene, states, std::nullopt, options);
}

}  // namespace cannula::planning

#pragma once
/// \file
/// Pages that show a scene, its robot and a trajectory (or one state) in a browser: one
/// self-contained HTML file that opens offline (three.js and its OrbitControls from Debian's
/// libjs-three inlined, the data in the page), what `cannula view` writes and Python's
/// `cannula.write_view`. The page shows the scene's lumen meshes see-through with a cut-away
/// plane, its obstacle meshes and octree voxels, each tube as a surface of its outer radius in
/// environment::tubeColour, the target and its tolerance (from the trajectory's record), the base
/// frame, the trajectory with play/pause and a time slider, the point of least clearance at each
/// state, and plots of clearance and stability margin over time with the planning limits. Its
/// scripting interface (window.cannulaView) is described at the top of planners/viewer.html.
///
/// Decisions: the states shown are the trajectory's waypoints (at time t the page shows the last
/// waypoint at or before t: the waypoints are the states the planner checked, dense enough to
/// look continuous), each recomputed here from its q and psi (forward kinematics warm-started at
/// psi, as validateTrajectory does) and checked against the scene by a SceneChecker at the
/// capsule length the trajectory was planned with (its record; else ValidityOptions' default).
///
/// Units and frames: arguments in SI; the page's lengths are in the scene's length unit, in its
/// world frame (what the user sees and reads).

#include <Eigen/Core>
#include <cstddef>
#include <optional>
#include <string>

#include "cannula/environment/scene.hpp"
#include "cannula/kinematics/forward_kinematics.hpp"
#include "cannula/planning/trajectory.hpp"

namespace cannula::planning {

struct ViewOptions {
  /// m, > 0: the largest distance between the backbone points of a state (the page rebuilds
  /// each tube's surface from them).
  double backbone_spacing = 1e-3;
  /// World frame, non-zero: the direction the camera looks along at first; nullopt: across the
  /// scene's thinnest extent (a bronchial tree's front view).
  std::optional<Eigen::Vector3d> view_direction;
  /// Shown in the page's title (e.g. the scene and trajectory files).
  std::string title;
};

/// A page and what is in it.
struct ViewPage {
  std::string html;
  std::size_t states = 0;           ///< 1 for one state
  std::size_t backbone_points = 0;  ///< over all states
  std::size_t triangles = 0;        ///< of the scene's meshes
  std::size_t octree_leaves = 0;    ///< occupied leaves drawn
  double min_clearance = 0.0;       ///< m, over the states; +infinity without obstacles
  double min_margin = 1.0;          ///< over the states
};

/// The most backbone points a page holds over all its states (about 50 MB of page).
inline constexpr double kMaxViewPoints = 3e6;

/// The backbone points a page of `states` states of `model` at `spacing` (m) holds at most, to
/// within one point per backbone piece, before anything is computed: states * (longest tube /
/// spacing + 2) (sampleBackbone adds the pieces' boundaries). Throws cannula::Error when spacing
/// is not positive and finite.
double viewPointBound(const kinematics::RobotModel& model, std::size_t states, double spacing);

/// Throws cannula::Error naming `path` unless it ends in .html or .htm (any case) and its folder
/// exists: what a page is written to (checked before any work).
void requireViewPath(const std::string& path);

/// The page of trajectory `t` in `scene`. Throws cannula::Error naming the problem when t is not
/// of the scene's robot (its name and joints), has no waypoint, a waypoint's equilibrium does not
/// converge from its psi, options are out of range, the page would hold more than
/// kMaxViewPoints backbone points in all or kinematics::kMaxBackboneSamples in one state (before
/// computing them), or three.js is not found
/// (threeJsDirectory(); the message says what to install).
ViewPage trajectoryView(const environment::Scene& scene, const Trajectory& t,
                        const ViewOptions& options = {});

/// The page of one state: the shape on `data` (after forwardKinematics at `q`, e.g.
/// kinematics::forwardKinematicsFromRest) with its `stability_margin`. Throws as trajectoryView
/// and when no shape has been computed on data.
ViewPage stateView(const environment::Scene& scene, const kinematics::Configuration& q,
                   const kinematics::KinematicsData& data, double stability_margin,
                   const ViewOptions& options = {});

/// The folder the pages' three.js comes from: $CANNULA_THREE_JS_DIR when set, else the one
/// cannula was configured with (CMake's CANNULA_THREE_JS_DIR, default Debian's
/// /usr/share/javascript/three), holding three.min.js and examples/js/controls/OrbitControls.js.
std::string threeJsDirectory();

}  // namespace cannula::planning

#pragma once
/// \file
/// The robot's tubes as closed triangle meshes, and their export through assimp's exporters
/// (STL, PLY, OBJ, glTF binary), so that a configuration opens in 3D Slicer, ParaView, MeshLab or
/// Blender beside the anatomy.
///
/// Each tube that has come out of the base (distal end at arc length e_i > 0) is the solid swept
/// by a disc of its outer radius along the backbone from s = 0 to e_i: a ring of `segments`
/// vertices at every backbone frame (kinematics::sampleBackbone, which includes every piece
/// boundary and hence every distal end), consecutive rings joined by quads split in two, and a
/// flat cap at each end. The mesh is closed and consistently oriented (counter-clockwise seen
/// from outside: every edge is used by two triangles, once in each direction). The ring is the
/// regular polygon with the circle's area (radius r sqrt(2 pi / (n sin(2 pi / n)))), so a
/// straight tube's volume is pi r^2 L up to rounding; on a bend the chords of the sampled arc
/// lose a little (relative error about (spacing * curvature)^2 / 12). The tubes are solid: a
/// tube and the ones inside it overlap (each is its own mesh).
///
/// Units and frames: the meshes are built in metres in the frame the caller gives
/// (world_from_base: the scene's world frame); writeTubeMeshes scales them to the file's unit.

#include <Eigen/Geometry>
#include <array>
#include <string>
#include <vector>

#include "cannula/environment/mesh.hpp"
#include "cannula/kinematics/forward_kinematics.hpp"
#include "cannula/kinematics/robot_model.hpp"

namespace cannula::environment {

/// One tube's closed surface.
struct TubeSurface {
  int tube = 0;       ///< 0-based, outermost first
  std::string name;   ///< the robot file's name of the tube ("tube<i+1>" when it has none)
  TriangleMesh mesh;  ///< m, in the frame asked for
};

struct TubeMeshOptions {
  int segments = 32;          ///< vertices per ring (3 to 1024)
  double max_spacing = 1e-3;  ///< m, the largest distance between rings along the backbone (> 0)
};

/// The closed surfaces of the tubes in the shape of the last forwardKinematics / computeShape
/// on `data` for the configuration `q` (the one solved), transformed by `world_from_base`. Tubes
/// still inside the base (e_i <= 0) get no surface. Throws cannula::Error when no shape has been
/// computed, q does not fit the model, options are out of range, or the mesh would exceed
/// kMaxTubeMeshVertices vertices (before allocating it).
std::vector<TubeSurface> tubeSurfaces(const kinematics::RobotModel& model,
                                      const kinematics::KinematicsData& data,
                                      const kinematics::Configuration& q,
                                      const Eigen::Isometry3d& world_from_base,
                                      const TubeMeshOptions& options = {});

/// The largest number of vertices tubeSurfaces builds (about 0.2 GB of mesh).
inline constexpr double kMaxTubeMeshVertices = 5e6;

/// An upper bound of the vertices tubeSurfaces(model, data, q, ., options) builds, computed in
/// floating point before anything is allocated (rings along the whole backbone for every tube,
/// each with its ring and a cap centre): about (backbone length / max_spacing) * tubes *
/// (segments + 1). Throws as kinematics::backboneSampleCount.
double tubeMeshVertexCount(const kinematics::RobotModel& model,
                           const kinematics::KinematicsData& data, const TubeMeshOptions& options);

/// The file formats writeTubeMeshes writes, by extension: ".stl" (binary STL, one solid of
/// every tube), ".ply" (ASCII PLY, one mesh, the tubes' colours per vertex: assimp 5.2's binary
/// PLY export of it does not read back), ".obj" (Wavefront
/// OBJ, one group per tube, no material file) and ".glb" (binary glTF 2: one mesh, node and
/// material per tube, named after the tube, in its colour).
const std::vector<std::string>& tubeMeshExtensions();

/// Throws cannula::Error naming `path` unless it ends in one of tubeMeshExtensions() (any case).
void requireTubeMeshPath(const std::string& path);

/// The colour tube i is drawn in (RGB in [0, 1]): one of a fixed palette, the same in every
/// export and picture.
std::array<float, 3> tubeColour(int tube);

/// Writes `surfaces` to `path` through assimp's exporter for its extension (tubeMeshExtensions),
/// coordinates divided by `metres_per_unit` (the scene's unit: 1e-3 for mm), atomically (the file
/// is made in memory and replaces `path` in one rename). Throws cannula::Error naming the path for
/// an unknown extension, no surface, a non-positive unit, or a failed export or write; the file
/// is then left as it was.
void writeTubeMeshes(const std::vector<TubeSurface>& surfaces, const std::string& path,
                     double metres_per_unit);

}  // namespace cannula::environment

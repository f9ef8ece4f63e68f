#include "cannula/environment/scene.hpp"

#include <cmath>
#include <filesystem>

#include "cannula/environment/primitives.hpp"
#include "cannula/error.hpp"
#include "cannula/io/robot_file.hpp"

namespace cannula::environment {

namespace {

TriangleMesh transformed(TriangleMesh mesh, const Eigen::Isometry3d& t) {
  for (Eigen::Vector3d& v : mesh.vertices) v = t * v;
  return mesh;
}

}  // namespace

bool Scene::hasLumen() const {
  for (Role r : roles_)
    if (r == Role::Lumen) return true;
  return false;
}

void Scene::setRobot(const io::SceneSpec& spec) {
  length_unit_ = spec.length_unit;
  metres_per_unit_ = spec.metres_per_unit;
  try {
    robot_ = std::make_shared<const kinematics::RobotModel>(
        spec.robot ? kinematics::RobotModel(*spec.robot) : io::loadRobot(spec.robot_file));
    robot_file_ = spec.robot_file;
  } catch (const Error& e) {
    throw Error(spec.source + ": robot: the robot does not load: " + e.what());
  }
}

void Scene::addEntry(const io::SceneEntry& e, const std::string& source) {
  const auto fail = [&](const std::string& key, const std::string& problem) {
    throw Error(source + ": " + key + ": " + problem);
  };
  // An entry's file must exist (it was resolved against the scene file's directory).
  const auto requireFile = [&] {
    if (!std::filesystem::is_regular_file(e.file))
      fail(e.name + ".file", "no such file: " + e.file);
  };
  switch (e.type) {
    case io::SceneEntry::Type::Mesh: {
      requireFile();
      MeshLoadOptions options;
      options.metres_per_unit = e.metres_per_unit;
      options.transform = e.transform;
      options.drop_degenerate = e.drop_degenerate;
      MeshInfo info;
      try {
        walls_.emplace_back(loadMesh(e.file, options, &info), e.name,
                            e.role == Role::Obstacle ? MeshInterior::Occupied : MeshInterior::Free);
      } catch (const Error& err) {
        fail(e.name, err.what());
      }
      roles_.push_back(e.role);
      dropped_.push_back(info.degenerate_dropped);
      break;
    }
    case io::SceneEntry::Type::Box: {
      if (e.role == Role::Lumen) fail(e.name + ".role", "a box cannot be a lumen");
      if (!(e.size.minCoeff() > 0.0)) fail(e.name + ".size", "expected positive edge lengths");
      try {
        walls_.emplace_back(transformed(boxMesh(e.size), e.transform), e.name,
                            MeshInterior::Occupied);
      } catch (const Error& err) {
        // A size or position so large that the corners round together gives degenerate
        // triangles; the mesh check names the entry, not the file (found by
        // fuzz/fuzz_scene.cpp).
        throw Error(source + ": " + err.what());
      }
      roles_.push_back(e.role);
      dropped_.push_back(0);
      break;
    }
    case io::SceneEntry::Type::Octree: {
      if (e.role == Role::Lumen) fail(e.name + ".role", "an octree cannot be a lumen");
      requireFile();
      OctreeLoadOptions options;
      options.metres_per_unit = e.metres_per_unit;
      options.resolution = e.resolution;
      options.transform = e.transform;
      try {
        octrees_.push_back(OctreeObstacle::load(e.file, options));
      } catch (const Error& err) {
        fail(e.name, err.what());
      }
      break;
    }
  }
}

void Scene::placeBase(const Eigen::Isometry3d& world_from_base) {
  world_from_base_ = world_from_base;
  base_inside_ = true;
  if (hasLumen()) {
    base_inside_ = false;
    for (std::size_t k = 0; k < walls_.size(); ++k)
      if (roles_[k] == Role::Lumen &&
          insideClosedMesh(walls_[k].mesh(), world_from_base_.translation()))
        base_inside_ = true;
  }
}

Scene Scene::withBase(const Eigen::Isometry3d& world_from_base) const {
  if (!world_from_base.matrix().allFinite())
    throw Error("Scene::withBase: world_from_base: expected a finite pose");
  Scene out = *this;
  out.placeBase(world_from_base);
  return out;
}

Scene Scene::withRobot(std::shared_ptr<const kinematics::RobotModel> robot,
                       const std::string& robot_file) const {
  if (!robot) throw Error("Scene::withRobot: robot: expected a robot model, got none");
  Scene out = *this;
  out.robot_ = std::move(robot);
  out.robot_file_ = robot_file;
  return out;
}

Scene::Scene(const io::SceneSpec& spec) {
  setRobot(spec);
  for (const io::SceneEntry& e : spec.environment) addEntry(e, spec.source);
  finish(spec);
}

void Scene::finish(const io::SceneSpec& spec) {
  placeBase(spec.world_from_base);
  source_ = spec.source;
  entries_ = std::make_shared<const std::vector<io::SceneEntry>>(spec.environment);
}

io::SceneSpec Scene::spec() const {
  io::SceneSpec out;
  out.source = source_;
  out.length_unit = length_unit_;
  out.metres_per_unit = metres_per_unit_;
  out.robot = robot_->spec();
  out.robot_file = robot_file_;
  out.world_from_base = world_from_base_;
  out.environment = *entries_;
  return out;
}

/// Builds a scene as its file is parsed (Scene::load): each part as soon as it is read.
class Scene::Builder : public io::SceneParseObserver {
 public:
  explicit Builder(Scene& scene) : scene_(scene) {}
  void onRobot(const io::SceneSpec& partial) override { scene_.setRobot(partial); }
  void onEntry(const io::SceneSpec& partial, const io::SceneEntry& entry) override {
    scene_.addEntry(entry, partial.source);
  }

 private:
  Scene& scene_;
};

Scene Scene::load(const std::string& path) {
  Scene scene;
  Builder builder(scene);
  scene.finish(io::loadSceneSpec(path, &builder));
  return scene;
}

bool insideClosedMesh(const TriangleMesh& mesh, const Eigen::Vector3d& point) {
  requireVertexIndices(mesh);
  // Three generic directions; each ray's crossing parity votes (Moller-Trumbore).
  const Eigen::Vector3d dirs[3] = {Eigen::Vector3d(0.5773, 0.5774, 0.5775).normalized(),
                                   Eigen::Vector3d(-0.3111, 0.8123, 0.4932).normalized(),
                                   Eigen::Vector3d(0.7071, -0.1234, -0.6961).normalized()};
  int votes = 0;
  for (const Eigen::Vector3d& d : dirs) {
    int crossings = 0;
    for (const auto& tri : mesh.triangles) {
      const Eigen::Vector3d& a = mesh.vertices[static_cast<std::size_t>(tri[0])];
      const Eigen::Vector3d e1 = mesh.vertices[static_cast<std::size_t>(tri[1])] - a;
      const Eigen::Vector3d e2 = mesh.vertices[static_cast<std::size_t>(tri[2])] - a;
      const Eigen::Vector3d p = d.cross(e2);
      const double det = e1.dot(p);
      if (std::abs(det) < 1e-300) continue;
      const double inv = 1.0 / det;
      const Eigen::Vector3d s = point - a;
      const double u = s.dot(p) * inv;
      if (u < 0.0 || u > 1.0) continue;
      const Eigen::Vector3d qv = s.cross(e1);
      const double v = d.dot(qv) * inv;
      if (v < 0.0 || u + v > 1.0) continue;
      if (e2.dot(qv) * inv > 0.0) ++crossings;
    }
    votes += crossings % 2;
  }
  return votes >= 2;
}

SceneChecker::SceneChecker(const Scene& scene, double max_capsule_length)
    : scene_(scene),
      max_capsule_length_(max_capsule_length),
      checker_(
          [&scene] {
            std::vector<const MeshObstacle*> walls;
            for (const MeshObstacle& m : scene.walls()) walls.push_back(&m);
            return walls;
          }(),
          [&scene] {
            std::vector<const OctreeObstacle*> octrees;
            for (const OctreeObstacle& o : scene.octrees()) octrees.push_back(&o);
            return octrees;
          }()) {
  if (!(max_capsule_length > 0.0) || !std::isfinite(max_capsule_length))
    throw Error("max_capsule_length: expected a positive length, got " +
                cannula::numberText(max_capsule_length));
}

namespace {

/// The robot's capsules for a scene check: its swept backbone or, when fully retracted (no
/// backbone), the tips of its tubes at the base: a point capsule of the outermost tube's radius
/// at the base's origin, so that a base inside a solid obstacle, or against a wall, is never a
/// valid state however far the tubes are retracted.
CapsuleChain checkedChain(const kinematics::RobotModel& model,
                          const kinematics::KinematicsData& data, double max_capsule_length) {
  CapsuleChain chain = sweptBackbone(model, data, max_capsule_length);
  if (chain.capsules.empty() && model.tubeCount() > 0) {
    Capsule tips;
    tips.radius = 0.5 * model.tube(0).spec.outer_diameter;
    chain.capsules.push_back(tips);
  }
  return chain;
}

}  // namespace

SceneCheck SceneChecker::check(const kinematics::KinematicsData& data) {
  SceneCheck out;
  out.base_inside = scene_.baseInsideLumen();
  const CapsuleChain chain = checkedChain(scene_.robot(), data, max_capsule_length_);
  out.capsule_error = chain.max_error;
  out.contact = checker_.clearance(chain, scene_.worldFromBase());
  return out;
}

bool SceneChecker::valid(const kinematics::KinematicsData& data) {
  if (!scene_.baseInsideLumen()) return false;
  if (scene_.walls().empty() && scene_.octrees().empty()) return true;
  const CapsuleChain chain = checkedChain(scene_.robot(), data, max_capsule_length_);
  return !checker_.collides(chain, scene_.worldFromBase());
}

bool SceneChecker::validWithClearance(const kinematics::KinematicsData& data, double clearance) {
  if (!(clearance >= 0.0) || !std::isfinite(clearance))
    throw Error("clearance: expected a non-negative length, got " + cannula::numberText(clearance));
  if (!scene_.baseInsideLumen()) return false;
  if (!hasObstacles()) return true;
  CapsuleChain chain = checkedChain(scene_.robot(), data, max_capsule_length_);
  for (Capsule& c : chain.capsules) c.radius += clearance;
  return !checker_.collides(chain, scene_.worldFromBase());
}

bool SceneChecker::hasObstacles() const {
  return !scene_.walls().empty() || !scene_.octrees().empty();
}

}  // namespace cannula::environment

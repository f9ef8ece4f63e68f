#include "cannula/environment/scene.hpp"

#include <yaml-cpp/yaml.h>

#include <cctype>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <set>
#include <sstream>

#include "cannula/constants.hpp"
#include "cannula/environment/primitives.hpp"
#include "cannula/error.hpp"
#include "cannula/io/robot_file.hpp"

namespace cannula::environment {

namespace {

struct Context {
  std::string file;
  [[noreturn]] void fail(const std::string& key, const std::string& problem) const {
    throw Error(file + ": " + key + ": " + problem);
  }
};

void requireKeys(const Context& c, const YAML::Node& node, const std::string& key,
                 const std::set<std::string>& allowed) {
  if (!node.IsMap()) c.fail(key, "expected a map");
  for (const auto& kv : node) {
    // A key that is a sequence or a map ({[0, 50]: 1}) has no name: as<std::string>() would
    // throw YAML::TypedBadConversion past the caller (found by fuzz/fuzz_scene.cpp).
    if (!kv.first.IsScalar())
      c.fail(key.empty() ? "the top level" : key,
             "expected key names, got a key that is not a string");
    const std::string name = kv.first.as<std::string>();
    if (!allowed.count(name)) c.fail(key.empty() ? name : key + "." + name, "unknown key");
  }
}

double number(const Context& c, const YAML::Node& node, const std::string& key) {
  if (!node || !node.IsScalar()) c.fail(key, "expected a number");
  double v = 0.0;
  try {
    v = node.as<double>();
  } catch (const YAML::Exception&) {
    c.fail(key, "expected a number, got '" + node.Scalar() + "'");
  }
  if (!std::isfinite(v)) c.fail(key, "expected a finite number, got " + node.Scalar());
  return v;
}

std::string text(const Context& c, const YAML::Node& node, const std::string& key) {
  if (!node || !node.IsScalar()) c.fail(key, "expected a string");
  return node.Scalar();
}

Eigen::VectorXd numbers(const Context& c, const YAML::Node& node, const std::string& key,
                        int count) {
  if (!node || !node.IsSequence() || static_cast<int>(node.size()) != count)
    c.fail(key, "expected a list of " + std::to_string(count) + " numbers");
  Eigen::VectorXd v(count);
  for (int i = 0; i < count; ++i)
    v[i] = number(c, node[static_cast<std::size_t>(i)], key + "[" + std::to_string(i) + "]");
  return v;
}

// {position: [x, y, z], rotation_rpy_deg: [r, p, y]} or {matrix: 4x4 rows}; lengths in the
// given unit.
Eigen::Isometry3d pose(const Context& c, const YAML::Node& node, const std::string& key,
                       double metres_per_unit) {
  Eigen::Isometry3d t = Eigen::Isometry3d::Identity();
  if (!node) return t;
  requireKeys(c, node, key, {"position", "rotation_rpy_deg", "matrix"});
  if (node["matrix"]) {
    if (node["position"] || node["rotation_rpy_deg"])
      c.fail(key, "expected either matrix or position/rotation_rpy_deg, got both");
    const YAML::Node m = node["matrix"];
    if (!m.IsSequence() || m.size() != 4) c.fail(key + ".matrix", "expected 4 rows of 4 numbers");
    Eigen::Matrix4d mat;
    for (int r = 0; r < 4; ++r)
      mat.row(r) =
          numbers(c, m[static_cast<std::size_t>(r)], key + ".matrix[" + std::to_string(r) + "]", 4)
              .transpose();
    const Eigen::Matrix3d rot = mat.topLeftCorner<3, 3>();
    if ((rot * rot.transpose() - Eigen::Matrix3d::Identity()).norm() > 1e-6 ||
        rot.determinant() < 0.0 || mat.row(3).head<3>().norm() > 0.0 || mat(3, 3) != 1.0)
      c.fail(key + ".matrix",
             "expected a rigid transform (orthonormal rotation, last row 0 0 0 1)");
    t.linear() = rot;
    t.translation() = mat.topRightCorner<3, 1>() * metres_per_unit;
    return t;
  }
  if (node["position"])
    t.translation() = numbers(c, node["position"], key + ".position", 3) * metres_per_unit;
  if (node["rotation_rpy_deg"]) {
    const Eigen::VectorXd rpy =
        numbers(c, node["rotation_rpy_deg"], key + ".rotation_rpy_deg", 3) * (kPi / 180.0);
    t.linear() = (Eigen::AngleAxisd(rpy[2], Eigen::Vector3d::UnitZ()) *
                  Eigen::AngleAxisd(rpy[1], Eigen::Vector3d::UnitY()) *
                  Eigen::AngleAxisd(rpy[0], Eigen::Vector3d::UnitX()))
                     .toRotationMatrix();
  }
  return t;
}

Role role(const Context& c, const YAML::Node& node, const std::string& key) {
  const std::string r = text(c, node, key);
  if (r == "lumen") return Role::Lumen;
  if (r == "obstacle") return Role::Obstacle;
  c.fail(key, "unknown role '" + r + "' (expected lumen or obstacle)");
}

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

Scene Scene::load(const std::string& path) {
  const Context c{path};
  std::ifstream in(path, std::ios::binary);
  if (!in || std::filesystem::is_directory(path))
    throw Error(path + ": cannot open the scene file");
  std::ostringstream buffer;
  buffer << in.rdbuf();
  YAML::Node root;
  try {
    root = YAML::Load(buffer.str());
  } catch (const YAML::Exception& e) {
    throw Error(path + ": invalid YAML: " + e.what());
  }
  requireKeys(c, root, "", {"length_unit", "robot", "base_pose", "environment"});
  Scene scene;
  scene.length_unit_ = text(c, root["length_unit"], "length_unit");
  scene.metres_per_unit_ = io::metresPerUnit(scene.length_unit_, path + ": length_unit");
  const std::filesystem::path dir = std::filesystem::path(path).parent_path();
  auto resolve = [&](const std::string& file) { return (dir / file).lexically_normal().string(); };
  const std::string robot_file = resolve(text(c, root["robot"], "robot"));
  try {
    scene.robot_ = std::make_shared<const kinematics::RobotModel>(io::loadRobot(robot_file));
  } catch (const Error& e) {
    c.fail("robot", std::string("the robot does not load: ") + e.what());
  }
  scene.world_from_base_ = pose(c, root["base_pose"], "base_pose", scene.metres_per_unit_);
  // An entry's file (relative to the scene file; it must exist) and its length unit (the
  // scene's when the entry names none).
  auto entryFile = [&](const YAML::Node& e, const std::string& key) {
    const std::string file = resolve(text(c, e["file"], key + ".file"));
    if (!std::filesystem::is_regular_file(file)) c.fail(key + ".file", "no such file: " + file);
    return file;
  };
  auto entryMetresPerUnit = [&](const YAML::Node& e, const std::string& key) {
    return e["length_unit"] ? io::metresPerUnit(text(c, e["length_unit"], key + ".length_unit"),
                                                path + ": " + key + ".length_unit")
                            : scene.metres_per_unit_;
  };
  const YAML::Node env = root["environment"];
  if (env && !env.IsNull()) {
    if (!env.IsSequence()) c.fail("environment", "expected a list of entries");
    for (std::size_t i = 0; i < env.size(); ++i) {
      const std::string key = "environment[" + std::to_string(i) + "]";
      const YAML::Node e = env[i];
      if (!e.IsMap()) c.fail(key, "expected a map");
      const std::string type = text(c, e["type"], key + ".type");
      if (type == "mesh") {
        requireKeys(c, e, key,
                    {"type", "file", "length_unit", "role", "transform", "drop_degenerate"});
        const std::string file = entryFile(e, key);
        MeshLoadOptions options;
        options.metres_per_unit = entryMetresPerUnit(e, key);
        options.transform = pose(c, e["transform"], key + ".transform", scene.metres_per_unit_);
        if (e["drop_degenerate"]) {
          const std::string flag = text(c, e["drop_degenerate"], key + ".drop_degenerate");
          if (flag != "true" && flag != "false")
            c.fail(key + ".drop_degenerate", "expected true or false, got '" + flag + "'");
          options.drop_degenerate = flag == "true";
        }
        const Role r = role(c, e["role"], key + ".role");
        try {
          scene.walls_.emplace_back(
              loadMesh(file, options), key,
              r == Role::Obstacle ? MeshInterior::Occupied : MeshInterior::Free);
        } catch (const Error& err) {
          c.fail(key, err.what());
        }
        scene.roles_.push_back(r);
      } else if (type == "box") {
        requireKeys(c, e, key, {"type", "size", "pose", "role"});
        const Eigen::Vector3d size =
            numbers(c, e["size"], key + ".size", 3) * scene.metres_per_unit_;
        if (!(size.minCoeff() > 0.0)) c.fail(key + ".size", "expected positive edge lengths");
        const Role r = role(c, e["role"], key + ".role");
        if (r == Role::Lumen) c.fail(key + ".role", "a box cannot be a lumen");
        const Eigen::Isometry3d box_pose =
            pose(c, e["pose"], key + ".pose", scene.metres_per_unit_);
        try {
          scene.walls_.emplace_back(transformed(boxMesh(size), box_pose), key,
                                    MeshInterior::Occupied);
        } catch (const Error& err) {
          // A size or position so large that the corners round together gives degenerate
          // triangles; the mesh check names the entry, not the file (found by
          // fuzz/fuzz_scene.cpp).
          throw Error(path + ": " + err.what());
        }
        scene.roles_.push_back(r);
      } else if (type == "octree") {
        requireKeys(c, e, key, {"type", "file", "length_unit", "resolution", "role", "transform"});
        const std::string file = entryFile(e, key);
        OctreeLoadOptions options;
        options.metres_per_unit = entryMetresPerUnit(e, key);
        std::string ext = std::filesystem::path(file).extension().string();
        for (char& ch : ext) ch = static_cast<char>(std::tolower(static_cast<unsigned char>(ch)));
        const bool cloud = ext == ".ply" || ext == ".xyz";
        if (e["resolution"]) {
          if (!cloud)
            c.fail(key + ".resolution",
                   "an octree file (.bt/.ot) carries its own resolution; expected none");
          options.resolution =
              number(c, e["resolution"], key + ".resolution") * options.metres_per_unit;
          if (!(options.resolution > 0.0))
            c.fail(key + ".resolution", "expected a positive voxel edge");
        } else if (cloud) {
          c.fail(key + ".resolution", "required for a point cloud (voxel edge, entry's unit)");
        }
        options.transform = pose(c, e["transform"], key + ".transform", scene.metres_per_unit_);
        const Role r = role(c, e["role"], key + ".role");
        if (r == Role::Lumen) c.fail(key + ".role", "an octree cannot be a lumen");
        try {
          scene.octrees_.push_back(OctreeObstacle::load(file, options));
        } catch (const Error& err) {
          c.fail(key, err.what());
        }
      } else {
        c.fail(key + ".type", "unknown type '" + type + "' (expected mesh, box or octree)");
      }
    }
  }
  if (scene.hasLumen()) {
    scene.base_inside_ = false;
    for (std::size_t k = 0; k < scene.walls_.size(); ++k)
      if (scene.roles_[k] == Role::Lumen &&
          insideClosedMesh(scene.walls_[k].mesh(), scene.world_from_base_.translation()))
        scene.base_inside_ = true;
  }
  return scene;
}

bool insideClosedMesh(const TriangleMesh& mesh, const Eigen::Vector3d& point) {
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
                std::to_string(max_capsule_length));
}

SceneCheck SceneChecker::check(const kinematics::KinematicsData& data) {
  SceneCheck out;
  out.base_inside = scene_.baseInsideLumen();
  const CapsuleChain chain = sweptBackbone(scene_.robot(), data, max_capsule_length_);
  out.capsule_error = chain.max_error;
  out.contact = checker_.clearance(chain, scene_.worldFromBase());
  return out;
}

bool SceneChecker::valid(const kinematics::KinematicsData& data) {
  if (!scene_.baseInsideLumen()) return false;
  if (scene_.walls().empty() && scene_.octrees().empty()) return true;
  const CapsuleChain chain = sweptBackbone(scene_.robot(), data, max_capsule_length_);
  return !checker_.collides(chain, scene_.worldFromBase());
}

bool SceneChecker::validWithClearance(const kinematics::KinematicsData& data, double clearance) {
  if (!(clearance >= 0.0) || !std::isfinite(clearance))
    throw Error("clearance: expected a non-negative length, got " + std::to_string(clearance));
  if (!scene_.baseInsideLumen()) return false;
  if (!hasObstacles()) return true;
  CapsuleChain chain = sweptBackbone(scene_.robot(), data, max_capsule_length_);
  for (Capsule& c : chain.capsules) c.radius += clearance;
  return !checker_.collides(chain, scene_.worldFromBase());
}

bool SceneChecker::hasObstacles() const {
  return !scene_.walls().empty() || !scene_.octrees().empty();
}

}  // namespace cannula::environment

/// \file
/// Reading scene descriptions (scene_file.hpp) under the strict rules of yaml_strict.hpp.

#include "cannula/io/scene_file.hpp"

#include <yaml-cpp/yaml.h>

#include <Eigen/SVD>
#include <algorithm>
#include <cctype>
#include <filesystem>
#include <iomanip>
#include <limits>
#include <optional>
#include <sstream>
#include <string>
#include <utility>

#include "cannula/constants.hpp"
#include "cannula/error.hpp"
#include "cannula/io/length_unit.hpp"
#include "cannula/io/text_file.hpp"
#include "yaml_strict.hpp"

namespace cannula::io {

namespace {

/// The largest box edge, and the farthest position of a pose (base, box, mesh or octree), accepted
/// (m): 1 km.
constexpr double kMaxBoxExtent = 1e3;

using detail::describe;
using detail::indexed;

class SceneParser : public detail::StrictYaml {
 public:
  SceneParser(std::string source, SceneParseObserver* observer)
      : StrictYaml(std::move(source)),
        dir_(std::filesystem::path(this->source()).parent_path()),
        observer_(observer) {}

  SceneSpec parse(const std::string& yaml_text) const {
    const std::optional<YAML::Node> document = loadDocument(yaml_text, "invalid YAML");
    if (!document || !document->IsMap()) {
      fail("",
           "expected a map of scene keys (length_unit, robot, base_pose, environment) at the top "
           "level, got " +
               (document ? describe(*document) : std::string("an empty document")));
    }
    const Fields top(*this, *document, "", {"length_unit", "robot", "base_pose", "environment"});
    SceneSpec spec;
    spec.source = source();
    spec.length_unit = readString(top.require("length_unit"), "length_unit");
    spec.metres_per_unit = metresPerUnit(spec.length_unit, source() + ": length_unit");
    spec.robot_file = resolve(readString(top.require("robot"), "robot"));
    if (observer_ != nullptr) observer_->onRobot(spec);
    if (const std::optional<YAML::Node> p = top.find("base_pose"))
      spec.world_from_base = pose(*p, "base_pose", spec.metres_per_unit);
    const std::optional<YAML::Node> env = top.find("environment");
    if (env && !env->IsNull()) {
      if (!env->IsSequence())
        fail("environment", "expected a list of entries, got " + describe(*env));
      for (std::size_t i = 0; i < env->size(); ++i) {
        spec.environment.push_back(entry((*env)[i], indexed("environment", i), spec));
        if (observer_ != nullptr) observer_->onEntry(spec, spec.environment.back());
      }
    }
    return spec;
  }

 private:
  std::string resolve(const std::string& file) const {
    return (dir_ / file).lexically_normal().string();
  }

  Eigen::VectorXd numbers(const YAML::Node& node, const std::string& key, int count) const {
    if (!node.IsSequence() || static_cast<int>(node.size()) != count) {
      fail(key,
           "expected a list of " + std::to_string(count) + " numbers, got " +
               (node.IsSequence() ? std::to_string(node.size()) + " entries" : describe(node)));
    }
    Eigen::VectorXd v(count);
    for (int i = 0; i < count; ++i)
      v[i] = readNumber(node[static_cast<std::size_t>(i)], indexed(key, i)).value;
    return v;
  }

  /// Refuses a translation farther than 1 km from the origin (kMaxBoxExtent): far beyond any
  /// scene a robot works in, and where a transform like 1e300 would make every distance
  /// infinite (a clearance reported as "no obstacles").
  void requireNear(const Eigen::Vector3d& translation, const std::string& key) const {
    if (!(translation.cwiseAbs().maxCoeff() <= kMaxBoxExtent))
      fail(key, "expected a position within 1 km of the origin");
  }

  /// {position: [x, y, z], rotation_rpy_deg: [r, p, y]} or {matrix: 4x4 rows}; lengths in the
  /// unit of `metres_per_unit`; the position within 1 km of the origin (requireNear).
  Eigen::Isometry3d pose(const YAML::Node& node, const std::string& key,
                         double metres_per_unit) const {
    if (!node.IsMap())
      fail(key, "expected a map (position, rotation_rpy_deg or matrix), got " + describe(node));
    const Fields f(*this, node, key, {"position", "rotation_rpy_deg", "matrix"});
    Eigen::Isometry3d t = Eigen::Isometry3d::Identity();
    const std::optional<YAML::Node> position = f.find("position");
    const std::optional<YAML::Node> rpy = f.find("rotation_rpy_deg");
    if (const std::optional<YAML::Node> m = f.find("matrix")) {
      if (position || rpy)
        fail(key, "expected either matrix or position/rotation_rpy_deg, got both");
      const std::string mkey = f.path("matrix");
      if (!m->IsSequence() || m->size() != 4)
        fail(mkey, "expected 4 rows of 4 numbers, got " +
                       (m->IsSequence() ? std::to_string(m->size()) + " rows" : describe(*m)));
      Eigen::Matrix4d mat;
      for (int r = 0; r < 4; ++r)
        mat.row(r) = numbers((*m)[static_cast<std::size_t>(r)], indexed(mkey, r), 4).transpose();
      t = rigidTransformFromMatrix(mat, source() + ": " + mkey);
      t.translation() *= metres_per_unit;
      requireNear(t.translation(), mkey);
      return t;
    }
    if (position) {
      t.translation() = numbers(*position, f.path("position"), 3) * metres_per_unit;
      requireNear(t.translation(), f.path("position"));
    }
    if (rpy) {
      const Eigen::VectorXd a = numbers(*rpy, f.path("rotation_rpy_deg"), 3) * (kPi / 180.0);
      t.linear() = (Eigen::AngleAxisd(a[2], Eigen::Vector3d::UnitZ()) *
                    Eigen::AngleAxisd(a[1], Eigen::Vector3d::UnitY()) *
                    Eigen::AngleAxisd(a[0], Eigen::Vector3d::UnitX()))
                       .toRotationMatrix();
    }
    return t;
  }

  SceneRole role(const YAML::Node& node, const std::string& key) const {
    const std::string r = readString(node, key);
    if (r == "lumen") return SceneRole::Lumen;
    if (r == "obstacle") return SceneRole::Obstacle;
    fail(key, "unknown role '" + r + "' (expected lumen or obstacle)");
  }

  SceneEntry entry(const YAML::Node& e, const std::string& key, const SceneSpec& spec) const {
    if (!e.IsMap()) fail(key, "expected a map describing an entry, got " + describe(e));
    // Every key any type knows: checks key names and duplicates before the type is read.
    const Fields any(*this, e, key,
                     {"type", "file", "length_unit", "role", "transform", "drop_degenerate", "size",
                      "pose", "resolution"});
    SceneEntry out;
    out.name = key;
    const std::string type = readString(any.require("type"), any.path("type"));
    // The entry's file and its length unit (the scene's when the entry names none).
    const auto fileAndUnit = [&](const Fields& f) {
      out.file = resolve(readString(f.require("file"), f.path("file")));
      out.length_unit = spec.length_unit;
      out.metres_per_unit = spec.metres_per_unit;
      if (const std::optional<YAML::Node> u = f.find("length_unit")) {
        out.length_unit = readString(*u, f.path("length_unit"));
        out.metres_per_unit =
            metresPerUnit(out.length_unit, source() + ": " + f.path("length_unit"));
      }
    };
    if (type == "mesh") {
      out.type = SceneEntry::Type::Mesh;
      const Fields f(*this, e, key,
                     {"type", "file", "length_unit", "role", "transform", "drop_degenerate"});
      fileAndUnit(f);
      if (const std::optional<YAML::Node> t = f.find("transform"))
        out.transform = pose(*t, f.path("transform"), spec.metres_per_unit);
      if (const std::optional<YAML::Node> d = f.find("drop_degenerate"))
        out.drop_degenerate = readBool(*d, f.path("drop_degenerate"));
      out.role = role(f.require("role"), f.path("role"));
    } else if (type == "box") {
      out.type = SceneEntry::Type::Box;
      const Fields f(*this, e, key, {"type", "size", "pose", "role"});
      out.size = numbers(f.require("size"), f.path("size"), 3) * spec.metres_per_unit;
      if (!(out.size.minCoeff() > 0.0)) fail(f.path("size"), "expected positive edge lengths");
      // Far beyond any scene a robot works in, and before the box's triangles lose their
      // precision (a box of 1e300 would otherwise be refused as a degenerate mesh).
      if (!(out.size.maxCoeff() <= kMaxBoxExtent)) {
        std::ostringstream m;
        m << "expected edge lengths of at most " << kMaxBoxExtent / spec.metres_per_unit << " "
          << spec.length_unit << " (1 km), got " << out.size.maxCoeff() / spec.metres_per_unit;
        fail(f.path("size"), m.str());
      }
      out.role = role(f.require("role"), f.path("role"));
      if (out.role == SceneRole::Lumen) fail(f.path("role"), "a box cannot be a lumen");
      if (const std::optional<YAML::Node> p = f.find("pose"))
        out.transform = pose(*p, f.path("pose"), spec.metres_per_unit);
    } else if (type == "octree") {
      out.type = SceneEntry::Type::Octree;
      const Fields f(*this, e, key,
                     {"type", "file", "length_unit", "resolution", "role", "transform"});
      fileAndUnit(f);
      std::string ext = std::filesystem::path(out.file).extension().string();
      for (char& ch : ext) ch = static_cast<char>(std::tolower(static_cast<unsigned char>(ch)));
      const bool cloud = ext == ".ply" || ext == ".xyz";
      if (const std::optional<YAML::Node> r = f.find("resolution")) {
        if (!cloud)
          fail(f.path("resolution"),
               "an octree file (.bt/.ot) carries its own resolution; expected none");
        out.resolution = readNumber(*r, f.path("resolution")).value * out.metres_per_unit;
        if (!(out.resolution > 0.0)) fail(f.path("resolution"), "expected a positive voxel edge");
      } else if (cloud) {
        fail(f.path("resolution"), "required for a point cloud (voxel edge, entry's unit)");
      }
      if (const std::optional<YAML::Node> t = f.find("transform"))
        out.transform = pose(*t, f.path("transform"), spec.metres_per_unit);
      out.role = role(f.require("role"), f.path("role"));
      if (out.role == SceneRole::Lumen) fail(f.path("role"), "an octree cannot be a lumen");
    } else {
      fail(any.path("type"), "unknown type '" + type + "' (expected mesh, box or octree)");
    }
    return out;
  }

  std::filesystem::path dir_;
  SceneParseObserver* observer_;
};

}  // namespace

double rigidTransformDeviation(const Eigen::Matrix4d& matrix) {
  const Eigen::Matrix3d r = matrix.topLeftCorner<3, 3>();
  const Eigen::RowVector4d last = matrix.row(3) - Eigen::RowVector4d(0.0, 0.0, 0.0, 1.0);
  if (!matrix.allFinite()) return std::numeric_limits<double>::quiet_NaN();
  return std::max((r.transpose() * r - Eigen::Matrix3d::Identity()).cwiseAbs().maxCoeff(),
                  last.cwiseAbs().maxCoeff());
}

Eigen::Isometry3d rigidTransformFromMatrix(const Eigen::Matrix4d& matrix, const std::string& what) {
  const std::string expected =
      what +
      ": expected a rigid transform (orthonormal rotation with determinant +1, last row 0 0 "
      "0 1): ";
  const auto figure = [](double v) {
    std::ostringstream s;
    s << std::setprecision(3) << v;
    return s.str();
  };
  const double deviation = rigidTransformDeviation(matrix);
  if (!(deviation <= kRigidTransformTolerance)) {
    throw Error(expected +
                "its deviation (the largest entry of |R^T R - I| and of |last row - [0 0 0 1]|) "
                "is " +
                figure(deviation) + ", above the tolerance " + figure(kRigidTransformTolerance));
  }
  const Eigen::Matrix3d r = matrix.topLeftCorner<3, 3>();
  const double det = r.determinant();
  if (!(det > 0.0))
    throw Error(expected + "the rotation's determinant is " + figure(det) + " (a reflection)");
  const Eigen::JacobiSVD<Eigen::Matrix3d> svd(r, Eigen::ComputeFullU | Eigen::ComputeFullV);
  Eigen::Isometry3d t = Eigen::Isometry3d::Identity();
  t.linear() = svd.matrixU() * svd.matrixV().transpose();
  t.translation() = matrix.topRightCorner<3, 1>();
  return t;
}

SceneSpec parseSceneSpec(const std::string& yaml_text, const std::string& source,
                         SceneParseObserver* observer) {
  return SceneParser(source, observer).parse(yaml_text);
}

SceneSpec loadSceneSpec(const std::string& path, SceneParseObserver* observer) {
  return parseSceneSpec(readTextFile(path, "scene file"), path, observer);
}

}  // namespace cannula::io

/// \file
/// OctreeObstacle: OctoMap trees from files and point clouds (cannula::environment).

#include "cannula/environment/octree.hpp"

#include <octomap/AbstractOcTree.h>

#include <algorithm>
#include <cctype>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <limits>
#include <sstream>

#include "cannula/kinematics/error.hpp"
#include "octree_impl.hpp"

namespace cannula::environment {
namespace {

// OctoMap reports progress and errors on std::cerr. The library does not print: the stream is
// captured while OctoMap reads or writes, and what it said goes into our error message.
// (std::cerr is process-wide: loading octrees while another thread writes to it would capture
// that thread's output too.)
class CaptureCerr {
 public:
  CaptureCerr() : old_(std::cerr.rdbuf(buffer_.rdbuf())) {}
  ~CaptureCerr() { std::cerr.rdbuf(old_); }
  CaptureCerr(const CaptureCerr&) = delete;
  CaptureCerr& operator=(const CaptureCerr&) = delete;
  /// What OctoMap printed, on one line, or empty.
  std::string said() const {
    std::string t = buffer_.str();
    for (char& c : t)
      if (c == '\n') c = ' ';
    while (!t.empty() && t.back() == ' ') t.pop_back();
    return t.empty() ? t : " (OctoMap: " + t + ")";
  }

 private:
  std::ostringstream buffer_;
  std::streambuf* old_;
};

std::string lowerExtension(const std::string& path) {
  std::string ext = std::filesystem::path(path).extension().string();
  std::transform(ext.begin(), ext.end(), ext.begin(),
                 [](unsigned char ch) { return static_cast<char>(std::tolower(ch)); });
  return ext;
}

void checkUnit(const std::string& name, double metres_per_unit) {
  if (!(metres_per_unit > 0.0) || !std::isfinite(metres_per_unit)) {
    throw Error(name + ": metres_per_unit: expected a positive finite number, got " +
                std::to_string(metres_per_unit));
  }
}

// --- point clouds ------------------------------------------------------------------------------

/// Byte size of a PLY scalar type; 0 when unknown.
int plyTypeSize(const std::string& t) {
  if (t == "char" || t == "uchar" || t == "int8" || t == "uint8") return 1;
  if (t == "short" || t == "ushort" || t == "int16" || t == "uint16") return 2;
  if (t == "int" || t == "uint" || t == "int32" || t == "uint32" || t == "float" || t == "float32")
    return 4;
  if (t == "double" || t == "float64") return 8;
  return 0;
}

std::vector<Eigen::Vector3d> readPly(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw Error(path + ": cannot open the point cloud");
  std::string line;
  std::getline(in, line);
  if (line.rfind("ply", 0) != 0) throw Error(path + ": not a PLY file (no 'ply' magic)");
  enum class Format { Ascii, Little, Big } format = Format::Ascii;
  bool have_format = false;
  struct Property {
    std::string name, type;
  };
  struct Element {
    std::string name;
    std::size_t count = 0;
    std::vector<Property> properties;
    bool has_list = false;
  };
  std::vector<Element> elements;
  bool ended = false;
  while (std::getline(in, line)) {
    if (!line.empty() && line.back() == '\r') line.pop_back();
    std::istringstream ls(line);
    std::string word;
    ls >> word;
    if (word == "format") {
      std::string f;
      ls >> f;
      if (f == "ascii") {
        format = Format::Ascii;
      } else if (f == "binary_little_endian") {
        format = Format::Little;
      } else if (f == "binary_big_endian") {
        format = Format::Big;
      } else {
        throw Error(path + ": unknown PLY format '" + f + "'");
      }
      have_format = true;
    } else if (word == "element") {
      Element e;
      long long count = -1;
      ls >> e.name >> count;
      if (!ls || count < 0) throw Error(path + ": bad PLY element line '" + line + "'");
      e.count = static_cast<std::size_t>(count);
      elements.push_back(e);
    } else if (word == "property") {
      if (elements.empty()) throw Error(path + ": PLY property before any element");
      Property p;
      ls >> p.type;
      if (p.type == "list") {
        elements.back().has_list = true;
        std::string count_type, item_type;
        ls >> count_type >> item_type;
      }
      ls >> p.name;
      elements.back().properties.push_back(p);
    } else if (word == "end_header") {
      ended = true;
      break;
    }
  }
  if (!have_format || !ended) throw Error(path + ": incomplete PLY header");
  std::size_t skip_lines = 0, skip_bytes = 0;
  const Element* vertex = nullptr;
  for (const Element& e : elements) {
    if (e.name == "vertex") {
      vertex = &e;
      break;
    }
    if (format == Format::Ascii) {
      skip_lines += e.count;
    } else {
      if (e.has_list) {
        throw Error(path + ": binary PLY with list properties before the vertex element");
      }
      std::size_t size = 0;
      for (const Property& p : e.properties) size += static_cast<std::size_t>(plyTypeSize(p.type));
      skip_bytes += size * e.count;
    }
  }
  if (vertex == nullptr) throw Error(path + ": PLY file without a vertex element");
  if (vertex->has_list) throw Error(path + ": PLY vertex element with list properties");
  int index[3] = {-1, -1, -1};
  std::vector<int> offset, size;
  int stride = 0;
  for (std::size_t k = 0; k < vertex->properties.size(); ++k) {
    const Property& p = vertex->properties[k];
    const int s = plyTypeSize(p.type);
    if (s == 0) throw Error(path + ": unknown PLY property type '" + p.type + "'");
    offset.push_back(stride);
    size.push_back(s);
    stride += s;
    for (int a = 0; a < 3; ++a) {
      if (p.name == std::string(1, static_cast<char>('x' + a))) {
        if (p.type != "float" && p.type != "float32" && p.type != "double" && p.type != "float64")
          throw Error(path + ": PLY property " + p.name + ": expected float or double, got " +
                      p.type);
        index[a] = static_cast<int>(k);
      }
    }
  }
  if (index[0] < 0 || index[1] < 0 || index[2] < 0)
    throw Error(path + ": PLY vertex element without x, y and z");
  std::vector<Eigen::Vector3d> points;
  points.reserve(vertex->count);
  if (format == Format::Ascii) {
    for (std::size_t i = 0; i < skip_lines; ++i) std::getline(in, line);
    for (std::size_t i = 0; i < vertex->count; ++i) {
      if (!std::getline(in, line)) throw Error(path + ": PLY file ends before its vertices do");
      std::istringstream ls(line);
      std::vector<double> values(vertex->properties.size());
      for (double& v : values) {
        std::string token;
        ls >> token;
        if (!ls) throw Error(path + ": PLY vertex " + std::to_string(i) + ": too few values");
        try {
          v = std::stod(token);
        } catch (const std::exception&) {
          v = std::numeric_limits<double>::quiet_NaN();
          if (token != "nan" && token != "NaN" && token != "-nan")
            throw Error(path + ": PLY vertex " + std::to_string(i) + ": bad number '" + token +
                        "'");
        }
      }
      points.emplace_back(values[index[0]], values[index[1]], values[index[2]]);
    }
    return points;
  }
  in.ignore(static_cast<std::streamsize>(skip_bytes));
  const bool swap = format == Format::Big;
  std::vector<char> buffer(static_cast<std::size_t>(stride) * vertex->count);
  in.read(buffer.data(), static_cast<std::streamsize>(buffer.size()));
  if (static_cast<std::size_t>(in.gcount()) != buffer.size())
    throw Error(path + ": PLY file ends before its vertices do");
  for (std::size_t i = 0; i < vertex->count; ++i) {
    Eigen::Vector3d p;
    for (int a = 0; a < 3; ++a) {
      const int k = index[a];
      char bytes[8];
      std::memcpy(bytes, buffer.data() + i * stride + offset[k], size[k]);
      if (swap) std::reverse(bytes, bytes + size[k]);
      if (size[k] == 4) {
        float f;
        std::memcpy(&f, bytes, 4);
        p[a] = f;
      } else {
        double d;
        std::memcpy(&d, bytes, 8);
        p[a] = d;
      }
    }
    points.push_back(p);
  }
  return points;
}

std::vector<Eigen::Vector3d> readXyz(const std::string& path) {
  std::ifstream in(path);
  if (!in) throw Error(path + ": cannot open the point cloud");
  std::vector<Eigen::Vector3d> points;
  std::string line;
  std::size_t number = 0;
  while (std::getline(in, line)) {
    ++number;
    const auto first = line.find_first_not_of(" \t\r");
    if (first == std::string::npos || line[first] == '#') continue;
    std::istringstream ls(line);
    Eigen::Vector3d p;
    std::string token[3];
    ls >> token[0] >> token[1] >> token[2];
    if (!ls) throw Error(path + ": line " + std::to_string(number) + ": expected x y z");
    for (int a = 0; a < 3; ++a) {
      try {
        p[a] = std::stod(token[a]);
      } catch (const std::exception&) {
        throw Error(path + ": line " + std::to_string(number) + ": bad number '" + token[a] + "'");
      }
    }
    points.push_back(p);
  }
  return points;
}

}  // namespace

OctreeObstacle::OctreeObstacle() : impl_(std::make_unique<Impl>()) {}
OctreeObstacle::~OctreeObstacle() = default;
OctreeObstacle::OctreeObstacle(OctreeObstacle&&) noexcept = default;
OctreeObstacle& OctreeObstacle::operator=(OctreeObstacle&&) noexcept = default;

namespace {

/// Counts the occupied voxels, their box, and makes the FCL objects.
void finish(OctreeObstacle::Impl& d, const Eigen::Isometry3d& transform) {
  if (!transform.matrix().allFinite())
    throw Error(d.name + ": transform: expected finite entries, got a non-finite one");
  octomap::OcTree& tree = *d.tree;
  tree.updateInnerOccupancy();
  const unsigned depth = tree.getTreeDepth();
  d.occupied = 0;
  Eigen::Vector3d lo = Eigen::Vector3d::Constant(std::numeric_limits<double>::infinity());
  Eigen::Vector3d hi = -lo;
  for (auto it = tree.begin_leafs(), end = tree.end_leafs(); it != end; ++it) {
    if (!tree.isNodeOccupied(*it)) continue;
    d.occupied += std::size_t{1} << (3 * (depth - it.getDepth()));
    const double half = 0.5 * it.getSize();
    const Eigen::Vector3d c(it.getX(), it.getY(), it.getZ());
    lo = lo.cwiseMin(c - Eigen::Vector3d::Constant(half));
    hi = hi.cwiseMax(c + Eigen::Vector3d::Constant(half));
  }
  if (d.occupied == 0) throw Error(d.name + ": the octree has no occupied voxel");
  d.min = lo;
  d.max = hi;
  d.world_from_tree = transform;
  d.world_box.setEmpty();
  for (int k = 0; k < 8; ++k) {
    const Eigen::Vector3d corner((k & 1) ? hi.x() : lo.x(), (k & 2) ? hi.y() : lo.y(),
                                 (k & 4) ? hi.z() : lo.z());
    d.world_box.extend(transform * corner);
  }
  d.geometry = std::make_shared<fcl::OcTreed>(std::shared_ptr<const octomap::OcTree>(d.tree));
  d.geometry->computeLocalAABB();
  d.object = std::make_unique<fcl::CollisionObjectd>(d.geometry);
  fcl::Transform3d tf = fcl::Transform3d::Identity();
  tf.linear() = transform.linear();
  tf.translation() = transform.translation();
  d.object->setTransform(tf);
  d.object->computeAABB();
}

}  // namespace

OctreeObstacle OctreeObstacle::fromPoints(const std::vector<Eigen::Vector3d>& points,
                                          const OctreeLoadOptions& options,
                                          const std::string& name) {
  checkUnit(name, options.metres_per_unit);
  if (!(options.resolution > 0.0) || !std::isfinite(options.resolution))
    throw Error(name + ": resolution: expected a positive voxel edge (m), got " +
                std::to_string(options.resolution));
  if (points.empty()) throw Error(name + ": the point cloud is empty: no occupied voxel");
  OctreeObstacle out;
  Impl& d = *out.impl_;
  d.name = name;
  d.tree = std::make_shared<octomap::OcTree>(options.resolution);
  for (std::size_t i = 0; i < points.size(); ++i) {
    const Eigen::Vector3d p = points[i] * options.metres_per_unit;
    if (!p.allFinite())
      throw Error(name + ": point " + std::to_string(i) + ": expected finite coordinates");
    const octomap::point3d q(static_cast<float>(p.x()), static_cast<float>(p.y()),
                             static_cast<float>(p.z()));
    octomap::OcTreeKey key;
    if (!d.tree->coordToKeyChecked(q, key))
      throw Error(name + ": point " + std::to_string(i) +
                  ": outside the octree's range (+-32768 voxels)");
    d.tree->updateNode(key, true, true);
  }
  finish(d, options.transform);
  return out;
}

OctreeObstacle OctreeObstacle::load(const std::string& path, const OctreeLoadOptions& options) {
  checkUnit(path, options.metres_per_unit);
  if (!std::filesystem::is_regular_file(path)) throw Error(path + ": no such file");
  const std::string ext = lowerExtension(path);
  if (ext == ".ply" || ext == ".xyz") {
    if (!(options.resolution > 0.0) || !std::isfinite(options.resolution))
      throw Error(path +
                  ": resolution: expected a positive voxel edge (m) for a point cloud, got " +
                  std::to_string(options.resolution));
    return fromPoints(ext == ".ply" ? readPly(path) : readXyz(path), options, path);
  }
  if (ext != ".bt" && ext != ".ot")
    throw Error(path + ": unknown octree file type '" + ext +
                "' (expected .bt, .ot, .ply or .xyz)");
  if (options.resolution != 0.0)
    throw Error(path + ": resolution: an octree file carries its own; expected none, got " +
                std::to_string(options.resolution));
  OctreeObstacle out;
  Impl& d = *out.impl_;
  d.name = path;
  std::ifstream in(path, std::ios::binary);
  if (!in) throw Error(path + ": cannot open the octree file");
  if (ext == ".bt") {
    auto tree = std::make_shared<octomap::OcTree>(0.1);
    const CaptureCerr capture;
    if (!tree->readBinary(in))
      throw Error(path + ": not a readable binary OctoMap (.bt) file" + capture.said());
    d.tree = tree;
  } else {
    const CaptureCerr capture;
    std::unique_ptr<octomap::AbstractOcTree> tree(octomap::AbstractOcTree::read(in));
    if (!tree) throw Error(path + ": not a readable OctoMap (.ot) file" + capture.said());
    auto* oc = dynamic_cast<octomap::OcTree*>(tree.get());
    if (oc == nullptr)
      throw Error(path + ": expected an OcTree, got a " + tree->getTreeType() + " tree");
    tree.release();
    d.tree.reset(oc);
  }
  const double res = d.tree->getResolution();
  if (!(res > 0.0) || !std::isfinite(res))
    throw Error(path + ": the octree's resolution is not positive");
  // Keys stay, coordinates scale: exact scaling about the file's origin.
  if (options.metres_per_unit != 1.0) d.tree->setResolution(res * options.metres_per_unit);
  finish(d, options.transform);
  return out;
}

std::size_t OctreeObstacle::occupiedVoxels() const { return impl_->occupied; }
double OctreeObstacle::resolution() const { return impl_->tree->getResolution(); }
const Eigen::Isometry3d& OctreeObstacle::worldFromTree() const { return impl_->world_from_tree; }
Eigen::Vector3d OctreeObstacle::occupiedMin() const { return impl_->min; }
Eigen::Vector3d OctreeObstacle::occupiedMax() const { return impl_->max; }
const std::string& OctreeObstacle::name() const { return impl_->name; }

void OctreeObstacle::write(const std::string& path) const {
  const std::string ext = lowerExtension(path);
  std::ofstream out(path, std::ios::binary);
  if (!out) throw Error(path + ": cannot write the octree file");
  bool ok = false;
  const CaptureCerr capture;
  if (ext == ".bt") {
    ok = impl_->tree->writeBinaryConst(out);
  } else if (ext == ".ot") {
    ok = impl_->tree->write(out);
  } else {
    throw Error(path + ": unknown octree file type '" + ext + "' (expected .bt or .ot)");
  }
  out.close();
  if (!ok || !out) throw Error(path + ": cannot write the octree file" + capture.said());
}

}  // namespace cannula::environment

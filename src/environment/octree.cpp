/// \file
/// OctreeObstacle: OctoMap trees from files and point clouds (cannula::environment).

#include "cannula/environment/octree.hpp"

#include <algorithm>
#include <cctype>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <limits>
#include <sstream>
#include <system_error>

#include "cannula/error.hpp"
#include "cannula/io/atomic_file.hpp"
#include "cannula/io/length_unit.hpp"
#include "octree_impl.hpp"

namespace cannula::environment {
namespace {

// OctoMap's own file functions (readBinary, AbstractOcTree::read, writeBinary, write) report
// progress and errors on stderr (fprintf and std::cerr: the Debian build keeps its debug
// output). The library prints nothing, so the files are framed here: the header (the format
// OctoMap writes and reads) is parsed and written by this file, and only OctoMap's node
// serialisers, which print nothing, are called (readBinaryData / writeBinaryNode for .bt,
// readData / writeData for .ot; readBinaryData and readData print only when reading into a tree
// that already has nodes, which never happens here: the tree is new).

/// Whether the whole of `token` is one number (io::parseDecimal: no trailing characters, within
/// double's range; "nan" and "inf" parse, the points' own check refuses them), stored in
/// `value`. "50abc" or "1.5e" are not (std::stod alone stopped at the first bad character).
bool wholeNumber(const std::string& token, double& value) {
  return io::parseDecimal(token, value) == std::errc();
}

constexpr const char* kBinaryMagic = "# Octomap OcTree binary file";
constexpr const char* kFullMagic = "# Octomap OcTree file";

struct TreeHeader {
  std::string id;
  double resolution = 0.0;
  std::size_t size = 0;  ///< nodes the file says it holds
};

/// Reads the header of an OctoMap file up to and including its "data" line. The first line must
/// start with `magic`; then "id X", "res R", "size N" and '#' comment lines in any
/// order, as OctoMap's readHeader takes them. Throws cannula::Error naming `path`.
TreeHeader readTreeHeader(std::istream& in, const std::string& magic, const std::string& path) {
  std::string line;
  if (!std::getline(in, line) || line.compare(0, magic.size(), magic) != 0)
    throw Error(path + ": expected an OctoMap file starting with '" + magic + "', got another");
  TreeHeader h;
  std::string token;
  while (in >> token) {
    if (token == "data") {
      std::getline(in, line);             // the rest of the line: the nodes start on the next one
      if (h.id.empty()) h.id = "OcTree";  // files of OctoMap before 1.4 carry no id
      if (!(h.resolution > 0.0) || !std::isfinite(h.resolution))
        throw Error(path + ": the octree's resolution: expected a positive number in the header");
      return h;
    }
    if (token == "id") {
      in >> h.id;
    } else if (token == "res") {
      std::string value;
      in >> value;
      if (in &&
          !(wholeNumber(value, h.resolution) && h.resolution > 0.0 && std::isfinite(h.resolution)))
        throw Error(
            path +
            ": the OctoMap header's res: expected a voxel edge between 1e-9 and 1e3 m, got '" +
            value + "'");
    } else if (token == "size") {
      std::string value;
      in >> value;
      double count = 0.0;
      if (in && !(value.find_first_not_of("0123456789") == std::string::npos &&
                  wholeNumber(value, count) && count < 1e18))
        throw Error(path + ": the OctoMap header's size: expected a number of nodes, got '" +
                    value + "'");
      h.size = static_cast<std::size_t>(count);
    } else if (token[0] != '#') {
      throw Error(path + ": unknown keyword '" + token + "' in the OctoMap header");
    }
    if (!in) break;
    if (token[0] == '#') std::getline(in, line);
  }
  throw Error(path + ": the OctoMap header ends before its 'data' line");
}

/// Checks the node data of an OctoMap file before OctoMap reads it (OctoMap's readers recurse on
/// bytes they failed to read: a truncated file would send them on unbounded recursion): every
/// node complete, no node below the tree's depth. `binary`: the .bt encoding (2 bytes per inner
/// node, 2 bits per child: 11 a child with children); else the .ot one (a float log-odds and a
/// byte of child bits per node). Returns the number of nodes, or 0 when the data is cut short
/// or too deep.
std::size_t countNodes(const std::string& data, std::size_t& at, bool binary, unsigned depth,
                       unsigned max_depth) {
  if (depth > max_depth) return 0;
  std::size_t nodes = 1;
  if (binary) {
    if (data.size() - at < 2) return 0;
    const unsigned char bits[2] = {static_cast<unsigned char>(data[at]),
                                   static_cast<unsigned char>(data[at + 1])};
    at += 2;
    for (unsigned i = 0; i < 8; ++i) {
      const unsigned pair = (bits[i / 4] >> (2 * (i % 4))) & 3u;
      if (pair == 1u || pair == 2u) {
        if (depth + 1 > max_depth) return 0;
        ++nodes;  // a leaf
      } else if (pair == 3u) {
        const std::size_t below = countNodes(data, at, binary, depth + 1, max_depth);
        if (below == 0) return 0;
        nodes += below;
      }
    }
    return nodes;
  }
  if (data.size() - at < sizeof(float) + 1) return 0;
  const auto children = static_cast<unsigned char>(data[at + sizeof(float)]);
  at += sizeof(float) + 1;
  for (unsigned i = 0; i < 8; ++i) {
    if (((children >> i) & 1u) == 0) continue;
    const std::size_t below = countNodes(data, at, binary, depth + 1, max_depth);
    if (below == 0) return 0;
    nodes += below;
  }
  return nodes;
}

/// The header OctoMap writes (first line `magic`).
void writeTreeHeader(std::ostream& out, const std::string& magic, const octomap::OcTree& tree) {
  out << magic << "\n# (feel free to add / change comments, but leave the first line as it is!)"
      << "\n#\n";
  out << "id " << tree.getTreeType() << '\n';
  out << "size " << tree.size() << '\n';
  out.precision(17);
  out << "res " << tree.getResolution() << '\n';
  out << "data\n";
}

std::string lowerExtension(const std::string& path) {
  std::string ext = std::filesystem::path(path).extension().string();
  std::transform(ext.begin(), ext.end(), ext.begin(),
                 [](unsigned char ch) { return static_cast<char>(std::tolower(ch)); });
  return ext;
}

void checkUnit(const std::string& name, double metres_per_unit) {
  if (!(metres_per_unit > 0.0) || !std::isfinite(metres_per_unit)) {
    throw Error(name + ": metres_per_unit: expected a positive finite number, got " +
                cannula::numberText(metres_per_unit));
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
        if (!wholeNumber(token, v))
          throw Error(path + ": PLY vertex " + std::to_string(i) + ": bad number '" + token + "'");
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
    for (int a = 0; a < 3; ++a)
      if (!wholeNumber(token[a], p[a]))
        throw Error(path + ": line " + std::to_string(number) + ": bad number '" + token[a] + "'");
    points.push_back(p);
  }
  return points;
}

}  // namespace

OctreeObstacle::OctreeObstacle() : impl_(std::make_shared<Impl>()) {}
OctreeObstacle::~OctreeObstacle() = default;
OctreeObstacle::OctreeObstacle(const OctreeObstacle&) = default;
OctreeObstacle& OctreeObstacle::operator=(const OctreeObstacle&) = default;
OctreeObstacle::OctreeObstacle(OctreeObstacle&&) noexcept = default;
OctreeObstacle& OctreeObstacle::operator=(OctreeObstacle&&) noexcept = default;

namespace {

/// Counts the occupied voxels, their box, and makes the FCL objects.
void finish(detail::OctreeObstacleImpl& d, const Eigen::Isometry3d& transform) {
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
                cannula::numberText(options.resolution));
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
  if (!std::filesystem::is_regular_file(path))
    throw Error(path + (std::filesystem::exists(path) ? ": not a regular file (a directory?)"
                                                      : ": no such file"));
  const std::string ext = lowerExtension(path);
  if (ext == ".ply" || ext == ".xyz") {
    if (!(options.resolution > 0.0) || !std::isfinite(options.resolution))
      throw Error(path +
                  ": resolution: expected a positive voxel edge (m) for a point cloud, got " +
                  cannula::numberText(options.resolution));
    return fromPoints(ext == ".ply" ? readPly(path) : readXyz(path), options, path);
  }
  if (ext != ".bt" && ext != ".ot")
    throw Error(path + ": unknown octree file type '" + ext +
                "' (expected .bt, .ot, .ply or .xyz)");
  if (options.resolution != 0.0)
    throw Error(path + ": resolution: an octree file carries its own; expected none, got " +
                cannula::numberText(options.resolution));
  OctreeObstacle out;
  Impl& d = *out.impl_;
  d.name = path;
  std::string bytes;
  {
    std::ifstream file(path, std::ios::binary);
    if (!file) throw Error(path + ": cannot open the octree file");
    bytes.assign(std::istreambuf_iterator<char>(file), std::istreambuf_iterator<char>());
    if (file.bad()) throw Error(path + ": cannot read the octree file");
  }
  std::istringstream in(bytes, std::ios::binary);
  const bool binary = ext == ".bt";
  const TreeHeader header = readTreeHeader(in, binary ? kBinaryMagic : kFullMagic, path);
  if (header.id != "OcTree")
    throw Error(path + ": expected an OcTree, got a " + header.id + " tree");
  d.tree = std::make_shared<octomap::OcTree>(header.resolution);
  const std::string kind = binary ? "binary OctoMap (.bt)" : "OctoMap (.ot)";
  if (header.size > 0) {  // as OctoMap: a tree of size 0 has no node data
    std::size_t at = in.good() ? static_cast<std::size_t>(in.tellg()) : bytes.size();
    const std::size_t nodes = countNodes(bytes, at, binary, 0, d.tree->getTreeDepth());
    if (nodes == 0)
      throw Error(path + ": not a readable " + kind +
                  " file: its node data is cut short or deeper than the tree");
    if (nodes != header.size)
      throw Error(path + ": not a readable " + kind + " file: its header says " +
                  std::to_string(header.size) + " nodes, its data holds " + std::to_string(nodes));
    // OctoMap's writers end the file with the tree's last node: anything after it (a second
    // tree appended, another file's tail) is not part of this one.
    if (bytes.find_first_not_of(" \t\r\n", at) != std::string::npos)
      throw Error(path + ": not a readable " + kind +
                  " file: " + std::to_string(bytes.size() - at) +
                  " bytes follow the tree's last node (two trees in one file?)");
    if (binary) {
      d.tree->readBinaryData(in);
    } else {
      d.tree->readData(in);
    }
    if (in.fail()) throw Error(path + ": not a readable " + kind + " file");
  }
  const double res = d.tree->getResolution();
  if (!(res > 0.0) || !std::isfinite(res))
    throw Error(path + ": the octree's resolution is not positive");
  // A voxel between 1 nm and 1 km: outside that, OctoMap's 2^16-voxel key range overflows to
  // infinite or underflows to denormal coordinates and the boxes FCL gets are meaningless.
  const double res_m = res * options.metres_per_unit;
  if (!(res_m >= 1e-9 && res_m <= 1e3)) {
    std::ostringstream m;
    m << path << ": the octree's resolution: expected a voxel edge between 1e-9 and 1e3 m, got "
      << res_m << " m";
    throw Error(m.str());
  }
  // Keys stay, coordinates scale: exact scaling about the file's origin.
  if (options.metres_per_unit != 1.0) d.tree->setResolution(res_m);
  finish(d, options.transform);
  return out;
}

std::size_t OctreeObstacle::occupiedVoxels() const { return impl_->occupied; }
double OctreeObstacle::resolution() const { return impl_->tree->getResolution(); }
const Eigen::Isometry3d& OctreeObstacle::worldFromTree() const { return impl_->world_from_tree; }
Eigen::Vector3d OctreeObstacle::occupiedMin() const { return impl_->min; }
Eigen::Vector3d OctreeObstacle::occupiedMax() const { return impl_->max; }
const std::string& OctreeObstacle::name() const { return impl_->name; }

bool OctreeObstacle::freeSpaceWithin(const Eigen::Vector3d& point, double radius) const {
  if (!point.allFinite() || !(radius >= 0.0) || !std::isfinite(radius))
    throw Error(impl_->name +
                ": freeSpaceWithin: expected a finite point and a finite radius >= 0");
  const octomap::OcTree& tree = *impl_->tree;
  const double res = tree.getResolution();
  const Eigen::Vector3d p = impl_->world_from_tree.inverse() * point;
  const double reach = std::ceil(radius / res) + 1.0;
  if (!(std::pow(2.0 * reach + 1.0, 3) <= 1e6))
    throw Error(impl_->name + ": freeSpaceWithin: radius " + cannula::numberText(radius) +
                " m spans too many voxels of " + cannula::numberText(res) + " m");
  octomap::OcTreeKey centre;
  if (!tree.coordToKeyChecked(octomap::point3d(p.x(), p.y(), p.z()), centre)) return true;
  const int n = static_cast<int>(reach);
  for (int dz = -n; dz <= n; ++dz) {
    for (int dy = -n; dy <= n; ++dy) {
      for (int dx = -n; dx <= n; ++dx) {
        const int k[3] = {centre[0] + dx, centre[1] + dy, centre[2] + dz};
        if (std::min({k[0], k[1], k[2]}) < 0 || std::max({k[0], k[1], k[2]}) > 0xffff)
          return true;  // beyond the tree's range: nothing is occupied there
        const octomap::OcTreeKey key(static_cast<octomap::key_type>(k[0]),
                                     static_cast<octomap::key_type>(k[1]),
                                     static_cast<octomap::key_type>(k[2]));
        const octomap::point3d c = tree.keyToCoord(key);
        const Eigen::Vector3d gap =
            ((p - Eigen::Vector3d(c.x(), c.y(), c.z())).cwiseAbs().array() - 0.5 * res)
                .cwiseMax(0.0)
                .matrix();
        if (gap.norm() > radius) continue;
        const octomap::OcTreeNode* node = tree.search(key);
        if (node == nullptr || !tree.isNodeOccupied(node)) return true;
      }
    }
  }
  return false;
}

std::vector<OctreeObstacle::Leaf> OctreeObstacle::occupiedLeaves(std::size_t max_leaves) const {
  const octomap::OcTree& tree = *impl_->tree;
  std::size_t count = 0;
  for (auto it = tree.begin_leafs(), end = tree.end_leafs(); it != end; ++it)
    if (tree.isNodeOccupied(*it)) ++count;
  if (count > max_leaves)
    throw Error(impl_->name + ": " + std::to_string(count) + " occupied leaves, more than " +
                std::to_string(max_leaves));
  std::vector<Leaf> leaves;
  leaves.reserve(count);
  for (auto it = tree.begin_leafs(), end = tree.end_leafs(); it != end; ++it) {
    if (!tree.isNodeOccupied(*it)) continue;
    const octomap::point3d c = it.getCoordinate();
    leaves.push_back({Eigen::Vector3d(c.x(), c.y(), c.z()), it.getSize()});
  }
  return leaves;
}

void OctreeObstacle::write(const std::string& path) const {
  const std::string ext = lowerExtension(path);
  if (ext != ".bt" && ext != ".ot")
    throw Error(path + ": unknown octree file type '" + ext + "' (expected .bt or .ot)");
  const octomap::OcTree& tree = *impl_->tree;
  std::ostringstream out(std::ios::binary);
  if (ext == ".bt") {
    writeTreeHeader(out, kBinaryMagic, tree);
    if (tree.getRoot() != nullptr) tree.writeBinaryNode(out, tree.getRoot());
  } else {
    writeTreeHeader(out, kFullMagic, tree);
    tree.writeData(out);
  }
  if (!out) throw Error(path + ": cannot write the octree file: serialising the tree failed");
  io::writeFileAtomically(path, out.str());
}

}  // namespace cannula::environment

#include "cannula/environment/airway_generator.hpp"

#include <Eigen/Geometry>
#include <algorithm>
#include <array>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <limits>
#include <random>
#include <sstream>
#include <unordered_map>

#include "cannula/constants.hpp"
#include "cannula/error.hpp"

namespace cannula::environment {
namespace {

constexpr double kDeg = kPi / 180.0;

std::string num(double v) {
  std::ostringstream s;
  s << v;
  return s.str();
}

void requirePositive(double v, const std::string& what) {
  if (!(v > 0.0) || !std::isfinite(v)) {
    throw Error(what + ": expected a positive finite number, got " + num(v));
  }
}

void requireFinite(double v, const std::string& what) {
  if (!std::isfinite(v)) throw Error(what + ": expected a finite number, got " + num(v));
}

// A uniform number in [-1, 1] from the generator, the same on every standard library
// (std::uniform_real_distribution's algorithm is implementation-defined).
double symmetricUnit(std::mt19937_64& rng) {
  const double u = static_cast<double>(rng() >> 11) * (1.0 / 9007199254740992.0);  // [0, 1)
  return 2.0 * u - 1.0;
}

// The exact signed distance to a round cone (I. Quilez's sdRoundCone), with the precomputed
// terms that depend only on the segment.
struct RoundCone {
  Eigen::Vector3d a, ba;
  double r1 = 0.0, r2 = 0.0, l2 = 0.0, rr = 0.0, a2 = 0.0, il2 = 0.0;
  bool sphere = false;  // one end sphere holds the other: the larger sphere only
  Eigen::Vector3d centre;
  double radius = 0.0;

  explicit RoundCone(const AirwaySegment& s)
      : a(s.a), ba(s.b - s.a), r1(s.radius_a), r2(s.radius_b) {
    l2 = ba.squaredNorm();
    rr = r1 - r2;
    a2 = l2 - rr * rr;
    if (!(a2 > 1e-24 * std::max(l2, 1e-30))) {
      sphere = true;
      centre = r1 >= r2 ? s.a : s.b;
      radius = std::max(r1, r2);
    } else {
      il2 = 1.0 / l2;
    }
  }

  double distance(const Eigen::Vector3d& p) const {
    if (sphere) return (p - centre).norm() - radius;
    const Eigen::Vector3d pa = p - a;
    const double y = pa.dot(ba);
    const double z = y - l2;
    const double x2 = (pa * l2 - ba * y).squaredNorm();
    const double y2 = y * y * l2;
    const double z2 = z * z * l2;
    const double k = (rr > 0.0 ? 1.0 : (rr < 0.0 ? -1.0 : 0.0)) * rr * rr * x2;
    const double sz = z > 0.0 ? 1.0 : (z < 0.0 ? -1.0 : 0.0);
    const double sy = y > 0.0 ? 1.0 : (y < 0.0 ? -1.0 : 0.0);
    if (sz * a2 * z2 > k) return std::sqrt(x2 + z2) * il2 - r2;
    if (sy * a2 * y2 < k) return std::sqrt(x2 + y2) * il2 - r1;
    return (std::sqrt(x2 * a2 * il2) + y * rr) * il2 - r1;
  }

  Eigen::AlignedBox3d bounds(const AirwaySegment& s) const {
    Eigen::AlignedBox3d box;
    box.extend(s.a - Eigen::Vector3d::Constant(s.radius_a));
    box.extend(s.a + Eigen::Vector3d::Constant(s.radius_a));
    box.extend(s.b - Eigen::Vector3d::Constant(s.radius_b));
    box.extend(s.b + Eigen::Vector3d::Constant(s.radius_b));
    return box;
  }
};

void checkTree(const AirwayTree& tree) {
  if (tree.segments.empty()) throw Error("airway tree: expected at least one segment, got none");
  for (std::size_t i = 0; i < tree.segments.size(); ++i) {
    const AirwaySegment& s = tree.segments[i];
    const std::string name = "airway tree: segment " + std::to_string(i);
    if (!s.a.allFinite() || !s.b.allFinite()) {
      throw Error(name + ": expected finite end points, got a non-finite coordinate");
    }
    requirePositive(s.radius_a, name + ": radius_a");
    requirePositive(s.radius_b, name + ": radius_b");
  }
}

void grow(const BronchialTreeOptions& o, std::mt19937_64& rng, const Eigen::Vector3d& start,
          const Eigen::Vector3d& dir, const Eigen::Vector3d& side, int generation,
          AirwayTree& tree) {
  const double radius = 0.5 * o.diameters[static_cast<std::size_t>(generation)];
  const Eigen::Vector3d end = start + o.lengths[static_cast<std::size_t>(generation)] * dir;
  tree.segments.push_back({start, end, radius, radius, generation});
  if (generation >= o.generations) return;
  double right = 0.0;
  double left = 0.0;
  if (generation == 0) {
    right = o.right_main_angle_deg;
    left = o.left_main_angle_deg;
  } else {
    right = o.branch_angle_deg + o.asymmetry_deg * symmetricUnit(rng);
    left = o.branch_angle_deg + o.asymmetry_deg * symmetricUnit(rng);
  }
  // The children branch in the plane of dir and side; theirs is turned by 90 degrees.
  const Eigen::Vector3d next_side = dir.cross(side).normalized();
  const Eigen::Vector3d d_right =
      (std::cos(right * kDeg) * dir - std::sin(right * kDeg) * side).normalized();
  const Eigen::Vector3d d_left =
      (std::cos(left * kDeg) * dir + std::sin(left * kDeg) * side).normalized();
  grow(o, rng, end, d_right, next_side, generation + 1, tree);
  grow(o, rng, end, d_left, next_side, generation + 1, tree);
}

// Little-endian binary output of STL fields.
void putFloat(std::string& out, float v) {
  std::uint32_t bits = 0;
  std::memcpy(&bits, &v, sizeof bits);
  for (int i = 0; i < 4; ++i) out.push_back(static_cast<char>((bits >> (8 * i)) & 0xffu));
}

void putUint32(std::string& out, std::uint32_t v) {
  for (int i = 0; i < 4; ++i) out.push_back(static_cast<char>((v >> (8 * i)) & 0xffu));
}

}  // namespace

AirwayTree bronchialTree(const BronchialTreeOptions& options) {
  const std::size_t n = options.diameters.size();
  if (n == 0 || options.lengths.size() != n) {
    throw Error(
        "bronchial tree: diameters and lengths: expected two non-empty tables of one size, "
        "got " +
        std::to_string(n) + " and " + std::to_string(options.lengths.size()));
  }
  if (options.generations < 0 || options.generations >= static_cast<int>(n)) {
    throw Error("bronchial tree: generations: expected an integer in [0, " + std::to_string(n - 1) +
                "], got " + std::to_string(options.generations));
  }
  for (std::size_t g = 0; g < n; ++g) {
    requirePositive(options.diameters[g], "bronchial tree: diameters[" + std::to_string(g) + "]");
    requirePositive(options.lengths[g], "bronchial tree: lengths[" + std::to_string(g) + "]");
  }
  requireFinite(options.right_main_angle_deg, "bronchial tree: right_main_angle_deg");
  requireFinite(options.left_main_angle_deg, "bronchial tree: left_main_angle_deg");
  requireFinite(options.branch_angle_deg, "bronchial tree: branch_angle_deg");
  requireFinite(options.asymmetry_deg, "bronchial tree: asymmetry_deg");
  AirwayTree tree;
  std::mt19937_64 rng(options.seed);
  grow(options, rng, Eigen::Vector3d::Zero(), Eigen::Vector3d::UnitZ(), Eigen::Vector3d::UnitX(), 0,
       tree);
  return tree;
}

AirwayTree tortuousTube(const TortuousTubeOptions& o) {
  requirePositive(o.radius, "tortuous tube: radius");
  requirePositive(o.length, "tortuous tube: length");
  requirePositive(o.min_bend_radius, "tortuous tube: min_bend_radius");
  requirePositive(o.step, "tortuous tube: step");
  requireFinite(o.plane_jitter_deg, "tortuous tube: plane_jitter_deg");
  if (!(o.straight_start >= 0.0) || !(o.straight_start < o.length)) {
    throw Error("tortuous tube: straight_start: expected a number in [0, length = " +
                num(o.length) + "), got " + num(o.straight_start));
  }
  if (!(o.min_bend_radius > o.radius)) {
    throw Error("tortuous tube: min_bend_radius: expected more than the radius " + num(o.radius) +
                ", got " + num(o.min_bend_radius));
  }
  if (o.bends < 1) {
    throw Error("tortuous tube: bends: expected at least 1, got " + std::to_string(o.bends));
  }
  const double kappa_max = 1.0 / o.min_bend_radius;
  const double bend_length = (o.length - o.straight_start) / o.bends;
  const int samples = std::max(1, static_cast<int>(std::ceil(o.length / o.step)));
  const double ds = o.length / samples;
  constexpr int kSub = 64;  // integration substeps per sample (midpoint curvature, exact turns)
  std::mt19937_64 rng(o.seed);
  std::vector<double> plane_turn(static_cast<std::size_t>(o.bends), 0.0);
  for (int j = 1; j < o.bends; ++j) {
    plane_turn[static_cast<std::size_t>(j)] =
        (90.0 + o.plane_jitter_deg * symmetricUnit(rng)) * kDeg;
  }

  Eigen::Vector3d p = Eigen::Vector3d::Zero();
  Eigen::Vector3d t = Eigen::Vector3d::UnitZ();
  Eigen::Vector3d nrm = Eigen::Vector3d::UnitX();
  int bend = 0;
  AirwayTree tree;
  for (int i = 0; i < samples; ++i) {
    const Eigen::Vector3d start = p;
    for (int k = 0; k < kSub; ++k) {
      const double h = ds / kSub;
      const double s = (i * kSub + k + 0.5) * h;
      double kappa = 0.0;
      if (s > o.straight_start) {
        const int j = std::min(o.bends - 1, static_cast<int>((s - o.straight_start) / bend_length));
        while (bend < j) {  // turn the bend plane about the tangent
          ++bend;
          nrm = Eigen::AngleAxisd(plane_turn[static_cast<std::size_t>(bend)], t) * nrm;
        }
        const double u = (s - o.straight_start - j * bend_length) / bend_length;
        const double sn = std::sin(kPi * u);
        kappa = kappa_max * sn * sn;
      }
      // A circular arc of curvature kappa and length h in the plane of t and nrm.
      const double angle = kappa * h;
      if (angle > 0.0) {
        const Eigen::Vector3d chord_dir = std::cos(0.5 * angle) * t + std::sin(0.5 * angle) * nrm;
        const double chord = 2.0 * std::sin(0.5 * angle) / kappa;
        p += chord * chord_dir;
        const Eigen::Vector3d t_new = std::cos(angle) * t + std::sin(angle) * nrm;
        nrm = (-std::sin(angle) * t + std::cos(angle) * nrm).normalized();
        t = t_new.normalized();
      } else {
        p += h * t;
      }
    }
    tree.segments.push_back({start, p, o.radius, o.radius, 0});
  }
  return tree;
}

double airwaySignedDistance(const AirwayTree& tree, const Eigen::Vector3d& point) {
  checkTree(tree);
  double best = std::numeric_limits<double>::infinity();
  for (const AirwaySegment& s : tree.segments) best = std::min(best, RoundCone(s).distance(point));
  return best;
}

TriangleMesh airwayMesh(const AirwayTree& tree, double resolution) {
  checkTree(tree);
  requirePositive(resolution, "airway mesh: resolution");
  const double h = resolution;
  const double margin = 3.0 * h;  // > sqrt(3) h: exact samples wherever a cell changes sign
  std::vector<RoundCone> cones;
  Eigen::AlignedBox3d all;
  std::vector<Eigen::AlignedBox3d> boxes;
  for (const AirwaySegment& s : tree.segments) {
    cones.emplace_back(s);
    boxes.push_back(cones.back().bounds(s));
    all.extend(boxes.back());
  }
  const Eigen::Vector3d origin = all.min() - Eigen::Vector3d::Constant(margin + h);
  const Eigen::Vector3d span = all.max() - all.min() + Eigen::Vector3d::Constant(2 * (margin + h));
  std::array<long long, 3> dims{};
  double total = 1.0;
  for (int k = 0; k < 3; ++k) {
    dims[static_cast<std::size_t>(k)] = static_cast<long long>(std::ceil(span[k] / h)) + 1;
    total *= static_cast<double>(dims[static_cast<std::size_t>(k)]);
  }
  if (total > 4e8) {
    throw Error("airway mesh: resolution: expected a grid of at most 4e8 nodes, got " + num(total) +
                " at resolution " + num(h) + " m");
  }
  const long long nx = dims[0], ny = dims[1], nz = dims[2];
  auto index = [&](long long i, long long j, long long k) { return (k * ny + j) * nx + i; };
  auto position = [&](long long i, long long j, long long k) {
    return Eigen::Vector3d(origin.x() + i * h, origin.y() + j * h, origin.z() + k * h);
  };

  // Samples: the union's signed distance near the segments, +margin (outside) elsewhere.
  std::vector<float> value(static_cast<std::size_t>(nx * ny * nz), static_cast<float>(margin));
  for (std::size_t c = 0; c < cones.size(); ++c) {
    std::array<long long, 3> lo{}, hi{};
    for (int k = 0; k < 3; ++k) {
      const std::size_t kk = static_cast<std::size_t>(k);
      lo[kk] = std::max(
          0LL, static_cast<long long>(std::floor((boxes[c].min()[k] - margin - origin[k]) / h)));
      hi[kk] =
          std::min(dims[kk] - 1,
                   static_cast<long long>(std::ceil((boxes[c].max()[k] + margin - origin[k]) / h)));
    }
    for (long long k = lo[2]; k <= hi[2]; ++k) {
      for (long long j = lo[1]; j <= hi[1]; ++j) {
        for (long long i = lo[0]; i <= hi[0]; ++i) {
          float& v = value[static_cast<std::size_t>(index(i, j, k))];
          v = std::min(v, static_cast<float>(cones[c].distance(position(i, j, k))));
        }
      }
    }
  }
  // No sample on the surface: vertices never coincide with grid nodes (no degenerate triangle).
  const float snap = static_cast<float>(1e-3 * h);
  for (float& v : value) {
    if (v > -snap && v < snap) v = snap;
  }

  // Marching tetrahedra on the Kuhn decomposition: 6 tetrahedra 0 -> e_p0 -> e_p0 + e_p1 -> 7
  // around the cube's main diagonal. Corner c has offset (c & 1, (c >> 1) & 1, (c >> 2) & 1);
  // the decomposition of a face is the same from both cubes, so the surface is closed.
  static constexpr int kPerm[6][3] = {{0, 1, 2}, {0, 2, 1}, {1, 0, 2},
                                      {1, 2, 0}, {2, 0, 1}, {2, 1, 0}};
  TriangleMesh mesh;
  std::unordered_map<std::uint64_t, int> edge_vertex;
  const long long corner_offset[8] = {0,       1,           nx,           nx + 1,
                                      nx * ny, nx * ny + 1, nx * ny + nx, nx * ny + nx + 1};
  auto edgeVertex = [&](long long base, int ca, int cb, const std::array<float, 8>& f) {
    if (ca > cb) std::swap(ca, cb);  // cb's corner bits contain ca's in a Kuhn tetrahedron
    const long long na = base + corner_offset[ca];
    const std::uint64_t key =
        static_cast<std::uint64_t>(na) * 8u + static_cast<std::uint64_t>(cb - ca);
    auto it = edge_vertex.find(key);
    if (it != edge_vertex.end()) return it->second;
    const long long k = na / (nx * ny);
    const long long j = (na / nx) % ny;
    const long long i = na % nx;
    const Eigen::Vector3d pa = position(i, j, k);
    const Eigen::Vector3d pb =
        pa + h * Eigen::Vector3d((cb - ca) & 1, ((cb - ca) >> 1) & 1, ((cb - ca) >> 2) & 1);
    const double fa = f[static_cast<std::size_t>(ca)];
    const double fb = f[static_cast<std::size_t>(cb)];
    const double t = fa / (fa - fb);
    const int id = static_cast<int>(mesh.vertices.size());
    mesh.vertices.push_back(pa + t * (pb - pa));
    edge_vertex.emplace(key, id);
    return id;
  };
  auto emit = [&](int v0, int v1, int v2, const Eigen::Vector3d& outward) {
    const Eigen::Vector3d& p0 = mesh.vertices[static_cast<std::size_t>(v0)];
    const Eigen::Vector3d n = (mesh.vertices[static_cast<std::size_t>(v1)] - p0)
                                  .cross(mesh.vertices[static_cast<std::size_t>(v2)] - p0);
    if (n.dot(outward) >= 0.0) {
      mesh.triangles.push_back({v0, v1, v2});
    } else {
      mesh.triangles.push_back({v0, v2, v1});
    }
  };

  for (long long k = 0; k + 1 < nz; ++k) {
    for (long long j = 0; j + 1 < ny; ++j) {
      for (long long i = 0; i + 1 < nx; ++i) {
        const long long base = index(i, j, k);
        std::array<float, 8> f{};
        int inside = 0;
        for (int c = 0; c < 8; ++c) {
          f[static_cast<std::size_t>(c)] = value[static_cast<std::size_t>(base + corner_offset[c])];
          inside += f[static_cast<std::size_t>(c)] < 0.0f ? 1 : 0;
        }
        if (inside == 0 || inside == 8) continue;
        for (const auto& perm : kPerm) {
          const std::array<int, 4> tet = {0, 1 << perm[0], (1 << perm[0]) | (1 << perm[1]), 7};
          std::array<int, 4> in{}, out{};
          int n_in = 0, n_out = 0;
          Eigen::Vector3d c_in = Eigen::Vector3d::Zero(), c_out = Eigen::Vector3d::Zero();
          for (int c : tet) {
            const Eigen::Vector3d off(c & 1, (c >> 1) & 1, (c >> 2) & 1);
            if (f[static_cast<std::size_t>(c)] < 0.0f) {
              in[static_cast<std::size_t>(n_in++)] = c;
              c_in += off;
            } else {
              out[static_cast<std::size_t>(n_out++)] = c;
              c_out += off;
            }
          }
          if (n_in == 0 || n_out == 0) continue;
          // From the inside corners towards the outside ones: the outward side of the surface
          // (the gradient of the linear interpolant has a positive component along it).
          const Eigen::Vector3d outward = c_out / n_out - c_in / n_in;
          if (n_in == 1 || n_out == 1) {
            const int apex = n_in == 1 ? in[0] : out[0];
            const std::array<int, 4>& others = n_in == 1 ? out : in;
            emit(edgeVertex(base, apex, others[0], f), edgeVertex(base, apex, others[1], f),
                 edgeVertex(base, apex, others[2], f), outward);
          } else {
            // A planar convex quad around i0j0, i0j1, i1j1, i1j0; split on the shorter diagonal.
            const int q[4] = {
                edgeVertex(base, in[0], out[0], f), edgeVertex(base, in[0], out[1], f),
                edgeVertex(base, in[1], out[1], f), edgeVertex(base, in[1], out[0], f)};
            auto at = [&](int v) { return mesh.vertices[static_cast<std::size_t>(v)]; };
            if ((at(q[0]) - at(q[2])).squaredNorm() <= (at(q[1]) - at(q[3])).squaredNorm()) {
              emit(q[0], q[1], q[2], outward);
              emit(q[0], q[2], q[3], outward);
            } else {
              emit(q[1], q[2], q[3], outward);
              emit(q[1], q[3], q[0], outward);
            }
          }
        }
      }
    }
  }
  validateMesh(mesh, "airway mesh");  // a degenerate triangle here would be a bug
  return mesh;
}

void writeBinaryStl(const TriangleMesh& mesh, const std::string& path, double metres_per_unit) {
  requirePositive(metres_per_unit, path + ": metres_per_unit");
  if (mesh.triangles.size() > 0xffffffffu) {
    throw Error(path + ": expected at most 2^32 - 1 triangles for STL, got " +
                std::to_string(mesh.triangles.size()));
  }
  std::string data;
  data.reserve(84 + 50 * mesh.triangles.size());
  std::string header = "binary STL written by cannula (units: " + num(metres_per_unit) + " m)";
  header.resize(80, ' ');
  data += header;
  putUint32(data, static_cast<std::uint32_t>(mesh.triangles.size()));
  const double scale = 1.0 / metres_per_unit;
  for (std::size_t t = 0; t < mesh.triangles.size(); ++t) {
    Eigen::Vector3d p[3];
    for (int k = 0; k < 3; ++k) {
      const int v = mesh.triangles[t][static_cast<std::size_t>(k)];
      if (v < 0 || static_cast<std::size_t>(v) >= mesh.vertices.size()) {
        throw Error(path + ": triangle " + std::to_string(t) + " indexes vertex " +
                    std::to_string(v) + ": expected an index in [0, " +
                    std::to_string(mesh.vertices.size()) + ")");
      }
      p[k] = mesh.vertices[static_cast<std::size_t>(v)] * scale;
    }
    Eigen::Vector3d n = (p[1] - p[0]).cross(p[2] - p[0]);
    if (n.norm() > 0.0) n.normalize();
    for (int k = 0; k < 3; ++k) putFloat(data, static_cast<float>(n[k]));
    for (const auto& q : p) {
      for (int k = 0; k < 3; ++k) putFloat(data, static_cast<float>(q[k]));
    }
    data.push_back('\0');
    data.push_back('\0');
  }

  namespace fs = std::filesystem;
  const fs::path target(path);
  fs::path temp = target;
  temp += ".tmp-" + std::to_string(std::random_device{}() % 1000000u);
  bool ok = false;
  {
    std::ofstream out(temp, std::ios::binary | std::ios::trunc);
    if (out) {
      out.write(data.data(), static_cast<std::streamsize>(data.size()));
      out.close();
      ok = !out.fail();
    }
  }
  std::error_code ec;
  if (ok) {
    fs::rename(temp, target, ec);
    if (!ec) return;
  }
  fs::remove(temp, ec);
  throw Error(path + ": cannot write the STL file (temporary " + temp.string() +
              "): expected a writable directory");
}

}  // namespace cannula::environment

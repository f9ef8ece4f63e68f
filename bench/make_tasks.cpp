// Writes environments/airways/bronchial_tree_tasks.json: synthetic planning tasks in the shipped
// bronchial tree, in the layout of the Med-MPD tasks.json (see environments/airways/README.md,
// "Planning tasks"). Deterministic: the tasks follow from the centreline CSV by fixed rules.
//
//     make_tasks [--centreline CSV] [--out JSON]
//
// Rules (all lengths in mm, world frame of the tree):
//   - base poses on the centreline: in each main bronchus (generation 1) 15 mm before its end
//     (the generation-2 branching), and in each generation-2 bronchus 10 mm before its end (a
//     thin bronchoscope wedged there: 8.3 mm lumen); z axis = the
//     segment's direction (towards the target), x axis = world +x made orthogonal to z
//     (Gram-Schmidt; world +y when |z . x| > 0.9), y = z cross x: the rule of the real tasks;
//   - targets at the midpoint of a branch's centreline segment:
//       from each main bronchus: both generation-2 children and the first child's first child
//       (generation 3);
//       from each generation-2 bronchus: one generation-4 grandchild (of the first
//       generation-2 child its first grandchild, of the second the second child's first child).
//     So 10 tasks: 4 of generation 2 and 2 of generation 3 from the main bronchi (24.5 and
//     37.8 mm of centreline), 4 of generation 4 from generation 2 (24 mm, two branchings).
#include <Eigen/Geometry>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <iostream>
#include <sstream>
#include <string>
#include <vector>

#ifndef CANNULA_SOURCE_DIR
#define CANNULA_SOURCE_DIR "."
#endif

namespace {

struct Segment {
  Eigen::Vector3d a, b;  // mm
  double radius = 0.0;   // mm
  int generation = 0;
  int parent = -1;
  std::vector<int> children;
  double length() const { return (b - a).norm(); }
  Eigen::Vector3d dir() const { return (b - a).normalized(); }
};

std::vector<Segment> readCentreline(const std::string& path) {
  std::ifstream in(path);
  if (!in) throw std::runtime_error(path + ": cannot open the centreline CSV");
  std::string line;
  std::getline(in, line);  // header
  std::vector<Segment> segs;
  while (std::getline(in, line)) {
    if (line.empty()) continue;
    std::stringstream s(line);
    double x, y, z, r;
    int seg, gen;
    char c;
    s >> x >> c >> y >> c >> z >> c >> r >> c >> seg >> c >> gen;
    if (!s) throw std::runtime_error(path + ": bad row: " + line);
    if (seg >= static_cast<int>(segs.size())) segs.resize(seg + 1);
    Segment& g = segs[seg];
    if (g.radius == 0.0) {
      g.a = {x, y, z};
      g.radius = r;
      g.generation = gen;
    } else {
      g.b = {x, y, z};
    }
  }
  for (std::size_t i = 0; i < segs.size(); ++i)
    for (std::size_t j = 0; j < segs.size(); ++j)
      if (segs[j].generation == segs[i].generation + 1 && (segs[j].a - segs[i].b).norm() < 1e-6) {
        segs[j].parent = static_cast<int>(i);
        segs[i].children.push_back(static_cast<int>(j));
      }
  return segs;
}

struct Task {
  std::string id;
  Eigen::Isometry3d base;
  Eigen::Vector3d target;
  double arclength, min_radius, radius_target, radius_base;
  int base_segment, target_segment, generation;
};

Eigen::Matrix3d baseRotation(const Eigen::Vector3d& z) {
  Eigen::Vector3d x = Eigen::Vector3d::UnitX();
  if (std::abs(z.dot(x)) > 0.9) x = Eigen::Vector3d::UnitY();
  x = (x - x.dot(z) * z).normalized();
  const Eigen::Vector3d y = z.cross(x);
  Eigen::Matrix3d r;
  r.col(0) = x;
  r.col(1) = y;
  r.col(2) = z;
  return r;
}

/// Base `before` mm before the end of segment `bs`; target at the midpoint of segment `ts`
/// (a descendant of bs).
Task makeTask(const std::vector<Segment>& segs, const std::string& id, int bs, double before,
              int ts) {
  const Segment& b = segs[bs];
  Task t;
  t.id = id;
  t.base = Eigen::Isometry3d::Identity();
  t.base.translation() = b.b - before * b.dir();
  t.base.linear() = baseRotation(b.dir());
  const Segment& g = segs[ts];
  t.target = 0.5 * (g.a + g.b);
  t.base_segment = bs;
  t.target_segment = ts;
  t.generation = g.generation;
  t.radius_base = b.radius;
  t.radius_target = g.radius;
  // Centreline path: half of the target segment, every segment between, `before` of the base's.
  double arc = 0.5 * g.length() + before;
  double rmin = std::min(b.radius, g.radius);
  for (int s = g.parent; s != bs; s = segs[s].parent) {
    if (s < 0) throw std::runtime_error(id + ": target segment is not below the base segment");
    arc += segs[s].length();
    rmin = std::min(rmin, segs[s].radius);
  }
  t.arclength = arc;
  t.min_radius = rmin;
  return t;
}

std::string num(double v, int digits = 6) {
  char buf[64];
  std::snprintf(buf, sizeof buf, "%.*f", digits, v);
  std::string s = buf;
  while (s.size() > 1 && s.back() == '0') s.pop_back();
  if (s.back() == '.') s.pop_back();
  if (s == "-0") s = "0";
  return s;
}

}  // namespace

int main(int argc, char** argv) {
  std::string csv =
      std::string(CANNULA_SOURCE_DIR) + "/environments/airways/bronchial_tree_centreline.csv";
  std::string out =
      std::string(CANNULA_SOURCE_DIR) + "/environments/airways/bronchial_tree_tasks.json";
  // Every argument is an option with its value; anything else (--help, a lone option, a stray
  // word) prints the usage and writes nothing, since the default output is the shipped file.
  const char* usage =
      "usage: make_tasks [--centreline CSV] [--out JSON]\n"
      "  writes the synthetic tree's task file (default: the shipped "
      "environments/airways/bronchial_tree_tasks.json, from its centreline)\n";
  for (int i = 1; i < argc; i += 2) {
    const std::string a = argv[i];
    if (a == "--help" || a == "-h") {
      std::cout << usage;
      return 0;
    }
    if (i + 1 >= argc || (a != "--centreline" && a != "--out")) {
      std::cerr << usage;
      return 2;
    }
    (a == "--centreline" ? csv : out) = argv[i + 1];
  }
  try {
    const std::vector<Segment> segs = readCentreline(csv);
    const Segment& trachea = segs.at(0);
    if (trachea.children.size() != 2) throw std::runtime_error("expected two main bronchi");
    std::vector<Task> tasks;
    const char* side_name[2] = {"right", "left"};  // segment order: -x side first (the right)
    for (int side = 0; side < 2; ++side) {
      const int main = trachea.children[side];
      const Segment& m = segs[main];
      const std::string prefix = std::string("tree_") + side_name[side] + "_";
      const int g2a = m.children.at(0), g2b = m.children.at(1);
      // From the main bronchus, 15 mm before the generation-2 branching.
      tasks.push_back(
          makeTask(segs, prefix + "main_gen2_s" + std::to_string(g2a), main, 15.0, g2a));
      tasks.push_back(
          makeTask(segs, prefix + "main_gen2_s" + std::to_string(g2b), main, 15.0, g2b));
      const int g3 = segs[g2a].children.at(0);
      tasks.push_back(makeTask(segs, prefix + "main_gen3_s" + std::to_string(g3), main, 15.0, g3));
      // From each generation-2 bronchus, 10 mm before its end: one generation-4 target each
      // (first generation-2 child: first grandchild; second: the second child's first child).
      const int g4a = segs[segs[g2a].children.at(0)].children.at(0);
      const int g4b = segs[segs[g2b].children.at(1)].children.at(0);
      tasks.push_back(
          makeTask(segs, prefix + "gen2_s" + std::to_string(g2a) + "_gen4_s" + std::to_string(g4a),
                   g2a, 10.0, g4a));
      tasks.push_back(
          makeTask(segs, prefix + "gen2_s" + std::to_string(g2b) + "_gen4_s" + std::to_string(g4b),
                   g2b, 10.0, g4b));
    }

    std::ostringstream j;
    j << "{\n"
      << "  \"description\": \"Synthetic planning tasks in environments/airways/bronchial_tree.stl"
         " (Weibel model A, generations 0-4), generated by bench/make_tasks.cpp; regenerate "
         "rather than edit\",\n"
      << "  \"units\": \"mm\",\n"
      << "  \"frame\": \"world frame of bronchial_tree.stl\",\n"
      << "  \"mesh\": \"bronchial_tree.stl\",\n"
      << "  \"centreline\": \"bronchial_tree_centreline.csv\",\n"
      << "  \"robot\": \"../robots/bronchial.yaml\",\n"
      << "  \"tasks\": [\n";
    for (std::size_t k = 0; k < tasks.size(); ++k) {
      const Task& t = tasks[k];
      const Eigen::Matrix4d m = t.base.matrix();
      j << "    {\"id\": \"" << t.id << "\",\n      \"base_pose\": [";
      for (int r = 0; r < 4; ++r) {
        j << (r ? ", [" : "[");
        for (int c = 0; c < 4; ++c) j << (c ? ", " : "") << num(m(r, c), c < 3 ? 9 : 6);
        j << "]";
      }
      j << "],\n      \"target\": [" << num(t.target.x(), 3) << ", " << num(t.target.y(), 3) << ", "
        << num(t.target.z(), 3) << "],\n"
        << "      \"base_segment\": " << t.base_segment
        << ", \"target_segment\": " << t.target_segment
        << ", \"target_generation\": " << t.generation << ",\n"
        << "      \"centreline_arclength_mm\": " << num(t.arclength, 3)
        << ", \"straight_line_distance_mm\": " << num((t.target - t.base.translation()).norm(), 3)
        << ",\n"
        << "      \"min_lumen_radius_along_path_mm\": " << num(t.min_radius, 3)
        << ", \"lumen_radius_at_target_mm\": " << num(t.radius_target, 3)
        << ", \"lumen_radius_at_base_mm\": " << num(t.radius_base, 3) << "}"
        << (k + 1 < tasks.size() ? "," : "") << "\n";
    }
    j << "  ]\n}\n";
    std::ofstream f(out);
    f << j.str();
    if (!f) throw std::runtime_error(out + ": cannot write");
    std::cout << "wrote " << tasks.size() << " tasks to " << out << '\n';
  } catch (const std::exception& e) {
    std::cerr << "make_tasks: " << e.what() << '\n';
    return 1;
  }
  return 0;
}

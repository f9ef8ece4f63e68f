/// \file
/// The design vector of cannula::design: bounds, decoding (rounding and repair), the robot of a
/// design and its robot file (design.hpp).

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <numeric>
#include <sstream>

#include "cannula/constants.hpp"
#include "cannula/design/design.hpp"
#include "cannula/environment/plausibility.hpp"
#include "cannula/error.hpp"
#include "cannula/io/robot_file.hpp"
#include "cannula/kinematics/robot_model.hpp"

namespace cannula::design {

namespace {

constexpr int kPerTube = 4;
constexpr int kPerTipArc = 2;
/// Quanta of the rounding: curvature 0.1 1/m, lengths 0.1 mm.
constexpr double kCurvaturePerQuantum = 0.1;  // 1/m
constexpr double kQuantaPerMetre = 1e4;       // 0.1 mm

double clamp(double v, double lo, double hi) { return std::min(std::max(v, lo), hi); }

/// Catalogue indices sorted by OD, then ID.
std::vector<int> sortedSizes(const DesignSpace& space) {
  std::vector<int> order(space.catalogue.size());
  std::iota(order.begin(), order.end(), 0);
  std::stable_sort(order.begin(), order.end(), [&](int a, int b) {
    const io::TubeSize& x = space.catalogue[static_cast<std::size_t>(a)];
    const io::TubeSize& y = space.catalogue[static_cast<std::size_t>(b)];
    if (x.outer_diameter != y.outer_diameter) return x.outer_diameter < y.outer_diameter;
    return x.inner_diameter < y.inner_diameter;
  });
  return order;
}

/// depth[j] (by catalogue index): the longest nesting chain with size j outermost.
std::vector<int> chainDepths(const DesignSpace& space, const std::vector<int>& order) {
  std::vector<int> depth(space.catalogue.size(), 1);
  for (std::size_t a = 0; a < order.size(); ++a)
    for (std::size_t b = 0; b < a; ++b) {
      const int ja = order[a], jb = order[b];
      if (io::nestsInside(space.catalogue[static_cast<std::size_t>(jb)],
                          space.catalogue[static_cast<std::size_t>(ja)], space.nesting_gap))
        depth[static_cast<std::size_t>(ja)] =
            std::max(depth[static_cast<std::size_t>(ja)], depth[static_cast<std::size_t>(jb)] + 1);
    }
  return depth;
}

/// The sizes open to tube i (sorted by OD), given the size of tube i-1 (-1 for the outermost).
std::vector<int> openSizes(const DesignSpace& space, const std::vector<int>& order,
                           const std::vector<int>& depth, int i, int outer_size) {
  const int n = static_cast<int>(space.tubes.size());
  std::vector<int> open;
  for (int j : order) {
    if (depth[static_cast<std::size_t>(j)] < n - i) continue;
    if (outer_size >= 0 &&
        !io::nestsInside(space.catalogue[static_cast<std::size_t>(j)],
                         space.catalogue[static_cast<std::size_t>(outer_size)], space.nesting_gap))
      continue;
    open.push_back(j);
  }
  return open;
}

/// An integer count of `decimals` decimal places as text ("0.0400" for 400, 4).
std::string decimalText(long long quanta, int decimals) {
  const bool negative = quanta < 0;
  unsigned long long q = static_cast<unsigned long long>(negative ? -quanta : quanta);
  std::string digits = std::to_string(q);
  if (decimals > 0) {
    if (static_cast<int>(digits.size()) <= decimals)
      digits.insert(0, static_cast<std::size_t>(decimals + 1 - static_cast<int>(digits.size())),
                    '0');
    digits.insert(digits.size() - static_cast<std::size_t>(decimals), ".");
  }
  return (negative ? "-" : "") + digits;
}

/// Where tube i's numbers start in the design vector.
std::size_t tubeOffset(const DesignSpace& space, std::size_t i) {
  std::size_t offset = 0;
  for (std::size_t j = 0; j < i; ++j)
    offset += kPerTube + (space.tubes[j].tip_arc ? kPerTipArc : 0);
  return offset;
}

/// A curvature (1/m) with its magnitude clamped to `limit` (1/m, the strain limit's) and rounded
/// to quanta of 0.1 1/m, never above the limit.
long long curvatureQuanta(double kappa, double limit) {
  long long q = std::llround(std::min(std::abs(kappa), limit) / kCurvaturePerQuantum);
  if (static_cast<double>(q) * kCurvaturePerQuantum > limit)
    q = static_cast<long long>(std::floor(limit / kCurvaturePerQuantum));
  return kappa < 0.0 ? -q : q;
}

std::string general(double v) {
  char buf[64];
  std::snprintf(buf, sizeof buf, "%.12g", v);
  return buf;
}

/// A tube's sections in quanta of 0.1 mm: straight, first arc (0 without one), tip arc.
struct Quanta {
  long long straight = 0, curved = 0, tip = 0;
};

Quanta quanta(const TubeDesign& t) {
  Quanta q;
  const long long length_q = std::llround(t.length * kQuantaPerMetre);
  q.curved = t.curvature > 0.0 ? std::llround(t.curved_length * kQuantaPerMetre) : 0;
  q.tip = t.tip_curvature != 0.0 ? std::llround(t.tip_length * kQuantaPerMetre) : 0;
  q.straight = length_q - q.curved - q.tip;
  return q;
}

}  // namespace

std::vector<long long> Design::key() const {
  std::vector<long long> k;
  for (const TubeDesign& t : tubes) {
    k.push_back(t.size);
    k.push_back(std::llround(t.curvature / kCurvaturePerQuantum));
    k.push_back(std::llround(t.curved_length * kQuantaPerMetre));
    k.push_back(std::llround(t.length * kQuantaPerMetre));
    k.push_back(std::llround(t.tip_curvature / kCurvaturePerQuantum));
    k.push_back(std::llround(t.tip_length * kQuantaPerMetre));
  }
  return k;
}

double TubeDesign::strain() const {
  return std::max(std::abs(curvature), std::abs(tip_curvature)) * outer_diameter / 2.0;
}

int designDimension(const DesignSpace& space) {
  return static_cast<int>(tubeOffset(space, space.tubes.size()));
}

std::pair<std::vector<double>, std::vector<double>> designBounds(const DesignSpace& space) {
  io::requireValid(space);
  std::vector<double> lo, hi;
  for (const io::TubeBounds& t : space.tubes) {
    lo.push_back(0.0);
    hi.push_back(1.0);
    lo.push_back(t.curved ? t.curvature_min : 0.0);
    hi.push_back(t.curved ? t.curvature_max : 0.0);
    lo.push_back(t.curved ? t.curved_length_min : 0.0);
    hi.push_back(t.curved ? t.curved_length_max : 0.0);
    lo.push_back(t.length_min);
    hi.push_back(t.length_max);
    if (t.tip_arc) {
      lo.push_back(t.tip_curvature_min);
      hi.push_back(t.tip_curvature_max);
      lo.push_back(t.tip_length_min);
      hi.push_back(t.tip_length_max);
    }
  }
  return {lo, hi};
}

Design decodeDesign(const DesignSpace& space, const std::vector<double>& x) {
  io::requireValid(space);
  if (static_cast<int>(x.size()) != designDimension(space))
    throw Error("design vector: expected " + std::to_string(designDimension(space)) +
                " numbers (4 per tube, 6 with a tip arc), got " + std::to_string(x.size()));
  for (std::size_t k = 0; k < x.size(); ++k)
    if (std::isnan(x[k])) throw Error("design vector[" + std::to_string(k) + "]: NaN");
  const std::vector<int> order = sortedSizes(space);
  const std::vector<int> depth = chainDepths(space, order);
  Design d;
  int outer_size = -1;
  long long outer_length_q = 0;
  for (std::size_t i = 0; i < space.tubes.size(); ++i) {
    const io::TubeBounds& b = space.tubes[i];
    const double* v = &x[tubeOffset(space, i)];
    TubeDesign t;
    const std::vector<int> open = openSizes(space, order, depth, static_cast<int>(i), outer_size);
    // Never empty: the outer size was chosen with a chain deep enough (and the space's
    // catalogue has one of the full depth, io::requireValid).
    const double u = clamp(v[0], 0.0, 1.0);
    const std::size_t pick = std::min(open.size() - 1, static_cast<std::size_t>(u * open.size()));
    t.size = open[pick];
    const io::TubeSize& size = space.catalogue[static_cast<std::size_t>(t.size)];
    t.outer_diameter = size.outer_diameter;
    t.inner_diameter = size.inner_diameter;

    long long length_q = std::llround(clamp(v[3], b.length_min, b.length_max) * kQuantaPerMetre);
    // At least 0.1 mm longer than the tube around it: equal lengths summed from different
    // sections could round either way in the robot model's check.
    if (i > 0) length_q = std::max(length_q, outer_length_q + 1);
    long long kappa_q = 0, curved_q = 0, tip_kappa_q = 0, tip_q = 0;
    if (b.curved) {
      const double strain_max = 2.0 * space.strain_limit / size.outer_diameter;
      if (b.tip_arc) {
        tip_kappa_q =
            curvatureQuanta(clamp(v[4], b.tip_curvature_min, b.tip_curvature_max), strain_max);
        tip_q = std::llround(clamp(v[5], b.tip_length_min, b.tip_length_max) * kQuantaPerMetre);
        tip_q = std::min(tip_q, length_q);
        if (tip_kappa_q == 0 || tip_q <= 0) tip_kappa_q = tip_q = 0;
      }
      kappa_q = curvatureQuanta(clamp(v[1], b.curvature_min, b.curvature_max), strain_max);
      curved_q = std::min(
          std::llround(clamp(v[2], b.curved_length_min, b.curved_length_max) * kQuantaPerMetre),
          length_q - tip_q);
      if (kappa_q <= 0 || curved_q <= 0) kappa_q = curved_q = 0;
    }
    t.curvature = static_cast<double>(kappa_q) / 10.0;  // correctly rounded: q / 10 1/m
    t.curved_length = static_cast<double>(curved_q) / kQuantaPerMetre;
    t.tip_curvature = static_cast<double>(tip_kappa_q) / 10.0;
    t.tip_length = static_cast<double>(tip_q) / kQuantaPerMetre;
    t.length = static_cast<double>(length_q) / kQuantaPerMetre;
    d.tubes.push_back(t);
    outer_size = t.size;
    outer_length_q = length_q;
  }
  return d;
}

std::vector<double> encodeDesign(const DesignSpace& space, const Design& design) {
  io::requireValid(space);
  if (design.tubes.size() != space.tubes.size())
    throw Error("design: expected " + std::to_string(space.tubes.size()) + " tubes, got " +
                std::to_string(design.tubes.size()));
  const std::vector<int> order = sortedSizes(space);
  const std::vector<int> depth = chainDepths(space, order);
  std::vector<double> x;
  int outer_size = -1;
  for (std::size_t i = 0; i < design.tubes.size(); ++i) {
    const TubeDesign& t = design.tubes[i];
    const std::vector<int> open = openSizes(space, order, depth, static_cast<int>(i), outer_size);
    const auto it = std::find(open.begin(), open.end(), t.size);
    if (it == open.end())
      throw Error("design: tubes[" + std::to_string(i) + "]: size " + std::to_string(t.size) +
                  " is not open to this tube (it does not nest)");
    x.push_back((static_cast<double>(it - open.begin()) + 0.5) / static_cast<double>(open.size()));
    x.push_back(t.curvature);
    x.push_back(t.curved_length);
    x.push_back(t.length);
    if (space.tubes[i].tip_arc) {
      x.push_back(t.tip_curvature);
      x.push_back(t.tip_length);
    }
    outer_size = t.size;
  }
  const auto bounds = designBounds(space);
  for (std::size_t k = 0; k < x.size(); ++k) x[k] = clamp(x[k], bounds.first[k], bounds.second[k]);
  return x;
}

namespace {

/// The first difference between the robot of a design (`made`) and `robot`, "" when they are
/// the same robot (to 1e-9 m, 1e-6 1/m, 1e-9 relative on the moduli, 1e-9 rad); `tube` is set
/// to the index of the tube that differs (-1 for none or the whole robot).
std::string firstDifference(const kinematics::RobotSpec& made, const kinematics::RobotSpec& robot,
                            int& tube) {
  tube = -1;
  if (robot.torsion != made.torsion)
    return "torsion: the designs of a space use the transmission model";
  auto mm = [](double m) { return general(m * 1e3) + " mm"; };
  for (std::size_t i = 0; i < robot.tubes.size(); ++i) {
    const kinematics::TubeSpec& r = robot.tubes[i];
    const kinematics::TubeSpec& d = made.tubes[i];
    const std::string at = "tubes[" + std::to_string(i) + "] (" + r.name + "): ";
    tube = static_cast<int>(i);
    auto relative = [](double a, double b) { return std::abs(a - b) <= 1e-9 * std::abs(b); };
    if (!relative(r.youngs_modulus, d.youngs_modulus) ||
        !relative(r.shear_modulus, d.shear_modulus))
      return at + "material: youngs_modulus " + general(r.youngs_modulus) +
             " Pa and shear modulus " + general(r.shear_modulus) + " Pa, the space's material " +
             general(d.youngs_modulus) + " Pa and " + general(d.shear_modulus) + " Pa";
    const double transmission = r.transmission_length.value_or(-1.0);
    if (std::abs(transmission - *d.transmission_length) > 1e-9)
      return at + "transmission_length: " +
             (r.transmission_length ? mm(transmission) : std::string("not given")) +
             ", the space's " + mm(*d.transmission_length);
    auto sameAngle = [](double a, double b) {
      return (std::isinf(a) && a == b) || std::abs(a - b) <= 1e-9;
    };
    if (!sameAngle(r.rotation_min, d.rotation_min) || !sameAngle(r.rotation_max, d.rotation_max))
      return at + "rotation limits: [" + general(r.rotation_min / kRadiansPerDegree) + ", " +
             general(r.rotation_max / kRadiansPerDegree) + "] deg, the space's [" +
             general(d.rotation_min / kRadiansPerDegree) + ", " +
             general(d.rotation_max / kRadiansPerDegree) + "] deg";
    auto sectionsText = [&](const std::vector<kinematics::Section>& sections) {
      std::string t;
      for (const kinematics::Section& s : sections)
        t += (t.empty() ? "" : ", ") + mm(s.length) + " at " + general(s.curvature) + " 1/m";
      return "[" + t + "]";
    };
    bool same = r.sections.size() == d.sections.size();
    for (std::size_t k = 0; same && k < r.sections.size(); ++k)
      same = std::abs(r.sections[k].length - d.sections[k].length) <= 1e-9 &&
             std::abs(r.sections[k].curvature - d.sections[k].curvature) <= 1e-6;
    if (!same)
      return at + "sections " + sectionsText(r.sections) + ": the nearest design of the space is " +
             sectionsText(d.sections) +
             " (the space's bounds, its strain limit, the rounding to 0.1 mm and 0.1 1/m, or an "
             "inner tube at most as long as the one around it)";
  }
  tube = -1;
  return "";
}

}  // namespace

Design designOfRobot(const DesignSpace& space, const kinematics::RobotSpec& robot,
                     const std::string& source) {
  io::requireValid(space);
  const std::string prefix = source + ": not a robot of the design space " + space.source + ": ";
  if (robot.tubes.size() != space.tubes.size())
    throw Error(prefix + std::to_string(robot.tubes.size()) + " tubes, the space has " +
                std::to_string(space.tubes.size()));
  Design d;
  std::vector<bool> first_arc_only;  // per tube: one positive arc, and the space has a tip arc
  for (std::size_t i = 0; i < robot.tubes.size(); ++i) {
    const kinematics::TubeSpec& r = robot.tubes[i];
    const io::TubeBounds& b = space.tubes[i];
    const std::string at = "tubes[" + std::to_string(i) + "] (" + r.name + "): ";
    TubeDesign t;
    t.size = -1;
    for (std::size_t j = 0; j < space.catalogue.size(); ++j)
      if (std::abs(space.catalogue[j].outer_diameter - r.outer_diameter) <= 1e-9 &&
          std::abs(space.catalogue[j].inner_diameter - r.inner_diameter) <= 1e-9) {
        t.size = static_cast<int>(j);
        break;
      }
    if (t.size < 0)
      throw Error(prefix + at + "OD " + general(r.outer_diameter * 1e3) + " mm, ID " +
                  general(r.inner_diameter * 1e3) + " mm is not a size of the catalogue");
    t.outer_diameter = space.catalogue[static_cast<std::size_t>(t.size)].outer_diameter;
    t.inner_diameter = space.catalogue[static_cast<std::size_t>(t.size)].inner_diameter;
    // The sections a design makes: straight (optional), a first arc (curvature > 0), a tip arc.
    std::size_t k = 0;
    for (; k < r.sections.size() && r.sections[k].curvature == 0.0; ++k)
      t.length += r.sections[k].length;
    const std::size_t arcs = r.sections.size() - k;
    const std::size_t allowed = b.curved ? (b.tip_arc ? 2 : 1) : 0;
    bool form = arcs <= allowed;
    for (std::size_t a = k; form && a < r.sections.size(); ++a)
      form = r.sections[a].curvature != 0.0;
    if (form && arcs >= 1) form = r.sections[k].curvature > 0.0 || (arcs == 1 && b.tip_arc);
    if (!form)
      throw Error(prefix + at + "its sections are not of the space's form (straight" +
                  (allowed >= 1 ? std::string(", then an arc of positive curvature") : "") +
                  (allowed == 2 ? ", then a tip arc" : "") + ")");
    for (std::size_t a = k; a < r.sections.size(); ++a) t.length += r.sections[a].length;
    if (arcs >= 1 && r.sections[k].curvature > 0.0) {
      t.curvature = r.sections[k].curvature;
      t.curved_length = r.sections[k].length;
    }
    if (arcs == 2 || (arcs == 1 && r.sections[k].curvature < 0.0)) {
      t.tip_curvature = r.sections.back().curvature;
      t.tip_length = r.sections.back().length;
    }
    d.tubes.push_back(t);
    first_arc_only.push_back(arcs == 1 && r.sections[k].curvature > 0.0 && b.tip_arc);
  }
  // The design whose robot is `robot`, if the space makes it: encoded and decoded, it must
  // give the robot back. A single arc of positive curvature on a tube that may have a tip arc
  // is read as the first arc, and where that tube then differs (the first arc's bounds exclude
  // it), as the tip arc alone: the two make the same robot.
  std::string first_difference;
  for (std::size_t round = 0; round <= d.tubes.size(); ++round) {
    std::vector<double> x;
    try {
      x = encodeDesign(space, d);
    } catch (const Error& e) {
      throw Error(prefix + e.what());
    }
    const Design decoded = decodeDesign(space, x);
    int tube = -1;
    const std::string difference = firstDifference(robotSpec(space, decoded), robot, tube);
    if (difference.empty()) return decoded;
    if (first_difference.empty()) first_difference = difference;
    if (tube < 0 || !first_arc_only[static_cast<std::size_t>(tube)]) break;
    first_arc_only[static_cast<std::size_t>(tube)] = false;  // tried both readings
    TubeDesign& t = d.tubes[static_cast<std::size_t>(tube)];
    std::swap(t.curvature, t.tip_curvature);
    std::swap(t.curved_length, t.tip_length);
  }
  throw Error(prefix + first_difference);
}

kinematics::RobotSpec robotSpec(const DesignSpace& space, const Design& design,
                                const std::string& name) {
  if (design.tubes.size() != space.tubes.size())
    throw Error("design: expected " + std::to_string(space.tubes.size()) + " tubes, got " +
                std::to_string(design.tubes.size()));
  kinematics::RobotSpec spec;
  spec.name = name;
  spec.torsion = kinematics::TorsionModel::Transmission;
  for (std::size_t i = 0; i < design.tubes.size(); ++i) {
    const TubeDesign& t = design.tubes[i];
    const io::TubeBounds& b = space.tubes[i];
    kinematics::TubeSpec tube;
    tube.name = b.name;
    tube.outer_diameter = t.outer_diameter;
    tube.inner_diameter = t.inner_diameter;
    tube.youngs_modulus = space.youngs_modulus;
    tube.shear_modulus = space.youngs_modulus / (2.0 * (1.0 + space.poisson_ratio));
    tube.transmission_length = b.transmission_length;
    tube.rotation_min = b.rotation_min;
    tube.rotation_max = b.rotation_max;
    const Quanta q = quanta(t);
    if (q.straight >= 1)
      tube.sections.push_back({static_cast<double>(q.straight) / kQuantaPerMetre, 0.0});
    if (q.curved > 0)
      tube.sections.push_back({static_cast<double>(q.curved) / kQuantaPerMetre, t.curvature});
    if (q.tip > 0)
      tube.sections.push_back({static_cast<double>(q.tip) / kQuantaPerMetre, t.tip_curvature});
    spec.tubes.push_back(tube);
  }
  return spec;
}

std::vector<std::string> checkSpaceRobots(const DesignSpace& space) {
  io::requireValid(space);
  const auto [lower, upper] = designBounds(space);
  std::vector<std::string> warnings;
  for (const auto& [which, x] :
       {std::pair<const char*, const std::vector<double>&>{"lower", lower}, {"upper", upper}}) {
    try {
      const kinematics::RobotModel robot(
          io::parseRobotSpec(robotYaml(space, decodeDesign(space, x), {}), "robot"));
      for (const std::string& w : environment::robotWarnings(robot, "mm", 1e-3))
        if (std::find(warnings.begin(), warnings.end(), w) == warnings.end()) warnings.push_back(w);
    } catch (const Error& e) {
      throw Error(space.source + ": the robot of its " + which + " bounds is refused: " + e.what());
    }
  }
  return warnings;
}

std::string robotYaml(const DesignSpace& space, const Design& design,
                      const std::vector<std::string>& comments, const std::string& name) {
  const kinematics::RobotSpec spec = robotSpec(space, design, name);
  std::ostringstream out;
  for (const std::string& c : comments) out << (c.empty() ? "#" : "# " + c) << '\n';
  out << "name: " << name << "\nlength_unit: mm\ntorsion: transmission\ntubes:"
      << "                          # outermost first\n";
  for (std::size_t i = 0; i < spec.tubes.size(); ++i) {
    const kinematics::TubeSpec& t = spec.tubes[i];
    const TubeDesign& d = design.tubes[i];
    out << "  - name: " << t.name << '\n'
        << "    outer_diameter: " << general(t.outer_diameter * 1e3) << '\n'
        << "    inner_diameter: " << general(t.inner_diameter * 1e3) << '\n'
        << "    youngs_modulus: " << general(space.youngs_modulus) << '\n'
        << "    poisson_ratio: " << general(space.poisson_ratio) << '\n'
        << "    transmission_length: " << general(*t.transmission_length * 1e3) << '\n';
    if (std::isfinite(t.rotation_min) && std::isfinite(t.rotation_max))
      out << "    rotation_limits_deg: [" << general(t.rotation_min / kRadiansPerDegree) << ", "
          << general(t.rotation_max / kRadiansPerDegree) << "]\n";
    out << "    sections:\n";
    const Quanta q = quanta(d);
    if (q.straight >= 1)
      out << "      - {length: " << decimalText(q.straight, 1) << ", curvature: 0}\n";
    // kappa quanta are tenths of 1/m = q / 10000 1/mm (exact decimals, read back bit for bit).
    auto arc = [&](long long length_quanta, double kappa, const char* what) {
      const long long kappa_q = std::llround(kappa / kCurvaturePerQuantum);
      out << "      - {length: " << decimalText(length_quanta, 1)
          << ", curvature: " << decimalText(kappa_q, 4) << "}   # " << what
          << decimalText(kappa_q, 1) << " 1/m, radius " << general(1e3 / std::abs(kappa))
          << " mm, strain " << general(100.0 * std::abs(kappa) * t.outer_diameter / 2.0) << " %\n";
    };
    if (q.curved > 0) arc(q.curved, d.curvature, "");
    if (q.tip > 0) arc(q.tip, d.tip_curvature, "tip arc: ");
  }
  return out.str();
}

}  // namespace cannula::design

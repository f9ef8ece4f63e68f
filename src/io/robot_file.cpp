#include "cannula/io/robot_file.hpp"

#include <yaml-cpp/yaml.h>

#include <algorithm>
#include <optional>
#include <string>
#include <utility>
#include <vector>

#include "cannula/constants.hpp"
#include "cannula/error.hpp"
#include "cannula/io/length_unit.hpp"
#include "cannula/io/text_file.hpp"
#include "yaml_strict.hpp"

namespace cannula::io {

namespace {

using detail::describe;
using detail::indexed;
using detail::Number;
using kinematics::RobotSpec;
using kinematics::Section;
using kinematics::TorsionModel;
using kinematics::TubeSpec;

/// Formats a computed value (in the file's unit) for a message.
std::string formatValue(double value) { return formatNumber(value); }

class Parser : public detail::StrictYaml {
 public:
  explicit Parser(std::string source) : StrictYaml(std::move(source)) {}

  RobotSpec parse(const std::string& yaml_text) {
    const std::optional<YAML::Node> document = loadDocument(yaml_text, "YAML syntax error");
    if (!document) fail("", "expected a robot description, got an empty document");
    const YAML::Node& root = *document;
    if (!root.IsMap()) {
      fail("",
           "expected a map of robot keys (name, length_unit, torsion, tubes) at the top level, "
           "got " +
               describe(root));
    }
    const Fields top(*this, root, "", {"name", "length_unit", "torsion", "cosserat", "tubes"});

    RobotSpec spec;
    spec.name = readString(top.require("name"), "name");

    const std::string unit_name = readString(top.require("length_unit"), "length_unit");
    unit_ = LengthUnit::of(unit_name, source() + ": length_unit");  // throws for an unknown unit

    const std::string torsion = readString(top.require("torsion"), "torsion");
    if (torsion == "transmission") {
      spec.torsion = TorsionModel::Transmission;
    } else if (torsion == "rigid") {
      spec.torsion = TorsionModel::Rigid;
    } else if (torsion == "cosserat") {
      spec.torsion = TorsionModel::Cosserat;
    } else {
      fail("torsion",
           "unknown torsion model '" + torsion + "' (expected transmission, rigid or cosserat)");
    }
    std::optional<Number> max_step;  // in the file's unit, for the bound checked below
    if (const std::optional<YAML::Node> c = top.find("cosserat")) {
      if (spec.torsion != TorsionModel::Cosserat)
        fail("cosserat", "settings of the Cosserat model given with torsion: " + torsion +
                             " (expected torsion: cosserat, or no cosserat key)");
      if (!c->IsMap()) fail("cosserat", "expected a map of settings, got " + describe(*c));
      const Fields cf(*this, *c, "cosserat", {"steps_per_radian", "max_step"});
      if (const std::optional<YAML::Node> n = cf.find("steps_per_radian")) {
        const Number v = readNumber(*n, cf.path("steps_per_radian"));
        if (!(v.value >= 1.0 && v.value <= kinematics::kMaxStepsPerRadian))
          fail(cf.path("steps_per_radian"),
               "expected 1 to " + formatValue(kinematics::kMaxStepsPerRadian) + ", got " + v.text);
        spec.cosserat.steps_per_radian = v.value;
      }
      if (const std::optional<YAML::Node> n = cf.find("max_step")) {
        max_step = readPositive(*n, cf.path("max_step"));
        spec.cosserat.max_step = toMetres(*max_step);
      }
    }

    const YAML::Node tubes = top.require("tubes");
    requireNonEmptySequence(tubes, "tubes", "tubes");
    if (tubes.size() > static_cast<std::size_t>(kinematics::kMaxTubes)) {
      fail("tubes", "expected at most " + std::to_string(kinematics::kMaxTubes) + " tubes, got " +
                        std::to_string(tubes.size()));
    }
    std::vector<Limits> limits;
    for (std::size_t i = 0; i < tubes.size(); ++i) {
      spec.tubes.push_back(parseTube(tubes[i], indexed("tubes", i), spec, limits));
    }
    if (max_step) {
      // RobotModel's bound (at most kMaxCosseratSteps steps over the longest tube), said here in
      // the file's unit and by its key.
      double longest = 0.0, longest_m = 0.0;
      for (const Limits& l : limits) {
        longest = std::max(longest, l.length);
        longest_m = std::max(longest_m, l.length_m);
      }
      if (spec.cosserat.max_step < longest_m / kinematics::kMaxCosseratSteps)
        fail("cosserat.max_step",
             "expected at least " + formatValue(longest / kinematics::kMaxCosseratSteps) + " " +
                 unit_.name + " (" + formatValue(kinematics::kMaxCosseratSteps) +
                 " steps over the longest tube, " + formatValue(longest) + " " + unit_.name +
                 "), got " + max_step->text + " " + unit_.name);
    }
    return spec;
  }

 private:
  /// What a tube's neighbours need to know about it, in the file's unit, for messages.
  struct Limits {
    std::string inner_diameter_text;
    double length_m = 0.0;
    double length = 0.0;  // file unit
  };

  TubeSpec parseTube(const YAML::Node& node, const std::string& path, const RobotSpec& spec,
                     std::vector<Limits>& limits) const {
    if (!node.IsMap()) fail(path, "expected a map describing a tube, got " + describe(node));
    const Fields f(
        *this, node, path,
        {"name", "outer_diameter", "inner_diameter", "youngs_modulus", "poisson_ratio",
         "shear_modulus", "transmission_length", "rotation_limits_deg", "sections", "tolerances"});
    const std::size_t index = limits.size();
    TubeSpec tube;
    tube.name = readString(f.require("name"), f.path("name"));
    for (std::size_t j = 0; j < spec.tubes.size(); ++j) {
      if (spec.tubes[j].name == tube.name) {
        fail(f.path("name"),
             "duplicate tube name '" + tube.name + "' (also " + indexed("tubes", j) + ".name)");
      }
    }

    const Number od = readPositive(f.require("outer_diameter"), f.path("outer_diameter"));
    tube.outer_diameter = boundedLength(od, f.path("outer_diameter"), kMaxDiameter, "a diameter");
    const Number id = readNumber(f.require("inner_diameter"), f.path("inner_diameter"));
    if (id.value < 0.0) {
      fail(f.path("inner_diameter"), "expected a number >= 0 (0 for a solid wire), got " + id.text);
    }
    tube.inner_diameter = toMetres(id);
    if (tube.inner_diameter >= tube.outer_diameter) {
      fail(f.path("inner_diameter"),
           "expected a number smaller than outer_diameter (" + od.text + "), got " + id.text);
    }
    if (index > 0 && tube.outer_diameter > spec.tubes[index - 1].inner_diameter) {
      fail(f.path("outer_diameter"),
           "tube '" + tube.name + "' (OD " + od.text + " " + unit_.name +
               ") does not fit inside tube '" + spec.tubes[index - 1].name + "' (ID " +
               limits[index - 1].inner_diameter_text + " " + unit_.name + ")");
    }

    const Number e = readPositive(f.require("youngs_modulus"), f.path("youngs_modulus"));
    if (!(e.value <= kMaxModulus))
      fail(f.path("youngs_modulus"),
           "expected a modulus of at most " + formatValue(kMaxModulus) + " Pa, got " + e.text);
    tube.youngs_modulus = e.value;
    const std::optional<YAML::Node> nu_node = f.find("poisson_ratio");
    const std::optional<YAML::Node> g_node = f.find("shear_modulus");
    if (nu_node && g_node) {
      fail(path, "expected exactly one of poisson_ratio and shear_modulus, got both");
    }
    if (!nu_node && !g_node) {
      fail(path, "missing poisson_ratio or shear_modulus (expected exactly one), got neither");
    }
    if (nu_node) {
      const Number nu = readNumber(*nu_node, f.path("poisson_ratio"));
      if (!(nu.value > -1.0 && nu.value <= 0.5)) {
        fail(f.path("poisson_ratio"), "expected a number in (-1, 0.5], got " + nu.text);
      }
      tube.shear_modulus = tube.youngs_modulus / (2.0 * (1.0 + nu.value));
    } else {
      const Number g = readPositive(*g_node, f.path("shear_modulus"));
      if (!(g.value <= kMaxModulus))
        fail(f.path("shear_modulus"),
             "expected a modulus of at most " + formatValue(kMaxModulus) + " Pa, got " + g.text);
      tube.shear_modulus = g.value;
    }

    const YAML::Node sections = f.require("sections");
    requireNonEmptySequence(sections, f.path("sections"), "sections");
    Limits own;
    own.inner_diameter_text = id.text;
    for (std::size_t k = 0; k < sections.size(); ++k) {
      const std::string spath = indexed(f.path("sections"), k);
      const YAML::Node& s = sections[k];
      if (!s.IsMap()) fail(spath, "expected a map {length, curvature}, got " + describe(s));
      const Fields sf(*this, s, spath, {"length", "curvature"});
      const Number length = readPositive(sf.require("length"), sf.path("length"));
      const Number curvature = readNumber(sf.require("curvature"), sf.path("curvature"));
      Section section;
      section.length = boundedLength(length, sf.path("length"), kMaxTubeLength, "a length");
      section.curvature = toPerMetre(curvature);
      if (!(std::abs(section.curvature) <= kMaxCurvature))
        fail(sf.path("curvature"), "expected a curvature of magnitude at most " +
                                       formatValue(kMaxCurvature * unit_.metres) + " 1/" +
                                       unit_.name + " (a bending radius of at least " +
                                       formatValue(1.0 / kMaxCurvature / unit_.metres) + " " +
                                       unit_.name + "), got " + curvature.text);
      tube.sections.push_back(section);
      // Summed in the same order as kinematics::RobotModel, so that both agree on the check.
      own.length_m += section.length;
      own.length += length.value;
    }
    if (!(own.length_m <= kMaxTubeLength))
      fail(f.path("sections"), "expected a tube of at most " +
                                   formatValue(kMaxTubeLength / unit_.metres) + " " + unit_.name +
                                   " in all, got " + formatValue(own.length) + " " + unit_.name);

    if (const std::optional<YAML::Node> t = f.find("transmission_length")) {
      const Number given = readPositive(*t, f.path("transmission_length"));
      tube.transmission_length =
          boundedLength(given, f.path("transmission_length"), kMaxTransmissionLength, "a length");
      // kinematics::RobotModel's Cosserat rule, here with the key and the file's unit: the
      // transmission ends where the first curve begins, so it spans at least the straight
      // sections before it (summed in the model's order, compared with its tolerance).
      double straight = 0.0;
      bool curved = false;
      for (const Section& c : tube.sections) {
        if (c.curvature != 0.0) {
          curved = true;
          break;
        }
        straight += c.length;
      }
      if (spec.torsion == TorsionModel::Cosserat && curved &&
          *tube.transmission_length < straight - 1e-12)
        fail(f.path("transmission_length"),
             "expected at least the straight sections before the tube's first curve (" +
                 formatValue(straight / unit_.metres) + " " + unit_.name +
                 ") under the Cosserat model (the transmission ends where the curve begins), "
                 "got " +
                 given.text);
    } else if (spec.torsion != TorsionModel::Rigid && tube.sections.front().curvature != 0.0) {
      fail(f.path("transmission_length"),
           "missing: tube '" + tube.name +
               "' is curved from its proximal end (sections[0]), so its straight transmission "
               "has no length; give transmission_length");
    }

    if (const std::optional<YAML::Node> r = f.find("rotation_limits_deg")) {
      const std::string rpath = f.path("rotation_limits_deg");
      if (!r->IsSequence()) fail(rpath, "expected a sequence [min, max], got " + describe(*r));
      if (r->size() != 2) {
        fail(rpath, "expected 2 numbers [min, max], got " + std::to_string(r->size()));
      }
      const Number lo = readNumber((*r)[0], indexed(rpath, 0));
      const Number hi = readNumber((*r)[1], indexed(rpath, 1));
      if (!(lo.value <= hi.value)) {
        fail(rpath, "expected min <= max, got [" + lo.text + ", " + hi.text + "]");
      }
      if (!(lo.value <= 0.0 && hi.value >= 0.0)) {
        fail(rpath,
             "expected a range that contains 0 (the untwisted rest every state is turned "
             "from), got [" +
                 lo.text + ", " + hi.text + "]");
      }
      tube.rotation_min = lo.value * (kPi / 180.0);
      tube.rotation_max = hi.value * (kPi / 180.0);
    }

    TubeTolerances tol;
    tol.poisson_ratio_given = nu_node.has_value();
    if (const std::optional<YAML::Node> t = f.find("tolerances")) {
      const std::string tpath = f.path("tolerances");
      if (!t->IsMap())
        fail(tpath, "expected a map of tolerances per quantity, got " + describe(*t));
      const Fields tf(*this, *t, tpath,
                      {"outer_diameter", "inner_diameter", "youngs_modulus", "poisson_ratio",
                       "shear_modulus", "transmission_length", "curvature"});
      const auto read = [&](const char* key) -> std::optional<Number> {
        const std::optional<YAML::Node> node = tf.find(key);
        if (!node) return std::nullopt;
        const Number n = readNumber(*node, tf.path(key));
        if (!(n.value >= 0.0)) fail(tf.path(key), "expected a tolerance >= 0, got " + n.text);
        return n;
      };
      if (const auto n = read("outer_diameter")) tol.outer_diameter = toMetres(*n);
      if (const auto n = read("inner_diameter")) tol.inner_diameter = toMetres(*n);
      if (const auto n = read("youngs_modulus")) tol.youngs_modulus = n->value;
      if (const auto n = read("poisson_ratio")) {
        if (!nu_node) {
          fail(tf.path("poisson_ratio"),
               "expected a tolerance on shear_modulus (the tube gives shear_modulus), got one on "
               "poisson_ratio");
        }
        tol.poisson_ratio = n->value;
      }
      if (const auto n = read("shear_modulus")) {
        if (!g_node) {
          fail(tf.path("shear_modulus"),
               "expected a tolerance on poisson_ratio (the tube gives poisson_ratio), got one on "
               "shear_modulus");
        }
        tol.shear_modulus = n->value;
      }
      if (const auto n = read("transmission_length")) tol.transmission_length = toMetres(*n);
      if (const auto n = read("curvature")) tol.curvature = toPerMetre(*n);
    }
    tolerances_.push_back(tol);

    if (index > 0 && own.length_m < limits[index - 1].length_m) {
      fail(f.path("sections"),
           "tube '" + tube.name + "' (length " + formatValue(own.length) + " " + unit_.name +
               ") is shorter than tube '" + spec.tubes[index - 1].name + "' around it (length " +
               formatValue(limits[index - 1].length) + " " + unit_.name +
               "); an inner tube must be at least as long as the tube around it");
    }
    limits.push_back(own);
    return tube;
  }

  double toMetres(const Number& n) const { return unit_.toMetres(n.text, n.value); }

  /// A length of at most `max_m` metres (kMaxDiameter, kMaxTubeLength, ...), in metres; the
  /// refusal is in the file's unit.
  double boundedLength(const Number& n, const std::string& path, double max_m,
                       const char* what) const {
    const double m = toMetres(n);
    if (!(m <= max_m))
      fail(path, "expected " + std::string(what) + " of at most " +
                     formatValue(max_m / unit_.metres) + " " + unit_.name + ", got " + n.text);
    return m;
  }

  double toPerMetre(const Number& n) const { return unit_.toPerMetre(n.text, n.value); }

  LengthUnit unit_;

 public:
  /// The tolerances of the tubes parsed so far (parseTube appends one per tube).
  mutable std::vector<TubeTolerances> tolerances_;
};

}  // namespace

kinematics::RobotSpec parseRobotSpec(const std::string& yaml_text, const std::string& source) {
  return Parser(source).parse(yaml_text);
}

std::vector<TubeTolerances> parseRobotTolerances(const std::string& yaml_text,
                                                 const std::string& source) {
  Parser parser(source);
  parser.parse(yaml_text);
  return parser.tolerances_;
}

std::vector<TubeTolerances> loadRobotTolerances(const std::string& path) {
  return parseRobotTolerances(readTextFile(path, "robot file"), path);
}

kinematics::RobotSpec loadRobotSpec(const std::string& path) {
  return parseRobotSpec(readTextFile(path, "robot file"), path);
}

kinematics::RobotModel loadRobot(const std::string& path) {
  kinematics::RobotSpec spec = loadRobotSpec(path);
  try {
    return kinematics::RobotModel(std::move(spec));
  } catch (const Error& e) {
    throw Error(path + ": " + e.what());
  }
}

std::string lengthUnitOf(const std::string& path) {
  const std::string text = readTextFile(path, "robot file");
  YAML::Node root;
  try {
    root = YAML::Load(text);
  } catch (const YAML::Exception& e) {
    std::string where;
    if (!e.mark.is_null()) {
      where = "line " + std::to_string(e.mark.line + 1) + ", column " +
              std::to_string(e.mark.column + 1) + ": ";
    }
    throw Error(path + ": " + where + "YAML syntax error: " + e.msg);
  }
  if (!root.IsMap()) {
    throw Error(path + ": length_unit: expected a top-level map with a length_unit key, got " +
                (root.IsNull() ? std::string("an empty document") : std::string("no map")));
  }
  const YAML::Node unit = root["length_unit"];
  if (!unit) throw Error(path + ": length_unit: missing required key");
  if (!unit.IsScalar()) {
    throw Error(path + ": length_unit: expected a unit name (m, cm, mm, um or in), got " +
                (unit.IsSequence() ? "a sequence"
                 : unit.IsMap()    ? "a map"
                                   : "no value"));
  }
  const std::string name = unit.Scalar();
  metresPerUnit(name, path + ": length_unit");  // throws, naming the file, for an unknown unit
  return name;
}

}  // namespace cannula::io

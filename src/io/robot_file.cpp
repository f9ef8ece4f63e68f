#include "cannula/io/robot_file.hpp"

#include <yaml-cpp/eventhandler.h>
#include <yaml-cpp/yaml.h>

#include <cctype>
#include <cerrno>
#include <charconv>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <initializer_list>
#include <locale>
#include <optional>
#include <sstream>
#include <string>
#include <string_view>
#include <system_error>
#include <utility>
#include <vector>

#include "cannula/constants.hpp"
#include "cannula/error.hpp"
#include "file_text.hpp"

namespace cannula::io {

namespace {

using kinematics::RobotSpec;
using kinematics::Section;
using kinematics::TorsionModel;
using kinematics::TubeSpec;

/// A length unit. Decimal units (m, cm, mm, um) are converted by shifting the decimal exponent
/// of the number as written, so that 2.01 mm and 0.00201 m give the same double; other units
/// (in) are converted by multiplying by the factor.
struct LengthUnit {
  const char* name;
  double metres;
  bool decimal;
  int exponent;  ///< metres = 10^exponent when decimal
};

constexpr LengthUnit kUnits[] = {
    {"m", 1.0, true, 0},    {"cm", 1e-2, true, -2},   {"mm", 1e-3, true, -3},
    {"um", 1e-6, true, -6}, {"in", 0.0254, false, 0},
};

const LengthUnit* findUnit(const std::string& name) {
  for (const LengthUnit& u : kUnits) {
    if (name == u.name) return &u;
  }
  return nullptr;
}

/// A number as written in the file.
struct Number {
  double value = 0.0;  ///< in the file's unit
  std::string text;    ///< the scalar as written, for messages and exact decimal scaling
};

/// Parses a whole string as a decimal floating-point number, locale-independently and correctly
/// rounded. An optional leading '+' is allowed (YAML allows it, std::from_chars does not).
/// Returns std::errc::result_out_of_range for numbers beyond the range of a double.
std::errc parseDecimal(std::string_view text, double& value) {
  if (text.size() > 1 && text.front() == '+' && text[1] != '-' && text[1] != '+') {
    text.remove_prefix(1);
  }
  const auto [end, ec] =
      std::from_chars(text.data(), text.data() + text.size(), value, std::chars_format::general);
  if (end != text.data() + text.size()) return std::errc::invalid_argument;
  return ec;
}

/// The number `text` times 10^shift, correctly rounded: the exponent is shifted in the decimal
/// text before conversion. Falls back to multiplication when that is not possible.
double shiftDecimal(const std::string& text, double value, int shift) {
  if (shift == 0) return value;
  const std::size_t e = text.find_first_of("eE");
  std::string mantissa = text.substr(0, e);
  long exponent = 0;
  if (e != std::string::npos) {
    std::string_view exp_text(text);
    exp_text.remove_prefix(e + 1);
    if (!exp_text.empty() && exp_text.front() == '+') exp_text.remove_prefix(1);
    const auto [end, ec] =
        std::from_chars(exp_text.data(), exp_text.data() + exp_text.size(), exponent);
    if (ec != std::errc() || end != exp_text.data() + exp_text.size()) {
      return value * std::pow(10.0, shift);
    }
  }
  double shifted = 0.0;
  if (parseDecimal(mantissa + "e" + std::to_string(exponent + shift), shifted) != std::errc() ||
      !std::isfinite(shifted)) {
    return value * std::pow(10.0, shift);
  }
  return shifted;
}

/// Formats a computed value (in the file's unit) for a message.
std::string formatValue(double value) {
  std::ostringstream s;
  s.imbue(std::locale::classic());
  s << value;
  return s.str();
}

/// What a node is, for "got ..." in messages.
/// Ignores every parser event: for counting documents.
class NoEvents : public YAML::EventHandler {
 public:
  void OnDocumentStart(const YAML::Mark&) override {}
  void OnDocumentEnd() override {}
  void OnNull(const YAML::Mark&, YAML::anchor_t) override {}
  void OnAlias(const YAML::Mark&, YAML::anchor_t) override {}
  void OnScalar(const YAML::Mark&, const std::string&, YAML::anchor_t,
                const std::string&) override {}
  void OnSequenceStart(const YAML::Mark&, const std::string&, YAML::anchor_t,
                       YAML::EmitterStyle::value) override {}
  void OnSequenceEnd() override {}
  void OnMapStart(const YAML::Mark&, const std::string&, YAML::anchor_t,
                  YAML::EmitterStyle::value) override {}
  void OnMapEnd() override {}
};

/// The number of YAML documents in `text`, counting at most `limit`. Not YAML::LoadAll: on some
/// malformed texts (a stray ',' at the top level) yaml-cpp 0.7's parser keeps reporting empty
/// documents without consuming anything, and LoadAll loops until memory runs out (found by
/// fuzz/fuzz_robot_file.cpp). Throws YAML::Exception on a syntax error.
int countDocuments(const std::string& text, int limit) {
  std::istringstream in(text);
  YAML::Parser parser(in);
  NoEvents events;
  int count = 0;
  while (count < limit && parser.HandleNextDocument(events)) ++count;
  return count;
}

std::string describe(const YAML::Node& node) {
  switch (node.Type()) {
    case YAML::NodeType::Null:
      return "no value";
    case YAML::NodeType::Scalar:
      return "'" + node.Scalar() + "'";
    case YAML::NodeType::Sequence:
      return "a sequence";
    case YAML::NodeType::Map:
      return "a map";
    case YAML::NodeType::Undefined:
      break;
  }
  return "nothing";
}

std::string join(const std::string& path, const std::string& key) {
  return path.empty() ? key : path + "." + key;
}

std::string indexed(const std::string& path, std::size_t i) {
  return path + "[" + std::to_string(i) + "]";
}

std::string listKeys(std::initializer_list<const char*> keys) {
  std::string out;
  for (const char* k : keys) {
    if (!out.empty()) out += ", ";
    out += k;
  }
  return out;
}

class Parser {
 public:
  explicit Parser(std::string source) : source_(std::move(source)) {}

  [[noreturn]] void fail(const std::string& path, const std::string& problem) const {
    throw Error(path.empty() ? source_ + ": " + problem : source_ + ": " + path + ": " + problem);
  }

  /// The entries of a map, checked for unknown and duplicate keys.
  class Fields {
   public:
    Fields(const Parser& parser, const YAML::Node& map, std::string path,
           std::initializer_list<const char*> allowed)
        : parser_(parser), path_(std::move(path)) {
      for (auto it = map.begin(); it != map.end(); ++it) {
        if (!it->first.IsScalar()) {
          parser_.fail(path_, "expected key names, got " + describe(it->first) + " as a key");
        }
        const std::string key = it->first.Scalar();
        bool known = false;
        for (const char* a : allowed) known = known || key == a;
        if (!known) {
          parser_.fail(join(path_, key),
                       "unknown key (expected one of: " + listKeys(allowed) + ")");
        }
        if (find(key)) parser_.fail(join(path_, key), "duplicate key");
        entries_.emplace_back(key, it->second);
      }
    }

    std::optional<YAML::Node> find(const std::string& key) const {
      for (const auto& [k, node] : entries_) {
        if (k == key) return node;
      }
      return std::nullopt;
    }

    YAML::Node require(const std::string& key) const {
      std::optional<YAML::Node> node = find(key);
      if (!node) parser_.fail(join(path_, key), "missing required key");
      return *node;
    }

    std::string path(const std::string& key) const { return join(path_, key); }

   private:
    const Parser& parser_;
    std::string path_;
    std::vector<std::pair<std::string, YAML::Node>> entries_;
  };

  RobotSpec parse(const std::string& yaml_text) {
    int documents = 0;
    YAML::Node root;
    try {
      documents = countDocuments(yaml_text, 3);
      if (documents == 1) root = YAML::Load(yaml_text);
    } catch (const YAML::Exception& e) {
      std::string where;
      if (!e.mark.is_null()) {
        where = "line " + std::to_string(e.mark.line + 1) + ", column " +
                std::to_string(e.mark.column + 1) + ": ";
      }
      fail("", where + "YAML syntax error: " + e.msg);
    }
    if (documents == 0) fail("", "expected a robot description, got an empty document");
    if (documents > 1) {
      fail("",
           "expected one YAML document, got " + std::string(documents == 2 ? "2" : "more than 2"));
    }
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
    metresPerUnit(unit_name, source_ + ": length_unit");  // throws for an unknown unit
    unit_ = findUnit(unit_name);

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
    if (const std::optional<YAML::Node> c = top.find("cosserat")) {
      if (spec.torsion != TorsionModel::Cosserat)
        fail("cosserat", "settings of the Cosserat model given with torsion: " + torsion +
                             " (expected torsion: cosserat, or no cosserat key)");
      if (!c->IsMap()) fail("cosserat", "expected a map of settings, got " + describe(*c));
      const Fields cf(*this, *c, "cosserat", {"steps_per_radian", "max_step"});
      if (const std::optional<YAML::Node> n = cf.find("steps_per_radian")) {
        const Number v = readNumber(*n, cf.path("steps_per_radian"));
        if (!(v.value >= 1.0))
          fail(cf.path("steps_per_radian"), "expected at least 1, got " + v.text);
        spec.cosserat.steps_per_radian = v.value;
      }
      if (const std::optional<YAML::Node> n = cf.find("max_step"))
        spec.cosserat.max_step = toMetres(readPositive(*n, cf.path("max_step")));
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
    tube.outer_diameter = toMetres(od);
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
           "tube '" + tube.name + "' (OD " + od.text + " " + unit_->name +
               ") does not fit inside tube '" + spec.tubes[index - 1].name + "' (ID " +
               limits[index - 1].inner_diameter_text + " " + unit_->name + ")");
    }

    tube.youngs_modulus = readPositive(f.require("youngs_modulus"), f.path("youngs_modulus")).value;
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
      tube.shear_modulus = readPositive(*g_node, f.path("shear_modulus")).value;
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
      section.length = toMetres(length);
      section.curvature = toPerMetre(curvature);
      tube.sections.push_back(section);
      // Summed in the same order as kinematics::RobotModel, so that both agree on the check.
      own.length_m += section.length;
      own.length += length.value;
    }

    if (const std::optional<YAML::Node> t = f.find("transmission_length")) {
      tube.transmission_length = toMetres(readPositive(*t, f.path("transmission_length")));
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
           "tube '" + tube.name + "' (length " + formatValue(own.length) + " " + unit_->name +
               ") is shorter than tube '" + spec.tubes[index - 1].name + "' around it (length " +
               formatValue(limits[index - 1].length) + " " + unit_->name +
               "); an inner tube must be at least as long as the tube around it");
    }
    limits.push_back(own);
    return tube;
  }

  std::string readString(const YAML::Node& node, const std::string& path) const {
    if (!node.IsScalar()) fail(path, "expected a string, got " + describe(node));
    if (node.Scalar().empty()) fail(path, "expected a non-empty string, got an empty one");
    return node.Scalar();
  }

  void requireNonEmptySequence(const YAML::Node& node, const std::string& path,
                               const char* what) const {
    if (!node.IsSequence()) {
      fail(path,
           std::string("expected a non-empty sequence of ") + what + ", got " + describe(node));
    }
    if (node.size() == 0) {
      fail(path,
           std::string("expected a non-empty sequence of ") + what + ", got an empty sequence");
    }
  }

  Number readNumber(const YAML::Node& node, const std::string& path) const {
    if (!node.IsScalar()) fail(path, "expected a number, got " + describe(node));
    const std::string& tag = node.Tag();
    if (tag == "!") {
      fail(path, "expected a number, got the quoted string '" + node.Scalar() + "'");
    }
    if (tag != "?" && tag != "tag:yaml.org,2002:float" && tag != "tag:yaml.org,2002:int") {
      fail(path, "expected a number, got a value tagged " + tag);
    }
    Number n;
    n.text = node.Scalar();
    std::string lower;
    for (char c : n.text) lower += static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
    if (lower == ".nan" || lower == ".inf" || lower == "+.inf" || lower == "-.inf") {
      fail(path, "expected a finite number, got " + n.text);
    }
    const std::errc ec = parseDecimal(n.text, n.value);
    if (ec == std::errc::result_out_of_range) {
      fail(path, "expected a finite number within the range of a double, got " + n.text);
    }
    if (ec != std::errc()) fail(path, "expected a number, got '" + n.text + "'");
    if (!std::isfinite(n.value)) fail(path, "expected a finite number, got " + n.text);
    return n;
  }

  Number readPositive(const YAML::Node& node, const std::string& path) const {
    Number n = readNumber(node, path);
    if (!(n.value > 0.0)) fail(path, "expected a positive number, got " + n.text);
    return n;
  }

  double toMetres(const Number& n) const {
    return unit_->decimal ? shiftDecimal(n.text, n.value, unit_->exponent)
                          : n.value * unit_->metres;
  }

  double toPerMetre(const Number& n) const {
    return unit_->decimal ? shiftDecimal(n.text, n.value, -unit_->exponent)
                          : n.value / unit_->metres;
  }

  std::string source_;
  const LengthUnit* unit_ = nullptr;

 public:
  /// The tolerances of the tubes parsed so far (parseTube appends one per tube).
  mutable std::vector<TubeTolerances> tolerances_;
};

}  // namespace

double metresPerUnit(const std::string& unit, const std::string& context) {
  const LengthUnit* u = findUnit(unit);
  if (u == nullptr) {
    throw Error(context + ": unknown length unit '" + unit + "' (expected m, cm, mm, um or in)");
  }
  return u->metres;
}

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
  return parseRobotTolerances(detail::readTextFile(path, "robot file"), path);
}

kinematics::RobotModel loadRobot(const std::string& path) {
  kinematics::RobotSpec spec = parseRobotSpec(detail::readTextFile(path, "robot file"), path);
  try {
    return kinematics::RobotModel(std::move(spec));
  } catch (const Error& e) {
    throw Error(path + ": " + e.what());
  }
}

}  // namespace cannula::io

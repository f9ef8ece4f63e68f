#include "cannula/io/design_space_file.hpp"

#include <yaml-cpp/yaml.h>

#include <algorithm>
#include <cmath>
#include <optional>
#include <string>
#include <utility>
#include <vector>

#include "cannula/constants.hpp"
#include "cannula/error.hpp"
#include "cannula/io/length_unit.hpp"
#include "cannula/io/text_file.hpp"
#include "cannula/kinematics/types.hpp"
#include "yaml_strict.hpp"

namespace cannula::io {

namespace {

using detail::describe;
using detail::indexed;
using detail::Number;

/// mm -> m for messages and values (a division-free decimal shift, as the robot files do).
double mm(const Number& n) { return shiftDecimal(n.text, n.value, -3); }

std::string fmtMm(double metres) { return formatNumber(metres * 1e3); }

class Parser : public detail::StrictYaml {
 public:
  explicit Parser(std::string source) : StrictYaml(std::move(source)) {}

  DesignSpace parse(const std::string& text) {
    const std::optional<YAML::Node> document = loadDocument(text, "YAML syntax error");
    if (!document) fail("", "expected a design space, got an empty document");
    const YAML::Node& root = *document;
    if (!root.IsMap()) fail("", "expected a map of design-space keys, got " + describe(root));
    const Fields top(*this, root, "",
                     {"name", "youngs_modulus", "poisson_ratio", "strain_limit", "nesting_gap",
                      "catalogue", "tubes"});
    DesignSpace space;
    space.source = source();
    space.name = readString(top.require("name"), "name");
    space.youngs_modulus = readPositive(top.require("youngs_modulus"), "youngs_modulus").value;
    const Number nu = readNumber(top.require("poisson_ratio"), "poisson_ratio");
    if (!(nu.value > -1.0 && nu.value <= 0.5))
      fail("poisson_ratio", "expected a number in (-1, 0.5], got " + nu.text);
    space.poisson_ratio = nu.value;
    if (const std::optional<YAML::Node> s = top.find("strain_limit"))
      space.strain_limit = readPositive(*s, "strain_limit").value;
    const Number gap = readNumber(top.require("nesting_gap"), "nesting_gap");
    if (gap.value < 0.0) fail("nesting_gap", "expected a number >= 0 (mm), got " + gap.text);
    space.nesting_gap = mm(gap);

    const YAML::Node catalogue = top.require("catalogue");
    requireNonEmptySequence(catalogue, "catalogue", "[OD, ID] pairs (mm)");
    for (std::size_t i = 0; i < catalogue.size(); ++i) {
      const std::string path = indexed("catalogue", i);
      const std::pair<Number, Number> p = readPair(catalogue[i], path, "[OD, ID] (mm)");
      if (!(p.first.value > 0.0))
        fail(indexed(path, 0), "expected an outer diameter > 0 (mm), got " + p.first.text);
      if (!(p.second.value >= 0.0 && p.second.value < p.first.value))
        fail(indexed(path, 1), "expected an inner diameter >= 0 and below the outer diameter (" +
                                   p.first.text + " mm), got " + p.second.text);
      const TubeSize size{mm(p.first), mm(p.second)};
      for (std::size_t j = 0; j < space.catalogue.size(); ++j) {
        if (space.catalogue[j].outer_diameter == size.outer_diameter &&
            space.catalogue[j].inner_diameter == size.inner_diameter)
          fail(path, "the size [" + p.first.text + ", " + p.second.text +
                         "] is listed twice (also " + indexed("catalogue", j) + ")");
      }
      space.catalogue.push_back(size);
    }

    const YAML::Node tubes = top.require("tubes");
    requireNonEmptySequence(tubes, "tubes", "tubes");
    if (tubes.size() > static_cast<std::size_t>(kinematics::kMaxTubes))
      fail("tubes", "expected at most " + std::to_string(kinematics::kMaxTubes) + " tubes, got " +
                        std::to_string(tubes.size()));
    for (std::size_t i = 0; i < tubes.size(); ++i)
      space.tubes.push_back(parseTube(tubes[i], indexed("tubes", i), space));

    checkConsistency(space, *this);
    return space;
  }

  /// The cross-field rules (length maxima, curvatures the strain limit allows, the nesting
  /// chain), with key paths.
  static void checkConsistency(const DesignSpace& space, const StrictYaml& reader) {
    for (std::size_t i = 1; i < space.tubes.size(); ++i) {
      if (space.tubes[i].length_max < space.tubes[i - 1].length_max + 0.1e-3 - 1e-12)
        reader.fail(indexed("tubes", i) + ".length[1]",
                    "the longest length (" + fmtMm(space.tubes[i].length_max) +
                        " mm) is not at least 0.1 mm longer than that of the tube around it (" +
                        indexed("tubes", i - 1) + ": " + fmtMm(space.tubes[i - 1].length_max) +
                        " mm): an inner tube must be longer than the tube around it");
    }
    for (std::size_t i = 0; i < space.tubes.size(); ++i) {
      const TubeBounds& t = space.tubes[i];
      if (t.curved && !space.catalogue.empty()) {
        // The strain limit caps a tube's curvature at 2 strain / OD: no size of the catalogue,
        // not even the thinnest, may bend as much as the smallest curvature asked for, so every
        // design would break the bound (the decoder clamps to the strain limit).
        double thinnest = space.catalogue.front().outer_diameter;
        for (const TubeSize& s : space.catalogue) thinnest = std::min(thinnest, s.outer_diameter);
        const double most = 2.0 * space.strain_limit / thinnest;
        if (t.curvature_min > most)
          reader.fail(indexed("tubes", i) + ".curvature",
                      "the smallest curvature, " + formatNumber(t.curvature_min) +
                          " 1/m, bends even the thinnest catalogue tube (OD " +
                          formatNumber(thinnest * 1e3) + " mm) beyond the strain limit " +
                          formatNumber(100.0 * space.strain_limit) + " %, which allows at most " +
                          formatNumber(most) + " 1/m");
      }
    }
    const int chain = longestNestingChain(space.catalogue, space.nesting_gap);
    if (chain < static_cast<int>(space.tubes.size()))
      reader.fail("catalogue", "its sizes nest at most " + std::to_string(chain) +
                                   " deep with the nesting gap of " + fmtMm(space.nesting_gap) +
                                   " mm, but the space has " + std::to_string(space.tubes.size()) +
                                   " tubes");
  }

 private:
  std::pair<Number, Number> readPair(const YAML::Node& node, const std::string& path,
                                     const char* what) const {
    if (!node.IsSequence() || node.size() != 2)
      fail(path, std::string("expected ") + what + ", got " + describe(node));
    return {readNumber(node[0], indexed(path, 0)), readNumber(node[1], indexed(path, 1))};
  }

  /// A [min, max] range with min >= `lowest` (or > when `strict`); values as written.
  std::pair<Number, Number> readRange(const YAML::Node& node, const std::string& path,
                                      const char* unit, double lowest, bool strict) const {
    const std::pair<Number, Number> r = readPair(node, path, "[min, max]");
    const bool low_ok = strict ? r.first.value > lowest : r.first.value >= lowest;
    if (!low_ok)
      fail(indexed(path, 0), std::string("expected a number ") + (strict ? "> " : ">= ") +
                                 formatNumber(lowest) + " (" + unit + "), got " + r.first.text);
    if (!(r.first.value <= r.second.value))
      fail(path, "expected min <= max, got [" + r.first.text + ", " + r.second.text + "]");
    return r;
  }

  TubeBounds parseTube(const YAML::Node& node, const std::string& path,
                       const DesignSpace& space) const {
    if (!node.IsMap()) fail(path, "expected a map describing a tube, got " + describe(node));
    const Fields f(*this, node, path,
                   {"name", "curved", "curvature", "curved_length", "length", "transmission_length",
                    "rotation_limits_deg", "tip_arc"});
    TubeBounds t;
    t.name = readString(f.require("name"), f.path("name"));
    for (std::size_t j = 0; j < space.tubes.size(); ++j)
      if (space.tubes[j].name == t.name)
        fail(f.path("name"),
             "duplicate tube name '" + t.name + "' (also " + indexed("tubes", j) + ".name)");
    t.curved = readBool(f.require("curved"), f.path("curved"));
    const std::optional<YAML::Node> k = f.find("curvature");
    const std::optional<YAML::Node> c = f.find("curved_length");
    if (t.curved) {
      if (!k) fail(f.path("curvature"), "missing required key (the tube may be curved)");
      if (!c) fail(f.path("curved_length"), "missing required key (the tube may be curved)");
    }
    if (k) {
      const auto r = readRange(*k, f.path("curvature"), "1/m", 0.0, false);
      if (t.curved && !(r.second.value > 0.0))
        fail(
            indexed(f.path("curvature"), 1),
            "expected a maximum curvature > 0 for a tube that may be curved, got " + r.second.text);
      if (!t.curved && r.second.value != 0.0)
        fail(f.path("curvature"), "expected [0, 0] for a straight tube (curved: false), got [" +
                                      r.first.text + ", " + r.second.text + "]");
      t.curvature_min = r.first.value;
      t.curvature_max = r.second.value;
    }
    if (c) {
      const auto r = readRange(*c, f.path("curved_length"), "mm", 0.0, false);
      if (!t.curved && r.second.value != 0.0)
        fail(f.path("curved_length"), "expected [0, 0] for a straight tube (curved: false), got [" +
                                          r.first.text + ", " + r.second.text + "]");
      t.curved_length_min = mm(r.first);
      t.curved_length_max = mm(r.second);
    }
    const auto l = readRange(f.require("length"), f.path("length"), "mm", 0.0, true);
    t.length_min = mm(l.first);
    t.length_max = mm(l.second);
    if (t.curved && t.curved_length_min > t.length_max)
      fail(indexed(f.path("curved_length"), 0),
           "the shortest curved length (" + fmtMm(t.curved_length_min) +
               " mm) is longer than the longest tube (length max " + l.second.text + " mm)");
    t.transmission_length =
        mm(readPositive(f.require("transmission_length"), f.path("transmission_length")));
    if (const std::optional<YAML::Node> r = f.find("rotation_limits_deg")) {
      const std::pair<Number, Number> p =
          readPair(*r, f.path("rotation_limits_deg"), "[min, max] (deg)");
      if (!(p.first.value <= p.second.value))
        fail(f.path("rotation_limits_deg"),
             "expected min <= max, got [" + p.first.text + ", " + p.second.text + "]");
      if (!(p.first.value <= 0.0 && p.second.value >= 0.0))
        fail(f.path("rotation_limits_deg"),
             "expected a range that contains 0 (the untwisted rest every state is turned from), "
             "got [" +
                 p.first.text + ", " + p.second.text + "]");
      t.rotation_min = p.first.value * kRadiansPerDegree;
      t.rotation_max = p.second.value * kRadiansPerDegree;
    }
    if (const std::optional<YAML::Node> a = f.find("tip_arc")) {
      const std::string ap = f.path("tip_arc");
      if (!t.curved)
        fail(ap, "a tip arc needs a tube that may be curved (curved: true), got curved: false");
      if (!a->IsMap()) fail(ap, "expected a map {curvature, length}, got " + describe(*a));
      const Fields af(*this, *a, ap, {"curvature", "length"});
      const auto kr = readRange(af.require("curvature"), af.path("curvature"), "1/m",
                                -std::numeric_limits<double>::infinity(), false);
      const auto lr = readRange(af.require("length"), af.path("length"), "mm", 0.0, true);
      t.tip_arc = true;
      t.tip_curvature_min = kr.first.value;
      t.tip_curvature_max = kr.second.value;
      t.tip_length_min = mm(lr.first);
      t.tip_length_max = mm(lr.second);
      if (t.tip_length_min > t.length_max)
        fail(indexed(af.path("length"), 0),
             "the shortest tip arc (" + lr.first.text +
                 " mm) is longer than the longest tube (length max " + l.second.text + " mm)");
    }
    return t;
  }
};

}  // namespace

bool nestsInside(const TubeSize& inner, const TubeSize& outer, double nesting_gap) {
  return inner.outer_diameter <= outer.inner_diameter - nesting_gap + 1e-12;
}

int longestNestingChain(const std::vector<TubeSize>& catalogue, double nesting_gap) {
  // depth[j]: the longest chain starting with size j (as the outermost); sizes sorted by OD so
  // every size that fits inside j comes earlier.
  std::vector<TubeSize> sorted = catalogue;
  std::sort(sorted.begin(), sorted.end(), [](const TubeSize& a, const TubeSize& b) {
    return a.outer_diameter < b.outer_diameter;
  });
  std::vector<int> depth(sorted.size(), 1);
  int best = 0;
  for (std::size_t j = 0; j < sorted.size(); ++j) {
    for (std::size_t k = 0; k < j; ++k)
      if (nestsInside(sorted[k], sorted[j], nesting_gap))
        depth[j] = std::max(depth[j], depth[k] + 1);
    best = std::max(best, depth[j]);
  }
  return best;
}

void requireValid(const DesignSpace& space) {
  const detail::StrictYaml reader(space.source);
  auto finite = [](double v) { return std::isfinite(v); };
  if (space.name.empty()) reader.fail("name", "expected a non-empty name");
  if (!(space.youngs_modulus > 0.0) || !finite(space.youngs_modulus))
    reader.fail("youngs_modulus", "expected a finite number > 0 (Pa)");
  if (!(space.poisson_ratio > -1.0 && space.poisson_ratio <= 0.5))
    reader.fail("poisson_ratio", "expected a number in (-1, 0.5]");
  if (!(space.strain_limit > 0.0) || !finite(space.strain_limit))
    reader.fail("strain_limit", "expected a finite number > 0");
  if (!(space.nesting_gap >= 0.0) || !finite(space.nesting_gap))
    reader.fail("nesting_gap", "expected a finite number >= 0");
  if (space.catalogue.empty()) reader.fail("catalogue", "expected at least one tube size");
  for (std::size_t i = 0; i < space.catalogue.size(); ++i) {
    const TubeSize& s = space.catalogue[i];
    if (!(s.outer_diameter > 0.0) || !finite(s.outer_diameter) || !(s.inner_diameter >= 0.0) ||
        !(s.inner_diameter < s.outer_diameter))
      reader.fail(indexed("catalogue", i), "expected OD > 0 and 0 <= ID < OD");
  }
  if (space.tubes.empty() || space.tubes.size() > static_cast<std::size_t>(kinematics::kMaxTubes))
    reader.fail("tubes", "expected 1 to " + std::to_string(kinematics::kMaxTubes) + " tubes");
  for (std::size_t i = 0; i < space.tubes.size(); ++i) {
    const TubeBounds& t = space.tubes[i];
    const std::string p = indexed("tubes", i);
    if (t.name.empty()) reader.fail(p + ".name", "expected a non-empty name");
    for (std::size_t j = 0; j < i; ++j)
      if (space.tubes[j].name == t.name) reader.fail(p + ".name", "duplicate tube name");
    const bool ok_k = t.curvature_min >= 0.0 && t.curvature_min <= t.curvature_max &&
                      finite(t.curvature_max) &&
                      (t.curved ? t.curvature_max > 0.0 : t.curvature_max == 0.0);
    if (!ok_k)
      reader.fail(p + ".curvature",
                  "expected 0 <= min <= max (max > 0 when curved, 0 "
                  "when straight)");
    const bool ok_c = t.curved_length_min >= 0.0 && t.curved_length_min <= t.curved_length_max &&
                      finite(t.curved_length_max) && (t.curved || t.curved_length_max == 0.0);
    if (!ok_c) reader.fail(p + ".curved_length", "expected 0 <= min <= max (0 when straight)");
    if (!(t.length_min > 0.0 && t.length_min <= t.length_max && finite(t.length_max)))
      reader.fail(p + ".length", "expected 0 < min <= max");
    if (t.curved && t.curved_length_min > t.length_max)
      reader.fail(p + ".curved_length", "the shortest curved length exceeds the longest tube");
    if (!(t.transmission_length > 0.0) || !finite(t.transmission_length))
      reader.fail(p + ".transmission_length", "expected a finite number > 0");
    if (!(t.rotation_min <= t.rotation_max))
      reader.fail(p + ".rotation_limits_deg", "expected min <= max");
    if (t.tip_arc) {
      if (!t.curved) reader.fail(p + ".tip_arc", "a tip arc needs a tube that may be curved");
      if (!(t.tip_curvature_min <= t.tip_curvature_max) || !finite(t.tip_curvature_min) ||
          !finite(t.tip_curvature_max))
        reader.fail(p + ".tip_arc.curvature", "expected finite min <= max");
      if (!(t.tip_length_min > 0.0 && t.tip_length_min <= t.tip_length_max &&
            finite(t.tip_length_max)))
        reader.fail(p + ".tip_arc.length", "expected 0 < min <= max");
      if (t.tip_length_min > t.length_max)
        reader.fail(p + ".tip_arc.length", "the shortest tip arc exceeds the longest tube");
    } else if (t.tip_curvature_min != 0.0 || t.tip_curvature_max != 0.0 ||
               t.tip_length_min != 0.0 || t.tip_length_max != 0.0) {
      reader.fail(p + ".tip_arc", "expected [0, 0] bounds without a tip arc (tip_arc false)");
    }
  }
  Parser::checkConsistency(space, reader);
}

DesignSpace parseDesignSpace(const std::string& yaml_text, const std::string& source) {
  return Parser(source).parse(yaml_text);
}

DesignSpace loadDesignSpace(const std::string& path) {
  return parseDesignSpace(readTextFile(path, "design space"), path);
}

}  // namespace cannula::io

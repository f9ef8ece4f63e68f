/// \file
/// Helpers shared by the `cannula` subcommands (see cli_util.hpp).

#include "cli_util.hpp"

#include <sys/stat.h>
#include <unistd.h>

#include <algorithm>
#include <cctype>
#include <cerrno>
#include <charconv>
#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <iostream>
#include <limits>
#include <locale>
#include <sstream>
#include <system_error>

#include "cannula/error.hpp"
#include "cannula/io/file_digest.hpp"
#include "cannula/planning/ompl_setup.hpp"

namespace cannula::cli {

using json = nlohmann::json;
using kinematics::TubeVector;

// --- strict number parsing --------------------------------------------------------------------

/// Removes leading and trailing blanks.
std::string_view trim(std::string_view s) {
  while (!s.empty() && (s.front() == ' ' || s.front() == '\t')) s.remove_prefix(1);
  while (!s.empty() && (s.back() == ' ' || s.back() == '\t')) s.remove_suffix(1);
  return s;
}

bool parseDecimal(std::string_view text, double& value) {
  return io::parseDecimal(text, value) == std::errc();
}

/// Parses one finite number; `what` names it in messages (e.g. "--translation" or
/// "--translation (entry 2 of 3)"). Throws cannula::Error for anything else.
Number parseFinite(std::string_view raw, const std::string& option, const std::string& where) {
  Number n;
  n.text = std::string(trim(raw));
  if (n.text.empty()) throw Error(option + ": expected a number, got an empty entry" + where);
  const std::errc parsed = io::parseDecimal(n.text, n.value);
  if (parsed == std::errc::result_out_of_range) {
    throw Error(option + ": '" + n.text + "'" + where +
                " is out of range: a number must lie within +-1.8e308 (and be 0 or above "
                "2.2e-308 in magnitude)");
  }
  if (parsed != std::errc()) {
    throw Error(option + ": expected a number, got '" + n.text + "'" + where);
  }
  if (!std::isfinite(n.value)) {
    throw Error(option + ": expected a finite number, got '" + n.text + "'" + where);
  }
  return n;
}

/// Parses a comma-separated list of exactly `count` finite numbers, one per `per` (e.g.
/// "tube"). Throws cannula::Error naming `option` on a wrong count or a bad entry.
std::vector<Number> parseList(const std::string& text, const std::string& option, int count,
                              const char* per) {
  std::vector<std::string_view> entries;
  if (!trim(text).empty()) {
    std::string_view rest(text);
    for (;;) {
      const std::size_t comma = rest.find(',');
      entries.push_back(rest.substr(0, comma));
      if (comma == std::string_view::npos) break;
      rest.remove_prefix(comma + 1);
    }
  }
  if (entries.size() != static_cast<std::size_t>(count)) {
    std::ostringstream s;
    s << option << ": expected " << count << " comma-separated number" << (count == 1 ? "" : "s")
      << " (one per " << per << "), got ";
    if (entries.empty()) {
      s << "none";
    } else {
      s << entries.size();
      if (trim(entries.back()).empty())
        s << " (the last one empty: a comma at the end?)";
      else if (trim(entries.front()).empty())
        s << " (the first one empty: a comma at the start?)";
    }
    throw Error(s.str());
  }
  std::vector<Number> numbers;
  for (std::size_t i = 0; i < entries.size(); ++i) {
    const std::string where =
        count == 1 ? std::string()
                   : " (entry " + std::to_string(i + 1) + " of " + std::to_string(count) + ")";
    numbers.push_back(parseFinite(entries[i], option, where));
  }
  return numbers;
}

/// One length per tube (the robot file's unit on the command line) in metres.
TubeVector parseLengths(const std::string& text, const std::string& option, int tubes,
                        const LengthScale& scale) {
  const std::vector<Number> numbers = parseList(text, option, tubes, "tube");
  TubeVector v(tubes);
  for (int i = 0; i < tubes; ++i) {
    v[i] = scale.toMetres(numbers[static_cast<std::size_t>(i)].text,
                          numbers[static_cast<std::size_t>(i)].value);
  }
  return v;
}

/// One angle per tube (degrees on the command line) in radians.
TubeVector parseAngles(const std::string& text, const std::string& option, int tubes) {
  const std::vector<Number> numbers = parseList(text, option, tubes, "tube");
  TubeVector v(tubes);
  for (int i = 0; i < tubes; ++i) v[i] = toRadians(numbers[static_cast<std::size_t>(i)].value);
  return v;
}

/// A positive finite number (in whatever unit the option documents).
Number parsePositive(const std::string& text, const std::string& option) {
  Number n = parseFinite(text, option, "");
  if (!(n.value > 0.0)) throw Error(option + ": expected a positive number, got '" + n.text + "'");
  return n;
}

/// An integer in [lo, hi].
int parseInteger(const std::string& text, const std::string& option, int lo, int hi) {
  const std::string t(trim(text));
  int value = 0;
  const auto [end, ec] = std::from_chars(t.data(), t.data() + t.size(), value);
  if (t.empty() || ec != std::errc() || end != t.data() + t.size() || value < lo || value > hi) {
    throw Error(option + ": expected an integer from " + std::to_string(lo) + " to " +
                std::to_string(hi) + ", got '" + t + "'");
  }
  return value;
}

/// A finite number, or null (JSON has no NaN or infinity).
json number(double v) { return std::isfinite(v) ? json(v) : json(nullptr); }

/// Prints one JSON object on stdout.
namespace {
std::vector<std::string>& warnings() {
  static std::vector<std::string> all;
  return all;
}
std::vector<std::string>& arguments() {
  static std::vector<std::string> all;
  return all;
}
}  // namespace

void startCommandLine(std::vector<std::string> args) {
  warnings().clear();
  arguments() = std::move(args);
}

const std::vector<std::string>& commandLine() { return arguments(); }

const std::vector<std::string>& warningsSoFar() { return warnings(); }

void warn(const std::vector<std::string>& messages) {
  for (const std::string& m : messages) {
    std::cerr << "cannula: warning: " << m << '\n';
    warnings().push_back(m);
  }
}

void warnExtension(const std::string& path, const std::string& option,
                   const std::vector<std::string>& extensions, const std::string& format) {
  std::string ext = std::filesystem::path(path).extension().string();
  std::transform(ext.begin(), ext.end(), ext.begin(),
                 [](unsigned char c) { return static_cast<char>(std::tolower(c)); });
  if (std::find(extensions.begin(), extensions.end(), ext) != extensions.end()) return;
  std::string expected;
  for (const std::string& e : extensions) expected += (expected.empty() ? "" : " or ") + e;
  warn({option + " " + path + ": the file written is " + format + " (" + expected + " expected)"});
}

std::string jsonText(const json& j, int indent) {
  return j.dump(indent, ' ', false, json::error_handler_t::replace);
}

void emit(const json& j) {
  if (warnings().empty() || !j.is_object()) {
    std::cout << jsonText(j, 2) << '\n' << std::flush;
    return;
  }
  json with = j;
  with["warnings"] = warnings();
  std::cout << jsonText(with, 2) << '\n' << std::flush;
}

/// A number for text output (6 significant digits, locale-independent).
std::string fmt(double v) { return io::formatNumber(v); }

void requireAtMost(const std::vector<CountBound>& bounds, const Number& given, double length_m,
                   const std::string& option, const LengthScale& scale) {
  const auto holds = [&](double metres) {
    for (const CountBound& b : bounds)
      if (!(b.count(metres) <= b.limit)) return false;
    return true;
  };
  const CountBound* failed = nullptr;
  double count = 0.0;
  for (const CountBound& b : bounds) {
    count = b.count(length_m);
    if (!(count <= b.limit)) {
      failed = &b;
      break;
    }
  }
  if (failed == nullptr) return;
  // Counts in whole digits while they fit, so that one just above the limit does not print as
  // the limit itself ("1e+06 ..., more than the limit 1e+06").
  const auto whole = [](double n) {
    if (!std::isfinite(n)) return std::string("more than 1e+308");
    return n < 1e15 ? std::to_string(static_cast<long long>(std::ceil(n))) : fmt(n);
  };
  const std::string said = option + " " + given.text + " " + scale.unit + ": gives " +
                           whole(count) + " " + failed->what + ", more than the limit " +
                           whole(failed->limit);
  // Each count is about (backbone length) / length: the length giving each limit, the largest,
  // rounded up to 2 significant digits in the user's unit, then raised digit by digit (2
  // significant ones) until every bound holds (the counts' constant terms).
  // (A length so small that a count overflows is first scaled up until the count is finite.)
  double at_least = 0.0;
  for (const CountBound& b : bounds) {
    double l = length_m;
    for (int k = 0; k < 40 && !std::isfinite(b.count(l)); ++k) l *= 1e10;
    at_least = std::max(at_least, scale.fromMetres(l) * b.count(l) / b.limit);
  }
  const auto step = [](double x) { return std::pow(10.0, std::floor(std::log10(x)) - 1.0); };
  const auto roundUp = [&](double x) { return std::ceil(x / step(x) * (1.0 - 1e-12)) * step(x); };
  if (std::isfinite(at_least) && at_least > 0.0) {
    double suggestion = roundUp(at_least);
    for (int k = 0; k < 200 && std::isfinite(suggestion); ++k) {
      if (holds(scale.toMetres(fmt(suggestion), suggestion)))
        throw Error(said + "; give at least " + fmt(suggestion) + " " + scale.unit);
      suggestion = roundUp(suggestion + step(suggestion));
    }
  }
  throw Error(said + "; no " + option + " keeps every count within its limit");
}

/// An unsigned 64-bit integer (decimal digits only).
std::uint64_t parseUnsigned64(const std::string& text, const std::string& option) {
  const std::string t(trim(text));
  std::uint64_t value = 0;
  const auto [end, ec] = std::from_chars(t.data(), t.data() + t.size(), value);
  if (t.empty() || ec != std::errc() || end != t.data() + t.size()) {
    throw Error(option + ": expected an integer from 0 to " +
                std::to_string(std::numeric_limits<std::uint64_t>::max()) + ", got '" + t + "'");
  }
  return value;
}

/// Throws cannula::Error unless the directory `path` would be written into exists (so that a
/// bad output path is refused before planning, not after).
void requireWritableDirectory(const std::string& path, const char* option) {
  const std::size_t slash = path.find_last_of('/');
  const std::string dir = slash == std::string::npos ? "." : path.substr(0, slash == 0 ? 1 : slash);
  struct stat st {};
  if (path.empty() || path.back() == '/') {
    throw Error(std::string(option) + ": expected a file path, got '" + path + "'");
  }
  if (::stat(dir.c_str(), &st) != 0 || !S_ISDIR(st.st_mode)) {
    throw Error(std::string(option) + ": expected a file in an existing directory, got '" + path +
                "' (no directory '" + dir + "')");
  }
  if (::stat(path.c_str(), &st) == 0 && S_ISDIR(st.st_mode)) {
    throw Error(std::string(option) + ": expected a file path, got the directory '" + path + "'");
  }
  requireOutputName(path, option);
  std::string probe = (dir == "/" ? std::string() : dir) + "/.cannula-probe-XXXXXX";
  const int fd = ::mkstemp(probe.data());
  if (fd < 0) {
    const int err = errno;
    throw Error(std::string(option) + ": cannot write into the directory '" + dir +
                "': " + std::generic_category().message(err) + " (nothing was done)");
  }
  ::close(fd);
  ::unlink(probe.c_str());
}

std::string clearanceText(double clearance_m, const LengthScale& scale) {
  if (std::isinf(clearance_m) && clearance_m > 0) return "no obstacles in the scene";
  return "min clearance " + fmt(scale.fromMetres(clearance_m)) + " " + scale.unit;
}

std::vector<NamedPath> sceneInputs(const std::string& scene_path, const std::string& option) {
  std::vector<NamedPath> inputs;
  for (const io::SceneFile& d : io::sceneFiles(scene_path))
    inputs.push_back({d.path, d.role == "scene" ? option + " (the scene file)"
                                                : "the scene's " + d.role + " file"});
  return inputs;
}

}  // namespace cannula::cli

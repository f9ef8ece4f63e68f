#pragma once
/// \file
/// Helpers shared by the `cannula` subcommands (every src/cli/*_command(s).cpp): units, strict
/// number parsing of command-line lists, and output. Private to the command-line tool.

#include <cstdint>
#include <functional>
#include <nlohmann/json.hpp>
#include <string>
#include <string_view>
#include <vector>

#include "cannula/constants.hpp"
#include "cannula/io/atomic_file.hpp"
#include "cannula/io/file_digest.hpp"
#include "cannula/io/length_unit.hpp"
#include "cannula/kinematics/limit_messages.hpp"
#include "cannula/kinematics/robot_model.hpp"

namespace cannula::cli {

/// Degrees to radians.
inline double toRadians(double degrees) { return degrees * (kPi / 180.0); }
/// Radians to degrees.
inline double toDegrees(double radians) { return radians * (180.0 / kPi); }

// --- units ------------------------------------------------------------------------------------

/// The robot file's length unit and its conversion to and from metres (io::LengthUnit, the one
/// unit module of cannula::io), with the unit's name under the member name the commands use.
struct LengthScale : io::LengthUnit {
  std::string unit;  ///< "m", "cm", "mm", "um" or "in" (the same as name)

  /// The scale of `unit`; `context` names the source in the error for an unknown unit.
  static LengthScale of(const std::string& unit, const std::string& context) {
    LengthScale s;
    static_cast<io::LengthUnit&>(s) = io::LengthUnit::of(unit, context);
    s.unit = s.name;
    return s;
  }
};

// --- strict number parsing --------------------------------------------------------------------

/// Removes leading and trailing blanks.
std::string_view trim(std::string_view s);

/// Parses the whole of `text` as a decimal number (locale-independent, correctly rounded; an
/// optional leading '+'). Returns false unless all of it is a number within the range of a
/// double; non-finite spellings ("nan", "inf") parse, the caller refuses them.
bool parseDecimal(std::string_view text, double& value);

/// A number as written on the command line.
struct Number {
  std::string text;  ///< trimmed, as written
  double value = 0.0;
};

/// Parses one finite number; `what` names it in messages (e.g. "--translation" or
/// "--translation (entry 2 of 3)"). Throws cannula::Error for anything else.
Number parseFinite(std::string_view raw, const std::string& option, const std::string& where);

/// Parses a comma-separated list of exactly `count` finite numbers, one per `per` (e.g.
/// "tube"). Throws cannula::Error naming `option` on a wrong count or a bad entry.
std::vector<Number> parseList(const std::string& text, const std::string& option, int count,
                              const char* per);

/// One length per tube (the robot file's unit on the command line) in metres.
kinematics::TubeVector parseLengths(const std::string& text, const std::string& option, int tubes,
                                    const LengthScale& scale);

/// One angle per tube (degrees on the command line) in radians.
kinematics::TubeVector parseAngles(const std::string& text, const std::string& option, int tubes);

/// A positive finite number (in whatever unit the option documents).
Number parsePositive(const std::string& text, const std::string& option);

/// An integer in [lo, hi].
int parseInteger(const std::string& text, const std::string& option, int lo, int hi);

/// An unsigned 64-bit integer (decimal digits only).
std::uint64_t parseUnsigned64(const std::string& text, const std::string& option);

/// How the command line's messages speak: `scale`'s unit, degrees, tubes from 1 (as --tubes
/// and the p1/a1 columns count them).
inline kinematics::MessageUnits messageUnits(const LengthScale& scale) {
  return {scale.unit, scale.metres, true, true};
}

/// A count that a length option makes (pieces, points, vertices), as a function of the length
/// (m; non-increasing in it), and its limit.
struct CountBound {
  std::function<double(double)> count;
  double limit = 0.0;
  const char* what = "";  ///< what is counted, e.g. "backbone points per state at most"
};

/// Refuses, in the user's unit, a length option that would make too many pieces: throws
/// cannula::Error "<option> <text> <unit>: gives <count> <what>, more than the limit <limit>;
/// give at least <x> <unit>" naming the first bound with count(length_m) > limit. Counts are
/// printed in whole digits up to 1e15; x is the least length of 2 significant digits (in the
/// user's unit) at which every bound holds, or the message says that no length keeps every
/// count within its limit. `length_m` is the option's value in metres.
void requireAtMost(const std::vector<CountBound>& bounds, const Number& given, double length_m,
                   const std::string& option, const LengthScale& scale);

/// Throws cannula::Error naming `option` unless `path` names a file (not a folder) in a folder
/// that exists and takes a new file (a probe file is made there and removed at once, so a
/// read-only or full folder is refused whoever runs the command): a bad output path is refused
/// before the work, not after.
void requireWritableDirectory(const std::string& path, const char* option);

// Output-path checks (requireOutputName, NamedPath, sameFile, requireDistinctFiles) live in
// io/atomic_file.hpp, shared with the Python bindings.
using io::NamedPath;
using io::requireDistinctFiles;
using io::requireOutputName;
using io::sameFile;

/// The inputs of a scene file for requireDistinctFiles: the scene given to `option` and every
/// file it names (io::sceneFiles: the scene's text is read, not the files).
std::vector<NamedPath> sceneInputs(const std::string& scene_path, const std::string& option);

// --- output -------------------------------------------------------------------------------------

/// "min clearance <x> <unit>", or "no obstacles in the scene" for an infinite clearance (a scene
/// that declares none), in the text output of plan and validate.
std::string clearanceText(double clearance_m, const LengthScale& scale);

/// A finite number, or null (JSON has no NaN or infinity).
nlohmann::json number(double v);

/// The text of `j` (indented by `indent` spaces; -1: one line). Bytes that are not UTF-8 (a
/// command-line argument or a path may hold any) are written as U+FFFD instead of throwing, as
/// nlohmann::json's dump() would.
std::string jsonText(const nlohmann::json& j, int indent = -1);

/// Prints one JSON object on stdout (jsonText, indented by 2).
void emit(const nlohmann::json& j);

/// Reports implausible input (environment/plausibility.hpp): each message on stderr as
/// "cannula: warning: ..." at once, and in the `warnings` array of the JSON object emit()
/// prints afterwards.
void warn(const std::vector<std::string>& messages);

/// A warning (warn) when the file name `path` given to `option` does not end in one of
/// `extensions` (lowercase, with the dot; compared case-insensitively): "--out t.csv: the file
/// written is JSON (.json expected)". Writing goes on: the name is the user's choice.
void warnExtension(const std::string& path, const std::string& option,
                   const std::vector<std::string>& extensions, const std::string& format);

/// The state of one command line, set by run() before it parses: no warnings yet, and
/// `arguments` (argv without the program name) as commandLine() returns them (the trajectory
/// file records them).
void startCommandLine(std::vector<std::string> arguments);
const std::vector<std::string>& commandLine();

/// The messages warn() has reported since startCommandLine, in order (for files that record
/// them, as `cannula tasks`' summary does).
const std::vector<std::string>& warningsSoFar();

/// A number for text output (6 significant digits, locale-independent).
std::string fmt(double v);

}  // namespace cannula::cli

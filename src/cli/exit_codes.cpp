/// \file
/// The table of exit codes of the `cannula` tool and the footers generated from it
/// (exit_codes.hpp).

#include "exit_codes.hpp"

namespace cannula::cli {

namespace {

/// One row of the table.
struct ExitCodeRow {
  ExitCode code;
  const char* scope;    ///< the subcommands the code belongs to ("" for every one)
  const char* meaning;  ///< what it means, for the footers
};

/// The exit codes, in the order of the tool's footer.
constexpr ExitCodeRow kExitCodes[] = {
    {kExitOk, "", "ok"},
    {kExitUsage, "", "invalid input or usage"},
    {kExitOutsideLimits, "", "outside the joint limits"},
    {kExitNotConverged, "", "not converged"},
    {kExitStartInvalid, "plan", "start invalid"},
    {kExitUnreachable, "plan", "target unreachable"},
    {kExitNoPath, "plan", "no path within the time"},
    {kExitTrajectoryInvalid, "validate", "trajectory invalid"},
    {kExitFitFailed, "calibrate", "the fit failed"},
    {kExitInterrupted, "plan, tasks, design",
     "interrupted by SIGINT or SIGTERM (plan: before a path was found, nothing written; tasks: "
     "the finished tasks written; design: nothing written)"},
    {kExitConfigurationInvalid, "check",
     "state invalid as plan judges one (in collision, within the clearance, below the margin, "
     "snaps from rest, or the base outside the lumen)"},
    {kExitTasksUnsolved, "tasks", "the run completed, some tasks are unsolved"},
    {kExitInternal, "", "internal error"},
};

const ExitCodeRow& row(ExitCode code) {
  for (const ExitCodeRow& r : kExitCodes) {
    if (r.code == code) return r;
  }
  return kExitCodes[sizeof kExitCodes / sizeof kExitCodes[0] - 1];  // unreachable: every code
}

}  // namespace

std::string exitCodeFooter() {
  std::string out = "Exit codes: ";
  bool first = true;
  for (const ExitCodeRow& r : kExitCodes) {
    if (r.code == kExitInternal) continue;
    if (!first) out += ", ";
    first = false;
    out += std::to_string(r.code) + " ";
    if (*r.scope != '\0') out += std::string(r.scope) + ": ";
    out += r.meaning;
  }
  const ExitCodeRow& internal = row(kExitInternal);
  return out + " (" + std::to_string(internal.code) + ": " + internal.meaning + ").";
}

std::string exitCodesText(std::initializer_list<ExitCodeUse> uses, const char* separator) {
  std::string out = "Exit codes: ";
  bool first = true;
  for (const ExitCodeUse& u : uses) {
    if (!first) out += separator;
    first = false;
    out += std::to_string(u.code) + " " + (u.meaning != nullptr ? u.meaning : row(u.code).meaning);
  }
  return out + ".";
}

}  // namespace cannula::cli

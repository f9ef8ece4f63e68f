#pragma once
/// \file
/// The subcommands of the `cannula` command-line tool (fk, sweep, bifurcation, landscape, ik).
///
/// Units on the command line: lengths in the robot file's `length_unit` (io::lengthUnitOf),
/// angles in degrees. Output: a short text summary, or with --json one JSON object on stdout.
/// Exceptions: invalid input throws cannula::Error (main() prints it and exits with
/// kExitUsage); expected outcomes (outside the joint limits, no convergence) are reported on
/// stdout with a status and come back as exit codes.

#include <CLI/CLI.hpp>
#include <functional>

namespace cannula::cli {

/// Exit codes of the tool (documented in every --help footer).
enum ExitCode : int {
  kExitOk = 0,
  kExitInternal = 1,       ///< an unexpected failure (a bug): not a cannula::Error
  kExitUsage = 2,          ///< invalid input or usage (cannula::Error, CLI11 parse errors)
  kExitOutsideLimits = 3,  ///< the asked configuration breaks a joint limit
  kExitNotConverged = 4,   ///< the equilibrium (or ik) solver did not converge
  // plan and validate (plan_commands.hpp):
  kExitStartInvalid = 5,       ///< plan: the start state is not a valid state
  kExitUnreachable = 6,        ///< plan: no valid goal configuration for the target
  kExitNoPath = 7,             ///< plan: no valid path found within the time budget
  kExitTrajectoryInvalid = 8,  ///< validate: the trajectory fails a check
  // calibrate (calibrate_commands.hpp):
  kExitFitFailed = 9,  ///< calibrate: the fit is ill-conditioned or did not converge
  // plan (plan_commands.hpp, interrupt.hpp):
  kExitInterrupted = 10,  ///< plan: stopped by SIGINT or SIGTERM; nothing written
};

/// The --help footer listing the exit codes.
const char* exitCodeFooter();

/// The work of the subcommand chosen on the command line; returns the exit code. Throws
/// cannula::Error on invalid input (bad numbers, unreadable robot file, ...).
using Action = std::function<int()>;

/// Adds the subcommands to `app`. Parsing a command line (app.parse) sets `action` to the
/// chosen subcommand's work; `action` must outlive the parse.
void registerCommands(CLI::App& app, Action& action);

}  // namespace cannula::cli

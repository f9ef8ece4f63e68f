#pragma once
/// \file
/// The exit codes of the `cannula` tool, in one table (exit_codes.cpp): every --help footer is
/// generated from it, each subcommand naming the codes it uses. Private to the command-line tool.

#include <initializer_list>
#include <string>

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
  // plan and tasks (plan_commands.hpp, tasks_command.cpp, interrupt.hpp):
  kExitInterrupted = 10,  ///< plan: stopped by SIGINT or SIGTERM before a path, nothing written;
                          ///< tasks: stopped, the finished tasks written
  // check (check_command.cpp):
  kExitConfigurationInvalid = 11,  ///< check: the state is invalid as plan judges one
  // tasks (tasks_command.cpp):
  kExitTasksUnsolved = 12,  ///< tasks: the run completed, some tasks are unsolved
};

/// One exit code as a subcommand's footer names it: the code and what it means for that
/// subcommand (nullptr: the table's meaning).
struct ExitCodeUse {
  ExitCode code;
  const char* meaning = nullptr;
};

/// The footer of the tool and of the subcommands that may end with any code: every code of the
/// table with its meaning (prefixed by the subcommands it belongs to, "5 plan: start invalid"),
/// the internal error last: "Exit codes: 0 ok, 2 invalid input or usage, ... (1: internal
/// error)."
std::string exitCodeFooter();

/// "Exit codes: <code> <meaning><separator>...<code> <meaning>." for `uses`, in their order.
std::string exitCodesText(std::initializer_list<ExitCodeUse> uses, const char* separator = "; ");

}  // namespace cannula::cli

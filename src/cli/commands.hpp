#pragma once
/// \file
/// The subcommands of the `cannula` command-line tool, each file registering its own:
/// kinematics_commands.cpp (fk, sweep, bifurcation, landscape), ik_command.cpp (ik),
/// check_command.cpp (check), export_command.cpp (export), view_command.cpp (view),
/// plan_commands.cpp (plan, validate),
/// tasks_command.cpp (tasks),
/// calibrate_commands.cpp (parameters, calibrate). Exit codes: exit_codes.hpp.
///
/// Units on the command line: lengths in the robot file's `length_unit` (io::lengthUnitOf),
/// angles in degrees. Output: a short text summary, or with --json one JSON object on stdout.
/// Exceptions: invalid input throws cannula::Error (main() prints it and exits with
/// kExitUsage); expected outcomes (outside the joint limits, no convergence) are reported on
/// stdout with a status and come back as exit codes.

#include <CLI/CLI.hpp>
#include <functional>

#include "exit_codes.hpp"

namespace cannula::cli {

/// The work of the subcommand chosen on the command line; returns the exit code. Throws
/// cannula::Error on invalid input (bad numbers, unreadable robot file, ...).
using Action = std::function<int()>;

/// Adds `fk`, `sweep`, `bifurcation` and `landscape` to `app` (kinematics_commands.cpp).
void registerKinematicsCommands(CLI::App& app, Action& action);

/// Adds `ik` to `app` (ik_command.cpp).
void registerIkCommand(CLI::App& app, Action& action);

/// Adds `check` to `app` (check_command.cpp).
void registerCheckCommand(CLI::App& app, Action& action);

/// Adds `tasks` to `app` (tasks_command.cpp).
void registerTasksCommand(CLI::App& app, Action& action);
/// Adds `design` to `app` (design_command.cpp).
void registerDesignCommand(CLI::App& app, Action& action);
/// Adds `export` to `app` (export_command.cpp).
void registerExportCommand(CLI::App& app, Action& action);
/// Adds `view` to `app` (view_command.cpp).
void registerViewCommand(CLI::App& app, Action& action);

/// Adds every subcommand to `app`, in the order --help lists them. Parsing a command line
/// (app.parse) sets `action` to the chosen subcommand's work; `action` must outlive the parse.
void registerCommands(CLI::App& app, Action& action);

}  // namespace cannula::cli

#pragma once
/// \file
/// The planning subcommands of the `cannula` tool: `plan` (snap-free motion planning through a
/// scene, exported as a time-parametrised trajectory) and `validate` (an independent re-check
/// of a trajectory file against a scene).
///
/// Units on the command line and in the text/--json output: lengths in the scene's
/// length_unit, angles in degrees, times in seconds. The trajectory files themselves are SI
/// (planning/trajectory.hpp). Exit codes: commands.hpp (5 to 8 belong to these commands).

#include <CLI/CLI.hpp>

#include "commands.hpp"

namespace cannula::cli {

/// Adds `plan` and `validate` to `app` (as registerCommands does for the others).
void registerPlanCommands(CLI::App& app, Action& action);

}  // namespace cannula::cli

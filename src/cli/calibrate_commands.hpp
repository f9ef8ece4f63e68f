#pragma once
/// \file
/// The calibration subcommands of the `cannula` tool (docs/model.md section 6):
/// `parameters` (b1, b2, beta, B of a tube pair from the robot file, with standard deviations
/// propagated from the file's tolerances), `calibrate bifurcation` (beta from measured snaps)
/// and `calibrate shape` (b1, b2 and the base frame from measured points, and the torsionless
/// model fitted the same way). CSV formats: README.md, "Calibration". Outputs are SI (m, 1/m,
/// rad) unless a key names its unit (`_mm`, `_deg`). Exit codes: commands.hpp (9 belongs here).

#include <CLI/CLI.hpp>

#include "commands.hpp"

namespace cannula::cli {

/// Adds `parameters` and `calibrate` (with `bifurcation` and `shape`) to `app`.
void registerCalibrateCommands(CLI::App& app, Action& action);

}  // namespace cannula::cli

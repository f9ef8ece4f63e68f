/// \file
/// Every subcommand of the `cannula` tool, registered in the order --help lists them
/// (commands.hpp).

#include "commands.hpp"

#include "calibrate_commands.hpp"
#include "plan_commands.hpp"

namespace cannula::cli {

void registerCommands(CLI::App& app, Action& action) {
  registerKinematicsCommands(app, action);
  registerIkCommand(app, action);
  registerCheckCommand(app, action);
  registerPlanCommands(app, action);
  registerTasksCommand(app, action);
  registerCalibrateCommands(app, action);
  registerDesignCommand(app, action);
}

}  // namespace cannula::cli

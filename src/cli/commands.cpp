/// \file
/// Every subcommand of the `cannula` tool, registered in the order --help lists them
/// (commands.hpp).

#include "commands.hpp"

#include <map>
#include <string>

#include "calibrate_commands.hpp"
#include "cannula/error.hpp"
#include "plan_commands.hpp"

namespace cannula::cli {

namespace {

/// What each option takes, as --help shows it (the options are read as text and parsed by the
/// commands, so CLI11 would say TEXT for all): files, numbers, integers, lists.
const std::map<std::string, const char*>& optionTypes() {
  static const std::map<std::string, const char*> types = {
      // files and folders
      {"--robot", "FILE"},
      {"--scene", "FILE"},
      {"--trajectory", "FILE"},
      {"--tasks", "FILE"},
      {"--mesh", "FILE"},
      {"--out", "FILE"},
      {"--csv", "FILE"},
      {"--data", "FILE"},
      {"--registration", "FILE"},
      {"--space", "FILE"},
      {"--compare", "FILE"},
      {"--init", "FILE"},
      {"--secondary-tasks", "FILE"},
      {"--targets", "FILE"},
      {"--out-dir", "DIR"},
      // one value per tube, comma-separated
      {"--translation", "FLOAT,..."},
      {"--rotation", "FLOAT,..."},
      {"--from-rotation", "FLOAT,..."},
      {"--from-psi", "FLOAT,..."},
      {"--rotation-from", "FLOAT,..."},
      {"--rotation-to", "FLOAT,..."},
      {"--seed-translation", "FLOAT,..."},
      {"--seed-rotation", "FLOAT,..."},
      {"--start-translation", "FLOAT,..."},
      {"--start-rotation", "FLOAT,..."},
      // points and directions
      {"--target", "X,Y,Z"},
      {"--direction", "DX,DY,DZ"},
      // numbers
      {"--backbone-spacing", "FLOAT"},
      {"--capsule-length", "FLOAT"},
      {"--clearance", "FLOAT"},
      {"--tolerance", "FLOAT"},
      {"--direction-tolerance-deg", "FLOAT"},
      {"--angle-tolerance", "FLOAT"},
      {"--range-deg", "FLOAT"},
      {"--time", "FLOAT"},
      {"--time-budget-ms", "FLOAT"},
      {"--min-margin", "FLOAT"},
      {"--max-speed", "FLOAT"},
      {"--max-acceleration", "FLOAT"},
      {"--max-rotation-speed", "FLOAT"},
      {"--max-rotation-acceleration", "FLOAT"},
      {"--rotation-radius", "FLOAT"},
      {"--confidence", "FLOAT"},
      // integers
      {"--steps", "INT"},
      {"--grid", "INT"},
      {"--max-restarts", "INT"},
      {"--jobs", "INT"},
      {"--generations", "INT"},
      {"--population", "INT"},
      {"--restart-after", "INT"},
      {"--goal-attempts", "INT"},
      {"--goal-restarts", "INT"},
      {"--iterations", "INT"},
      {"--segments", "INT"},
      {"--spacing", "FLOAT"},
      {"--plan-iterations", "INT"},
      {"--seed", "UINT64"},
      {"--rng-seed", "UINT64"},
      // words
      {"--planner", "NAME"},
      {"--jacobian", "analytic|fd"},
      {"--mesh-unit", "m|cm|mm|um|in"},
      {"--tubes", "A,B"},
      {"--view-direction", "DX,DY,DZ"},
  };
  return types;
}

/// Sets the type shown by --help of every option of `app` and its subcommands; an option with a
/// value missing from optionTypes() is a programming error (the test of the help texts runs
/// this for every command).
void typeOptions(CLI::App& app) {
  for (CLI::Option* o : app.get_options()) {
    // Flags (--json, --help) show no type; every option with a value is read as text.
    if (o->get_type_name() != "TEXT" || o->get_lnames().empty()) continue;
    const std::string name = "--" + o->get_lnames().front();
    const auto it = optionTypes().find(name);
    if (it == optionTypes().end())
      throw Error("internal: the option " + name + " has no type for --help");
    o->type_name(it->second);
  }
  for (CLI::App* sub : app.get_subcommands({})) typeOptions(*sub);
}

}  // namespace

void registerCommands(CLI::App& app, Action& action) {
  registerKinematicsCommands(app, action);
  registerIkCommand(app, action);
  registerCheckCommand(app, action);
  registerExportCommand(app, action);
  registerViewCommand(app, action);
  registerPlanCommands(app, action);
  registerTasksCommand(app, action);
  registerCalibrateCommands(app, action);
  registerDesignCommand(app, action);
  typeOptions(app);
}

}  // namespace cannula::cli

/// \file
/// The `cannula` command line (run.hpp): parses it (CLI11), runs the chosen subcommand
/// (commands.hpp) and maps failures to exit codes (exit_codes.hpp).

#include "run.hpp"

#include <CLI/CLI.hpp>
#include <algorithm>
#include <cstring>
#include <exception>
#include <iostream>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "cannula/error.hpp"
#include "cannula/version.hpp"
#include "cli_util.hpp"
#include "commands.hpp"

namespace {

/// The subcommand chosen ("plan", "calibrate shape"), as far as the command line was parsed.
std::string commandName(const CLI::App& app) {
  std::string name;
  for (const CLI::App* a = &app; !a->get_subcommands().empty();) {
    a = a->get_subcommands().front();
    name += (name.empty() ? "" : " ") + a->get_name();
  }
  return name;
}

/// With --json, an invalid input (exit 2) is still one JSON object on stdout, as every other
/// outcome is: {"command": .., "status": "invalid_input", "message": ..}. The message also goes
/// to stderr.
void reportUsageError(bool json, const CLI::App& app, const std::string& message) {
  std::cerr << "cannula: error: " << message << '\n';
  if (json) {
    std::cout << cannula::cli::jsonText({{"command", commandName(app)},
                                         {"status", "invalid_input"},
                                         {"message", message}},
                                        2)
              << std::endl;
  }
}

}  // namespace

namespace cannula::cli {

int run(int argc, const char* const* argv) {
  CLI::App app{
      "Kinematics of concentric-tube robots (active cannulas). Lengths are in the robot file's "
      "length_unit, angles in degrees.",
      "cannula"};
  app.set_version_flag("--version", std::string("cannula ") + cannula::version());
  app.require_subcommand(1);
  app.footer(exitCodeFooter());

  Action action;
  registerCommands(app, action);

  bool json = false;
  for (int i = 1; i < argc; ++i) json = json || std::strcmp(argv[i], "--json") == 0;
  startCommandLine(std::vector<std::string>(argv + std::min(argc, 1), argv + argc));

  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    // --help and --version are "errors" with exit code 0; every other parse error is a usage
    // error (CLI11's own codes, 100 and above, are not part of our interface).
    if (e.get_exit_code() == 0) return app.exit(e);
    // A first word that is no subcommand: say which word, and what the subcommands are (CLI11
    // only says that one is required).
    if (argc > 1 && argv[1][0] != '-') {
      std::string names;
      bool known = false;
      for (const CLI::App* sub : app.get_subcommands([](CLI::App*) { return true; })) {
        names += (names.empty() ? "" : ", ") + sub->get_name();
        known = known || sub->get_name() == argv[1];
      }
      if (!known) {
        const std::string message = std::string("unknown subcommand '") + argv[1] +
                                    "' (the subcommands: " + names + "; see cannula --help)";
        reportUsageError(json, app, message);
        return kExitUsage;
      }
    }
    if (json) {
      reportUsageError(true, app, e.what());
      return kExitUsage;
    }
    app.exit(e);
    return kExitUsage;
  }

  try {
    return action ? action() : kExitUsage;
  } catch (const cannula::Error& e) {
    reportUsageError(json, app, e.what());
    return kExitUsage;
  } catch (const std::exception& e) {
    std::cerr << "cannula: internal error: " << e.what() << '\n';
    return kExitInternal;
  }
}

}  // namespace cannula::cli

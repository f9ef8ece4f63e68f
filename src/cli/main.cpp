/// \file
/// Entry point of the `cannula` command-line tool: parses the command line (CLI11), runs the
/// chosen subcommand (commands.hpp) and maps failures to exit codes (exit_codes.hpp).

#include <CLI/CLI.hpp>
#include <exception>
#include <iostream>
#include <string>

#include "cannula/error.hpp"
#include "commands.hpp"

#ifndef CANNULA_VERSION
#define CANNULA_VERSION "unknown"
#endif

int main(int argc, char** argv) {
  using cannula::cli::kExitInternal;
  using cannula::cli::kExitUsage;

  CLI::App app{
      "Kinematics of concentric-tube robots (active cannulas). Lengths are in the robot file's "
      "length_unit, angles in degrees.",
      "cannula"};
  app.set_version_flag("--version", std::string("cannula ") + CANNULA_VERSION);
  app.require_subcommand(1);
  app.footer(cannula::cli::exitCodeFooter());

  cannula::cli::Action action;
  cannula::cli::registerCommands(app, action);

  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    // --help and --version are "errors" with exit code 0; every other parse error is a usage
    // error (CLI11's own codes, 100 and above, are not part of our interface).
    const int code = app.exit(e);
    return code == 0 ? 0 : kExitUsage;
  }

  try {
    return action ? action() : kExitUsage;
  } catch (const cannula::Error& e) {
    std::cerr << "cannula: error: " << e.what() << '\n';
    return kExitUsage;
  } catch (const std::exception& e) {
    std::cerr << "cannula: internal error: " << e.what() << '\n';
    return kExitInternal;
  }
}

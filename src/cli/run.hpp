#pragma once
/// \file
/// The whole `cannula` command line as one function, so that the tool's main() and the
/// command-line fuzz target (fuzz/fuzz_cli.cpp) run exactly the same code. Private to the
/// command-line tool.

namespace cannula::cli {

/// Parses `argv` (CLI11), runs the chosen subcommand (commands.hpp) and returns the exit code
/// (exit_codes.hpp): a cannula::Error is reported on stderr (and with --json as one JSON object
/// on stdout) and gives kExitUsage, any other exception kExitInternal. Writes to std::cout and
/// std::cerr only; never calls exit(). `argv[0]` is the program name.
int run(int argc, const char* const* argv);

}  // namespace cannula::cli

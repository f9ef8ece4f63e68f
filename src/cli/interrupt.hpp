#pragma once
/// \file
/// SIGINT and SIGTERM for the long-running subcommands (`cannula plan`): the handler only sets a
/// flag (async-signal-safe); the command polls it and stops its work: `plan` exits with
/// kExitInterrupted without writing anything unless a path was found by then (it then writes
/// the best one, validated). Private to the command-line tool.

namespace cannula::cli {

/// Installs the handler for SIGINT and SIGTERM (sigaction; it stays installed, so a second
/// signal is also only recorded: an export already under way always completes). Idempotent.
void installInterruptHandler();

/// True once SIGINT or SIGTERM has arrived after installInterruptHandler(). Thread-safe.
bool interruptRequested();

/// The signal that arrived (SIGINT or SIGTERM), 0 if none.
int interruptSignal();

}  // namespace cannula::cli

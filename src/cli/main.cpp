/// \file
/// Entry point of the `cannula` command-line tool (run.hpp).

#include "run.hpp"

int main(int argc, char** argv) { return cannula::cli::run(argc, argv); }

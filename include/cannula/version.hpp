#pragma once
/// \file
/// The version of the cannula libraries and tool, as the project's CMake declares it.

namespace cannula {

/// "MAJOR.MINOR.PATCH" (the libraries and the `cannula` tool of one build share it).
const char* version();

}  // namespace cannula

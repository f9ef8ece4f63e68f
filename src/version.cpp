/// \file
/// The build's version (version.hpp); CANNULA_VERSION comes from the project's CMake.

#include "cannula/version.hpp"

#ifndef CANNULA_VERSION
#error "CANNULA_VERSION must be defined by the build"
#endif

namespace cannula {

const char* version() { return CANNULA_VERSION; }

}  // namespace cannula

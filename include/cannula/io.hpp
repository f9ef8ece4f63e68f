#pragma once
/// \file
/// Everything of cannula::io: robot description files (YAML) and atomic file writing. Link the
/// target cannula::io (yaml-cpp stays private: no header of it is included).

#include "cannula/error.hpp"
#include "cannula/io/atomic_file.hpp"
#include "cannula/io/robot_file.hpp"

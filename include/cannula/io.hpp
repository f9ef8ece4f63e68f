#pragma once
/// \file
/// Everything of cannula::io: the readers of every file format (robot, scene and design-space
/// YAML, CSV tables, IK target lists, whole text files), length units, and atomic file writing.
/// Link the target cannula::io (yaml-cpp stays private: no header of it is included).

#include "cannula/error.hpp"
#include "cannula/io/atomic_file.hpp"
#include "cannula/io/csv.hpp"
#include "cannula/io/design_space_file.hpp"
#include "cannula/io/file_digest.hpp"
#include "cannula/io/ik_targets.hpp"
#include "cannula/io/length_unit.hpp"
#include "cannula/io/robot_file.hpp"
#include "cannula/io/scene_file.hpp"
#include "cannula/io/task_file.hpp"
#include "cannula/io/text_file.hpp"

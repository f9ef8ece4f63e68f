#pragma once
/// \file
/// cannula::planning without OMPL: planning queries (plan()), state and motion validity, and
/// trajectory timing and export. Link the target cannula::planning. The OMPL pieces, for OMPL
/// set-ups of one's own, are not included here (they include OMPL's headers):
/// cannula/planning/state_space.hpp, cannula/planning/ompl_setup.hpp and
/// cannula/planning/ompl_context.hpp.

#include "cannula/error.hpp"
#include "cannula/planning/diagnosis.hpp"
#include "cannula/planning/planner.hpp"
#include "cannula/planning/planning_context.hpp"
#include "cannula/planning/task_runner.hpp"
#include "cannula/planning/tip_target.hpp"
#include "cannula/planning/trajectory.hpp"
#include "cannula/planning/validity.hpp"
#include "cannula/planning/viewer.hpp"

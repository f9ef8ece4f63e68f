#pragma once
/// \file
/// Every module of cannula, OMPL-free headers only: kinematics, io, calibration, environment,
/// planning (cannula/planning.hpp says which planning headers include OMPL), design and the
/// version. Link the targets cannula::planning, cannula::calibration, cannula::design and
/// cannula::io (planning brings environment and kinematics).

#include "cannula/calibration.hpp"
#include "cannula/design/design.hpp"
#include "cannula/environment.hpp"
#include "cannula/io.hpp"
#include "cannula/kinematics.hpp"
#include "cannula/planning.hpp"
#include "cannula/version.hpp"

#pragma once
/// \file
/// Everything of cannula::calibration (Eigen only): the physical parameter estimates of a pair
/// of tubes, the bifurcation (snap) calibration and the shape calibration. Link the target
/// cannula::calibration.

#include "cannula/calibration/bifurcation_fit.hpp"
#include "cannula/calibration/measurement_files.hpp"
#include "cannula/calibration/parameters.hpp"
#include "cannula/calibration/shape_fit.hpp"
#include "cannula/error.hpp"

#pragma once
/// \file
/// Everything of cannula::kinematics (Eigen only).

#include "cannula/error.hpp"
#include "cannula/kinematics/equilibrium.hpp"
#include "cannula/kinematics/forward_kinematics.hpp"
#include "cannula/kinematics/jacobian.hpp"
#include "cannula/kinematics/links.hpp"
#include "cannula/kinematics/robot_model.hpp"
#include "cannula/kinematics/sampling.hpp"
#include "cannula/kinematics/shape.hpp"
#include "cannula/kinematics/stability.hpp"

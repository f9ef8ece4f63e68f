#pragma once
/// \file
/// Everything of cannula::kinematics (Eigen only): robot models, forward kinematics with torsion
/// (closed form and Cosserat rods), Jacobians, stability and path following, inverse kinematics.
/// Link the target cannula::kinematics.

#include "cannula/constants.hpp"
#include "cannula/error.hpp"
#include "cannula/kinematics/cosserat.hpp"
#include "cannula/kinematics/equilibrium.hpp"
#include "cannula/kinematics/forward_kinematics.hpp"
#include "cannula/kinematics/inverse_kinematics.hpp"
#include "cannula/kinematics/jacobian.hpp"
#include "cannula/kinematics/limit_messages.hpp"
#include "cannula/kinematics/links.hpp"
#include "cannula/kinematics/robot_model.hpp"
#include "cannula/kinematics/sampling.hpp"
#include "cannula/kinematics/shape.hpp"
#include "cannula/kinematics/stability.hpp"
#include "cannula/kinematics/types.hpp"

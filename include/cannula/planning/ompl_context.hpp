#pragma once
/// \file
/// The OMPL objects of a PlanningContext (this header includes OMPL), for users who drive the
/// problem with OMPL tools of their own (ompl::tools::Benchmark, other planners, other
/// simplifications). They belong to the context: valid while it lives, and shared with its
/// steps (a change made through them, e.g. another planner set, is seen by the next step).
#include <ompl/base/ProblemDefinition.h>
#include <ompl/base/SpaceInformation.h>
#include <ompl/geometric/SimpleSetup.h>

#include <memory>

#include "cannula/planning/ompl_setup.hpp"
#include "cannula/planning/planning_context.hpp"
#include "cannula/planning/state_space.hpp"

namespace cannula::planning {

/// The context's SimpleSetup: its space information, problem definition and planner.
ompl::geometric::SimpleSetup& simpleSetup(PlanningContext& context);
/// The context's space information (JointStateSpace, ValidityChecker, SnapFreeMotionValidator).
ompl::base::SpaceInformationPtr spaceInformation(const PlanningContext& context);
/// The context's problem definition: start (after checkStart()), goal (after sampleGoals()),
/// path-length objective, and the solutions found.
ompl::base::ProblemDefinitionPtr problemDefinition(const PlanningContext& context);
/// The context's state space over the tube joints.
std::shared_ptr<JointStateSpace> jointStateSpace(const PlanningContext& context);
/// The CheckerPool shared by the context's validity checker, motion validator and goal.
std::shared_ptr<const CheckerPool> checkerPool(const PlanningContext& context);
/// The tip-target goal region after sampleGoals(); null before it and for a joint-space goal.
std::shared_ptr<TipGoal> tipGoal(const PlanningContext& context);
/// The IK solver of the goal sampling after sampleGoals() (its options are the query's); null
/// before it and for a joint-space goal.
const kinematics::IkSolver* goalSolver(const PlanningContext& context);

}  // namespace cannula::planning

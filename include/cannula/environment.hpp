#pragma once
/// \file
/// Everything of cannula::environment: triangle meshes, primitives and synthetic airways, the
/// capsule backbone, occupancy octrees, collision and clearance, scenes. Link the target
/// cannula::environment (assimp, FCL and OctoMap stay private: no header of theirs is included).

#include "cannula/environment/airway_generator.hpp"
#include "cannula/environment/capsules.hpp"
#include "cannula/environment/collision.hpp"
#include "cannula/environment/mesh.hpp"
#include "cannula/environment/octree.hpp"
#include "cannula/environment/plausibility.hpp"
#include "cannula/environment/primitives.hpp"
#include "cannula/environment/scene.hpp"
#include "cannula/environment/tube_mesh.hpp"
#include "cannula/error.hpp"

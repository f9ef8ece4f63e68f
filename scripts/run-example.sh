#!/usr/bin/env bash
# The main job on the shipped default example: forward kinematics of the seed prototype turned
# from rest to a 200 degree relative rotation (past its closed-form snap? see the output), then
# the sweep that finds the snap, and the closed-form bifurcation values.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/build.sh cannula
robot=environments/robots/seed_prototype.yaml
set -x
build/cannula fk --robot "$robot" --translation -93.5,-208.5 --rotation 0,-200
build/cannula bifurcation --robot "$robot" --translation -93.5,-208.5
build/cannula sweep --robot "$robot" --translation -93.5,-208.5 --rotation-from 0,0 \
  --rotation-to 0,-360 --steps 36

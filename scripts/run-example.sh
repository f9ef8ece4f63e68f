#!/usr/bin/env bash
# The main job on the shipped default example: a snap-free, collision-free plan for the
# bronchial robot (environments/robots/bronchial.yaml) from fully retracted to a target in a
# generation-2 bronchus of the shipped synthetic bronchial tree (environments/airways/
# bronchial_tree_bronchial.yaml: the first task of bronchial_tree_tasks.json), exported as a
# time-parametrised trajectory (JSON and CSV), then re-validated independently.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/build.sh cannula
scene=environments/airways/bronchial_tree_bronchial.yaml
out=build/example
mkdir -p "$out"
set -x
build/cannula plan --scene "$scene" --target=-23.546,-4.941,170.494 --time 1 --seed 1 \
  --out "$out/trajectory.json" --csv "$out/trajectory.csv"
build/cannula validate --scene "$scene" --trajectory "$out/trajectory.json"

#!/usr/bin/env bash
# Configures and builds cannula in ./build (Release, Ninja). Extra arguments are build targets.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/install-deps.sh
cmake -S . -B build -G Ninja -DCMAKE_BUILD_TYPE=Release >/dev/null
# Two jobs: the development and CI machines have two cores.
cmake --build build -j 2 ${1:+--target "$@"}

#!/usr/bin/env bash
# Builds everything (library, CLI, examples, tests, benchmarks) and runs the whole test suite.
set -euo pipefail
cd "$(dirname "$0")/.."
# The viewer's browser tests (tests/browser) need Chromium: installed here, not for the build.
bash scripts/install-deps.sh --browser
bash scripts/build.sh
ctest --test-dir build --output-on-failure -j 2

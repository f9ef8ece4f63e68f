#!/usr/bin/env bash
# Builds the whole test suite with AddressSanitizer and UndefinedBehaviorSanitizer (GCC, -O1)
# in ./build-sanitize (or $CANNULA_SANITIZE_BUILD_DIR) and runs it: any memory error, leak or
# undefined behaviour fails the run. Called by .ci/run after the Release test run.
set -euo pipefail
cd "$(dirname "$0")/.."
build_dir="${CANNULA_SANITIZE_BUILD_DIR:-build-sanitize}"
bash scripts/install-deps.sh
flags="-O1 -g -fno-omit-frame-pointer -fsanitize=address,undefined -fno-sanitize-recover=all"
cmake -S . -B "$build_dir" -G Ninja -DCMAKE_BUILD_TYPE=RelWithDebInfo \
  -DCMAKE_CXX_FLAGS_RELWITHDEBINFO="$flags" \
  -DCMAKE_EXE_LINKER_FLAGS="-fsanitize=address,undefined" \
  -DCMAKE_SHARED_LINKER_FLAGS="-fsanitize=address,undefined" \
  -DCANNULA_BUILD_BENCHMARKS=OFF -DCANNULA_BUILD_PYTHON=OFF >/dev/null
cmake --build "$build_dir" -j 2
export ASAN_OPTIONS="detect_leaks=1:abort_on_error=1:strict_string_checks=1"
export UBSAN_OPTIONS="print_stacktrace=1:halt_on_error=1"
export LSAN_OPTIONS="suppressions=$PWD/scripts/lsan.supp"
# Not run here (all of them are in the Release run):
# - install_and_find_package builds a downstream project with the default (unsanitised) flags;
# - readme_snippets only compiles README's C++ snippets (nothing runs);
# - five tests whose outcome depends on a wall-clock budget sized for an optimised
#   build (IK: 5 ms; planners: 10 to 20 s). Under ASan + UBSan at -O1 the code runs several
#   times slower and they ran out of time (2026-12-14: "no path found in the time budget",
#   IK NotConverged), which says nothing about memory safety. TheSameSeedGivesTheSamePath
#   relies on the simplifier's round count ending it before its wall-clock cap (a tenth of the
#   budget); under the sanitizers the cap comes first and the two paths differ.
excluded='install_and_find_package|readme_snippets|Planner\.FindsAJointGoalInAFreeSceneWithEveryPlanner'
excluded+='|Planner\.AvoidsAStraightMotionThatSnaps|ConcurrentPlanning\.PlansFromManyThreadsMatchSerialOnes'
excluded+='|StabilitySuite\.TargetsOnAndBeyondTheWorkspaceBoundary|Planner\.TheSameSeedGivesTheSamePath'
ctest --test-dir "$build_dir" -j 2 --output-on-failure --timeout 1200 -E "$excluded"

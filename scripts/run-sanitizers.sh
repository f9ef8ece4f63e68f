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
  -DCANNULA_BUILD_BENCHMARKS=OFF >/dev/null
cmake --build "$build_dir" -j 2
export ASAN_OPTIONS="detect_leaks=1:abort_on_error=1:strict_string_checks=1"
export UBSAN_OPTIONS="print_stacktrace=1:halt_on_error=1"
export LSAN_OPTIONS="suppressions=$PWD/scripts/lsan.supp"
# The install test builds a downstream project with the default (unsanitised) flags: it is
# covered by the Release run.
ctest --test-dir "$build_dir" -j 2 --output-on-failure --timeout 1200 -E install_and_find_package

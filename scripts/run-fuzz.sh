#!/usr/bin/env bash
# Builds the libFuzzer targets of fuzz/ with clang (ASan + UBSan, CANNULA_BUILD_FUZZERS=ON) in
# ./build-fuzz (or $CANNULA_FUZZ_BUILD_DIR) and runs each for a bounded time:
#
#     bash scripts/run-fuzz.sh [seconds-per-target] [target...]     # default 60 s, every target
#
# Each target starts from its committed seed corpus (fuzz/corpus/<name>/, copied: the seeds
# are never modified) and grows a working corpus in <build>/corpus/<name>/. A crash, sanitizer
# report, uncaught exception, leak, timeout (10 s per input, 30 s for cli) or out-of-memory (2 GiB) is a
# finding: libFuzzer writes the input to <build>/findings/<name>/ and the script exits 1 after
# running every target. A summary line per target gives the seconds, executions and findings.
# CANNULA_FUZZ_SKIP_BUILD=1 runs the targets already built in the build directory.
# CANNULA_FUZZ_FORK=1 runs each target in libFuzzer's fork mode, which carries on past a finding
# (each one still written to <build>/findings/<name>/): how the command-line target's hour in
# README's table ran.
set -euo pipefail
cd "$(dirname "$0")/.."
seconds="${1:-60}"
shift || true
targets=("$@")
[ ${#targets[@]} -gt 0 ] || targets=(robot_file scene mesh trajectory calibration_csv cli)
build_dir="${CANNULA_FUZZ_BUILD_DIR:-build-fuzz}"
if [ "${CANNULA_FUZZ_SKIP_BUILD:-0}" != 1 ]; then
bash scripts/install-deps.sh
command -v clang++ >/dev/null || { echo "run-fuzz: clang++ is needed (apt-get install clang)" >&2; exit 1; }
cmake -S . -B "$build_dir" -G Ninja -DCMAKE_BUILD_TYPE=RelWithDebInfo \
  -DCMAKE_CXX_COMPILER=clang++ -DCMAKE_CXX_FLAGS_RELWITHDEBINFO="-O1 -g" \
  -DBUILD_SHARED_LIBS=OFF -DCANNULA_BUILD_FUZZERS=ON \
  -DCANNULA_BUILD_TESTS=OFF -DCANNULA_BUILD_BENCHMARKS=OFF >/dev/null
cmake --build "$build_dir" -j 2 --target $(printf 'fuzz_%s ' "${targets[@]}")
fi

export ASAN_OPTIONS="detect_leaks=1:abort_on_error=1"
export UBSAN_OPTIONS="print_stacktrace=1:halt_on_error=1"
export LSAN_OPTIONS="suppressions=$PWD/scripts/lsan.supp:print_suppressions=0"
# Largest input per target (bytes): a few times the largest seed.
declare -A max_len=([robot_file]=16384 [scene]=4096 [mesh]=16384 [trajectory]=16384
                    [calibration_csv]=4096 [cli]=1024)
# Seconds per input before libFuzzer calls it a hang: 10, but 30 for the command line, whose
# ordinary runs (a plan, a validation, a task run) take up to 0.5 s optimised and 10 s or more
# instrumented on a loaded machine.
declare -A timeout=([cli]=30)
status=0
summary=()
for t in "${targets[@]}"; do
  corpus="$build_dir/corpus/$t" findings="$build_dir/findings/$t" log="$build_dir/fuzz-$t.log"
  mkdir -p "$corpus" "$findings"
  cp -n fuzz/corpus/"$t"/* "$corpus"/
  echo "run-fuzz: $t for $seconds s (log: $log)"
  start=$(date +%s)
  rc=0
  fork=()
  [ "${CANNULA_FUZZ_FORK:-0}" != 1 ] || fork=(-fork=1 -ignore_crashes=1 -ignore_timeouts=1 -ignore_ooms=1)
  "$build_dir/fuzz/fuzz_$t" "$corpus" "${fork[@]}" -max_total_time="$seconds" \
    -timeout="${timeout[$t]:-10}" -rss_limit_mb=2048 -max_len="${max_len[$t]:-8192}" \
    -print_final_stats=1 -artifact_prefix="$findings/" >"$log" 2>&1 || rc=$?
  elapsed=$(( $(date +%s) - start ))
  execs=$(sed -n 's/^stat::number_of_executed_units: *//p' "$log" | tail -1)
  # Fork mode prints no final count: the last status line's.
  [ -n "$execs" ] || execs=$(sed -n 's/^#\([0-9]*\): cov.*/\1/p' "$log" | tail -1)
  # Inputs that crashed, hung, leaked or ran out of memory (slow-unit files are not findings).
  found=$(find "$findings" -type f \( -name 'crash-*' -o -name 'timeout-*' -o -name 'leak-*' \
    -o -name 'oom-*' \) | wc -l)
  [ "$rc" -eq 0 ] && [ "$found" -eq 0 ] || status=1
  summary+=("$t: ${elapsed} s, ${execs:-?} executions, corpus $(ls "$corpus" | wc -l) inputs, exit $rc, findings $found")
  [ "$rc" -eq 0 ] || tail -n 40 "$log"
done
printf 'run-fuzz: %s\n' "${summary[@]}"
exit "$status"

#!/usr/bin/env bash
# Short smoke run of every libFuzzer target (`make fuzz`, .ci/run).
#   fuzz/smoke.sh [BUILD_DIR=build-fuzz]   env: FUZZ_SECONDS (20 per target), FUZZ_TARGETS
# Starts from the checked-in seeds (fuzz/corpus/<target>/, read only); new
# inputs go to BUILD_DIR/fuzz-work/<target>/, crash reproducers to
# BUILD_DIR/fuzz-artifacts/. Prints one line per target; fails on any finding.
set -euo pipefail
build=${1:-build-fuzz}
here=$(cd "$(dirname "$0")" && pwd)
seconds=${FUZZ_SECONDS:-20}
targets=${FUZZ_TARGETS:-scip_parser scip_driver nav_decoder nav_signed slog_reader scenario config}
mkdir -p "$build/fuzz-artifacts"
failed=0
for t in $targets; do
  bin=$build/bin/fuzz_$t
  [ -x "$bin" ] || { echo "fuzz: $bin not built" >&2; exit 1; }
  work=$build/fuzz-work/$t
  mkdir -p "$work"
  log=$build/fuzz-artifacts/$t.log
  if "$bin" "$work" "$here/corpus/$t" -max_total_time="$seconds" -timeout=10 -rss_limit_mb=2048 \
       -print_final_stats=1 -artifact_prefix="$build/fuzz-artifacts/$t-" > "$log" 2>&1; then
    runs=$(awk '/stat::number_of_executed_units/{print $2}' "$log")
    cov=$(grep -o 'cov: [0-9]*' "$log" | tail -1)
    echo "fuzz $t: ok, $runs runs in ${seconds} s, $cov, corpus $(ls "$work" | wc -l) new + $(ls "$here/corpus/$t" | wc -l) seeds"
  else
    echo "fuzz $t: FAILED, see $log:" >&2
    grep -E "ERROR|SUMMARY|runtime error|deadly signal|Test unit written" "$log" | head -8 >&2
    failed=1
  fi
done
exit $failed

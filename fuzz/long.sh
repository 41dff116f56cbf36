#!/usr/bin/env bash
# Long run of every libFuzzer target, one after the other, one process each
# (`make fuzz-long`).
#   fuzz/long.sh [BUILD_DIR=build-fuzz]
#   env: FUZZ_LONG_SECONDS  time cap per target (7200; on the 2-core development VM
#                           the SCIP driver needs 70 min or more for 1e7, the
#                           others 9-35 min or more, see docs/robustness.md)
#        FUZZ_LONG_RUNS     execution cap per target (10000000): a target stops
#                           at whichever comes first
#        FUZZ_TARGETS       the targets (all seven)
#        FUZZ_LONG_MERGE    1 (default): merge what the run found into the
#                           checked-in corpus fuzz/corpus/<target>/ (libFuzzer
#                           -merge=1 on edges: only inputs that reach new code)
# Starts from the checked-in corpus; new inputs go to BUILD_DIR/fuzz-long/<t>/,
# reproducers and logs to BUILD_DIR/fuzz-long/. Prints a table (markdown) of
# executions, coverage (libFuzzer's cov = edges, ft = features) and corpus
# sizes per target, also written to BUILD_DIR/fuzz-long/table.md.
# Exit status 1 if any target found something.
set -euo pipefail
build=${1:-build-fuzz}
here=$(cd "$(dirname "$0")" && pwd)
seconds=${FUZZ_LONG_SECONDS:-7200}
runs=${FUZZ_LONG_RUNS:-10000000}
merge=${FUZZ_LONG_MERGE:-1}
targets=${FUZZ_TARGETS:-scip_parser scip_driver nav_decoder nav_signed slog_reader scenario config}
out=$build/fuzz-long
mkdir -p "$out"

# Largest input per target: what one call of the code under test can take,
# not more (longer inputs only cost time per execution).
max_len() {
  case $1 in
    scip_parser) echo 8192 ;;   # two full 1081-step scans with intensity, and a chunk byte
    scip_driver) echo 1200 ;;   # a bring-up with clock sync is ~40 bytes, the raw-transcript seed 1027
    nav_decoder) echo 2048 ;;   # one UDP datagram (MAVLink frames are at most 280 bytes)
    nav_signed) echo 512 ;;     # about a dozen described frames
    *) echo 4096 ;;             # a recording, a scenario or a configuration file
  esac
}

corpus_files() { find "$1" -type f | wc -l; }
corpus_kib() { find "$1" -type f -printf '%s\n' | awk '{s += $1} END {printf "%.1f", s / 1024}'; }

table=$out/table.md
{
  echo "| target | time (s) | executions | exec/s | cov | ft | corpus files (KiB) before → after | result |"
  echo "|---|---|---|---|---|---|---|---|"
} > "$table"
failed=0
for t in $targets; do
  bin=$build/bin/fuzz_$t
  [ -x "$bin" ] || { echo "fuzz-long: $bin not built" >&2; exit 1; }
  corpus=$here/corpus/$t
  mkdir -p "$corpus"
  work=$out/$t
  rm -rf "$work"
  mkdir -p "$work"
  log=$out/$t.log
  before="$(corpus_files "$corpus") ($(corpus_kib "$corpus"))"
  echo "fuzz-long $t: up to ${seconds} s or ${runs} executions, -max_len=$(max_len "$t") ..." >&2
  start=$(date +%s)
  if "$bin" "$work" "$corpus" -max_total_time="$seconds" -runs="$runs" -max_len="$(max_len "$t")" \
       -timeout=10 -rss_limit_mb=2048 -print_final_stats=1 \
       -artifact_prefix="$out/$t-" > "$log" 2>&1; then
    result=ok
  else
    result="FINDING ($(ls "$out/$t"-* 2>/dev/null | head -1))"
    failed=1
    grep -E "ERROR|SUMMARY|runtime error|deadly signal|Test unit written" "$log" | head -8 >&2
  fi
  elapsed=$(( $(date +%s) - start ))
  execs=$(awk '/stat::number_of_executed_units/{print $2}' "$log")
  rate=$(awk '/stat::average_exec_per_sec/{print $2}' "$log")
  last=$(grep -E '^#[0-9]+' "$log" | tail -1)
  cov=$(echo "$last" | grep -o 'cov: [0-9]*' | awk '{print $2}')
  ft=$(echo "$last" | grep -o 'ft: [0-9]*' | awk '{print $2}')
  if [ "$merge" = 1 ] && [ "$result" = ok ]; then
    # Adds to the checked-in corpus only the new inputs that reach code it does
    # not reach: -use_counters=0 counts edges, not hit counts (which would add
    # hundreds of files, ~0.7 MiB for the SCIP parser after 400 s).
    "$bin" -merge=1 -use_counters=0 -max_len="$(max_len "$t")" -rss_limit_mb=2048 "$corpus" "$work" \
      > "$out/$t.merge.log" 2>&1 || { echo "fuzz-long $t: merge failed, see $out/$t.merge.log" >&2; failed=1; }
  fi
  after="$(corpus_files "$corpus") ($(corpus_kib "$corpus"))"
  row="| $t | $elapsed | ${execs:-?} | ${rate:-?} | ${cov:-?} | ${ft:-?} | $before → $after | $result |"
  echo "$row" >> "$table"
  echo "fuzz-long $t: $result, ${execs:-?} executions in ${elapsed} s, cov ${cov:-?}, ft ${ft:-?}" >&2
done
cat "$table"
exit $failed

#!/usr/bin/env bash
# Instructions per scan under callgrind (stable on a noisy machine).
#   bench/callgrind.sh [BUILD_DIR] [pipeline|scip|replay|flatcost ...]
# Counts only inside the measured calls (--collect-atstart=no + --toggle-collect),
# so the simulation that makes the input is left out. Writes
# BUILD_DIR/bench/callgrind.<mode>.out (open with callgrind_annotate or
# kcachegrind) and appends "<mode> <instructions per scan> <scans>" to
# BUILD_DIR/bench/callgrind.txt; prints the top functions of each.
# flatcost: the first and the last minute of a long flight (BENCH_FLIGHT_MINUTES,
# 30), counted apart (client requests in slant-bench-callgrind); appends
# "flatcost-first ...", "flatcost-last ..." and "flatcost-ratio <last/first>".
set -euo pipefail
build=${1:-build}
shift || true
modes=("$@")
[ ${#modes[@]} -gt 0 ] || modes=(pipeline scip replay)
bin=$build/bin/slant-bench-callgrind
out=$build/bench
command -v valgrind >/dev/null || { echo "callgrind.sh: valgrind not installed (Debian: valgrind)" >&2; exit 1; }
[ -x "$bin" ] || { echo "callgrind.sh: $bin not built (target slant-bench-callgrind)" >&2; exit 1; }
mkdir -p "$out"
: > "$out/callgrind.txt"
# Instructions in a callgrind profile part (its "totals:" line).
totals() { awk '/^totals:/{print $2}' "$1"; }

for mode in "${modes[@]}"; do
  if [ "$mode" = flatcost ]; then
    minutes=${BENCH_FLIGHT_MINUTES:-30}
    file=$out/callgrind.flatcost.out
    rm -f "$file" "$file".*
    valgrind --tool=callgrind --callgrind-out-file="$file" --instr-atstart=no --collect-atstart=no \
      "$bin" flatcost "$minutes" > "$out/callgrind.flatcost.log" 2> "$out/callgrind.flatcost.err" || {
      echo "callgrind.sh: flatcost failed, see $out/callgrind.flatcost.err" >&2; exit 1; }
    first_n=$(awk '/^first /{print $2}' "$out/callgrind.flatcost.log")
    last_n=$(awk '/^last /{print $2}' "$out/callgrind.flatcost.log")
    first_file=$(grep -l '^desc: Trigger: Client Request: first-minute' "$file".* | head -1)
    last_file=$(grep -l '^desc: Trigger: Client Request: last-minute' "$file".* | head -1)
    [ -n "$first_file" ] && [ -n "$last_file" ] && [ "${first_n:-0}" -gt 0 ] && [ "${last_n:-0}" -gt 0 ] || {
      echo "callgrind.sh: flatcost: no per-minute profiles" >&2; exit 1; }
    first=$(( $(totals "$first_file") / first_n ))
    last=$(( $(totals "$last_file") / last_n ))
    ratio=$(awk -v a="$first" -v b="$last" 'BEGIN{printf "%.3f", b / a}')
    echo "flatcost-first $first $first_n" >> "$out/callgrind.txt"
    echo "flatcost-last $last $last_n" >> "$out/callgrind.txt"
    echo "flatcost-ratio $ratio $minutes" >> "$out/callgrind.txt"
    echo "== callgrind flatcost ($minutes min flight): $first instructions per scan in the first" \
         "minute, $last in the last: ratio $ratio"
    continue
  fi
  case $mode in
    pipeline) toggles=(--toggle-collect='slant::Pipeline::process(*') ;;
    scip) toggles=(--toggle-collect='slant::hokuyo::ScipParser::feed(*') ;;
    replay) toggles=(--toggle-collect='slant::OnboardChain::scanner_bytes(*'
                     --toggle-collect='slant::OnboardChain::nav_datagram(*') ;;
    *) echo "callgrind.sh: unknown mode $mode" >&2; exit 2 ;;
  esac
  file=$out/callgrind.$mode.out
  valgrind --tool=callgrind --callgrind-out-file="$file" --collect-atstart=no "${toggles[@]}" \
    "$bin" "$mode" > "$out/callgrind.$mode.log" 2> "$out/callgrind.$mode.err" || {
    echo "callgrind.sh: $mode failed, see $out/callgrind.$mode.err" >&2; exit 1; }
  scans=$(awk '/^scans /{print $2}' "$out/callgrind.$mode.log")
  total=$(callgrind_annotate "$file" 2>/dev/null | awk '/PROGRAM TOTALS/{gsub(",","",$1); print $1}')
  [ -n "$scans" ] && [ "$scans" -gt 0 ] && [ -n "$total" ] || {
    echo "callgrind.sh: $mode: no scans or no totals" >&2; exit 1; }
  per_scan=$((total / scans))
  echo "$mode $per_scan $scans" >> "$out/callgrind.txt"
  echo "== callgrind $mode: $per_scan instructions per scan ($total over $scans scans); top functions (self):"
  callgrind_annotate --inclusive=no "$file" 2>/dev/null |
    awk '/file:function/{f=1; getline; next} f && NF && shown++ < 12' || true
done

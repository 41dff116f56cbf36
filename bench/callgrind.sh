#!/usr/bin/env bash
# Instructions per scan under callgrind (stable on a noisy machine).
#   bench/callgrind.sh [BUILD_DIR] [pipeline|scip|replay ...]
# Counts only inside the measured calls (--collect-atstart=no + --toggle-collect),
# so the simulation that makes the input is left out. Writes
# BUILD_DIR/bench/callgrind.<mode>.out (open with callgrind_annotate or
# kcachegrind) and appends "<mode> <instructions per scan> <scans>" to
# BUILD_DIR/bench/callgrind.txt; prints the top functions of each.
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
for mode in "${modes[@]}"; do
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

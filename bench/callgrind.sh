#!/usr/bin/env bash
# Instructions per scan under callgrind (stable on a noisy machine).
#   bench/callgrind.sh [BUILD_DIR] [pipeline|scip|replay|patrol|flatcost ...]
# Counts only inside the measured calls (--collect-atstart=no + --toggle-collect),
# so the simulation that makes the input is left out. Writes
# BUILD_DIR/bench/callgrind.<mode>.out (open with callgrind_annotate or
# kcachegrind) and appends "<mode> <instructions per scan> <scans>" to
# BUILD_DIR/bench/callgrind.txt; prints the top functions of each.
# flatcost: the first and the last minute of a long flight (BENCH_FLIGHT_MINUTES,
# 30), counted apart (client requests in slant-bench-callgrind); appends
# "flatcost-first ...", "flatcost-last ..." and "flatcost-ratio <last/first>".
# patrol: the whole chain (SCIP decode + navigation + pipeline) over the seven
# laps of bench/patrol.toml, one profile per lap; appends per lap
# "patrol-lap-K <instructions per scan> <scans>" and the parts of it,
# "patrol-<part>-lap-K ..." (part: decode, pipeline, boxes, gate, height: the
# height estimate, its filter and the terrain grid, which is not box
# bookkeeping; what the compiler inlined into Pipeline::process is not in it),
# then "patrol <per scan over all laps> <scans>" and
# "patrol-ratio <last lap / first lap> <laps>".
set -euo pipefail
build=${1:-build}
shift || true
modes=("$@")
[ ${#modes[@]} -gt 0 ] || modes=(pipeline scip replay patrol)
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
  if [ "$mode" = patrol ]; then
    file=$out/callgrind.patrol.out
    rm -f "$file" "$file".*
    valgrind --tool=callgrind --callgrind-out-file="$file" --instr-atstart=no --collect-atstart=no \
      "$bin" patrol > "$out/callgrind.patrol.log" 2> "$out/callgrind.patrol.err" || {
      echo "callgrind.sh: patrol failed, see $out/callgrind.patrol.err" >&2; exit 1; }
    laps=$(awk '$1=="lap"{n++} END{print n+0}' "$out/callgrind.patrol.log")
    [ "$laps" -gt 0 ] || { echo "callgrind.sh: patrol: no laps" >&2; exit 1; }
    all=0; all_scans=0; first=0; last=0
    echo "== callgrind patrol ($laps laps): instructions per scan, whole chain and its parts (inclusive)"
    printf '   %-4s %8s %8s %8s %8s %8s %8s %8s\n' lap scans chain decode pipeline boxes gate height
    for k in $(seq 1 "$laps"); do
      n=$(awk -v k="$k" '$1=="lap" && $2==k {print $3}' "$out/callgrind.patrol.log")
      part=$(grep -l "^desc: Trigger: Client Request: lap-$k\$" "$file".* | head -1)
      [ -n "$part" ] && [ "${n:-0}" -gt 0 ] || { echo "callgrind.sh: patrol: no profile of lap $k" >&2; exit 1; }
      t=$(totals "$part")
      # Inclusive costs of the functions named, summed (none calls another).
      # callgrind_annotate lists a function once per source file it has lines
      # from; the entry with the largest cost is the whole function.
      incl() {
        callgrind_annotate --inclusive=yes "$part" 2>/dev/null | awk -v pat="$1" '
          /file:function/ {on = 1; next}
          on && NF >= 2 && $1 ~ /^[0-9,]+$/ { line = $0; sub(/^[^ ]* +(\([^)]*\) +)?/, "", line);
            if (line ~ pat) { v = $1; gsub(",", "", v); fn = line; sub(/^[^:]*:/, "", fn); sub(/\(.*/, "", fn);
              if (v + 0 > best[fn] + 0) best[fn] = v } }
          END {for (fn in best) sum += best[fn]; printf "%.0f", sum}'
      }
      feed=$(incl ':slant::hokuyo::ScipParser::feed\\(')
      on_scan=$(incl ':slant::OnboardChain::on_scan\\(')
      pipe=$(incl ':slant::Pipeline::process\\(')
      boxes=$(incl ':slant::BoxMerger::(begin_scan|add_point|end_scan)\\(')
      gate=$(incl ':slant::(GateTracker::update|GateScorer::score)\\(')
      height=$(incl ':slant::(Pipeline::finish_height|HeightEstimator::add_ray|HeightEstimator::count_no_return|TerrainGrid::add_ground_point)\\(')
      per() { echo $(( $1 / n )); }
      echo "patrol-lap-$k $(per "$t") $n" >> "$out/callgrind.txt"
      echo "patrol-decode-lap-$k $(per $((feed - on_scan))) $n" >> "$out/callgrind.txt"
      echo "patrol-pipeline-lap-$k $(per "$pipe") $n" >> "$out/callgrind.txt"
      echo "patrol-boxes-lap-$k $(per "$boxes") $n" >> "$out/callgrind.txt"
      echo "patrol-gate-lap-$k $(per "$gate") $n" >> "$out/callgrind.txt"
      echo "patrol-height-lap-$k $(per "$height") $n" >> "$out/callgrind.txt"
      printf '   %-4s %8s %8s %8s %8s %8s %8s %8s\n' "$k" "$n" "$(per "$t")" "$(per $((feed - on_scan)))" \
        "$(per "$pipe")" "$(per "$boxes")" "$(per "$gate")" "$(per "$height")"
      all=$((all + t)); all_scans=$((all_scans + n))
      [ "$k" -eq 1 ] && first=$(per "$t")
      last=$(per "$t")
    done
    ratio=$(awk -v a="$first" -v b="$last" 'BEGIN{printf "%.3f", b / a}')
    echo "patrol $((all / all_scans)) $all_scans" >> "$out/callgrind.txt"
    echo "patrol-ratio $ratio $laps" >> "$out/callgrind.txt"
    echo "== callgrind patrol: $((all / all_scans)) instructions per scan over $all_scans scans;" \
         "last lap / first lap $ratio"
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

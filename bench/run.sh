#!/usr/bin/env bash
# `make bench`: slant-bench (host timings), callgrind (instructions per scan),
# the PCL baseline when built, then one table against the targets.
#   bench/run.sh [BUILD_DIR]    env: BENCH_FLIGHT_MINUTES (30), BENCH_FILTER (all)
set -euo pipefail
build=${1:-build}
here=$(cd "$(dirname "$0")" && pwd)
out=$build/bench
mkdir -p "$out"
"$build/bin/slant-bench" --flight-minutes="${BENCH_FLIGHT_MINUTES:-30}" \
  --benchmark_filter="${BENCH_FILTER:-.}" --benchmark_counters_tabular=true \
  --benchmark_out="$out/results.json" --benchmark_out_format=json
"$here/callgrind.sh" "$build" pipeline scip replay patrol flatcost
rm -f "$out/pcl.json"
if [ -x "$build/bin/slant-bench-pcl" ]; then
  "$build/bin/slant-bench-pcl" --json "$out/pcl.json"
else
  echo "run.sh: no slant-bench-pcl (PCL not found at configure time): no PCL baseline"
fi
python3 "$here/report.py" "$out/results.json" "$out/callgrind.txt" "$out/pcl.json" | tee "$out/report.txt"

#!/usr/bin/env bash
# make demo: a simulated IMAV 2010 gate flight through the real onboard code.
# The simulator writes the very bytes the scanner and the autopilot would send
# (a .slog recording), and slant-replay runs the onboard parsers and pipeline
# over it. Prints the height track against the truth and where the gate was found.
set -euo pipefail
build="${1:-build}"
bin="$build/bin"
scenario="${SCENARIO:-scenarios/imav2010.toml}"
out="${OUT:-out/demo}"
mkdir -p "$out"

echo "== slant-sim $scenario"
"$bin/slant-sim" "$scenario" --out "$out/flight.slog" --truth "$out/truth.csv"
echo "== slant-replay $out/flight.slog"
"$bin/slant-replay" "$out/flight.slog" --csv "$out/result.csv" --final "$out/final.json" --ply "$out/points.ply"
echo
echo "== height track (every 0.5 s) and gate"
# Join result and truth on the scan number; the columns are fixed by cli.md and scenario.md.
awk -F, '
  NR == FNR { if (FNR > 1) { truth_n[$2] = $3; truth_h[$2] = $9 }; next }
  FNR == 1 { printf "%7s %9s %9s %9s %7s  %s\n", "t [s]", "north [m]", "truth [m]", "height", "error", "gate"; next }
  {
    scan = $2; t = $1
    if (!(scan in truth_h)) next
    if (t - last < 0.5 && FNR > 2) next
    last = t
    h = ($4 == 1) ? sprintf("%9.3f", $3) : sprintf("%9s", "invalid")
    err = ($4 == 1) ? sprintf("%+7.3f", $3 - truth_h[scan]) : sprintf("%7s", "-")
    gate = ($8 == 1) ? sprintf("found: centre (%.2f, %.2f) width %.2f m, %d hits, %.1f m ahead", $9, $10, $11, $12, $9 - truth_n[scan]) : "-"
    printf "%7.2f %9.2f %9.3f %s %s  %s\n", t, truth_n[scan], truth_h[scan], h, err, gate
  }' "$out/truth.csv" "$out/result.csv"
echo
echo "outputs in $out/: flight.slog truth.csv result.csv final.json points.ply"

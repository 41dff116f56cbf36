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
echo "== slant-export $out/flight.slog --mcap $out/flight.mcap"
"$bin/slant-export" "$out/flight.slog" --mcap "$out/flight.mcap"
echo "   Foxglove: drag $out/flight.mcap onto its window (or File > Open local file); nothing to configure"
echo
echo "outputs in $out/: flight.slog truth.csv result.csv final.json points.ply flight.mcap"

# The same flight live: slantd --sim runs the real daemon (40 Hz loop, driver,
# MAVLink links) against slant-emulator on a pseudo-terminal, records every link,
# and prints one status line a second. The height track and the gate are then read
# back from what slantd sent on its output link (DISTANCE_SENSOR, SLANT_GATE).
seconds="${DEMO_SECONDS:-14}"
echo
echo "== slantd --sim $scenario --duration $seconds (live, real time)"
"$bin/slantd" --sim "$scenario" --duration "$seconds" --record "$out/slantd.slog" \
  --out-udp 127.0.0.1:14550
echo
echo "== what slantd sent: height (DISTANCE_SENSOR) every 0.5 s and the gate (SLANT_GATE)"
python="${PYTHON:-.venv/bin/python}"
"$python" - "$out/slantd.slog" "$build/mavlink-py" <<'PY'
import struct, sys
path, dialect_dir = sys.argv[1], sys.argv[2]
sys.path.insert(0, dialect_dir)
try:
    import slant_dialect as dialect       # the project dialect: knows SLANT_GATE
except ImportError:
    from pymavlink.dialects.v20 import common as dialect
data = open(path, "rb").read()
meta_len = struct.unpack_from("<I", data, 12)[0]
pos = 16 + meta_len + 4
parser = dialect.MAVLink(None)
t0, last, gate, first_gate = None, -1.0, None, None
states = {0: "none", 1: "tentative", 2: "confirmed", 3: "passed"}
print("%7s %10s  %s" % ("t [s]", "height", "gate"))
while pos + 24 <= len(data) and data[pos:pos + 4] == b"REC1":
    channel = data[pos + 4]
    t_ns, n = struct.unpack_from("<qI", data, pos + 8)
    payload = data[pos + 20:pos + 20 + n]
    pos += 24 + n
    t0 = t_ns if t0 is None else t0
    if channel != 4:
        continue
    for m in parser.parse_buffer(payload) or []:
        t = (t_ns - t0) / 1e9
        if m.get_type() == "SLANT_GATE":
            gate = m
            if first_gate is None and m.state >= 2:
                first_gate = (t, m)
        elif m.get_type() == "DISTANCE_SENSOR" and t - last >= 0.5:
            last = t
            if gate is None:
                g = "-"
            elif gate.state == 0:  # the track is over (passed and behind): no position to show
                g = "none (gate behind)" if first_gate else "-"
            else:
                g = "%s: centre (%.2f, %.2f) width %.2f m, %d hits" % (
                    states.get(gate.state, "?"), gate.center_n, gate.center_e, gate.width,
                    gate.hits)
            print("%7.2f %8.2f m  %s" % (t, m.current_distance / 100.0, g))
if first_gate:
    t, m = first_gate
    print("gate confirmed at t=%.2f s: centre (%.2f, %.2f), width %.2f m (truth: (0, 0), 6 m)"
          % (t, m.center_n, m.center_e, m.width))
else:
    print("no gate confirmed")
PY
echo "slantd recording: $out/slantd.slog (slant-replay $out/slantd.slog replays it)"

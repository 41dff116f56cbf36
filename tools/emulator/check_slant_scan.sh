#!/bin/sh
# check_slant_scan.sh EMULATOR SLANT_SCAN SCENARIO (pty|tcp) [extra slant-scan args]
# The "done when": the emulator serves the scenario, slant-scan reads 20
# scans, and every front range it prints is the one the emulator sent.
set -u
emu=$1 scan=$2 scenario=$3 link=$4
shift 4
d=$(mktemp -d /tmp/slant-scan-check-XXXXXX)
trap 'kill $pid 2>/dev/null; wait $pid 2>/dev/null; rm -rf "$d"' EXIT
if [ "$link" = pty ]; then
  "$emu" "$scenario" --pty "$d/utm" --truth "$d/truth.csv" --duration 30 > "$d/emu.out" &
else
  "$emu" "$scenario" --tcp 127.0.0.1:0 --truth "$d/truth.csv" --duration 30 > "$d/emu.out" &
fi
pid=$!
# The emulator says where it serves once the link exists.
i=0
until grep -q "UTM-30LX on" "$d/emu.out" 2>/dev/null; do
  i=$((i + 1)); [ $i -gt 200 ] && { echo "emulator did not start"; exit 1; }; sleep 0.05
done
if [ "$link" = pty ]; then
  target="--serial $d/utm"
else
  target="--tcp $(sed -n 's/.*tcp \(127\.0\.0\.1:[0-9]*\).*/\1/p' "$d/emu.out")"
fi
# shellcheck disable=SC2086
"$scan" $target --scans 20 "$@" > "$d/out"
rc=$?
cat "$d/out"
[ $rc -eq 0 ] || { echo "slant-scan exited $rc"; exit 1; }
n=$(grep -c '^scan ' "$d/out")
[ "$n" -eq 20 ] || { echo "expected 20 scan lines, got $n"; exit 1; }
grep -q '^PP AMAX:1080$' "$d/out" || { echo "no PP answer printed"; exit 1; }
# Every printed front range equals the emulator's for the same timestamp.
awk -F'[ =,]' 'NR == FNR { if (FNR > 1) front[$1] = $6; next }
  /^scan / { ts = $4; fr = $8; if (!(ts in front) || front[ts] != fr) { print "mismatch at ts=" ts ": " fr " vs " front[ts]; bad = 1 } ; ok++ }
  END { if (bad || ok != 20) exit 1; print "20 front ranges match the emulator" }' "$d/truth.csv" "$d/out"

"""An independent SCIP 2.0 client (hokuyolx 0.9.0, PyPI) against slant-emulator on TCP.

Usage: hokuyolx_check.py SLANT_EMULATOR SCENARIO.toml
Starts the emulator on a free loopback port with a truth file, reads the sensor's
parameters, one GD scan and a finite MD and an ME stream with hokuyolx, and checks
every scan's values against what the emulator says it sent. Exit 0 when all agree.

hokuyolx quirks handled here: its constructor would send %ST (UST only) for the
time sync, so it is built with tsync=False; its timestamps are compared raw
(convert_time=False) since the clock conversion also calls %ST. Its reader takes
whatever one recv() returns as one message: when a client that fell behind finds
two messages in the socket at once (an MD echo and the first scan, on a loaded
machine or with the emulator under qemu), it reads them as one and fails on the
empty line between. FramedHokuyoLX below returns one message at a time instead.
"""
import csv
import os
import shutil
import socket
import subprocess
import sys
import tempfile
import time

import hokuyolx
import hokuyolx.exceptions


class FramedHokuyoLX(hokuyolx.HokuyoLX):
    """hokuyolx with its receive split at the SCIP message end (an empty line)."""

    def _recv(self, header=None):
        pending = getattr(self, "_pending", b"")
        try:
            while True:
                while b"\n\n" not in pending:
                    pending += self._sock.recv(self.buf)
                message, pending = pending.split(b"\n\n", 1)
                lines = message.decode("ascii").split("\n")
                if header is None or lines[0] == header:
                    break
        except socket.timeout:
            raise hokuyolx.exceptions.HokuyoException("Connection timeout")
        finally:
            self._pending = pending
        return lines


def fail(why):
    print("hokuyolx_check: FAILED: " + why)
    sys.exit(1)


def read_truth(path):
    with open(path) as f:
        rows = list(csv.DictReader(f))
    return {int(r["sensor_time_ms"]): r for r in rows}


def check_scan(truth_path, ts, values, first, last, label):
    deadline = time.time() + 2.0
    while True:
        truth = read_truth(truth_path)
        if ts in truth or time.time() > deadline:
            break
        time.sleep(0.05)
    if ts not in truth:
        fail("%s: the emulator sent no scan stamped %d ms" % (label, ts))
    row = truth[ts]
    if int(row["count"]) != len(values) or int(row["first_step"]) != first or int(row["last_step"]) != last:
        fail("%s: %d values for steps %d..%d, emulator sent %s values for %s..%s" % (
            label, len(values), first, last, row["count"], row["first_step"], row["last_step"]))
    if int(row["value_sum"]) != int(sum(int(v) for v in values)):
        fail("%s: values differ from what the emulator sent (sum %d vs %s)" % (
            label, sum(int(v) for v in values), row["value_sum"]))
    front = int(values[540 - first]) if first <= 540 <= last else 0
    if int(row["front_mm"]) != front:
        fail("%s: front %d vs %s" % (label, front, row["front_mm"]))
    return front


def main():
    emulator, scenario = sys.argv[1], sys.argv[2]
    workdir = tempfile.mkdtemp(prefix="slant-hokuyolx-")
    truth_path = os.path.join(workdir, "truth.csv")
    proc = subprocess.Popen(
        [emulator, scenario, "--tcp", "127.0.0.1:0", "--truth", truth_path, "--duration", "30"],
        stdout=subprocess.PIPE, text=True)
    try:
        line = proc.stdout.readline()  # "slant-emulator: UTM-30LX on tcp 127.0.0.1:PORT"
        if "tcp 127.0.0.1:" not in line:
            fail("emulator did not start: %r" % line)
        port = int(line.strip().rsplit(":", 1)[1])

        laser = FramedHokuyoLX(addr=("127.0.0.1", port), tsync=False, convert_time=False,
                                  activate=True, info=True, timeout=5)
        if laser.model != "UTM-30LX" or laser.amin != 0 or laser.amax != 1080 or laser.aforw != 540:
            fail("PP read by hokuyolx: model %s, steps %s..%s, front %s" % (
                laser.model, laser.amin, laser.amax, laser.aforw))
        if laser.ares != 1440 or laser.dmin != 23 or laser.dmax != 30000 or laser.scan_freq != 40:
            fail("PP read by hokuyolx: ares %s dmin %s dmax %s freq %s" % (
                laser.ares, laser.dmin, laser.dmax, laser.scan_freq))
        version = laser.version()
        if version.get("PROT") != "SCIP 2.0":
            fail("VV read by hokuyolx: %r" % version)
        state = laser.sensor_state()
        if state.get("LASR") != "ON":
            fail("II after BM: %r" % state)

        ts, scan = laser.get_dist()
        front = check_scan(truth_path, ts, scan, 0, 1080, "GD")
        if not 13000 <= front <= 16000:
            fail("GD front range %d mm; the scenario puts the ground ~14.4 m ahead" % front)

        count = 0
        last_pending = None
        for scan, ts, pending in laser.iter_dist(scans=5, start=100, end=980):
            check_scan(truth_path, ts, scan, 100, 980, "MD scan %d" % count)
            last_pending = pending
            count += 1
        if count != 5 or last_pending != 0:
            fail("finite MD: %d scans, last nn %r" % (count, last_pending))

        count = 0
        for scan, ts, pending in laser.iter_intens(scans=3):
            check_scan(truth_path, ts, scan[:, 0], 0, 1080, "ME scan %d" % count)
            if not (scan[:, 1] > 0).any():
                fail("ME scan without intensities")
            count += 1
        if count != 3:
            fail("ME: %d scans" % count)
        laser.standby()
        laser.close()
        print("hokuyolx_check: PP/VV/II, 1 GD, 5 MD and 3 ME scans read by hokuyolx %s "
              "match the emulator" % getattr(hokuyolx, "__version__", "0.9.0"))
    finally:
        proc.terminate()
        proc.wait(timeout=5)
        shutil.rmtree(workdir, ignore_errors=True)


if __name__ == "__main__":
    main()

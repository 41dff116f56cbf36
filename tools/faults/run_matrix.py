#!/usr/bin/env python3
"""The fault matrix: every fault slant-emulator can inject (and a few of the
daemon's own: navigation, recorder, SIGKILL), run against the real slantd, measured.

  run_matrix.py [--bin BUILD/bin] [--out DIR] [--rows NAME,...] [--quick] [--check]

For each row: slant-emulator (a pty, or TCP) with --faults, --truth and --verbose;
slantd --config on that link with --record; the navigation relayed through this
script (so it can be cut or joined by a second source). Afterwards slant-replay
--stream reads the recording back. Measured:

  detection   fault (emulator's host time) -> first scanner fault event (recording)
              or the STATUSTEXT that names it (navigation, recorder)
  recovery    end of the fault -> first scan (or "navigation back") after it
  offered     scans the emulator sent whole and undamaged (its summary)
  used        scans the daemon processed (its summary); lost = offered - used
  damaged accepted
              replayed scans whose ranges match no scan the emulator sent
              (its --truth value sums): must be 0
  restarts    the driver's recovery sequences (QT/RS/reopen)

Writes DIR/matrix.md (a table) and DIR/matrix.json; prints the table. With
--check, exits 1 if a row misses its bound (--quick bounds are generous: the ctest).
All times are CLOCK_MONOTONIC, shared by the three processes.
"""
import argparse
import json
import os
import re
import signal
import socket
import subprocess
import sys
import tempfile
import threading
import time
import tomllib
from collections import Counter

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(os.path.dirname(HERE))
sys.path.insert(0, os.path.join(ROOT, "tools", "import"))
sys.path.insert(0, os.path.join(ROOT, "tools", "pylib"))
import slog_scip  # noqa: E402  (the recording reader)
from slant_ports import free_port  # noqa: E402

SCENARIO = os.path.join(ROOT, "scenarios", "imav2010.toml")
T_FAULT = 5.0  # s after the emulator starts: slantd streams well before


# --- small MAVLink v2 pieces (the recording holds whole frames, one a record)

def mav_frames(payload):
    """(msgid, payload) of the MAVLink v2 frames in one datagram."""
    out, i = [], 0
    while i + 12 <= len(payload):
        if payload[i] != 0xFD:
            i += 1
            continue
        n, incompat = payload[i + 1], payload[i + 2]
        msgid = payload[i + 7] | payload[i + 8] << 8 | payload[i + 9] << 16
        out.append((msgid, payload[i + 10:i + 10 + n]))
        i += 12 + n + (13 if incompat & 1 else 0)
    return out


def events(log):
    return [(t / 1e9, p.decode("utf-8", "replace"))
            for _, t, p in slog_scip.read_records(log, channels=(slog_scip.CH_EVENT,))]


# --- processes

class Reader(threading.Thread):
    """Collects a stream's lines with their arrival time."""

    def __init__(self, stream):
        super().__init__(daemon=True)
        self.stream, self.lines = stream, []
        self.start()

    def run(self):
        for line in iter(self.stream.readline, ""):
            self.lines.append((time.monotonic(), line.rstrip("\n")))

    def text(self):
        return "\n".join(l for _, l in self.lines)


class NavRelay(threading.Thread):
    """Forwards the emulator's navigation to slantd; can cut it, or add a
    second source (another system id, or the same ids with a wrong pose)."""

    def __init__(self, to_port):
        super().__init__(daemon=True)
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind(("127.0.0.1", 0))
        self.sock.settimeout(0.05)
        self.port = self.sock.getsockname()[1]
        self.to = ("127.0.0.1", to_port)
        self.cut = False
        self.stop = False
        self.start()

    def run(self):
        while not self.stop:
            try:
                data, _ = self.sock.recvfrom(2048)
            except socket.timeout:
                continue
            if not self.cut:
                self.sock.sendto(data, self.to)


class OutListener(threading.Thread):
    """slantd's output link: the STATUSTEXTs, with their arrival time."""

    def __init__(self):
        super().__init__(daemon=True)
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind(("127.0.0.1", 0))
        self.sock.settimeout(0.05)
        self.port = self.sock.getsockname()[1]
        self.texts = []
        self.stop = False
        self.start()

    def run(self):
        while not self.stop:
            try:
                data, _ = self.sock.recvfrom(4096)
            except socket.timeout:
                continue
            t = time.monotonic()
            for msgid, body in mav_frames(data):
                if msgid == 253:  # STATUSTEXT: severity, char[50]
                    self.texts.append((t, body[1:51].split(b"\0")[0].decode("ascii", "replace")))


def second_source(to_port, seconds, sysid):
    """ATTITUDE from another sender at 50 Hz, rolled 30 deg (a wrong pose)."""
    from pymavlink.dialects.v20 import common as mav
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)

    class W:
        def write(self, b):
            s.sendto(b, ("127.0.0.1", to_port))
    m = mav.MAVLink(W(), srcSystem=sysid, srcComponent=1)
    t_end, n = time.monotonic() + seconds, 0
    while time.monotonic() < t_end:
        m.attitude_send(int(time.monotonic() * 1000) & 0xFFFFFFFF, 0.52, 0.0, 0.0, 0, 0, 0)
        n += 1
        time.sleep(0.02)
    return n


# --- one row

def run_row(binp, work, row):
    name = row["name"]
    d = tempfile.mkdtemp(prefix=name.replace(" ", "_").replace("/", "_") + "-", dir=work)
    duration = row.get("duration", 14.0)
    nav_port = free_port("udp")
    relay = NavRelay(nav_port)
    listener = OutListener()
    link = os.path.join(d, "utm")
    truth = os.path.join(d, "truth.csv")
    emu_cmd = [os.path.join(binp, "slant-emulator"), SCENARIO, "--nav-udp",
               f"127.0.0.1:{relay.port}", "--truth", truth, "--verbose"]
    if row.get("faults"):
        emu_cmd += ["--faults", row["faults"]]
    if row.get("tcp"):
        tcp_port = free_port("tcp")
        emu_cmd += ["--tcp", f"127.0.0.1:{tcp_port}"]
        scanner = f'tcp = "127.0.0.1:{tcp_port}"'
    else:
        emu_cmd += ["--pty", link]
        scanner = f'serial = "{link}"'
    with open(SCENARIO, "rb") as f:
        kappa = tomllib.load(f)["mount"]["kappa_deg"]
    cfg = os.path.join(d, "slantd.toml")
    with open(cfg, "w") as f:
        f.write(f"[scanner]\n{scanner}\n[mount]\nkappa_deg = {kappa}\n"
                f'[links]\nnav_udp = "127.0.0.1:{nav_port}"\nout_udp = "127.0.0.1:{listener.port}"\n'
                "[realtime]\nfifo_priority = 20\nlock_memory = false\n")
    record = row.get("record", os.path.join(d, "flight.slog"))
    holder = None
    if row.get("fifo"):
        # A disk that takes nothing: a FIFO held open for reading, never read.
        os.mkfifo(record)
        holder = os.open(record, os.O_RDONLY | os.O_NONBLOCK)
    emu = subprocess.Popen(emu_cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    emu_out, emu_err = Reader(emu.stdout), Reader(emu.stderr)
    t_start = time.monotonic()
    while not any("UTM-30LX on" in l for _, l in emu_out.lines):
        if time.monotonic() - t_start > 10 or emu.poll() is not None:
            raise RuntimeError(f"{name}: slant-emulator did not start: {emu_err.text()}")
        time.sleep(0.01)
    daemon_cmd = [os.path.join(binp, "slantd"), "--config", cfg, "--duration", str(duration),
                  "--record", record, "--quiet"]
    slantd = subprocess.Popen(daemon_cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    t_daemon = time.monotonic()
    d_out, d_err = Reader(slantd.stdout), Reader(slantd.stderr)
    marks = {}
    action = row.get("action")
    if action == "nav-cut":
        time.sleep(T_FAULT)
        marks["fault"] = time.monotonic()
        relay.cut = True
        time.sleep(row["cut_s"])
        relay.cut = False
        marks["end"] = time.monotonic()
    elif action == "nav-second":
        time.sleep(T_FAULT)
        marks["fault"] = time.monotonic()
        marks["sent"] = second_source(nav_port, 4.0, row["sysid"])
        marks["end"] = time.monotonic()
    elif action == "sigkill":
        time.sleep(row["kill_at"])
        slantd.send_signal(signal.SIGKILL)
        marks["fault"] = time.monotonic()
    hung = False
    try:
        rc = slantd.wait(timeout=duration + 20)
    except subprocess.TimeoutExpired:
        hung = True
        slantd.kill()
        rc = slantd.wait()
    time.sleep(0.2)
    emu.send_signal(signal.SIGTERM)
    emu.wait(timeout=10)
    relay.stop = True
    listener.stop = True
    time.sleep(0.1)
    if holder is not None:
        os.close(holder)
    out = {"name": name, "faults": row.get("faults", ""), "rc": rc, "hung_at_exit": hung}
    texts = listener.texts
    text = d_out.text() + "\n" + d_err.text()
    m = re.search(r"scans offered: (\d+) intact, (\d+) damaged", emu_out.text())
    out["offered"] = int(m[1]) if m else None
    out["offered_damaged"] = int(m[2]) if m else None
    m = re.search(r"scans: (\d+) processed", text)
    out["used"] = int(m[1]) if m else None
    m = re.search(r"scanner restarts (\d+)", text)
    out["restarts"] = int(m[1]) if m else None
    m = re.search(r"recording \S+: (\d+) records, (\d+) dropped", text)
    out["records"], out["records_dropped"] = (int(m[1]), int(m[2])) if m else (None, None)
    out["recording_error"] = next((l for _, l in reversed(d_err.lines) if "recording:" in l),
                                  "").replace(record, "FILE")

    # Fault times from the emulator (host CLOCK_MONOTONIC).
    emu_events = []
    for _, line in emu_err.lines:
        m = re.match(r"slant-emulator: (.*) \(t [\d.]+ s, host ([\d.]+) s\)", line)
        if m:
            emu_events.append((float(m[2]), m[1]))
    begin = {"unplugged", "stream stalled", "hanging", "hanging mid-scan", "rebooting", "connection reset",
             "error burst", "error status"}
    ends = {"replugged", "rebooted", "client connected"}
    t_fault = next((t for t, w in emu_events if w in begin), marks.get("fault"))
    t_end = next((t for t, w in emu_events if w in ends and t_fault and t >= t_fault), None)
    if row.get("hang_s") and t_fault:
        t_end = t_fault + row["hang_s"]
    if t_end is None:
        t_end = marks.get("end", t_fault)

    replay_scans = []
    if os.path.exists(record) and not row.get("fifo") and record != "/dev/full":
        stream = os.path.join(d, "stream.jsonl")
        r = subprocess.run([os.path.join(binp, "slant-replay"), record, "--stream", stream],
                           capture_output=True, text=True)
        out["replay_rc"] = r.returncode
        with open(stream) as f:
            for line in f:
                j = json.loads(line)
                if j.get("type") == "scan":
                    replay_scans.append((j["t_ns"] / 1e9, j["first_step"], sum(j["ranges_mm"])))
        sent = Counter()
        with open(truth) as f:
            next(f)
            for line in f:
                v = line.strip().split(",")
                sent[(int(v[2]), int(v[6]))] += 1
        out["replayed"] = len(replay_scans)
        out["damaged_accepted"] = sum(1 for _, fs, s in replay_scans if (fs, s) not in sent)
        ev = events(record)
        if row.get("kind") == "scanner" and t_fault:
            # The driver's first fault event after the fault (the daemon's own
            # event lines start "autopilot" or "slantd").
            det = next((t for t, e in ev if t >= t_fault - 0.001 and not e.startswith(("autopilot", "slantd"))
                        and "streaming MD" not in e and "opened again" not in e), None)
            out["detect_ms"] = round((det - t_fault) * 1000, 1) if det else None
            # Streaming again: the driver's event (scans of a stream it has not
            # restarted yet are in the replay, but were not used).
            back = next((t for t, e in ev if t > (t_end or t_fault) and "streaming MD" in e), None)
            out["recover_ms"] = round((back - t_end) * 1000, 1) if back and t_end else None
            out["fault_events"] = [e.replace(link, "LINK") for t, e in ev
                                   if t_fault - 0.001 <= t <= t_fault + 15][:4]
        if row.get("kind") == "nav":
            lost = next((t for t, x in texts if "navigation lost" in x and t >= t_fault), None)
            back = next((t for t, x in texts if "navigation back" in x and t >= t_fault), None)
            out["detect_ms"] = round((lost - t_fault) * 1000, 1) if lost else None
            out["recover_ms"] = round((back - t_end) * 1000, 1) if back else None
            m = re.search(r"wrong source (\d+)", text)
            out["nav_wrong_source"] = int(m[1]) if m else None
            out["second_source_sent"] = marks.get("sent")
        if action == "sigkill":
            out["replay_note"] = r.stdout.strip().splitlines()[0] if r.stdout.strip() else ""
    out["statustexts"] = sorted(set(x for _, x in texts))[:8]
    if row.get("kind") == "recorder":
        said = next(((t, x) for t, x in texts if "recording" in x), None)
        out["detect_ms"] = round((said[0] - t_daemon) * 1000, 1) if said else None
        out["detect_text"] = said[1] if said else None
    return out


def rows(quick):
    q = quick
    r = []
    if not q:
        for rate in ("1e-6", "1e-5", "1e-4", "1e-3"):
            r.append({"name": f"byte errors {rate}", "faults": f"corrupt={rate},seed=7",
                      "kind": "noise", "min_used": 0.99 if rate != "1e-3" else 0.90, "max_restarts": 0})
        r.append({"name": "error bursts (0.2 s, 0.5 s at 10 %)",
                  "faults": f"burst@{T_FAULT}:0.2,burst@{T_FAULT + 4}:0.5,seed=7", "kind": "noise",
                  "min_used": 0.97, "max_restarts": 0})
        for dur in (0.1, 1.0, 10.0):
            r.append({"name": f"unplug {dur:g} s", "faults": f"unplug@{T_FAULT}:{dur:g}",
                      "kind": "scanner", "duration": 14.0 + dur, "max_detect_ms": 50,
                      "max_recover_ms": 1000})
        r.append({"name": "sensor hangs mid-scan 2 s", "faults": f"hang@{T_FAULT}:2", "hang_s": 2.0,
                  "kind": "scanner", "max_detect_ms": 400})
        r.append({"name": "sensor reboots (1 s)", "faults": f"reboot@{T_FAULT}:1", "kind": "scanner",
                  "max_detect_ms": 400, "max_recover_ms": 2000})
        r.append({"name": "stream stalls", "faults": f"stall@{T_FAULT}", "kind": "scanner",
                  "max_detect_ms": 400, "max_recover_ms": 2000})
        r.append({"name": "TCP reset", "faults": f"reset@{T_FAULT}", "tcp": True, "kind": "scanner",
                  "max_detect_ms": 50, "max_recover_ms": 1000})
        r.append({"name": "navigation lost 2 s and back", "action": "nav-cut", "cut_s": 2.0,
                  "kind": "nav"})
        r.append({"name": "navigation from a second source (sysid 2)", "action": "nav-second",
                  "sysid": 2, "kind": "nav"})
        r.append({"name": "recorder disk full (/dev/full)", "record": "/dev/full", "kind": "recorder"})
        r.append({"name": "recorder disk hung (a FIFO nobody reads)", "fifo": True,
                  "kind": "recorder"})
        r.append({"name": "SIGKILL while recording", "action": "sigkill", "kill_at": 8.0,
                  "kind": "kill"})
    else:
        # The ctest: a few rows, short, generous bounds.
        r.append({"name": "byte errors 1e-3", "faults": "corrupt=1e-3,seed=7", "kind": "noise",
                  "duration": 8.0, "min_used": 0.80, "max_restarts": 0})
        r.append({"name": "byte errors 1e-4", "faults": "corrupt=1e-4,seed=7", "kind": "noise",
                  "duration": 6.0, "min_used": 0.95, "max_restarts": 0})
        r.append({"name": "unplug 1 s", "faults": "unplug@3:1", "kind": "scanner", "duration": 7.0,
                  "max_detect_ms": 150, "max_recover_ms": 2000})
        r.append({"name": "sensor reboots (1 s)", "faults": "reboot@3:1", "kind": "scanner",
                  "duration": 8.0, "max_detect_ms": 600, "max_recover_ms": 3000})
    return r


def verdict(row, res):
    misses = []
    if res.get("damaged_accepted", 0):
        misses.append(f"{res['damaged_accepted']} damaged scans accepted")
    if "min_used" in row and res.get("offered"):
        share = res["used"] / res["offered"]
        if share < row["min_used"]:
            misses.append(f"used {share:.1%} < {row['min_used']:.0%}")
    if "max_restarts" in row and (res.get("restarts") or 0) > row["max_restarts"]:
        misses.append(f"{res['restarts']} restarts")
    if "max_detect_ms" in row and (res.get("detect_ms") is None or res["detect_ms"] > row["max_detect_ms"]):
        misses.append(f"detection {res.get('detect_ms')} ms > {row['max_detect_ms']} ms")
    if "max_recover_ms" in row and (res.get("recover_ms") is None or res["recover_ms"] > row["max_recover_ms"]):
        misses.append(f"recovery {res.get('recover_ms')} ms > {row['max_recover_ms']} ms")
    return misses


def cell(v, unit=""):
    return "—" if v is None else f"{v:g}{unit}" if isinstance(v, (int, float)) else str(v)


def table(results):
    lines = ["| fault | detected | streaming/valid again | intact offered | used | lost | "
             "damaged accepted | restarts | notes |",
             "|---|---|---|---|---|---|---|---|---|"]
    for row, res in results:
        off, used = res.get("offered"), res.get("used")
        lost = off - used if off is not None and used is not None else None
        share = f" ({used / off:.1%})" if off and used is not None else ""
        notes = []
        if res.get("nav_wrong_source") is not None and row.get("action") == "nav-second":
            notes.append(f"{res['second_source_sent']} sent, {res['nav_wrong_source']} dropped as wrong source")
        if row.get("kind") == "recorder":
            notes.append(f"'{res.get('detect_text')}' (time from slantd's start); "
                         f"{res.get('records')} records written, {res.get('records_dropped')} dropped, "
                         f"exit code {res['rc']}" + (", exit hung (killed)" if res["hung_at_exit"] else ""))
            if res.get("recording_error"):
                notes.append(res["recording_error"].replace("|", "/")[:80])
        if row.get("kind") == "kill":
            notes.append(f"the recording replays (exit code {res.get('replay_rc')}): "
                         f"{res.get('replayed')} of the {res.get('offered')} scans offered before the kill")
        misses = res.get("misses", [])
        if misses:
            notes.append("MISSED: " + "; ".join(misses))
        lines.append(f"| {row['name']} | {cell(res.get('detect_ms'), ' ms')} | "
                     f"{cell(res.get('recover_ms'), ' ms')} | {cell(off)} | {cell(used)}{share} | "
                     f"{cell(lost)} | {cell(res.get('damaged_accepted'))} | {cell(res.get('restarts'))} | "
                     f"{'; '.join(notes)} |")
    return "\n".join(lines)


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--bin", default=os.path.join(ROOT, "build", "bin"),
                    help="where slantd, slant-emulator and slant-replay are")
    ap.add_argument("--out", default=None, help="write matrix.md and matrix.json here")
    ap.add_argument("--rows", default="", help="only rows whose name contains one of these (comma-separated)")
    ap.add_argument("--quick", action="store_true", help="the short matrix (the ctest)")
    ap.add_argument("--check", action="store_true", help="exit 1 if a row misses its bound")
    a = ap.parse_args()
    selected = [r for r in rows(a.quick)
                if not a.rows or any(k in r["name"] for k in a.rows.split(","))]
    results = []
    with tempfile.TemporaryDirectory(prefix="slant-faults-") as work:
        for row in selected:
            t0 = time.monotonic()
            res = run_row(a.bin, work, row)
            res["misses"] = verdict(row, res)
            res["seconds"] = round(time.monotonic() - t0, 1)
            results.append((row, res))
            print(f"run_matrix: {row['name']}: {json.dumps(res)}", flush=True)
    t = table(results)
    print(t)
    if a.out:
        os.makedirs(a.out, exist_ok=True)
        with open(os.path.join(a.out, "matrix.md"), "w") as f:
            f.write(t + "\n")
        with open(os.path.join(a.out, "matrix.json"), "w") as f:
            json.dump([{"row": row, "result": res} for row, res in results], f, indent=1)
    missed = [row["name"] for row, res in results if res["misses"]]
    if missed:
        print("run_matrix: missed: " + ", ".join(missed))
    return 1 if a.check and missed else 0


if __name__ == "__main__":
    sys.exit(main())

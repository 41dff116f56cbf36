#!/usr/bin/env python3
"""slantd end to end, with pymavlink as the independent peer on both links.

Run by ctest (tests/CMakeLists.txt, "# --- daemon") with the project venv's python:
  slantd_peer.py MODE BIN_DIR DIALECT_DIR WORK_DIR
MODE:
  height-gate  slant-emulator serves the scanner on a pty and sends its navigation to
               this script, which re-sends it to slantd with pymavlink; slantd's output
               is parsed with pymavlink: DISTANCE_SENSOR at ~40 Hz, times the cosine of
               the true tilt within 0.10 m of the true height, signal quality 1..100; the
               gate where it stands, OBSTACLE_DISTANCE sectors, HEARTBEAT.
  tilt         as above, flying rolled 15 deg and swaying 8 deg: DISTANCE_SENSOR is the
               distance along body z (height / cos tilt), longer than the height by
               what the tilt makes.
  nav-loss     as above; the relay stops for 1.5 s: no valid output 200 ms after the
               last navigation, STATUSTEXT, valid again when navigation comes back.
  bad-input    slantd --sim; garbage, wrong-source, bad-CRC, NaN, unknown-message and
               wrong-address datagrams are fired at its navigation port: each counted
               under its reason, the loop keeps its rate and its height.
  unplug       slantd --sim --sim-faults unplug@6:1.5: the loop keeps its rate and
               HEARTBEAT/SLANT_HEALTH, reports the fault, streams again after replug.
  slow-disk    slantd --sim --record, its recorder thread frozen for 6 s (ptrace) as by a
               hung disk: the loop keeps its rate, records are dropped whole and
               counted, the recording replays.
  links        signed navigation in, signed output checked by pymavlink with the key,
               unsigned navigation dropped and counted; threads pinned to [realtime] cpu;
               then mavlink1 = true: MAVLink 1 frames where MAVLink 1 can carry them.
  deadlines    slantd --sim for 20 s: the loop keeps its schedule (deadlines missed,
               cycle CPU time, no page faults once warm).
  noisy        slantd --sim --sim-faults corrupt=1e-3: no scanner restart, the damaged
               frames counted, STATUSTEXT "link noisy: N % of scans damaged" at most
               every 10 s, and the status line says so.
BIN_DIR holds slantd and slant-emulator, DIALECT_DIR the generated slant_dialect.py.
Exit 0 = every check held.
"""
import bisect
import math
import os
import re
import signal
import socket
import statistics
import subprocess
import sys
import tempfile
import threading
import time

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from checks import FAILURES, check, exit_code  # noqa: E402,F401


class NavTruth:
    """The navigation a peer relayed: its height at a time, linear between the
    samples; None near a jump (the emulator flies the scenario again from its
    start) or outside the samples."""

    def __init__(self):
        self.t, self.z, self.n = [], [], []

    def add(self, t, n, z):
        self.t.append(t)
        self.n.append(n)
        self.z.append(z)

    def height(self, t):
        i = bisect.bisect_left(self.t, t)
        if i <= 0 or i >= len(self.t):
            return None
        for k in range(max(1, i - 30), min(len(self.t), i + 30)):
            if abs(self.n[k] - self.n[k - 1]) > 5.0:
                return None  # within ~0.6 s of the restart of the flight
        t0, t1 = self.t[i - 1], self.t[i]
        z0, z1 = self.z[i - 1], self.z[i]
        return -(z0 + (z1 - z0) * (t - t0) / max(t1 - t0, 1e-9))


SCENARIO_COMMON = """
[sensor]
range_sigma_m = 0.01
[mount]
kappa_deg = 12.0
[[object]]
kind = "box"
center = [0.0, -3.0]
size = [0.1, 0.1, 6.0]
[[object]]
kind = "box"
center = [0.0, 3.0]
size = [0.1, 0.1, 6.0]
[[object]]
kind = "wire"
from = [0.0, -3.0, -6.0]
to = [0.0, 3.0, -6.0]
radius_m = 0.006
[gate]
left = [0.0, -3.0]
right = [0.0, 3.0]
"""

# The IMAV 2010 gate, flown with a gentle climb (2.5 m -> 3.5 m over 60 m) so that a
# height lagging behind or taken at the wrong time would show; navigation without noise,
# so the truth is the navigation itself (flat ground: height = -z).
SCENARIO_CLIMB = 'name = "slantd-climb"\nseed = 7\n[flight]\nspeed_mps = 5.0\n' \
    'waypoints = [[-40.0, 0.0, -2.5], [20.0, 0.0, -3.5]]\n' + SCENARIO_COMMON
# Level at 3 m, rolled 15 deg and swaying 8 deg (roll 15 + 8 sin, pitch 8 cos, period
# 3 s: tilt 6..23 deg), to tell the distance along body z from the height.
SCENARIO_TILTED = 'name = "slantd-tilted"\nseed = 7\n[flight]\nspeed_mps = 5.0\n' \
    'roll_deg = 15.0\nsway_deg = 8.0\nsway_period_s = 3.0\n' \
    'waypoints = [[-40.0, 0.0, -3.0], [20.0, 0.0, -3.0]]\n' + SCENARIO_COMMON
# Level at 3 m: the truth is 3.00 m all the time (for --sim, where we do not see the nav).
SCENARIO_LEVEL = 'name = "slantd-level"\nseed = 7\n[flight]\nspeed_mps = 5.0\n' \
    'waypoints = [[-40.0, 0.0, -3.0], [20.0, 0.0, -3.0]]\n' + SCENARIO_COMMON


# As deployed (slantd.service grants LimitRTPRIO): the loop and the scanner thread run
# SCHED_FIFO if this machine allows it; if not, slantd says so on stderr and runs with
# normal scheduling (then a heavily loaded machine may cost it deadlines).
REALTIME = "[realtime]\nfifo_priority = 20\n"
# Deadlines the loop may miss in a test run. A shared, loaded 2-core CI machine (a
# Firecracker VM here) stalls even SCHED_FIFO threads for 25-95 ms now and then --
# cyclictest sees the same stalls on it -- each costing one to three 25 ms deadlines:
# 1-2.5 % of them in a 12 s run there, none of it the daemon's doing. The bound is a
# regression catcher (a loop blocked on I/O misses half its deadlines); what the daemon
# itself costs is checked apart: the mean CPU time of its cycles (a stall of the virtual
# CPU shows up as thread CPU time too, but one 50 ms stall moves a 500-cycle mean by only
# 0.1 ms), their p99 against half the period, and the page faults of its loop once warm
# (none: every page it writes was touched at start-up). The idle-machine figures are in
# apps/slantd/README.md.
MAX_MISSED_FRACTION = 0.10
MAX_CYCLE_CPU_MEAN_MS = 2.0   # 8 % of the period; about 0.1-0.3 ms measured
MAX_CYCLE_CPU_P99_MS = 12.5   # half the period
if os.environ.get("SLANTD_EMULATED"):
    # A cross build's binaries under qemu-user run about ten times slower: the cycle must
    # still fit within its period.
    MAX_CYCLE_CPU_MEAN_MS = 10.0
    MAX_CYCLE_CPU_P99_MS = 20.0
if os.environ.get("SLANT_SANITIZED"):
    # A sanitizer build is for finding races and memory errors, not for timing: its cycles
    # cost 5-20 times more and vary with every lock TSan takes (p99 up to ~50 ms seen).
    # Only the mean must still fit well within the period.
    MAX_CYCLE_CPU_MEAN_MS = 10.0
    MAX_CYCLE_CPU_P99_MS = float("inf")


class Dialect:
    def __init__(self, directory):
        sys.path.insert(0, directory)
        import slant_dialect  # generated at build time from src/mavlink/slant.xml
        self.m = slant_dialect


class Output:
    """Receives slantd's output link and parses it with pymavlink."""

    def __init__(self, dialect, signing_key=None):
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind(("127.0.0.1", 0))
        self.sock.settimeout(0.2)
        self.port = self.sock.getsockname()[1]
        self.parser = dialect.m.MAVLink(None)
        self.parser.robust_parsing = True
        if signing_key:
            # pymavlink then rejects (as BAD_DATA) any frame without a valid signature.
            self.parser.signing.secret_key = signing_key
        self.messages = []  # (t_recv, msg)
        self.magic = {}  # message type -> set of first bytes (0xFE: MAVLink 1, 0xFD: 2)
        self.bad = 0
        self.lock = threading.Lock()
        self.stop = False
        self.thread = threading.Thread(target=self.run, daemon=True)
        self.thread.start()

    def run(self):
        while not self.stop:
            try:
                data = self.sock.recv(65536)
            except socket.timeout:
                continue
            t = time.monotonic()
            msgs = self.parser.parse_buffer(data) or []
            with self.lock:
                if len(msgs) == 1:  # slantd sends one frame per datagram
                    self.magic.setdefault(msgs[0].get_type(), set()).add(data[0])
                for m in msgs:
                    if m.get_type() == "BAD_DATA":
                        self.bad += 1
                    else:
                        self.messages.append((t, m))

    def of(self, kind, t0=-1e18, t1=1e18):
        with self.lock:
            return [(t, m) for t, m in self.messages if m.get_type() == kind and t0 <= t <= t1]

    def close(self):
        self.stop = True
        self.thread.join()


class Relay:
    """Takes the emulator's navigation and sends it on to slantd, encoded by pymavlink
    (and signed, given a key)."""

    def __init__(self, dialect, signing_key=None):
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind(("127.0.0.1", 0))
        self.sock.settimeout(0.2)
        self.port = self.sock.getsockname()[1]
        self.parser = dialect.m.MAVLink(None)
        self.mav = dialect.m.MAVLink(None, srcSystem=1, srcComponent=1)
        if signing_key:
            self.mav.signing.secret_key = signing_key
            self.mav.signing.link_id = 1
            self.mav.signing.timestamp = 400_000_000_000  # 10 us units since 2015
            self.mav.signing.sign_outgoing = True
        self.target = None
        self.enabled = True
        self.truth = NavTruth()
        self.attitude_t, self.attitude_cos = [], []  # cos(tilt) = R(2,2) = cos(roll) cos(pitch)
        self.sent_t = []
        self.stop = False
        self.thread = threading.Thread(target=self.run, daemon=True)
        self.thread.start()

    def run(self):
        out = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        while not self.stop:
            try:
                data = self.sock.recv(65536)
            except socket.timeout:
                continue
            t = time.monotonic()
            for m in self.parser.parse_buffer(data) or []:
                kind = m.get_type()
                if kind == "LOCAL_POSITION_NED":
                    self.truth.add(t, m.x, m.z)
                    frame = self.mav.local_position_ned_encode(m.time_boot_ms, m.x, m.y, m.z,
                                                               m.vx, m.vy, m.vz)
                elif kind == "ATTITUDE":
                    self.attitude_t.append(t)
                    self.attitude_cos.append(math.cos(m.roll) * math.cos(m.pitch))
                    frame = self.mav.attitude_encode(m.time_boot_ms, m.roll, m.pitch, m.yaw,
                                                     m.rollspeed, m.pitchspeed, m.yawspeed)
                else:
                    continue
                if self.enabled and self.target:
                    out.sendto(frame.pack(self.mav), self.target)
                    self.sent_t.append(time.monotonic())

    def truth_cos_tilt(self, t):
        """cos(tilt) of the navigation's attitude at time t (linear between the samples);
        None outside the samples."""
        i = bisect.bisect_left(self.attitude_t, t)
        if i <= 0 or i >= len(self.attitude_t):
            return None
        t0, t1 = self.attitude_t[i - 1], self.attitude_t[i]
        c0, c1 = self.attitude_cos[i - 1], self.attitude_cos[i]
        return c0 + (c1 - c0) * (t - t0) / max(t1 - t0, 1e-9)

    def close(self):
        self.stop = True
        self.thread.join()


class Proc:
    """A child process whose stdout/stderr lines are collected with arrival times."""

    def __init__(self, args, name):
        self.name = name
        print("run:", " ".join(args), flush=True)
        self.p = subprocess.Popen(args, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        self.out, self.err = [], []
        self.threads = [threading.Thread(target=self.pump, args=(self.p.stdout, self.out), daemon=True),
                        threading.Thread(target=self.pump, args=(self.p.stderr, self.err), daemon=True)]
        for t in self.threads:
            t.start()

    def pump(self, stream, lines):
        for line in stream:
            lines.append((time.monotonic(), line.rstrip("\n")))
            print(f"[{self.name}] {line.rstrip()}", flush=True)

    def wait_for(self, pattern, timeout, stream="both"):
        deadline = time.monotonic() + timeout
        rx = re.compile(pattern)
        while time.monotonic() < deadline:
            pool = (self.out if stream != "err" else []) + (self.err if stream != "out" else [])
            for _, line in pool:
                m = rx.search(line)
                if m:
                    return m
            if self.p.poll() is not None:
                time.sleep(0.2)
                pool = self.out + self.err
                for _, line in pool:
                    m = rx.search(line)
                    if m:
                        return m
                return None
            time.sleep(0.02)
        return None

    def stop(self, sig=signal.SIGTERM, timeout=15):
        if self.p.poll() is None:
            self.p.send_signal(sig)
        try:
            self.p.wait(timeout)
        except subprocess.TimeoutExpired:
            self.p.kill()
            self.p.wait()
        for t in self.threads:
            t.join(2)
        return self.p.returncode

    def text(self):
        return "\n".join(line for _, line in self.out + self.err)


def write(path, text):
    with open(path, "w") as f:
        f.write(text)
    return path


def summary_numbers(text):
    """The numbers of slantd's summary lines."""
    s = {}
    m = re.search(r"summary: (\d+) cycles in ([\d.]+) s, (\d+) deadline misses", text)
    if m:
        s["cycles"], s["seconds"], s["missed"] = int(m[1]), float(m[2]), int(m[3])
    m = re.search(r"worst cycle ([\d.]+) ms \(CPU: mean ([\d.]+) ms, p99 ([\d.]+) ms, "
                  r"worst ([\d.]+) ms\)", text)
    if m:
        s["worst_ms"], s["cpu_mean_ms"] = float(m[1]), float(m[2])
        s["cpu_p99_ms"], s["cpu_worst_ms"] = float(m[3]), float(m[4])
    m = re.search(r"memory: loop page faults after the first second (\d+)", text)
    if m:
        s["loop_page_faults"] = int(m[1])
    m = re.search(r"scans: (\d+) processed, (\d+) dropped \((\d+) damaged, (\d+) queue full, "
                  r"(\d+) without navigation\)", text)
    if m:
        s["processed"], s["dropped"] = int(m[1]), int(m[2])
    m = re.search(r"navigation: (\d+) datagrams, (\d+) samples; dropped: (.*); "
                  r"from another address (\d+); truncated (\d+)", text)
    if m:
        s["nav_datagrams"] = int(m[1])
        for name, n in re.findall(r"([a-z ]+?) (\d+)(?:,|$)", m[3]):
            s["nav " + name.strip()] = int(n)
        s["nav from another address"] = int(m[4])
    return s


def deadline_checks(s, label):
    cycles, missed = s.get("cycles", 0), s.get("missed", 10 ** 9)
    slots = cycles + missed
    check(missed <= max(1, MAX_MISSED_FRACTION * slots),
          f"{label}: {missed} of {slots} deadlines missed (<= {100 * MAX_MISSED_FRACTION:.0f} %)")
    # qemu-user's translator and a sanitizer's shadow memory fault pages in as they go.
    if not os.environ.get("SLANTD_EMULATED") and not os.environ.get("SLANT_SANITIZED"):
        faults = s.get("loop_page_faults", -1)
        check(faults == 0, f"{label}: loop page faults after the first second: {faults} (0)")
    mean, p99 = s.get("cpu_mean_ms", 1e9), s.get("cpu_p99_ms", 1e9)
    check(mean <= MAX_CYCLE_CPU_MEAN_MS and p99 <= MAX_CYCLE_CPU_P99_MS,
          f"{label}: cycle CPU time mean {mean:.3f} ms (<= {MAX_CYCLE_CPU_MEAN_MS:.1f}), "
          f"p99 {p99:.3f} ms (<= {MAX_CYCLE_CPU_P99_MS:.1f}), worst "
          f"{s.get('cpu_worst_ms', 0):.2f} ms")


def distance_checks(out, t0, t1, truth, label, cos_tilt=lambda t: 1.0):
    """DISTANCE_SENSOR between t0 and t1: rate, fields, and the distance along body z
    times cos_tilt(t) (the true attitude's; level flight: 1) against the height truth(t).
    Returns the (distance, height, cos tilt) triples compared, in metres."""
    ds = out.of("DISTANCE_SENSOR", t0, t1)
    span = t1 - t0
    rate = len(ds) / span if span > 0 else 0
    check(36.0 <= rate <= 44.0, f"{label}: DISTANCE_SENSOR at {rate:.1f} Hz over {span:.0f} s "
          f"({len(ds)} messages), expected ~40 Hz")
    if not ds:
        return
    m0 = ds[0][1]
    check(all(m.orientation == 25 and m.type == 0 for _, m in ds),
          f"{label}: every DISTANCE_SENSOR is a laser (type 0) looking down (PITCH_270 = 25)")
    check(m0.min_distance == 10 and m0.max_distance == 624,
          f"{label}: range 10..624 cm (30 m * sin 12 deg), got {m0.min_distance}..{m0.max_distance}")
    covs = sorted({m.covariance for _, m in ds})
    check(all(1 <= c <= 254 for c in covs), f"{label}: covariance from the estimate's sigma, "
          f"within 1..254 cm^2 (255 = unknown; 254 = sigma of 0.16 m or more): {covs}")
    qualities = sorted({m.signal_quality for _, m in ds})
    check(all(1 <= q <= 100 for q in qualities), f"{label}: signal quality from the estimate's "
          f"sigma, within 1..100 % (0 = unknown, 1 = invalid to an autopilot): {qualities}")
    check(m0.get_srcSystem() == 1 and m0.get_srcComponent() == 191,
          f"{label}: sent as 1/191 (onboard computer), got "
          f"{m0.get_srcSystem()}/{m0.get_srcComponent()}")
    compared, errors = [], []
    for _, m in ds:
        t = m.time_boot_ms / 1000.0
        h, c = truth(t), cos_tilt(t)
        if h is not None and c is not None:
            d = m.current_distance / 100.0
            compared.append((d, h, c))
            errors.append(d * c - h)
    if errors:
        worst = max(abs(e) for e in errors)
        check(len(errors) >= 0.8 * len(ds), f"{label}: {len(errors)} of {len(ds)} heights "
              "have a truth to compare with")
        check(worst <= 0.10, f"{label}: distance x cos(true tilt) within 0.10 m of the true "
              f"height: median error {statistics.median(errors):+.3f} m, worst {worst:.3f} m "
              f"over {len(errors)}")
    else:
        check(False, f"{label}: no truth for any DISTANCE_SENSOR")
    return compared


def start_relay_setup(args, dialect, faults=None, duration=None, links="", realtime="",
                      signing_key=None, scenario_text=SCENARIO_CLIMB):
    """slant-emulator -> relay (pymavlink) -> slantd --config; returns (emu, slantd, relay, out).
    links, realtime: more lines for those sections of slantd's configuration."""
    bin_dir, work = args["bin"], args["work"]
    scenario = write(os.path.join(work, "flight.toml"), scenario_text)
    link = os.path.join(work, "utm")
    out = Output(dialect, signing_key)
    relay = Relay(dialect, signing_key)
    emu_args = [os.path.join(bin_dir, "slant-emulator"), scenario, "--pty", link,
                "--nav-udp", f"127.0.0.1:{relay.port}"]
    if faults:
        emu_args += ["--faults", faults]
    emu = Proc(emu_args, "emulator")
    deadline = time.monotonic() + 10
    while not os.path.exists(link) and time.monotonic() < deadline:
        time.sleep(0.02)
    check(os.path.exists(link), "slant-emulator made its pseudo-terminal")
    if not os.path.exists(link):
        emu.stop()
        raise SystemExit(1)
    config = write(os.path.join(work, "slantd.toml"),
                   f'[scanner]\nserial = "{link}"\n'
                   f'[links]\nnav_udp = "127.0.0.1:0"\nout_udp = "127.0.0.1:{out.port}"\n'
                   f'nav_sources = [[1, 1]]\n' + links + REALTIME + realtime)
    cmd = [os.path.join(bin_dir, "slantd"), "--config", config]
    if duration:
        cmd += ["--duration", str(duration)]
    slantd = Proc(cmd, "slantd")
    m = slantd.wait_for(r"navigation on \S+ \(port (\d+)\)", 10)
    check(m is not None, "slantd says which navigation port it listens on")
    if m:
        relay.target = ("127.0.0.1", int(m[1]))
    return emu, slantd, relay, out


def stop_relay_setup(emu, slantd, relay, out, sig=signal.SIGTERM):
    """Stops what start_relay_setup started; returns slantd's exit code."""
    rc = slantd.stop(sig)
    emu.stop()
    out.close()
    relay.close()
    return rc

def start_sim(args, dialect, extra, duration, config_text=REALTIME):
    bin_dir, work = args["bin"], args["work"]
    scenario = write(os.path.join(work, "level.toml"), SCENARIO_LEVEL)
    out = Output(dialect)
    cmd = [os.path.join(bin_dir, "slantd"), "--sim", scenario, "--duration", str(duration),
           "--out-udp", f"127.0.0.1:{out.port}"] + extra
    if config_text:
        cmd += ["--config", write(os.path.join(work, "sim.toml"), config_text)]
    slantd = Proc(cmd, "slantd")
    m = slantd.wait_for(r"navigation to 127\.0\.0\.1:(\d+)", 15)
    check(m is not None, "slantd --sim names the navigation port the emulator sends to")
    return slantd, out, (int(m[1]) if m else None)


def mode_height_gate(args, dialect):
    emu, slantd, relay, out = start_relay_setup(args, dialect)
    t_start = time.monotonic()
    time.sleep(13.0)  # the flight passes the gate 8 s after it starts
    rc = stop_relay_setup(emu, slantd, relay, out)
    check(rc == 0, f"slantd stopped by SIGTERM exits 0 (got {rc})")
    text = slantd.text()
    check("summary:" in text, "slantd printed its summary on SIGTERM")
    distance_checks(out, t_start + 4.0, t_start + 12.0, relay.truth.height, "relayed nav",
                    relay.truth_cos_tilt)

    all_gates = out.of("SLANT_GATE")
    gates = [(t, m) for t, m in all_gates if m.state != 0]
    check(len(gates) > 0, f"SLANT_GATE received ({len(gates)} messages with a gate)")
    gone = [t for t, m in all_gates if m.state == 0]
    check(all(t > gates[-1][0] for t in gone) if gates else not gone,
          "SLANT_GATE 'none' only once the gate is gone, after it was passed")
    if gates:
        g = gates[-1][1]
        check(abs(g.center_n) < 0.25 and abs(g.center_e) < 0.25,
              f"gate centre ({g.center_n:.2f}, {g.center_e:.2f}) within 0.25 m of the truth (0, 0)")
        check(abs(g.width - 6.0) < 0.25, f"gate width {g.width:.2f} m, truth 6.00 m")
        pillars = sorted([(g.left_e, g.left_n), (g.right_e, g.right_n)])
        check(abs(pillars[0][0] + 3) < 0.25 and abs(pillars[1][0] - 3) < 0.25 and
              abs(pillars[0][1]) < 0.25 and abs(pillars[1][1]) < 0.25,
              f"pillars at {pillars} within 0.25 m of (e, n) = (-3, 0) and (3, 0)")
        check(abs(abs(g.normal_n) - 1.0) < 0.05, f"passage direction ({g.normal_n:.2f}, "
              f"{g.normal_e:.2f}) along north, the direction of flight")
        states = {m.state for _, m in gates}
        check(2 in states and 3 in states, f"gate track went CONFIRMED (2) and PASSED (3): {states}")
        first = gates[0][0] - t_start
        check(first < 8.5, f"gate first reported {first:.1f} s after slantd started (passed at ~8 s)")

    ods = out.of("OBSTACLE_DISTANCE", t_start + 2, t_start + 12)
    check(len(ods) > 200, f"OBSTACLE_DISTANCE while flying ({len(ods)} messages)")
    # When the aircraft is 5 m before the gate, the pillars stand 5.83 m away at +-31 deg
    # (sectors 6 and 66 of 5 deg, clockwise from the nose).
    t_at = next((t for t, n in zip(relay.truth.t, relay.truth.n) if -5.0 <= n < -4.0), None)
    check(t_at is not None, "the flight came within 5 m of the gate")
    if ods and t_at is not None:
        od = min(ods, key=lambda tm: abs(tm[0] - t_at))[1]
        right = min(od.distances[5:8])
        left = min(od.distances[65:68])
        check(540 <= right <= 630 and 540 <= left <= 630, f"pillars right/left at {right}/{left} cm"
              " 5 m before the gate (truth 583 cm less the box's half width)")
        check(od.distances[36] == 65535, "sector behind (180 deg) is unknown (UINT16_MAX)")
        check(od.distances[0] == od.max_distance + 1, "straight ahead: no obstacle (max + 1)")
        check(od.increment == 5 and od.frame == 12, "5 deg sectors in MAV_FRAME_BODY_FRD")

    hbs = out.of("HEARTBEAT", t_start + 2, t_start + 12)
    check(8 <= len(hbs) <= 11, f"HEARTBEAT at 1 Hz: {len(hbs)} in 10 s")
    # States are read mid-flight: the emulator starts the 12 s flight again at its end,
    # which a slow (sanitized, emulated) build may see as a short stall.
    mid = t_start + 8.0
    if hbs:
        hb = min(hbs, key=lambda tm: abs(tm[0] - mid))[1]
        check(hb.type == 18 and hb.autopilot == 8 and hb.system_status == 4,
              f"HEARTBEAT as an active onboard controller (type {hb.type}, autopilot "
              f"{hb.autopilot}, state {hb.system_status})")
    health = out.of("SLANT_HEALTH", t_start + 3, t_start + 12)
    check(len(health) >= 7, f"SLANT_HEALTH about once a second ({len(health)} in 9 s)")
    if health:
        h = min(health, key=lambda tm: abs(tm[0] - mid))[1]
        check(h.flags & 7 == 7, f"health: height valid, navigation ok, scanner ok (flags {h.flags})")
        check(h.scanner_state == 3, "health: scanner streaming")
        check(h.nav_age < 200, f"health: navigation {h.nav_age} ms old (fresh: < 200 ms)")
    check(out.bad == 0, f"pymavlink found no bad data on the output link ({out.bad})")


def mode_nav_loss(args, dialect):
    emu, slantd, relay, out = start_relay_setup(args, dialect)
    t_start = time.monotonic()
    time.sleep(4.0)
    relay.enabled = False
    time.sleep(0.05)
    t_last = relay.sent_t[-1] if relay.sent_t else time.monotonic()
    time.sleep(1.5)
    t_resume = time.monotonic()
    relay.enabled = True
    time.sleep(3.0)
    rc = stop_relay_setup(emu, slantd, relay, out, signal.SIGINT)
    check(rc == 0, f"slantd stopped by SIGINT exits 0 (got {rc})")
    check("summary:" in slantd.text(), "slantd printed its summary on SIGINT")

    ds_before = out.of("DISTANCE_SENSOR", t_start + 2, t_last)
    check(len(ds_before) > 50, f"valid heights before the loss ({len(ds_before)})")
    after = out.of("DISTANCE_SENSOR", t_last, t_resume)
    last_valid = max((t for t, _ in after), default=t_last)
    check(last_valid - t_last <= 0.25, f"last valid DISTANCE_SENSOR {1000 * (last_valid - t_last):.0f}"
          " ms after the last navigation (limit 200 ms + one 25 ms cycle + 25 ms slack)")
    for kind in ("OBSTACLE_DISTANCE", "SLANT_GATE", "SLANT_OBSTACLE_BOX"):
        late = [t for t, _ in out.of(kind, t_last + 0.25, t_resume)]
        check(not late, f"no {kind} while navigation is stale ({len(late)})")
    stale = [m for t, m in out.of("SLANT_HEALTH", t_last + 0.3, t_resume)]
    check(len(stale) >= 1 and all(not (m.flags & 2) and m.nav_age > 200 for m in stale),
          f"SLANT_HEALTH says navigation stale during the loss ({[(m.flags, m.nav_age) for m in stale]})")
    texts = [m.text for _, m in out.of("STATUSTEXT")]
    check(any("navigation lost" in t for t in texts), f"STATUSTEXT on the loss: {texts}")
    check(any("navigation back" in t for t in texts), "STATUSTEXT when navigation is back")
    back = out.of("DISTANCE_SENSOR", t_resume, t_resume + 3)
    first_back = back[0][0] - t_resume if back else None
    check(first_back is not None and first_back <= 0.5,
          f"valid again {first_back if first_back is None else round(first_back * 1000)} ms after "
          "navigation returned (limit 500 ms)")
    distance_checks(out, t_resume + 1.0, t_resume + 2.9, relay.truth.height, "after the loss",
                    relay.truth_cos_tilt)


def mode_tilt(args, dialect):
    emu, slantd, relay, out = start_relay_setup(args, dialect, scenario_text=SCENARIO_TILTED)
    t_start = time.monotonic()
    time.sleep(11.0)
    rc = stop_relay_setup(emu, slantd, relay, out)
    check(rc == 0, f"slantd stopped by SIGTERM exits 0 (got {rc})")
    compared = distance_checks(out, t_start + 4.0, t_start + 10.0, relay.truth.height,
                               "rolled and swaying", relay.truth_cos_tilt)
    if not compared:
        return
    # The distance is along body z: longer than the height by height (1 / cos - 1).
    tilts = [math.degrees(math.acos(min(1.0, c))) for _, _, c in compared]
    expected = statistics.median(h / c - h for _, h, c in compared)
    excess = statistics.median(d - h for d, h, _ in compared)
    check(min(tilts) < 10.0 and max(tilts) > 20.0,
          f"the flight tilts from {min(tilts):.1f} to {max(tilts):.1f} deg")
    check(expected > 0.08 and abs(excess - expected) <= 0.05,
          f"distance exceeds the height by {excess:.3f} m (median), as height (1 / cos tilt - 1) "
          f"= {expected:.3f} m does; a vertical height would not")
    # How old a reading is when it arrives (time_boot_ms is the middle of the sweep, on the
    # same CLOCK_MONOTONIC): what EKF2_RNG_DELAY is for, as PX4 stamps it on arrival.
    ages = sorted(1000.0 * (t - m.time_boot_ms / 1000.0)
                  for t, m in out.of("DISTANCE_SENSOR", t_start + 4.0, t_start + 10.0))
    if ages:
        median, p95 = statistics.median(ages), ages[int(0.95 * (len(ages) - 1))]
        check(0.0 < median <= 100.0, f"a DISTANCE_SENSOR arrives {median:.1f} ms (median; "
              f"p95 {p95:.1f} ms, max {ages[-1]:.1f} ms) after the middle of its sweep")


def mode_bad_input(args, dialect):
    slantd, out, nav_port = start_sim(args, dialect, ["--quiet"], 12,
                                      REALTIME + '[links]\nnav_source_address = "127.0.0.1"\n')
    if nav_port is None:
        slantd.stop()
        return
    t_start = time.monotonic()
    time.sleep(3.0)
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    target = ("127.0.0.1", nav_port)
    m = dialect.m
    stranger = m.MAVLink(None, srcSystem=99, srcComponent=1)
    autopilot = m.MAVLink(None, srcSystem=1, srcComponent=1)
    # Another host on the link (127.0.0.2 is loopback too): not the configured address.
    elsewhere = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    elsewhere.bind(("127.0.0.2", 0))
    sent = {"not mavlink": 0, "wrong source": 0, "bad crc": 0, "bad value": 0,
            "unknown message": 0, "from another address": 0}
    t_inject0 = time.monotonic()
    for i in range(350):
        kind = i % 7
        if kind in (0, 1):
            sock.sendto(b"hello, not MAVLink %d\n" % i, target)  # no 0xFD / 0xFE byte in it
            sent["not mavlink"] += 1
        elif kind == 2:
            sock.sendto(stranger.attitude_encode(1000 + i, 0.0, 0.0, 0.0, 0, 0, 0).pack(stranger),
                        target)
            sent["wrong source"] += 1
        elif kind == 3:
            frame = bytearray(autopilot.attitude_encode(1000 + i, 0.0, 0.0, 0.0, 0, 0, 0)
                              .pack(autopilot))
            frame[-1] ^= 0x55  # checksum broken
            sock.sendto(bytes(frame), target)
            sent["bad crc"] += 1
        elif kind == 4:
            sock.sendto(autopilot.attitude_encode(1000 + i, float("nan"), 0.0, 0.0, 0, 0, 0)
                        .pack(autopilot), target)
            sent["bad value"] += 1
        elif kind == 6:
            elsewhere.sendto(autopilot.attitude_encode(1000 + i, 0.0, 0.0, 0.0, 0, 0, 0)
                             .pack(autopilot), target)
            sent["from another address"] += 1
        else:
            # A v2 frame of message id 50000, which no dialect defines.
            sock.sendto(bytes([0xFD, 2, 0, 0, i & 0xFF, 1, 1, 0x50, 0xC3, 0x00, 7, 7, 0x12, 0x34]),
                        target)
            sent["unknown message"] += 1
        time.sleep(0.01)
    t_inject1 = time.monotonic()
    time.sleep(0.5)
    rc = slantd.wait_for(r"summary:", 20)
    rc = slantd.stop()
    out.close()
    check(rc == 0, f"slantd exits 0 after --duration (got {rc})")
    s = summary_numbers(slantd.text())
    for reason, n in sent.items():
        got = s.get("nav " + reason)
        check(got == n, f"{n} '{reason}' datagrams sent, slantd counted {got}")
    check(s.get("nav truncated frame") == 0 and s.get("nav signature") == 0,
          "nothing counted under a reason that was not sent")
    deadline_checks(s, "under bad datagrams")
    ds = out.of("DISTANCE_SENSOR", t_inject0, t_inject1)
    distance_checks(out, t_inject0, t_inject1, lambda t: 3.0, "under bad datagrams")
    check(len(ds) > 0, "heights kept coming while the bad datagrams came")


def mode_unplug(args, dialect):
    # The emulator's clock starts with it, about when slantd starts.
    slantd, out, _ = start_sim(args, dialect, ["--sim-faults", "unplug@6:1.5"], 14)
    t_start = time.monotonic()
    slantd.wait_for(r"summary:", 25)
    rc = slantd.stop()
    out.close()
    check(rc == 0, f"slantd exits 0 (got {rc})")
    text = slantd.text()
    ds = [t for t, _ in out.of("DISTANCE_SENSOR")]
    gaps = [(b - a, a) for a, b in zip(ds, ds[1:])]
    longest, at = max(gaps) if gaps else (0, 0)
    check(1.2 <= longest <= 4.5, f"heights stop while unplugged: longest gap {longest:.2f} s "
          f"(unplugged 1.5 s, then reopen and start-up)")
    after = [t for t in ds if t > at + longest]
    check(len(after) > 80, f"heights come back after the replug ({len(after)} DISTANCE_SENSOR)")
    texts = [m.text for _, m in out.of("STATUSTEXT")]
    check(any("scanner unplugged" in t for t in texts), f"STATUSTEXT names the fault: {texts}")
    check(sum("scanner streaming" in t for t in texts) >= 2,
          "STATUSTEXT says the scanner streams, at the start and again after the replug")
    hb = [t for t, _ in out.of("HEARTBEAT")]
    hb_gap = max((b - a for a, b in zip(hb, hb[1:])), default=99)
    check(len(hb) >= 11 and hb_gap <= 1.5, f"HEARTBEAT went on through the fault ({len(hb)}, "
          f"longest gap {hb_gap:.2f} s)")
    during = [m for t, m in out.of("SLANT_HEALTH", at + 0.3, at + longest - 0.1)]
    check(len(during) >= 1 and all(m.scanner_state != 3 and not (m.flags & 4) for m in during),
          f"SLANT_HEALTH reports the scanner down during the gap "
          f"({[(m.scanner_state, m.flags) for m in during]})")
    # The loop's rate while the scanner was away: cycles per status line.
    cycles = [(t, int(m[1])) for t, line in slantd.out
              if (m := re.search(r"cycles (\d+) missed", line))]
    window = [(t, c) for t, c in cycles if at - 1 <= t <= at + longest + 1]
    if len(window) >= 2:
        rate = (window[-1][1] - window[0][1]) / (window[-1][0] - window[0][0])
        check(37 <= rate <= 43, f"loop at {rate:.1f} cycles/s across the fault")
    else:
        check(False, "status lines during the fault")
    deadline_checks(summary_numbers(text), "through the fault")


def mode_noisy(args, dialect):
    # A byte error rate of 1e-3: about 96 % of the 3.3 kB scans arrive damaged.
    slantd, out, _ = start_sim(args, dialect, ["--sim-faults", "corrupt=1e-3,seed=4"], 12)
    slantd.wait_for(r"summary:", 25)
    rc = slantd.stop()
    out.close()
    check(rc == 0, f"slantd exits 0 (got {rc})")
    text = slantd.text()
    m = re.search(r"scanner restarts (\d+)", text)
    check(m is not None and int(m[1]) == 0, f"no scanner restart on a noisy link ({m and m[0]})")
    m = re.search(r"scanner link: (\d+) damaged frames", text)
    check(m is not None and int(m[1]) >= 200, f"damaged frames counted ({m and m[0]})")
    texts = [m.text for _, m in out.of("STATUSTEXT")]
    noisy = [t for t in texts if "link noisy" in t]
    check(1 <= len(noisy) <= 2, f"STATUSTEXT says the link is noisy, at most every 10 s: {noisy}")
    pct = [int(m[1]) for t in noisy if (m := re.search(r"link noisy: (\d+) % of scans damaged", t))]
    check(len(pct) == len(noisy) and all(80 <= p <= 100 for p in pct),
          f"the share damaged as a percentage near the 96 % expected: {noisy}")
    check(not any("checksum" in t for t in texts), f"no STATUSTEXT per checksum fault: {texts}")
    check(sum("scanner streaming" in t for t in texts) == 1, "streaming once, never restarted")
    check(re.search(r"\| link noisy: \d+ % of scans damaged \|", text) is not None,
          "the status line says the link is noisy")


def mode_deadlines(args, dialect):
    slantd, out, _ = start_sim(args, dialect, ["--quiet"], 20)
    slantd.wait_for(r"summary:", 40)
    rc = slantd.stop()
    out.close()
    check(rc == 0, f"slantd exits 0 (got {rc})")
    s = summary_numbers(slantd.text())
    cycles, missed = s.get("cycles", 0), s.get("missed", 10 ** 9)
    check(790 <= cycles + missed <= 802, f"{cycles} cycles + {missed} skipped deadlines = "
          "the 800 slots of 20 s at 40 Hz")
    deadline_checks(s, "20 s at 40 Hz")
    m = re.search(r"wake-up latency median ([\d.]+) ms, p99 ([\d.]+) ms, max ([\d.]+) ms", slantd.text())
    check(m is not None, "the summary gives the wake-up latency")
    if m:
        print(f"measured: wake-up latency median {m[1]} ms, p99 {m[2]} ms, max {m[3]} ms; "
              f"{missed} missed of {cycles + missed}; cycle CPU p99 {s.get('cpu_p99_ms')} ms")


def freeze_thread(tid):
    """Stops one thread of another process as a debugger does (ptrace SEIZE + INTERRUPT),
    the others run on. Returns a function that lets it go again."""
    import ctypes
    libc = ctypes.CDLL(None, use_errno=True)
    libc.ptrace.argtypes = [ctypes.c_long, ctypes.c_long, ctypes.c_void_p, ctypes.c_void_p]
    libc.ptrace.restype = ctypes.c_long
    seize, interrupt, detach = 0x4206, 0x4207, 17
    if libc.ptrace(seize, tid, None, None) != 0 or libc.ptrace(interrupt, tid, None, None) != 0:
        raise OSError(ctypes.get_errno(), f"ptrace thread {tid}: {os.strerror(ctypes.get_errno())}")
    os.waitpid(tid, 0x40000000)  # __WALL: until it has stopped

    def release():
        libc.ptrace(detach, tid, None, None)
    return release


def thread_of(pid, name, timeout=10):
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        for tid in os.listdir(f"/proc/{pid}/task"):
            try:
                with open(f"/proc/{pid}/task/{tid}/comm") as f:
                    if f.read().strip() == name:
                        return int(tid)
            except OSError:
                pass
        time.sleep(0.05)
    return None


def mode_slow_disk(args, dialect):
    """The recorder thread is frozen for 6 s, as if write() or fdatasync() hung on a bad
    disk: the loop must keep its rate, drop records whole and count them."""
    record = os.path.join(args["work"], "flight.slog")
    slantd, out, _ = start_sim(args, dialect, ["--record", record], 12,
                               REALTIME + "[recording]\nqueue_records = 64\n")
    tid = thread_of(slantd.p.pid, "slantd-recorder")
    check(tid is not None, "slantd's recorder thread is named slantd-recorder")
    if tid is None:
        slantd.stop()
        return
    time.sleep(2.0)
    release = freeze_thread(tid)
    t_frozen = time.monotonic()
    time.sleep(6.0)
    release()
    t_thawed = time.monotonic()
    slantd.wait_for(r"summary:", 20)
    rc = slantd.stop()
    out.close()
    text = slantd.text()
    check(rc == 0, f"slantd exits 0 (got {rc})")
    m = re.search(r"recording \S+: (\d+) records, (\d+) dropped", text)
    check(m is not None and int(m[2]) > 500,
          f"records dropped and counted while the recorder hung ({m[2] if m else None}; "
          "~200 a second come, 2 x 64 fit in the queues)")
    texts = [m.text for _, m in out.of("STATUSTEXT")]
    check(any("recording dropping" in t for t in texts), f"STATUSTEXT says so: {texts}")
    check("records dropped in the last second" in text, "and the log, once a second")
    distance_checks(out, t_frozen + 0.5, t_thawed - 0.5, lambda t: 3.0, "recorder hung")
    deadline_checks(summary_numbers(text), "recorder hung")
    p = subprocess.run([os.path.join(args["bin"], "slant-replay"), record], stdout=subprocess.PIPE,
                       stderr=subprocess.STDOUT, text=True)
    print(p.stdout)
    check(p.returncode == 0 and "0 damaged records skipped" in p.stdout,
          "slant-replay reads the recording: records were dropped whole, none cut")
    scans = re.search(r"(\d+) scans processed", p.stdout)
    check(scans is not None and int(scans[1]) >= 150,
          f"the scans before and after the hang replay ({scans[1] if scans else None})")


def cpus_allowed(pid, tid):
    with open(f"/proc/{pid}/task/{tid}/status") as f:
        for line in f:
            if line.startswith("Cpus_allowed_list:"):
                return line.split(":", 1)[1].strip()
    return None


def mode_links(args, dialect):
    """MAVLink 2 signing both ways with pymavlink as the peer, CPU affinity, then
    MAVLink 1 output."""
    key = bytes(range(1, 33))
    cpu = os.cpu_count() - 1
    emu, slantd, relay, out = start_relay_setup(
        args, dialect, links=f'signing_key = "{key.hex()}"\n', realtime=f"cpu = {cpu}\n",
        signing_key=key)
    t_start = time.monotonic()
    scanner_tid = thread_of(slantd.p.pid, "slantd-scanner")
    time.sleep(3.0)
    # Unsigned navigation from the autopilot's own ids: dropped for its missing signature.
    plain = dialect.m.MAVLink(None, srcSystem=1, srcComponent=1)
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    for i in range(20):
        sock.sendto(plain.attitude_encode(3000 + i, 0.0, 0.0, 0.0, 0, 0, 0).pack(plain),
                    relay.target)
    loop_cpus = cpus_allowed(slantd.p.pid, slantd.p.pid)
    scanner_cpus = cpus_allowed(slantd.p.pid, scanner_tid) if scanner_tid else None
    time.sleep(6.0)
    rc = stop_relay_setup(emu, slantd, relay, out)
    text = slantd.text()
    check(rc == 0, f"slantd exits 0 on SIGTERM (got {rc})")
    check(loop_cpus == str(cpu) and scanner_cpus == str(cpu),
          f"[realtime] cpu = {cpu}: loop thread on {loop_cpus}, scanner thread on {scanner_cpus}")
    check(f"pinned to CPU {cpu}" in text, "slantd says where it pinned its threads")
    s = summary_numbers(text)
    check(s.get("nav signature") == 20, f"20 unsigned datagrams dropped for their signature "
          f"(counted {s.get('nav signature')})")
    ds = out.of("DISTANCE_SENSOR", t_start + 4.0, t_start + 9.0)
    check(len(ds) >= 100, f"signed navigation accepted: {len(ds)} DISTANCE_SENSOR in 5 s")
    everything = out.of("DISTANCE_SENSOR") + out.of("HEARTBEAT") + out.of("SLANT_HEALTH")
    check(len(everything) > 0 and all(m._signed for _, m in everything),
          f"every output frame is signed ({sum(1 for _, m in everything if m._signed)} of "
          f"{len(everything)})")
    check(out.bad == 0, f"pymavlink verified every signature with the key (bad: {out.bad})")

    # MAVLink 1 out: what MAVLink 1 can carry goes as MAVLink 1, the rest stays MAVLink 2.
    emu, slantd, relay, out = start_relay_setup(args, dialect, links="mavlink1 = true\n")
    t_start = time.monotonic()
    time.sleep(7.0)
    rc = stop_relay_setup(emu, slantd, relay, out)
    check(rc == 0, f"slantd (mavlink1) exits 0 on SIGTERM (got {rc})")
    check(len(out.of("DISTANCE_SENSOR", t_start + 4.0)) >= 60, "mavlink1: DISTANCE_SENSOR flowing")
    magic = {k: sorted(v) for k, v in out.magic.items()}
    check(magic.get("DISTANCE_SENSOR") == [0xFE] and magic.get("HEARTBEAT") == [0xFE],
          f"mavlink1: DISTANCE_SENSOR and HEARTBEAT as MAVLink 1 frames (first bytes {magic})")
    check(magic.get("OBSTACLE_DISTANCE") == [0xFD] and magic.get("SLANT_HEALTH") == [0xFD],
          "mavlink1: OBSTACLE_DISTANCE (id 330) and SLANT_HEALTH (id 4100x) stay MAVLink 2")
    check(out.bad == 0, f"pymavlink found no bad data on the output link ({out.bad})")


def main():
    if len(sys.argv) != 5:
        print(__doc__)
        return 2
    mode, bin_dir, dialect_dir, work = sys.argv[1:]
    os.makedirs(work, exist_ok=True)
    with tempfile.TemporaryDirectory(dir=work, prefix=f"{mode}-") as tmp:
        args = {"bin": bin_dir, "work": tmp}
        dialect = Dialect(dialect_dir)
        modes = {"height-gate": mode_height_gate, "nav-loss": mode_nav_loss, "tilt": mode_tilt,
                 "bad-input": mode_bad_input, "unplug": mode_unplug, "deadlines": mode_deadlines,
                 "slow-disk": mode_slow_disk, "links": mode_links, "noisy": mode_noisy}
        if mode not in modes:
            print(__doc__)
            return 2
        modes[mode](args, dialect)
    return exit_code()


if __name__ == "__main__":
    sys.exit(main())

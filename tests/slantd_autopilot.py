#!/usr/bin/env python3
"""slantd on the autopilot link ([links] autopilot), with pymavlink as the autopilot.

Run by ctest (tests/CMakeLists.txt, "# --- daemon"):
  slantd_autopilot.py MODE BIN_DIR DIALECT_DIR WORK_DIR
slant-emulator serves the scanner on a pty and sends its navigation to this script,
which plays the autopilot: it streams that navigation (restamped with its own boot
clock, which runs 200 ppm fast) only once slantd has asked for it with
MAV_CMD_SET_MESSAGE_INTERVAL, sends HEARTBEAT at 1 Hz, answers TIMESYNC, and parses
everything slantd sends back on the same link.
MODE:
  serial  a pty pair is the TELEM UART (serial:PTY:921600); the autopilot answers
          COMMAND_ACK (ArduPilot) and streams ATTITUDE_QUATERNION; the first request
          for LOCAL_POSITION_NED is lost (slantd asks again); after 7 s the
          UART is unplugged for 1.5 s (the pty goes away, a new one comes):
          slantd reopens it and the results flow again.
  udp     slantd binds udp:127.0.0.1:PORT, the autopilot sends from an ephemeral port
          and gets every result back there; it answers no command (streams just
          appear, PX4-like) and sends ATTITUDE; after 7 s it reboots (4 s of silence,
          a new boot clock, its streams forgotten): slantd asks for them again and
          its TIMESYNC finds the new boot time.
  pose-from  the closed loop without SITL: slant-emulator --pose-from udp:... casts its
          scans from the pose this script sends (ATTITUDE_QUATERNION + LOCAL_POSITION_NED
          at 50 Hz, hovering at 3 m, climbing to 5 m, hovering), slantd takes the same
          pose on its autopilot link: its heights follow the pose sent (3.00 m, then
          5.00 m), and the emulator asks for both streams.
Exit 0 = every check held.
"""
import math
import os
import re
import socket
import sys
import tempfile
import threading
import time
import tty

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), "tools", "pylib"))
from slant_ports import free_port  # noqa: E402
from slantd_peer import (SCENARIO_CLIMB, SCENARIO_LEVEL, REALTIME, Dialect, NavTruth, Proc, check,  # noqa: E402
                         exit_code, write)

DRIFT = 200e-6   # the autopilot's clock runs this much fast
RATE_HZ = 50.0   # [links] autopilot_rate_hz asked for


def quaternion(roll, pitch, yaw):
    cr, sr = math.cos(roll / 2), math.sin(roll / 2)
    cp, sp = math.cos(pitch / 2), math.sin(pitch / 2)
    cy, sy = math.cos(yaw / 2), math.sin(yaw / 2)
    return [cr * cp * cy + sr * sp * sy, sr * cp * cy - cr * sp * sy,
            cr * sp * cy + sr * cp * sy, cr * cp * sy - sr * sp * cy]


class Autopilot:
    """A MAVLink autopilot (1/1) on a pty master or a UDP socket."""

    def __init__(self, dialect, mode, ack, quaternion_attitude):
        self.d = dialect.m
        self.mode, self.ack, self.quat = mode, ack, quaternion_attitude
        self.mav = self.d.MAVLink(None, srcSystem=1, srcComponent=1)
        self.parser = self.d.MAVLink(None)
        self.parser.robust_parsing = True
        self.lock = threading.Lock()
        self.boot_t0 = time.monotonic() - 100.0  # booted 100 s ago
        self.streams = set()       # message ids asked for (and so streamed)
        self.requests = []         # (t, msgid, interval_us)
        self.received = []         # (t, msg) from slantd
        self.timesync_answers = 0
        self.silent = False        # unplugged or rebooting
        self.lost_one = False
        self.bad = 0
        self.truth = NavTruth()
        self.nav = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.nav.bind(("127.0.0.1", 0))
        self.nav.settimeout(0.1)
        self.nav_port = self.nav.getsockname()[1]
        self.master = None
        self.sock = None
        self.slantd_addr = None
        self.stop = False
        self.threads = [threading.Thread(target=self.run_nav, daemon=True),
                        threading.Thread(target=self.run_rx, daemon=True),
                        threading.Thread(target=self.run_heartbeat, daemon=True)]

    # --- the link
    def open_pty(self, link):
        master, slave = os.openpty()
        tty.setraw(slave)
        tty.setraw(master)
        if os.path.lexists(link):
            os.unlink(link)
        os.symlink(os.ttyname(slave), link)
        self.slave = slave  # kept open so the pty stays while slantd is away
        self.master = master

    def unplug(self):
        with self.lock:
            m, s = self.master, self.slave
            self.master = None
        os.close(m)
        os.close(s)

    def open_udp(self, target):
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind(("127.0.0.1", 0))  # an ephemeral port, as ArduPilot's udpclient
        self.sock.settimeout(0.1)
        self.slantd_addr = target

    def start(self):
        for t in self.threads:
            t.start()

    def send(self, msg):
        with self.lock:
            if self.silent:
                return
            data = msg.pack(self.mav)
            try:
                if self.master is not None:
                    os.write(self.master, data)
                elif self.sock is not None:
                    self.sock.sendto(data, self.slantd_addr)
            except OSError:
                pass

    def boot_ns(self, t=None):
        t = time.monotonic() if t is None else t
        return int((t - self.boot_t0) * (1.0 + DRIFT) * 1e9)

    # --- threads
    def run_heartbeat(self):
        while not self.stop:
            self.send(self.d.MAVLink_heartbeat_message(2, 3, 81, 0, 4, 3))  # quad, ArduPilot
            time.sleep(1.0)

    def run_nav(self):
        while not self.stop:
            try:
                data = self.nav.recv(65536)
            except socket.timeout:
                continue
            t = time.monotonic()
            ms = self.boot_ns(t) // 1_000_000 & 0xFFFFFFFF
            for m in self.parser.parse_buffer(data) or []:
                kind = m.get_type()
                if kind == "LOCAL_POSITION_NED":
                    self.truth.add(t, m.x, m.z)
                    if 32 in self.streams:
                        self.send(self.d.MAVLink_local_position_ned_message(
                            ms, m.x, m.y, m.z, m.vx, m.vy, m.vz))
                elif kind == "ATTITUDE":
                    if self.quat and 31 in self.streams:
                        self.send(self.d.MAVLink_attitude_quaternion_message(
                            ms, *quaternion(m.roll, m.pitch, m.yaw), m.rollspeed, m.pitchspeed,
                            m.yawspeed, [0, 0, 0, 0]))
                    elif not self.quat and (30 in self.streams or 31 in self.streams):
                        self.send(self.d.MAVLink_attitude_message(
                            ms, m.roll, m.pitch, m.yaw, m.rollspeed, m.pitchspeed, m.yawspeed))

    def read(self):
        if self.mode == "serial":
            with self.lock:
                master = self.master
            if master is None:
                time.sleep(0.05)
                return b""
            import select
            r, _, _ = select.select([master], [], [], 0.1)
            if not r:
                return b""
            try:
                return os.read(master, 4096)
            except OSError:
                return b""
        try:
            return self.sock.recv(65536)
        except socket.timeout:
            return b""

    def run_rx(self):
        rx = self.d.MAVLink(None)
        rx.robust_parsing = True
        while not self.stop:
            data = self.read()
            if not data:
                continue
            t = time.monotonic()
            for m in rx.parse_buffer(data) or []:
                kind = m.get_type()
                if kind == "BAD_DATA":
                    self.bad += 1
                    continue
                self.received.append((t, m))
                if self.silent:
                    continue
                if kind == "COMMAND_LONG" and m.command == 511:
                    msgid = int(m.param1)
                    self.requests.append((t, msgid, m.param2))
                    if self.ack and msgid == 32 and not self.lost_one:
                        self.lost_one = True  # the first position request is lost on the way
                        continue
                    self.streams.add(msgid)
                    if self.ack:
                        self.send(self.d.MAVLink_command_ack_message(511, 0))
                elif kind == "TIMESYNC" and m.tc1 == 0:
                    self.send(self.d.MAVLink_timesync_message(self.boot_ns(), m.ts1))
                    self.timesync_answers += 1

    def reboot(self, silence_s):
        with self.lock:
            self.silent = True
        time.sleep(silence_s)
        with self.lock:
            self.streams = set()
            self.boot_t0 = time.monotonic()
            self.silent = False

    def of(self, kind, t0=-1e18, t1=1e18):
        return [(t, m) for t, m in list(self.received) if m.get_type() == kind and t0 <= t <= t1]

    def close(self):
        self.stop = True
        for t in self.threads:
            t.join(2)


def summary(text):
    m = re.search(r"autopilot link: (\d+) frames in \((\d+) damaged\), (\d+) out, (\d+) not sent; "
                  r"(\d+) faults, (\d+) reopened; stream requests (\d+), acks (\d+), attitude as "
                  r"message (\d+), reboots (\d+); timesync (\d+) answers, offset ([-\d.]+) ms, "
                  r"spread ([\d.]+) ms, rtt ([\d.]+) ms, drift ([-\d.]+) ppm", text)
    if not m:
        return None
    keys = ["frames", "damaged", "out", "not_sent", "faults", "reopened", "requests", "acks",
            "attitude_msgid", "reboots", "answers", "offset_ms", "spread_ms", "rtt_ms", "drift_ppm"]
    return {k: float(v) for k, v in zip(keys, m.groups())}


def heights(ap, t0, t1, label):
    ds = ap.of("DISTANCE_SENSOR", t0, t1)
    rate = len(ds) / (t1 - t0)
    check(34.0 <= rate <= 44.0, f"{label}: DISTANCE_SENSOR back on the autopilot link at "
          f"{rate:.1f} Hz ({len(ds)} in {t1 - t0:.1f} s)")
    errors = []
    for _, m in ds:
        h = ap.truth.height(m.time_boot_ms / 1000.0)
        if h is not None:
            errors.append(abs(m.current_distance / 100.0 - h))
    if errors:
        check(max(errors) <= 0.10, f"{label}: heights within 0.10 m of the truth (worst "
              f"{max(errors):.3f} m over {len(errors)})")
    else:
        check(False, f"{label}: no height to compare")


def run(args, dialect, mode):
    bin_dir, work = args["bin"], args["work"]
    serial = mode == "serial"
    ap = Autopilot(dialect, mode, ack=serial, quaternion_attitude=serial)
    scenario = write(os.path.join(work, "flight.toml"), SCENARIO_CLIMB)
    utm = os.path.join(work, "utm")
    emu = Proc([os.path.join(bin_dir, "slant-emulator"), scenario, "--pty", utm,
                "--nav-udp", f"127.0.0.1:{ap.nav_port}"], "emulator")
    deadline = time.monotonic() + 10
    while not os.path.exists(utm) and time.monotonic() < deadline:
        time.sleep(0.02)
    if serial:
        telem = os.path.join(work, "telem")
        ap.open_pty(telem)
        spec = f"serial:{telem}:921600"
    else:
        port = free_port()
        spec = f"udp:127.0.0.1:{port}"
        ap.open_udp(("127.0.0.1", port))
    config = write(os.path.join(work, "slantd.toml"),
                   f'[scanner]\nserial = "{utm}"\n[links]\nautopilot = "{spec}"\n'
                   f'autopilot_rate_hz = {RATE_HZ}\nnav_sources = [[1, 1]]\n' + REALTIME)
    slantd = Proc([os.path.join(bin_dir, "slantd"), "--config", config, "--duration", "19"],
                  "slantd")
    check(slantd.wait_for(r"autopilot link", 10) is not None, "slantd names its autopilot link")
    t_start = time.monotonic()
    ap.start()
    time.sleep(7.0)
    t_fault = time.monotonic()
    if serial:
        ap.unplug()
        time.sleep(1.5)
        ap.open_pty(telem)
        t_back = time.monotonic()
    else:
        ap.reboot(4.0)
        t_back = time.monotonic()
    new_boot = ap.boot_t0
    time.sleep(max(0.0, t_start + 19.5 - time.monotonic()))
    rc = slantd.stop()
    t_end = time.monotonic()
    emu.stop()
    ap.close()
    text = slantd.text()
    check(rc == 0, f"slantd exits 0 (got {rc})")

    # Stream requests.
    first = [r for r in ap.requests if r[0] < t_fault]
    ids = sorted({r[1] for r in first})
    check(ids == [31, 32], f"SET_MESSAGE_INTERVAL asks for ATTITUDE_QUATERNION (31) and "
          f"LOCAL_POSITION_NED (32): {ids}")
    check(all(abs(r[2] - 1e6 / RATE_HZ) < 1 for r in ap.requests),
          f"at {RATE_HZ:.0f} Hz (interval {1e6 / RATE_HZ:.0f} us): {sorted({r[2] for r in ap.requests})}")
    per_id = {i: sum(1 for r in first if r[1] == i) for i in ids}
    if serial:
        check(per_id == {31: 1, 32: 2}, "serial: asked once each, the lost position request "
              f"again 1 s later, then no more: {per_id} before the fault")
    else:
        check(per_id == {31: 1, 32: 1}, f"udp: asked once each, then no more: {per_id} before "
              "the fault")
    heights(ap, t_start + 3.0, t_fault - 0.2, f"{mode}: before the fault")
    heights(ap, t_back + 3.0, t_start + 18.5, f"{mode}: after it")

    s = summary(text)
    check(s is not None, "slantd's summary has an autopilot link line")
    if not s:
        return
    print(s, flush=True)
    if serial:
        check(s["reboots"] == 0, f"serial: our own outage is not taken for a reboot of the "
              f"autopilot ({s['reboots']:.0f})")
        check(s["faults"] >= 1 and s["reopened"] >= 1,
              f"serial: the unplugged UART counted as a fault ({s['faults']:.0f}) and reopened "
              f"({s['reopened']:.0f})")
        check(s["acks"] >= 2, f"serial: the COMMAND_ACKs taken ({s['acks']:.0f})")
        check(s["attitude_msgid"] == 31, "serial: attitude as ATTITUDE_QUATERNION")
        check(re.search(r"autopilot link .* open again", text) is not None,
              "serial: slantd says the link is open again")
    else:
        check(s["reboots"] >= 1, f"udp: the autopilot's reboot seen ({s['reboots']:.0f})")
        again = sorted({r[1] for r in ap.requests if r[0] > t_back - 0.5})
        check(again == [31, 32], f"udp: after the reboot the streams asked for again: {again}")
        check(s["acks"] == 0, "udp: no ACK came and none was needed (streams arrived)")
        check(s["not_sent"] <= 400, f"udp: results go back to the autopilot's ephemeral port "
              f"({s['out']:.0f} sent, {s['not_sent']:.0f} not: only while it was silent)")
    # TIMESYNC: the offset is the host time of the autopilot's (last) boot.
    # (at the end, its clock 200 ppm fast: the offset has moved by 200 ppm of the time
    # since that boot)
    want_ms = (new_boot - DRIFT * (t_end - new_boot)) * 1e3
    check(abs(s["offset_ms"] - want_ms) <= 2.0,
          f"{mode}: TIMESYNC offset {s['offset_ms']:.3f} ms, truth {want_ms:.3f} ms "
          f"(error {s['offset_ms'] - want_ms:+.3f} ms, within 2 ms)")
    check(s["rtt_ms"] < 20.0 and s["spread_ms"] < 1.0,
          f"{mode}: round trip {s['rtt_ms']:.3f} ms (< 20), spread {s['spread_ms']:.3f} ms (< 1)")
    check(abs(-s["drift_ppm"] - DRIFT * 1e6) <= 60.0,
          f"{mode}: drift {s['drift_ppm']:.1f} ppm (the autopilot's clock {DRIFT * 1e6:.0f} ppm "
          "fast: the offset shrinks by as much)")
    check(ap.timesync_answers >= 8, f"{mode}: TIMESYNC asked and answered "
          f"{ap.timesync_answers} times")
    check(re.search(r"\| autopilot up, streams arriving, offset [-\d.]+ ms spread", text)
          is not None, f"{mode}: the status line shows the link, its streams and its time")
    check(ap.bad == 0, f"{mode}: pymavlink found no bad data coming back ({ap.bad})")


def run_pose_from(args, dialect):
    bin_dir, work = args["bin"], args["work"]
    d = dialect.m
    mav = d.MAVLink(None, srcSystem=1, srcComponent=1)

    emu_port, slantd_port = free_port(), free_port()
    to_emu = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    to_emu.bind(("127.0.0.1", 0))
    to_emu.settimeout(0.01)
    to_slantd = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    to_slantd.bind(("127.0.0.1", 0))
    to_slantd.settimeout(0.01)
    scenario = write(os.path.join(work, "world.toml"), SCENARIO_LEVEL)
    utm = os.path.join(work, "utm")
    emu = Proc([os.path.join(bin_dir, "slant-emulator"), scenario, "--pty", utm,
                "--pose-from", f"udp:127.0.0.1:{emu_port}"], "emulator")
    deadline = time.monotonic() + 10
    while not os.path.exists(utm) and time.monotonic() < deadline:
        time.sleep(0.02)
    config = write(os.path.join(work, "slantd.toml"),
                   f'[scanner]\nserial = "{utm}"\n[links]\n'
                   f'autopilot = "udp:127.0.0.1:{slantd_port}"\nnav_sources = [[1, 1]]\n' + REALTIME)
    slantd = Proc([os.path.join(bin_dir, "slantd"), "--config", config, "--duration", "16"],
                  "slantd")
    slantd.wait_for(r"autopilot link", 10)
    parser_emu, parser_slantd = d.MAVLink(None), d.MAVLink(None)
    asked_by_emu, received = set(), []
    t0 = time.monotonic()
    boot = t0 - 50.0

    def z_at(t):  # hover at 3 m for 6 s, climb 2 m in 2 s, hover at 5 m
        s_ = t - t0
        return -3.0 if s_ < 6.0 else (-5.0 if s_ > 8.0 else -3.0 - (s_ - 6.0))

    next_send = t0
    while time.monotonic() < t0 + 16.5:
        now = time.monotonic()
        if now >= next_send:
            next_send += 0.02
            if now - t0 < 0.03:
                to_emu.sendto(mav.heartbeat_encode(2, 3, 81, 0, 4).pack(mav), ("127.0.0.1", emu_port))
            ms = int((now - boot) * 1000)
            z = z_at(now)
            vz = -1.0 if 6.0 <= now - t0 <= 8.0 else 0.0
            frames = [mav.attitude_quaternion_encode(ms, 1.0, 0.0, 0.0, 0.0, 0, 0, 0, [0, 0, 0, 0]),
                      mav.local_position_ned_encode(ms, -40.0, 0.0, z, 0.0, 0.0, vz)]
            heartbeat = int(now - t0) != int(now - t0 - 0.02)
            if heartbeat:
                frames.append(mav.heartbeat_encode(2, 3, 81, 0, 4))
            for f in frames:
                data = f.pack(mav)
                to_slantd.sendto(data, ("127.0.0.1", slantd_port))
                # The emulator gets a stream once it has asked for it (its HEARTBEAT
                # tells it where the autopilot is).
                if f.get_msgId() in asked_by_emu or f.get_type() == "HEARTBEAT":
                    to_emu.sendto(data, ("127.0.0.1", emu_port))
        for sock, parser, sink in ((to_emu, parser_emu, None), (to_slantd, parser_slantd, received)):
            try:
                data = sock.recv(65536)
            except (socket.timeout, BlockingIOError):
                continue
            for m in parser.parse_buffer(data) or []:
                if sink is None:
                    if m.get_type() == "COMMAND_LONG" and m.command == 511:
                        asked_by_emu.add(int(m.param1))
                else:
                    sink.append((time.monotonic(), m))
                    if m.get_type() == "TIMESYNC" and m.tc1 == 0:
                        sock.sendto(mav.timesync_encode(int((time.monotonic() - boot) * 1e9),
                                                        m.ts1).pack(mav),
                                    ("127.0.0.1", slantd_port))
    rc = slantd.stop()
    emu.stop()
    check(rc == 0, f"slantd exits 0 (got {rc})")
    check(asked_by_emu == {31, 32}, "slant-emulator asks for ATTITUDE_QUATERNION and "
          f"LOCAL_POSITION_NED: {sorted(asked_by_emu)}")
    for label, a, b, want in (("hovering at 3 m", 3.0, 5.5, 3.0), ("hovering at 5 m", 10.0, 15.5, 5.0)):
        ds = [m.current_distance / 100.0 for t, m in received
              if m.get_type() == "DISTANCE_SENSOR" and t0 + a <= t <= t0 + b]
        check(len(ds) >= 30 * (b - a), f"pose-from: {label}: {len(ds)} DISTANCE_SENSOR in "
              f"{b - a:.1f} s")
        if ds:
            worst = max(abs(x - want) for x in ds)
            check(worst <= 0.10, f"pose-from: {label}: slantd's height from the emulator's scans "
                  f"cast from the pose sent, {min(ds):.2f}..{max(ds):.2f} m (within 0.10 m "
                  f"of {want:.2f})")


def main():
    if len(sys.argv) != 5:
        print(__doc__)
        return 2
    mode, bin_dir, dialect_dir, work = sys.argv[1:]
    if mode not in ("serial", "udp", "pose-from"):
        print(__doc__)
        return 2
    os.makedirs(work, exist_ok=True)
    with tempfile.TemporaryDirectory(dir=work, prefix=f"autopilot-{mode}-") as tmp:
        if mode == "pose-from":
            run_pose_from({"bin": bin_dir, "work": tmp}, Dialect(dialect_dir))
        else:
            run({"bin": bin_dir, "work": tmp}, Dialect(dialect_dir), mode)
    return exit_code()


if __name__ == "__main__":
    sys.exit(main())

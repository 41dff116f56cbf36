#!/usr/bin/env python3
"""MAVLink interoperability of slant::mavlink with pymavlink as the independent peer.

Run by ctest (tests/CMakeLists.txt) with the project venv's python:
  mavlink_interop.py nav-in   PEER DIALECT_DIR  pymavlink -> UDP -> C++ NavDecoder
  mavlink_interop.py signed   PEER DIALECT_DIR  same, MAVLink 2 signed by pymavlink
  mavlink_interop.py out      PEER DIALECT_DIR  C++ Sender -> UDP -> pymavlink parser
  mavlink_interop.py ids      DIALECT_XML PYMAVLINK_XML_DIR   slant's ids are unused
PEER is the test_mavlink_peer program; DIALECT_DIR holds slant_dialect.py that
mavgen generated from src/mavlink/slant.xml. Exit 0 = all checks held.
"""
import math
import os
import re
import socket
import struct
import subprocess
import sys

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from checks import FAILURES, check  # noqa: E402


def f32(value):
    """The value as the float32 that goes on the wire."""
    return struct.unpack("<f", struct.pack("<f", value))[0]


def quaternion_from_euler(roll, pitch, yaw):
    """ZYX: q = Rz(yaw) * Ry(pitch) * Rx(roll), as (w, x, y, z)."""
    cr, sr = math.cos(roll / 2), math.sin(roll / 2)
    cp, sp = math.cos(pitch / 2), math.sin(pitch / 2)
    cy, sy = math.cos(yaw / 2), math.sin(yaw / 2)
    return (cy * cp * cr + sy * sp * sr,
            cy * cp * sr - sy * sp * cr,
            cy * sp * cr + sy * cp * sr,
            sy * cp * cr - cy * sp * sr)


def same_rotation(q, r, tol=2e-7):
    dot = sum(a * b for a, b in zip(q, r))
    return abs(abs(dot) - 1.0) < tol


def load_dialect(directory):
    sys.path.insert(0, directory)
    import slant_dialect  # noqa: E402  (generated at build time)
    return slant_dialect


def run_receiver(peer, datagrams, key_hex=None):
    """Starts the C++ receiver; returns (process, port)."""
    args = [peer, "receive", str(len(datagrams))] + ([key_hex] if key_hex else [])
    proc = subprocess.Popen(args, stdout=subprocess.PIPE, text=True)
    first = proc.stdout.readline().split()
    if len(first) != 2 or first[0] != "port":
        proc.kill()
        raise SystemExit("peer did not report its port: %r" % first)
    port = int(first[1])
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    for data in datagrams:
        sock.sendto(data, ("127.0.0.1", port))
    out, _ = proc.communicate(timeout=30)
    check(proc.returncode == 0, "receiver exit code %d (not every datagram arrived?)" % proc.returncode)
    return out.splitlines()


def parse_receiver(lines):
    attitude, position, counters = [], [], {}
    for line in lines:
        words = line.split()
        if words[0] == "attitude":
            attitude.append((int(words[1]), int(words[2]), [float(w) for w in words[3:]]))
        elif words[0] == "position":
            position.append((int(words[1]), int(words[2]), [float(w) for w in words[3:]]))
        elif words[0] == "counters":
            counters = {k: int(v) for k, v in (w.split("=") for w in words[1:])}
    return attitude, position, counters


def nav_in(peer, dialect_dir):
    d = load_dialect(dialect_dir)
    ap = d.MAVLink(None, srcSystem=1, srcComponent=1)
    stranger = d.MAVLink(None, srcSystem=2, srcComponent=1)

    def pack(mav, msg, v1=False):
        data = msg.pack(mav, force_mavlink1=v1)
        mav.seq = (mav.seq + 1) % 256
        return data

    euler = [(0.1, -0.2, 1.5), (-0.3, 0.25, -2.75), (0.0, 0.0, 3.1)]
    positions = [(1.0, 2.0, -10.0, 0.5, 0.0, -0.25), (-120.5, 33.25, -4.5, 4.0, -3.0, 0.5)]
    quat = quaternion_from_euler(0.2, 0.1, -1.0)
    datagrams = []
    for i, (r, p, y) in enumerate(euler):  # ATTITUDE, the last one as MAVLink 1
        datagrams.append(pack(ap, ap.attitude_encode(1000 + 20 * i, r, p, y, 0.01, 0.02, -0.03), v1=(i == 2)))
    for i, pv in enumerate(positions):  # LOCAL_POSITION_NED, the second as MAVLink 1
        datagrams.append(pack(ap, ap.local_position_ned_encode(1010 + 20 * i, *pv), v1=(i == 1)))
    datagrams.append(pack(ap, ap.attitude_quaternion_encode(1100, *quat, 0.0, 0.0, 0.0, [0, 0, 0, 0])))
    # Two frames in one datagram.
    datagrams.append(pack(ap, ap.attitude_encode(1200, 0.05, 0.05, 0.05, 0, 0, 0)) +
                     pack(ap, ap.local_position_ned_encode(1200, 3.0, 4.0, -5.0, 0, 0, 0)))
    # Not used: a heartbeat (ignored), a stranger (wrong source), a NaN roll
    # (bad value), a flipped crc (bad crc), plain text (not mavlink).
    datagrams.append(pack(ap, ap.heartbeat_encode(2, 3, 0x59, 5, 3)))
    datagrams.append(pack(stranger, stranger.attitude_encode(1300, 0.1, 0.1, 0.1, 0, 0, 0)))
    datagrams.append(pack(ap, ap.attitude_encode(1400, float("nan"), 0.0, 0.0, 0, 0, 0)))
    bad = bytearray(pack(ap, ap.attitude_encode(1500, 0.1, 0.1, 0.1, 0, 0, 0)))
    bad[-1] ^= 0xFF
    datagrams.append(bytes(bad))
    datagrams.append(b"this is not mavlink")

    attitude, position, counters = parse_receiver(run_receiver(peer, datagrams))
    check(len(attitude) == 5, "5 attitude samples, got %d" % len(attitude))
    check(len(position) == 3, "3 position samples, got %d" % len(position))
    expected_q = [quaternion_from_euler(f32(r), f32(p), f32(y)) for r, p, y in euler]
    expected_q.append(tuple(f32(c) for c in quat))
    expected_q.append(quaternion_from_euler(f32(0.05), f32(0.05), f32(0.05)))
    for (t_ns, arrival_ns, q), want in zip(attitude, expected_q):
        check(same_rotation(q, want), "attitude %s == %s" % (q, want))
        check(t_ns <= arrival_ns, "t_ns %d not after arrival %d" % (t_ns, arrival_ns))
    expected_p = [tuple(f32(v) for v in pv) for pv in positions] + [(3.0, 4.0, -5.0, 0.0, 0.0, 0.0)]
    for (t_ns, arrival_ns, pv), want in zip(position, expected_p):
        check(all(abs(a - b) < 1e-6 * max(1.0, abs(b)) for a, b in zip(pv, want)),
              "position %s == %s" % (pv, want))
        check(t_ns <= arrival_ns, "t_ns %d not after arrival %d" % (t_ns, arrival_ns))
    # Samples of one autopilot clock keep its spacing: boot 1000 ms and 1040 ms.
    check(attitude[2][0] - attitude[0][0] <= 40_000_000, "attitude spacing follows time_boot_ms")
    want_counters = {"datagrams": len(datagrams), "attitude": 5, "position": 3, "ignored": 1,
                     "wrong_source": 1, "bad_value": 1, "bad_crc": 1, "not_mavlink": 1,
                     "signature": 0, "truncated_frame": 0, "unknown_message": 0}
    for key, value in want_counters.items():
        check(counters.get(key) == value, "counter %s = %s, want %d" % (key, counters.get(key), value))


def signed_in(peer, dialect_dir):
    d = load_dialect(dialect_dir)
    key = bytes((7 * i + 3) % 256 for i in range(32))
    ap = d.MAVLink(None, srcSystem=1, srcComponent=1)
    ap.signing.secret_key = key
    ap.signing.link_id = 1
    ap.signing.timestamp = 400_000_000_000  # 10 us units since 2015
    ap.signing.sign_outgoing = True
    plain = d.MAVLink(None, srcSystem=1, srcComponent=1)
    datagrams = []
    for i in range(3):
        msg = ap.attitude_encode(2000 + 20 * i, 0.1 * i, 0.0, 0.5, 0, 0, 0)
        datagrams.append(msg.pack(ap))
        ap.seq += 1
    check(all(g[2] & 0x01 for g in datagrams), "pymavlink frames carry the signed flag")
    datagrams.append(datagrams[0])  # a replay
    datagrams.append(plain.attitude_encode(2100, 0.1, 0.0, 0.5, 0, 0, 0).pack(plain))  # unsigned
    attitude, _, counters = parse_receiver(run_receiver(peer, datagrams, key.hex()))
    check(len(attitude) == 3, "3 signed attitude samples, got %d" % len(attitude))
    check(counters.get("signature") == 2, "replay and unsigned dropped for the signature: %s" % counters)
    for (_, _, q), i in zip(attitude, range(3)):
        check(same_rotation(q, quaternion_from_euler(f32(0.1 * i), 0.0, f32(0.5))), "signed attitude %d" % i)


def out(peer, dialect_dir):
    d = load_dialect(dialect_dir)
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    sock.bind(("127.0.0.1", 0))
    sock.settimeout(10.0)
    port = sock.getsockname()[1]
    result = subprocess.run([peer, "send", "127.0.0.1:%d" % port], capture_output=True, text=True, timeout=30)
    check(result.returncode == 0 and result.stdout.strip() == "sent 8", "sender: %r" % result.stdout)
    datagrams = []
    try:
        while len(datagrams) < 8:
            datagrams.append(sock.recvfrom(2048)[0])
    except socket.timeout:
        pass
    check(len(datagrams) == 8, "8 datagrams from the C++ sender, got %d" % len(datagrams))

    parser = d.MAVLink(None)
    parser.robust_parsing = False  # a bad crc raises
    messages = []
    for data in datagrams:
        got = parser.parse_buffer(data) or []
        check(len(got) == 1, "one message per datagram")
        messages.extend(got)
    if len(messages) != 8:
        return
    # Each frame exactly as pymavlink itself packs the same message.
    ref = d.MAVLink(None, srcSystem=1, srcComponent=191)
    ref.seq = 3
    for data, msg in zip(datagrams, messages):
        check(msg.get_srcSystem() == 1 and msg.get_srcComponent() == 191, "source 1/191")
        check(msg.get_seq() == ref.seq, "seq %d, want %d" % (msg.get_seq(), ref.seq))
        values = [getattr(msg, name) for name in msg.get_fieldnames()]
        values = [v.encode("ascii") if isinstance(v, str) else v for v in values]  # char arrays
        same = type(msg)(*values).pack(ref)
        check(same == data, "%s bytes match pymavlink's packing:\n %s\n %s" % (msg.get_type(), data.hex(" "), same.hex(" ")))
        ref.seq = (ref.seq + 1) % 256

    spec_vector = bytes.fromhex("fd 0e 00 00 03 01 bf 84 00 00 40 e2 01 00 0a 00 b8 0b d2 04 00 00 19 ff a9 af")
    check(datagrams[0] == spec_vector, "DISTANCE_SENSOR equals the spec vector")
    ds, ds2, gate, box, health, hb, od, text = messages
    check(ds.get_type() == "DISTANCE_SENSOR" and ds.current_distance == 1234 and ds.min_distance == 10
          and ds.max_distance == 3000 and ds.orientation == 25 and ds.covariance == 255 and ds.type == 0,
          "DISTANCE_SENSOR fields %s" % ds)
    check(ds2.current_distance == 250 and ds2.horizontal_fov == 0.5 and ds2.vertical_fov == 0.25
          and ds2.signal_quality == 80, "DISTANCE_SENSOR extensions %s" % ds2)
    check(gate.get_type() == "SLANT_GATE" and gate.get_msgId() == 41001, "SLANT_GATE id")
    check(gate.time_usec == 1234567890123 and gate.id == 7 and gate.state == d.SLANT_GATE_STATE_CONFIRMED
          and (gate.left_n, gate.left_e, gate.left_d) == (20.5, -3.0, 0.25)
          and (gate.right_n, gate.right_e, gate.right_d) == (20.5, 3.0, 0.25)
          and (gate.center_n, gate.center_e, gate.center_d) == (20.5, 0.0, -3.0)
          and (gate.normal_n, gate.normal_e) == (1.0, 0.0) and gate.width == 6.0 and gate.hits == 64
          and gate.confidence == 0.75 and (gate.waypoint_n, gate.waypoint_e, gate.waypoint_d) == (20.5, 0.0, -3.0)
          and gate.approach_yaw == 0.125, "SLANT_GATE fields %s" % gate)
    check(box.get_type() == "SLANT_OBSTACLE_BOX" and box.id == 11 and box.count == 2
          and (box.min_n, box.min_e, box.min_d, box.max_n, box.max_e, box.max_d) == (20.0, -3.5, -6.0, 21.0, -2.5, -0.5)
          and (box.centroid_n, box.centroid_e, box.centroid_d) == (20.5, -3.0, -3.0) and box.hits == 33
          and box.flags == d.SLANT_BOX_FLAGS_GATE_PILLAR, "SLANT_OBSTACLE_BOX fields %s" % box)
    check(health.get_type() == "SLANT_HEALTH" and health.cycle_time_last == 2100 and health.cycle_time_worst == 8800
          and health.deadline_misses == 1 and health.scans_processed == 400 and health.scans_dropped == 2
          and health.nav_age == 15 and health.boxes == 2 and health.scanner_state == d.SLANT_SCANNER_STATE_STREAMING
          and health.flags == 7 and health.height == 3.5, "SLANT_HEALTH fields %s" % health)
    check(hb.get_type() == "HEARTBEAT" and hb.type == d.MAV_TYPE_ONBOARD_CONTROLLER
          and hb.autopilot == d.MAV_AUTOPILOT_INVALID and hb.system_status == d.MAV_STATE_ACTIVE
          and hb.mavlink_version == 3, "HEARTBEAT fields %s" % hb)
    check(od.get_type() == "OBSTACLE_DISTANCE" and od.distances[30] == 530 and od.distances[41] == 541
          and od.distances[0] == 65535 and od.increment == 5 and od.angle_offset == -90.0
          and od.frame == d.MAV_FRAME_BODY_FRD, "OBSTACLE_DISTANCE fields %s" % od)
    check(text.get_type() == "STATUSTEXT" and text.text == "slant: gate confirmed" and text.severity == 6,
          "STATUSTEXT fields %s" % text)


def ids(dialect_xml, xml_dir):
    pattern = re.compile(r'<message id="(\d+)"\s+name="([A-Z0-9_]+)"')
    ours = dict(pattern.findall(open(dialect_xml).read()))
    check(len(ours) == 3, "the slant dialect defines 3 messages: %s" % ours)
    for name in sorted(os.listdir(xml_dir)):
        if not name.endswith(".xml"):
            continue
        theirs = dict(pattern.findall(open(os.path.join(xml_dir, name)).read()))
        for msg_id in ours:
            check(msg_id not in theirs, "id %s of %s is also %s in %s" % (msg_id, ours[msg_id], theirs.get(msg_id), name))
    print("slant ids %s unused in %s" % (sorted(ours), xml_dir))


def main():
    if len(sys.argv) != 4 or sys.argv[1] not in ("nav-in", "signed", "out", "ids"):
        print(__doc__)
        return 2
    {"nav-in": nav_in, "signed": signed_in, "out": out, "ids": ids}[sys.argv[1]](sys.argv[2], sys.argv[3])
    print("%s: %s" % (sys.argv[1], "FAILED %d checks" % len(FAILURES) if FAILURES else "ok"))
    return 1 if FAILURES else 0


if __name__ == "__main__":
    sys.exit(main())

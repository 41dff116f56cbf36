#!/usr/bin/env python3
"""slant-import BAG --out LOG.slog [--scan-topic T] [--imu-topic T | --pose-topic T |
--odom-topic T | --static-pose N,E,D,ROLL,PITCH,YAW] [--mount KAPPA_DEG[,ROLL_DEG]]
[--lever-arm X,Y,Z] [--upside-down]

Reads a ROS 1 bag, a ROS 2 bag (directory) or an MCAP file with rosbags and
writes a .slog recording: the scanner channel as the SCIP 2.0 bytes a UTM-30LX
would have sent (re-encoded ranges), the navigation channel as MAVLink
ATTITUDE + LOCAL_POSITION_NED datagrams. ROS is ENU / FLU; the recording is
NED / FRD: the conversion is made here, once. See tools/import/README.md.
"""
import argparse
import math
import os
import sys

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import slog_scip as scip  # noqa: E402

PROG = "slant-import"
STEP_ANGLE = 2.0 * math.pi / scip.STEPS_PER_TURN
NAV_STATIC_RATE_HZ = 50.0
NAV_MARGIN_NS = 200_000_000  # navigation before the first and after the last scan
TRANSFER_DELAY_NS = 1_000_000  # the onboard chain's default [scanner] transfer_delay_ms
SCAN_TYPES = ("sensor_msgs/msg/LaserScan",)
NAV_TYPES = {"imu": "sensor_msgs/msg/Imu", "pose": "geometry_msgs/msg/PoseStamped",
             "odom": "nav_msgs/msg/Odometry"}


class Failure(Exception):
    """A failure explained in one line (exit 1)."""


# ---------------------------------------------------------------- frames
def quat_to_matrix(w, x, y, z):
    n = math.sqrt(w * w + x * x + y * y + z * z)
    if not n or not math.isfinite(n):
        raise ValueError("not a rotation")
    w, x, y, z = w / n, x / n, y / n, z / n
    return ((1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)),
            (2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)),
            (2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)))


def matmul(a, b):
    return tuple(tuple(sum(a[i][k] * b[k][j] for k in range(3)) for j in range(3)) for i in range(3))


def matvec(a, v):
    return tuple(sum(a[i][k] * v[k] for k in range(3)) for i in range(3))


ENU_TO_NED = ((0.0, 1.0, 0.0), (1.0, 0.0, 0.0), (0.0, 0.0, -1.0))
FLU_TO_FRD = ((1.0, 0.0, 0.0), (0.0, -1.0, 0.0), (0.0, 0.0, -1.0))  # its own inverse


def ned_frd_from_enu_flu(q_wxyz):
    """R_ned_frd from a ROS orientation (FLU body in ENU)."""
    return matmul(matmul(ENU_TO_NED, quat_to_matrix(*q_wxyz)), FLU_TO_FRD)


def euler_zyx(r):
    """(roll, pitch, yaw) of R_ned_frd."""
    pitch = -math.asin(max(-1.0, min(1.0, r[2][0])))
    return math.atan2(r[2][1], r[2][2]), pitch, math.atan2(r[1][0], r[0][0])


def matrix_from_euler(roll, pitch, yaw):
    cr, sr, cp, sp, cy, sy = (math.cos(roll), math.sin(roll), math.cos(pitch), math.sin(pitch),
                              math.cos(yaw), math.sin(yaw))
    return ((cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr),
            (sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr),
            (-sp, cp * sr, cp * cr))


# ---------------------------------------------------------------- arguments
def floats(text, n_min, n_max, what):
    try:
        values = [float(v) for v in text.split(",")]
    except ValueError:
        raise argparse.ArgumentTypeError("%s: %r is not a list of numbers" % (what, text))
    if not n_min <= len(values) <= n_max or not all(math.isfinite(v) for v in values):
        raise argparse.ArgumentTypeError("%s: %r needs %s finite numbers" % (
            what, text, n_min if n_min == n_max else "%d to %d" % (n_min, n_max)))
    return values


def parse_args(argv):
    ap = argparse.ArgumentParser(
        prog=PROG, description="Converts a ROS 1 bag, ROS 2 bag or MCAP file (sensor_msgs/LaserScan and the "
        "vehicle's navigation) into a .slog recording for slant-replay, slant-calibrate and slant-export.")
    ap.add_argument("bag", metavar="BAG", help="ROS 1 .bag, ROS 2 bag directory, or .mcap file")
    ap.add_argument("--out", required=True, metavar="LOG.slog", help="recording to write")
    ap.add_argument("--scan-topic", metavar="T", help="sensor_msgs/LaserScan topic (default: the only one)")
    nav = ap.add_mutually_exclusive_group()
    nav.add_argument("--imu-topic", metavar="T", help="sensor_msgs/Imu: attitude (position from --static-pose "
                     "or 0)")
    nav.add_argument("--pose-topic", metavar="T", help="geometry_msgs/PoseStamped: attitude and position")
    nav.add_argument("--odom-topic", metavar="T", help="nav_msgs/Odometry: attitude, position and velocity")
    ap.add_argument("--static-pose", metavar="N,E,D,ROLL,PITCH,YAW",
                    type=lambda t: floats(t, 6, 6, "--static-pose"),
                    help="a fixed pose (metres, degrees, NED/FRD) for a bag without navigation (bench, mast, "
                    "trolley); with --imu-topic, its N,E,D is the position")
    ap.add_argument("--mount", metavar="KAPPA_DEG[,ROLL_DEG]", type=lambda t: floats(t, 1, 2, "--mount"),
                    default=[12.0], help="downward tilt of the centre ray from body x, and the scan plane's roll "
                    "(default 12,0)")
    ap.add_argument("--lever-arm", metavar="X,Y,Z", type=lambda t: floats(t, 3, 3, "--lever-arm"),
                    default=[0.0, 0.0, 0.0], help="scanner origin in the body frame, FRD, metres")
    ap.add_argument("--upside-down", action="store_true", help="the scanner is mounted upside down")
    args = ap.parse_args(argv)
    if args.static_pose and (args.pose_topic or args.odom_topic):
        ap.error("--static-pose stands in for the navigation: not with --pose-topic or --odom-topic")
    return args


# ---------------------------------------------------------------- reading
def open_reader(path):
    from pathlib import Path
    from rosbags.highlevel import AnyReader
    from rosbags.typesys import Stores, get_typestore
    p = Path(path)
    if not p.exists():
        raise Failure("%s: no such bag" % path)
    if p.is_dir() and not (p / "metadata.yaml").exists():
        raise Failure("%s: a directory without metadata.yaml: not a ROS 2 bag" % path)
    store = get_typestore(Stores.ROS1_NOETIC if p.suffix == ".bag" else Stores.ROS2_HUMBLE)
    try:
        reader = AnyReader([p], default_typestore=store)
        reader.open()
        reader.how = "rosbags"
        return reader
    except Exception as e:
        if "Profile is not ros2" in str(e):
            raise Failure("%s: an MCAP file, but not of ROS 2 messages (its profile is not ros2)" % path)
        if p.suffix != ".bag" or not p.is_file():
            raise
        why = describe_plain(e)
    # An old ROS 1 bag (roslib/Header, index records that do not add up): record by record.
    import ros1_scan
    try:
        reader = ros1_scan.Ros1ScanReader(str(p))
    except ros1_scan.BagError as e:
        raise Failure("%s (rosbags: %s)" % (e, why))
    except Exception as e:
        raise Failure("%s: cannot read it: %s (rosbags: %s)" % (path, describe_plain(e), why))
    reader.how = "record by record, without its index (rosbags: %s)" % why
    if reader.truncated is not None:
        reader.how += "; the file is cut at byte %d: its complete chunks before that" % reader.truncated
    return reader


def normalise(msgtype):
    """'sensor_msgs/LaserScan' and 'sensor_msgs/msg/LaserScan' alike."""
    parts = msgtype.split("/")
    return "%s/msg/%s" % (parts[0], parts[-1]) if len(parts) >= 2 else msgtype


def pick_connection(reader, topic, types, what, option):
    conns = [c for c in reader.connections if normalise(c.msgtype) in types]
    if topic:
        named = [c for c in reader.connections if c.topic == topic]
        if not named:
            raise Failure("%s: no topic %s in the bag (%s topics: %s)" % (
                reader.paths[0], topic, what, ", ".join(sorted({c.topic for c in conns})) or "none"))
        bad = [c for c in named if normalise(c.msgtype) not in types]
        if bad:
            raise Failure("%s: topic %s is %s, not %s" % (reader.paths[0], topic, bad[0].msgtype, " or ".join(types)))
        return named
    topics = sorted({c.topic for c in conns})
    if not topics:
        return []
    if len(topics) > 1:
        raise Failure("%s: %d %s topics (%s): choose one with %s" % (
            reader.paths[0], len(topics), what, ", ".join(topics), option))
    return [c for c in conns if c.topic == topics[0]]


def stamp_ns(msg, fallback_ns):
    header = getattr(msg, "header", None)
    if header is not None:
        s = header.stamp
        t = int(s.sec) * 1_000_000_000 + int(s.nanosec)
        if t > 0:
            return t
    return fallback_ns


class ScanMapper:
    """Maps a LaserScan's rays onto the UTM-30LX's 1081 steps, nearest step, the
    steps no ray falls on marked no return; refuses a geometry that does not fit."""

    def __init__(self, topic):
        self.topic = topic
        self.geometry = None
        self.steps = None
        self.exact = True

    def map(self, msg):
        n = len(msg.ranges)
        geometry = (n, float(msg.angle_min), float(msg.angle_increment))
        if geometry != self.geometry:
            self._setup(*geometry)
        out = [scip.NO_OBJECT] * scip.STEPS
        lo, hi = float(msg.range_min), float(msg.range_max)
        for i, step in enumerate(self.steps):
            r = float(msg.ranges[i])
            if math.isfinite(r) and r >= lo and (hi <= 0 or r <= hi):
                mm = int(round(r * 1000.0))
                if scip.DMIN_MM <= mm < (1 << 18):
                    out[step] = mm
        return out, self.first_ray_step

    def _setup(self, n, angle_min, inc):
        if n == 0 or not math.isfinite(angle_min) or not math.isfinite(inc) or (n > 1 and inc == 0):
            raise Failure("%s: a LaserScan with %d rays from %g rad by %g rad: no scan geometry" % (
                self.topic, n, angle_min, inc))
        steps = [int(round(scip.FRONT_STEP + (angle_min + i * inc) / STEP_ANGLE)) for i in range(n)]
        outside = [s for s in steps if s < 0 or s >= scip.STEPS]
        if outside:
            span = math.degrees(abs(inc) * (n - 1))
            raise Failure("%s: the scanner's %d rays span %.1f deg from %.1f deg; the UTM-30LX sees -135..+135 deg "
                          "(steps 0..1080): %d rays fall outside" % (
                              self.topic, n, span, math.degrees(angle_min), len(outside)))
        if len(set(steps)) != len(steps):
            raise Failure("%s: %d rays %.4f deg apart are finer than the UTM-30LX's 0.25 deg steps: several rays "
                          "would share a step" % (self.topic, n, math.degrees(abs(inc))))
        residual = max(abs(scip.FRONT_STEP + (angle_min + i * inc) / STEP_ANGLE - steps[i]) for i in range(n))
        exact = sorted(steps) == list(range(scip.STEPS)) and residual < 0.01
        self.exact = exact if self.geometry is None else self.exact and exact
        self.geometry = (n, angle_min, inc)
        self.steps = steps
        self.first_ray_step = steps[0]
        self.n_rays = n


def read_scans(reader, conns):
    mapper = ScanMapper(conns[0].topic)
    scans = []
    geometries = set()
    for conn, t_bag, raw in reader.messages(connections=conns):
        msg = reader.deserialize(raw, conn.msgtype)
        ranges, first_step = mapper.map(msg)
        geometries.add(mapper.geometry)
        # The stamp of a LaserScan is the time of its first ray (ROS); step 0 came
        # first_step steps before it.
        t0 = stamp_ns(msg, t_bag) - first_step * scip.STEP_PERIOD_NS
        scans.append((t0, ranges))
    scans.sort(key=lambda s: s[0])
    return scans, mapper, geometries


def read_nav(reader, conns, kind):
    """[(t_ns, R_ned_frd or None, p_ned or None, v_ned or None)] in time order."""
    samples = []
    for conn, t_bag, raw in reader.messages(connections=conns):
        msg = reader.deserialize(raw, conn.msgtype)
        t = stamp_ns(msg, t_bag)
        if kind == "imu":
            if len(msg.orientation_covariance) and msg.orientation_covariance[0] == -1:
                continue  # REP 145: this Imu gives no orientation
            q = msg.orientation
            pose_p, twist = None, None
        elif kind == "pose":
            q, pose_p, twist = msg.pose.orientation, msg.pose.position, None
        else:
            q, pose_p, twist = msg.pose.pose.orientation, msg.pose.pose.position, msg.twist.twist.linear
        try:
            r = ned_frd_from_enu_flu((q.w, q.x, q.y, q.z))
        except ValueError:
            continue  # an Imu without orientation (all zero): no attitude in this message
        p = None if pose_p is None else matvec(ENU_TO_NED, (pose_p.x, pose_p.y, pose_p.z))
        v = None
        if twist is not None:  # Odometry's twist is in the child (body, FLU) frame
            v = matvec(r, matvec(FLU_TO_FRD, (twist.x, twist.y, twist.z)))
        samples.append((t, r, p, v))
    samples.sort(key=lambda s: s[0])
    if kind == "pose":  # velocity from the positions, for the navigation's prediction
        out = []
        for i, (t, r, p, _) in enumerate(samples):
            a, b = samples[max(i - 1, 0)], samples[min(i + 1, len(samples) - 1)]
            dt = (b[0] - a[0]) * 1e-9
            v = tuple((b[2][k] - a[2][k]) / dt for k in range(3)) if dt > 0 else (0.0, 0.0, 0.0)
            out.append((t, r, p, v))
        samples = out
    return samples


# ---------------------------------------------------------------- writing
def mavlink_encoder():
    os.environ.setdefault("MAVLINK20", "1")
    from pymavlink.dialects.v20 import common
    return common, common.MAVLink(None, srcSystem=1, srcComponent=1)


def write_recording(out, meta, scans, nav, origin_ns):
    common, mav = mavlink_encoder()
    records = []  # (t_ns, order, channel, payload)
    t_start = min(scans[0][0], nav[0][0]) - origin_ns if nav else scans[0][0] - origin_ns
    # Start-up exchange, as the driver has it, just before the first record.
    t = t_start - 100_000_000
    for k, (command, reply) in enumerate(scip.startup_exchange(0)):
        records.append((t + k * 10_000_000, 0, scip.CH_SCANNER_TX, (command + "\n").encode()))
        records.append((t + k * 10_000_000 + 1_000_000, 0, scip.CH_SCANNER_RX, reply.encode()))
    for t0, ranges in scans:
        t_rel = t0 - origin_ns
        t_arrival = t_rel + scip.STEPS * scip.STEP_PERIOD_NS + TRANSFER_DELAY_NS
        sensor_ms = (t_rel // 1_000_000) & 0xFFFFFF
        records.append((t_arrival, 1, scip.CH_SCANNER_RX, scip.md_scan_reply(ranges, sensor_ms)))
    boot_origin = t_start - 1_000_000_000  # the autopilot booted a second before the first record
    for t_ns, r, p, v in nav:
        t_rel = t_ns - origin_ns
        boot_ms = int(round((t_rel - boot_origin) / 1e6))
        arrival = boot_origin + boot_ms * 1_000_000
        roll, pitch, yaw = euler_zyx(r)
        frames = common.MAVLink_attitude_message(boot_ms, roll, pitch, yaw, 0.0, 0.0, 0.0).pack(mav)
        frames += common.MAVLink_local_position_ned_message(boot_ms, *p, *v).pack(mav)
        records.append((arrival, 2, scip.CH_NAV_RX, frames))
    records.sort(key=lambda rec: (rec[0], rec[1]))
    writer = scip.SlogWriter(out, meta)
    try:
        for t_ns, _, channel, payload in records:
            writer.append(channel, t_ns, payload)
    finally:
        writer.close()
    return writer.records


def toml_str(s):
    return '"' + s.replace("\\", "\\\\").replace('"', '\\"') + '"'


def meta_text(args, scan_topic, nav_desc, mapper, geometries, how):
    kappa = args.mount[0]
    roll = args.mount[1] if len(args.mount) > 1 else 0.0
    lines = ["[sensor]", 'model = "UTM-30LX"', "imported = true",
             "ranges = %s" % toml_str("re-encoded from sensor_msgs/LaserScan (metres to mm, NaN/inf/out of "
                                      "range_min..range_max as 1: no object)"), "",
             "[mount]", "kappa_deg = %r" % float(kappa), "roll_deg = %r" % float(roll),
             "lever_arm_m = [%r, %r, %r]" % tuple(float(v) for v in args.lever_arm),
             "upside_down = %s" % ("true" if args.upside_down else "false"), "",
             "[import]", "source = %s" % toml_str(os.path.abspath(args.bag)),
             "scan_topic = %s" % toml_str(scan_topic), "navigation = %s" % toml_str(nav_desc),
             'frames = "ROS ENU/FLU converted to NED/FRD"', "read = %s" % toml_str(how)]
    exact = mapper.exact and len(geometries) == 1
    lines.append("scan_geometry = %s" % toml_str(
        "UTM-30LX steps as they are" if exact else
        "another scanner: %s mapped onto the nearest of the 1081 steps, the other steps no return" % "; ".join(
            "%d rays from %.3f deg by %.4f deg" % (n, math.degrees(a), math.degrees(i))
            for n, a, i in sorted(geometries))))
    lines.append("geometry_mapped = %s" % ("false" if exact else "true"))
    lines += ["", "[software]", 'writer = "slant-import"', 'clock = "bag time, ns, from the first record"', ""]
    return "\n".join(lines)


def run(args):
    reader = open_reader(args.bag)
    try:
        scan_conns = pick_connection(reader, args.scan_topic, SCAN_TYPES, "sensor_msgs/LaserScan", "--scan-topic")
        if not scan_conns:
            raise Failure("%s: no sensor_msgs/LaserScan topic in the bag" % args.bag)
        scan_topic = scan_conns[0].topic
        kind = "imu" if args.imu_topic else "pose" if args.pose_topic else "odom" if args.odom_topic else None
        nav_conns = []
        if kind:
            topic = args.imu_topic or args.pose_topic or args.odom_topic
            nav_conns = pick_connection(reader, topic, (NAV_TYPES[kind],), NAV_TYPES[kind], "--%s-topic" % kind)
        elif not args.static_pose:
            found = {k: sorted({c.topic for c in reader.connections if normalise(c.msgtype) == t})
                     for k, t in NAV_TYPES.items()}
            have = ["--%s-topic %s" % (k, ts[0]) for k, ts in found.items() if ts]
            raise Failure("%s: no attitude given: %s" % (
                args.bag, "choose " + " or ".join(have) if have else
                "the bag has no sensor_msgs/Imu, geometry_msgs/PoseStamped or nav_msgs/Odometry; give "
                "--static-pose N,E,D,ROLL,PITCH,YAW for a scanner that did not move"))
        if hasattr(reader, "check_types"):
            reader.check_types(scan_conns + nav_conns)
        scans, mapper, geometries = read_scans(reader, scan_conns)
        if not scans:
            raise Failure("%s: topic %s has no messages" % (args.bag, scan_topic))
        nav = []
        if kind:
            nav = read_nav(reader, nav_conns, kind)
            if not nav:
                raise Failure("%s: topic %s has no attitude (no message with an orientation)" % (
                    args.bag, nav_conns[0].topic))
    except Exception as e:
        import ros1_scan
        if isinstance(e, ros1_scan.BagError):
            raise Failure(str(e))
        raise
    finally:
        reader.close()
    how = reader.how
    if kind == "imu":
        p = tuple(args.static_pose[:3]) if args.static_pose else (0.0, 0.0, 0.0)
        nav = [(t, r, p, (0.0, 0.0, 0.0)) for t, r, _, _ in nav]
        nav_desc = "sensor_msgs/Imu %s (attitude), position %s" % (
            nav_conns[0].topic, "from --static-pose" if args.static_pose else "fixed at 0")
    elif kind:
        nav_desc = "%s %s" % (NAV_TYPES[kind], nav_conns[0].topic)
    else:
        n, e, d, roll, pitch, yaw = args.static_pose
        r = matrix_from_euler(*(math.radians(a) for a in (roll, pitch, yaw)))
        period = int(1e9 / NAV_STATIC_RATE_HZ)
        t, t_end = scans[0][0] - NAV_MARGIN_NS, scans[-1][0] + NAV_MARGIN_NS
        nav = []
        while t <= t_end:
            nav.append((t, r, (n, e, d), (0.0, 0.0, 0.0)))
            t += period
        nav_desc = "static pose %s (N,E,D m, roll,pitch,yaw deg)" % ",".join("%g" % v for v in args.static_pose)
    origin = min(scans[0][0], nav[0][0])
    meta = meta_text(args, scan_topic, nav_desc, mapper, geometries, how)
    write_recording(args.out, meta, scans, nav, origin)
    return len(scans), len(nav), mapper, geometries, nav_desc, how


def main(argv=None):
    args = parse_args(argv)
    try:
        out_dir = os.path.dirname(os.path.abspath(args.out))
        if not os.path.isdir(out_dir):
            raise Failure("%s: directory %s does not exist" % (args.out, out_dir))
        n_scans, n_nav, mapper, geometries, nav_desc, how = run(args)
    except Failure as e:
        print("%s: %s" % (PROG, e), file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        return 130
    except Exception as e:  # rosbags and the bag itself: one line, never a traceback
        print("%s: %s: %s" % (PROG, args.bag, describe(e)), file=sys.stderr)
        return 1
    mapped = "" if mapper.exact and len(geometries) == 1 else " (another scanner's rays mapped onto the nearest steps)"
    read = "" if how == "rosbags" else "; read %s" % how
    print("%s: %d scans%s, %d navigation samples (%s) -> %s%s" % (PROG, n_scans, mapped, n_nav, nav_desc, args.out,
                                                                read))
    return 0


def describe_plain(e):
    text = " ".join(str(e).split())
    return text or type(e).__name__


def describe(e):
    return "cannot read it: %s" % describe_plain(e)


if __name__ == "__main__":
    sys.exit(main())

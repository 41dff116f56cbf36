"""slant-import end to end: bags written here with rosbags (ROS 1, ROS 2, MCAP),
each attitude source, a flight over flat ground at known heights; converted,
replayed by the real slant-replay, heights against the truth; another scanner's
geometry, a static pose, the errors, and old ROS 1 bags.

Run by ctest with the project venv's Python; SLANT_BINARY_DIR names the build."""
import csv
import math
import os
import struct
import subprocess
import sys
import tempfile
import unittest
import zlib
from pathlib import Path

import numpy as np
from rosbags.typesys import Stores, get_typestore

BIN = os.path.join(os.environ["SLANT_BINARY_DIR"], "bin")
T0_NS = 1_700_000_000_000_000_000  # bag stamps are wall-clock times
SCAN_HZ, NAV_HZ, SECONDS = 40, 100, 6.0
KAPPA_DEG = 12.0
STEP = math.radians(0.25)


def run(*args, check=True):
    proc = subprocess.run([str(a) for a in args], capture_output=True, text=True, timeout=300)
    if check and proc.returncode != 0:
        raise AssertionError(f"{args} exited {proc.returncode}: {proc.stderr}")
    return proc


CLIMB = {"imu": 0.0}  # an Imu has no position: its flights keep their height


def truth(t, nav=None, profile="flight"):
    """The flight in NED/FRD: north at 2 m/s, climbing from 2.0 m at 0.1 m/s (level
    for an Imu), pitched 3 deg nose down, rolled 2 deg right, heading 10 deg east of north.
    The "calib" profile sways 4 deg in pitch and roll and steps between 1.5 and 4.5 m,
    what makes the mount observable to slant-calibrate."""
    if profile == "calib":
        h = 1.5 + 3.0 * (0.5 - 0.5 * math.cos(2 * math.pi * t / 8.0))
        sway = math.radians(4.0)
        return ((3.0 * t, 0.0, -h), (sway * math.sin(2 * math.pi * t / 4.0 + 1.0),
                                     sway * math.sin(2 * math.pi * t / 4.0), 0.0))
    climb = CLIMB.get(nav, 0.1)
    return (2.0 * t, 0.3, -(2.0 + climb * t)), (math.radians(2.0), math.radians(-3.0), math.radians(10.0))


def r_ned_frd(roll, pitch, yaw):
    cr, sr, cp, sp, cy, sy = map(lambda f: f, (math.cos(roll), math.sin(roll), math.cos(pitch),
                                               math.sin(pitch), math.cos(yaw), math.sin(yaw)))
    return np.array([[cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
                     [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
                     [-sp, cp * sr, cp * cr]])


def ranges_at(t, angles, nav, profile):
    """Ranges [m] to flat ground at d = 0 for rays at scan angles (the UTM-30LX mount:
    the ray at angle a along (cos a cos k, -sin a, cos a sin k) in FRD)."""
    p, att = truth(t, nav, profile)
    r = r_ned_frd(*att)
    k = math.radians(KAPPA_DEG)
    out = []
    for a in angles:
        d = r @ np.array([math.cos(a) * math.cos(k), -math.sin(a), math.cos(a) * math.sin(k)])
        rng = -p[2] / d[2] if d[2] > 1e-6 else math.inf
        out.append(rng if rng < 30.0 else math.inf)
    return out


def ros_quaternion(roll, pitch, yaw):
    """ROS orientation (FLU body in ENU) of a NED/FRD attitude: roll, -pitch, 90 deg - yaw."""
    r, p, y = roll, -pitch, math.pi / 2 - yaw
    cr, sr, cp, sp, cy, sy = (math.cos(r / 2), math.sin(r / 2), math.cos(p / 2), math.sin(p / 2),
                              math.cos(y / 2), math.sin(y / 2))
    return (cr * cp * cy + sr * sp * sy, sr * cp * cy - cr * sp * sy, cr * sp * cy + sr * cp * sy,
            cr * cp * sy - sr * sp * cy)  # w, x, y, z


class BagWriter:
    """rosbags writers for ROS 1 (.bag), ROS 2 (sqlite3 or mcap)."""

    def __init__(self, path, kind, old_defs=False, chunk_bytes=None, compression=None):
        self.kind, self.old_defs = kind, old_defs
        self.ts = get_typestore(Stores.ROS1_NOETIC if kind == "ros1" else Stores.ROS2_HUMBLE)
        if kind == "ros1":
            from rosbags.rosbag1 import Writer
            self.w = Writer(Path(path))
            if chunk_bytes:
                self.w.chunk_threshold = chunk_bytes
            if compression:
                self.w.set_compression(getattr(Writer.CompressionFormat, compression))
        else:
            from rosbags.rosbag2 import StoragePlugin, Writer
            plugin = StoragePlugin.MCAP if kind == "mcap" else StoragePlugin.SQLITE3
            self.w = Writer(Path(path), version=9, storage_plugin=plugin)
        self.w.open()
        self.conns = {}

    def write(self, topic, msgtype, msg, t_ns):
        if topic not in self.conns:
            extra = {}
            if self.old_defs:  # as the rosbag of 2010 wrote them: the header is roslib/Header
                msgdef, md5 = self.ts.generate_msgdef(msgtype, ros_version=1)
                extra = dict(msgdef=msgdef.replace("MSG: std_msgs/Header", "MSG: roslib/Header"), md5sum=md5)
            else:
                extra = dict(typestore=self.ts)
            self.conns[topic] = self.w.add_connection(topic, msgtype, **extra)
        data = (self.ts.serialize_ros1(msg, msgtype) if self.kind == "ros1" else
                self.ts.serialize_cdr(msg, msgtype))
        self.w.write(self.conns[topic], t_ns, data)

    def close(self):
        self.w.close()


def write_flight(path, kind, nav, n_rays=1081, inc=STEP, angle_min=None, seconds=SECONDS, scan=True,
                 old_defs=False, profile="flight", chunk_bytes=None, compression=None):
    """A bag of the flight: LaserScan on /scan, and the navigation on /imu, /pose or /odom."""
    w = BagWriter(path, kind, old_defs, chunk_bytes, compression)
    T = w.ts.types
    stamp_t = T["builtin_interfaces/msg/Time"]
    header_t = T["std_msgs/msg/Header"]
    hdr_args = lambda t_ns, frame: dict(stamp=stamp_t(sec=t_ns // 10**9, nanosec=t_ns % 10**9), frame_id=frame,
                                        **({"seq": 0} if kind == "ros1" else {}))
    angle_min = -(n_rays - 1) / 2 * inc if angle_min is None else angle_min
    angles = [angle_min + i * inc for i in range(n_rays)]
    vec3, quat = T["geometry_msgs/msg/Vector3"], T["geometry_msgs/msg/Quaternion"]
    point = T["geometry_msgs/msg/Point"]
    cov9, cov36 = np.zeros(9), np.zeros(36)
    events = []
    if scan:
        events += [(i / SCAN_HZ, "scan") for i in range(int(seconds * SCAN_HZ))]
    if nav:
        events += [(i / NAV_HZ, "nav") for i in range(-10, int(seconds * NAV_HZ) + 10)]
    for t, what in sorted(events):
        t_ns = T0_NS + int(round(t * 1e9))
        if what == "scan":
            # The stamp is the first ray's time; the sweep is centred on t (18.8 ms long).
            t_first = t - 540 * 25e-3 / 1440
            msg = T["sensor_msgs/msg/LaserScan"](
                header=header_t(**hdr_args(T0_NS + int(round(t_first * 1e9)), "laser")),
                angle_min=angle_min, angle_max=angles[-1], angle_increment=inc,
                time_increment=25e-3 / 1440, scan_time=0.025, range_min=0.023, range_max=30.0,
                ranges=np.array(ranges_at(t, angles, nav, profile), dtype=np.float32), intensities=np.zeros(0, np.float32))
            w.write("/scan", "sensor_msgs/msg/LaserScan", msg, t_ns)
            continue
        p, att = truth(t, nav, profile)
        qw, qx, qy, qz = ros_quaternion(*att)
        q = quat(x=qx, y=qy, z=qz, w=qw)
        p_enu = point(x=p[1], y=p[0], z=-p[2])
        if nav == "imu":
            msg = T["sensor_msgs/msg/Imu"](header=header_t(**hdr_args(t_ns, "base_link")), orientation=q,
                                           orientation_covariance=cov9, angular_velocity=vec3(x=0, y=0, z=0),
                                           angular_velocity_covariance=cov9,
                                           linear_acceleration=vec3(x=0, y=0, z=9.81),
                                           linear_acceleration_covariance=cov9)
            w.write("/imu", "sensor_msgs/msg/Imu", msg, t_ns)
        elif nav == "pose":
            msg = T["geometry_msgs/msg/PoseStamped"](header=header_t(**hdr_args(t_ns, "map")),
                                                     pose=T["geometry_msgs/msg/Pose"](position=p_enu, orientation=q))
            w.write("/pose", "geometry_msgs/msg/PoseStamped", msg, t_ns)
        else:
            # Twist in the body (child) frame, FLU: north 2 m/s, up 0.1 m/s rotated into the body.
            v_ned = np.array([2.0, 0.0, -0.1])
            v_frd = r_ned_frd(*att).T @ v_ned
            twist = T["geometry_msgs/msg/Twist"](linear=vec3(x=v_frd[0], y=-v_frd[1], z=-v_frd[2]),
                                                 angular=vec3(x=0, y=0, z=0))
            msg = T["nav_msgs/msg/Odometry"](
                header=header_t(**hdr_args(t_ns, "odom")), child_frame_id="base_link",
                pose=T["geometry_msgs/msg/PoseWithCovariance"](
                    pose=T["geometry_msgs/msg/Pose"](position=p_enu, orientation=q), covariance=cov36),
                twist=T["geometry_msgs/msg/TwistWithCovariance"](twist=twist, covariance=cov36))
            w.write("/odom", "nav_msgs/msg/Odometry", msg, t_ns)
    w.close()


def read_meta(path):
    with open(path, "rb") as f:
        data = f.read(1 << 16)
    n = struct.unpack_from("<I", data, 12)[0]
    return data[16:16 + n].decode()


class Import(unittest.TestCase):
    @classmethod
    def setUpClass(cls):
        cls.tmp = tempfile.TemporaryDirectory()
        cls.dir = Path(cls.tmp.name)

    @classmethod
    def tearDownClass(cls):
        cls.tmp.cleanup()

    def import_and_replay(self, bag, *options, expect_scans=int(SECONDS * SCAN_HZ)):
        out = self.dir / (Path(bag).name + ".slog")
        proc = run(os.path.join(BIN, "slant-import"), bag, "--out", out, "--mount", str(KAPPA_DEG), *options)
        self.assertIn("%d scans" % expect_scans, proc.stdout)
        csv_path = self.dir / (Path(bag).name + ".csv")
        replay = run(os.path.join(BIN, "slant-replay"), out, "--csv", csv_path)
        self.assertIn("%d scans processed (0 rejected by the SCIP parser" % expect_scans, replay.stdout)
        self.assertIn("(0 dropped); 0 damaged records", replay.stdout)
        with open(csv_path, newline="") as f:
            rows = list(csv.DictReader(f))
        self.assertEqual(len(rows), expect_scans)
        return out, rows

    def check_heights(self, rows, climb=0.1, start=2.0, tolerance=0.06):
        t_first = None
        errors = []
        for row in rows:
            if row["height_valid"] != "1":
                continue
            # Times in the recording start near 0: the bag's first record.
            t = float(row["t_s"])
            t_first = t if t_first is None else t_first
            if t - t_first < 0.5:  # the filter settles
                continue
            scan = int(row["scan"])
            want = start + climb * (scan / SCAN_HZ)
            errors.append(float(row["height_m"]) - want)
        valid = sum(1 for r in rows if r["height_valid"] == "1")
        self.assertGreater(valid, 0.9 * len(rows))
        self.assertLess(max(abs(e) for e in errors), tolerance, errors[:5])
        self.assertLess(abs(sum(errors) / len(errors)), 0.03)

    def test_ros1_imu(self):
        bag = self.dir / "imu.bag"
        write_flight(bag, "ros1", "imu")
        out, rows = self.import_and_replay(bag, "--imu-topic", "/imu")
        self.check_heights(rows, climb=0.0)
        meta = read_meta(out)
        self.assertIn("imported = true", meta)
        self.assertIn('navigation = "sensor_msgs/Imu /imu (attitude), position fixed at 0"', meta)
        self.assertIn("geometry_mapped = false", meta)

    def test_ros1_pose(self):
        bag = self.dir / "pose.bag"
        write_flight(bag, "ros1", "pose")
        out, rows = self.import_and_replay(bag, "--pose-topic", "/pose")
        self.check_heights(rows)
        # Position converted from ENU: north 2 m/s, east 0.3 m, down -(2 + 0.1 t).
        row = rows[120]
        t = int(row["scan"]) / SCAN_HZ
        self.assertAlmostEqual(float(row["nav_n"]), 2.0 * t, delta=0.06)
        self.assertAlmostEqual(float(row["nav_e"]), 0.3, delta=0.01)
        self.assertAlmostEqual(float(row["nav_d"]), -(2.0 + 0.1 * t), delta=0.01)

    def test_ros2_odom(self):
        bag = self.dir / "odom_ros2"
        write_flight(bag, "ros2", "odom")
        _, rows = self.import_and_replay(bag, "--odom-topic", "/odom")
        self.check_heights(rows)

    def test_ros2_imu(self):
        bag = self.dir / "imu_ros2"
        write_flight(bag, "ros2", "imu")
        _, rows = self.import_and_replay(bag, "--imu-topic", "/imu")
        self.check_heights(rows, climb=0.0)

    def test_mcap_file_pose(self):
        bag = self.dir / "pose_mcap"
        write_flight(bag, "mcap", "pose")
        mcap_file = next(bag.glob("*.mcap"))
        _, rows = self.import_and_replay(mcap_file, "--pose-topic", "/pose")
        self.check_heights(rows)

    def test_other_scanner_geometry_maps_onto_nearest_steps(self):
        bag = self.dir / "coarse.bag"
        # 0.5 deg, 361 rays over +-90 deg: every other step from 180 to 900.
        write_flight(bag, "ros1", "odom", n_rays=361, inc=2 * STEP)
        out, rows = self.import_and_replay(bag, "--odom-topic", "/odom")
        self.check_heights(rows, tolerance=0.08)
        meta = read_meta(out)
        self.assertIn("geometry_mapped = true", meta)
        self.assertIn("361 rays from -90.000 deg by 0.5000 deg", meta)

    def test_static_pose_for_a_bench(self):
        bag = self.dir / "bench.bag"
        # The scanner on a mast at 3 m, level, not moving: the flight's truth at t = 10 s
        # with no climb is 3.0 m; write ranges for a level scanner at 3 m.
        w = BagWriter(bag, "ros1")
        T = w.ts.types
        k = math.radians(KAPPA_DEG)
        angles = [(i - 540) * STEP for i in range(1081)]
        ranges = [3.0 / (math.cos(a) * math.sin(k)) if math.cos(a) * math.sin(k) * 30 > 3.0 else math.inf
                  for a in angles]
        for i in range(80):
            t_ns = T0_NS + i * 25_000_000
            w.write("/front/scan", "sensor_msgs/msg/LaserScan", T["sensor_msgs/msg/LaserScan"](
                header=T["std_msgs/msg/Header"](seq=i, stamp=T["builtin_interfaces/msg/Time"](
                    sec=t_ns // 10**9, nanosec=t_ns % 10**9), frame_id="laser"),
                angle_min=angles[0], angle_max=angles[-1], angle_increment=STEP, time_increment=0.0,
                scan_time=0.025, range_min=0.023, range_max=30.0, ranges=np.array(ranges, np.float32),
                intensities=np.zeros(0, np.float32)), t_ns)
        w.close()
        proc = run(os.path.join(BIN, "slant-import"), bag, "--out", self.dir / "nopose.slog", check=False)
        self.assertEqual(proc.returncode, 1)
        self.assertEqual(proc.stderr.count("\n"), 1)
        self.assertIn("--static-pose", proc.stderr)
        out, rows = self.import_and_replay(bag, "--static-pose", "0,0,-3,0,0,0", expect_scans=80)
        self.check_heights(rows, climb=0.0, start=3.0, tolerance=0.02)
        self.assertIn("static pose 0,0,-3,0,0,0", read_meta(out))

    def test_errors_are_one_clear_line(self):
        bag = self.dir / "short.bag"
        write_flight(bag, "ros1", "imu", seconds=0.5)
        exe = os.path.join(BIN, "slant-import")
        out = self.dir / "x.slog"
        cases = [
            ((bag, "--out", out, "--scan-topic", "/nope", "--imu-topic", "/imu"), "no topic /nope in the bag"),
            ((bag, "--out", out, "--odom-topic", "/odom"), "no topic /odom in the bag"),
            ((bag, "--out", out, "--pose-topic", "/imu"), "topic /imu is sensor_msgs/msg/Imu"),
            ((bag, "--out", out), "no attitude given: choose --imu-topic /imu"),
            ((self.dir / "missing.bag", "--out", out, "--imu-topic", "/imu"), "missing.bag: no such bag"),
            ((self.dir, "--out", out, "--imu-topic", "/imu"), "a directory without metadata.yaml: not a ROS 2 bag"),
        ]
        for args, text in cases:
            proc = run(exe, *args, check=False)
            self.assertEqual(proc.returncode, 1, proc.stderr)
            self.assertEqual(proc.stderr.count("\n"), 1, proc.stderr)
            self.assertIn(text, proc.stderr)
            self.assertNotIn("Traceback", proc.stderr)
        wide = self.dir / "wide.bag"  # a 360 deg scanner
        write_flight(wide, "ros1", "imu", n_rays=720, inc=math.radians(0.5), angle_min=-math.pi, seconds=0.2)
        proc = run(exe, wide, "--out", out, "--imu-topic", "/imu", check=False)
        self.assertEqual(proc.returncode, 1)
        self.assertIn("the UTM-30LX sees -135..+135 deg", proc.stderr)
        fine = self.dir / "fine.bag"  # finer than the steps
        write_flight(fine, "ros1", "imu", n_rays=1000, inc=math.radians(0.1), seconds=0.2)
        proc = run(exe, fine, "--out", out, "--imu-topic", "/imu", check=False)
        self.assertEqual(proc.returncode, 1)
        self.assertIn("finer than the UTM-30LX's 0.25 deg steps", proc.stderr)

    def old_bag(self, name, mangle):
        """A ROS 1 bag as the rosbag of 2010 wrote it: roslib/Header in the message
        definitions, and index records (op 4) whose stated length or count is off."""
        bag = self.dir / name
        write_flight(bag, "ros1", "pose", old_defs=True)
        data = bytearray(bag.read_bytes())
        self.assertIn(b"MSG: roslib/Header", data)
        pos, changed = len(b"#ROSBAG V2.0\n"), 0
        while pos < len(data):
            (hlen,) = struct.unpack_from("<I", data, pos)
            header = bytes(data[pos + 4:pos + 4 + hlen])
            dpos = pos + 4 + hlen
            (dlen,) = struct.unpack_from("<I", data, dpos)
            if b"op=\x04" in header:
                mangle(data, pos, dpos, header)
                changed += 1
            pos = dpos + 4 + dlen
        self.assertGreater(changed, 0)
        bag.write_bytes(bytes(data))
        return bag

    def test_old_ros1_bag_with_stated_lengths_off(self):
        def longer(data, pos, dpos, header):  # the stated data length 8 bytes longer than the entries
            (dlen,) = struct.unpack_from("<I", data, dpos)
            struct.pack_into("<I", data, dpos, dlen + 8)
        bag = self.old_bag("old-lengths.bag", longer)
        out, rows = self.import_and_replay(bag, "--pose-topic", "/pose")
        self.check_heights(rows)
        self.assertIn("record by record", read_meta(out))

    def test_old_ros1_bag_with_counts_off(self):
        def count(data, pos, dpos, header):  # the count field says one entry more than there is
            at = pos + 4 + header.index(b"count=") + 6
            (n,) = struct.unpack_from("<I", data, at)
            struct.pack_into("<I", data, at, n + 1)
        bag = self.old_bag("old-counts.bag", count)
        _, rows = self.import_and_replay(bag, "--pose-topic", "/pose")
        self.check_heights(rows)

    def test_cut_old_bag_imports_its_complete_chunks(self):
        """A bag whose recording was cut (power lost): the complete chunks before the
        cut import, and the summary says where it was cut; bz2 chunks."""
        bag = self.dir / "cut.bag"
        write_flight(bag, "ros1", "pose", old_defs=True, chunk_bytes=64 * 1024, compression="BZ2")
        data = bag.read_bytes()
        bag.write_bytes(data[:len(data) * 2 // 3])
        out = self.dir / "cut.slog"
        proc = run(os.path.join(BIN, "slant-import"), bag, "--out", out, "--pose-topic", "/pose",
                   "--mount", str(KAPPA_DEG))
        self.assertRegex(proc.stdout, r"the file is cut at byte \d+: its complete chunks before that")
        scans = int(proc.stdout.split(": ", 1)[1].split()[0])
        self.assertTrue(0.3 * SECONDS * SCAN_HZ < scans < SECONDS * SCAN_HZ, proc.stdout)
        replay = run(os.path.join(BIN, "slant-replay"), out, "--csv", self.dir / "cut.csv")
        self.assertIn("%d scans processed (0 rejected" % scans, replay.stdout)
        with open(self.dir / "cut.csv", newline="") as f:
            self.check_heights(list(csv.DictReader(f)))

    def test_broken_bags_fail_in_one_line(self):
        exe = os.path.join(BIN, "slant-import")
        v12 = self.dir / "v12.bag"
        v12.write_bytes(b"#ROSRECORD V1.2\n" + bytes(5000))
        truncated = self.dir / "truncated.bag"
        write_flight(truncated, "ros1", "pose", seconds=0.5, old_defs=True)
        truncated.write_bytes(truncated.read_bytes()[:20000])
        for bag, text in ((v12, "ROS bag format 1.2"), (truncated, "before any complete chunk")):
            proc = run(exe, bag, "--out", self.dir / "x.slog", "--pose-topic", "/pose", check=False)
            self.assertEqual(proc.returncode, 1, proc.stderr)
            self.assertEqual(proc.stderr.count("\n"), 1, proc.stderr)
            self.assertIn(text, proc.stderr)
            self.assertNotIn("Traceback", proc.stderr)

    def test_calibrate_and_export_work_on_an_import(self):
        """The imported recording is a recording: slant-calibrate finds the mount the
        ranges were made with (12 deg) where the import was told 10.5 deg, and
        slant-export writes every scan."""
        bag = self.dir / "calib.bag"
        write_flight(bag, "ros1", "pose", seconds=16.0, profile="calib")
        out = self.dir / "calib.slog"
        run(os.path.join(BIN, "slant-import"), bag, "--out", out, "--pose-topic", "/pose", "--mount", "10.5")
        proc = run(os.path.join(BIN, "slant-calibrate"), out, "--no-time-offset")  # the mount alone
        kappa = [l for l in proc.stdout.splitlines() if l.startswith("kappa_deg = ")]
        self.assertEqual(len(kappa), 1, proc.stdout)
        self.assertAlmostEqual(float(kappa[0].split()[2]), KAPPA_DEG, delta=0.1, msg=kappa[0])
        self.assertIn("configured 10.50", kappa[0])
        mcap = self.dir / "calib.mcap"
        proc = run(os.path.join(BIN, "slant-export"), out, "--mcap", mcap)
        self.assertIn("%d scans" % int(16.0 * SCAN_HZ), proc.stdout)

    def test_usage(self):
        exe = os.path.join(BIN, "slant-import")
        self.assertIn("--static-pose", run(exe, "--help").stdout)
        self.assertEqual(run(exe, check=False).returncode, 2)
        self.assertEqual(run(exe, "x.bag", "--out", "y.slog", "--static-pose", "1,2", check=False).returncode, 2)
        self.assertEqual(run(exe, "x.bag", "--out", "y.slog", "--imu-topic", "a", "--odom-topic", "b",
                             check=False).returncode, 2)


if __name__ == "__main__":
    unittest.main(argv=sys.argv[:1] + sys.argv[1:], verbosity=2)

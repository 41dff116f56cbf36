#!/usr/bin/env python3
"""slant-export LOG.slog --mcap OUT.mcap [--config C]

Runs slant-replay over the recording (the onboard parsers and pipeline, the
very C++ code of the daemon) with --stream, and writes what it computed for
each scan into an MCAP file that Foxglove opens with nothing to configure.
The channels, frames and units are described in tools/export/README.md.
"""
import argparse
import json
import math
import os
import shutil
import struct
import subprocess
import sys
import tempfile

PROG = "slant-export"
HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, os.path.join(os.path.dirname(HERE), "import"))
import slog_scip  # noqa: E402  (the .slog records)

SCANNER_STATES = ("unknown", "connecting", "starting", "streaming", "stalled", "failed")

# Frames. "world" is the display frame Foxglove's 3D panel expects (z up): x north,
# y west, z up. "ned" is the project's local frame g; "body" is FRD; "laser" is the
# scanner as a LaserScan sees it: x the centre ray (step 540), z the sensor's top,
# scan angles counter-clockwise about z.
FRAME_WORLD, FRAME_NED, FRAME_BODY, FRAME_LASER = "world", "ned", "body", "laser"

CLASS_NAMES = ("ground", "obstacle", "unclassified")
GATE_STATES = ("none", "tentative", "confirmed", "passed", "found")
HEIGHT_STATUSES = ("valid", "no_navigation", "too_steep", "too_high", "too_few_ground_rays", "ground_not_seen")

PLANE_HALF_SIZE_M = 8.0  # the regression plane is drawn as a square of 16 m around its support point
PLANE_GRID_STEP_M = 2.0
PILLAR_DRAWN_HEIGHT_M = 2.5
PILLAR_DRAWN_DIAMETER_M = 0.3


class Failure(Exception):
    """A failure explained in one line (exit 1)."""


def quat_mul(a, b):
    aw, ax, ay, az = a
    bw, bx, by, bz = b
    return (aw * bw - ax * bx - ay * by - az * bz,
            aw * bx + ax * bw + ay * bz - az * by,
            aw * by - ax * bz + ay * bw + az * bx,
            aw * bz + ax * by - ay * bx + az * bw)


def quat_from_matrix(m):
    """(w, x, y, z) of a rotation matrix given as rows."""
    tr = m[0][0] + m[1][1] + m[2][2]
    if tr > 0:
        s = math.sqrt(tr + 1.0) * 2
        return (0.25 * s, (m[2][1] - m[1][2]) / s, (m[0][2] - m[2][0]) / s, (m[1][0] - m[0][1]) / s)
    if m[0][0] > m[1][1] and m[0][0] > m[2][2]:
        s = math.sqrt(1.0 + m[0][0] - m[1][1] - m[2][2]) * 2
        return ((m[2][1] - m[1][2]) / s, 0.25 * s, (m[0][1] + m[1][0]) / s, (m[0][2] + m[2][0]) / s)
    if m[1][1] > m[2][2]:
        s = math.sqrt(1.0 + m[1][1] - m[0][0] - m[2][2]) * 2
        return ((m[0][2] - m[2][0]) / s, (m[0][1] + m[1][0]) / s, 0.25 * s, (m[1][2] + m[2][1]) / s)
    s = math.sqrt(1.0 + m[2][2] - m[0][0] - m[1][1]) * 2
    return ((m[1][0] - m[0][1]) / s, (m[0][2] + m[2][0]) / s, (m[1][2] + m[2][1]) / s, 0.25 * s)


# The project's laser frame has the scan plane x_l-z_l with the ray at scan angle a
# along (-sin a, 0, cos a) (src/geometry.cpp). The LaserScan frame has it along
# (cos a, sin a, 0): x_s = z_l, y_s = -x_l, z_s = -y_l.
Q_PROJECT_LASER_SCAN = quat_from_matrix(((0.0, -1.0, 0.0), (0.0, 0.0, -1.0), (1.0, 0.0, 0.0)))
# world (north, west, up) -> ned: half a turn about north.
Q_WORLD_NED = (0.0, 1.0, 0.0, 0.0)


def find_replay(explicit):
    if explicit:
        return explicit
    if os.environ.get("SLANT_REPLAY"):
        return os.environ["SLANT_REPLAY"]
    here = os.path.dirname(os.path.abspath(sys.argv[0]))
    for candidate in (os.path.join(here, "slant-replay"),
                      os.path.join(os.path.dirname(os.path.dirname(here)), "build", "bin", "slant-replay")):
        if os.access(candidate, os.X_OK):
            return candidate
    found = shutil.which("slant-replay")
    if found:
        return found
    raise Failure("slant-replay not found (give --replay PATH or set SLANT_REPLAY)")


def read_slog_meta(path):
    """The recording's meta text (slog.md), for the MCAP metadata."""
    try:
        with open(path, "rb") as f:
            head = f.read(16)
            if len(head) < 16 or head[:8] != b"SLANTLOG":
                return ""
            (meta_len,) = struct.unpack_from("<I", head, 12)
            return f.read(min(meta_len, 1 << 20)).decode("utf-8", "replace")
    except OSError:
        return ""


def daemon_records(log, dialect_dir):
    """What slantd sent (channel 4: SLANT_HEALTH) and noted (channel 5: events) in a
    recording it made with --record; nothing for a simulated or imported one."""
    health, events = [], []
    parser = None
    for channel, t_ns, payload in slog_scip.read_records(log, channels=(slog_scip.CH_OUT_TX, slog_scip.CH_EVENT)):
        if channel == slog_scip.CH_EVENT:
            events.append((t_ns, payload.decode("utf-8", "replace").strip()))
            continue
        if parser is None:
            parser = mavlink_parser(dialect_dir)
            if parser is None:
                continue
        try:
            msgs = parser.parse_buffer(payload) or []
        except Exception:  # a damaged datagram: what it held is lost, the rest goes on
            continue
        for m in msgs:
            if m.get_type() == "SLANT_HEALTH":
                health.append((t_ns, m))
    return health, events


def mavlink_parser(dialect_dir):
    """The project dialect's parser (generated at build time: <build>/mavlink-py)."""
    if dialect_dir and dialect_dir not in sys.path:
        sys.path.insert(0, dialect_dir)
    try:
        import slant_dialect
    except ImportError:
        return None
    parser = slant_dialect.MAVLink(None)
    parser.robust_parsing = True
    return parser


def ts(ns):
    from foxglove.messages import Timestamp
    return Timestamp(sec=ns // 1_000_000_000, nsec=ns % 1_000_000_000)


def vec3(v):
    from foxglove.messages import Vector3
    return Vector3(x=float(v[0]), y=float(v[1]), z=float(v[2]))


def point3(v):
    from foxglove.messages import Point3
    return Point3(x=float(v[0]), y=float(v[1]), z=float(v[2]))


def quat(q):
    from foxglove.messages import Quaternion
    return Quaternion(x=float(q[1]), y=float(q[2]), z=float(q[3]), w=float(q[0]))


def color(r, g, b, a=1.0):
    from foxglove.messages import Color
    return Color(r=r, g=g, b=b, a=a)


def pose_at(p, q=(1.0, 0.0, 0.0, 0.0)):
    from foxglove.messages import Pose
    return Pose(position=vec3(p), orientation=quat(q))


def json_schema(name, properties):
    import foxglove
    schema = {"title": name, "type": "object", "properties": properties}
    return foxglove.Schema(name=name, encoding="jsonschema", data=json.dumps(schema).encode())


NUMBER = {"type": "number"}
INTEGER = {"type": "integer"}
BOOLEAN = {"type": "boolean"}
STRING = {"type": "string"}


class Exporter:
    def __init__(self, header, meta_text):
        import foxglove
        from foxglove.channels import (FrameTransformChannel, LaserScanChannel, PointCloudChannel,
                                       SceneUpdateChannel)
        self.header = header
        mount = header["mount"]
        self.q_body_laser = quat_mul(tuple(mount["q_body_laser"]), Q_PROJECT_LASER_SCAN)
        self.lever_arm = mount["lever_arm_body"]
        self.step_angle = header["step_angle_rad"]
        self.front_step = header["front_step"]
        self.max_range_m = header["max_range_m"]
        self.tf = FrameTransformChannel("/tf")
        self.scan = LaserScanChannel("/slant/scan")
        self.cloud = PointCloudChannel("/slant/points")
        self.boxes = SceneUpdateChannel("/slant/boxes")
        self.gate = SceneUpdateChannel("/slant/gate")
        self.ground = SceneUpdateChannel("/slant/ground")
        self.height = foxglove.Channel("/slant/height", message_encoding="json", schema=json_schema(
            "slant.Height", {"height_m": NUMBER, "sigma_m": NUMBER, "lower_m": NUMBER, "upper_m": NUMBER,
                             "scan_median_m": NUMBER, "valid": BOOLEAN, "rays_used": INTEGER,
                             "source": STRING}))
        self.validity = foxglove.Channel("/slant/height_status", message_encoding="json", schema=json_schema(
            "slant.HeightStatus", {"valid": BOOLEAN, "reason": STRING, "code": INTEGER}))
        self.gate_state = foxglove.Channel("/slant/gate_state", message_encoding="json", schema=json_schema(
            "slant.GateState", {"state": STRING, "code": INTEGER, "found": BOOLEAN, "width_m": NUMBER,
                                "hits": INTEGER, "candidates": INTEGER, "center_n": NUMBER, "center_e": NUMBER}))
        self.health = foxglove.Channel("/slant/health", message_encoding="json", schema=json_schema(
            "slant.Health", {"scans_processed": INTEGER, "scans_rejected": INTEGER, "scans_without_nav": INTEGER,
                             "nav_samples": INTEGER, "nav_datagrams": INTEGER, "nav_dropped": INTEGER,
                             "damaged_records": INTEGER, "boxes_alive": INTEGER, "ground_points": INTEGER,
                             "obstacle_points": INTEGER}))
        self.live_boxes = set()
        self.counts = {}
        self.meta_text = meta_text

    def write_daemon(self, health, events):
        """Channels of a recording slantd made: only there when it has them."""
        import foxglove
        from foxglove.channels import LogChannel
        from foxglove.messages import Log, LogLevel
        if health:
            self.daemon_health = foxglove.Channel("/slantd/health", message_encoding="json", schema=json_schema(
                "slant.DaemonHealth", {"cycle_time_last_us": INTEGER, "cycle_time_worst_us": INTEGER,
                                       "deadline_misses": INTEGER, "scans_processed": INTEGER,
                                       "scans_dropped": INTEGER, "nav_age_ms": INTEGER, "boxes": INTEGER,
                                       "scanner_state": STRING, "height_valid": BOOLEAN, "nav_ok": BOOLEAN,
                                       "scanner_ok": BOOLEAN, "height_m": NUMBER}))
        if events:
            self.events = LogChannel("/slantd/events")
        for t_ns, m in health:
            msg = {"cycle_time_last_us": m.cycle_time_last, "cycle_time_worst_us": m.cycle_time_worst,
                   "deadline_misses": m.deadline_misses, "scans_processed": m.scans_processed,
                   "scans_dropped": m.scans_dropped, "boxes": m.boxes,
                   "scanner_state": SCANNER_STATES[m.scanner_state] if m.scanner_state < len(SCANNER_STATES)
                   else str(m.scanner_state),
                   "height_valid": bool(m.flags & 1), "nav_ok": bool(m.flags & 2), "scanner_ok": bool(m.flags & 4)}
            if m.nav_age != 0xFFFFFFFF:
                msg["nav_age_ms"] = m.nav_age
            if math.isfinite(m.height):
                msg["height_m"] = m.height
            self.daemon_health.log(msg, log_time=t_ns)
            self._count("/slantd/health")
        for t_ns, text in events:
            self.events.log(Log(timestamp=ts(t_ns), level=LogLevel.Info, message=text, name="slantd", file="",
                                line=0), log_time=t_ns)
            self._count("/slantd/events")

    def _count(self, topic, n=1):
        self.counts[topic] = self.counts.get(topic, 0) + n

    def write(self, s):
        t_log = s["t_ns"]
        t_stamp = s["t_mid_ns"]
        self._transforms(s, t_log, t_stamp)
        self._laser_scan(s, t_log)
        self._points(s, t_log, t_stamp)
        self._boxes(s, t_log, t_stamp)
        self._gate(s, t_log, t_stamp)
        self._ground(s, t_log, t_stamp)
        self._plottables(s, t_log)

    def _transforms(self, s, t_log, t_stamp):
        from foxglove.messages import FrameTransform
        stamp = ts(t_stamp)
        self.tf.log(FrameTransform(timestamp=stamp, parent_frame_id=FRAME_WORLD, child_frame_id=FRAME_NED,
                                   translation=vec3((0, 0, 0)), rotation=quat(Q_WORLD_NED)), log_time=t_log)
        self.tf.log(FrameTransform(timestamp=stamp, parent_frame_id=FRAME_BODY, child_frame_id=FRAME_LASER,
                                   translation=vec3(self.lever_arm), rotation=quat(self.q_body_laser)),
                    log_time=t_log)
        self._count("/tf", 2)
        pose = s["pose"]
        if pose is not None:
            self.tf.log(FrameTransform(timestamp=stamp, parent_frame_id=FRAME_NED, child_frame_id=FRAME_BODY,
                                       translation=vec3(pose["p_ned"]), rotation=quat(pose["q_ned_body"])),
                        log_time=t_log)
            self._count("/tf")

    def _laser_scan(self, s, t_log):
        from foxglove.messages import LaserScan
        ranges = s["ranges_mm"]
        first, cluster = s["first_step"], max(1, s["cluster"])
        # Range values below DMIN are error codes (no return): NaN, as Foxglove skips them.
        metres = [r / 1000.0 if r > 5 else math.nan for r in ranges]
        a0 = (first - self.front_step) * self.step_angle
        a1 = (first + (len(ranges) - 1) * cluster - self.front_step) * self.step_angle
        self.scan.log(LaserScan(timestamp=ts(s["t_step0_ns"]), frame_id=FRAME_LASER, pose=pose_at((0, 0, 0)),
                                start_angle=a0, end_angle=a1, ranges=metres, intensities=[]), log_time=t_log)
        self._count("/slant/scan")

    def _points(self, s, t_log, t_stamp):
        from foxglove.messages import PackedElementField, PackedElementFieldNumericType as T, PointCloud
        pts = s["points"]
        buf = bytearray(16 * len(pts))
        for i, (n, e, d, step, cls) in enumerate(pts):
            struct.pack_into("<fffBxH", buf, 16 * i, n, e, d, cls, step)
        fields = [PackedElementField(name="x", offset=0, type=T.Float32),
                  PackedElementField(name="y", offset=4, type=T.Float32),
                  PackedElementField(name="z", offset=8, type=T.Float32),
                  PackedElementField(name="class", offset=12, type=T.Uint8),
                  PackedElementField(name="step", offset=14, type=T.Uint16)]
        self.cloud.log(PointCloud(timestamp=ts(t_stamp), frame_id=FRAME_NED, pose=pose_at((0, 0, 0)),
                                  point_stride=16, fields=fields, data=bytes(buf)), log_time=t_log)
        self._count("/slant/points")

    def _boxes(self, s, t_log, t_stamp):
        from foxglove.messages import (CubePrimitive, KeyValuePair, SceneEntity, SceneEntityDeletion,
                                       SceneEntityDeletionType, SceneUpdate, TextPrimitive)
        stamp = ts(t_stamp)
        entities, now = [], set()
        for box_id, n0, e0, d0, n1, e1, d1, hits in s["boxes"]:
            eid = "box-%d" % box_id
            now.add(eid)
            centre = ((n0 + n1) / 2, (e0 + e1) / 2, (d0 + d1) / 2)
            size = (max(n1 - n0, 0.02), max(e1 - e0, 0.02), max(d1 - d0, 0.02))
            entities.append(SceneEntity(
                timestamp=stamp, frame_id=FRAME_NED, id=eid, frame_locked=False,
                metadata=[KeyValuePair(key="hits", value=str(hits)), KeyValuePair(key="id", value=str(box_id))],
                cubes=[CubePrimitive(pose=pose_at(centre), size=vec3(size), color=color(0.9, 0.3, 0.1, 0.45))],
                texts=[TextPrimitive(pose=pose_at((centre[0], centre[1], d0 - 0.3)), billboard=True, font_size=14,
                                     scale_invariant=True, color=color(1, 1, 1), text="#%d %d hits" % (box_id, hits))]))
        deletions = [SceneEntityDeletion(timestamp=stamp, type=SceneEntityDeletionType.MatchingId, id=eid)
                     for eid in sorted(self.live_boxes - now)]
        self.live_boxes = now
        self.boxes.log(SceneUpdate(deletions=deletions, entities=entities), log_time=t_log)
        self._count("/slant/boxes")

    def _gate(self, s, t_log, t_stamp):
        from foxglove.messages import (ArrowPrimitive, CylinderPrimitive, KeyValuePair, LinePrimitive,
                                       LinePrimitiveLineType, SceneEntity, SceneEntityDeletion,
                                       SceneEntityDeletionType, SceneUpdate, SpherePrimitive, TextPrimitive)
        g = s["gate"]
        stamp = ts(t_stamp)
        if not g["found"]:
            self.gate.log(SceneUpdate(deletions=[SceneEntityDeletion(
                timestamp=stamp, type=SceneEntityDeletionType.All, id="")], entities=[]), log_time=t_log)
            self._count("/slant/gate")
            return
        rgb = (0.1, 0.9, 0.2) if g["state"] in ("confirmed", "found") else (0.6, 0.6, 0.6)
        cylinders = []
        for p in (g["left_ned"], g["right_ned"]):
            cylinders.append(CylinderPrimitive(
                pose=pose_at((p[0], p[1], p[2] - PILLAR_DRAWN_HEIGHT_M / 2)),
                size=vec3((PILLAR_DRAWN_DIAMETER_M, PILLAR_DRAWN_DIAMETER_M, PILLAR_DRAWN_HEIGHT_M)),
                bottom_scale=1.0, top_scale=1.0, color=color(*rgb, 0.9)))
        c, w = g["center_ned"], g["waypoint_ned"]
        yaw = math.atan2(g["normal_ne"][1], g["normal_ne"][0])
        q_yaw = (math.cos(yaw / 2), 0.0, 0.0, math.sin(yaw / 2))  # about NED's down axis
        entity = SceneEntity(
            timestamp=stamp, frame_id=FRAME_NED, id="gate", frame_locked=False,
            metadata=[KeyValuePair(key="state", value=g["state"]), KeyValuePair(key="hits", value=str(g["hits"])),
                      KeyValuePair(key="width_m", value="%.3f" % g["width_m"])],
            cylinders=cylinders,
            spheres=[SpherePrimitive(pose=pose_at(c), size=vec3((0.25, 0.25, 0.25)), color=color(1, 1, 0.2)),
                     SpherePrimitive(pose=pose_at(w), size=vec3((0.4, 0.4, 0.4)), color=color(0.2, 0.6, 1.0))],
            arrows=[ArrowPrimitive(pose=pose_at(w, q_yaw), shaft_length=1.2, shaft_diameter=0.08,
                                   head_length=0.4, head_diameter=0.25, color=color(0.2, 0.6, 1.0))],
            lines=[LinePrimitive(type=LinePrimitiveLineType.LineStrip, pose=pose_at((0, 0, 0)), thickness=0.05,
                                 scale_invariant=False, points=[point3(g["left_ned"]), point3(g["right_ned"])],
                                 color=color(*rgb))],
            texts=[TextPrimitive(pose=pose_at((c[0], c[1], c[2] - PILLAR_DRAWN_HEIGHT_M - 0.4)), billboard=True,
                                 font_size=16, scale_invariant=True, color=color(1, 1, 1),
                                 text="gate %s, %.2f m, %d hits" % (g["state"], g["width_m"], g["hits"]))])
        self.gate.log(SceneUpdate(deletions=[], entities=[entity]), log_time=t_log)
        self._count("/slant/gate")

    def _ground(self, s, t_log, t_stamp):
        from foxglove.messages import (LinePrimitive, LinePrimitiveLineType, SceneEntity, SceneUpdate,
                                       TriangleListPrimitive)
        pl = s["plane"]
        if not pl["valid"]:
            self.ground.log(SceneUpdate(deletions=[], entities=[]), log_time=t_log)
            self._count("/slant/ground")
            return
        o, up = pl["point_ned"], pl["up_ned"]
        # Two in-plane axes: the along-track direction made orthogonal to the normal, and their cross.
        t = pl["track_dir"]
        dot = sum(a * b for a, b in zip(t, up))
        u = [a - dot * b for a, b in zip(t, up)]
        norm = math.sqrt(sum(a * a for a in u)) or 1.0
        u = [a / norm for a in u]
        v = [up[1] * u[2] - up[2] * u[1], up[2] * u[0] - up[0] * u[2], up[0] * u[1] - up[1] * u[0]]

        def at(a, b):
            return point3([o[k] + a * u[k] + b * v[k] for k in range(3)])
        h = PLANE_HALF_SIZE_M
        corners = [at(-h, -h), at(h, -h), at(h, h), at(-h, h)]
        triangles = TriangleListPrimitive(pose=pose_at((0, 0, 0)), points=[corners[0], corners[1], corners[2],
                                                                            corners[0], corners[2], corners[3]],
                                          color=color(0.3, 0.5, 0.9, 0.25), colors=[], indices=[])
        grid = []
        k = -h
        while k <= h + 1e-9:
            grid += [at(k, -h), at(k, h), at(-h, k), at(h, k)]
            k += PLANE_GRID_STEP_M
        lines = LinePrimitive(type=LinePrimitiveLineType.LineList, pose=pose_at((0, 0, 0)), thickness=0.02,
                              scale_invariant=False, points=grid, color=color(0.5, 0.7, 1.0, 0.6))
        entity = SceneEntity(timestamp=ts(t_stamp), frame_id=FRAME_NED, id="ground-plane", frame_locked=False,
                             triangles=[triangles], lines=[lines])
        self.ground.log(SceneUpdate(deletions=[], entities=[entity]), log_time=t_log)
        self._count("/slant/ground")

    def _plottables(self, s, t_log):
        h, g, health = s["height"], s["gate"], dict(s["health"])
        msg = {"valid": h["valid"], "source": h["source"], "rays_used": h["rays_used"]}
        if h["valid"]:
            msg.update(height_m=h["height_m"], sigma_m=h["sigma_m"], lower_m=h["height_m"] - h["sigma_m"],
                       upper_m=h["height_m"] + h["sigma_m"], scan_median_m=h["scan_median_m"])
        self.height.log(msg, log_time=t_log)
        self.validity.log({"valid": h["valid"], "reason": h["status"],
                           "code": HEIGHT_STATUSES.index(h["status"]) if h["status"] in HEIGHT_STATUSES else -1},
                          log_time=t_log)
        gate = {"state": g["state"], "code": GATE_STATES.index(g["state"]) if g["state"] in GATE_STATES else -1,
                "found": g["found"], "candidates": g["candidates"]}
        if g["found"]:
            gate.update(width_m=g["width_m"], hits=g["hits"], center_n=g["center_ned"][0],
                        center_e=g["center_ned"][1])
        self.gate_state.log(gate, log_time=t_log)
        health.update(ground_points=s["ground_points"], obstacle_points=s["obstacle_points"])
        self.health.log(health, log_time=t_log)
        for topic in ("/slant/height", "/slant/height_status", "/slant/gate_state", "/slant/health"):
            self._count(topic)


def replay_failure(proc, err):
    err.seek(0)
    lines = [l for l in err.read().decode("utf-8", "replace").splitlines() if l.strip()]
    why = lines[-1] if lines else "slant-replay ended with exit status %d" % proc.returncode
    return Failure(why.replace("slant-replay: ", "", 1))


def export(log, out, config, replay, dialect_dir):
    """Runs slant-replay with --stream into a pipe (no temporary file, whatever the
    flight's length) and writes the MCAP as the scans come."""
    import foxglove
    out_dir = os.path.dirname(os.path.abspath(out))
    if not os.path.isdir(out_dir):
        raise Failure("%s: directory %s does not exist" % (out, out_dir))
    read_fd, write_fd = os.pipe()
    cmd = [replay, log, "--stream", "/dev/fd/%d" % write_fd]
    if config:
        cmd += ["--config", config]
    with tempfile.TemporaryFile() as err:
        try:
            proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=err, pass_fds=(write_fd,))
        finally:
            os.close(write_fd)
        scans, exporter = 0, None
        try:
            with os.fdopen(read_fd, "r", encoding="utf-8") as stream:
                first = stream.readline()
                if not first:
                    proc.wait()
                    if proc.returncode != 0:
                        raise replay_failure(proc, err)
                    raise Failure("%s: slant-replay --stream wrote nothing" % log)
                header = json.loads(first)
                if header.get("type") != "header":
                    raise Failure("%s: slant-replay --stream wrote no header" % log)
                try:
                    writer = foxglove.open_mcap(out, allow_overwrite=True)
                except Exception as e:  # the SDK raises its own error types for I/O
                    raise Failure("%s: cannot create the MCAP file: %s" % (out, e))
                with writer:
                    meta_text = read_slog_meta(log)
                    writer.write_metadata("slant", {"recording": os.path.basename(log), "recording_meta": meta_text,
                                                    "height_method": header["height_method"],
                                                    "gate_method": header["gate_method"]})
                    exporter = Exporter(header, meta_text)
                    for line in stream:
                        s = json.loads(line)
                        if s.get("type") == "scan":
                            exporter.write(s)
                            scans += 1
                    if proc.wait() != 0:
                        raise replay_failure(proc, err)
                    exporter.write_daemon(*daemon_records(log, dialect_dir))
        finally:
            if proc.poll() is None:
                proc.kill()
                proc.wait()
        err.seek(0)
        for line in err.read().decode("utf-8", "replace").splitlines():  # damage: said, and the export went on
            print(line.replace("slant-replay", PROG, 1), file=sys.stderr)
    return scans, exporter.counts


def main(argv=None):
    ap = argparse.ArgumentParser(
        prog=PROG, description="Writes a recording's per-scan results (scans, classified points, boxes, gate, "
        "ground plane, frames, height with sigma, gate state, health) into an MCAP file for Foxglove.")
    ap.add_argument("log", metavar="LOG.slog", help="recording (.slog)")
    ap.add_argument("--mcap", required=True, metavar="OUT.mcap", help="MCAP file to write")
    ap.add_argument("--config", metavar="C.toml", help="configuration file, as for slant-replay")
    ap.add_argument("--replay", metavar="PATH", help="the slant-replay to run (default: next to this program)")
    args = ap.parse_args(argv)
    try:
        if not os.path.isfile(args.log):
            raise Failure("%s: no such recording" % args.log)
        replay = find_replay(args.replay)
        dialect = os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(replay))), "mavlink-py")
        scans, counts = export(args.log, args.mcap, args.config, replay, dialect)
    except Failure as e:
        print("%s: %s" % (PROG, e), file=sys.stderr)
        return 1
    except OSError as e:
        print("%s: %s: %s" % (PROG, e.filename or args.mcap, e.strerror), file=sys.stderr)
        return 1
    print("%s: %d scans -> %s (%s); open it in Foxglove (File > Open local file)" % (
        PROG, scans, args.mcap, ", ".join("%s %d" % kv for kv in sorted(counts.items()))))
    return 0


if __name__ == "__main__":
    sys.exit(main())

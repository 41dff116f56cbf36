"""slant-export end to end: a simulated flight through the real slant-replay into
MCAP, read back with the `mcap` reader and Foxglove's protobuf schemas; channels,
schemas, message counts and values against slant-replay's CSV and --final JSON.

Run by ctest with the project venv's Python; SLANT_BINARY_DIR names the build."""
import csv
import json
import math
import os
import struct
import subprocess
import sys
import tempfile
import unittest

from mcap.reader import make_reader

BIN = os.path.join(os.environ["SLANT_BINARY_DIR"], "bin")
SOURCE = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
SCENARIO = os.path.join(SOURCE, "scenarios", "imav2010.toml")

EXPECTED = {  # topic: (schema name, schema encoding, message encoding)
    "/tf": ("foxglove.FrameTransform", "protobuf", "protobuf"),
    "/slant/scan": ("foxglove.LaserScan", "protobuf", "protobuf"),
    "/slant/points": ("foxglove.PointCloud", "protobuf", "protobuf"),
    "/slant/boxes": ("foxglove.SceneUpdate", "protobuf", "protobuf"),
    "/slant/gate": ("foxglove.SceneUpdate", "protobuf", "protobuf"),
    "/slant/ground": ("foxglove.SceneUpdate", "protobuf", "protobuf"),
    "/slant/height": ("slant.Height", "jsonschema", "json"),
    "/slant/height_status": ("slant.HeightStatus", "jsonschema", "json"),
    "/slant/gate_state": ("slant.GateState", "jsonschema", "json"),
    "/slant/health": ("slant.Health", "jsonschema", "json"),
}


def run(*args, check=True):
    proc = subprocess.run(list(args), capture_output=True, text=True, timeout=300)
    if check and proc.returncode != 0:
        raise AssertionError(f"{args} exited {proc.returncode}: {proc.stderr}")
    return proc


def rotate(q, v):
    """v rotated by the unit quaternion q = (w, x, y, z)."""
    w, x, y, z = q
    m = ((1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)),
         (2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)),
         (2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)))
    return [sum(m[i][k] * v[k] for k in range(3)) for i in range(3)]


def wxyz(q):
    return (q.w, q.x, q.y, q.z)


class Export(unittest.TestCase):
    @classmethod
    def setUpClass(cls):
        from foxglove_schemas_protobuf.FrameTransform_pb2 import FrameTransform
        from foxglove_schemas_protobuf.LaserScan_pb2 import LaserScan
        from foxglove_schemas_protobuf.PointCloud_pb2 import PointCloud
        from foxglove_schemas_protobuf.SceneUpdate_pb2 import SceneUpdate
        decoders = {"foxglove.FrameTransform": FrameTransform, "foxglove.LaserScan": LaserScan,
                    "foxglove.PointCloud": PointCloud, "foxglove.SceneUpdate": SceneUpdate}
        cls.tmp = tempfile.TemporaryDirectory()
        d = cls.tmp.name
        cls.slog, cls.mcap = os.path.join(d, "f.slog"), os.path.join(d, "f.mcap")
        run(os.path.join(BIN, "slant-sim"), SCENARIO, "--out", cls.slog)
        csv_path, final_path = os.path.join(d, "r.csv"), os.path.join(d, "final.json")
        run(os.path.join(BIN, "slant-replay"), cls.slog, "--csv", csv_path, "--final", final_path)
        with open(csv_path, newline="") as f:
            cls.rows = list(csv.DictReader(f))
        with open(final_path) as f:
            cls.final = json.load(f)
        cls.export = run(os.path.join(BIN, "slant-export"), cls.slog, "--mcap", cls.mcap)
        with open(cls.mcap, "rb") as f:
            reader = make_reader(f)
            cls.summary = reader.get_summary()
            cls.metadata = {m.name: dict(m.metadata) for m in reader.iter_metadata()}
            cls.messages = {}
            for schema, channel, message in reader.iter_messages(log_time_order=True):
                if schema.encoding == "protobuf":
                    value = decoders[schema.name]()
                    value.ParseFromString(message.data)
                else:
                    value = json.loads(message.data)
                cls.messages.setdefault(channel.topic, []).append((message.log_time, value))

    @classmethod
    def tearDownClass(cls):
        cls.tmp.cleanup()

    def test_channels_and_schemas(self):
        found = {}
        for channel in self.summary.channels.values():
            schema = self.summary.schemas[channel.schema_id]
            found[channel.topic] = (schema.name, schema.encoding, channel.message_encoding)
        self.assertEqual(found, EXPECTED)
        self.assertIn("slant", self.metadata)
        self.assertIn("kappa_deg", self.metadata["slant"]["recording_meta"])
        self.assertEqual(self.metadata["slant"]["gate_method"], "tracker")

    def test_message_counts(self):
        scans = len(self.rows)
        self.assertEqual(scans, 480)
        counts = {self.summary.channels[i].topic: n
                  for i, n in self.summary.statistics.channel_message_counts.items()}
        with_pose = sum(1 for r in self.rows if r["nav_n"] != "")
        for topic in EXPECTED:
            want = 2 * scans + with_pose if topic == "/tf" else scans
            self.assertEqual(counts[topic], want, topic)
        self.assertIn("480 scans", self.export.stdout)

    def test_times_are_the_recordings(self):
        times = [t for t, _ in self.messages["/slant/height"]]
        for t, row in zip(times, self.rows):
            self.assertAlmostEqual(t / 1e9, float(row["t_s"]), places=6)

    def test_height_sigma_and_validity_match_the_csv(self):
        for (_, h), (_, v), row in zip(self.messages["/slant/height"], self.messages["/slant/height_status"],
                                       self.rows):
            self.assertEqual(h["valid"], row["height_valid"] == "1")
            self.assertEqual(v["reason"], row["height_status"])
            self.assertEqual(h["source"], row["height_source"])
            if h["valid"]:
                self.assertAlmostEqual(h["height_m"], float(row["height_m"]), places=4)
                self.assertAlmostEqual(h["sigma_m"], float(row["height_sigma_m"]), places=4)
                self.assertAlmostEqual(h["upper_m"] - h["lower_m"], 2 * h["sigma_m"], places=6)
        # The flight is at about 3 m: a few values, as plotted.
        mid = self.messages["/slant/height"][240][1]
        self.assertTrue(2.8 < mid["height_m"] < 3.2 and 0 < mid["sigma_m"] < 0.3, mid)

    def test_gate_state_matches_the_csv(self):
        confirmed = 0
        for (_, g), row in zip(self.messages["/slant/gate_state"], self.rows):
            self.assertEqual(g["state"], row["tracker_state"])
            self.assertEqual(g["found"], row["gate_found"] == "1")
            if g["found"]:
                self.assertAlmostEqual(g["width_m"], float(row["gate_width_m"]), places=4)
                self.assertEqual(g["hits"], int(row["gate_hits"]))
                confirmed += 1
        self.assertGreater(confirmed, 0)
        # The scene entity of the last scan with a gate: both pillars, centre, waypoint, state.
        last = [u for _, u in self.messages["/slant/gate"] if len(u.entities)][-1].entities[0]
        row = [r for r in self.rows if r["gate_found"] == "1"][-1]
        self.assertEqual(len(last.cylinders), 2)
        self.assertAlmostEqual(last.cylinders[0].pose.position.x, float(row["gate_left_n"]), places=3)
        self.assertAlmostEqual(last.cylinders[1].pose.position.y, float(row["gate_right_e"]), places=3)
        self.assertAlmostEqual(last.spheres[0].pose.position.x, float(row["gate_n"]), places=3)
        meta = {kv.key: kv.value for kv in last.metadata}
        self.assertEqual(meta["state"], row["tracker_state"])
        waypoint = last.spheres[1].pose.position
        self.assertLess(waypoint.z, -1.0)  # above the ground (NED)

    def test_point_classes_match_the_csv(self):
        for (_, cloud), row in zip(self.messages["/slant/points"], self.rows):
            self.assertEqual(cloud.frame_id, "ned")
            self.assertEqual([f.name for f in cloud.fields], ["x", "y", "z", "class", "step"])
            classes = [cloud.data[i + 12] for i in range(0, len(cloud.data), cloud.point_stride)]
            self.assertEqual(classes.count(0), int(row["ground_points"]))
            self.assertEqual(classes.count(1), int(row["obstacle_points"]))

    def test_boxes_with_hits_match_the_final_state(self):
        _, last = self.messages["/slant/boxes"][-1]
        got = {}
        for e in last.entities:
            meta = {kv.key: kv.value for kv in e.metadata}
            got[int(meta["id"])] = (int(meta["hits"]), e.cubes[0])
        want = {b["id"]: b for b in self.final["boxes"]}
        self.assertEqual(set(got), set(want))
        self.assertGreater(len(want), 0)
        for box_id, (hits, cube) in got.items():
            self.assertEqual(hits, want[box_id]["hits"])
            centre = [(a + b) / 2 for a, b in zip(want[box_id]["min"], want[box_id]["max"])]
            self.assertAlmostEqual(cube.pose.position.x, centre[0], places=2)
            self.assertAlmostEqual(cube.pose.position.z, centre[2], places=2)
        # Box counts per scan as the CSV says, and the gone boxes are deleted.
        alive = set()
        for (_, update), row in zip(self.messages["/slant/boxes"], self.rows):
            for d in update.deletions:
                alive.discard(d.id)
            alive |= {e.id for e in update.entities}
            self.assertEqual(len(update.entities), int(row["boxes"]))
            self.assertEqual(len(alive), int(row["boxes"]))

    def test_frames_carry_the_laser_scan_onto_the_points(self):
        """world -> ned -> body -> laser: each LaserScan ray, carried through the
        transforms, lands on the classified point of its step, to within how far
        the aircraft flew between the step and the sweep's middle (the pipeline
        moves each ray's position on with the velocity, the frames are the
        middle's)."""
        speed_mps, step_s, middle = 5.0, 25e-3 / 1440, 540  # scenarios/imav2010.toml, the UTM-30LX's sweep
        tf = {}
        for t, m in self.messages["/tf"]:
            tf.setdefault(t, {})[m.child_frame_id] = m
        self.assertEqual(self.messages["/tf"][0][1].parent_frame_id, "world")
        checked = 0
        for (t, scan), (_, cloud) in list(zip(self.messages["/slant/scan"], self.messages["/slant/points"]))[::40]:
            self.assertEqual(scan.frame_id, "laser")
            body, laser = tf[t]["body"], tf[t]["laser"]
            self.assertEqual((body.parent_frame_id, laser.parent_frame_id), ("ned", "body"))
            n = len(scan.ranges)
            inc = (scan.end_angle - scan.start_angle) / (n - 1)
            for i in range(0, len(cloud.data), cloud.point_stride * 25):
                x, y, z, _, step = struct.unpack_from("<fffBxH", cloud.data, i)
                r = scan.ranges[step]
                a = scan.start_angle + step * inc
                p_laser = [r * math.cos(a), r * math.sin(a), 0.0]
                lt, bt = laser.translation, body.translation
                p_body = [c + o for c, o in zip(rotate(wxyz(laser.rotation), p_laser), (lt.x, lt.y, lt.z))]
                p_ned = [c + o for c, o in zip(rotate(wxyz(body.rotation), p_body), (bt.x, bt.y, bt.z))]
                moved = speed_mps * abs(step - middle) * step_s
                self.assertLess(math.dist(p_ned, (x, y, z)), 0.01 + moved, (step, p_ned, (x, y, z)))
                checked += 1
        self.assertGreater(checked, 100)
        self.assertTrue(math.isnan(self.messages["/slant/scan"][0][1].ranges[0]))  # no return

    def test_ground_plane_and_health(self):
        planes = [u for _, u in self.messages["/slant/ground"] if len(u.entities)]
        self.assertGreater(len(planes), 400)
        tri = planes[-1].entities[0].triangles[0]
        self.assertEqual(len(tri.points), 6)
        self.assertLess(max(abs(p.z) for p in tri.points), 0.5)  # flat ground at d = 0
        _, health = self.messages["/slant/health"][-1]
        self.assertEqual(health["scans_processed"], len(self.rows))
        self.assertEqual(health["scans_rejected"], 0)
        self.assertEqual(health["boxes_alive"], int(self.rows[-1]["boxes"]))


class DaemonRecording(unittest.TestCase):
    def test_slantd_health_and_events(self):
        """A recording slantd made (--record) also has what it sent (SLANT_HEALTH,
        about once a second) and its events: /slantd/health and /slantd/events."""
        sys.path.insert(0, os.path.join(os.environ["SLANT_BINARY_DIR"], "mavlink-py"))
        import slant_dialect
        with tempfile.TemporaryDirectory() as d:
            slog, mcap = os.path.join(d, "d.slog"), os.path.join(d, "d.mcap")
            run(os.path.join(BIN, "slantd"), "--sim", SCENARIO, "--duration", "4", "--record", slog, "--quiet")
            sent = []
            with open(slog, "rb") as f:
                data = f.read()
            pos = 16 + struct.unpack_from("<I", data, 12)[0] + 4
            parser = slant_dialect.MAVLink(None)
            while pos + 24 <= len(data):
                channel = data[pos + 4]
                t_ns, n = struct.unpack_from("<qI", data, pos + 8)
                if channel == 4:
                    sent += [(t_ns, m) for m in parser.parse_buffer(data[pos + 20:pos + 20 + n]) or []
                             if m.get_type() == "SLANT_HEALTH"]
                pos += 24 + n
            self.assertGreaterEqual(len(sent), 2)
            run(os.path.join(BIN, "slant-export"), slog, "--mcap", mcap)
            with open(mcap, "rb") as f:
                reader = make_reader(f)
                got = [(m.log_time, json.loads(m.data)) for _, _, m in reader.iter_messages(topics=["/slantd/health"])]
            with open(mcap, "rb") as f:
                events = list(make_reader(f).iter_messages(topics=["/slantd/events"]))
            self.assertEqual(len(got), len(sent))
            for (t, h), (t_sent, m) in zip(got, sent):
                self.assertEqual(t, t_sent)
                self.assertEqual(h["scans_processed"], m.scans_processed)
                self.assertEqual(h["deadline_misses"], m.deadline_misses)
                self.assertIn(h["scanner_state"], ("connecting", "starting", "streaming"))
            self.assertEqual(got[-1][1]["scanner_state"], "streaming")
            self.assertGreaterEqual(len(events), 2)  # started, stopped
            self.assertEqual(events[0][0].name, "foxglove.Log")
            png = os.path.join(d, "d.png")  # the picture of it too
            run(sys.executable, os.path.join(SOURCE, "tools", "export", "render.py"), mcap, "--png", png)
            self.assertGreater(os.path.getsize(png), 10000)


class Render(unittest.TestCase):
    def test_picture_from_the_mcap_contents(self):
        """tools/export/render.py draws the README's picture from an exported file."""
        with tempfile.TemporaryDirectory() as d:
            slog, mcap, png = (os.path.join(d, n) for n in ("f.slog", "f.mcap", "f.png"))
            run(os.path.join(BIN, "slant-sim"), SCENARIO, "--out", slog)
            run(os.path.join(BIN, "slant-export"), slog, "--mcap", mcap)
            csv_path = os.path.join(d, "r.csv")
            run(os.path.join(BIN, "slant-replay"), slog, "--csv", csv_path)
            with open(csv_path, newline="") as f:
                rows = list(csv.DictReader(f))
            confirmed = next(float(r["t_s"]) for r in rows if r["tracker_state"] == "confirmed")
            proc = run(sys.executable, os.path.join(SOURCE, "tools", "export", "render.py"), mcap, "--png", png)
            # By default a second after the gate was confirmed.
            self.assertIn("at t = %.2f s" % (confirmed - float(rows[0]["t_s"]) + 1.0), proc.stdout)
            with open(png, "rb") as f:
                head = f.read(24)
            self.assertEqual(head[:8], b"\x89PNG\r\n\x1a\n")
            self.assertEqual(struct.unpack(">II", head[16:24]), (1170, 594))


class Cli(unittest.TestCase):
    def test_help_usage_and_failures(self):
        exe = os.path.join(BIN, "slant-export")
        proc = run(exe, "--help")
        self.assertIn("--mcap", proc.stdout)
        self.assertEqual(run(exe, check=False).returncode, 2)
        self.assertEqual(run(exe, "x.slog", check=False).returncode, 2)  # --mcap missing
        with tempfile.TemporaryDirectory() as d:
            proc = run(exe, "/nonexistent/x.slog", "--mcap", os.path.join(d, "x.mcap"), check=False)
            self.assertEqual(proc.returncode, 1)
            self.assertEqual(proc.stderr, "slant-export: /nonexistent/x.slog: no such recording\n")
            bad = os.path.join(d, "bad.slog")
            with open(bad, "wb") as f:
                f.write(b"not a recording at all")
            proc = run(exe, bad, "--mcap", os.path.join(d, "x.mcap"), check=False)
            self.assertEqual(proc.returncode, 1)
            self.assertEqual(len(proc.stderr.splitlines()), 1, proc.stderr)
            self.assertIn(bad, proc.stderr)
            # A damaged stretch: said in one line, and the export goes on past it.
            slog = os.path.join(d, "f.slog")
            run(os.path.join(BIN, "slant-sim"), SCENARIO, "--out", slog)
            with open(slog, "r+b") as f:
                f.seek(800_000)
                f.write(b"\xff" * 64)
            proc = run(exe, slog, "--mcap", os.path.join(d, "damaged.mcap"))
            self.assertRegex(proc.stderr, r"^slant-export: .*f\.slog.*byte \d+")
            self.assertRegex(proc.stdout, r"slant-export: 4[67]\d scans")
            config = os.path.join(d, "bad.toml")
            with open(config, "w") as f:
                f.write("[bogus]\nx = 1\n")
            proc = run(exe, slog, "--mcap", os.path.join(d, "x.mcap"), "--config", config, check=False)
            self.assertEqual(proc.returncode, 1)
            self.assertEqual(len(proc.stderr.splitlines()), 1, proc.stderr)
            self.assertIn(config + ":1: key 'bogus'", proc.stderr)


if __name__ == "__main__":
    unittest.main(argv=sys.argv[:1] + sys.argv[1:], verbosity=2)

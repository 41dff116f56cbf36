"""The gate tracker on simulated flights through the real onboard code
(slant-sim, then slant-replay in the default mode): traps that look like a
gate's pillars for a while must not hide or replace the real gate.

Run by ctest with the project venv's Python; SLANT_BINARY_DIR names the build."""
import json
import math
import os
import subprocess
import tempfile
import unittest

from test_height_flights import BIN, SOURCE, fly


def gate_scans(rows, centre_ne=(0.0, 0.0), width_m=6.0):
    """(scans reporting a wrong gate, distance ahead of the first right one)."""
    wrong, first = 0, None
    for t, r in rows:
        if r["gate_found"] != "1":
            continue
        off = math.hypot(float(r["gate_n"]) - centre_ne[0], float(r["gate_e"]) - centre_ne[1])
        if off > 0.5 or abs(float(r["gate_width_m"]) - width_m) > 0.6:
            wrong += 1
        elif first is None:
            first = math.hypot(float(t["n"]) - centre_ne[0], float(t["e"]) - centre_ne[1])
    return wrong, first


class GateFlights(unittest.TestCase):
    @classmethod
    def setUpClass(cls):
        cls.work = tempfile.TemporaryDirectory()

    @classmethod
    def tearDownClass(cls):
        cls.work.cleanup()

    def test_rough_ground_makes_no_gate(self):
        # Far ahead the attitude noise moves whole scan lines by tenths of a
        # metre: bumps of the pasture pile up into columns that look tall.
        wrong, first = gate_scans(fly("rough", self.work.name))
        self.assertEqual(wrong, 0)
        self.assertIsNotNone(first)
        self.assertGreater(first, 15.0)  # the falling ground carries the scan line ~20 m ahead

    def test_fence_posts_are_dropped_and_the_gate_is_found_in_time(self):
        rows = fly("decoys-posts", self.work.name)
        wrong, first = gate_scans(rows)
        # They look like pillars until the scan line has passed over their
        # tops (14 m to 11 m before them), then are dropped once the sweep has
        # looked at them for 40 scans more: about 70 scans, not until passed.
        self.assertLess(wrong, 100)
        self.assertIsNotNone(first)
        self.assertGreater(first, 12.0)  # as early as without them (imav2010: 12.8 m)

    def test_waypoint_stands_passage_height_above_the_ground_under_heavy_noise(self):
        # 2 deg of attitude noise: a scan's plane, fitted to its line 14 m
        # ahead, is off by metres at the gate once the line is past it; the
        # ground under the pillars, as the scans that hit their bases saw it,
        # is not. The field is flat and level at down 0: the waypoint at -3 m.
        slog, stream = (os.path.join(self.work.name, "hn" + ext) for ext in (".slog", ".jsonl"))
        for args in ([os.path.join(BIN, "slant-sim"), os.path.join(SOURCE, "scenarios", "heavy-noise.toml"),
                      "--out", slog],
                     [os.path.join(BIN, "slant-replay"), slog, "--stream", stream]):
            proc = subprocess.run(args, capture_output=True, text=True, timeout=300)
            self.assertEqual(proc.returncode, 0, proc.stderr)
        downs = []
        with open(stream) as f:
            for line in f:
                gate = json.loads(line).get("gate") or {}
                if gate.get("found"):
                    downs.append(gate["waypoint_ned"][2])
        self.assertGreater(len(downs), 100)
        self.assertLess(max(abs(d + 3.0) for d in downs), 0.4)


if __name__ == "__main__":
    unittest.main()

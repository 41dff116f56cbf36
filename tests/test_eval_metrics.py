"""Known answers for the evaluation's scoring and readers (tools/eval/slant_eval).

Run: .venv/bin/python tests/test_eval_metrics.py [-k NAME]
"""

import math
import sys
import tempfile
import tomllib
import unittest
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO / "tools" / "eval"))

from slant_eval import configs, data, metrics  # noqa: E402

GATE = metrics.GateTruth(np.array([0.0, -3.0]), np.array([0.0, 3.0]))


class HeightStats(unittest.TestCase):
    def test_rmse_max_and_terrain_subset(self):
        s = metrics.height_stats([3.0, 3.0, 3.0, 3.0], [3.1, 2.9, math.nan, 3.2], [1, 1, 0, 1],
                                 ["scan", "terrain", "none", "terrain"])
        self.assertEqual(s["scans"], 4)
        self.assertEqual(s["valid_scans"], 3)
        self.assertAlmostEqual(s["valid_fraction"], 0.75)
        self.assertAlmostEqual(s["rmse_m"], math.sqrt(0.02), places=9)
        self.assertAlmostEqual(s["max_m"], 0.2, places=9)
        self.assertAlmostEqual(s["mean_m"], (0.1 - 0.1 + 0.2) / 3, places=9)
        self.assertEqual(s["terrain_scans"], 2)
        self.assertAlmostEqual(s["terrain_rmse_m"], math.sqrt((0.01 + 0.04) / 2), places=9)
        self.assertAlmostEqual(s["source_share"]["terrain"], 2 / 3)
        self.assertAlmostEqual(s["source_share"]["scan"], 1 / 3)

    def test_no_valid_scan_gives_nan_not_zero(self):
        s = metrics.height_stats([3.0, 3.0], [math.nan, math.nan], [0, 0], ["none", "none"])
        self.assertEqual(s["valid_fraction"], 0.0)
        self.assertTrue(math.isnan(s["rmse_m"]))
        self.assertTrue(math.isnan(s["terrain_rmse_m"]))

    def test_p95_of_a_ramp(self):
        err = np.arange(1, 101) / 100.0  # 0.01 .. 1.00
        s = metrics.height_stats(np.zeros(100), err, np.ones(100), ["scan"] * 100)
        self.assertAlmostEqual(s["p95_m"], np.percentile(err, 95))
        self.assertAlmostEqual(s["p95_m"], 0.9505, places=9)


class Gate(unittest.TestCase):
    def test_right_and_wrong_by_centre_and_width(self):
        found = [1, 1, 1, 0, 1]
        n = [0.4, 0.6, 0.0, math.nan, 0.0]
        e = [0.0, 0.0, 0.0, math.nan, 0.3]
        w = [6.0, 6.0, 5.3, math.nan, 6.55]
        right, wrong = metrics.right_and_wrong(found, n, e, w, GATE)
        self.assertEqual(right.tolist(), [True, False, False, False, True])
        self.assertEqual(wrong.tolist(), [False, True, True, False, False])

    def test_along_track_distance_is_negative_once_passed(self):
        pos = np.array([[-10.0, 0.0], [2.0, 0.0], [-3.0, 4.0]])
        heading = np.array([[1.0, 0.0], [1.0, 0.0], [1.0, 0.0]])
        d = metrics.along_track_to_gate_m(pos, heading, GATE)
        np.testing.assert_allclose(d, [10.0, -2.0, 5.0])

    def test_headings_from_positions_keep_direction_in_a_hover(self):
        pos = np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 0.0], [1.0, 2.0]])
        np.testing.assert_allclose(metrics.headings(pos), [[1, 0], [1, 0], [0, 1], [0, 1]])

    def test_first_right_gate(self):
        det = metrics.first_right_gate(np.array([5, 6, 7]), np.array([0.1, 0.2, 0.3]),
                                       [False, True, True], np.array([14.0, 13.5, 13.0]))
        self.assertTrue(det.found)
        self.assertEqual(det.scan, 6)
        self.assertAlmostEqual(det.distance_m, 13.5)
        self.assertFalse(metrics.first_right_gate([1], [0.1], [False], [3.0]).found)

    def test_candidate_stats_counts_distinct_gates_and_increases(self):
        cand = [0, 2, 3, 1, 4]
        found = [0, 1, 1, 1, 1]
        n = [math.nan, 8.0, -4.0, 0.0, 8.3]
        e = [math.nan, 4.0, -14.0, 0.0, 4.0]
        w = [math.nan, 6.0, 6.0, 6.0, 6.0]
        right, wrong = metrics.right_and_wrong(found, n, e, w, GATE)
        passed = [False, False, False, False, True]
        s = metrics.candidate_stats(cand, found, n, e, w, right, wrong, passed)
        self.assertEqual(s.peak_per_scan, 4)
        self.assertEqual(s.appeared_lower_bound, 2 + 1 + 3)
        self.assertEqual(s.distinct_chosen, 3)  # (8, 4) seen twice, as it moved 0.3 m
        self.assertEqual(s.wrong_chosen_before_right, 2)
        self.assertEqual(s.wrong_scans, 3)
        self.assertEqual(s.wrong_scans_before_passing, 2)


class Pillars(unittest.TestCase):
    SCENARIO = {
        "ground": {"slope_deg": 5.0, "slope_dir_deg": 0.0},
        "gate": {"left": [10.0, -3.0], "right": [10.0, 3.0]},
        "object": [
            {"kind": "box", "center": [10.0, -3.0], "size": [0.1, 0.1, 6.0]},
            {"kind": "box", "center": [10.0, 3.0], "size": [0.1, 0.1, 6.0]},
            {"kind": "box", "center": [5.0, 8.0], "size": [0.3, 0.3, 6.0]},
        ],
    }

    def test_ground_height_on_a_slope(self):
        self.assertAlmostEqual(metrics.ground_height_m(self.SCENARIO["ground"], 10.0, 7.0), 10 * math.tan(math.radians(5)))
        self.assertAlmostEqual(metrics.ground_height_m({"slope_deg": 5.0, "slope_dir_deg": 90.0}, 10.0, 2.0),
                               2 * math.tan(math.radians(5)))
        self.assertEqual(metrics.ground_height_m({}, 3.0, 4.0), 0.0)

    def test_pillars_are_the_boxes_at_the_gate_points(self):
        pillars = metrics.pillar_objects(self.SCENARIO)
        self.assertEqual([p["name"] for p in pillars], ["left", "right"])
        self.assertAlmostEqual(pillars[0]["ground_m"], 10 * math.tan(math.radians(5)))

    def test_match_takes_the_box_with_most_hits_and_counts_pieces(self):
        pillar = metrics.pillar_objects(self.SCENARIO)[0]
        g = pillar["ground_m"]  # 0.875 m above the datum: d = -0.875 at the foot
        boxes = [
            {"min": [9.9, -3.2, -g - 3.6], "max": [10.1, -2.8, -g - 0.15], "centroid": [10.03, -2.96, -g - 2.4],
             "hits": 700},
            {"min": [9.95, -3.1, -g - 0.4], "max": [10.0, -2.9, -g - 0.1], "centroid": [9.97, -3.0, -g - 0.3],
             "hits": 30},
            {"min": [4.9, 7.9, -6.0], "max": [5.1, 8.1, 0.0], "centroid": [5.0, 8.0, -3.0], "hits": 2000},
        ]
        m = metrics.match_pillar_box(boxes, pillar)
        self.assertEqual(m["hits"], 700)
        self.assertEqual(m["pieces"], 2)
        self.assertAlmostEqual(m["horizontal_error_m"], 0.05, places=9)
        self.assertAlmostEqual(m["bottom_above_ground_m"], 0.15, places=9)
        np.testing.assert_allclose(m["size"], [0.2, 0.4, 3.45], atol=1e-9)
        self.assertIsNone(metrics.match_pillar_box(boxes[2:], pillar))


class Readers(unittest.TestCase):
    def setUp(self):
        self.dir = tempfile.TemporaryDirectory()
        self.path = Path(self.dir.name)

    def tearDown(self):
        self.dir.cleanup()

    def test_final_json_with_nan_and_empty_boxes(self):
        f = self.path / "final.json"
        f.write_text('{"boxes": [{"min": [0,0,0], "max": [0,0,0], "centroid": [-nan, nan, -nan], "hits": 0},\n'
                     '{"min": [1,2,-3], "max": [1.1,2.1,0], "centroid": [1.05, 2.05, -1.5], "hits": 12}],\n'
                     '"gate": null, "scans": 3, "scans_rejected": 0}\n')
        final = data.read_final(f)
        self.assertEqual(len(final["boxes"]), 1)
        self.assertEqual(final["boxes"][0]["hits"], 12)
        self.assertIsNone(final["gate"])

    def test_final_json_error_names_file_and_byte(self):
        f = self.path / "bad.json"
        f.write_text('{"boxes": [}')
        with self.assertRaisesRegex(data.DataError, r"bad\.json: byte 11: "):
            data.read_final(f)

    def test_csv_error_names_line_and_column(self):
        f = self.path / "r.csv"
        f.write_text(",".join(data.TRUTH_COLUMNS) + "\n" + "0.1,0,1,2,3,0,0,0,3\n" + "0.2,1,1,x,3,0,0,0,3\n")
        with self.assertRaisesRegex(data.DataError, r"r\.csv: line 3: column 'e': not a number: 'x'"):
            data.read_truth(f)

    def test_csv_missing_column(self):
        f = self.path / "r.csv"
        f.write_text("t_s,scan\n0.1,0\n")
        with self.assertRaisesRegex(data.DataError, r"line 1: missing column\(s\) height_m"):
            data.read_replay(f)

    def test_replay_csv_empty_cells_are_nan_and_join_on_scan(self):
        f = self.path / "r.csv"
        f.write_text(",".join(data.REPLAY_COLUMNS + ["height_source"]) + "\n"
                     "0.1,1,2.95,1,400,0,0,0,,,,,scan\n0.2,2,,0,0,0,0,0,,,,,none\n")
        r = data.read_replay(f)
        self.assertTrue(math.isnan(r["height_m"][1]))
        self.assertEqual(r["height_source"].tolist(), ["scan", "none"])
        truth = {"scan": np.array([0.0, 1.0, 2.0])}
        ti, ri = data.join_on_scan(truth, r)
        self.assertEqual(ti.tolist(), [1, 2])
        self.assertEqual(ri.tolist(), [0, 1])

    def test_ascii_ply(self):
        f = self.path / "p.ply"
        f.write_text("ply\nformat ascii 1.0\nelement vertex 000000000002\nproperty float x\nproperty float y\n"
                     "property float z\nproperty uchar red\nproperty uchar green\nproperty uchar blue\n"
                     "property uchar obstacle\nend_header\n1.0 2.0 0.5 40 170 40 0\n3.0 -3.0 2.0 220 40 40 1\n")
        pts, obstacle = data.read_ply(f)
        np.testing.assert_allclose(pts, [[1, 2, 0.5], [3, -3, 2]])
        self.assertEqual(obstacle.tolist(), [False, True])


class Configs(unittest.TestCase):
    def test_mode_file_with_a_hit_threshold_on_top(self):
        with tempfile.TemporaryDirectory() as d:
            out = configs.with_overrides(REPO / "tools" / "eval" / "paper.toml", {"gate": {"min_hits": 4}},
                                         Path(d) / "paper-hits4.toml")
            with open(out, "rb") as f:
                t = tomllib.load(f)
        self.assertEqual(t["gate"]["min_hits"], 4)
        self.assertEqual(t["gate"]["distance_m"], 6.0)
        self.assertEqual(t["height"]["method"], "paper")
        self.assertIs(t["pipeline"]["deskew"], False)

    def test_empty_mode_file_gets_a_table(self):
        with tempfile.TemporaryDirectory() as d:
            out = configs.with_overrides(REPO / "tools" / "eval" / "ours.toml", {"gate": {"min_hits": 0}},
                                         Path(d) / "ours-hits0.toml")
            self.assertIn("[gate]\nmin_hits = 0\n", out.read_text())


if __name__ == "__main__":
    unittest.main()

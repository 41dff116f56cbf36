"""The evaluation end to end, quick: tools/eval/run.py --quick on the IMAV 2010
scenario through the real slant-sim and slant-replay of a build, then checks
that the numbers it prints and writes are physically sane and the report exists.

Run: SLANT_BINARY_DIR=build .venv/bin/python tests/test_eval.py
"""

import json
import os
import re
import subprocess
import sys
import tempfile
import unittest
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
BUILD = Path(os.environ.get("SLANT_BINARY_DIR", REPO / "build"))


class QuickEvaluation(unittest.TestCase):
    @classmethod
    def setUpClass(cls):
        cls.tmp = tempfile.TemporaryDirectory(prefix="eval-quick-", dir=BUILD if BUILD.is_dir() else None)
        cls.out = Path(cls.tmp.name) / "report"
        proc = subprocess.run(
            [sys.executable, str(REPO / "tools" / "eval" / "run.py"), "--quick", "--build", str(BUILD),
             "--out", str(cls.out), "--work", str(Path(cls.tmp.name) / "work"), "--seeds", "2"],
            capture_output=True, text=True, timeout=120)
        cls.proc = proc
        cls.summary = json.loads((cls.out / "summary.json").read_text()) if (cls.out / "summary.json").is_file() else None

    @classmethod
    def tearDownClass(cls):
        cls.tmp.cleanup()

    def test_runs_without_problems(self):
        self.assertEqual(self.proc.returncode, 0, self.proc.stderr[-2000:])
        self.assertIsNotNone(self.summary)
        self.assertEqual(self.summary["errors"], [])
        self.assertIn("paper", self.summary["modes"])
        self.assertIn("ours", self.summary["modes"])
        self.assertEqual(self.summary["scenarios"], ["imav2010"])

    def test_prints_the_target_tables(self):
        self.assertIn("the paper's method targets:", self.proc.stdout)
        self.assertIn("beyond the paper targets:", self.proc.stdout)
        # e.g. "imav2010 paper: valid 100.0 %, RMSE 0.065 m, max 0.226 m, p95 0.137 m; gate right at 12.5 m"
        lines = re.findall(r"^imav2010 (\w+): valid ([\d.]+) %, RMSE ([\d.]+) m, max ([\d.]+) m, p95 ([\d.]+) m; "
                           r"gate right at ([-\d.]+) m$", self.proc.stdout, re.M)
        self.assertEqual(sorted(m for m, *_ in lines), sorted(self.summary["modes"]))
        for mode, valid, rmse, mx, p95, dist in lines:
            with self.subTest(mode=mode):
                # The terrain method gives no height until the ground below is known (~2 s of 12).
                self.assertGreater(float(valid), 75.0)
                self.assertTrue(0.003 < float(rmse) < 0.3, rmse)  # noise is there, but not metres of error
                self.assertLessEqual(float(p95), float(mx))
                # The scan line meets the ground ~14 m ahead at 3 m and kappa 12 deg: no pillar can be seen earlier.
                self.assertTrue(5.0 < float(dist) < 14.6, dist)

    def test_height_numbers_are_consistent(self):
        for mode in self.summary["modes"]:
            h = self.summary["runs"][f"imav2010/{mode}"]["height"]
            with self.subTest(mode=mode):
                self.assertEqual(h["scans"], 480)  # 60 m at 5 m/s, 40 scans/s
                self.assertLessEqual(h["rmse_m"], h["max_m"])
                self.assertLessEqual(h["p95_m"], h["max_m"])
                self.assertLessEqual(abs(h["mean_m"]), h["rmse_m"] + 1e-12)
                self.assertAlmostEqual(sum(h["source_share"].values()), 1.0, places=9)
        self.assertEqual(self.summary["runs"]["imav2010/paper"]["height"]["source_share"], {"scan": 1.0})

    def test_height_over_further_seeds(self):
        seeds = self.summary["seeds"]
        self.assertEqual((seeds["mode"], seeds["further"]), ("ours", 2))
        h = seeds["scenarios"]["imav2010"]
        self.assertEqual(h["runs"], 3)  # its own seed and two more
        self.assertEqual(h["valid_scans"], 3 * 480)
        own = self.summary["runs"]["imav2010/ours"]["height"]
        self.assertGreaterEqual(h["max_m"], own["max_m"])  # the worst of its seeds
        self.assertTrue(0.003 < h["rmse_m"] < 0.3, h["rmse_m"])
        self.assertTrue(0.5 < h["within_2sigma"] <= 1.0, h["within_2sigma"])
        self.assertEqual(seeds["pooled"]["valid_scans"], h["valid_scans"])
        report = (self.out / "report.md").read_text()
        self.assertIn("## Height over 3 seeds of every scenario (ours)", report)
        self.assertRegex(report, r"\| imav2010 \| flat \| 3 \| 100\.0 % \| 0\.\d{3} \|")

    def test_pillars_found_near_the_truth(self):
        for mode in self.summary["modes"]:
            pillars = self.summary["runs"][f"imav2010/{mode}"]["pillars"]
            with self.subTest(mode=mode):
                self.assertEqual([p["name"] for p in pillars], ["left", "right"])
                for p in pillars:
                    self.assertIsNotNone(p["horizontal_error_m"])
                    self.assertLess(p["horizontal_error_m"], 0.3)

    def test_hit_threshold_sweep(self):
        for mode, rows in self.summary["sweeps"]["imav2010"].items():
            with self.subTest(mode=mode):
                self.assertEqual([r["hits"] for r in rows], [0, 10, 20, 30, 40])
                # More hits needed: no more candidates, and the gate is not found earlier.
                self.assertGreaterEqual(rows[0]["appeared_lower_bound"], rows[-1]["appeared_lower_bound"])
                self.assertGreaterEqual(rows[0]["appeared_lower_bound"], 1)
                d = [r["distance_m"] for r in rows]
                self.assertTrue(all(x is not None for x in d), d)
                self.assertGreaterEqual(d[0], d[-1])

    def test_height_availability_and_sigma_coverage(self):
        for mode in self.summary["modes"]:
            h = self.summary["runs"][f"imav2010/{mode}"]["height"]
            with self.subTest(mode=mode):
                # Level at 3 m over flat ground: every scan's downward rays meet the ground.
                self.assertTrue(h["ground_rays_known"])
                self.assertEqual(h["ground_scans"], 480)
                self.assertEqual(h["available_scans"], h["valid_scans"])
                self.assertAlmostEqual(h["availability"], h["valid_fraction"], places=12)
        for mode in self.summary["modes"]:
            h = self.summary["runs"][f"imav2010/{mode}"]["height"]
            # Coverage is not measured (None) exactly when no valid height claims a sigma.
            self.assertEqual(h["within_2sigma"] is None, h["sigma_scans"] == 0, mode)
            self.assertEqual(h["sigma_scans"] + h["sigma_missing_scans"], h["valid_scans"], mode)
        ours = self.summary["runs"]["imav2010/ours"]["height"]
        self.assertEqual(ours["sigma_missing_scans"], 0)
        # A sigma that means something: most errors within 2 sigma, at least as many within 3.
        self.assertGreater(ours["within_2sigma"], 0.8)
        self.assertGreaterEqual(ours["within_3sigma"], ours["within_2sigma"])
        ht = self.summary["height_targets"]
        self.assertEqual(ht["mode"], "ours")
        self.assertEqual(ht["classes"]["imav2010"]["class"], "flat")
        self.assertEqual(ht["pooled"]["ours"]["within_2sigma"], ours["within_2sigma"])  # one scenario
        for check in ht["scenarios"]["imav2010"].values():
            self.assertIn(check["status"], ("PASS", "FAIL"))
        self.assertIn("height targets (every scenario):", self.proc.stdout)
        report = (self.out / "report.md").read_text()
        self.assertIn("## Height: availability, error and σ coverage", report)
        self.assertIn("### Height: availability, accuracy and σ coverage (every scenario)", report)

    def test_targets_have_a_status_per_mode(self):
        self.assertEqual({t["group"] for t in self.summary["targets"]},
                         {"the paper's method", "beyond the paper", "height"})
        for t in self.summary["targets"]:
            for mode in self.summary["modes"]:
                self.assertIn(t["modes"][mode]["status"], ("PASS", "FAIL", "not measured"))
        flat = [t for t in self.summary["targets"] if t["what"].startswith("height RMSE, flat")
                and t["group"] == "the paper's method"]
        self.assertEqual(len(flat), 1)
        self.assertNotEqual(flat[0]["modes"]["paper"]["status"], "not measured")

    def test_speed_measured(self):
        for mode in self.summary["modes"]:
            s = self.summary["speed"][mode]
            self.assertEqual(s["scans"], 480)
            self.assertGreater(s["scans_per_s_wall"], 100.0)

    def test_report_and_figures_exist(self):
        report = (self.out / "report.md").read_text()
        self.assertIn("## Targets", report)
        for png in ("height-imav2010.png", "gate-candidates.png", "gate-detection.png", "scene-imav2010.png"):
            with self.subTest(png=png):
                path = self.out / png
                self.assertTrue(path.is_file())
                self.assertEqual(path.read_bytes()[:8], b"\x89PNG\r\n\x1a\n")
                self.assertLess(path.stat().st_size, 400_000)
                self.assertIn(f"]({png})", report)


if __name__ == "__main__":
    unittest.main()

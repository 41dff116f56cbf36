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

from slant_eval import configs, data, evaluate, metrics, report  # noqa: E402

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


class HeightCoverage(unittest.TestCase):
    def test_availability_counts_the_scans_that_meet_the_ground(self):
        valid = [1, 1, 0, 1, 0, 1]
        rays = [400, 10, 500, 31, 29, 30]  # 30 is just enough, 29 is not
        on_ground = metrics.meets_ground(rays, 6)
        self.assertEqual(metrics.kMinGroundRays, 30)
        self.assertEqual(on_ground.tolist(), [True, False, True, True, False, True])
        a = metrics.availability(np.array(valid, bool), on_ground)
        self.assertEqual(a["ground_scans"], 4)
        self.assertEqual(a["available_scans"], 3)  # scans 0, 3, 5; scan 1 is valid off the ground
        self.assertAlmostEqual(a["availability"], 0.75)
        self.assertEqual(a["valid_off_ground"], 1)

    def test_availability_without_ground_rays_counts_every_scan(self):
        s = metrics.height_stats([3.0] * 4, [3.0, math.nan, 3.1, 2.9], [1, 0, 1, 1], ["scan"] * 4)
        self.assertFalse(s["ground_rays_known"])
        self.assertEqual(s["ground_scans"], 4)
        self.assertAlmostEqual(s["availability"], 0.75)
        s = metrics.height_stats([3.0] * 4, [3.0, math.nan, 3.1, 2.9], [1, 0, 1, 1], ["scan"] * 4,
                                 ground_rays=[0, 0, 491, 491])
        self.assertTrue(s["ground_rays_known"])
        self.assertEqual(s["ground_scans"], 2)
        self.assertAlmostEqual(s["availability"], 1.0)
        self.assertEqual(s["valid_off_ground"], 1)

    def test_availability_of_no_scan_on_the_ground_is_not_a_number(self):
        a = metrics.availability(np.array([True, False]), metrics.meets_ground([0, 12], 2))
        self.assertEqual(a["ground_scans"], 0)
        self.assertTrue(math.isnan(a["availability"]))

    def test_coverage_of_a_crafted_ramp(self):
        # |errors| 0.005 .. 0.995 in steps of 0.01, alternating sign, sigma 0.25:
        # 50 lie within 0.5 (2 sigma), 75 within 0.75 (3 sigma).
        k = np.arange(1, 101)
        err = (k - 0.5) * 0.01 * np.where(k % 2, 1.0, -1.0)
        c = metrics.sigma_coverage(err, np.full(100, 0.25))
        self.assertEqual(c["sigma_scans"], 100)
        self.assertEqual(c["sigma_missing_scans"], 0)
        self.assertAlmostEqual(c["within_2sigma"], 0.50)
        self.assertAlmostEqual(c["within_3sigma"], 0.75)

    def test_coverage_per_scan_sigma(self):
        c = metrics.sigma_coverage([0.15, 0.15, -0.15, 0.15], [0.1, 0.07, 0.045, 0.04])
        self.assertAlmostEqual(c["within_2sigma"], 0.25)  # only 0.15 <= 0.2
        self.assertAlmostEqual(c["within_3sigma"], 0.5)   # 0.15 <= 0.3 and <= 0.21

    def test_no_sigma_is_not_measured(self):
        for sigma in ([0.0, 0.0, 0.0], [math.nan] * 3):
            with self.subTest(sigma=sigma):
                c = metrics.sigma_coverage([0.0, 0.1, 0.2], sigma)
                self.assertEqual(c["sigma_scans"], 0)
                self.assertEqual(c["sigma_missing_scans"], 3)
                self.assertTrue(math.isnan(c["within_2sigma"]))
                self.assertTrue(math.isnan(c["within_3sigma"]))

    def test_a_scan_without_sigma_among_others_counts_as_outside(self):
        c = metrics.sigma_coverage([0.1, 0.1, 0.0, 0.1], [0.1, 0.0, 0.0, math.nan])
        self.assertEqual(c["sigma_scans"], 1)
        self.assertEqual(c["sigma_missing_scans"], 3)
        self.assertAlmostEqual(c["within_2sigma"], 0.5)  # scan 0, and scan 2 whose error is 0

    def test_height_stats_coverage_over_the_valid_scans_only(self):
        s = metrics.height_stats([3.0] * 4, [3.1, math.nan, 3.5, 2.95], [1, 0, 1, 1], ["terrain"] * 4,
                                 sigma_m=[0.1, 5.0, 0.1, 0.05])
        # valid errors 0.1, 0.5, -0.05 with sigma 0.1, 0.1, 0.05
        self.assertEqual(s["sigma_scans"], 3)
        self.assertAlmostEqual(s["within_2sigma"], 2 / 3)
        self.assertAlmostEqual(s["within_3sigma"], 2 / 3)
        s = metrics.height_stats([3.0] * 2, [3.1, 3.0], [1, 1], ["scan"] * 2)  # no sigma given
        self.assertTrue(math.isnan(s["within_2sigma"]))

    def test_pooled_is_over_the_scans_not_a_mean_of_scenarios(self):
        # A: 10 valid scans of 10 on the ground, all within 2 sigma.
        a = (np.full(10, 0.01), np.full(10, 0.1), np.ones(10, bool), np.ones(10, bool))
        # B: 30 valid of 40 on the ground (and 10 off it); 15 within 2 sigma, 27 within 3 sigma.
        err_b = np.concatenate([np.full(15, 0.1), np.full(12, 0.25), np.full(3, -0.4)])
        valid_b = np.concatenate([np.ones(30, bool), np.zeros(20, bool)])
        ground_b = np.concatenate([np.ones(40, bool), np.zeros(10, bool)])
        b = (err_b, np.full(30, 0.1), valid_b, ground_b)
        p = metrics.pooled_height([a, b])
        self.assertEqual(p["runs"], 2)
        self.assertEqual(p["valid_scans"], 40)
        self.assertEqual(p["ground_scans"], 50)
        self.assertAlmostEqual(p["availability"], 40 / 50)
        self.assertAlmostEqual(p["within_2sigma"], 25 / 40)  # the mean of 100 % and 50 % would be 75 %
        self.assertAlmostEqual(p["within_3sigma"], 37 / 40)
        self.assertAlmostEqual(p["rmse_m"], math.sqrt((10 * 0.01**2 + 15 * 0.1**2 + 12 * 0.25**2 + 3 * 0.4**2) / 40))
        self.assertAlmostEqual(p["max_m"], 0.4)
        one = metrics.pooled_height([b])
        self.assertAlmostEqual(one["within_2sigma"], 0.5)
        self.assertAlmostEqual(one["availability"], 0.75)
        self.assertTrue(math.isnan(metrics.pooled_height([])["within_2sigma"]))


class HeightClass(unittest.TestCase):
    FLIGHT = {"waypoints": [[-40.0, 0.0, -3.0], [20.0, 0.0, -3.0]]}
    PAPER_NOISE = {"nav": {"attitude_sigma_deg": 0.5}, "sensor": {"range_sigma_m": 0.01}}

    def test_flat_paper_level_noise(self):
        self.assertEqual(metrics.height_class(dict(self.PAPER_NOISE, flight=self.FLIGHT))[0], metrics.FLAT)
        self.assertEqual(metrics.height_class({})[0], metrics.FLAT)  # every default: flat, 1 cm range noise

    def test_slope_altitude_and_steps(self):
        sloped = dict(self.PAPER_NOISE, ground={"slope_deg": 5.0},
                      flight={"waypoints": [[-40.0, 0.0, 0.4995], [20.0, 0.0, -4.7498]]})
        cls, why = metrics.height_class(sloped)
        self.assertEqual(cls, metrics.SLOPES)
        self.assertIn("slope", why)
        climb = dict(self.PAPER_NOISE, flight={"waypoints": [[-40.0, 0.0, -2.0], [0.0, 0.0, -4.5]]})
        self.assertEqual(metrics.height_class(climb)[0], metrics.SLOPES)
        # Flying 3 m above a 5 deg slope all the way: the slope counts, the height above ground does not change.
        self.assertNotIn("height above ground", why)

    def test_objects_under_the_track(self):
        platform = {"kind": "box", "center": [0.0, 1.0], "size": [4.0, 3.0, 0.5]}
        beside = {"kind": "box", "center": [0.0, 3.0], "size": [0.1, 0.1, 6.0]}  # a pillar 3 m off the track
        bump = {"kind": "cylinder", "center": [5.0, 0.2], "radius_m": 0.4, "height_m": 0.02}
        turned = {"kind": "box", "center": [0.0, 2.0], "size": [0.2, 4.5, 1.0], "yaw_deg": 90.0}  # 4.5 m along n
        drum = {"kind": "cylinder", "center": [5.0, 0.3], "radius_m": 0.4, "height_m": 1.0}
        for objects, cls in (([platform], metrics.SLOPES), ([beside], metrics.FLAT), ([bump], metrics.FLAT),
                             ([turned], metrics.FLAT), ([drum], metrics.SLOPES),
                             ([dict(turned, yaw_deg=0.0)], metrics.SLOPES)):
            with self.subTest(objects=objects):
                self.assertEqual(metrics.height_class(dict(self.PAPER_NOISE, flight=self.FLIGHT, object=objects))[0],
                                 cls)

    def test_ground_platforms_under_the_track(self):
        ditch = {"center": [0.0, 0.0], "size": [4.0, 20.0], "height_m": -0.6}
        aside = {"center": [0.0, 30.0], "size": [4.0, 4.0], "height_m": 0.5}
        for platforms, cls in (([ditch], metrics.SLOPES), ([aside], metrics.FLAT)):
            with self.subTest(platforms=platforms):
                scenario = dict(self.PAPER_NOISE, flight=self.FLIGHT, ground={"platform": platforms})
                self.assertEqual(metrics.height_class(scenario)[0], cls)

    def test_heavy_noise_wins(self):
        for nav, sensor in (({"attitude_sigma_deg": 2.0}, {}), ({}, {"range_sigma_m": 0.03}),
                            ({"attitude_sigma_deg": 1.99}, {"range_sigma_m": 0.0299})):
            with self.subTest(nav=nav, sensor=sensor):
                heavy = nav.get("attitude_sigma_deg", 0) >= 2 or sensor.get("range_sigma_m", 0) >= 0.03
                cls = metrics.height_class({"nav": nav, "sensor": sensor, "ground": {"slope_deg": 5.0}})[0]
                self.assertEqual(cls, metrics.HEAVY_NOISE if heavy else metrics.SLOPES)
        self.assertEqual(metrics.HEIGHT_LIMITS_M[metrics.HEAVY_NOISE], (0.12, 0.35))
        self.assertEqual(metrics.HEIGHT_LIMITS_M[metrics.SLOPES], (0.08, 0.25))
        self.assertEqual(metrics.HEIGHT_LIMITS_M[metrics.FLAT], (0.03, 0.10))


class HeightTargets(unittest.TestCase):
    """Two scored scenarios through evaluate.score_run and the report's height targets."""

    @staticmethod
    def flight(directory, name, toml, rays, valid, err, sigma):
        path = Path(directory) / f"{name}.toml"
        path.write_text(f"# {name}.\nname = \"{name}\"\n{toml}")
        sc = evaluate.Scenario.load(path)
        n = len(rays)
        sc.set_truth({"t_s": np.arange(n) * 0.025, "scan": np.arange(n, dtype=float), "n": np.zeros(n),
                      "e": np.zeros(n), "hag_m": np.full(n, 3.0), data.TRUTH_GROUND_RAYS: np.array(rays, float)})
        csv_path = Path(directory) / f"{name}.csv"
        lines = [",".join(data.REPLAY_COLUMNS + ["height_source", "height_sigma_m"])]
        for i in range(n):
            h = f"{3.0 + err[i]:.4f}" if valid[i] else ""
            lines.append(f"{i * 0.025:.6f},{i},{h},{int(valid[i])},400,0,0,0,,,,,terrain,{sigma:.4f}")
        csv_path.write_text("\n".join(lines) + "\n")
        return sc, evaluate.score_run(sc, csv_path, None)

    def setUp(self):
        self.dir = tempfile.TemporaryDirectory()
        # flat-a: 90 scans meet the ground, 89 of them and 5 of the other 10 valid; sigma 0.02:
        # 88 errors of 0.01 (within 2 sigma), 5 of 0.05 (within 3 sigma), 1 of 0.07.
        err = [0.01] * 88 + [0.05] * 5 + [0.07]
        valid = [True] * 89 + [False] + [True] * 5 + [False] * 5
        err_a = err[:89] + [0.0] + err[89:] + [0.0] * 5
        a = self.flight(self.dir.name, "flat-a", "", [491] * 90 + [0] * 10, valid, err_a, 0.02)
        # noisy-b: heavy noise, 50 valid scans, sigma 0.1: 48 errors of 0.1, one of 0.25, one of -0.34.
        b = self.flight(self.dir.name, "noisy-b", "[nav]\nattitude_sigma_deg = 2.0\n", [300] * 50, [True] * 50,
                        [0.1] * 48 + [0.25, -0.34], 0.1)
        self.ctx = report.Context(
            quick=False, scenarios={"flat-a": a[0], "noisy-b": b[0]},
            modes={"ours": REPO / "tools" / "eval" / "ours.toml"},
            scores={("flat-a", "ours"): a[1], ("noisy-b", "ours"): b[1]}, sweeps={}, thresholds=[], speed={},
            speed_name="", calibration=None, figures={}, errors=[], warnings=[], elapsed_s=0.0, repo=REPO)

    def tearDown(self):
        self.dir.cleanup()

    def test_per_scenario_checks(self):
        a = report.height_checks(self.ctx, "flat-a", "ours")
        self.assertAlmostEqual(a["availability"][0], 89 / 90)
        self.assertEqual(a["availability"][2], report.FAIL)  # 98.9 % < 99 %
        self.assertAlmostEqual(a["within_2sigma"][0], 88 / 94)
        self.assertEqual(a["within_2sigma"][2], report.PASS)
        self.assertAlmostEqual(a["within_3sigma"][0], 93 / 94)
        self.assertEqual(a["within_3sigma"][2], report.PASS)
        self.assertAlmostEqual(a["accuracy"][0], math.sqrt((88 * 0.01**2 + 5 * 0.05**2 + 0.07**2) / 94), places=6)
        self.assertEqual(a["accuracy"][2], report.PASS)  # flat: <= 0.03, max 0.07 <= 0.10
        b = report.height_checks(self.ctx, "noisy-b", "ours")
        self.assertEqual(report.height_class(self.ctx, "noisy-b")[0], metrics.HEAVY_NOISE)
        self.assertAlmostEqual(b["within_2sigma"][0], 0.96)
        self.assertAlmostEqual(b["within_3sigma"][0], 0.98)
        self.assertEqual(b["accuracy"][2], report.PASS)  # RMSE 0.115 <= 0.12, max 0.34 <= 0.35
        self.assertEqual(b["availability"][2], report.PASS)

    def test_a_percentage_never_shows_a_limit_it_misses(self):
        self.assertEqual(report._pct(0.8999, (0.90, 0.98)), "89.99 %")  # not "90.0 %"
        self.assertEqual(report._pct(0.90, (0.90, 0.98)), "90.0 %")
        self.assertEqual(report._pct(0.9545, (0.93, 0.97)), "95.5 %")
        self.assertEqual(report._pct(math.nan), "—")

    def test_target_rows_pooled_and_each(self):
        rows = [(what, per_mode["ours"]) for group, what, _, _, per_mode in report.targets(self.ctx)
                if group == report.HEIGHT_GROUP]
        self.assertEqual([what.split(",")[0] for what, _ in rows],
                         ["height availability: valid heights / scans whose downward rays meet the ground "
                          "(≥ 30 ground returns)"] + ["height within 2σ of the truth (σ = `height_sigma_m`)"]
                         + ["height within 2σ of the truth"] + ["height within 3σ of the truth"] * 2
                         + ["height RMSE and max error"] * 3)
        # Pooled over the 144 valid scans: 136 within 2 sigma (94.4 %), 142 within 3 sigma (98.6 % < 99 %);
        # flat-a has 98.9 % availability; no scenario of the slopes class.
        self.assertEqual([status for _, (_, status) in rows],
                         [report.FAIL, report.PASS, report.PASS, report.FAIL, report.PASS,
                          report.PASS, report.NOT_MEASURED, report.PASS])
        self.assertEqual(rows[0][1][0], "lowest 98.9 % (flat-a); failing: flat-a")
        self.assertEqual(rows[1][1][0], "94.4 % of 144 valid scans, 2 scenarios")
        self.assertEqual(rows[2][1][0], "93.6 % (flat-a) to 96.0 % (noisy-b); all 2 pass")
        self.assertEqual(rows[3][1][0], "98.6 % of 144 valid scans, 2 scenarios")
        self.assertIn("flat-a", rows[5][0])
        self.assertIn("noisy-b", rows[7][0])
        self.assertEqual(rows[7][1][0], "worst RMSE 0.115 m (noisy-b), worst max 0.340 m (noisy-b); passes")
        p = report.pooled_height(self.ctx, "ours")
        self.assertEqual(p["valid_scans"], 144)
        self.assertAlmostEqual(p["within_2sigma"], 136 / 144)
        self.assertAlmostEqual(p["within_3sigma"], 142 / 144)
        self.assertAlmostEqual(p["availability"], (89 + 50) / (90 + 50))

    def test_summary_and_report_tables(self):
        rows = report.targets(self.ctx)
        summary = report.summary(self.ctx, rows)
        self.assertEqual(summary["height_targets"]["mode"], "ours")
        self.assertEqual(summary["height_targets"]["scenarios"]["flat-a"]["availability"]["status"], "FAIL")
        self.assertEqual(summary["height_targets"]["classes"]["noisy-b"]["class"], metrics.HEAVY_NOISE)
        self.assertEqual(summary["height_targets"]["pooled"]["ours"]["valid_scans"], 144)
        self.assertEqual(summary["runs"]["flat-a/ours"]["height"]["ground_scans"], 90)
        self.assertEqual({t["group"] for t in summary["targets"]}, {report.PAPER_GROUP, report.BEYOND_GROUP, report.HEIGHT_GROUP})
        self.assertTrue(all("issue" not in t for t in summary["targets"]))
        text = report.markdown(self.ctx, rows)
        self.assertIn("## Height: availability, error and σ coverage", text)
        section = text.split("## Height: availability, error and σ coverage")[1].split("\n## ")[0]
        table = [line for line in section.splitlines() if line.startswith("|")]
        self.assertEqual(len(table), 2 + 2 + 1)  # header, rule, two scenarios, pooled
        self.assertTrue(all(line.count("|") == 9 for line in table), table)  # 8 columns, no stray pipe
        self.assertIn("| flat-a | ours | 89 / 90 | 98.9 % | 0.017 | 0.070 | 93.6 % | 98.9 % |", table)
        self.assertIn("| **all (pooled)** | ours | 139 / 140 | 99.3 % |", table[-1])
        targets = text.split("### Height: availability, accuracy and σ coverage")[1].split("\n## ")[0]
        for line in (l for l in targets.splitlines() if l.startswith("|")):
            self.assertIn(line.count("|"), (5, 7), line)  # 4 columns (one mode) or 6 (each scenario)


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

    def test_waypoint_down_error_of_the_last_right_gate(self):
        # The flight passes the gate centre (0, 0) at the third scan, 3.2 m above
        # ground lying at d = 0.5: the waypoint belongs at 0.5 - 3.0 = -2.5.
        right = [True, True, False, True]
        waypoint_d = [-9.0, -2.6, math.nan, -2.3]
        truth_n, truth_e = [-10.0, -5.0, 0.2, 5.0], [0.0, 0.0, 0.0, 0.0]
        truth_d, hag = [-2.7, -2.7, -2.7, -2.7], [3.0, 3.1, 3.2, 3.3]
        err = metrics.reported_waypoint_down_error_m(right, waypoint_d, truth_n, truth_e, truth_d, hag, GATE)
        self.assertAlmostEqual(err, 0.2)
        # No right gate, or a flight that never comes within 1 m of the centre: not measured.
        self.assertTrue(math.isnan(metrics.reported_waypoint_down_error_m(
            [False] * 4, waypoint_d, truth_n, truth_e, truth_d, hag, GATE)))
        self.assertTrue(math.isnan(metrics.reported_waypoint_down_error_m(
            right, waypoint_d, truth_n, [2.0] * 4, truth_d, hag, GATE)))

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

    def test_truth_with_and_without_ground_rays(self):
        f = self.path / "t.csv"
        f.write_text(",".join(data.TRUTH_COLUMNS) + ",ground_rays\n0.1,0,1,2,-3,0,0,0,3,491\n0.2,1,1,2,-3,0,0,0,3,12\n")
        t = data.read_truth(f)
        self.assertEqual(t[data.TRUTH_GROUND_RAYS].tolist(), [491.0, 12.0])
        self.assertEqual(metrics.meets_ground(t.get(data.TRUTH_GROUND_RAYS), 2).tolist(), [True, False])
        f.write_text(",".join(data.TRUTH_COLUMNS) + "\n0.1,0,1,2,-3,0,0,0,3\n")
        t = data.read_truth(f)
        self.assertNotIn(data.TRUTH_GROUND_RAYS, t)
        self.assertEqual(metrics.meets_ground(t.get(data.TRUTH_GROUND_RAYS), 1).tolist(), [True])
        f.write_text(",".join(data.TRUTH_COLUMNS) + ",ground_rays\n0.1,0,1,2,-3,0,0,0,3,many\n")
        with self.assertRaisesRegex(data.DataError, r"line 2: column 'ground_rays': not a number: 'many'"):
            data.read_truth(f)

    def test_replay_sigma_read_or_absent(self):
        f = self.path / "r.csv"
        f.write_text(",".join(data.REPLAY_COLUMNS + ["height_sigma_m"]) + "\n"
                     "0.1,1,2.95,1,400,0,0,0,,,,,0.0310\n0.2,2,,0,0,0,0,0,,,,,0.0000\n")
        self.assertEqual(data.read_replay(f)[data.REPLAY_SIGMA].tolist(), [0.031, 0.0])
        f.write_text(",".join(data.REPLAY_COLUMNS) + "\n0.1,1,2.95,1,400,0,0,0,,,,\n")
        self.assertTrue(math.isnan(data.read_replay(f)[data.REPLAY_SIGMA][0]))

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

    def test_scenario_with_another_seed_keeps_every_other_line(self):
        with tempfile.TemporaryDirectory() as d:
            src = REPO / "scenarios" / "rough.toml"
            out = configs.with_seed(src, 3109, Path(d) / "rough.seed3109.toml")
            before, after = src.read_text().splitlines(), out.read_text().splitlines()
            self.assertEqual([a for a in after if not a.startswith("seed")],
                             [b for b in before if not b.startswith("seed")])
            self.assertEqual(tomllib.loads(out.read_text())["seed"], 3109)
            self.assertEqual(configs.scenario_seed(tomllib.loads(src.read_text())), 2109)
            # No seed of its own: one is put before the first table, not into it.
            bare = Path(d) / "bare.toml"
            bare.write_text('name = "bare"\n[nav]\nseed_note = 1\n')
            t = tomllib.loads(configs.with_seed(bare, 7, Path(d) / "bare.seed7.toml").read_text())
            self.assertEqual((t["seed"], t["nav"]), (7, {"seed_note": 1}))
            self.assertEqual(configs.scenario_seed({}), configs.SIM_DEFAULT_SEED)


if __name__ == "__main__":
    unittest.main()

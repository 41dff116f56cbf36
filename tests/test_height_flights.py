"""The height that is always there, on seeded simulated flights through the real
onboard code (slant-sim, then slant-replay in the default mode), against the truth:
a height in every scan whose rays meet the ground, errors within what its sigma
claims, and the known answers of the situations that used to leave it empty.

Run by ctest with the project venv's Python; SLANT_BINARY_DIR names the build."""
import csv
import os
import subprocess
import sys
import tempfile
import unittest

BIN = os.path.join(os.environ["SLANT_BINARY_DIR"], "bin")
SOURCE = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
MIN_GROUND_RAYS = 30  # the height method's default min_ground_rays


def fly(name, work):
    """Rows (truth, replay) of scenarios/NAME.toml, joined on the scan."""
    slog, truth, out = (os.path.join(work, name + ext) for ext in (".slog", ".truth.csv", ".csv"))
    for args in ([os.path.join(BIN, "slant-sim"), os.path.join(SOURCE, "scenarios", name + ".toml"),
                  "--out", slog, "--truth", truth],
                 [os.path.join(BIN, "slant-replay"), slog, "--csv", out]):
        proc = subprocess.run(args, capture_output=True, text=True, timeout=300)
        if proc.returncode != 0:
            raise AssertionError(f"{args} exited {proc.returncode}: {proc.stderr}")
    with open(truth) as t, open(out) as o:
        by_scan = {r["scan"]: r for r in csv.DictReader(t)}
        return [(by_scan[r["scan"]], r) for r in csv.DictReader(o)]


class HeightFlights(unittest.TestCase):
    @classmethod
    def setUpClass(cls):
        cls.work = tempfile.TemporaryDirectory()
        cls.flights = {}

    @classmethod
    def tearDownClass(cls):
        cls.work.cleanup()

    def rows(self, name):
        if name not in self.flights:
            self.flights[name] = fly(name, self.work.name)
        return self.flights[name]

    def check_available_and_honest(self, name, low_2s, low_3s):
        rows = self.rows(name)
        meeting = [(t, r) for t, r in rows if int(t["ground_rays"]) >= MIN_GROUND_RAYS]
        self.assertGreater(len(meeting), 0.9 * len(rows))
        missing = [r["scan"] for t, r in meeting if r["height_valid"] != "1"]
        self.assertEqual(missing, [], f"{name}: scans meeting the ground without a height")
        errors = [(abs(float(r["height_m"]) - float(t["hag_m"])), float(r["height_sigma_m"]))
                  for t, r in rows if r["height_valid"] == "1"]
        self.assertTrue(all(s > 0 for _, s in errors), f"{name}: every valid height claims a sigma")
        within_2s = sum(e <= 2 * s for e, s in errors) / len(errors)
        within_3s = sum(e <= 3 * s for e, s in errors) / len(errors)
        self.assertGreaterEqual(within_2s, low_2s, f"{name}: share within 2 sigma")
        self.assertGreaterEqual(within_3s, low_3s, f"{name}: share within 3 sigma")
        return rows

    def test_hover_a_minute_where_the_ground_below_was_never_seen(self):
        rows = self.check_available_and_honest("hover", 0.95, 0.99)
        hovering = [(t, r) for t, r in rows if float(t["t_s"]) > 5.0]
        self.assertGreater(len(hovering), 2000)
        # From the scan line 14 m ahead, carried to below over the flat field.
        self.assertTrue(all(r["height_source"] == "scan" for _, r in hovering))
        worst = max(abs(float(r["height_m"]) - float(t["hag_m"])) for t, r in hovering)
        self.assertLess(worst, 0.3)
        # Its sigma holds the slope between there and below, far more than a scan's noise.
        self.assertTrue(all(0.08 < float(r["height_sigma_m"]) < 0.5 for _, r in hovering))

    def test_takeoff_a_height_on_the_ground_before_take_off(self):
        rows = self.check_available_and_honest("takeoff", 0.95, 0.99)
        on_ground = [(t, r) for t, r in rows if float(t["t_s"]) < 4.5]
        self.assertGreater(len(on_ground), 150)
        for t, r in on_ground:  # the body origin 0.25 m above the ground on its skids
            self.assertAlmostEqual(float(r["height_m"]), 0.25, delta=0.05)

    def test_heavy_noise_sigma_follows_the_noise(self):
        self.check_available_and_honest("heavy-noise", 0.90, 0.97)
        quiet = self.rows("imav2010")
        noisy = self.rows("heavy-noise")
        median = lambda rows: sorted(float(r["height_sigma_m"]) for _, r in rows if r["height_valid"] == "1")[
            len(rows) // 2]
        # 2 deg of attitude noise instead of 0.5 deg: the learnt noise claims more.
        self.assertGreater(median(noisy), 1.8 * median(quiet))

    def test_rough_ground_sigma_holds_the_bumps(self):
        # 5 cm of bumps with 1.5-4 m wavelengths (scenarios/rough.toml): the
        # plane through the cells below cannot follow them, and the claimed
        # sigma over that ground says so, learnt from the lines' own scatter.
        def over_ground_below(name):
            return [(abs(float(r["height_m"]) - float(t["hag_m"])), float(r["height_sigma_m"]))
                    for t, r in self.rows(name) if r["height_valid"] == "1" and r["height_source"] == "terrain"]
        rough = over_ground_below("rough")
        self.assertGreater(len(rough), 300)
        self.assertGreaterEqual(sum(e <= 2 * s for e, s in rough) / len(rough), 0.93)
        median = lambda errors: sorted(s for _, s in errors)[len(errors) // 2]
        flat = median(over_ground_below("imav2010"))
        self.assertGreater(median(rough), (flat ** 2 + 0.04 ** 2) ** 0.5)

    def test_step_the_height_follows_a_platform_and_a_step(self):
        rows = self.check_available_and_honest("step", 0.80, 0.85)
        # Over the platform and the low step (the ditch lies mostly in the shadow of its near rim).
        for lo, hi, truth in ((-22.0, -18.0, 2.5), (13.0, 16.0, 2.75)):
            over = [float(r["height_m"]) for t, r in rows if lo < float(t["n"]) < hi]
            self.assertGreater(len(over), 25)
            self.assertAlmostEqual(sum(over) / len(over), truth, delta=0.1)
        # Past a rim (off the platform's end at n = -16, into the ditch at n = -8)
        # the ground below is the far side at once, not held back by the
        # filter's glitch gate: from a quarter metre on, within what three
        # lines of the far side tell of it.
        for lo, hi, limit in ((-15.75, -13.0, 0.15), (-7.75, -5.5, 0.35)):
            errors = [abs(float(r["height_m"]) - float(t["hag_m"])) for t, r in rows if lo < float(t["n"]) < hi]
            self.assertGreater(len(errors), 20)
            self.assertLess(max(errors), limit, f"past the rim, {lo} < n < {hi}")


if __name__ == "__main__":
    unittest.main(argv=sys.argv[:1] + sys.argv[1:])

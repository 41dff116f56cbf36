"""slant-replay end to end: a simulated recording through the real onboard code,
its outputs against the cli.md contract and the truth, and bad input (damaged,
truncated, joined mid-stream recordings, bad configuration, bad usage).

Run by ctest with the project venv's Python; SLANT_BINARY_DIR names the build."""
import csv
import json
import os
import struct
import subprocess
import sys
import tempfile
import unittest
import zlib

BIN = os.path.join(os.environ["SLANT_BINARY_DIR"], "bin")
SOURCE = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
SCENARIO = os.path.join(SOURCE, "scenarios", "imav2010.toml")
CLI_COLUMNS = ["t_s", "scan", "height_m", "height_valid", "ground_points", "obstacle_points", "boxes",
               "gate_found", "gate_n", "gate_e", "gate_width_m", "gate_hits"]


def run(*args, check=True):
    proc = subprocess.run(list(args), capture_output=True, text=True, timeout=120)
    if check and proc.returncode != 0:
        raise AssertionError(f"{args} exited {proc.returncode}: {proc.stderr}")
    return proc


def read_slog(path):
    """(header bytes, [(offset, channel, t_ns, payload)]) of an intact recording."""
    data = open(path, "rb").read()
    meta_len = struct.unpack_from("<I", data, 12)[0]
    pos = 16 + meta_len + 4
    header = data[:pos]
    records = []
    while pos < len(data):
        assert data[pos:pos + 4] == b"REC1"
        channel = data[pos + 4]
        t_ns, length = struct.unpack_from("<qI", data, pos + 8)
        payload = data[pos + 20:pos + 20 + length]
        records.append((pos, channel, t_ns, payload))
        pos += 20 + length + 4
    return header, records


def record_bytes(channel, t_ns, payload):
    body = bytes([channel, 0, 0, 0]) + struct.pack("<qI", t_ns, len(payload)) + payload
    return b"REC1" + body + struct.pack("<I", zlib.crc32(body) & 0xFFFFFFFF)


class Replay(unittest.TestCase):
    @classmethod
    def setUpClass(cls):
        cls.tmp = tempfile.TemporaryDirectory()
        cls.dir = cls.tmp.name
        cls.slog = os.path.join(cls.dir, "f.slog")
        cls.truth = os.path.join(cls.dir, "t.csv")
        run(os.path.join(BIN, "slant-sim"), SCENARIO, "--out", cls.slog, "--truth", cls.truth)
        cls.csv = os.path.join(cls.dir, "r.csv")
        cls.final = os.path.join(cls.dir, "final.json")
        cls.ply = os.path.join(cls.dir, "p.ply")
        cls.cand = os.path.join(cls.dir, "cand.csv")
        cls.proc = run(os.path.join(BIN, "slant-replay"), cls.slog, "--csv", cls.csv, "--final", cls.final,
                       "--ply", cls.ply, "--candidates", cls.cand)
        cls.truth_rows = list(csv.DictReader(open(cls.truth)))

    @classmethod
    def tearDownClass(cls):
        cls.tmp.cleanup()

    def test_csv_columns_rows_and_heights(self):
        rows = list(csv.DictReader(open(self.csv)))
        with open(self.csv) as f:
            self.assertEqual(f.readline().strip().split(",")[:len(CLI_COLUMNS)], CLI_COLUMNS)
        self.assertEqual(len(rows), len(self.truth_rows))
        truth = {r["scan"]: r for r in self.truth_rows}
        valid = 0
        for r in rows:
            self.assertAlmostEqual(float(r["t_s"]), float(truth[r["scan"]]["t_s"]), places=5)
            if r["height_valid"] == "1":
                valid += 1
                # Within 0.15 m, or within 3 sigma where the height is less sure
                # (the first seconds, before the aircraft is above ground it has seen).
                error = abs(float(r["height_m"]) - float(truth[r["scan"]]["hag_m"]))
                self.assertLess(error, max(0.15, 3.0 * float(r["height_sigma_m"])))
            else:
                self.assertEqual(r["height_m"], "")
            if r["gate_found"] == "1":
                self.assertLess(abs(float(r["gate_n"])), 0.5)
                self.assertLess(abs(float(r["gate_e"])), 0.5)
                self.assertLess(abs(float(r["gate_width_m"]) - 6.0), 0.3)
            else:
                self.assertEqual(r["gate_n"], "")
        self.assertGreater(valid, len(rows) * 0.99)
        self.assertTrue(any(r["gate_found"] == "1" for r in rows))

    def test_final_json(self):
        final = json.load(open(self.final))
        self.assertEqual(final["scans"], len(self.truth_rows))
        self.assertEqual(final["scans_rejected"], 0)
        self.assertGreater(len(final["boxes"]), 0)
        for b in final["boxes"]:
            for k in range(3):
                self.assertLessEqual(b["min"][k], b["centroid"][k] + 1e-9)
                self.assertLessEqual(b["centroid"][k], b["max"][k] + 1e-9)
            self.assertGreater(b["hits"], 0)
        # Each pillar is one box or a few stacked on the same spot (noise in the scan line's height).
        for side in (-3.0, 3.0):
            pillar = [b for b in final["boxes"] if b["hits"] >= 20 and abs(b["centroid"][1] - side) < 0.2]
            self.assertGreaterEqual(len(pillar), 1, final["boxes"])
            for b in pillar:
                self.assertLess(abs(b["centroid"][0]), 0.1)
                self.assertLess(b["max"][1] - b["min"][1], 0.6)
        gate = final["gate"]
        self.assertIsNotNone(gate)  # the gate of the flight, passed by the end of it
        self.assertLess(abs(gate["center"][0]), 0.1)
        self.assertLess(abs(gate["width_m"] - 6.0), 0.1)
        self.assertLess(gate["left"][1], gate["right"][1])  # flying north, the left pillar is west

    def test_ply_vertex_count_matches(self):
        lines = open(self.ply).read().splitlines()
        end = lines.index("end_header")
        count = int(next(l for l in lines if l.startswith("element vertex")).split()[2])
        self.assertEqual(count, len(lines) - end - 1)
        self.assertGreater(count, 100000)

    def test_candidates_and_summary(self):
        cands = list(csv.DictReader(open(self.cand)))
        self.assertGreater(len(cands), 0)
        self.assertTrue(all(int(c["hits"]) >= 40 for c in cands))  # two boxes of >= 20 hits
        self.assertIn(f"{len(self.truth_rows)} scans processed", self.proc.stdout)
        self.assertIn("first gate at t=", self.proc.stdout)

    def test_damaged_recording_goes_on_and_says_where(self):
        header, records = read_slog(self.slog)
        data = bytearray(open(self.slog, "rb").read())
        scan_records = [r for r in records if r[1] == 1 and len(r[3]) > 3000]
        victim = scan_records[100]
        data[victim[0] + 20 + 500] ^= 0x55  # inside the payload: its crc fails
        damaged = os.path.join(self.dir, "damaged.slog")
        open(damaged, "wb").write(data)
        proc = run(os.path.join(BIN, "slant-replay"), damaged, "--final", os.path.join(self.dir, "d.json"))
        self.assertIn(f"byte {victim[0]}", proc.stderr)
        final = json.load(open(os.path.join(self.dir, "d.json")))
        self.assertEqual(final["scans"], len(self.truth_rows) - 1)  # exactly the damaged one is lost

    def test_truncated_recording_keeps_every_intact_record(self):
        data = open(self.slog, "rb").read()
        cut = os.path.join(self.dir, "cut.slog")
        open(cut, "wb").write(data[:len(data) - 1000])
        proc = run(os.path.join(BIN, "slant-replay"), cut, "--final", os.path.join(self.dir, "c.json"))
        self.assertIn("truncated", proc.stderr)
        final = json.load(open(os.path.join(self.dir, "c.json")))
        self.assertGreaterEqual(final["scans"], len(self.truth_rows) - 2)

    def test_recording_that_starts_mid_scan(self):
        header, records = read_slog(self.slog)
        first_scan = next(i for i, r in enumerate(records) if r[1] == 1 and len(r[3]) > 3000)
        out = bytearray(header)
        for i, (_, channel, t_ns, payload) in enumerate(records):
            if channel in (1, 2) and i < first_scan:
                continue  # no start-up exchange
            if i == first_scan:
                payload = payload[len(payload) // 2:]  # joined in the middle of a scan
            out += record_bytes(channel, t_ns, payload)
        joined = os.path.join(self.dir, "joined.slog")
        open(joined, "wb").write(out)
        proc = run(os.path.join(BIN, "slant-replay"), joined, "--final", os.path.join(self.dir, "j.json"))
        final = json.load(open(os.path.join(self.dir, "j.json")))
        self.assertEqual(final["scans"], len(self.truth_rows) - 1)  # only the cut scan is lost
        self.assertIsNotNone(final["gate"])

    def test_bad_configuration_and_usage(self):
        bad = os.path.join(self.dir, "bad.toml")
        open(bad, "w").write("[gate]\nmin_hit = 3\n")
        proc = run(os.path.join(BIN, "slant-replay"), self.slog, "--config", bad, check=False)
        self.assertEqual(proc.returncode, 1)
        self.assertIn("key 'gate.min_hit': unknown key", proc.stderr)
        self.assertEqual(len(proc.stderr.strip().splitlines()), 1)
        proc = run(os.path.join(BIN, "slant-replay"), os.path.join(self.dir, "missing.slog"), check=False)
        self.assertEqual(proc.returncode, 1)
        self.assertEqual(len(proc.stderr.strip().splitlines()), 1)
        proc = run(os.path.join(BIN, "slant-replay"), check=False)
        self.assertEqual(proc.returncode, 2)
        proc = run(os.path.join(BIN, "slant-replay"), self.slog, "--no-such-option", check=False)
        self.assertEqual(proc.returncode, 2)


if __name__ == "__main__":
    unittest.main(argv=sys.argv[:1] + sys.argv[1:])

"""Readers for what slant-sim and slant-replay write (scenario.md, cli.md).

Every reader raises DataError with the file, the place and the reason.
"""

from __future__ import annotations

import csv
import json
import math
import re
import tomllib
from pathlib import Path

import numpy as np


class DataError(Exception):
    pass


TRUTH_COLUMNS = ["t_s", "scan", "n", "e", "d", "roll_deg", "pitch_deg", "yaw_deg", "hag_m"]
# slant-sim appends this one (tools/sim/README.md): the steps of the scan whose return came
# from the ground. An older truth file has no such column; then every scan counts as meeting it.
TRUTH_GROUND_RAYS = "ground_rays"
# cli.md fixes these first columns; the rest are optional extras of slant-replay.
REPLAY_COLUMNS = ["t_s", "scan", "height_m", "height_valid", "ground_points", "obstacle_points", "boxes",
                  "gate_found", "gate_n", "gate_e", "gate_width_m", "gate_hits"]
REPLAY_TEXT_COLUMNS = {"height_status", "height_source", "tracker_state"}
# cli.md: the claimed 1-sigma of height_m (empty or 0 without a height or an estimate).
REPLAY_SIGMA = "height_sigma_m"


def read_scenario(path: Path) -> dict:
    try:
        with open(path, "rb") as f:
            return tomllib.load(f)
    except tomllib.TOMLDecodeError as e:
        raise DataError(f"{path}: {e}") from e


def scenario_summary(path: Path) -> str:
    """The first comment sentence of a scenario file, for the report."""
    lines = []
    for line in Path(path).read_text().splitlines():
        if not line.startswith("#"):
            break
        lines.append(line.lstrip("# ").strip())
    text = " ".join(lines)
    end = text.find(". ")
    return text if end < 0 else text[: end + 1]


def read_csv(path: Path, required: list, text_columns=frozenset(), optional_numbers=frozenset()) -> dict:
    """Columns as arrays: numbers as float (empty cells NaN), text columns as str.
    The required columns must be numbers (or be named in text_columns), and so must
    the optional_numbers where present; any other column is read as numbers if every
    cell is one, else as text."""
    with open(path, newline="") as f:
        reader = csv.reader(f)
        try:
            header = next(reader)
        except StopIteration:
            raise DataError(f"{path}: empty file, expected a header line") from None
        missing = [c for c in required if c not in header]
        if missing:
            raise DataError(f"{path}: line 1: missing column(s) {', '.join(missing)}")
        rows = list(reader)
    cols = {}
    for j, name in enumerate(header):
        cells = [r[j] if j < len(r) else "" for r in rows]
        if name in text_columns:
            cols[name] = np.array(cells, dtype=object)
            continue
        values = np.empty(len(rows))
        for i, cell in enumerate(cells):
            try:
                values[i] = float(cell) if cell != "" else math.nan
            except ValueError:
                if name not in required and name not in optional_numbers:
                    values = np.array(cells, dtype=object)
                    break
                raise DataError(f"{path}: line {i + 2}: column '{name}': not a number: {cell[:40]!r}") from None
        cols[name] = values
    return cols


def read_truth(path: Path) -> dict:
    """The truth CSV; TRUTH_GROUND_RAYS only where the file has it."""
    return read_csv(path, TRUTH_COLUMNS, optional_numbers={TRUTH_GROUND_RAYS})


def read_replay(path: Path) -> dict:
    """The replay CSV; without REPLAY_SIGMA (an older build) every sigma is NaN."""
    cols = read_csv(path, REPLAY_COLUMNS, REPLAY_TEXT_COLUMNS, optional_numbers={REPLAY_SIGMA})
    n = len(cols["scan"])
    cols.setdefault(REPLAY_SIGMA, np.full(n, math.nan))
    cols.setdefault("height_source", np.array(["scan"] * n, dtype=object))
    cols.setdefault("gate_candidates", np.full(n, math.nan))
    return cols


def join_on_scan(truth: dict, replay: dict):
    """Index arrays (truth rows, replay rows) of the scans both have, in truth order."""
    where = {int(s): i for i, s in enumerate(replay["scan"])}
    ti, ri = [], []
    for i, s in enumerate(truth["scan"]):
        j = where.get(int(s))
        if j is not None:
            ti.append(i)
            ri.append(j)
    return np.array(ti, int), np.array(ri, int)


def last_reported_gate(replay: dict) -> dict | None:
    """The last gate the replay CSV reports: {"t_s", "left", "right", "center"} as [n, e], or None."""
    found = np.flatnonzero(replay["gate_found"] > 0.5)
    cols = ("gate_left_n", "gate_left_e", "gate_right_n", "gate_right_e")
    if len(found) == 0 or not all(c in replay for c in cols):
        return None
    i = int(found[-1])
    return {"t_s": float(replay["t_s"][i]),
            "left": [float(replay["gate_left_n"][i]), float(replay["gate_left_e"][i])],
            "right": [float(replay["gate_right_n"][i]), float(replay["gate_right_e"][i])],
            "center": [float(replay["gate_n"][i]), float(replay["gate_e"][i])]}


def read_final(path: Path) -> dict:
    """--final JSON. A box whose centroid is not a number (no hits) is left out."""
    text = Path(path).read_text()
    # C's printf writes nan as "nan" / "-nan", which JSON does not have.
    text = re.sub(r"-?\bnan\b", "NaN", text)
    try:
        final = json.loads(text)
    except json.JSONDecodeError as e:
        raise DataError(f"{path}: byte {e.pos}: {e.msg}") from e
    if not isinstance(final.get("boxes"), list):
        raise DataError(f"{path}: key 'boxes': expected a list")
    final["boxes"] = [b for b in final["boxes"]
                      if b.get("hits", 0) > 0 and all(math.isfinite(v) for v in b.get("centroid", [math.nan]))]
    return final


def read_ply(path: Path) -> tuple[np.ndarray, np.ndarray]:
    """(points n x 3 as north, east, up; obstacle flags) from slant-replay's ASCII PLY."""
    with open(path, "rb") as f:
        count = None
        offset = 0
        while True:
            line = f.readline()
            if not line:
                raise DataError(f"{path}: byte {offset}: end of file inside the header")
            offset += len(line)
            text = line.decode("ascii", "replace").strip()
            if text.startswith("format") and text != "format ascii 1.0":
                raise DataError(f"{path}: byte {offset - len(line)}: '{text}': only ASCII PLY is read")
            if text.startswith("element vertex"):
                count = int(text.split()[2])
            if text == "end_header":
                break
        if count is None:
            raise DataError(f"{path}: no 'element vertex' line in the header")
        if count == 0:
            return np.zeros((0, 3)), np.zeros(0, bool)
        data = np.loadtxt(f, dtype=np.float64, max_rows=count, ndmin=2)
    if data.shape[1] < 7:
        raise DataError(f"{path}: expected 7 values per vertex (x y z r g b obstacle), got {data.shape[1]}")
    return data[:, :3], data[:, 6] > 0.5

"""Scores the runs of one scenario in every mode (uses metrics.py on the files)."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from . import data, metrics


@dataclass
class Scenario:
    name: str
    path: Path
    toml: dict
    summary: str
    gate: metrics.GateTruth | None
    pillars: list
    height_class: tuple = (metrics.FLAT, "")  # (class, why) of metrics.height_class
    truth: dict | None = None  # truth CSV columns, once simulated
    on_ground: np.ndarray | None = None  # per truth scan: its downward rays meet the ground
    heading_ne: np.ndarray | None = None
    to_gate_m: np.ndarray | None = None  # along-track distance to the gate centre per truth scan

    @staticmethod
    def load(path: Path) -> "Scenario":
        toml = data.read_scenario(path)
        gate = None
        if "gate" in toml:
            gate = metrics.GateTruth(np.array(toml["gate"]["left"], float), np.array(toml["gate"]["right"], float))
        return Scenario(toml.get("name", path.stem), path, toml, data.scenario_summary(path), gate,
                        metrics.pillar_objects(toml), metrics.height_class(toml))

    def set_truth(self, truth: dict) -> None:
        self.truth = truth
        self.on_ground = metrics.meets_ground(truth.get(data.TRUTH_GROUND_RAYS), len(truth["scan"]))
        pos = np.column_stack([truth["n"], truth["e"]])
        self.heading_ne = metrics.headings(pos)
        if self.gate is not None:
            self.to_gate_m = metrics.along_track_to_gate_m(pos, self.heading_ne, self.gate)

    def gate_pass_t_s(self) -> float | None:
        if self.to_gate_m is None:
            return None
        behind = np.flatnonzero(self.to_gate_m < 0)
        return float(self.truth["t_s"][behind[0]]) if len(behind) else None


@dataclass
class GateScore:
    detection: metrics.Detection  # first scan reporting the right gate
    candidates: metrics.CandidateStats
    # First scan reporting the right gate while the tracker says "confirmed"
    # (None when the replay has no tracker_state column).
    confirmed: metrics.Detection | None = None
    # Every reported gate came with a tracker state: the tracker reports the gate.
    reported_by_tracker: bool = False
    # Pillars of the last right gate reported vs the true pillars (NaN: no right gate or no columns).
    pillar_error_m: float = float("nan")
    # Its fly-through waypoint's down error (NaN: no right gate, no waypoint column or no pass by the centre).
    waypoint_error_m: float = float("nan")


@dataclass
class RunScore:
    height: dict
    height_series: np.ndarray  # per truth scan, NaN where not valid or not processed
    gate: GateScore | None
    pillars: list = field(default_factory=list)  # [(pillar, match or None)]
    final_gate: dict | None = None
    boxes: int = 0
    # Per truth scan: a valid height; the claimed 1-sigma (NaN where not valid or not given).
    height_valid: np.ndarray | None = None
    sigma_series: np.ndarray | None = None

    def height_sample(self, sc: Scenario):
        """(errors of the valid scans, their sigmas, valid per scan, on_ground per scan),
        the input of metrics.pooled_height."""
        v = self.height_valid
        return (self.height_series[v] - sc.truth["hag_m"][v], self.sigma_series[v], v, sc.on_ground)


def score_gate(sc: Scenario, replay: dict) -> GateScore | None:
    if sc.gate is None:
        return None
    ti, ri = data.join_on_scan(sc.truth, replay)
    found = replay["gate_found"][ri] > 0.5
    right, wrong = metrics.right_and_wrong(found, replay["gate_n"][ri], replay["gate_e"][ri],
                                           replay["gate_width_m"][ri], sc.gate)
    to_gate = sc.to_gate_m[ti]
    detection = metrics.first_right_gate(sc.truth["scan"][ti], sc.truth["t_s"][ti], right, to_gate)
    cands = metrics.candidate_stats(replay["gate_candidates"][ri], found, replay["gate_n"][ri],
                                    replay["gate_e"][ri], replay["gate_width_m"][ri], right, wrong, to_gate < 0)
    confirmed, by_tracker = None, False
    if "tracker_state" in replay:
        state = replay["tracker_state"][ri]
        is_confirmed = np.asarray(state == "confirmed", bool)
        confirmed = metrics.first_right_gate(sc.truth["scan"][ti], sc.truth["t_s"][ti], right & is_confirmed,
                                             to_gate)
        by_tracker = bool(found.any()) and bool(np.all(np.isin(state[found], ["tentative", "confirmed", "passed"])))
    pillar_error = float("nan")
    if all(c in replay for c in ("gate_left_n", "gate_left_e", "gate_right_n", "gate_right_e")):
        pillar_error = metrics.reported_pillar_error_m(right, *(replay[c][ri] for c in (
            "gate_left_n", "gate_left_e", "gate_right_n", "gate_right_e")), sc.gate)
    waypoint_error = float("nan")
    if "gate_waypoint_d" in replay:
        waypoint_error = metrics.reported_waypoint_down_error_m(
            right, replay["gate_waypoint_d"][ri], sc.truth["n"], sc.truth["e"], sc.truth["d"], sc.truth["hag_m"],
            sc.gate)
    return GateScore(detection, cands, confirmed, by_tracker, pillar_error, waypoint_error)


def score_run(sc: Scenario, csv: Path, final: Path | None) -> RunScore:
    replay = data.read_replay(csv)
    ti, ri = data.join_on_scan(sc.truth, replay)
    n = len(sc.truth["scan"])
    height = np.full(n, np.nan)
    valid = np.zeros(n, bool)
    source = np.array(["none"] * n, dtype=object)
    sigma = np.full(n, np.nan)
    height[ti] = replay["height_m"][ri]
    valid[ti] = replay["height_valid"][ri] > 0.5
    source[ti] = replay["height_source"][ri]
    sigma[ti] = replay[data.REPLAY_SIGMA][ri]
    valid &= np.isfinite(height)
    height[~valid] = np.nan
    sigma[~valid] = np.nan
    stats = metrics.height_stats(sc.truth["hag_m"], height, valid, source, sigma,
                                 sc.truth.get(data.TRUTH_GROUND_RAYS))
    score = RunScore(stats, height, score_gate(sc, replay), height_valid=valid, sigma_series=sigma)
    if final is not None:
        fin = data.read_final(final)
        score.final_gate = fin.get("gate")
        score.boxes = len(fin["boxes"])
        score.pillars = [(p, metrics.match_pillar_box(fin["boxes"], p)) for p in sc.pillars]
    return score

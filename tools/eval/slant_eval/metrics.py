"""Scores one replay against its truth: pure functions over arrays, no I/O.

Conventions: NED metres; a height is positive up; "horizontal" means north/east.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

# A reported gate is the right one when its centre is this close to the truth
# centre and its width this close to the truth width (the evaluation's definition).
kRightGateCentreM = 0.5
kRightGateWidthM = 0.6


@dataclass
class GateTruth:
    left_ne: np.ndarray
    right_ne: np.ndarray

    @property
    def centre_ne(self) -> np.ndarray:
        return 0.5 * (self.left_ne + self.right_ne)

    @property
    def width_m(self) -> float:
        return float(np.linalg.norm(self.right_ne - self.left_ne))


def ground_height_m(ground: dict, n: float, e: float) -> float:
    """Height of the ground plane above the datum at (n, e) (scenario.md; roughness ignored)."""
    slope = math.radians(ground.get("slope_deg", 0.0))
    direction = math.radians(ground.get("slope_dir_deg", 0.0))
    return math.tan(slope) * (n * math.cos(direction) + e * math.sin(direction))


# --- height ------------------------------------------------------------------

# A scan's downward rays "meet the ground" when at least this many of its returns
# came from the ground (truth column ground_rays): the height method's default
# min_ground_rays (HeightConfig in include/slant/height.hpp), the fewest ground
# returns from which it gives a height for a scan at all. A scan with fewer (too
# high, hovering over an obstacle, most rays lost) is not held against availability.
kMinGroundRays = 30


def meets_ground(ground_rays, scans: int) -> np.ndarray:
    """Per scan: do its downward rays meet the ground (ground_rays >= kMinGroundRays)?
    ground_rays None (a truth file without the column) counts every scan."""
    if ground_rays is None:
        return np.ones(scans, bool)
    rays = np.asarray(ground_rays, float)
    if len(rays) != scans:
        raise ValueError(f"ground_rays: {len(rays)} values for {scans} scans")
    with np.errstate(invalid="ignore"):
        return rays >= kMinGroundRays


def availability(valid, on_ground) -> dict:
    """Share of the scans whose rays meet the ground that have a valid height.
    A valid height on a scan that does not meet the ground (a prediction) is
    counted apart (valid_off_ground), not as available: the share stays <= 1."""
    valid = np.asarray(valid, bool)
    on_ground = np.asarray(on_ground, bool)
    ground = int(on_ground.sum())
    available = int((valid & on_ground).sum())
    return {"ground_scans": ground, "available_scans": available,
            "availability": available / ground if ground else float("nan"),
            "valid_off_ground": int((valid & ~on_ground).sum())}


def sigma_coverage(err, sigma) -> dict:
    """Share of the scans with |err| <= 2 sigma and <= 3 sigma (sigma: the claimed
    1-sigma of each height). A scan whose sigma is missing or not > 0 claims no
    uncertainty that could cover an error, so it counts as outside unless its error
    is exactly 0. When no scan has a sigma > 0 the coverage is not measured (NaN).
    """
    err = np.abs(np.asarray(err, float))
    sigma = np.asarray(sigma, float)
    if err.shape != sigma.shape:
        raise ValueError(f"sigma_coverage: {err.shape} errors, {sigma.shape} sigmas")
    with np.errstate(invalid="ignore"):
        has_sigma = np.isfinite(sigma) & (sigma > 0)
    out = {"sigma_scans": int(has_sigma.sum()), "sigma_missing_scans": int(len(err) - has_sigma.sum())}
    if not has_sigma.any():
        out.update(within_2sigma=float("nan"), within_3sigma=float("nan"))
        return out
    s = np.where(has_sigma, sigma, 0.0)
    for k in (2, 3):
        out[f"within_{k}sigma"] = float(np.count_nonzero(err <= k * s)) / len(err)
    return out


def pooled_height(runs) -> dict:
    """Over the scans of several runs together, runs = [(valid errors, their sigmas,
    valid per scan, on_ground per scan)]: availability, RMSE, max |error|, coverage."""
    if not runs:
        err = sigma = np.zeros(0)
        valid = on_ground = np.zeros(0, bool)
    else:
        err = np.concatenate([np.asarray(r[0], float) for r in runs])
        sigma = np.concatenate([np.asarray(r[1], float) for r in runs])
        valid = np.concatenate([np.asarray(r[2], bool) for r in runs])
        on_ground = np.concatenate([np.asarray(r[3], bool) for r in runs])
    out = {"runs": len(runs), "valid_scans": int(len(err))}
    out.update(availability(valid, on_ground))
    stats = _error_stats(err, "")
    out["rmse_m"], out["max_m"] = stats["rmse_m"], stats["max_m"]
    out.update(sigma_coverage(err, sigma))
    return out


def height_stats(truth_hag_m, height_m, valid, source, sigma_m=None, ground_rays=None) -> dict:
    """Height error statistics over the valid scans, and over those whose height
    came from the ground below the aircraft (source "terrain": the ground model,
    or "mirror": rays a mirror turns down); availability
    over the scans that meet the ground and the sigma coverage of the valid scans.

    truth_hag_m, height_m: per scan (height_m NaN where not valid); valid: bool;
    source: per-scan strings; sigma_m: per-scan claimed 1-sigma (None: not given);
    ground_rays: per-scan truth (None: every scan meets the ground). The valid
    fraction counts every truth scan.
    """
    truth_hag_m = np.asarray(truth_hag_m, float)
    height_m = np.asarray(height_m, float)
    valid = np.asarray(valid, bool) & np.isfinite(height_m)
    source = np.asarray(source, dtype=object)
    err = height_m - truth_hag_m
    out = {"scans": int(len(truth_hag_m)), "valid_scans": int(valid.sum())}
    out["valid_fraction"] = out["valid_scans"] / out["scans"] if out["scans"] else 0.0
    out["ground_rays_known"] = ground_rays is not None
    out.update(availability(valid, meets_ground(ground_rays, len(truth_hag_m))))
    sigma = np.full(len(truth_hag_m), np.nan) if sigma_m is None else np.asarray(sigma_m, float)
    out.update(sigma_coverage(err[valid], sigma[valid]))
    out.update(_error_stats(err[valid], ""))
    from_below = valid & ((source == "terrain") | (source == "mirror"))
    out.update(_error_stats(err[from_below], "terrain_"))
    out["terrain_scans"] = int(from_below.sum())
    shares = {}
    for name in sorted(set(source[valid])):
        shares[str(name)] = float(np.count_nonzero(source[valid] == name)) / max(1, int(valid.sum()))
    out["source_share"] = shares
    return out


def _error_stats(err: np.ndarray, prefix: str) -> dict:
    if len(err) == 0:
        nan = float("nan")
        return {prefix + k: nan for k in ("rmse_m", "max_m", "p95_m", "mean_m", "std_m")}
    abs_err = np.abs(err)
    return {
        prefix + "rmse_m": float(np.sqrt(np.mean(err**2))),
        prefix + "max_m": float(abs_err.max()),
        prefix + "p95_m": float(np.percentile(abs_err, 95)),
        prefix + "mean_m": float(err.mean()),
        prefix + "std_m": float(err.std()),
    }


# --- height target classes -----------------------------------------------------

# The accuracy a height must reach depends on what the scenario makes hard
# (limits on RMSE and max |error| over the valid scans, metres).
FLAT, SLOPES, HEAVY_NOISE = "flat", "slopes/steps/altitude", "heavy noise"
HEIGHT_LIMITS_M = {FLAT: (0.03, 0.10), SLOPES: (0.08, 0.25), HEAVY_NOISE: (0.12, 0.35)}
# Noise from these on is "heavy" (four times the paper-level 0.5 deg attitude
# noise; three times the UTM-30LX's 1 cm range accuracy class).
kHeavyAttitudeSigmaDeg = 2.0
kHeavyRangeSigmaM = 0.03
# An object under the flight track rising at least this far above the ground is a
# step the height has to follow; lower ones are bumps in the grass.
kStepMinHeightM = 0.05
# Waypoints whose heights above the ground differ by more than this: an altitude change.
kAltitudeChangeM = 0.1


def _track_points(waypoints, spacing_m: float = 0.1) -> np.ndarray:
    """Points (n, e) every spacing_m along the straight legs between the waypoints."""
    wp = np.asarray(waypoints, float)[:, :2]
    pts = [wp[:1]]
    for a, b in zip(wp[:-1], wp[1:]):
        steps = max(1, int(math.ceil(np.linalg.norm(b - a) / spacing_m)))
        pts.append(a + (b - a) * (np.arange(1, steps + 1)[:, None] / steps))
    return np.vstack(pts)


def _under_track(obj: dict, track: np.ndarray) -> bool:
    """Does the horizontal track pass over the object's footprint (box or cylinder)?"""
    kind = obj.get("kind", "box")
    centre = np.asarray(obj.get("center", [0.0, -3.0]), float)
    rel = track - centre
    if kind == "cylinder":
        return bool(np.any(np.hypot(rel[:, 0], rel[:, 1]) <= float(obj["radius_m"])))
    if kind != "box":
        return False
    yaw = math.radians(obj.get("yaw_deg", 0.0))
    size = obj.get("size", [0.1, 0.1, 6.0])
    x = rel[:, 0] * math.cos(yaw) + rel[:, 1] * math.sin(yaw)
    y = -rel[:, 0] * math.sin(yaw) + rel[:, 1] * math.cos(yaw)
    return bool(np.any((np.abs(x) <= size[0] / 2) & (np.abs(y) <= size[1] / 2)))


def height_class(scenario: dict) -> tuple[str, str]:
    """(class, why) from the scenario's keys (defaults of scenario.md): heavy noise
    when attitude or range noise reach the heavy level; else slopes/steps/altitude
    when the ground slopes, an object or a ground platform / ditch under the
    track is a step, or the height
    above ground changes between waypoints; else flat. Heavy noise wins over a
    slope: its limits are the wider ones, and noise is what the scenario adds."""
    nav, sensor = scenario.get("nav", {}), scenario.get("sensor", {})
    attitude = float(nav.get("attitude_sigma_deg", 0.0))
    range_sigma = float(sensor.get("range_sigma_m", 0.01))
    if attitude >= kHeavyAttitudeSigmaDeg or range_sigma >= kHeavyRangeSigmaM:
        return HEAVY_NOISE, f"attitude noise {attitude:g}°, range noise {100 * range_sigma:g} cm"
    ground = scenario.get("ground", {})
    why = []
    if float(ground.get("slope_deg", 0.0)) != 0.0:
        why.append(f"ground slope {float(ground['slope_deg']):g}°")
    waypoints = scenario.get("flight", {}).get("waypoints", [[-40.0, 0.0, -3.0], [20.0, 0.0, -3.0]])
    track = _track_points(waypoints)
    steps = [o for o in scenario.get("object", [])
             if o.get("kind", "box") in ("box", "cylinder")
             and float(o.get("base_m", 0.0)) + float(o["size"][2] if o.get("kind", "box") == "box"
                                                     else o["height_m"]) >= kStepMinHeightM
             and _under_track(o, track)]
    if steps:
        why.append(f"{len(steps)} object(s) under the track")
    patches = [p for p in ground.get("platform", []) if _under_track(dict(p, kind="box", size=list(p.get("size", [4.0, 4.0])) + [0.0]), track)]
    if patches:
        why.append(f"{len(patches)} platform(s) or ditch(es) under the track")
    above = [-w[2] - ground_height_m(ground, w[0], w[1]) for w in waypoints]
    if max(above) - min(above) > kAltitudeChangeM:
        why.append(f"height above ground {min(above):.1f}–{max(above):.1f} m")
    if why:
        return SLOPES, ", ".join(why)
    return FLAT, f"flat, attitude noise {attitude:g}°, range noise {100 * range_sigma:g} cm"


# --- gate ----------------------------------------------------------------------


def right_and_wrong(found, gate_n, gate_e, width_m, truth: GateTruth):
    """Per scan: (right, wrong) booleans. A scan without a gate is neither."""
    found = np.asarray(found, bool)
    centre = truth.centre_ne
    off = np.hypot(np.asarray(gate_n, float) - centre[0], np.asarray(gate_e, float) - centre[1])
    width_off = np.abs(np.asarray(width_m, float) - truth.width_m)
    with np.errstate(invalid="ignore"):
        right = found & (off <= kRightGateCentreM) & (width_off <= kRightGateWidthM)
    wrong = found & ~right
    return right, wrong


def along_track_to_gate_m(pos_ne: np.ndarray, heading_ne: np.ndarray, truth: GateTruth) -> np.ndarray:
    """Horizontal distance from the aircraft to the gate centre, negative once the
    gate is behind (the gate centre lies behind the direction of travel)."""
    to_gate = truth.centre_ne[None, :] - pos_ne
    dist = np.hypot(to_gate[:, 0], to_gate[:, 1])
    ahead = np.einsum("ij,ij->i", to_gate, heading_ne) >= 0.0
    return np.where(ahead, dist, -dist)


def headings(pos_ne: np.ndarray) -> np.ndarray:
    """Unit direction of travel per row from successive positions (the last
    row repeats the one before; a hover keeps the previous direction)."""
    d = np.diff(pos_ne, axis=0)
    if len(d) == 0:
        return np.tile([1.0, 0.0], (len(pos_ne), 1))
    d = np.vstack([d, d[-1:]])
    norm = np.hypot(d[:, 0], d[:, 1])
    out = np.zeros_like(d)
    last = np.array([1.0, 0.0])
    for i in range(len(d)):
        if norm[i] > 1e-6:
            last = d[i] / norm[i]
        out[i] = last
    return out


@dataclass
class Detection:
    found: bool = False
    scan: int = -1
    t_s: float = float("nan")
    distance_m: float = float("nan")  # to the true gate centre, negative once passed


def first_right_gate(scan, t_s, right, distance_to_gate_m) -> Detection:
    idx = np.flatnonzero(np.asarray(right, bool))
    if len(idx) == 0:
        return Detection()
    i = int(idx[0])
    return Detection(True, int(scan[i]), float(t_s[i]), float(distance_to_gate_m[i]))


PASSAGE_HEIGHT_M = 3.0  # the gate tracker's default passage_height_m: the waypoint's height above the ground


def reported_waypoint_down_error_m(right, waypoint_d, truth_n, truth_e, truth_d, truth_hag, truth: GateTruth) -> float:
    """Down error of the fly-through waypoint of the last right gate reported,
    against PASSAGE_HEIGHT_M above the true ground at the gate centre (the
    ground under the aircraft where the flight comes nearest the centre, within
    1 m); NaN without a right gate, a waypoint or such a pass."""
    idx = np.flatnonzero(np.asarray(right, bool) & np.isfinite(np.asarray(waypoint_d, float)))
    if len(idx) == 0:
        return float("nan")
    off = np.hypot(np.asarray(truth_n) - truth.centre_ne[0], np.asarray(truth_e) - truth.centre_ne[1])
    k = int(np.argmin(off))
    if off[k] > 1.0:
        return float("nan")
    ground_d = float(truth_d[k] + truth_hag[k])
    return abs(float(waypoint_d[int(idx[-1])]) - (ground_d - PASSAGE_HEIGHT_M))


def reported_pillar_error_m(right, left_n, left_e, right_n, right_e, truth: GateTruth) -> float:
    """Horizontal error of the pillars of the last right gate reported (each matched
    to the nearer true pillar), the worse of the two; NaN if none was right."""
    idx = np.flatnonzero(np.asarray(right, bool))
    if len(idx) == 0:
        return float("nan")
    i = int(idx[-1])
    worst = 0.0
    for p in (np.array([left_n[i], left_e[i]]), np.array([right_n[i], right_e[i]])):
        d = min(np.linalg.norm(p - truth.left_ne), np.linalg.norm(p - truth.right_ne))
        worst = max(worst, float(d))
    return worst


@dataclass
class CandidateStats:
    peak_per_scan: int = 0  # most candidates in one scan
    appeared_lower_bound: int = 0  # sum of the per-scan increases of the candidate count
    distinct_chosen: int = 0  # distinct gates ever reported
    wrong_chosen_before_right: int = 0  # distinct wrong gates reported before the first right one
    wrong_scans: int = 0
    wrong_scans_before_passing: int = 0
    chosen: list = field(default_factory=list)  # [centre_n, centre_e, width, right]


def candidate_stats(candidates, found, gate_n, gate_e, width_m, right, wrong, passed) -> CandidateStats:
    """What the replay CSV tells about the candidates of a flight.

    Distinct reported gates are told apart by their centre (0.5 m) and width
    (0.6 m), following each as its boxes grow. The CSV has only the number of
    candidates per scan, not which they are: the candidates over the flight are
    bounded from below by the sum of the increases of that number.
    """
    cand = np.nan_to_num(np.asarray(candidates, float)).astype(int)
    s = CandidateStats()
    s.peak_per_scan = int(cand.max()) if len(cand) else 0
    s.appeared_lower_bound = int(np.clip(np.diff(np.concatenate([[0], cand])), 0, None).sum())
    right = np.asarray(right, bool)
    wrong = np.asarray(wrong, bool)
    s.wrong_scans = int(wrong.sum())
    s.wrong_scans_before_passing = int((wrong & ~np.asarray(passed, bool)).sum())
    seen_right = False
    for i in np.flatnonzero(np.asarray(found, bool)):
        g = np.array([gate_n[i], gate_e[i], width_m[i]], float)
        match = None
        for c in s.chosen:
            if math.hypot(c[0] - g[0], c[1] - g[1]) <= kRightGateCentreM and abs(c[2] - g[2]) <= kRightGateWidthM:
                match = c
                break
        if match is None:
            s.chosen.append([g[0], g[1], g[2], bool(right[i])])
            if not right[i] and not seen_right:
                s.wrong_chosen_before_right += 1
        else:
            match[0], match[1], match[2] = g
        seen_right = seen_right or bool(right[i])
    s.distinct_chosen = len(s.chosen)
    return s


# --- pillars (the paper's Table 1) ---------------------------------------------


def pillar_objects(scenario: dict) -> list:
    """The gate's pillars: the 'box' objects standing at the [gate] left/right points."""
    gate = scenario.get("gate")
    if not gate:
        return []
    out = []
    for key in ("left", "right"):
        ne = np.array(gate[key], float)
        for obj in scenario.get("object", []):
            if obj.get("kind", "box") == "box" and np.allclose(obj.get("center", [0.0, -3.0]), ne, atol=1e-6):
                size = np.array(obj.get("size", [0.1, 0.1, 6.0]), float)
                ground_m = ground_height_m(scenario.get("ground", {}), ne[0], ne[1])
                base_m = float(obj.get("base_m", 0.0))
                out.append({"name": key, "centre_ne": ne, "size": size, "ground_m": ground_m, "base_m": base_m})
                break
    return out


def match_pillar_box(boxes: list, pillar: dict, radius_m: float = 1.0) -> dict | None:
    """The box with the most hits whose centroid is within radius_m (horizontally)
    of the pillar; also how many boxes lie there (a pillar split into pieces)."""
    near = [b for b in boxes
            if b["hits"] > 0 and math.hypot(b["centroid"][0] - pillar["centre_ne"][0],
                                            b["centroid"][1] - pillar["centre_ne"][1]) <= radius_m]
    if not near:
        return None
    best = max(near, key=lambda b: b["hits"])
    lo, hi = np.array(best["min"], float), np.array(best["max"], float)
    c = np.array(best["centroid"], float)
    return {
        "centroid": c,
        "size": hi - lo,
        "bottom_above_ground_m": float(-hi[2] - pillar["ground_m"]),  # d is down: the bottom is max d
        "horizontal_error_m": float(math.hypot(c[0] - pillar["centre_ne"][0], c[1] - pillar["centre_ne"][1])),
        "hits": int(best["hits"]),
        "pieces": len(near),
    }

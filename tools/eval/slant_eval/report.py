"""The report: the targets of the paper's method, of the method beyond it and of the height, per mode; the tables and the figures."""

from __future__ import annotations

import math
import re
import subprocess
import tomllib
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from . import configs, metrics

PASS, FAIL, NOT_MEASURED = "PASS", "FAIL", "not measured"
DECOY_SCENARIOS = ("imav2010-clutter", "decoys-side", "decoys-behind")

# The height targets over every scenario: their group in the target rows, the mode
# the per-scenario table judges, and the limits.
PAPER_GROUP = "the paper's method"
BEYOND_GROUP = "beyond the paper"
# A mirror on the mount turns the scan's last steps to the ground below (the paper's outlook).
MIRROR_SCENARIOS = ("mirror-hover", "mirror-slope-bias")
HEIGHT_GROUP = "height"
HEIGHT_TARGET_MODE = "ours"
kAvailabilityMin = 0.99          # in every scenario
kCover2Pooled = (0.93, 0.97)     # |error| <= 2 sigma: a Gaussian 1-sigma gives 95.4 %
kCover2Each = (0.90, 0.98)
kCover3Pooled = 0.99             # |error| <= 3 sigma: a Gaussian gives 99.7 %
kCover3Each = 0.97
# Height target class by scenario name where the class derived from the scenario's
# keys (metrics.height_class) is not to be used. imav2010, the paper's simulated
# flight, is the reference of the flat class: named so that no edit of its file
# moves it to another class unnoticed.
HEIGHT_CLASS_BY_SCENARIO = {"imav2010": metrics.FLAT}


@dataclass
class SeedStudy:
    """The height of each scenario over its own seed and further ones (run.py)."""
    mode: str
    further: int  # seeds beyond the scenario's own
    step: int     # the k-th further seed is the scenario's seed + k * step
    samples: dict  # scenario -> [Scenario/RunScore height samples, own seed first]

    def pooled(self, name=None) -> dict:
        """metrics.pooled_height over one scenario's seeds (its max_m: the worst of them), or over all."""
        runs = self.samples.get(name, []) if name else [r for rs in self.samples.values() for r in rs]
        return metrics.pooled_height(runs)


@dataclass
class Context:
    quick: bool
    scenarios: dict
    modes: dict
    scores: dict  # (scenario, mode) -> RunScore
    sweeps: dict  # scenario -> mode -> [(k, CandidateStats, Detection)]
    thresholds: list
    speed: dict
    speed_name: str
    calibration: dict | None
    figures: dict
    errors: list
    warnings: list
    elapsed_s: float
    repo: Path
    seeds: SeedStudy | None = None

    def scored_runs(self):
        """(scenario, mode, RunScore) of every run that was scored, scenario by scenario."""
        for n in self.scenarios:
            for m in self.modes:
                s = self.scores.get((n, m))
                if s:
                    yield n, m, s


def fmt(x, digits=2, unit="") -> str:
    if x is None or (isinstance(x, float) and not math.isfinite(x)):
        return "—"
    return f"{x:.{digits}f}{unit}"


# --- the numbers the targets read ------------------------------------------------


def _height(ctx, name, mode, key):
    s = ctx.scores.get((name, mode))
    return s.height[key] if s else float("nan")


def _detection(ctx, name, mode, hits=None):
    """Distance ahead at the first right gate: at a hit threshold from the sweep, or the mode's own setting."""
    if hits is not None:
        for k, _, det in ctx.sweeps.get(name, {}).get(mode, []):
            if k == hits:
                return det
        return None
    s = ctx.scores.get((name, mode))
    return s.gate.detection if s and s.gate else None


def _confirmed(ctx, name, mode):
    """The "gate confirmed ahead" beyond the paper: with the tracker reporting the gate, the first right
    gate while tracker_state is "confirmed"; otherwise (the paper's scorer) the first right gate."""
    s = ctx.scores.get((name, mode))
    if not s or not s.gate:
        return None, ""
    if s.gate.reported_by_tracker and s.gate.confirmed is not None:
        return s.gate.confirmed, " (tracker: confirmed)"
    return s.gate.detection, " (first right gate)"


def _pillar_error(ctx, name, mode):
    s = ctx.scores.get((name, mode))
    if not s or not s.pillars:
        return None
    errs = [m["horizontal_error_m"] if m else float("inf") for _, m in s.pillars]
    return max(errs)


def _wrong_scans(ctx, name, mode):
    s = ctx.scores.get((name, mode))
    return s.gate.candidates.wrong_scans if s and s.gate else None


def height_class(ctx, name) -> tuple[str, str]:
    """(class, why) of a scenario for the height accuracy targets."""
    cls, why = ctx.scenarios[name].height_class
    if name in HEIGHT_CLASS_BY_SCENARIO:
        named = HEIGHT_CLASS_BY_SCENARIO[name]
        if named == cls:
            return named, f"{why}; named in report.py"
        return named, f"named in report.py (its keys give {cls}: {why})"
    return cls, why


def pooled_height(ctx, mode) -> dict:
    """metrics.pooled_height over every scored scenario of a mode."""
    return metrics.pooled_height([s.height_sample(ctx.scenarios[n]) for n, m, s in ctx.scored_runs() if m == mode])


def _pct(x, limits=()) -> str:
    """x as a percentage with one decimal, or more where one decimal would show a
    limit that x does not reach (89.98 % against 90 %, not "90.0 %")."""
    if x is None or not math.isfinite(x):
        return "—"
    digits = 1
    while digits < 4 and any(x != lim and round(100 * x, digits) == round(100 * lim, digits) for lim in limits):
        digits += 1
    return fmt(100 * x, digits, " %")


def _count(n, what) -> str:
    return f"{n} {what}" + ("" if n == 1 else "s")


def _between(x, lo, hi=math.inf) -> str:
    return PASS if lo <= x <= hi else FAIL


def height_checks(ctx, name, mode) -> dict:
    """One scenario and mode against the per-scenario height targets:
    {target: (value or NaN, text, status)} for availability, within_2sigma,
    within_3sigma and accuracy (RMSE and max |error| against its class' limits)."""
    s = ctx.scores.get((name, mode))
    nan = float("nan")
    if not s:
        return {k: (nan, "—", NOT_MEASURED) for k in ("availability", "within_2sigma", "within_3sigma", "accuracy")}
    h = s.height
    out = {}
    for key, lo, hi in (("availability", kAvailabilityMin, math.inf), ("within_2sigma", *kCover2Each),
                        ("within_3sigma", kCover3Each, math.inf)):
        v = h[key]
        out[key] = (v, _pct(v, (lo, hi)), _between(v, lo, hi)) if math.isfinite(v) else (nan, "—", NOT_MEASURED)
    rmse_lim, max_lim = metrics.HEIGHT_LIMITS_M[height_class(ctx, name)[0]]
    rmse, mx = h["rmse_m"], h["max_m"]
    if math.isfinite(rmse):
        out["accuracy"] = (rmse, f"{rmse:.3f} / {mx:.3f} m", PASS if rmse <= rmse_lim and mx <= max_lim else FAIL)
    else:
        out["accuracy"] = (nan, "no valid height", FAIL)
    return out


def parse_calibration(text: str) -> dict:
    """kappa_deg / roll_deg from slant-calibrate's TOML lines (cli.md)."""
    out = {}
    for key in ("kappa_deg", "roll_deg"):
        m = re.search(rf"^\s*{key}\s*=\s*([-+0-9.eE]+)", text, re.M)
        if m:
            out[key] = float(m.group(1))
    return out


def targets(ctx) -> list:
    """[(group, what, paper reported, target, {mode: (value text, status)})]."""
    rows = []

    def row(group, what, paper, target, measure):
        rows.append((group, what, paper, target, {m: measure(m) for m in ctx.modes}))

    def at_most(value, limit, digits=3, unit=" m"):
        if value is None or not math.isfinite(value):
            return ("no value" if value is not None else "—", FAIL if value is not None else NOT_MEASURED)
        return (fmt(value, digits, unit), PASS if value <= limit else FAIL)

    def has(*names):
        return all(n in ctx.scenarios for n in names)

    def need(names, f):
        return (lambda m: f(m)) if has(*names) else (lambda m: ("—", NOT_MEASURED))

    def detected(det, limit):
        if det is None:
            return ("—", NOT_MEASURED)
        if not det.found:
            return ("never right", FAIL)
        return (fmt(det.distance_m, 2, " m"), PASS if det.distance_m >= limit else FAIL)

    def wrong_total(m):
        parts = [(n, _wrong_scans(ctx, n, m)) for n in DECOY_SCENARIOS if n in ctx.scenarios]
        if not parts or any(v is None for _, v in parts):
            return ("—", NOT_MEASURED)
        total = sum(v for _, v in parts)
        detail = ", ".join(f"{n} {v}" for n, v in parts)
        return (f"{total} scans ({detail})", PASS if total == 0 else FAIL)

    def speed(m):
        s = ctx.speed.get(m)
        if not s:
            return ("—", NOT_MEASURED)
        text = f"{s['scans_per_s_wall']:,.0f} scans/s wall ({s['scans_per_s_cpu']:,.0f} per CPU-second)"
        return (text, PASS if s["scans_per_s_wall"] >= 20000 else FAIL)

    def calibration(_m):
        c = ctx.calibration
        if c is None:
            return ("—", NOT_MEASURED)
        if "error" in c:
            return (c["error"], NOT_MEASURED)
        k, r = c.get("kappa_deg"), c.get("roll_deg")
        if k is None or r is None:
            return ("kappa_deg / roll_deg missing in the output", FAIL)
        ok = abs(k - 13.5) <= 0.1 and abs(r) <= 0.1
        return (f"kappa {k:.2f}° (truth 13.50), roll {r:.2f}° (truth 0.00)", PASS if ok else FAIL)

    flat = "imav2010"
    row(PAPER_GROUP, "height RMSE, flat, paper-level noise (imav2010)", "σ ≈ 0.15 m (sim)", "≤ 0.05 m",
        need([flat], lambda m: at_most(_height(ctx, flat, m, "rmse_m"), 0.05)))
    row(PAPER_GROUP, "height max error (imav2010)", "≈ 0.5 m (sim)", "≤ 0.15 m",
        need([flat], lambda m: at_most(_height(ctx, flat, m, "max_m"), 0.15)))
    row(PAPER_GROUP, "gate detected ahead, hit threshold 20, 3 m, 5 m/s (imav2010)", "11 m", "≥ 11 m",
        need([flat], lambda m: detected(_detection(ctx, flat, m, hits=20), 11.0)))
    row(PAPER_GROUP, "wrong gate ever reported, clutter scenario (imav2010-clutter, scans)", "5–10 candidates", "none",
        need(["imav2010-clutter"], lambda m: (lambda v: (f"{v} scans", PASS if v == 0 else FAIL))(
            _wrong_scans(ctx, "imav2010-clutter", m))))
    row(PAPER_GROUP, "pillar centroid error, horizontal (imav2010, worse pillar)", "0.02 m", "≤ 0.05 m",
        need([flat], lambda m: at_most(_pillar_error(ctx, flat, m), 0.05)))
    row(PAPER_GROUP, f"replay speed, one core (timed replay: {ctx.speed_name})", "—", "≥ 20 000 scans/s", speed)

    def flat7(m):
        rmse, mx = _height(ctx, flat, m, "rmse_m"), _height(ctx, flat, m, "max_m")
        ok = math.isfinite(rmse) and rmse <= 0.03 and mx <= 0.10
        return (f"{fmt(rmse, 3)} m, max {fmt(mx, 3)} m", PASS if ok else FAIL)

    def slopes(m):
        vals = {n: _height(ctx, n, m, "rmse_m") for n in ("slope", "slope-down")}
        below = {n: _height(ctx, n, m, "terrain_rmse_m") for n in vals}
        worst = max(vals.values())
        text = f"{fmt(worst, 3)} m (" + ", ".join(f"{n} {fmt(v, 3)}" for n, v in vals.items()) + ")"
        if any(math.isfinite(v) for v in below.values()):
            text += "; from below only: " + ", ".join(f"{n} {fmt(v, 3)}" for n, v in below.items())
        return (text, PASS if math.isfinite(worst) and worst <= 0.10 else FAIL)

    row(BEYOND_GROUP, "height RMSE, flat, paper-level noise 0.5° (imav2010)", "≈ 0.10 m", "≤ 0.03 m, max ≤ 0.10 m",
        need([flat], flat7))
    row(BEYOND_GROUP, "height RMSE, ground sloping ±5° (slope, slope-down; the worse)", "≈ 1–2 m", "≤ 0.10 m",
        need(["slope", "slope-down"], slopes))
    row(BEYOND_GROUP, "height RMSE, heavy noise: 2° attitude, 3 cm range, 5 % dropout (heavy-noise)", "≈ 0.4 m", "≤ 0.15 m",
        need(["heavy-noise"], lambda m: at_most(_height(ctx, "heavy-noise", m, "rmse_m"), 0.15)))
    def confirmed_ahead(m):
        det, how = _confirmed(ctx, flat, m)
        value, status = detected(det, 12.5)
        return (value + how if det is not None else value, status)

    row(BEYOND_GROUP, "gate confirmed ahead, 3 m, 5 m/s, κ 12° (imav2010)", "≈ 10–11 m", "≥ 12.5 m",
        need([flat], confirmed_ahead))
    row(BEYOND_GROUP, "scans with a wrong gate reported, scenarios with decoys", "many", "0",
        need(["imav2010-clutter"], wrong_total))
    def reported_pillars(m):
        vals = {}
        for n in ("imav2010", "imav2010-clutter"):
            s = ctx.scores.get((n, m))
            vals[n] = s.gate.pillar_error_m if s and s.gate else float("nan")
        worst = max(vals.values())
        text = f"{fmt(worst, 3)} m (" + ", ".join(f"{n} {fmt(v, 3)}" for n, v in vals.items()) + ")"
        return (text, PASS if math.isfinite(worst) and worst <= 0.03 else FAIL)

    row(BEYOND_GROUP, "pillar position error, horizontal: the pillars of the last right gate reported "
        "(imav2010, imav2010-clutter; the worse)", "≈ 0.05 m", "≤ 0.03 m",
        need([flat, "imav2010-clutter"], reported_pillars))
    row(BEYOND_GROUP, "calibration: κ off by 1.5°, mount roll off by 1° (calibration-flat)", "—", "both within 0.1°",
        calibration)

    mirrored = [n for n in MIRROR_SCENARIOS if n in ctx.scenarios]

    def mirror_height(m):
        vals = {n: (_height(ctx, n, m, "rmse_m"), _height(ctx, n, m, "max_m")) for n in mirrored}
        rmse, mx = max(v[0] for v in vals.values()), max(v[1] for v in vals.values())
        ok = math.isfinite(rmse) and rmse <= 0.03 and mx <= 0.10
        text = f"{fmt(rmse, 3)} m, max {fmt(mx, 3)} m (" + ", ".join(
            f"{n} {fmt(r, 3)} / {fmt(x, 3)}" for n, (r, x) in vals.items()) + ")"
        return (text, PASS if ok else FAIL)

    row(BEYOND_GROUP, "height with a mirror turning the last steps down (" + ", ".join(MIRROR_SCENARIOS) +
        "; the worse): RMSE / max", "outlook", "≤ 0.03 m, max ≤ 0.10 m", need(MIRROR_SCENARIOS, mirror_height))

    names = list(ctx.scenarios)

    def every(key, describe, members=names):
        """A per-scenario target over the members: PASS when each measured one passes."""
        def measure(m):
            if not members:
                return ("no scenario of this class", NOT_MEASURED)
            checks = {n: height_checks(ctx, n, m)[key] for n in members}
            measured = {n: c for n, c in checks.items() if c[2] != NOT_MEASURED}
            if not measured:
                return ("—", NOT_MEASURED)
            failed = [n for n, c in measured.items() if c[2] == FAIL]
            text = describe(measured, m)
            if failed:
                text += f"; failing: {', '.join(failed)}"
            else:
                text += f"; all {len(measured)} pass" if len(measured) > 1 else "; passes"
            missing = [n for n in members if n not in measured]
            if missing:
                text += f"; not measured: {', '.join(missing)}"
            return (text, FAIL if failed else PASS)
        return measure

    def lowest(measured, _m):
        n = min(measured, key=lambda k: measured[k][0])
        return f"lowest {measured[n][1]} ({n})"

    def extremes(measured, _m):
        lo = min(measured, key=lambda k: measured[k][0])
        hi = max(measured, key=lambda k: measured[k][0])
        return f"{measured[lo][1]} ({lo}) to {measured[hi][1]} ({hi})"

    def worst_errors(measured, m):
        def worst(key):
            vals = {n: ctx.scores[(n, m)].height[key] for n in measured}
            n = max(vals, key=lambda k: vals[k] if math.isfinite(vals[k]) else math.inf)
            return f"{fmt(vals[n], 3)} m ({n})"
        return f"worst RMSE {worst('rmse_m')}, worst max {worst('max_m')}"

    def pooled(key, lo, hi=math.inf):
        def measure(m):
            p = pooled_height(ctx, m)
            v = p[key]
            if not math.isfinite(v):
                return ("—", NOT_MEASURED)
            text = f"{_pct(v, (lo, hi))} of {p['valid_scans']} valid scans, {_count(p['runs'], 'scenario')}"
            if p["sigma_missing_scans"]:
                text += f", {p['sigma_missing_scans']} without a σ"
            return (text, _between(v, lo, hi))
        return measure


    row(HEIGHT_GROUP, "height availability: valid heights / scans whose downward rays meet the ground "
        f"(≥ {metrics.kMinGroundRays} ground returns), every scenario", "—",
        f"≥ {100 * kAvailabilityMin:.0f} % in each", every("availability", lowest))
    row(HEIGHT_GROUP, "height within 2σ of the truth (σ = `height_sigma_m`), pooled over all scenarios", "—",
        f"{100 * kCover2Pooled[0]:.0f}–{100 * kCover2Pooled[1]:.0f} %", pooled("within_2sigma", *kCover2Pooled))
    row(HEIGHT_GROUP, "height within 2σ of the truth, each scenario", "—",
        f"{100 * kCover2Each[0]:.0f}–{100 * kCover2Each[1]:.0f} % in each", every("within_2sigma", extremes))
    row(HEIGHT_GROUP, "height within 3σ of the truth, pooled over all scenarios", "—",
        f"≥ {100 * kCover3Pooled:.0f} %", pooled("within_3sigma", kCover3Pooled))
    row(HEIGHT_GROUP, "height within 3σ of the truth, each scenario", "—", f"≥ {100 * kCover3Each:.0f} % in each",
        every("within_3sigma", lowest))
    for cls, (rmse_lim, max_lim) in metrics.HEIGHT_LIMITS_M.items():
        members = [n for n in names if height_class(ctx, n)[0] == cls]
        row(HEIGHT_GROUP, f"height RMSE and max error, class {cls}: "
            + (", ".join(members) if members else "no scenario"), "—",
            f"≤ {rmse_lim:.2f} m, max ≤ {max_lim:.2f} m", every("accuracy", worst_errors, members))
    return rows


# --- output -------------------------------------------------------------------------


def _git(repo, *args):
    try:
        return subprocess.run(["git", "-C", str(repo), *args], capture_output=True, text=True,
                              timeout=10).stdout.strip()
    except (OSError, subprocess.TimeoutExpired):
        return ""


def _table(header, rows) -> list:
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    lines += ["| " + " | ".join(str(c) for c in r) + " |" for r in rows]
    return lines + [""]


def targets_table(ctx, rows, group) -> list:
    header = ["what", "the paper", "target"] + [f"{m}" for m in ctx.modes]
    body = []
    for row_group, what, paper, target, per_mode in rows:
        if row_group != group:
            continue
        body.append([what, paper, target] + [f"{v} **{s}**" if s != NOT_MEASURED else f"{v} ({s})"
                                              for v, s in (per_mode[m] for m in ctx.modes)])
    return _table(header, body)


def _img(ctx, key, alt):
    path = ctx.figures.get(key)
    return [f"![{alt}]({Path(path).name})", ""] if path else [f"*({alt}: not drawn)*", ""]


def height_targets_section(ctx, rows) -> list:
    """The height targets over every scenario: the rows per mode, then each scenario in HEIGHT_TARGET_MODE."""
    L = ["### Height: availability, accuracy and σ coverage (every scenario)", "",
         "Availability = scans with a valid height / scans whose downward rays meet the ground: at least "
         f"{metrics.kMinGroundRays} of the scan's returns came from the ground (the truth column `ground_rays` "
         f"of `slant-sim`; {metrics.kMinGroundRays} is the height method's default `min_ground_rays`); a truth "
         "file without that column counts every scan. σ = the replay's `height_sigma_m`, the uncertainty the "
         "height claims; where a mode gives none (0 or empty), the coverage is not measured. Pooled = over "
         "the valid scans of all scenarios together. RMSE and max |error| over the valid scans, against the "
         "limits of the scenario's class: "
         + "; ".join(f"**{c}** ≤ {r:.2f} m, max ≤ {m:.2f} m" for c, (r, m) in metrics.HEIGHT_LIMITS_M.items())
         + f". Heavy noise: attitude noise ≥ {metrics.kHeavyAttitudeSigmaDeg:g}° or range noise ≥ "
         f"{100 * metrics.kHeavyRangeSigmaM:g} cm (it takes precedence); slopes/steps/altitude: a sloping "
         f"ground, a box or cylinder at least {100 * metrics.kStepMinHeightM:g} cm high under the track, or "
         f"heights above ground at the waypoints more than {100 * metrics.kAltitudeChangeM:g} cm apart; "
         "flat otherwise. The class comes from the scenario's keys unless `HEIGHT_CLASS_BY_SCENARIO` in "
         "`tools/eval/slant_eval/report.py` names it.", ""]
    L += targets_table(ctx, rows, HEIGHT_GROUP)
    mode = HEIGHT_TARGET_MODE
    L += [f"Each scenario in the mode **{mode}**:", ""]
    if mode not in ctx.modes:
        return L + [f"The mode {mode} did not run.", ""]

    def cell(check):
        _, text, status = check
        return text if status == NOT_MEASURED else f"{text} **{status}**"

    body = []
    for n in ctx.scenarios:
        cls, why = height_class(ctx, n)
        c = height_checks(ctx, n, mode)
        body.append([n, f"{cls} ({why})", cell(c["availability"]), cell(c["within_2sigma"]),
                     cell(c["within_3sigma"]), cell(c["accuracy"])])
    p = pooled_height(ctx, mode)
    pooled2 = (p["within_2sigma"], _pct(p["within_2sigma"], kCover2Pooled),
               _between(p["within_2sigma"], *kCover2Pooled) if math.isfinite(p["within_2sigma"]) else NOT_MEASURED)
    pooled3 = (p["within_3sigma"], _pct(p["within_3sigma"], (kCover3Pooled,)),
               _between(p["within_3sigma"], kCover3Pooled) if math.isfinite(p["within_3sigma"]) else NOT_MEASURED)
    body.append(["**all (pooled)**", "—", _pct(p["availability"]), cell(pooled2), cell(pooled3),
                 f"{fmt(p['rmse_m'], 3)} / {fmt(p['max_m'], 3)} m"])
    return L + _table(["scenario", "class (why)", f"availability (≥ {100 * kAvailabilityMin:.0f} %)",
                       f"≤ 2σ ({100 * kCover2Each[0]:.0f}–{100 * kCover2Each[1]:.0f} %; pooled "
                       f"{100 * kCover2Pooled[0]:.0f}–{100 * kCover2Pooled[1]:.0f} %)",
                       f"≤ 3σ (≥ {100 * kCover3Each:.0f} %; pooled ≥ {100 * kCover3Pooled:.0f} %)",
                       "RMSE / max (class limits)"], body)


def height_coverage_section(ctx) -> list:
    """Every scenario and mode: availability, RMSE, max and the σ coverage; the pooled figures per mode."""
    L = ["## Height: availability, error and σ coverage", "",
         "Availability = available / meeting the ground: the scans whose downward rays meet the ground "
         f"(`ground_rays` ≥ {metrics.kMinGroundRays}), and those of them with a valid height (a valid height on "
         "another scan, a prediction, is not counted there); RMSE and max |error| over all valid scans; "
         "≤ kσ = share of the valid scans with |error| ≤ k × `height_sigma_m` (— where the mode gives no σ). "
         "The pooled rows take the scans of all scenarios together.", ""]
    body = []

    def cells(h):
        return [f"{h['available_scans']} / {h['ground_scans']}", _pct(h["availability"]), fmt(h["rmse_m"], 3),
                fmt(h["max_m"], 3), _pct(h["within_2sigma"]), _pct(h["within_3sigma"])]

    for n in ctx.scenarios:
        for m in ctx.modes:
            s = ctx.scores.get((n, m))
            body.append([n, m] + (cells(s.height) if s else ["—"] * 6))
    for m in ctx.modes:
        body.append(["**all (pooled)**", m] + cells(pooled_height(ctx, m)))
    return L + _table(["scenario", "mode", "available / meeting the ground", "availability", "RMSE [m]", "max [m]",
                       "≤ 2σ", "≤ 3σ"], body)


def seed_section(ctx) -> list:
    """The height over each scenario's own seed and the further ones, pooled per scenario."""
    st = ctx.seeds
    if st is None:
        return []
    L = [f"## Height over {st.further + 1} seeds of every scenario ({st.mode})", "",
         f"The same flights with other draws of every random effect (noise, dropouts, the rough ground's "
         f"field, the sensor's effects): each scenario's own seed and {st.further} more (its seed + k × {st.step}). "
         "One seed is one sample of errors that are correlated over seconds; these figures are what a flight "
         "of that kind is expected to show. RMSE and σ coverage over the scans of all its seeds together; "
         "max: the worst of them; availability as above.", ""]
    body = []
    for n in ctx.scenarios:
        if n not in st.samples:
            continue
        h = st.pooled(n)
        body.append([n, height_class(ctx, n)[0], str(h["runs"]), _pct(h["availability"]), fmt(h["rmse_m"], 3),
                     fmt(h["max_m"], 3), _pct(h["within_2sigma"], kCover2Each),
                     _pct(h["within_3sigma"], (kCover3Each,))])
    h = st.pooled()
    body.append(["**all (pooled)**", "—", str(h["runs"]), _pct(h["availability"]), fmt(h["rmse_m"], 3),
                 fmt(h["max_m"], 3), _pct(h["within_2sigma"], kCover2Pooled),
                 _pct(h["within_3sigma"], (kCover3Pooled,))])
    return L + _table(["scenario", "class", "seeds", "availability", "RMSE [m]", "worst max [m]", "≤ 2σ", "≤ 3σ"],
                      body)


def markdown(ctx, rows) -> str:
    L = []
    commit = _git(ctx.repo, "rev-parse", "--short", "HEAD")
    dirty = _git(ctx.repo, "status", "--porcelain", "--untracked-files=no", "--", "src", "include", "apps",
                 "drivers", "tools/sim")
    L += ["# slant — evaluation against the paper (Krause 2012)", ""]
    L += [f"Generated by `tools/eval/run.py{' --quick' if ctx.quick else ''}` (`make eval`) at commit `{commit}`"
          + (" with uncommitted changes in the code under test" if dirty else "")
          + f", in {ctx.elapsed_s:.0f} s. Every number below is measured by that run: the simulator "
          "(`slant-sim`) writes the recording and the truth, the real onboard code (`slant-replay`) "
          "processes it, and the script compares the two. Regenerate it rather than edit it.", ""]
    if ctx.errors:
        L += ["**Problems in this run** (the affected numbers are missing):", ""]
        L += [f"- {e}" for e in ctx.errors] + [""]
    if ctx.warnings:
        L += ["**Notes on this run:**", ""] + [f"- {w}" for w in ctx.warnings] + [""]
    L += ["## Modes", ""]
    for mode, path in ctx.modes.items():
        with open(path, "rb") as f:
            tables = tomllib.load(f)
        settings = [f"`{t}.{k} = {configs.dump({t: {k: v}}).splitlines()[1].split(' = ', 1)[1]}`"
                    for t, keys in tables.items() for k, v in keys.items()]
        shown = Path(path).relative_to(ctx.repo) if Path(path).is_relative_to(ctx.repo) else Path(path).name
        L.append(f"- **{mode}** — `{shown}`: "
                 + (", ".join(settings) if settings else "no settings: the defaults of the code under test."))
    ours = {n: ctx.scores[(n, "ours")].height["source_share"] for n in ctx.scenarios if (n, "ours") in ctx.scores}
    uses_terrain = any("terrain" in s for s in ours.values())
    L += ["", f"At this commit the defaults {'take' if uses_terrain else 'do not take'} the height from the "
          "ground model" + ("." if uses_terrain else ": the mode **terrain** shows the ground-model height "
                            "on top of the defaults; it disappears from the report once the defaults use it."), ""]
    L += ["## Scenarios", ""]
    L += _table(["scenario", "scans", "what it is"],
                [[f"`{n}`", len(sc.truth["scan"]), sc.summary] for n, sc in ctx.scenarios.items()])

    L += ["## Targets", "", "Measured on the scenarios named in each row; **PASS**/**FAIL** against the "
          "target. A wrong gate is a reported gate whose centre is more than 0.5 m from the true "
          "gate centre or whose width is off by more than 0.6 m. Distances to the gate are horizontal, from "
          "the true aircraft position to the true gate centre.", "", "### The paper's method, built", ""]
    L += targets_table(ctx, rows, PAPER_GROUP)
    L += ["### Beyond the paper", ""]
    L += targets_table(ctx, rows, BEYOND_GROUP)
    L += ["\"Confirmed ahead\": where the reported gate comes from the gate tracker (every reported gate "
          "has a `tracker_state`), the first scan reporting the right gate while `tracker_state` is confirmed; "
          "with the paper's scorer, which has no confirmation, the first scan reporting the right gate.", ""]
    L += height_targets_section(ctx, rows)

    L += ["## Height above ground (paper Figs. 7 and 8)", "",
          "Error = estimate − true height of the body origin above the ground directly below. "
          "**all valid**: every scan with a valid height; **from below**: only the scans whose height came "
          "from the ground under the aircraft (`height_source` = terrain: the ground model, or mirror: the rays a "
          "mirror on the mount turns down), the rest being the per-scan "
          "median of the ground ahead (`scan`) or the filter's prediction (`predicted`). Valid % counts every "
          "scan of the flight. The paper reports σ ≈ 0.15 m and max ≈ 0.5 m in simulation.", ""]
    body = []
    for n in ctx.scenarios:
        for m in ctx.modes:
            s = ctx.scores.get((n, m))
            if not s:
                body.append([n, m] + ["—"] * 9)
                continue
            h = s.height
            share = ", ".join(f"{k} {100 * v:.0f} %" for k, v in h["source_share"].items())
            body.append([n, m, f"{100 * h['valid_fraction']:.1f}", fmt(h["rmse_m"], 3), fmt(h["max_m"], 3),
                         fmt(h["p95_m"], 3), fmt(h["mean_m"], 3), fmt(h["std_m"], 3),
                         fmt(h["terrain_rmse_m"], 3), fmt(h["terrain_max_m"], 3), share or "—"])
    L += _table(["scenario", "mode", "valid %", "RMSE all valid [m]", "max [m]", "p95 [m]", "mean [m]",
                 "σ [m]", "RMSE from below [m]", "max from below [m]", "height source"], body)
    for n in ctx.scenarios:
        L += [f"### {n}", ""] + _img(ctx, f"height-{n}", f"height, {n}")
    L += height_coverage_section(ctx)
    L += seed_section(ctx)

    L += ["## Pillar boxes vs truth (paper Table 1)", "",
          "For each true pillar (0.1 × 0.1 × 6 m at the scenario's `[gate]` points) the box with the most hits "
          "whose centroid lies within 1 m of it, from `--final`. Size is north × east × height; the bottom is "
          "its height above the ground at the pillar; pieces = boxes within 1 m (a pillar split in several). "
          "The paper's simulated pillar: centroid (0.02, −3, −2.4), box 0.07 × 0.5 × 3.6 m, bottom 0.15 m.", ""]
    body = []
    for n, m, s in ctx.scored_runs():
        for pillar, match in s.pillars:
            truth = (f"({pillar['centre_ne'][0]:.2f}, {pillar['centre_ne'][1]:.2f}, "
                     f"{-(pillar['ground_m'] + pillar['base_m'] + pillar['size'][2] / 2):.2f})")
            if match is None:
                body.append([n, m, pillar["name"], truth, "no box", "", "", "", "", ""])
                continue
            c, sz = match["centroid"], match["size"]
            body.append([n, m, pillar["name"], truth, f"({c[0]:.2f}, {c[1]:.2f}, {c[2]:.2f})",
                         fmt(match["horizontal_error_m"], 3), f"{sz[0]:.2f} × {sz[1]:.2f} × {sz[2]:.2f}",
                         fmt(match["bottom_above_ground_m"], 2), match["hits"], match["pieces"]])
    L += _table(["scenario", "mode", "pillar", "truth centre (n, e, d)", "box centroid (n, e, d)",
                 "horizontal error [m]", "box size [m]", "bottom above ground [m]", "hits", "pieces"], body)

    L += ["## Gate", "",
          "Per scenario and mode at the mode's own settings: where the reported gate comes from (tracker: "
          "every reported gate has a tracker state; scorer: the paper's most confident pair); the first scan that reports the right gate and the distance to the gate then (negative: "
          "only after passing it); the same while the tracker says confirmed (tracker only); the pillars and the "
          "fly-through waypoint of the last right gate reported (`gate_waypoint_d` against "
          f"{metrics.PASSAGE_HEIGHT_M:g} m above the true ground where the flight passes nearest the gate centre; the "
          "paper's method flies through at the present altitude); scans reporting a wrong gate, in "
          "all and before the aircraft passes the gate; distinct gates reported over the flight; the gate at "
          "the end (`--final`; a tracker reports none once the gate is passed).", ""]
    body = []
    for n, m, s in ctx.scored_runs():
        if not s.gate:
            continue
        d, c = s.gate.detection, s.gate.candidates
        g = s.final_gate
        final = (f"({g['center'][0]:.2f}, {g['center'][1]:.2f}) w {g['width_m']:.2f} m, {g['hits']} hits"
                 if g else "none")
        conf = s.gate.confirmed
        conf_text = ("—" if conf is None or not s.gate.reported_by_tracker
                     else f"{conf.distance_m:.1f} m" if conf.found else "never")
        body.append([n, m, "tracker" if s.gate.reported_by_tracker else "scorer",
                     f"{d.t_s:.2f} s" if d.found else "never", fmt(d.distance_m, 1), conf_text,
                     fmt(s.gate.pillar_error_m, 3), fmt(s.gate.waypoint_error_m, 2),
                     c.wrong_scans, c.wrong_scans_before_passing, c.distinct_chosen,
                     c.wrong_chosen_before_right, c.peak_per_scan, final])
    L += _table(["scenario", "mode", "gate from", "first right gate", "distance ahead [m]",
                 "right and tracker confirmed, ahead", "pillar error of the last right gate [m]",
                 "its waypoint's down error [m]",
                 "wrong-gate scans",
                 "… before passing", "distinct gates reported", "wrong ones before the right one",
                 "most candidates in one scan", "gate at the end"], body)

    L += ["## Gate candidates vs hit threshold (paper Fig. 11)", "",
          f"Replays with `[gate] min_hits = k` on top of each mode, k = {', '.join(map(str, ctx.thresholds))}. "
          "The paper: 259 candidates over a flight without a threshold, 5 with 12 hits (the real gate found "
          "first), 5–10 with 20. The replay's CSV gives only the number of candidates per scan, not which they "
          "are, so the candidates over the flight are shown as a lower bound (the sum of the per-scan increases "
          "of that number) next to the most in one scan; the wrong gates before the right one are the distinct "
          "gates actually reported. A gate method that does not use the hit threshold (the tracker) gives flat "
          "lines.", ""]
    L += _img(ctx, "candidates", "gate candidates vs hit threshold")
    L += ["## Detection distance vs hit threshold (paper Fig. 12)", "",
          "Distance to the true gate centre at the first scan reporting the right gate. The paper: ≈ 15 m with "
          "few hits, 11 m at 20 hits (3 m, 5 m/s), ≈ 8–9 m at 40.", ""]
    L += _img(ctx, "detection", "detection distance vs hit threshold")
    for n, modes in ctx.sweeps.items():
        body = []
        for m, rows_ in modes.items():
            for k, cs, det in rows_:
                body.append([m, k, cs.appeared_lower_bound, cs.peak_per_scan, cs.distinct_chosen,
                             cs.wrong_chosen_before_right, cs.wrong_scans, fmt(det.distance_m, 1) if det.found else
                             "never"])
        L += [f"<details><summary>{n}: the numbers</summary>", ""]
        L += _table(["mode", "hit threshold", "candidates appeared (≥)", "most in one scan",
                     "distinct gates reported", "wrong before right", "wrong-gate scans", "detected at [m]"], body)
        L += ["</details>", ""]

    L += ["## Point cloud, boxes and gate (paper Fig. 10)", "",
          "Ground points grey, obstacle points red (subsampled), boxes blue, the gate at the end green (where "
          "the replay reports none at the end, as a tracker does once the gate is passed: the last gate the "
          "CSV reports, drawn dashed on the ground in the 3-D view), the true pillars black squares and the true "
          "gate centre a black cross.", ""]
    for n in ctx.scenarios:
        if f"scene-{n}" in ctx.figures:
            L += [f"### {n}", ""] + _img(ctx, f"scene-{n}", f"scene, {n}")

    L += ["## Replay speed", ""]
    if ctx.speed:
        L += [f"Wall clock of `slant-replay` (no output files) over {ctx.speed_name}, best of 5, on the shared "
              "2-core development machine while others build: an indication, not a benchmark.", ""]
        L += _table(["mode", "scans", "wall [s]", "scans/s (wall)", "CPU [s]", "scans/s (CPU)"],
                    [[m, s["scans"], fmt(s["wall_s"], 3), f"{s['scans_per_s_wall']:,.0f}", fmt(s["cpu_s"], 3),
                      f"{s['scans_per_s_cpu']:,.0f}"] for m, s in ctx.speed.items()])
    else:
        L += ["Not measured in this run.", ""]

    L += ["## Not measurable from the replay's outputs yet", "",
          "- **Candidates over a flight (Fig. 11, the paper's 259):** the CSV carries `gate_candidates` per scan "
          "but not the candidates' identities. A per-scan list of the listed candidates (`Gate::listed`: "
          "`left_id`, `right_id`, `hits`), e.g. a `slant-replay --candidates OUT.csv` with one row per scan "
          "and candidate, would let the evaluation count the distinct pairs exactly.",
          "- **Which gate method a mode uses** is not written anywhere; the evaluation infers it from the CSV "
          "(tracker when every reported gate has a tracker state). A `gate_method` column or `--final` key "
          "that is present also when no gate is reported would remove the guess.",
          "- **Fly-through waypoint and gate confidence** of the tracker: not in the CSV; not scored.",
          "- **Pillar cores**: the tracker's pillar positions are scored through the reported gate "
          "(`gate_left_*` / `gate_right_*`), but their size and bottom are not output, so Table 1 shows the "
          "boxes of `--final` (flags and wires included) for both modes.", ""]
    return "\n".join(L)


def console(ctx, rows) -> str:
    """The targets as plain text, for the terminal and the ctest log."""
    out = []
    for group in (PAPER_GROUP, BEYOND_GROUP, HEIGHT_GROUP):
        out.append(f"{group} targets:" if group != HEIGHT_GROUP else f"{group} targets (every scenario):")
        for row_group, what, paper, target, per_mode in rows:
            if row_group == group:
                cells = "; ".join(f"{m}: {v} [{s}]" for m, (v, s) in per_mode.items())
                out.append(f"  {what} (target {target}): {cells}")
    for (n, m), s in ctx.scores.items():
        h = s.height
        det = s.gate.detection if s.gate else None
        out.append(f"{n} {m}: valid {100 * h['valid_fraction']:.1f} %, RMSE {fmt(h['rmse_m'], 3)} m, "
                   f"max {fmt(h['max_m'], 3)} m, p95 {fmt(h['p95_m'], 3)} m; gate "
                   + (f"right at {det.distance_m:.1f} m" if det and det.found else "never right"))
        out.append(f"{n} {m}: height available {_pct(h['availability'])} of {h['ground_scans']} scans meeting "
                   f"the ground, within 2σ {_pct(h['within_2sigma'])}, within 3σ {_pct(h['within_3sigma'])}")
    return "\n".join(out)


def summary(ctx, rows) -> dict:
    """The numbers as JSON (summary.json), for scripts and the ctest."""
    def clean(x):
        if isinstance(x, float) and not math.isfinite(x):
            return None
        if isinstance(x, (np.floating, np.integer)):
            return clean(x.item())
        return x

    runs = {}
    for (n, m), s in ctx.scores.items():
        entry = {"height": {k: clean(v) for k, v in s.height.items()}, "boxes": s.boxes}
        if s.gate:
            d, c = s.gate.detection, s.gate.candidates
            entry["gate"] = {"detected": d.found, "distance_m": clean(d.distance_m), "t_s": clean(d.t_s),
                             "wrong_scans": c.wrong_scans, "distinct_chosen": c.distinct_chosen}
        entry["pillars"] = [{"name": p["name"], "horizontal_error_m": clean(mm["horizontal_error_m"]) if mm else None}
                            for p, mm in s.pillars]
        runs[f"{n}/{m}"] = entry
    sweeps = {n: {m: [{"hits": k, "appeared_lower_bound": cs.appeared_lower_bound, "peak": cs.peak_per_scan,
                       "wrong_before_right": cs.wrong_chosen_before_right,
                       "distance_m": clean(det.distance_m)} for k, cs, det in r] for m, r in modes.items()}
              for n, modes in ctx.sweeps.items()}
    height_targets = {
        "mode": HEIGHT_TARGET_MODE,
        "min_ground_rays": metrics.kMinGroundRays,
        "classes": {n: {"class": c, "why": why, "rmse_max_limits_m": list(metrics.HEIGHT_LIMITS_M[c])}
                    for n in ctx.scenarios for c, why in [height_class(ctx, n)]},
        "scenarios": {n: {k: {"value": clean(v), "status": st} for k, (v, _, st) in
                          height_checks(ctx, n, HEIGHT_TARGET_MODE).items()} for n in ctx.scenarios},
        "pooled": {m: {k: clean(v) for k, v in pooled_height(ctx, m).items()} for m in ctx.modes},
    }
    return {
        "quick": ctx.quick, "modes": list(ctx.modes), "scenarios": list(ctx.scenarios), "runs": runs,
        "sweeps": sweeps, "speed": ctx.speed, "errors": ctx.errors, "warnings": ctx.warnings,
        # "group": the paper's method, beyond the paper, or the height.
        "targets": [{"group": i, "what": w, "target": t,
                     "modes": {m: {"value": v, "status": s} for m, (v, s) in pm.items()}}
                    for i, w, _, t, pm in rows],
        "height_targets": height_targets,
        "seeds": None if ctx.seeds is None else {
            "mode": ctx.seeds.mode, "further": ctx.seeds.further, "step": ctx.seeds.step,
            "scenarios": {n: {k: clean(v) for k, v in ctx.seeds.pooled(n).items()} for n in ctx.seeds.samples},
            "pooled": {k: clean(v) for k, v in ctx.seeds.pooled().items()}},
    }

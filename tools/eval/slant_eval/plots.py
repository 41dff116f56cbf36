"""The report's figures (matplotlib, Agg): small PNGs, one question each."""

from __future__ import annotations

import io
import itertools
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.patches import Rectangle  # noqa: E402
from PIL import Image  # noqa: E402  (Pillow: a dependency of matplotlib)

DPI = 80
MODE_COLOURS = {"paper": "tab:orange", "ours": "tab:blue", "terrain": "tab:green"}
# A mode whose values equal an earlier mode's is not drawn again (it would hide
# that one); its legend entry says which it equals.
MODE_STYLES = {"paper": {"lw": 1.6}}
_spare_colours = itertools.cycle(["tab:purple", "tab:brown", "tab:pink", "tab:olive"])


def colour(mode: str) -> str:
    if mode not in MODE_COLOURS:
        MODE_COLOURS[mode] = next(_spare_colours)
    return MODE_COLOURS[mode]


def style(mode: str) -> dict:
    return MODE_STYLES.get(mode, {"lw": 1.0})


def same_as(series: dict) -> dict:
    """{mode: earlier mode it equals} for modes whose series equal an earlier one's."""
    out = {}
    items = list(series.items())
    for i, (mode, values) in enumerate(items):
        for other, v in items[:i]:
            if np.array_equal(np.asarray(values), np.asarray(v), equal_nan=True):
                out[mode] = out.get(other, other)
                break
    return out


def _save(fig, path: Path) -> Path:
    """PNG with a 256-colour palette: the figures use a handful of colours, and
    the files come out a third of the size."""
    buf = io.BytesIO()
    fig.savefig(buf, dpi=DPI, format="png")
    plt.close(fig)
    buf.seek(0)
    with Image.open(buf) as im:
        im.convert("RGB").quantize(colors=256, method=Image.Quantize.MEDIANCUT).save(path, optimize=True)
    return path


def height_figure(path: Path, title: str, t_s, truth_hag_m, heights: dict, gate_pass_t_s=None) -> Path:
    """Paper Figs. 7/8: height against the truth (top) and its error (bottom).
    heights: {mode: (height_m with NaN where invalid)}, all on the truth's scans."""
    fig, (top, bottom) = plt.subplots(2, 1, figsize=(8, 5.2), sharex=True,
                                      gridspec_kw={"height_ratios": [3, 2]})
    top.plot(t_s, truth_hag_m, color="black", lw=2.2, label="truth")
    equal = same_as(heights)
    for mode, h in heights.items():
        if mode in equal:
            top.plot([], [], color=colour(mode), label=f"{mode}: same as {equal[mode]}", **style(mode))
            continue
        top.plot(t_s, h, color=colour(mode), label=mode, **style(mode))
        bottom.plot(t_s, h - truth_hag_m, color=colour(mode), **style(mode))
    for ax in (top, bottom):
        if gate_pass_t_s is not None:
            ax.axvline(gate_pass_t_s, color="grey", ls=":", lw=1)
        ax.grid(alpha=0.3)
    if gate_pass_t_s is not None:
        top.annotate("gate", (gate_pass_t_s, 1.0), xycoords=("data", "axes fraction"),
                     xytext=(3, -12), textcoords="offset points", color="grey", fontsize=8)
    bottom.axhline(0.0, color="black", lw=0.8)
    top.set_ylabel("height above ground [m]")
    bottom.set_ylabel("error [m]")
    bottom.set_xlabel("time [s]")
    err_all = np.concatenate([h - truth_hag_m for h in heights.values()]) if heights else np.zeros(1)
    err_all = err_all[np.isfinite(err_all)]
    if len(err_all):
        lim = max(0.2, float(np.abs(err_all).max()) * 1.1)
        bottom.set_ylim(-lim, lim)
    top.legend(loc="best", fontsize=8, ncol=len(heights) + 1)
    top.set_title(title, fontsize=10)
    fig.tight_layout()
    return _save(fig, path)


def candidates_figure(path: Path, sweeps: dict) -> Path:
    """Paper Fig. 11 per scenario: candidates and wrong gates chosen before the
    right one, against the hit threshold. sweeps: {scenario: {mode: [(k, CandidateStats, Detection)]}}."""
    n = len(sweeps)
    fig, axes = plt.subplots(2, n, figsize=(5.2 * n, 6.2), squeeze=False)
    for col, (scenario, modes) in enumerate(sweeps.items()):
        top, bottom = axes[0, col], axes[1, col]
        appeared = {m: [max(r[1].appeared_lower_bound, 0.8) for r in rows] for m, rows in modes.items()}
        wrong = {m: [r[1].wrong_chosen_before_right for r in rows] for m, rows in modes.items()}
        equal = same_as({m: appeared[m] + wrong[m] + [r[1].peak_per_scan for r in modes[m]] for m in modes})
        for mode, rows in modes.items():
            k = [r[0] for r in rows]
            st = style(mode)
            if mode in equal:
                for ax in (top, bottom):
                    ax.plot([], [], color=colour(mode), label=f"{mode}: same as {equal[mode]}", **st)
                continue
            name = mode
            top.plot(k, appeared[mode], marker="o", ms=3, color=colour(mode), label=name, **st)
            top.plot(k, [max(r[1].peak_per_scan, 0.8) for r in rows], marker="s", ms=3, color=colour(mode),
                     lw=st.get("lw", 1.0), alpha=st.get("alpha", 1.0), ls=":")
            bottom.plot(k, wrong[mode], marker="o", ms=3, color=colour(mode), label=name, **st)
        top.plot([], [], "k-o", ms=3, label="appeared over the flight (lower bound)")
        top.plot([], [], "k:s", ms=3, label="most in one scan")
        top.set_yscale("log")
        top.set_ylim(0.7, None)
        top.set_title(f"{scenario}: gate candidates", fontsize=10)
        top.set_ylabel("candidates (0 drawn at 0.8)")
        bottom.set_title(f"{scenario}: wrong gates reported before the right one", fontsize=10)
        bottom.set_ylabel("distinct wrong gates")
        bottom.set_xlabel("hit threshold [hits per box]")
        bottom.yaxis.get_major_locator().set_params(integer=True)
        bottom.set_ylim(-0.5, max(3, max(max(v) for v in wrong.values()) + 1))
        for ax in (top, bottom):
            ax.axvline(20, color="grey", ls=":", lw=1)
            ax.grid(alpha=0.3)
            ax.legend(fontsize=7, loc="upper right")
    fig.tight_layout()
    return _save(fig, path)


# Fig. 12 of the paper as its text gives it: about 15 m with few hits, 11 m at 20, 8-9 m at 40.
PAPER_DETECTION = [(2, 15.0), (20, 11.0), (40, 8.5)]


def detection_figure(path: Path, sweeps: dict, targets_m=(11.0, 12.5)) -> Path:
    """Paper Fig. 12: distance to the gate when it is first reported right, against the hit threshold."""
    fig, ax = plt.subplots(figsize=(8, 4.6))
    styles = ["-o", "--s", ":^", "-.v"]
    for (scenario, modes), marker_style in zip(sweeps.items(), itertools.cycle(styles)):
        equal = same_as({m: [r[2].distance_m for r in rows] for m, rows in modes.items()})
        for mode, rows in modes.items():
            if mode in equal:
                ax.plot([], [], marker_style, ms=3, color=colour(mode), label=f"{scenario}, {mode}: same as {equal[mode]}")
                continue
            k = [r[0] for r in rows]
            d = [r[2].distance_m if r[2].found else np.nan for r in rows]
            ax.plot(k, d, marker_style, ms=3, color=colour(mode), label=f"{scenario}, {mode}", lw=style(mode)["lw"])
    pk, pd = zip(*PAPER_DETECTION)
    ax.plot(pk, pd, "X", color="black", ms=8, label="paper (values from its text)")
    for t, name, ls in zip(targets_m, ("target, the paper's method", "target, beyond the paper"), ("--", "-.")):
        ax.axhline(t, color="grey", ls=ls, lw=0.9, label=f"{name}: {t:g} m")
    ax.set_xlabel("hit threshold [hits per box]")
    ax.set_ylabel("distance to the gate [m]")
    ax.set_title("Gate first reported right: distance ahead (negative: after passing it)", fontsize=10)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7, loc="lower left", ncol=2)
    fig.tight_layout()
    return _save(fig, path)


def _box_edges(lo, hi):
    """The 12 edges of an axis-aligned box, in (north, east, up) coordinates."""
    xs, ys, zs = (lo[0], hi[0]), (lo[1], hi[1]), (lo[2], hi[2])
    corners = [(x, y, z) for x in xs for y in ys for z in zs]
    for a, b in itertools.combinations(corners, 2):
        if sum(u != v for u, v in zip(a, b)) == 1:
            yield a, b


def scene_figure(path: Path, title: str, per_mode: dict, pillars: list, gate_truth, crop_m: float = 10.0,
                 max_ground_points: int = 4000, max_obstacle_points: int = 6000) -> Path:
    """Paper Fig. 10: top view and 3-D view of ground / obstacle points, the
    boxes and the chosen gate at the end, one row per mode (a mode whose output
    equals an earlier one's is named in that row's title instead).
    per_mode: {mode: (points_neu, obstacle_flags, final_json)}."""
    rng = np.random.default_rng(0)
    rows, same = {}, {}
    for mode, item in per_mode.items():
        twin = next((m for m, it in rows.items() if it[2] == item[2] and np.array_equal(it[0], item[0])
                     and np.array_equal(it[1], item[1])), None)
        if twin is None:
            rows[mode] = item
        else:
            same.setdefault(twin, []).append(mode)
    fig = plt.figure(figsize=(12, 5.6 * len(rows)))
    grid = fig.add_gridspec(len(rows), 2, width_ratios=[1, 1.5])
    centre = gate_truth.centre_ne if gate_truth is not None else np.zeros(2)
    for row, (mode, (pts, obstacle, final)) in enumerate(rows.items()):
        label = " = ".join([mode] + same.get(mode, []))
        # Top view: 25 m before the gate to 15 m beyond it, 20 m either side.
        inside = ((pts[:, 0] > centre[0] - 25) & (pts[:, 0] < centre[0] + 15)
                  & (np.abs(pts[:, 1] - centre[1]) < 20))
        ground_idx = np.flatnonzero(~obstacle & inside)
        obst_idx = np.flatnonzero(obstacle & inside)
        if len(ground_idx) > max_ground_points:
            ground_idx = rng.choice(ground_idx, max_ground_points, replace=False)
        if len(obst_idx) > max_obstacle_points:
            obst_idx = rng.choice(obst_idx, max_obstacle_points, replace=False)
        g, o = pts[ground_idx], pts[obst_idx]
        boxes = final["boxes"]
        gate = final.get("gate")
        last = final.get("last_reported_gate")
        gate_ne = gate or last
        gate_label = ("gate at the end" if gate else
                      f"last gate reported (t = {last['t_s']:.1f} s)" if last else "no gate")

        top = fig.add_subplot(grid[row, 0])
        top.scatter(g[:, 1], g[:, 0], s=0.4, color="0.75", rasterized=True)
        top.scatter(o[:, 1], o[:, 0], s=2.0, color="tab:red", rasterized=True)
        for b in boxes:
            lo, hi = b["min"], b["max"]
            top.add_patch(Rectangle((lo[1], lo[0]), hi[1] - lo[1], hi[0] - lo[0], fill=False,
                                    ec="tab:blue", lw=1.0))
        for p in pillars:
            top.plot(p["centre_ne"][1], p["centre_ne"][0], "ks", ms=6, mfc="none")
        if gate_ne:
            top.plot([gate_ne["left"][1], gate_ne["right"][1]], [gate_ne["left"][0], gate_ne["right"][0]], "-",
                     color="tab:green", lw=2)
            top.plot(gate_ne["center"][1], gate_ne["center"][0], "o", color="tab:green", ms=5)
        if gate_truth is not None:
            top.plot(centre[1], centre[0], "kx", ms=7)
        handles = [
            top.scatter([], [], s=12, color="0.75", label="ground points"),
            top.scatter([], [], s=12, color="tab:red", label="obstacle points"),
            Rectangle((0, 0), 1, 1, fill=False, ec="tab:blue", label=f"boxes ({len(boxes)})"),
            top.plot([], [], "-o", color="tab:green", ms=5, label=gate_label)[0],
            top.plot([], [], "ks", mfc="none", label="true pillars")[0],
            top.plot([], [], "kx", label="true gate centre")[0],
        ]
        top.legend(handles=handles, fontsize=7, loc="upper right", framealpha=0.9)
        top.set_xlim(centre[1] - 20, centre[1] + 20)
        top.set_ylim(centre[0] - 25, centre[0] + 15)
        top.set_aspect("equal")
        top.set_xlabel("east [m]")
        top.set_ylabel("north [m]")
        top.set_title(f"{title}, {label}: top view", fontsize=10)
        top.grid(alpha=0.3)

        ax = fig.add_subplot(grid[row, 1], projection="3d")
        near = lambda q: (np.abs(q[:, 0] - centre[0]) < crop_m) & (np.abs(q[:, 1] - centre[1]) < crop_m)  # noqa: E731
        gn, on = g[near(g)], o[near(o)]
        ax.scatter(gn[:, 0], gn[:, 1], gn[:, 2], s=0.3, color="0.7", rasterized=True)
        ax.scatter(on[:, 0], on[:, 1], on[:, 2], s=1.0, color="tab:red", rasterized=True)
        for b in boxes:
            if abs(b["centroid"][0] - centre[0]) > crop_m or abs(b["centroid"][1] - centre[1]) > crop_m:
                continue
            lo = np.array([b["min"][0], b["min"][1], -b["max"][2]])
            hi = np.array([b["max"][0], b["max"][1], -b["min"][2]])
            for a, c in _box_edges(lo, hi):
                ax.plot(*zip(a, c), color="tab:blue", lw=0.8)
        if gate:
            ln, le, ld = gate["left"]
            rn, re_, rd = gate["right"]
            ax.plot([ln, rn], [le, re_], [-ld, -rd], color="tab:green", lw=2.5)
        elif last:  # the CSV has no heights of the pillars: drawn on the ground
            ax.plot([last["left"][0], last["right"][0]], [last["left"][1], last["right"][1]], [0, 0],
                    color="tab:green", lw=2.5, ls="--")
        ax.set_xlim(centre[0] - crop_m, centre[0] + crop_m)
        ax.set_ylim(centre[1] - crop_m, centre[1] + crop_m)
        ax.set_zlim(-0.5, 6.5)
        ticks = np.arange(-crop_m, crop_m + 0.1, 5.0)
        ax.set_xticks(centre[0] + ticks)
        ax.set_yticks(centre[1] + ticks)
        ax.set_zticks([0, 2, 4, 6])
        ax.set_box_aspect((1, 1, 0.6))
        ax.set_xlabel("north [m]")
        ax.set_ylabel("east [m]")
        ax.set_zlabel("up [m]")
        ax.view_init(elev=20, azim=-125)
        ax.set_title(f"{label}: 3-D view within {crop_m:g} m of the gate", fontsize=10)
    fig.tight_layout()
    return _save(fig, path)

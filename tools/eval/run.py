#!/usr/bin/env python3
"""The evaluation: every scenario through slant-sim and slant-replay in each
mode, scored against the truth, written as docs/evaluation/report.md + PNGs.

  tools/eval/run.py [--quick] [--out docs/evaluation] [--build build]

Modes: "paper" (tools/eval/paper.toml, the method as published), "ours" (the
default configuration), and "terrain" (the defaults with the ground-model
height) while the defaults do not use the ground model yet.
"""

from __future__ import annotations

import os
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parents[2]
HERE = Path(__file__).resolve().parent

# numpy and matplotlib come from the project's virtual environment (make deps).
try:
    import numpy  # noqa: F401
    import matplotlib  # noqa: F401
except ImportError:
    venv_python = REPO / ".venv" / "bin" / "python"
    # The venv's python is a symlink to the same interpreter: tell them apart by sys.prefix.
    if venv_python.is_file() and Path(sys.prefix).resolve() != venv_python.parent.parent.resolve():
        os.execv(str(venv_python), [str(venv_python), *sys.argv])
    sys.exit("run.py: numpy/matplotlib not importable and no .venv found; run `make deps` first")

import argparse  # noqa: E402
import json  # noqa: E402
import re  # noqa: E402
import tomllib  # noqa: E402
import time  # noqa: E402
from concurrent.futures import ThreadPoolExecutor  # noqa: E402

sys.path.insert(0, str(HERE))
from slant_eval import configs, data, plots, report, runner  # noqa: E402
from slant_eval.evaluate import Scenario, score_gate, score_run  # noqa: E402

# The scenarios in the order the report shows them; any other scenarios/*.toml follow.
SCENARIO_ORDER = ["imav2010", "imav2010-clutter", "kappa6-2m", "slope", "slope-down", "heavy-noise",
                  "altitude", "decoys-side", "decoys-behind", "calibration-flat"]
QUICK_SCENARIOS = ["imav2010"]
SWEEP_SCENARIOS = ["imav2010", "imav2010-clutter"]  # Figs. 11 and 12
SCENE_SCENARIOS = ["imav2010", "imav2010-clutter"]  # Fig. 10 (PLY written only for these)
FULL_THRESHOLDS = list(range(0, 41, 2))
QUICK_THRESHOLDS = [0, 10, 20, 30, 40]
SPEED_REPEATS = 5
# One seed is one draw of every random effect (noise, dropouts, the rough
# ground): the height is also scored over further seeds of each scenario,
# seed + k * SEED_STEP for k = 1..N, in the default mode.
DEFAULT_SEEDS = 4
SEED_STEP = 1000
SEED_MODE = "ours"


def parse_args(argv):
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--quick", action="store_true", help="one scenario, five hit thresholds, no long flight")
    p.add_argument("--out", type=Path, default=REPO / "docs" / "evaluation", help="report directory")
    p.add_argument("--build", type=Path, default=REPO / "build", help="build directory (binaries in BUILD/bin)")
    p.add_argument("--work", type=Path, default=None, help="recordings and replay outputs (default: OUT/../../out/eval)")
    p.add_argument("--scenarios", type=Path, default=REPO / "scenarios")
    p.add_argument("--jobs", type=int, default=2, help="processes at once (default 2)")
    p.add_argument("--seeds", type=int, default=None,
                   help=f"further seeds of every scenario for the height's spread (default {DEFAULT_SEEDS}; "
                        "0: none; --quick: none unless given)")
    return p.parse_args(argv)


def scenario_files(directory: Path, quick: bool) -> list:
    files = {p.stem: p for p in sorted(directory.glob("*.toml"))}
    names = QUICK_SCENARIOS if quick else SCENARIO_ORDER + sorted(set(files) - set(SCENARIO_ORDER))
    missing = [n for n in names if n not in files]
    if missing:
        print(f"run.py: {directory}: scenario(s) not found, left out: {', '.join(missing)}", file=sys.stderr)
    return [files[n] for n in names if n in files]


def usable_mode_file(tools, probe_slog: Path, mode: str, path: Path, config_dir: Path):
    """(file, dropped keys): the mode's file, or a copy without the keys this build
    rejects as unknown (an older build still runs, and the report says what was left out)."""
    current, dropped = path, []
    while True:
        try:
            runner.replay(tools, probe_slog, current)
            return current, dropped
        except runner.RunError as e:
            m = re.search(r"key '(\w+)\.(\w+)': unknown key", str(e))
            with open(current, "rb") as f:
                tables = tomllib.load(f)
            if not m or m.group(2) not in tables.get(m.group(1), {}):
                raise
            del tables[m.group(1)][m.group(2)]
            dropped.append(f"{m.group(1)}.{m.group(2)}")
            current = config_dir / f"{mode}-known-keys.toml"
            current.write_text(f"# {path.name} without {', '.join(dropped)}\n" + configs.dump(tables))


class Jobs:
    """Runs callables on a few threads (each starts one process); a failure is
    recorded with its message and the rest goes on."""

    def __init__(self, workers: int):
        self.pool = ThreadPoolExecutor(max_workers=max(1, workers))
        self.errors = []

    def map(self, fn, items):
        futures = [(item, self.pool.submit(fn, item)) for item in items]
        out = {}
        for item, fut in futures:
            try:
                out[item] = fut.result()
            except (runner.RunError, data.DataError, OSError, ValueError) as e:
                self.errors.append(str(e))
                print(f"run.py: {e}", file=sys.stderr)
        return out


def main(argv=None) -> int:
    args = parse_args(argv)
    started = time.perf_counter()
    tools = runner.Tools(args.build / "bin")
    try:
        tools.check()
    except runner.RunError as e:
        print(f"run.py: {e}", file=sys.stderr)
        return 1
    out = args.out.resolve()
    work = (args.work or REPO / "out" / ("eval-quick" if args.quick else "eval")).resolve()
    if work == out:
        print("run.py: --work must differ from --out (the report directory holds only the report)", file=sys.stderr)
        return 2
    work.mkdir(parents=True, exist_ok=True)
    out.mkdir(parents=True, exist_ok=True)
    for old in list(out.glob("*.png")) + [out / "report.md", out / "summary.json"]:
        old.unlink(missing_ok=True)
    jobs = Jobs(args.jobs)

    scenarios = {}
    for path in scenario_files(args.scenarios, args.quick):
        try:
            sc = Scenario.load(path)
            scenarios[sc.name] = sc
        except data.DataError as e:
            jobs.errors.append(str(e))
            print(f"run.py: {e}", file=sys.stderr)
    if not scenarios:
        print("run.py: no scenario to run", file=sys.stderr)
        return 1

    # 1. Recordings and their truth.
    def simulate(name):
        sc = scenarios[name]
        runner.simulate(tools, sc.path, work / f"{name}.slog", work / f"{name}.truth.csv")
        sc.set_truth(data.read_truth(work / f"{name}.truth.csv"))
        return True

    simulated = jobs.map(simulate, list(scenarios))
    scenarios = {n: sc for n, sc in scenarios.items() if n in simulated}

    # 2. One replay per scenario and mode. "terrain" is shown only while the
    # defaults do not already take the height from the ground model.
    modes = {"paper": HERE / "paper.toml", "ours": HERE / "ours.toml"}
    modes_all = dict(modes, terrain=HERE / "terrain.toml")
    (work / "configs").mkdir(exist_ok=True)
    warnings = []
    probe = work / f"{next(iter(scenarios))}.slog"
    for mode in list(modes_all):
        try:
            modes_all[mode], dropped = usable_mode_file(tools, probe, mode, modes_all[mode], work / "configs")
        except (runner.RunError, ValueError) as e:
            jobs.errors.append(f"mode {mode}: {e}")
            modes.pop(mode, None)
            continue
        if mode in modes:
            modes[mode] = modes_all[mode]
        warnings += [f"mode {mode}: this build does not know the key `{k}` of tools/eval/{mode}.toml; "
                     "the mode runs without it" for k in dropped]

    def replay(key):
        name, mode = key
        csv, final = work / f"{name}.{mode}.csv", work / f"{name}.{mode}.json"
        ply = work / f"{name}.{mode}.ply" if name in SCENE_SCENARIOS else None
        runner.replay(tools, work / f"{name}.slog", modes_all[mode], csv, final, ply)
        return score_run(scenarios[name], csv, final)

    scores = jobs.map(replay, [(n, m) for n in scenarios for m in modes])
    ours_sources = set()
    for (name, mode), s in scores.items():
        if mode == "ours":
            ours_sources |= set(s.height["source_share"])
    if "terrain" not in ours_sources:
        modes["terrain"] = modes_all["terrain"]
        scores.update(jobs.map(replay, [(n, "terrain") for n in scenarios]))

    # 2b. The same flights with further seeds: the height only.
    seeds = args.seeds if args.seeds is not None else (0 if args.quick else DEFAULT_SEEDS)
    seed_samples = {}
    if seeds > 0 and SEED_MODE in modes:
        seed_dir = work / "seeds"
        seed_dir.mkdir(exist_ok=True)

        def seeded(key):
            name, k = key
            seed = configs.scenario_seed(scenarios[name].toml) + k * SEED_STEP
            stem = seed_dir / f"{name}.seed{seed}"
            sc = Scenario.load(configs.with_seed(scenarios[name].path, seed, Path(f"{stem}.toml")))
            runner.simulate(tools, sc.path, Path(f"{stem}.slog"), Path(f"{stem}.truth.csv"))
            sc.set_truth(data.read_truth(Path(f"{stem}.truth.csv")))
            csv = Path(f"{stem}.{SEED_MODE}.csv")
            runner.replay(tools, Path(f"{stem}.slog"), modes_all[SEED_MODE], csv)
            return score_run(sc, csv, None).height_sample(sc)

        seeded_runs = jobs.map(seeded, [(n, k) for n in scenarios for k in range(1, seeds + 1)])
        for name in scenarios:
            own = scores.get((name, SEED_MODE))
            runs = [own.height_sample(scenarios[name])] if own else []
            seed_samples[name] = runs + [seeded_runs[(name, k)] for k in range(1, seeds + 1) if (name, k) in seeded_runs]

    # 3. Hit-threshold sweeps (Figs. 11, 12): [gate] min_hits = k on top of each mode.
    thresholds = QUICK_THRESHOLDS if args.quick else FULL_THRESHOLDS
    sweep_names = [n for n in SWEEP_SCENARIOS if n in scenarios and scenarios[n].gate is not None]
    for mode, path in modes.items():
        for k in thresholds:
            configs.with_overrides(path, {"gate": {"min_hits": k}}, work / "configs" / f"{mode}-hits{k}.toml")

    def sweep(key):
        name, mode, k = key
        csv = work / f"{name}.{mode}.hits{k}.csv"
        runner.replay(tools, work / f"{name}.slog", work / "configs" / f"{mode}-hits{k}.toml", csv)
        return score_gate(scenarios[name], data.read_replay(csv))

    sweep_scores = jobs.map(sweep, [(n, m, k) for n in sweep_names for m in modes for k in thresholds])
    sweeps = {n: {m: [(k, sweep_scores[(n, m, k)].candidates, sweep_scores[(n, m, k)].detection)
                      for k in thresholds if (n, m, k) in sweep_scores] for m in modes} for n in sweep_names}

    # 4. Replay speed: one replay at a time, nothing else running, outputs off.
    speed = {}
    if args.quick:
        speed_log, speed_name = work / f"{next(iter(scenarios))}.slog", next(iter(scenarios))
        speed_scans = len(next(iter(scenarios.values())).truth["scan"])
    else:
        speed_log, speed_name = work / "long-flight.slog", "long-flight (tools/eval/long-flight.toml)"
        try:
            runner.simulate(tools, HERE / "long-flight.toml", speed_log, work / "long-flight.truth.csv")
            speed_scans = len(data.read_truth(work / "long-flight.truth.csv")["scan"])
        except (runner.RunError, data.DataError) as e:
            jobs.errors.append(str(e))
            speed_log = None
    if speed_log is not None:
        for mode, path in modes.items():
            try:
                timings = [runner.replay(tools, speed_log, path) for _ in range(SPEED_REPEATS)]
            except runner.RunError as e:
                jobs.errors.append(str(e))
                continue
            best = min(timings, key=lambda t: t.wall_s)
            speed[mode] = {"scans": speed_scans, "wall_s": best.wall_s, "cpu_s": best.cpu_s,
                           "scans_per_s_wall": speed_scans / best.wall_s,
                           "scans_per_s_cpu": speed_scans / best.cpu_s if best.cpu_s > 0 else float("nan")}

    # 5. Mount calibration, once slant-calibrate exists.
    calibration = None
    if "calibration-flat" in scenarios:
        if tools.has("slant-calibrate"):
            try:
                text = runner.calibrate(tools, work / "calibration-flat.slog", HERE / "calibration-wrong-mount.toml")
                calibration = {"output": text, **report.parse_calibration(text)}
            except runner.RunError as e:
                jobs.errors.append(str(e))
                calibration = {"error": str(e)}
        else:
            calibration = {"error": f"{tools.path('slant-calibrate')} does not exist yet"}

    # 6. Figures and the report.
    figures = {}

    def draw_height(name):
        sc = scenarios[name]
        heights = {m: scores[(name, m)].height_series for m in modes if (name, m) in scores}
        return plots.height_figure(out / f"height-{name}.png", f"{name}: height above ground (paper Figs. 7/8)",
                                   sc.truth["t_s"], sc.truth["hag_m"], heights, sc.gate_pass_t_s())

    for name in scenarios:
        try:
            figures[f"height-{name}"] = draw_height(name)
        except (ValueError, OSError) as e:
            jobs.errors.append(f"height figure {name}: {e}")
    if sweeps:
        figures["candidates"] = plots.candidates_figure(out / "gate-candidates.png", sweeps)
        figures["detection"] = plots.detection_figure(out / "gate-detection.png", sweeps)
    for name in SCENE_SCENARIOS:
        if name not in scenarios:
            continue
        per_mode = {}
        for mode in modes:
            try:
                pts, obstacle = data.read_ply(work / f"{name}.{mode}.ply")
                final = data.read_final(work / f"{name}.{mode}.json")
                if final.get("gate") is None:  # e.g. a tracker that drops the gate once passed
                    final["last_reported_gate"] = data.last_reported_gate(data.read_replay(work / f"{name}.{mode}.csv"))
                per_mode[mode] = (pts, obstacle, final)
            except (data.DataError, OSError) as e:
                jobs.errors.append(str(e))
        if per_mode:
            figures[f"scene-{name}"] = plots.scene_figure(out / f"scene-{name}.png", name, per_mode,
                                                          scenarios[name].pillars, scenarios[name].gate)

    ctx = report.Context(
        quick=args.quick, scenarios=scenarios, modes=modes, scores=scores, sweeps=sweeps,
        thresholds=thresholds, speed=speed, speed_name=speed_name, calibration=calibration,
        figures=figures, errors=jobs.errors, warnings=warnings, elapsed_s=time.perf_counter() - started, repo=REPO,
        seeds=report.SeedStudy(SEED_MODE, seeds, SEED_STEP, seed_samples) if seed_samples else None,
    )
    targets = report.targets(ctx)
    (out / "report.md").write_text(report.markdown(ctx, targets))
    (out / "summary.json").write_text(json.dumps(report.summary(ctx, targets), indent=1, default=float) + "\n")
    print(report.console(ctx, targets))
    print(f"report: {out / 'report.md'} ({len(figures)} figures), {time.perf_counter() - started:.1f} s")
    return 1 if jobs.errors else 0


if __name__ == "__main__":
    sys.exit(main())

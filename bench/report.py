#!/usr/bin/env python3
"""Prints the benchmark table against the performance targets.

    bench/report.py BUILD_DIR/bench/results.json BUILD_DIR/bench/callgrind.txt [PCL_JSON]

results.json is slant-bench's --benchmark_out (JSON); callgrind.txt is what
bench/callgrind.sh writes; PCL_JSON is slant-bench-pcl --json (skipped when absent).
Exit code 0 whatever the figures: this reports, it
does not gate.
"""
import json
import os
import platform
import sys


def cpu_model():
    try:
        with open("/proc/cpuinfo") as f:
            for line in f:
                if line.startswith("model name"):
                    return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or "unknown CPU"


def main(argv):
    if len(argv) not in (3, 4):
        print(__doc__, file=sys.stderr)
        return 2
    with open(argv[1]) as f:
        results = json.load(f)
    runs = {}
    for b in results["benchmarks"]:
        if b.get("run_type", "iteration") != "iteration" or b.get("error_occurred"):
            continue
        runs[b["name"].split("/")[0]] = b
    errors = [b["name"] + ": " + b.get("error_message", "")
              for b in results["benchmarks"] if b.get("error_occurred")]
    instr = {}
    if os.path.exists(argv[2]):
        with open(argv[2]) as f:
            for line in f:
                mode, value, scans = line.split()
                instr[mode] = float(value) if mode.endswith("-ratio") else int(value)
                if mode == "flatcost-ratio":
                    instr["flatcost-minutes"] = float(scans)
                if mode == "patrol-ratio":
                    instr["patrol-laps"] = int(scans)
                if mode == "patrol":
                    instr["patrol-scans"] = int(scans)

    rows = []  # (measure, value, target, verdict)

    def add(measure, value, target="", ok=None):
        rows.append((measure, value, target, "" if ok is None else ("ok" if ok else "MISSED")))

    p = runs.get("BM_PipelinePerScan")
    if p:
        add("pipeline per scan, median", f"{p['median_us']:.1f} us", "<= 50 us", p["median_us"] <= 50)
        add("pipeline per scan, mean / p99 / max",
            f"{p['real_time']:.1f} / {p['p99_us']:.1f} / {p['max_us']:.0f} us")
        add("  work per scan (points, height valid, gate found)",
            f"{p['points_per_scan']:.0f}, {100 * p['height_valid']:.0f} %, {100 * p['gate_found']:.0f} %")
    w = runs.get("BM_PipelineWorstScan")
    if w:
        add("  costliest scan of the flight (CPU, fastest of 7 passes each)",
            f"{w['worst_scan_us']:.1f} us (scan {w['worst_scan_index']:.0f}; median "
            f"{w['median_scan_us']:.1f} us)")
    if "pipeline" in instr:
        add("pipeline instructions per scan (callgrind)", f"{instr['pipeline']:,}", "<= 250,000",
            instr["pipeline"] <= 250_000)
    r = runs.get("BM_Replay")
    if r:
        add("whole replay (Reader + OnboardChain), one core, straight flight", f"{r['scans_per_s']:,.0f} scans/s",
            ">= 50,000 scans/s", r["scans_per_s"] >= 50_000)
    rp = runs.get("BM_ReplayPatrol")
    if rp:
        add("whole replay, one core, patrol (bench/patrol.toml)", f"{rp['scans_per_s']:,.0f} scans/s",
            ">= 50,000 scans/s", rp["scans_per_s"] >= 50_000)
    if "replay" in instr:
        add("replay instructions per scan (callgrind), straight flight", f"{instr['replay']:,}")
    if "patrol" in instr:
        laps = instr.get("patrol-laps", 0)
        add(f"patrol: whole chain (decode + navigation + pipeline) instructions per scan, "
            f"{laps} laps, {instr.get('patrol-scans', 0):,} scans (callgrind)", f"{instr['patrol']:,}",
            "<= 250,000", instr["patrol"] <= 250_000)
        add("patrol: last lap / first lap, instructions per scan",
            f"{instr['patrol-ratio']:.3f}x ({instr['patrol-lap-1']:,} -> {instr[f'patrol-lap-{laps}']:,})",
            "<= 1.05x", instr["patrol-ratio"] <= 1.05)
        for k in range(1, laps + 1):
            parts = ", ".join(f"{name} {instr.get(f'patrol-{name}-lap-{k}', 0):,}"
                              for name in ("decode", "pipeline", "boxes", "gate", "height"))
            add(f"  lap {k}: chain per scan (of it: parts, inclusive)", f"{instr[f'patrol-lap-{k}']:,} ({parts})")
    if "flatcost-ratio" in instr:
        # The verdict is on instructions: CPU times of a minute on a shared VM move by
        # +-20 % from run to run, instruction counts do not.
        add(f"flat cost: last / first minute of a {instr['flatcost-minutes']:.0f}-minute flight, "
            "instructions per scan (callgrind)",
            f"{instr['flatcost-ratio']:.3f}x ({instr['flatcost-first']:,} -> {instr['flatcost-last']:,})",
            "<= 1.2x", instr["flatcost-ratio"] <= 1.2)
    fc = runs.get("BM_FlatCost")
    if fc:
        add(f"  same, thread CPU time per scan, mean ({fc['scans'] / 2400:.0f}-minute flight)",
            f"{fc['ratio_mean']:.2f}x ({fc['first_min_mean_us']:.1f} -> {fc['last_min_mean_us']:.1f} us)")
        add("  same, median", f"{fc['ratio_median']:.2f}x ({fc['first_min_median_us']:.1f} -> "
            f"{fc['last_min_median_us']:.1f} us)")
        add("  same, p99", f"{fc['first_min_p99_us']:.1f} -> {fc['last_min_p99_us']:.1f} us")
        add("  boxes alive on average, first / last minute",
            f"{fc['first_min_boxes']:.0f} / {fc['last_min_boxes']:.0f}")
        add("  boxes: most alive at once / created / retired",
            f"{fc['max_boxes']:.0f} / {fc['boxes_created']:.0f} / {fc['boxes_retired']:.0f}")
    pcl = None
    if len(argv) == 4 and os.path.exists(argv[3]):
        with open(argv[3]) as f:
            pcl = json.load(f)
    if pcl:
        ours, base = pcl["methods"]["ours"], pcl["methods"]["pcl_window"]
        add("PCL baseline (RANSAC plane + Euclidean clusters, same points), per scan, median",
            f"{base['median_us']:,.0f} us vs ours {ours['median_us']:.1f} us: "
            f"{pcl['ratio_median']:.0f}x (means {pcl['ratio_mean']:.0f}x)", ">= 10x",
            pcl["ratio_median"] >= 10)
        same_or_better = (ours["ground_as_obstacle_rate"] <= base["ground_as_obstacle_rate"] and
                          ours["objects_found"] >= base["objects_found"])
        add("  classification: ground as obstacle / obstacle as ground, ours vs PCL",
            f"{100 * ours['ground_as_obstacle_rate']:.1f} % / {100 * ours['obstacle_as_ground_rate']:.2f} % "
            f"vs {100 * base['ground_as_obstacle_rate']:.1f} % / {100 * base['obstacle_as_ground_rate']:.2f} %; "
            f"objects found {ours['objects_found']} vs {base['objects_found']} of "
            f"{pcl['seen_obstacle_objects']}", "equal or better", same_or_better)
    s = runs.get("BM_ScipDecode")
    if s:
        add("SCIP decode per MD scan (3.4 kB), median", f"{s['median_us']:.2f} us "
            f"({s['bytes_per_second'] / 1e6:.0f} MB/s)")
    if "scip" in instr:
        add("SCIP decode + checksum instructions per scan, 1081 ranges (callgrind)", f"{instr['scip']:,}",
            "<= 15,000", instr["scip"] <= 15_000)
    rr = runs.get("BM_RecordingRead")
    if rr:
        add("recording read (.slog, crc per record)", f"{rr['bytes_per_second'] / 1e9:.2f} GB/s, "
            f"{rr['items_per_second'] / 1e6:.2f} M records/s")

    ctx = results.get("context", {})
    print(f"\nslant-bench on {cpu_model()}, {ctx.get('num_cpus', '?')} CPUs, "
          f"load average {', '.join(f'{x:.1f}' for x in ctx.get('load_avg', []))}; "
          f"build {ctx.get('library_build_type', '?')} benchmark library\n")
    w = [max(len(row[i]) for row in rows + [("measure", "measured", "target", "")]) for i in range(4)]
    line = lambda c: "| " + " | ".join(c[i].ljust(w[i]) for i in range(4)) + " |"
    print(line(("measure", "measured", "target", "")))
    print("|" + "|".join("-" * (x + 2) for x in w) + "|")
    for row in rows:
        print(line(row))
    for e in errors:
        print("ERROR:", e)
    return 1 if errors else 0


if __name__ == "__main__":
    sys.exit(main(sys.argv))

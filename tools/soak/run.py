#!/usr/bin/env python3
"""Soak: slantd --sim for a long run with every emulator fault cycling and the
machine loaded, next to cyclictest for the machine's own latency (`make soak`).

    tools/soak/run.py [--bin build/bin] [--seconds 600] [--scenario S.toml]

Runs, at the same time:
  - slantd --sim SCENARIO --record (SCHED_FIFO 50, fsync_interval_s 1) with
    --sim-faults cycling every 60 s: unplug, hang, stall, a stream error status,
    a hardware-fault status (RS), and byte corruption (1e-5) throughout; the
    emulator starts in time-adjust mode;
  - a background CPU load on every core at normal priority (stress-ng --cpu, or
    busy-loop processes without it);
  - cyclictest -m -p 50 -i 25000 (the loop's period and priority): how often the
    machine itself wakes a real-time thread a period or more late.
It samples slantd once a second (/proc/PID: VmRSS, open descriptors, CPU time)
and reads its summary and the emulator's at the end. Prints a table (markdown);
exit status 1 if a target is missed: resident memory and descriptors no higher
at the end than after the warm-up, no deadline missed beyond cyclictest's late
wake-ups, slantd exits 0. SOAK_SECONDS sets the default length.
"""
import argparse
import datetime
import os
import re
import shutil
import signal
import subprocess
import sys
import threading
import time

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.normpath(os.path.join(HERE, "..", ".."))
PERIOD_US = 25000  # the loop's period (40 Hz)


def fault_spec(seconds, cycle=60.0):
    """Every fault of the emulator, once per cycle, for the whole run."""
    items = ["tm-mode", "corrupt=1e-5", "seed=7"]
    t = 10.0
    while t + 40 + 5 <= seconds:  # the last one (at t + 40) still inside the run
        items += [f"unplug@{t:g}:1.5", f"hang@{t + 10:g}:2", f"stall@{t + 20:g}",
                  f"status@{t + 30:g}:21", f"status@{t + 40:g}:50"]
        t += cycle
    return ",".join(items)


def read_proc(pid):
    """(VmRSS KiB, open descriptors, CPU seconds) of a process, or None once it is gone."""
    try:
        with open(f"/proc/{pid}/status") as f:
            rss = int(re.search(r"VmRSS:\s+(\d+)", f.read())[1])
        fds = len(os.listdir(f"/proc/{pid}/fd"))
        with open(f"/proc/{pid}/stat") as f:
            fields = f.read().rsplit(")", 1)[1].split()
        cpu = (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")
        return rss, fds, cpu
    except (OSError, TypeError):
        return None


def children(pid):
    try:
        with open(f"/proc/{pid}/task/{pid}/children") as f:
            return [int(x) for x in f.read().split()]
    except OSError:
        return []


class Sampler(threading.Thread):
    def __init__(self, pid):
        super().__init__(daemon=True)
        self.pid, self.samples, self.emulator = pid, [], []
        self.stop = threading.Event()

    def run(self):
        t0 = time.monotonic()
        while not self.stop.is_set():
            s = read_proc(self.pid)
            if s is None:
                break
            self.samples.append((time.monotonic() - t0,) + s)
            for child in children(self.pid):
                c = read_proc(child)
                if c is not None:
                    self.emulator.append((time.monotonic() - t0,) + c)
            self.stop.wait(1.0)


def start_load(workers):
    """stress-ng --cpu, or plain busy loops (nice 0, SCHED_OTHER)."""
    if workers <= 0:
        return [], "none"
    if shutil.which("stress-ng"):
        p = subprocess.Popen(["stress-ng", "--cpu", str(workers), "--quiet"],
                             stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                             start_new_session=True)
        return [p], f"stress-ng --cpu {workers}"
    procs = [subprocess.Popen([sys.executable, "-c", "while True: pass"], start_new_session=True)
             for _ in range(workers)]
    return procs, f"{workers} busy-loop processes"


def stop_procs(procs):
    for p in procs:
        if p.poll() is None:
            os.killpg(p.pid, signal.SIGTERM)
    for p in procs:
        try:
            p.wait(timeout=10)
        except subprocess.TimeoutExpired:
            os.killpg(p.pid, signal.SIGKILL)
            p.wait()


def parse_cyclictest(text):
    """Samples, wake-ups a period or more late, median and max latency (us)."""
    hist = {}
    for line in text.splitlines():
        m = re.match(r"^(\d+)\s+(\d+)\s*$", line)
        if m:
            hist[int(m[1])] = hist.get(int(m[1]), 0) + int(m[2])
    overflow = re.search(r"# Histogram Overflows:\s+(\d+)", text)
    overflows = int(overflow[1]) if overflow else 0
    total = sum(hist.values()) + overflows
    late = sum(n for us, n in hist.items() if us >= PERIOD_US) + overflows
    maxm = re.search(r"# Max Latencies:\s+(\d+)", text)
    median, seen = None, 0
    for us in sorted(hist):
        seen += hist[us]
        if seen * 2 >= total:
            median = us
            break
    return {"samples": total, "late": late, "max_us": int(maxm[1]) if maxm else None,
            "median_us": median}


def number(pattern, text, cast=int):
    m = re.search(pattern, text)
    return cast(m[1]) if m else None


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--bin", default=os.path.join(ROOT, "build", "bin"))
    ap.add_argument("--seconds", type=float, default=float(os.environ.get("SOAK_SECONDS", 600)))
    ap.add_argument("--scenario", default=os.path.join(ROOT, "scenarios", "imav2010.toml"))
    ap.add_argument("--warmup", type=float, default=30.0,
                    help="seconds before the start sample of memory and descriptors (30)")
    ap.add_argument("--load", type=int, default=os.cpu_count(), help="load workers (one per core)")
    ap.add_argument("--work", default=os.path.join(ROOT, "build", "soak"))
    ap.add_argument("--keep", action="store_true", help="keep the recording")
    args = ap.parse_args()
    if args.seconds < 2 * args.warmup:
        ap.error(f"--seconds {args.seconds:g}: at least twice the warm-up ({args.warmup:g} s)")
    slantd_bin = os.path.join(args.bin, "slantd")
    for exe in (slantd_bin, os.path.join(args.bin, "slant-emulator")):
        if not os.access(exe, os.X_OK):
            sys.exit(f"soak: {exe} is not built (cmake --build build --target slantd slant-emulator)")
    cyclictest = shutil.which("cyclictest")
    if not cyclictest:
        sys.exit("soak: cyclictest not found (Debian package rt-tests; make soak installs it)")
    os.makedirs(args.work, exist_ok=True)
    config = os.path.join(args.work, "soak.toml")
    with open(config, "w") as f:
        f.write("[realtime]\nfifo_priority = 50\n[recording]\nfsync_interval_s = 1.0\n")
    record = os.path.join(args.work, "soak.slog")
    log_path = os.path.join(args.work, "slantd.log")
    faults = fault_spec(args.seconds)
    started = datetime.datetime.now(datetime.timezone.utc)
    load_before = os.getloadavg()

    load, load_name = start_load(args.load)
    cyc_out = open(os.path.join(args.work, "cyclictest.txt"), "w")
    cyc = subprocess.Popen([cyclictest, "-q", "-m", "-p", "50", "-i", str(PERIOD_US),
                            "-D", f"{int(args.seconds)}", "-h", "100000"],
                           stdout=cyc_out, stderr=subprocess.STDOUT)
    cmd = [slantd_bin, "--sim", args.scenario, "--duration", f"{args.seconds:g}", "--config",
           config, "--record", record, "--sim-faults", faults]
    with open(log_path, "w") as log:
        slantd = subprocess.Popen(cmd, stdout=log, stderr=subprocess.STDOUT)
        sampler = Sampler(slantd.pid)
        sampler.start()
        try:
            rc = slantd.wait(timeout=args.seconds + 120)
        except subprocess.TimeoutExpired:
            slantd.kill()
            rc = slantd.wait()
        sampler.stop.set()
        sampler.join()
    try:
        cyc.wait(timeout=60)
    except subprocess.TimeoutExpired:
        cyc.send_signal(signal.SIGINT)
        cyc.wait()
    cyc_out.close()
    stop_procs(load)
    if not args.keep and os.path.exists(record):
        os.remove(record)

    text = open(log_path).read()
    cyc_stats = parse_cyclictest(open(os.path.join(args.work, "cyclictest.txt")).read())
    samples = sampler.samples
    # From the warm-up to 3 s before --duration ends it (the shutdown closes files).
    after = [s for s in samples if args.warmup <= s[0] <= args.seconds - 3]
    first, last = (after[0], after[-1]) if after else (None, None)
    cpu_pct = (100.0 * (last[3] - first[3]) / (last[0] - first[0])
               if first and last and last[0] > first[0] else None)
    emu_after = [s for s in sampler.emulator if args.warmup <= s[0] <= args.seconds - 3]

    cycles = number(r"summary: (\d+) cycles", text)
    missed = number(r"(\d+) deadline misses", text)
    processed = number(r"scans: (\d+) processed", text)
    dropped = number(r"processed, (\d+) dropped", text)
    restarts = number(r"scanner restarts (\d+)", text)
    sent = number(r"slant-emulator: (\d+) scans sent", text)
    emu_dropped = number(r"scans sent, (\d+) dropped", text)
    corrupted = number(r"(\d+) corrupted", text)
    records = number(r"recording \S+: (\d+) records", text)
    record_drops = number(r"records, (\d+) dropped", text)
    rss_peak = number(r"peak ([\d.]+) MiB", text, float)
    counts = {k: len(re.findall(k + "@", faults)) for k in ("unplug", "hang", "stall", "status")}

    def fmt(v, unit=""):
        return "?" if v is None else f"{v}{unit}"

    failures = []
    if rc != 0:
        failures.append(f"slantd exited {rc}")
    rss_growth = last[1] - first[1] if first else None
    fd_growth = last[2] - first[2] if first else None
    if rss_growth is None or rss_growth > 0:
        failures.append(f"resident memory grew by {fmt(rss_growth)} KiB")
    if fd_growth is None or fd_growth > 0:
        failures.append(f"open descriptors grew by {fmt(fd_growth)}")
    beyond = None if missed is None else max(0, missed - cyc_stats["late"])
    if beyond is None or beyond > 0:
        failures.append(f"{fmt(beyond)} deadlines missed beyond the machine's own")

    lost = None if sent is None or processed is None else sent - processed
    rows = [
        ("run", f"{args.seconds:g} s from {started:%Y-%m-%d %H:%M} UTC, {os.cpu_count()} cores, "
                f"load average before {load_before[0]:.2f}; background load: {load_name}", ""),
        ("faults cycled (every 60 s)",
         ", ".join(f"{k} {n}" for k, n in counts.items()) + ", corrupt=1e-5, tm-mode", ""),
        ("slantd deadlines missed", f"{fmt(missed)} of {fmt(cycles)} cycles"
         + (f" ({100.0 * missed / cycles:.2f} %)" if missed is not None and cycles else ""), ""),
        ("cyclictest (same run, FIFO 50, 25 ms): wake-ups ≥ 1 period late",
         f"{cyc_stats['late']} of {cyc_stats['samples']}; median {fmt(cyc_stats['median_us'])} µs, "
         f"max {fmt(cyc_stats['max_us'])} µs", ""),
        ("deadlines missed beyond the machine's own", fmt(beyond), "0"),
        ("slantd CPU (after warm-up)", "?" if cpu_pct is None else f"{cpu_pct:.1f} % of one core", ""),
        (f"slantd VmRSS at {args.warmup:g} s → end",
         f"{fmt(first and first[1])} → {fmt(last and last[1])} KiB (growth {fmt(rss_growth)} KiB); "
         f"peak {fmt(rss_peak)} MiB", "growth 0"),
        (f"slantd open descriptors at {args.warmup:g} s → end",
         f"{fmt(first and first[2])} → {fmt(last and last[2])} (growth {fmt(fd_growth)})", "growth 0"),
        ("slant-emulator VmRSS / descriptors, first → last",
         (f"{emu_after[0][1]} → {emu_after[-1][1]} KiB / {emu_after[0][2]} → {emu_after[-1][2]}"
          if emu_after else "?"), ""),
        ("scans offered (emulator sent) / processed / lost",
         f"{fmt(sent)} / {fmt(processed)} / {fmt(lost)}"
         + (f" ({100.0 * lost / sent:.2f} %)" if lost is not None and sent else ""), ""),
        ("of those: dropped by slantd / by the emulator / bytes corrupted",
         f"{fmt(dropped)} / {fmt(emu_dropped)} / {fmt(corrupted)}", ""),
        ("scanner restarts", fmt(restarts), ""),
        ("recording", f"{fmt(records)} records, {fmt(record_drops)} dropped", ""),
        ("slantd exit status", str(rc), "0"),
    ]
    print("| measure | value | target |")
    print("|---|---|---|")
    for name, value, target in rows:
        print(f"| {name} | {value} | {target} |")
    print(f"\nslantd log: {log_path}; cyclictest: {os.path.join(args.work, 'cyclictest.txt')}")
    if failures:
        print("soak: MISSED: " + "; ".join(failures))
        return 1
    print("soak: every target met")
    return 0


if __name__ == "__main__":
    sys.exit(main())

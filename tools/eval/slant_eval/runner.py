"""Runs slant-sim and slant-replay (cli.md) as subprocesses."""

from __future__ import annotations

import resource
import subprocess
import time
from dataclasses import dataclass
from pathlib import Path


class RunError(Exception):
    pass


@dataclass
class Tools:
    bin_dir: Path

    def path(self, name: str) -> Path:
        return self.bin_dir / name

    def has(self, name: str) -> bool:
        return self.path(name).is_file()

    def check(self) -> None:
        missing = [n for n in ("slant-sim", "slant-replay") if not self.has(n)]
        if missing:
            raise RunError(f"{self.bin_dir}: {', '.join(missing)} not found (build first: make build)")


def _run(cmd: list, what: str) -> subprocess.CompletedProcess:
    proc = subprocess.run([str(c) for c in cmd], capture_output=True, text=True)
    if proc.returncode != 0:
        last = (proc.stderr.strip().splitlines() or ["(no message)"])[-1]
        raise RunError(f"{what}: exit {proc.returncode}: {last}")
    return proc


def simulate(tools: Tools, scenario: Path, slog: Path, truth: Path) -> None:
    _run([tools.path("slant-sim"), scenario, "--out", slog, "--truth", truth], f"slant-sim {scenario}")


@dataclass
class ReplayTiming:
    wall_s: float
    cpu_s: float  # user + system time of the child


def replay(tools: Tools, slog: Path, config: Path | None, csv: Path | None = None,
           final: Path | None = None, ply: Path | None = None) -> ReplayTiming:
    cmd = [tools.path("slant-replay"), slog]
    for flag, value in (("--config", config), ("--csv", csv), ("--final", final), ("--ply", ply)):
        if value is not None:
            cmd += [flag, value]
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    start = time.perf_counter()
    _run(cmd, f"slant-replay {slog}" + (f" --config {config}" if config else ""))
    wall = time.perf_counter() - start
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    # RUSAGE_CHILDREN is per process: only meaningful when replays are timed one at a time.
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    return ReplayTiming(wall, cpu)


def calibrate(tools: Tools, slog: Path, config: Path) -> str:
    return _run([tools.path("slant-calibrate"), slog, "--config", config], f"slant-calibrate {slog}").stdout

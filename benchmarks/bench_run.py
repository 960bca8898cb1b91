"""Benchmark: the whole ``collocate run`` of Section VII (issue 12's first target: wall ≤ 0.5 × the 6 s simulated,
interpreter start-up included).

Two measurements, medians of ``--repeats`` runs (default 5), interleaved:

1. the command itself, ``collocate run output_dir=<tmp>`` (every stage computed: ``run`` recomputes all), wall
   and CPU seconds of the command and its forked workers, with the default ``workers: auto`` and with
   ``simulation.workers=1 plot.workers=1`` (one process), against the 6 s simulated;
2. the same run in process, with each stage's compute time (the runner's ``_produce``: compute, encode,
   write) and what is left outside the stages (composition, artifact reads, report, exports), once.

Usage: python benchmarks/bench_run.py [--repeats 5] [--quick]
"""

from __future__ import annotations

import argparse
import os
import resource
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

EXE = [sys.executable, "-m", "collocate", "run"]
SIMULATED = 6.0  # s, the experiment's horizon
TARGET = 0.5  # × simulated time
BEFORE = 9.95  # s wall at 679c2a6 on 2 idle cores (the lead's measurement, session 4)
SERIAL = ["simulation.workers=1", "plot.workers=1"]


def _children_cpu() -> float:
    usage = resource.getrusage(resource.RUSAGE_CHILDREN)
    return usage.ru_utime + usage.ru_stime


def command(folder: Path, extra: list[str]) -> tuple[float, float]:
    """(wall s, CPU s) of one ``collocate run`` into ``folder`` (CPU: the command and every process it waited for)."""
    env = {**os.environ, "COLLOCATE_PROGRESS": "0"}
    c0, w0 = _children_cpu(), time.perf_counter()
    subprocess.run([*EXE, f"output_dir={folder}", *extra], check=True, env=env, stdout=subprocess.DEVNULL,
                   stderr=subprocess.DEVNULL)
    return time.perf_counter() - w0, _children_cpu() - c0


STAGE_TIMER = """
import sys, time
import collocate.stages.runner as R
produce, spent = R._produce, {}
def timed(stage, *a, **k):
    t = time.perf_counter()
    try:
        return produce(stage, *a, **k)
    finally:
        spent[stage] = time.perf_counter() - t
R._produce = timed
from collocate.cli.main import main
sys.argv = ["collocate", "run", *sys.argv[1:]]
t0 = time.perf_counter()
try:
    main()
except SystemExit as exit:
    if exit.code:
        raise
finally:
    total = time.perf_counter() - t0
    print("STAGES " + " ".join(f"{k}={v:.3f}" for k, v in spent.items()) + f" total={total:.3f}", file=sys.stderr)
"""


def stages(folder: Path) -> dict[str, float]:
    """Each stage's compute time of one run (a child interpreter with the runner's ``_produce`` timed)."""
    env = {**os.environ, "COLLOCATE_PROGRESS": "0"}
    out = subprocess.run([sys.executable, "-c", STAGE_TIMER, f"output_dir={folder}"], env=env, text=True,
                         stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, check=True).stderr
    line = next(ln for ln in out.splitlines() if ln.startswith("STAGES "))
    return {k: float(v) for k, v in (item.split("=") for item in line.split()[1:])}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--quick", action="store_true", help="one repeat")
    args = ap.parse_args()
    repeats = 1 if args.quick else max(args.repeats, 1)
    cases: dict[str, list[str]] = {"workers auto": [], "one process": SERIAL}
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp) / "run"
        command(folder, [])  # warm-up: numba's cache, the OS's file cache
        samples: dict[str, list[tuple[float, float]]] = {k: [] for k in cases}
        for _ in range(repeats):  # interleaved: the load of a shared machine drifts
            for name, extra in cases.items():
                samples[name].append(command(folder, extra))
        split = stages(folder)
    print(f"collocate run, Section VII (6 s simulated, both controllers, figures), medians of {repeats}, "
          f"load {os.getloadavg()[0]:.1f} on {os.cpu_count()} cores")
    for name, runs in samples.items():
        wall = statistics.median(w for w, _ in runs)
        cpu = statistics.median(c for _, c in runs)
        print(f"  {name:12s} wall {wall:6.2f} s  CPU {cpu:6.2f} s  wall / simulated {wall / SIMULATED:.2f} "
              f"(target {TARGET:g}); before/now {BEFORE / wall:.2f}x (before: {BEFORE:g} s at 679c2a6)")
    inside = sum(v for k, v in split.items() if k != "total")
    print("  one run in process, s: " + ", ".join(f"{k} {v:.2f}" for k, v in split.items() if k != "total")
          + f"; outside the stages {split['total'] - inside:.2f} (composition, reads, exports, report)")


if __name__ == "__main__":
    main()

"""Benchmark: the whole ``collocate run`` of Section VII (issue 12's first target: wall ≤ 0.5 × the 6 s simulated,
interpreter start-up included).

Two measurements, medians of ``--repeats`` runs (default 5), interleaved:

1. the command itself, ``collocate run output_dir=<tmp>`` (every stage computed: ``run`` recomputes all), wall
   and CPU seconds of the command and its forked workers, with the default ``workers: auto`` and with
   ``simulation.workers=1 plot.workers=1`` (one process), against the 6 s simulated;
2. the same run in process (``--split`` times, default 3), with the imports before the command runs, each
   stage's compute time (the runner's ``_produce``: compute, encode, write) and what is left outside the stages
   (composition, artifact reads, report, exports), wall and CPU of that process (its forked workers not
   counted), medians.

``--before DIR`` measures another source tree side by side, interleaved run by run (``DIR`` as in
bench_sweep.py: a ``pipeline/`` folder with ``cli/`` and ``conf/`` moved into its ``collocate`` package, put
first on ``PYTHONPATH``), and prints after / before per part (imports, model, check, ..., outside the stages)
and for the whole command.

Usage: python benchmarks/bench_run.py [--repeats 5] [--split 3] [--quick] [--before DIR]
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


def _env(src: str | None) -> dict[str, str]:
    """The children's environment: no progress bars; ``src`` (a source tree) first on PYTHONPATH."""
    return {**os.environ, "COLLOCATE_PROGRESS": "0", **({"PYTHONPATH": src} if src else {})}


def command(folder: Path, extra: list[str], src: str | None = None) -> tuple[float, float]:
    """(wall s, CPU s) of one ``collocate run`` into ``folder`` (CPU: the command and every process it waited for)."""
    env = _env(src)
    c0, w0 = _children_cpu(), time.perf_counter()
    subprocess.run([*EXE, f"output_dir={folder}", *extra], check=True, env=env, stdout=subprocess.DEVNULL,
                   stderr=subprocess.DEVNULL)
    return time.perf_counter() - w0, _children_cpu() - c0


STAGE_TIMER = """
import sys, time
w0, c0 = time.perf_counter(), time.process_time()
import collocate.cli.main, collocate.cli.stage_commands  # what `collocate run` imports before it runs
import collocate.stages.runner as R
w_imp, c_imp = time.perf_counter() - w0, time.process_time() - c0
produce, spent = R._produce, {}
def timed(stage, *a, **k):
    w, c = time.perf_counter(), time.process_time()
    try:
        return produce(stage, *a, **k)
    finally:
        spent[stage] = (time.perf_counter() - w, time.process_time() - c)
R._produce = timed
sys.argv = ["collocate", "run", *sys.argv[1:]]
w1, c1 = time.perf_counter(), time.process_time()
try:
    collocate.cli.main.main()
except SystemExit as exit:
    if exit.code:
        raise
finally:
    w_all, c_all = time.perf_counter() - w1, time.process_time() - c1
    parts = {"imports": (w_imp, c_imp), **spent}
    parts["outside"] = (w_all - sum(w for w, _ in spent.values()), c_all - sum(c for _, c in spent.values()))
    print("STAGES " + " ".join(f"{k}={w:.4f},{c:.4f}" for k, (w, c) in parts.items()), file=sys.stderr)
"""


def stages(folder: Path, src: str | None = None) -> dict[str, tuple[float, float]]:
    """(wall s, CPU s of this process) per part of one run in process: ``imports`` before the command runs, each
    stage (the runner's ``_produce``), ``outside`` the stages (composition, reads, exports, report)."""
    out = subprocess.run([sys.executable, "-c", STAGE_TIMER, f"output_dir={folder}"], env=_env(src), text=True,
                         stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, check=True).stderr
    line = next(ln for ln in out.splitlines() if ln.startswith("STAGES "))
    parts = {}
    for item in line.split()[1:]:
        name, values = item.split("=")
        wall, cpu = values.split(",")
        parts[name] = (float(wall), float(cpu))
    return parts


def _median_parts(runs: list[dict[str, tuple[float, float]]]) -> dict[str, tuple[float, float]]:
    return {k: (statistics.median(r[k][0] for r in runs), statistics.median(r[k][1] for r in runs)) for k in runs[0]}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--split", type=int, default=3, help="in-process runs timed part by part")
    ap.add_argument("--quick", action="store_true", help="one repeat")
    ap.add_argument("--before", default=None, help="another source tree to measure side by side (see above)")
    args = ap.parse_args()
    repeats = 1 if args.quick else max(args.repeats, 1)
    splits = 1 if args.quick else max(args.split, 1)
    trees: dict[str, str | None] = {"after": None, **({"before": args.before} if args.before else {})}
    cases: dict[str, list[str]] = {"workers auto": [], "one process": SERIAL}
    with tempfile.TemporaryDirectory() as tmp:
        folders = {tree: Path(tmp) / f"run-{tree}" for tree in trees}
        for tree, src in trees.items():
            command(folders[tree], [], src)  # warm-up: numba's cache, the OS's file cache
        samples = {(t, k): [] for t in trees for k in cases}
        for _ in range(repeats):  # interleaved: the load of a shared machine drifts
            for name, extra in cases.items():
                for tree, src in trees.items():
                    samples[tree, name].append(command(folders[tree], extra, src))
        split_runs: dict[str, list[dict[str, tuple[float, float]]]] = {t: [] for t in trees}
        for _ in range(splits):
            for tree, src in trees.items():
                split_runs[tree].append(stages(folders[tree], src))
    print(f"collocate run, Section VII (6 s simulated, both controllers, figures), medians of {repeats}, "
          f"load {os.getloadavg()[0]:.1f} on {os.cpu_count()} cores")
    med = {key: (statistics.median(w for w, _ in runs), statistics.median(c for _, c in runs))
           for key, runs in samples.items()}
    for (tree, name), (wall, cpu) in med.items():
        print(f"  {tree:6s} {name:12s} wall {wall:6.2f} s  CPU {cpu:6.2f} s  wall / simulated {wall / SIMULATED:.2f} "
              f"(target {TARGET:g}); before/now {BEFORE / wall:.2f}x (before: {BEFORE:g} s at 679c2a6)")
    if "before" in trees:
        for name in cases:
            (wa, ca), (wb, cb) = med["after", name], med["before", name]
            print(f"  after / before, {name}: wall {wa / wb:.2f}, CPU {ca / cb:.2f}")
    parts = {tree: _median_parts(runs) for tree, runs in split_runs.items()}
    print(f"  one run in process, medians of {splits}: wall s (CPU s of the process; forked workers not counted)")
    print(f"    {'part':<11}" + "".join(f" {tree:>15}" for tree in trees) + ("  after / before (wall, CPU)" if "before" in trees else ""))
    for part in parts["after"]:
        row = f"    {part:<11}" + "".join(f" {parts[t][part][0]:6.3f} ({parts[t][part][1]:5.3f})" for t in trees)
        if "before" in trees and part in parts["before"]:
            (wa, ca), (wb, cb) = parts["after"][part], parts["before"][part]
            row += f"  {wa / wb:.2f}, {ca / cb:.2f}"
        print(row)


if __name__ == "__main__":
    main()

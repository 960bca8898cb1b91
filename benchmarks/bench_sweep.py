"""Benchmark: the 6-job joblib sweep of issue 12 with and without the shared artifact cache.

    collocate simulate -m controller=p_sati_d,pd_plus_q controller.k_p=1000,2500,5000 hydra/launcher=joblib

Target (issue 12): sweep wall ≤ 2 × one job's wall on 2 cores. Measured, each in a fresh working folder
(so nothing is reused from a previous measurement), medians of ``--repeat`` runs:

- ``single``: one job, ``collocate simulate`` (model, check, synthesize, gains, simulate), ``cache=false``;
- ``sweep, cache=false``: the sweep as before the cache — every job computes model, check, synthesize;
- ``sweep, cold cache``: the sweep with an empty cache — the first job that needs model/check/synthesize
  computes it, the others wait for it and copy it;
- ``sweep, warm cache``: the same sweep again in a new folder, sharing the cache of the previous one
  (a later run: only gains and simulate are computed).

Usage: python benchmarks/bench_sweep.py [--repeat 3] [--t-end S]   (``--t-end`` shortens simulation.t_end)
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

EXE = [sys.executable, "-m", "collocate"]
SWEEP = ["-m", "controller=p_sati_d,pd_plus_q", "controller.k_p=1000,2500,5000", "hydra/launcher=joblib"]


def _children_cpu() -> float:
    usage = resource.getrusage(resource.RUSAGE_CHILDREN)
    return usage.ru_utime + usage.ru_stime


def timed(args: list[str], cwd: Path) -> tuple[float, float]:
    """(wall s, CPU s) of ``collocate ARGS`` in ``cwd``, CPU summed over the command and the processes
    it waited for (its sweep workers, sympy's workers); fails loudly on a non-zero exit."""
    env = {**os.environ, "MPLBACKEND": "Agg", "COLLOCATE_PROGRESS": "0"}
    t0, c0 = time.perf_counter(), _children_cpu()
    res = subprocess.run([*EXE, *args], cwd=cwd, capture_output=True, text=True, env=env)
    wall, cpu = time.perf_counter() - t0, _children_cpu() - c0
    if res.returncode != 0:
        raise SystemExit(f"collocate {' '.join(args)} exited {res.returncode}:\n{res.stderr[-2000:]}")
    return wall, cpu


def measure(extra: list[str], repeat: int) -> dict[str, tuple[float, float]]:
    """Median (wall, CPU) of each case over ``repeat`` rounds."""
    walls: dict[str, list[tuple[float, float]]] = {}
    for _ in range(repeat):
        with tempfile.TemporaryDirectory(prefix="bench-sweep-") as tmp:
            root = Path(tmp)
            cases = [
                ("single", root / "single", ["simulate", "cache=false", *extra]),
                ("sweep, cache=false", root / "nocache", ["simulate", *SWEEP, "cache=false", *extra]),
                ("sweep, cold cache", root / "cold", ["simulate", *SWEEP, f"cache_dir={root / 'cache'}", *extra]),
                ("sweep, warm cache", root / "warm", ["simulate", *SWEEP, f"cache_dir={root / 'cache'}", *extra]),
            ]
            for name, cwd, args in cases:
                cwd.mkdir()
                walls.setdefault(name, []).append(timed(args, cwd))
                print(f"  {name:<20} {walls[name][-1][0]:7.1f} s wall {walls[name][-1][1]:7.1f} s CPU", flush=True)
    return {name: (statistics.median(w for w, _ in v), statistics.median(c for _, c in v)) for name, v in walls.items()}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=3)
    parser.add_argument("--t-end", type=float, default=None, help="simulation.t_end (default: the experiment's 6 s)")
    args = parser.parse_args()
    extra = [] if args.t_end is None else [f"simulation.t_end={args.t_end}"]
    print(f"6-job sweep (2 controllers × 3 k_p, joblib), {os.cpu_count()} cores, medians of {args.repeat}")
    med = measure(extra, args.repeat)
    single, single_cpu = med["single"]
    print(f"\n{'case':<20} {'wall (s)':>9} {'× single':>9} {'CPU (s)':>9} {'× single':>9}")
    for name, (wall, cpu) in med.items():
        print(f"{name:<20} {wall:9.1f} {wall / single:9.2f} {cpu:9.1f} {cpu / single_cpu:9.2f}")
    print("target: sweep wall ≤ 2 × single (on 2 idle cores the sweep's wall is about its CPU / 2)")


if __name__ == "__main__":
    main()

"""Benchmark: start-up of the light commands (issue 12: `collocate --help`, `systems` and `inspect X.h5`
well under a second).

For each command, medians of ``--repeat`` runs in a fresh interpreter: wall time and the child's CPU
time (user + system: what the command costs on an idle core, less sensitive to a loaded machine than the
wall), and the slowest top-level imports from ``python -X importtime`` (cumulative, self included).

Usage: python benchmarks/bench_startup.py [--repeat 5]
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


def run(args: list[str], cwd: Path, importtime: bool = False) -> tuple[float, float, str]:
    """(wall s, CPU s, stderr) of one ``collocate ARGS``."""
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.perf_counter()
    res = subprocess.run([sys.executable, *(["-X", "importtime"] if importtime else []), "-m", "collocate", *args],
                         cwd=cwd, capture_output=True, text=True, env={**os.environ, "MPLBACKEND": "Agg"})
    wall = time.perf_counter() - t0
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    if res.returncode != 0:
        raise SystemExit(f"collocate {' '.join(args)} exited {res.returncode}:\n{res.stderr[-2000:]}")
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    return wall, cpu, res.stderr


def slowest_imports(stderr: str, top: int = 4) -> str:
    """The ``top`` slowest top-level packages of an ``-X importtime`` log (cumulative µs → s)."""
    rows = []
    for line in stderr.splitlines():
        if line.startswith("import time:") and "|" in line:
            _, cumulative, name = (part.strip() for part in line.split("|"))
            if not name.startswith(" ") and "." not in name and cumulative.isdigit():
                rows.append((int(cumulative) / 1e6, name))
    return ", ".join(f"{name} {t:.2f}" for t, name in sorted(rows, reverse=True)[:top])


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=5)
    args = parser.parse_args()
    with tempfile.TemporaryDirectory(prefix="bench-startup-") as tmp:
        cwd = Path(tmp)
        run(["check", "system=double_well"], cwd)  # an artifact to inspect
        commands = [["--help"], ["systems"], ["inspect", "outputs/double_well/check.h5"], ["cache", "info"]]
        print(f"{'command':<42} {'wall (s)':>9} {'CPU (s)':>8}  slowest imports (s, cumulative)")
        for command in commands:
            runs = [run(command, cwd) for _ in range(args.repeat)]
            imports = slowest_imports(run(command, cwd, importtime=True)[2])
            print(f"{'collocate ' + ' '.join(command):<42} {statistics.median(r[0] for r in runs):9.2f} "
                  f"{statistics.median(r[1] for r in runs):8.2f}  {imports}")


if __name__ == "__main__":
    main()

"""Benchmark: start-up of the light commands (issue 12: `collocate --help`, `systems` and `inspect X.h5`
well under a second).

For each command, medians of ``--repeat`` runs in a fresh interpreter: wall time and the child's CPU
time (user + system: what the command costs on an idle core, less sensitive to a loaded machine than the
wall), and the slowest top-level imports from ``python -X importtime`` (cumulative, self included).

Also ``collocate check`` of the Sec. VII arm in a fresh folder without the cache (start-up, model and
check computed: what `collocate run` pays before its gains stage), and ``--before DIR`` measures another
source tree side by side, command by command (``DIR`` as in bench_sweep.py: a ``pipeline/`` folder with
``cli/`` and ``conf/`` moved into its ``collocate`` package; put first on PYTHONPATH), with the ratios.

Usage: python benchmarks/bench_startup.py [--repeat 5] [--before DIR]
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


def run(args: list[str], cwd: Path, importtime: bool = False, src: str | None = None) -> tuple[float, float, str]:
    """(wall s, CPU s, stderr) of one ``collocate ARGS`` (``src``: a source tree first on PYTHONPATH)."""
    env = {**os.environ, "MPLBACKEND": "Agg", **({"PYTHONPATH": src} if src else {})}
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.perf_counter()
    res = subprocess.run([sys.executable, *(["-X", "importtime"] if importtime else []), "-m", "collocate", *args],
                         cwd=cwd, capture_output=True, text=True, env=env)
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
    parser.add_argument("--before", default=None, help="another source tree to measure side by side")
    args = parser.parse_args()
    trees = {"after": None, **({"before": args.before} if args.before else {})}
    with tempfile.TemporaryDirectory(prefix="bench-startup-") as tmp:
        cwd = Path(tmp)
        run(["check", "system=double_well"], cwd)  # an artifact to inspect
        commands = [["--help"], ["systems"], ["inspect", "outputs/double_well/default/check.h5"], ["cache", "info"],
                    ["check", "cache=false", "output_dir={fresh}"]]
        print(f"{'command':<42} {'tree':<7} {'wall (s)':>9} {'CPU (s)':>8}  slowest imports (s, cumulative)")
        for command in commands:
            runs: dict[str, list[tuple[float, float, str]]] = {t: [] for t in trees}
            for i in range(args.repeat):  # the trees alternate, run by run
                for tree, src in trees.items():
                    fresh = str(cwd / f"fresh-{tree}-{i}")
                    runs[tree].append(run([a.format(fresh=fresh) for a in command], cwd, src=src))
            medians = {t: (statistics.median(r[0] for r in v), statistics.median(r[1] for r in v)) for t, v in runs.items()}
            for tree, src in trees.items():
                imports = slowest_imports(run([a.format(fresh=str(cwd / f"imp-{tree}")) for a in command], cwd,
                                              importtime=True, src=src)[2])
                print(f"{'collocate ' + ' '.join(command).replace('output_dir={fresh}', '(soft_arm)'):<42} {tree:<7} "
                      f"{medians[tree][0]:9.2f} {medians[tree][1]:8.2f}  {imports}")
            if "before" in medians:
                print(f"{'':<42} {'ratio':<7} {medians['after'][0] / medians['before'][0]:9.2f} "
                      f"{medians['after'][1] / medians['before'][1]:8.2f}  (after / before)")


if __name__ == "__main__":
    main()

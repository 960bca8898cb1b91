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

Each simulate run is cached on its own too (``collocate.artifacts.cache.PartCache``): in the cold sweep the
baseline pd_plus_q (25), which the three p_sati_d jobs simulate alike, is simulated once, not three times.

``--before DIR`` measures another source tree side by side (interleaved, same rounds): ``DIR`` is a
``pipeline/`` folder holding a ``collocate`` package with ``cli/`` and ``conf/`` moved inside it, e.g. of main:
``git archive 679c2a6 pipeline cli conf | tar -x -C /tmp/m && mv /tmp/m/cli /tmp/m/conf /tmp/m/pipeline/collocate/``,
then ``--before /tmp/m/pipeline``; it is put first on ``PYTHONPATH``. ``--quick`` leaves out the
``cache=false`` sweep.

``--timeline`` first runs one cold sweep per tree under the probe ``benchmarks/sweep_probe/`` (a
``sitecustomize`` put on ``PYTHONPATH`` that logs events of every process) and prints where its time goes:
per process its start, when the stage commands were imported and its end (``teardown``: from its last
atexit hook, or the end of hydra's main in the command, to the exit); per job its worker process, start,
end and each stage's duration (``hit``: copied from the artifact cache; ``computed``), and the lock waits.

Usage: python benchmarks/bench_sweep.py [--repeat 3] [--t-end S] [--before DIR] [--quick] [--timeline]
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
PROBE = Path(__file__).resolve().parent / "sweep_probe"
SWEEP = ["-m", "controller=p_sati_d,pd_plus_q", "controller.k_p=1000,2500,5000", "hydra/launcher=joblib"]


def _children_cpu() -> float:
    usage = resource.getrusage(resource.RUSAGE_CHILDREN)
    return usage.ru_utime + usage.ru_stime


def timed(args: list[str], cwd: Path, src: str | None = None, probe: Path | None = None) -> tuple[float, float]:
    """(wall s, CPU s) of ``collocate ARGS`` in ``cwd``, CPU summed over the command and the processes
    it waited for (its sweep workers, sympy's workers); fails loudly on a non-zero exit. ``src``: a
    source tree put first on PYTHONPATH (``--before``); ``probe``: the event log of the timeline probe."""
    env = {**os.environ, "MPLBACKEND": "Agg", "COLLOCATE_PROGRESS": "0"}
    paths = [str(PROBE)] if probe else []
    if src:
        paths.append(src)
    if paths:
        env["PYTHONPATH"] = os.pathsep.join([*paths, *filter(None, [os.environ.get("PYTHONPATH")])])
    if probe:
        env["SWEEP_PROBE_LOG"] = str(probe)
    t0, c0 = time.perf_counter(), _children_cpu()
    res = subprocess.run([*EXE, *args], cwd=cwd, capture_output=True, text=True, env=env)
    wall, cpu = time.perf_counter() - t0, _children_cpu() - c0
    if res.returncode != 0:
        raise SystemExit(f"collocate {' '.join(args)} exited {res.returncode}:\n{res.stderr[-2000:]}")
    return wall, cpu


Medians = dict[str, tuple[float, float]]


def timeline(log: Path, t_exit: float) -> list[str]:
    """The probe's events of one sweep (``log``; ``t_exit``: the command's exit, unix time) as lines: per
    process start, stage commands imported, teardown; per job its stages and lock waits (module docstring)."""
    rows = [line.split(None, 2) for line in log.read_text().splitlines()]
    events = [(float(t), int(pid), what) for t, pid, what in rows]
    t0 = min(t for t, _, _ in events)
    procs: dict[int, dict[str, float]] = {}
    jobs: dict[int, dict[str, object]] = {}
    current: dict[int, int] = {}  # pid → job running there
    stage_start: dict[tuple[int, str], float] = {}
    for t, pid, what in sorted(events):
        word, *rest = what.split()
        proc = procs.setdefault(pid, {})
        if word in ("process_start", "imported", "hydra_main_end", "process_atexit"):
            proc.setdefault(word, t - t0)
        elif word in ("job", "job_end"):
            idx = int(rest[0])
            job = jobs.setdefault(idx, {"pid": pid, "stages": [], "waits": 0.0})
            job["start" if word == "job" else "end"] = t - t0
            current[pid] = idx
        elif word == "stage":
            stage_start[(pid, rest[0])] = t
        elif word == "stage_end" and pid in current:
            took = t - stage_start.pop((pid, rest[0]), t)
            how = "hit" if "hit=True" in what else "computed"
            jobs[current[pid]]["stages"].append(f"{rest[0]} {took:.2f} {how}")
        elif word == "lock_wait" and pid in current:
            jobs[current[pid]]["waits"] = float(jobs[current[pid]]["waits"]) + float(rest[0])
    lines = []
    parent = min(procs, key=lambda p: procs[p].get("process_start", 1e9))
    for pid, p in sorted(procs.items(), key=lambda kv: kv[1].get("process_start", 0.0)):
        end = t_exit - t0 if pid == parent else p.get("process_atexit", float("nan"))
        last = p.get("hydra_main_end", p.get("process_atexit", float("nan")))
        role = "command" if pid == parent else "process"
        lines.append(f"{role} {pid}: start {p.get('process_start', float('nan')):6.2f}  stage commands imported "
                     f"{p.get('imported', float('nan')):6.2f}  last hook {last:6.2f}"
                     + (f"  exit {end:6.2f} (teardown {end - last:.2f} s)" if pid == parent else ""))
    for idx, job in sorted(jobs.items()):
        lines.append(f"job {idx} in {job['pid']}: {job.get('start', float('nan')):6.2f} – {job.get('end', float('nan')):6.2f}"
                     f"  lock waits {job['waits']:.2f} s: " + ", ".join(job["stages"]))
    return lines


def show_timelines(extra: list[str], trees: dict[str, str | None]) -> None:
    """One cold sweep per tree under the probe, its timeline printed (see the module docstring)."""
    with tempfile.TemporaryDirectory(prefix="bench-sweep-timeline-") as tmp:
        for tree, src in trees.items():
            root = Path(tmp) / tree
            root.mkdir()
            log = root / "events.log"
            wall, cpu = timed(["simulate", *SWEEP, f"cache_dir={root}/cache", *extra], root, src, probe=log)
            print(f"\n{tree}: cold sweep under the probe, {wall:.1f} s wall, {cpu:.1f} s CPU (t in s from the first event)")
            for line in timeline(log, time.time()):
                print("  " + line)


def measure(extra: list[str], repeat: int, trees: dict[str, str | None], quick: bool) -> dict[str, Medians]:
    """Median (wall, CPU) of each case over ``repeat`` rounds, per source tree (label → PYTHONPATH entry or
    None for the installed one); within a round the trees alternate case by case."""
    walls: dict[str, dict[str, list[tuple[float, float]]]] = {t: {} for t in trees}
    for _ in range(repeat):
        with tempfile.TemporaryDirectory(prefix="bench-sweep-") as tmp:
            for tree, src in trees.items():
                (Path(tmp) / tree).mkdir()
            cases = [
                ("single", "single", ["simulate", "cache=false", *extra]),
                *([] if quick else [("sweep, cache=false", "nocache", ["simulate", *SWEEP, "cache=false", *extra])]),
                ("sweep, cold cache", "cold", ["simulate", *SWEEP, "cache_dir={root}/cache", *extra]),
                ("sweep, warm cache", "warm", ["simulate", *SWEEP, "cache_dir={root}/cache", *extra]),
            ]
            for name, folder, args in cases:
                for tree, src in trees.items():
                    root = Path(tmp) / tree
                    (root / folder).mkdir()
                    w = timed([a.format(root=root) for a in args], root / folder, src)
                    walls[tree].setdefault(name, []).append(w)
                    print(f"  {tree:<7} {name:<20} {w[0]:7.1f} s wall {w[1]:7.1f} s CPU", flush=True)
    return {tree: {name: (statistics.median(w for w, _ in v), statistics.median(c for _, c in v))
                   for name, v in cases_.items()} for tree, cases_ in walls.items()}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=3)
    parser.add_argument("--t-end", type=float, default=None, help="simulation.t_end (default: the experiment's 6 s)")
    parser.add_argument("--before", default=None, help="another source tree to measure side by side (see above)")
    parser.add_argument("--quick", action="store_true", help="leave out the cache=false sweep")
    parser.add_argument("--timeline", action="store_true", help="first, one cold sweep per tree under the probe")
    args = parser.parse_args()
    extra = [] if args.t_end is None else [f"simulation.t_end={args.t_end}"]
    trees: dict[str, str | None] = {"after": None, **({"before": args.before} if args.before else {})}
    if args.timeline:
        show_timelines(extra, trees)
    print(f"6-job sweep (2 controllers × 3 k_p, joblib), {os.cpu_count()} cores, medians of {args.repeat}")
    med = measure(extra, args.repeat, trees, args.quick)
    for tree, cases in med.items():
        single, single_cpu = cases["single"]
        print(f"\n{tree}: {'case':<20} {'wall (s)':>9} {'× single':>9} {'CPU (s)':>9} {'× single':>9}")
        for name, (wall, cpu) in cases.items():
            print(f"{'':<{len(tree) + 2}}{name:<20} {wall:9.1f} {wall / single:9.2f} {cpu:9.1f} {cpu / single_cpu:9.2f}")
    if "before" in med:
        print("\nafter / before (wall, CPU): " + ", ".join(
            f"{name} {w / med['before'][name][0]:.2f}, {c / med['before'][name][1]:.2f}"
            for name, (w, c) in med["after"].items()))
    print("target: sweep wall ≤ 2 × single (on 2 idle cores the sweep's wall is about its CPU / 2)")


if __name__ == "__main__":
    main()

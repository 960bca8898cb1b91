"""Benchmark of the plot stage on the Section VII run (issue 12): per figure and the whole stage, before/after.

Usage: ``python benchmarks/bench_plot.py [--folder DIR] [--repeats 5] [--baseline REV] [--animation]``

The upstream artifacts (model → simulate of the default ``collocate run``: the soft arm, P-satI-D (24) and
PD+ (25), 6 s) are computed once into ``--folder`` (default a temporary folder) by ``collocate plot``; then

- per figure: CPU seconds to build it, to save its 300-dpi PNG and its PDF, and the points of its lines
  (the longest and the total; the simulate output grid is ``simulation.solver.output_dt``);
- the stage, ``collocate.stages.plot.run`` (what ``_produce`` times), wall and CPU (its own and its worker
  processes') with ``plot.workers`` = 1, 2 and auto (one per idle core), and — with ``--baseline REV`` — the same call on the sources of
  git revision REV (``git archive``, run in a subprocess with those sources first on ``sys.path``), interleaved
  repeat by repeat so that both see the same load; medians and the ratio after / before;
- with ``--animation``: the frames of the default animation (90 frames, 960×480 px), CPU per frame.

The machine is shared (2 cores): compare the ratios, and CPU rather than wall time.
"""

from __future__ import annotations

import argparse
import io
import json
import os
import resource
import statistics
import subprocess
import sys
import tarfile
import tempfile
import time
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[1]
ENV = {**os.environ, "COLLOCATE_PROGRESS": "0", "MPLBACKEND": "Agg"}


def _cpu() -> tuple[float, float]:
    """CPU seconds of this process and of its waited-for children (the stage's worker processes)."""
    own = resource.getrusage(resource.RUSAGE_SELF)
    kids = resource.getrusage(resource.RUSAGE_CHILDREN)
    return own.ru_utime + own.ru_stime, kids.ru_utime + kids.ru_stime


def prepare(folder: Path) -> None:
    """Artifacts of the default Sec. VII run up to ``plot.h5`` in ``folder`` (computed once)."""
    if not (folder / "plot.h5").is_file():
        subprocess.run([sys.executable, "-m", "collocate", "plot", f"output_dir={folder}", "cache=false"],
                       check=True, env=ENV, cwd=ROOT, stdout=subprocess.DEVNULL)


def load(folder: Path) -> tuple[dict[str, Any], dict[str, Any]]:
    """(config, inputs) of the plot stage, read from ``folder`` (the config as ``plot.h5`` stores it)."""
    import yaml
    from collocate.artifacts.schema import read_artifact

    inputs = {s: read_artifact(folder / f"{s}.h5", stage=s) for s in ("synthesize", "gains", "simulate")}
    return yaml.safe_load(read_artifact(folder / "plot.h5", stage="plot").config), inputs


def measure_stage(folder: Path, workers: int | str) -> dict[str, float]:
    """Wall and CPU seconds of one ``plot.run`` (warm: a first call loads matplotlib's fonts)."""
    from collocate.stages import plot

    config, inputs = load(folder)
    config = {**config, "plot": {**(config.get("plot") or {}), "workers": workers}}
    plot.run(config, inputs)
    wall, (own, kids) = time.perf_counter(), _cpu()
    art = plot.run(config, inputs)
    wall, (own2, kids2) = time.perf_counter() - wall, _cpu()
    # on idle cores the workers run side by side: the wall is about the busiest process's CPU time
    return {"wall": wall, "cpu": own2 - own + kids2 - kids, "main_cpu": own2 - own, "workers_cpu": kids2 - kids,
            "figures": len(art.data["figures"])}


def _measure_in(src: Path | None, folder: Path, workers: int | str) -> dict[str, float]:
    """:func:`measure_stage` in a fresh interpreter, on the sources under ``src`` (None: this tree)."""
    env = dict(ENV)
    if src is not None:
        env["PYTHONPATH"] = os.pathsep.join([str(src / "pipeline"), str(ROOT / "benchmarks")])
    else:
        env["PYTHONPATH"] = str(ROOT / "benchmarks")
    code = f"import bench_plot, json; print(json.dumps(bench_plot.measure_stage(__import__('pathlib').Path({str(folder)!r}), {workers!r})))"
    out = subprocess.run([sys.executable, "-c", code], check=True, env=env, cwd=ROOT, capture_output=True, text=True)
    return json.loads(out.stdout.strip().splitlines()[-1])


def export(rev: str, into: Path) -> Path:
    """The ``pipeline/`` sources of git revision ``rev`` under ``into``."""
    blob = subprocess.run(["git", "archive", rev, "pipeline"], check=True, cwd=ROOT, capture_output=True).stdout
    with tarfile.open(fileobj=io.BytesIO(blob)) as tar:
        tar.extractall(into, filter="data")
    return into


def per_figure(folder: Path) -> None:
    """Build / PNG / PDF CPU seconds and line points of each figure of the stage."""
    from collocate.report import plots as P
    from collocate.report.style import PDF_METADATA, input_names, png_bytes, run_color, style
    from collocate.report.units import config_units
    from collocate.stages.gains import schedule_and_gains
    from collocate.stages.simulate import sim_results
    from collocate.stages.views import system_of

    config, inputs = load(folder)
    system = system_of(inputs["synthesize"])
    schedule = schedule_and_gains(inputs["gains"])[0]
    runs = sim_results(inputs["simulate"])
    units = config_units(config, system.coordinates, system.m)
    names = input_names(system, system.m)
    figs = [("fig6_inputs", lambda: P.figure_inputs(runs, names, u_unit=units.u))]
    for k, (label, r) in enumerate(runs):
        figs.append((f"fig7_coordinates_{label}", lambda r=r, label=label: P.figure_coordinates(
            r, schedule, label, 1.0, units.theta, units.q, system.coordinates, names, units.u)))
        figs.append((f"fig8_frames_{label}", lambda r=r, label=label, k=k: P.figure_frames(
            r, schedule, system, label, color=run_color(k))))
    figs += [("energy", lambda: P.figure_energy(runs, schedule, system)),
             ("tip_error", lambda: P.figure_tip_error(runs, schedule, system))]
    print(f"samples per run (output grid): {[len(r.t) for _, r in runs]}")
    print(f"{'figure (CPU s)':28s} {'build':>7s} {'png':>7s} {'pdf':>7s} {'lines':>6s} {'max pts':>8s} {'sum pts':>8s}")
    totals = [0.0, 0.0, 0.0]
    for name, build in figs:
        t0 = time.process_time()
        fig = build()
        t1 = time.process_time()
        png_bytes(fig)
        t2 = time.process_time()
        with style():
            fig.savefig(io.BytesIO(), format="pdf", metadata=PDF_METADATA)
        t3 = time.process_time()
        pts = [len(line.get_xdata()) for ax in fig.axes for line in ax.get_lines()]
        print(f"{name:28s} {t1 - t0:7.3f} {t2 - t1:7.3f} {t3 - t2:7.3f} {len(pts):6d} {max(pts, default=0):8d} "
              f"{sum(pts):8d}")
        totals = [a + b for a, b in zip(totals, (t1 - t0, t2 - t1, t3 - t2))]
    print(f"{'total (CPU s)':28s} {totals[0]:7.3f} {totals[1]:7.3f} {totals[2]:7.3f}")


def dense_lines(folder: Path, factor: int = 50) -> None:
    """Figs. 6, energy and tip error of the runs interpolated onto a ``factor``× finer grid (as with
    ``output_dt`` / factor or ``factor``× longer windows), CPU s with and without the pixel-column decimation."""
    import dataclasses

    import numpy as np

    from collocate.report import plots as P
    from collocate.report.style import DPI, PDF_METADATA, PNG_METADATA, input_names, style
    from collocate.stages.gains import schedule_and_gains
    from collocate.stages.simulate import sim_results
    from collocate.stages.views import system_of

    _, inputs = load(folder)
    system = system_of(inputs["synthesize"])
    schedule = schedule_and_gains(inputs["gains"])[0]
    fine = []
    for label, r in sim_results(inputs["simulate"]):
        t = np.linspace(r.t[0], r.t[-1], factor * (r.t.size - 1) + 1)
        lerp = lambda a: np.stack([np.interp(t, r.t, c) for c in np.asarray(a, dtype=float).reshape(r.t.size, -1).T], 1)
        fields = {"t": t, "u": lerp(r.u), "energy": lerp(r.energy)[:, 0], "tip": lerp(r.tip), "q": lerp(r.q),
                  "target_index": np.interp(t, r.t, r.target_index).round().astype(int),
                  "lyapunov": None if r.lyapunov is None else lerp(r.lyapunov)[:, 0]}
        fine.append((label, dataclasses.replace(r, **fields)))
    names = input_names(system, system.m)

    def cpu() -> float:
        t0 = time.process_time()
        for fig in (P.figure_inputs(fine, names), P.figure_energy(fine, schedule, system),
                    P.figure_tip_error(fine, schedule, system)):
            with style():
                fig.savefig(io.BytesIO(), dpi=DPI, format="png", metadata=PNG_METADATA)
                fig.savefig(io.BytesIO(), format="pdf", metadata=PDF_METADATA)
        return time.process_time() - t0

    decimated = cpu()
    kept = P.decimate
    P.decimate = lambda x, y, columns: (x, y)  # the lines as they are, for comparison only
    try:
        full = cpu()
    finally:
        P.decimate = kept
    print(f"dense lines ({fine[0][1].t.size} samples per run): Fig. 6 + energy + tip error {decimated:.2f} s CPU "
          f"decimated vs {full:.2f} s drawn whole (× {decimated / full:.2f})")


def animation_frames(folder: Path) -> None:
    """CPU seconds per frame of the default animation (frames only, no encoding), drawn by this process alone
    and by two (this one's CPU: the other draws the other half)."""
    from collocate.report.animation import AnimationSettings, render_frames
    from collocate.stages.gains import schedule_and_gains
    from collocate.stages.simulate import sim_results
    from collocate.stages.views import system_of

    _, inputs = load(folder)
    system = system_of(inputs["synthesize"])
    schedule = schedule_and_gains(inputs["gains"])[0]
    runs = sim_results(inputs["simulate"])
    settings = AnimationSettings(enabled=True)
    for workers in (1, 2):
        t0, w0 = time.process_time(), time.perf_counter()
        frames = render_frames(runs, schedule, system, settings, workers)
        cpu, wall = time.process_time() - t0, time.perf_counter() - w0
        print(f"animation, {workers} process(es): {len(frames)} frames {frames[0].shape[1]}×{frames[0].shape[0]} px, "
              f"this process {cpu:.2f} s CPU ({cpu / len(frames):.3f} s per frame), {wall:.2f} s wall")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--folder", type=Path, default=None, help="run folder to reuse (created if needed)")
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--baseline", default=None, help="git revision to compare with (e.g. 679c2a6)")
    ap.add_argument("--animation", action="store_true", help="also time the animation's frames")
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        folder = (args.folder or Path(tmp) / "run").resolve()
        prepare(folder)
        per_figure(folder)
        dense_lines(folder)
        base = export(args.baseline, Path(tmp) / "base") if args.baseline else None
        # plot.workers takes a positive integer or "auto" (core.parallel.parse_workers refuses the string "2")
        variants: list[tuple[str, Path | None, int | str]] = [("workers=1", None, 1), ("workers=2", None, 2),
                                                               ("workers=auto", None, "auto")]
        if base is not None:
            variants[:0] = [(f"{args.baseline} (before)", base, 1), (f"{args.baseline} (before), auto", base, "auto")]
        samples: dict[str, list[dict[str, float]]] = {name: [] for name, _, _ in variants}
        for _ in range(args.repeats):  # interleaved: each variant sees the same load
            for name, src, workers in variants:
                samples[name].append(_measure_in(src, folder, workers))
        print(f"plot stage (plot.run, warm), medians of {args.repeats}:")
        first = variants[0][0]
        ref = {k: statistics.median(s[k] for s in samples[first]) for k in ("wall", "cpu")}
        for name, _, _ in variants:
            med = {k: statistics.median(s[k] for s in samples[name]) for k in ("wall", "cpu", "main_cpu", "workers_cpu")}
            busiest = max(med["main_cpu"], med["workers_cpu"])
            print(f"  {name:24s} wall {med['wall']:6.3f} s  CPU {med['cpu']:6.3f} s (this process {med['main_cpu']:.3f}, "
                  f"workers {med['workers_cpu']:.3f}: ≈ {busiest:.2f} s wall on idle cores)  "
                  f"× {med['wall'] / ref['wall']:.2f} wall, × {med['cpu'] / ref['cpu']:.2f} CPU, "
                  f"× {busiest / ref['cpu']:.2f} idle-core wall of {first}; target ≤ 0.6 s wall on 2 idle cores")
        if args.animation:
            animation_frames(folder)


if __name__ == "__main__":
    main()

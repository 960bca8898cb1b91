"""Benchmark of the plot stage on the Section VII run (issue 12): per figure and the whole stage, before/after.

Usage: ``python benchmarks/bench_plot.py [--folder DIR] [--repeats 5] [--baseline REV] [--animation]``

The upstream artifacts (model → simulate of the default ``collocate run``: the soft arm, P-satI-D (24) and
PD+ (25), 6 s) are computed once into ``--folder`` (default a temporary folder) by ``collocate plot``; then

- per figure: CPU seconds to build it, to write its PDF with matplotlib's ``savefig`` (before) and with
  ``collocate.report.vector`` (now; the bytes compared), to draw its 300-dpi Agg raster and to encode the PNG,
  and the points of its lines (the simulate output grid is ``simulation.solver.output_dt``);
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


def per_figure(folder: Path, repeats: int = 3) -> None:
    """CPU seconds of each figure of the stage, medians of ``repeats``: its build, its PDF written by
    matplotlib's ``savefig`` (before) and by :func:`collocate.report.vector.pdf_bytes` (now: the same bytes,
    checked), its 300-dpi Agg draw and its PNG encoding (:func:`collocate.report.style.encode_png`), in the
    order the stage does them (PDF first); and the points of its lines (the longest and the total)."""
    import numpy as np

    from collocate.report import plots as P
    from collocate.report.render import warm_up
    from collocate.report.style import DPI, PDF_METADATA, encode_png, style
    from collocate.report.units import config_units
    from collocate.report.vector import pdf_bytes
    from collocate.stages.gains import schedule_and_gains
    from collocate.stages.simulate import sim_results
    from collocate.stages.views import system_of

    config, inputs = load(folder)
    system = system_of(inputs["synthesize"])
    schedule = schedule_and_gains(inputs["gains"])[0]
    runs = sim_results(inputs["simulate"])
    units = config_units(config, system.coordinates, system.m)
    jobs = [job for job, _ in P.figure_jobs(runs, schedule, system, theta_unit=units.theta, q_unit=units.q,
                                            u_unit=units.u)]
    warm_up()  # as the stage does before its workers fork: fonts and backends loaded
    print(f"samples per run (output grid): {[len(r.t) for _, r in runs]}")
    cols = ("build", "pdf before", "pdf now", "agg draw", "png enc")
    times: dict[str, list[tuple[float, ...]]] = {job.stem: [] for job in jobs}
    points: dict[str, list[int]] = {}
    same = True

    def timed(f: Any) -> tuple[Any, float]:
        t0 = time.process_time()
        out = f()
        return out, time.process_time() - t0

    def pdf_stock(fig: Any) -> bytes:
        out = io.BytesIO()
        fig.savefig(out, format="pdf", metadata=PDF_METADATA)
        return out.getvalue()

    def agg(fig: Any) -> Any:
        raw = io.BytesIO()
        fig.savefig(raw, dpi=DPI, format="rgba")
        w, h = int(fig.get_figwidth() * DPI), int(fig.get_figheight() * DPI)
        return np.frombuffer(raw.getbuffer(), dtype=np.uint8).reshape(h, w, 4)

    for _ in range(repeats):  # interleaved: every figure once per repeat
        for job in jobs:
            # each PDF is the first draw of its own build of the figure, as in the stage (a figure's second
            # draw is cheaper: text and ticks it has laid out once)
            fig = job.build()
            if fig is None:
                continue
            with style():
                stock, t_stock = timed(lambda: pdf_stock(fig))
            fig, t_build = timed(job.build)
            with style():
                ours, t_ours = timed(lambda: pdf_bytes(fig, PDF_METADATA))
                rgba, t_agg = timed(lambda: agg(fig))
            _, t_png = timed(lambda: encode_png(rgba))
            same = same and ours == stock
            times[job.stem].append((t_build, t_stock, t_ours, t_agg, t_png))
            points[job.stem] = [len(line.get_xdata()) for ax in fig.axes for line in ax.get_lines()]
    print(f"per figure, CPU s, medians of {repeats}:")
    print(f"{'figure':28s} " + " ".join(f"{c:>10s}" for c in cols) + f" {'pdf ×':>6s} {'lines':>6s} {'max pts':>8s}")
    totals = np.zeros(len(cols))
    for stem, rows in times.items():
        if not rows:
            continue
        med = np.median(np.array(rows), axis=0)
        totals += med
        pts = points[stem]
        print(f"{stem:28s} " + " ".join(f"{x:10.3f}" for x in med) + f" {med[2] / med[1]:6.2f} {len(pts):6d} "
              f"{max(pts, default=0):8d}")
    print(f"{'total':28s} " + " ".join(f"{x:10.3f}" for x in totals) + f" {totals[2] / totals[1]:6.2f}")
    before, now = totals[0] + totals[1] + totals[3] + totals[4], totals[0] + totals[2] + totals[3] + totals[4]
    print(f"a figure's CPU (build + PDF + Agg + PNG), all figures: before {before:.3f} s, now {now:.3f} s "
          f"(× {now / before:.2f}); PDFs byte-identical to savefig's: {same}")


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
        per_figure(folder, max(1, min(args.repeats, 5)))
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

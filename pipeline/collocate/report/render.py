"""Figures rendered to their files' bytes, in this process or shared with forked worker processes.

Saving a figure (a 300-dpi PNG and a vector PDF: :func:`collocate.report.style.figure_bytes`) draws it
twice and costs most of the plot stage; the figures are independent, so ``workers`` processes render
them side by side: this process and ``workers − 1`` forked ones (:func:`collocate.core.parallel.run_shares`:
they share the parent's imported modules and its data, die with it, and return only bytes). Each
figure is built and saved by one process from the same inputs, with the same code and style, so its
bytes are those of a serial rendering (tested). Jobs are shared before any starts, longest first onto
the least loaded process (their ``cost`` is a relative estimate). Where fork is unavailable, or with one
worker, everything is rendered here.

Before the workers fork, this process draws a tiny figure with a mathtext label to a PDF and to Agg
(:func:`warm_up`): what any first figure loads (the PDF backend and fontTools, DejaVu Sans and its glyphs,
mathtext's parser) is then loaded once and inherited by every worker instead of being loaded again in each.
"""

from __future__ import annotations

import io
from dataclasses import dataclass
from typing import Any, Callable, Sequence

from matplotlib.figure import Figure

from collocate.core.parallel import resolve_workers, run_shares
from collocate.report.style import DPI, PDF_METADATA, figure_bytes, style
# imported here, before any fork (with matplotlib's PDF backend under it): the workers share these modules
# instead of each importing them on its first PDF
from collocate.report.vector import pdf_bytes


@dataclass(frozen=True)
class FigureJob:
    """One figure to render: its file stem, how to build it (None: skipped) and its relative cost."""

    stem: str
    build: Callable[[], Figure | None]
    cost: float = 1.0


#: The files of one job, ``{stem.png: bytes, stem.pdf: bytes}``; None when its figure was skipped.
Files = dict[str, bytes] | None


def shares(jobs: Sequence[FigureJob], workers: int) -> list[list[int]]:
    """Job indices per process: longest first onto the least loaded (each share in the jobs' order)."""
    load = [0.0] * workers
    out: list[list[int]] = [[] for _ in range(workers)]
    for i in sorted(range(len(jobs)), key=lambda i: -jobs[i].cost):
        w = min(range(workers), key=lambda w: (load[w], w))
        out[w].append(i)
        load[w] += jobs[i].cost
    return [sorted(s) for s in out]


def render_job(job: FigureJob) -> Files:
    """Build and save one job's figure (its PNG and PDF bytes), None when the figure is skipped."""
    fig = job.build()
    if fig is None:
        return None
    png, pdf = figure_bytes(fig)
    return {f"{job.stem}.png": png, f"{job.stem}.pdf": pdf}


def warm_up() -> None:
    """Draw a tiny figure with an 8-pt mathtext label (:data:`collocate.report.style.STYLE`) to PDF and to a
    ``DPI`` Agg buffer, discarding both: loads the fonts, glyph caches and mathtext parser that every figure
    needs into this process (inherited by workers forked after it; no figure's bytes depend on it, tested)."""
    with style():
        fig = Figure(figsize=(0.5, 0.5))
        fig.text(0.1, 0.5, r"$\theta_a$ 0.1")
        pdf_bytes(fig, PDF_METADATA)
        fig.savefig(io.BytesIO(), format="rgba", dpi=DPI)


def render_figures(jobs: Sequence[FigureJob], workers: int = 1, done: Callable[[], Any] | None = None) -> list[Files]:
    """Every job's files, in the jobs' order, rendered by ``workers`` processes (:func:`collocate.core.parallel.resolve_workers`;
    this one and forked ones: :func:`collocate.core.parallel.run_shares`).

    ``done`` is called once per finished job (a progress bar's update; a share's jobs tick when the share is
    back). A worker's failure is raised here as a RuntimeError naming it.
    """
    tick = done or (lambda: None)
    parts = [part for part in shares(jobs, resolve_workers(workers, len(jobs))) if part]
    if len(parts) > 1:
        warm_up()
    results: list[Files] = [None] * len(jobs)
    for part, rendered in zip(parts, run_shares(lambda part: [render_job(jobs[i]) for i in part], parts)):
        for i, files in zip(part, rendered):
            results[i] = files
            tick()
    return results


__all__ = ["FigureJob", "Files", "render_figures", "render_job", "shares"]

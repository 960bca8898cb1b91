"""Figures of closed-loop runs (paper Figs. 6–8, energy / Lyapunov function) and of sweeps.

All figures are :class:`matplotlib.figure.Figure` objects (no pyplot: nothing registered in pyplot's
global figure manager, nothing to leak between runs) drawn inside an ``rc_context`` with 8-pt fonts, sized
for print: 3.5 in wide (one column) or 7 in (two columns). :func:`save_figure` writes PNG (200 dpi, Agg)
and PDF with the time-dependent metadata removed (PNG ``Software``, PDF ``CreationDate``), so reruns give
byte-identical files (tested).

File names written by :func:`plot_runs` in ``out_dir`` (each as ``.png`` and ``.pdf``):

- ``fig6_inputs``: inputs u(t) of every run, one panel per run (Fig. 6);
- ``fig7_coordinates_<label>``: per run, θ_a (targets dashed) and q (equilibrium q_d dashed) in each target
  window's first ``window_length`` seconds (Fig. 7, the paper uses 1-s sub-intervals after each step);
- ``fig8_frames_<label>``: per run, 3-D backbone frames per window, initial and final frame highlighted, the
  target tip as a star (Fig. 8; only for systems with ``extras["backbone"]``, else skipped with a note);
- ``energy``: H(t) of every run and, for runs whose controller has a Lyapunov function (PD+ (23)), V(t);
- ``tip_error``: the Cartesian tip error of every run on a log axis against both references (the equilibrium
  with θ_ad solid, the requested q_d dashed), target steps marked (only for systems with a
  ``tip_pose``, else skipped with a note).

``<label>`` is the run label with characters other than letters, digits, ``-`` and ``_`` replaced by ``_``.
"""

from __future__ import annotations

import re
from pathlib import Path
from typing import Any, Iterator, Mapping, Sequence

import matplotlib
import numpy as np
from matplotlib.figure import Figure

from collocate.control.contract import Schedule
from collocate.sim.metrics import tip_errors
from collocate.core.progress import progress_bar
from collocate.core.system import System

Array = np.ndarray
#: A unit for every coordinate of a group (one string), or one per coordinate (:mod:`collocate.report.units`).
UnitSpec = str | Sequence[str]

#: rcParams used for every figure (8-pt text: legible at column width).
STYLE: dict[str, Any] = {
    "font.size": 8, "axes.titlesize": 8, "axes.labelsize": 8, "xtick.labelsize": 8, "ytick.labelsize": 8,
    "legend.fontsize": 8, "figure.titlesize": 8, "lines.linewidth": 1.0, "axes.grid": True, "grid.alpha": 0.3,
    "grid.linewidth": 0.5, "legend.frameon": False, "savefig.bbox": "standard", "svg.hashsalt": "collocate",
}
DPI = 200
COLUMN_WIDTH = 3.5
PAGE_WIDTH = 7.0
PNG_METADATA = {"Software": None}
PDF_METADATA = {"CreationDate": None, "ModDate": None}


def _style() -> Any:
    return matplotlib.rc_context(STYLE)


def _safe(label: str) -> str:
    return re.sub(r"[^A-Za-z0-9_-]", "_", label)


def save_figure(fig: Figure, stem: str | Path, dpi: int = DPI) -> tuple[Path, Path]:
    """Write ``stem.png`` (``dpi``) and ``stem.pdf`` without timestamps; returns both paths."""
    stem = Path(stem)
    stem.parent.mkdir(parents=True, exist_ok=True)
    png, pdf = stem.with_suffix(".png"), stem.with_suffix(".pdf")
    with _style():
        fig.savefig(png, dpi=dpi, format="png", metadata=PNG_METADATA)
        fig.savefig(pdf, format="pdf", metadata=PDF_METADATA)
    return png, pdf


def _colors(k: int) -> list[Any]:
    import matplotlib.cm as cm

    if k <= 10:
        return [cm.tab10(i) for i in range(k)]
    return [cm.viridis(x) for x in np.linspace(0.0, 0.95, k)]


def _windows(schedule: Schedule, t_end: float, window_length: float | None) -> Iterator[tuple[int, float, float]]:
    """(target index, start, end) of each target's window; a schedule without targets (an open loop on its own
    inputs) is one window over the whole run, index −1 (no step to zoom in after)."""
    if not schedule.targets:
        yield -1, 0.0, t_end
        return
    starts = [float(tg.t_start) for tg in schedule.targets]
    for i, t0 in enumerate(starts):
        t1 = starts[i + 1] if i + 1 < len(starts) else t_end
        if window_length is not None:
            t1 = min(t1, t0 + window_length)
        if t1 > t0:
            yield i, t0, t1


def _per_line(units: UnitSpec, k: int) -> tuple[str, ...]:
    """``units`` as one string per line (a single string applies to all k)."""
    return (units,) * k if isinstance(units, str) else tuple(str(u) for u in units)


def _axis_label(symbol: str, units: tuple[str, ...]) -> str:
    """``symbol (unit)`` when the group has one unit; with mixed units each line's legend entry names its
    own, so the axis says so."""
    distinct = set(units)
    return f"{symbol} ({units[0]})" if len(distinct) == 1 else f"{symbol} (see legend)"


def _line_labels(names: Sequence[str], units: tuple[str, ...]) -> list[str]:
    """Legend entries: the names alone when the units agree (the axis carries the unit), else ``name (unit)``."""
    if len(set(units)) <= 1:
        return list(names)
    return [f"{name} ({unit})" for name, unit in zip(names, units)]


def _window_title(i: int, t0: float, t1: float) -> str:
    """``target i: t0–t1 s``, or ``no targets: ...`` for the one window of a run without them."""
    return f"target {i + 1}: {t0:g}–{t1:g} s" if i >= 0 else f"no targets: {t0:g}–{t1:g} s"


# --------------------------------------------------------------------------------------------------
# Fig. 6: inputs
# --------------------------------------------------------------------------------------------------


def figure_inputs(runs: Sequence[tuple[str, Any]], input_names: Sequence[str] | None = None,
                  u_unit: UnitSpec = "N") -> Figure:
    """Fig. 6: u(t) of each run (one panel per run, shared time axis), 7 in wide.

    Parameters
    ----------
    runs : sequence of (label, SimResult)
    input_names : names of the m inputs (default u_1 … u_m)
    u_unit : unit of the inputs for the axis label, or one per input (mixed units go into the legend)
    """
    with _style():
        k = len(runs)
        fig = Figure(figsize=(PAGE_WIDTH, 1.2 + 1.5 * k))
        axes = fig.subplots(k, 1, sharex=True, squeeze=False)[:, 0]
        for ax, (label, r) in zip(axes, runs):
            m = r.u.shape[1]
            units = _per_line(u_unit, m)
            names = _line_labels(list(input_names) if input_names is not None
                                 else [f"$u_{{{j + 1}}}$" for j in range(m)], units)
            for j, c in enumerate(_colors(m)):
                ax.plot(r.t, r.u[:, j], color=c, label=names[j])
            for ts in r.target_times[1:]:
                ax.axvline(ts, color="0.5", lw=0.6, ls=":")
            ax.set_ylabel(_axis_label("$u$", units))
            ax.set_title(label)
        axes[-1].set_xlabel("time (s)")
        axes[0].legend(loc="lower left", bbox_to_anchor=(0.0, 1.12), ncol=min(8, runs[0][1].u.shape[1]),
                       handlelength=1.5, columnspacing=1.0)
        fig.subplots_adjust(left=0.09, right=0.98, bottom=0.5 / (1.2 + 1.5 * k), top=1 - 0.75 / (1.2 + 1.5 * k),
                            hspace=0.45)
    return fig


# --------------------------------------------------------------------------------------------------
# Fig. 7: actuation coordinates and configuration per window
# --------------------------------------------------------------------------------------------------


def figure_coordinates(result: Any, schedule: Schedule, label: str = "", window_length: float | None = 1.0,
                       theta_unit: UnitSpec = "m", q_unit: UnitSpec = "model units",
                       q_names: Sequence[str] | None = None) -> Figure:
    """Fig. 7: θ_a (targets θ_ad dashed) and q (equilibrium q_d dashed) in each target window, 7 in wide.

    Columns are target windows [t_i, t_i + window_length] (the whole window if None); rows θ_a and q.
    ``theta_unit`` / ``q_unit``: one unit per row, or one per coordinate; mixed units label each line in a
    legend (names ``q_names``, default q_1 … q_n) and the axis says so.
    """
    with _style():
        wins = list(_windows(schedule, float(result.t[-1]), window_length))
        T = max(1, len(wins))
        fig = Figure(figsize=(PAGE_WIDTH, 4.2))
        axes = fig.subplots(2, T, squeeze=False)
        m, n = result.theta_a.shape[1], result.q.shape[1]
        cm_, cq = _colors(m), _colors(n)
        th_units, q_units = _per_line(theta_unit, m), _per_line(q_unit, n)
        mixed = {0: len(set(th_units)) > 1, 1: len(set(q_units)) > 1}
        th_names = _line_labels([rf"$\theta_{{a,{j + 1}}}$" for j in range(m)], th_units)
        q_labels = _line_labels(list(q_names) if q_names is not None else [f"$q_{{{j + 1}}}$" for j in range(n)],
                                q_units)
        for c, (i, t0, t1) in enumerate(wins):
            sel = (result.t >= t0 - 1e-12) & (result.t <= t1 + 1e-12)
            tt = result.t[sel]
            tg = schedule.targets[i] if i >= 0 else None
            ax = axes[0, c]
            for j in range(m):
                ax.plot(tt, result.theta_a[sel, j], color=cm_[j], label=th_names[j] if mixed[0] else None)
                if tg is not None:
                    ax.axhline(float(np.asarray(tg.theta_ad)[j]), color=cm_[j], ls="--", lw=0.8)
            ax.set_title(_window_title(i, t0, t1))
            ax = axes[1, c]
            for j in range(n):
                ax.plot(tt, result.q[sel, j], color=cq[j], label=q_labels[j] if mixed[1] else None)
                if tg is not None:
                    ax.axhline(float(np.asarray(tg.q_d)[j]), color=cq[j], ls="--", lw=0.6)
            for a in axes[:, c]:
                a.set_xlim(t0, t1)
            axes[1, c].set_xlabel("time (s)")
        axes[0, 0].set_ylabel(_axis_label(r"$\theta_a$", th_units))
        axes[1, 0].set_ylabel(_axis_label("$q$", q_units))
        for row, is_mixed in mixed.items():
            if is_mixed:
                axes[row, 0].legend(loc="best", handlelength=1.2)
        if label:
            fig.suptitle(label)
        fig.subplots_adjust(left=0.1, right=0.98, bottom=0.11, top=0.88 if label else 0.93, wspace=0.3, hspace=0.3)
    return fig


# --------------------------------------------------------------------------------------------------
# Fig. 8: 3-D frames
# --------------------------------------------------------------------------------------------------


def figure_frames(result: Any, schedule: Schedule, system: System, label: str = "", frames: int = 6,
                  window_length: float | None = None) -> Figure | None:
    """Fig. 8: backbone shapes ``system.extras["backbone"](q) -> (k, 3)`` (m) at ``frames`` equally spaced
    samples of each target window; the first frame blue, the last red, the others grey; the target tip
    (``tip_pose(q_d)``) as a star. None when the system has no backbone."""
    extras = system.extras or {}
    backbone = extras.get("backbone")
    if backbone is None:
        return None
    tip_pose = system.tip_pose
    with _style():
        wins = list(_windows(schedule, float(result.t[-1]), window_length))
        T = max(1, len(wins))
        fig = Figure(figsize=(PAGE_WIDTH, 2.9))
        shapes_all = []
        axes = [fig.add_subplot(1, T, c + 1, projection="3d") for c in range(T)]
        for ax, (i, t0, t1) in zip(axes, wins):
            idx = np.nonzero((result.t >= t0 - 1e-12) & (result.t <= t1 + 1e-12))[0]
            pick = np.unique(np.round(np.linspace(0, idx.size - 1, max(2, frames))).astype(int))
            for p_i, p in enumerate(pick):
                B = np.asarray(backbone(result.q[idx[p]]), dtype=float)
                shapes_all.append(B)
                first, last = p_i == 0, p_i == pick.size - 1
                color = "tab:blue" if first else ("tab:red" if last else "0.6")
                ax.plot(B[:, 0], B[:, 1], B[:, 2], color=color, lw=1.4 if (first or last) else 0.7,
                        label=("initial" if first else "final") if (first or last) else None)
            if tip_pose is not None and i >= 0:
                p_d = np.asarray(tip_pose(np.asarray(schedule.targets[i].q_d, dtype=float)), dtype=float)[:3, 3]
                ax.scatter([p_d[0]], [p_d[1]], [p_d[2]], marker="*", s=40, color="k", label="target tip", depthshade=False)
            ax.set_title(_window_title(i, t0, t1))
            ax.set_xlabel("x (m)", labelpad=-6)
            ax.set_ylabel("y (m)", labelpad=-6)
            ax.set_zlabel("z (m)", labelpad=-6)
            ax.tick_params(pad=-2)
        if shapes_all:
            P = np.vstack(shapes_all)
            lo, hi = P.min(axis=0), P.max(axis=0)
            mid, half = 0.5 * (lo + hi), 0.5 * float(np.max(hi - lo)) * 1.05 + 1e-9
            for ax in axes:
                ax.set_xlim(mid[0] - half, mid[0] + half)
                ax.set_ylim(mid[1] - half, mid[1] + half)
                ax.set_zlim(mid[2] - half, mid[2] + half)
                ax.set_box_aspect((1, 1, 1))
        axes[0].legend(loc="upper left", bbox_to_anchor=(0.0, 1.25), ncol=3, handlelength=1.2)
        if label:
            fig.suptitle(label, x=0.98, ha="right")
        fig.subplots_adjust(left=0.0, right=0.95, bottom=0.05, top=0.85, wspace=0.2)
    return fig


# --------------------------------------------------------------------------------------------------
# Energy and Lyapunov function
# --------------------------------------------------------------------------------------------------


def figure_energy(runs: Sequence[tuple[str, Any]]) -> Figure:
    """H(t) of every run; a second panel with V(t) for runs that have a Lyapunov function; 3.5 in wide."""
    with _style():
        with_v = [(lb, r) for lb, r in runs if r.lyapunov is not None]
        rows = 2 if with_v else 1
        fig = Figure(figsize=(COLUMN_WIDTH, 1.1 + 1.5 * rows))
        axes = fig.subplots(rows, 1, sharex=True, squeeze=False)[:, 0]
        cols = _colors(len(runs))
        for (lb, r), c in zip(runs, cols):
            axes[0].plot(r.t, r.energy, color=c, label=lb)
        axes[0].set_ylabel("$H$ (J)")
        axes[0].legend(loc="best")
        if with_v:
            for (lb, r), c in zip(runs, cols):
                if r.lyapunov is not None:
                    axes[1].plot(r.t, r.lyapunov, color=c, label=lb)
            axes[1].set_ylabel("$V$ (J)")
        axes[-1].set_xlabel("time (s)")
        fig.subplots_adjust(left=0.2, right=0.97, bottom=0.4 / (1.1 + 1.5 * rows), top=1 - 0.2 / (1.1 + 1.5 * rows),
                            hspace=0.15)
    return fig


# --------------------------------------------------------------------------------------------------
# Tip error
# --------------------------------------------------------------------------------------------------


def figure_tip_error(runs: Sequence[tuple[str, Any]], schedule: Schedule, system: System) -> Figure | None:
    """‖p_tip(t) − p_ref‖ (m) of every run on a log axis, 7 in wide: one colour per run, solid against the tip
    of the target's equilibrium (the one with θ_ad), dashed against the tip of the requested q_d (when the
    steps requested configurations); dotted vertical lines at the target steps. None without tips."""
    errs = [(label, r, tip_errors(r, schedule, system)) for label, r in runs]
    errs = [(label, r, e) for label, r, e in errs if e is not None]
    if not errs:
        return None
    styles = {"equilibrium": ("-", r"eq($\theta_{ad}$)"), "requested": ("--", "$q_d$")}
    with _style():
        fig = Figure(figsize=(PAGE_WIDTH, 2.8))
        ax = fig.subplots()
        for (label, r, e), c in zip(errs, _colors(len(errs))):
            for ref, (ls, name) in styles.items():
                v = e[ref]
                if not np.any(np.isfinite(v)):
                    continue
                # a zero error cannot be drawn on the log axis: masked rather than clipped
                ax.plot(r.t, np.where(v > 0, v, np.nan), color=c, ls=ls, label=f"{label} vs {name}")
        for ts in np.asarray(errs[0][1].target_times)[1:]:
            ax.axvline(float(ts), color="0.5", lw=0.6, ls=":")
        ax.set_yscale("log")
        ax.set_xlim(float(errs[0][1].t[0]), max(float(r.t[-1]) for _, r, _ in errs))
        ax.set_xlabel("time (s)")
        ax.set_ylabel("tip error (m)")
        ax.legend(loc="upper right", ncol=2)
        fig.subplots_adjust(left=0.09, right=0.98, bottom=0.15, top=0.96)
    return fig


# --------------------------------------------------------------------------------------------------
# Sweeps
# --------------------------------------------------------------------------------------------------


def figure_sweep(rows: Sequence[Mapping[str, Any]], x: str, y: str, group: str = "controller",
                 xlabel: str | None = None, ylabel: str | None = None, logx: bool = False,
                 logy: bool = True) -> Figure:
    """A metric ``y`` against a parameter ``x``, one line per value of ``group`` (e.g. the controller);
    rows whose x or y is missing, None or non-finite are skipped; 3.5 in wide."""
    groups: dict[str, list[tuple[float, float]]] = {}
    for row in rows:
        xv, yv = row.get(x), row.get(y)
        try:
            xf, yf = float(xv), float(yv)  # type: ignore[arg-type]
        except (TypeError, ValueError):
            continue
        if np.isfinite(xf) and np.isfinite(yf) and not (logy and yf <= 0) and not (logx and xf <= 0):
            groups.setdefault(str(row.get(group, "")), []).append((xf, yf))
    with _style():
        fig = Figure(figsize=(COLUMN_WIDTH, 2.6))
        ax = fig.subplots()
        for (g, pts), c in zip(sorted(groups.items()), _colors(max(1, len(groups)))):
            pts.sort()
            ax.plot([p[0] for p in pts], [p[1] for p in pts], marker="o", ms=3, color=c, label=g)
        ax.set_xlabel(xlabel or x)
        ax.set_ylabel(ylabel or y)
        if logx:
            ax.set_xscale("log")
        if logy:
            ax.set_yscale("log")
        if groups:
            ax.legend(loc="best")
        fig.subplots_adjust(left=0.2, right=0.97, bottom=0.17, top=0.96)
    return fig


# --------------------------------------------------------------------------------------------------
# All figures of a set of runs
# --------------------------------------------------------------------------------------------------


def plot_runs(runs: Sequence[tuple[str, Any]], schedule: Schedule, system: System, out_dir: str | Path, *,
              window_length: float | None = 1.0, theta_unit: UnitSpec = "m", q_unit: UnitSpec = "model units",
              u_unit: UnitSpec = "N", progress: bool | None = False) -> dict[str, Any]:
    """Write every figure of the module docstring for ``runs`` (label, SimResult) into ``out_dir``.

    Units are one string per group or one per coordinate (:class:`collocate.report.units.Units`).
    ``progress``: a tqdm bar over the figures (None: only on a terminal, False: never).

    Returns
    -------
    dict
        ``{"files": [paths...], "notes": [str...]}`` (a note per skipped figure).
    """
    out = Path(out_dir)
    files: list[Path] = []
    notes: list[str] = []
    bar = progress_bar(progress, 3 + 2 * len(runs), "plot", unit="fig")

    def save(fig: Figure | None, name: str) -> None:
        if fig is not None:
            files.extend(save_figure(fig, out / name))
        bar.update()

    with bar:
        save(figure_inputs(runs, u_unit=u_unit), "fig6_inputs")
        for label, r in runs:
            save(figure_coordinates(r, schedule, label, window_length, theta_unit, q_unit, system.coordinates),
                 f"fig7_coordinates_{_safe(label)}")
            fig8 = figure_frames(r, schedule, system, label)
            if fig8 is None:
                notes.append(f"fig8 skipped for {label!r}: system {system.name!r} has no backbone curve to draw "
                             "(Fig. 8 shows the robot's shape, e.g. a soft rod's centre line)")
            save(fig8, f"fig8_frames_{_safe(label)}")
        save(figure_energy(runs), "energy")
        tip = figure_tip_error(runs, schedule, system)
        if tip is None:
            why = "has no tip_pose" if system.tip_pose is None else "runs without targets (open loop on its own inputs)"
            notes.append(f"tip_error skipped: system {system.name!r} {why}")
        save(tip, "tip_error")
    return {"files": files, "notes": notes}


__all__ = ["COLUMN_WIDTH", "DPI", "PAGE_WIDTH", "STYLE", "figure_coordinates", "figure_energy", "figure_frames",
           "figure_inputs", "figure_sweep", "figure_tip_error", "plot_runs", "save_figure"]

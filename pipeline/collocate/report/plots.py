"""Figures of closed-loop runs (paper Figs. 6–8, energy / Lyapunov function) and of sweeps.

All figures are :class:`matplotlib.figure.Figure` objects (no pyplot: nothing registered in pyplot's
global figure manager, nothing to leak between runs) drawn inside :func:`collocate.report.style.style`
(8-pt DejaVu Sans), sized for print: 3.5 in wide (one column) or 7 in (two columns).
:func:`save_figure` writes a 300-dpi PNG and a vector PDF with the time-dependent metadata removed, so
reruns give byte-identical files (tested). Colours: :mod:`collocate.report.style` (colour-blind safe; one
colour per actuator in Figs. 6 and 7 and the animation, one per controller elsewhere); runs are titled by
their law ("P-satI-D (24) in y", "PD+ (25) in q").

File names written by :func:`plot_runs` in ``out_dir`` (each as ``.png`` and ``.pdf``):

- ``fig6_inputs``: inputs u(t) of every run, one row per run, the actuators named by the model; beside each,
  the steady-state input of every target window (mean over its last 10 %), which the step spikes hide (Fig. 6);
- ``fig7_coordinates_<label>``: per run, θ_a (targets dashed) and q (equilibrium q_d dashed), one row per
  group of coordinates of one unit (a soft arm's tendon-derived and Legendre columns), in each target
  window's first ``window_length`` seconds (Fig. 7, the paper uses 1-s sub-intervals after each step);
- ``fig8_frames_<label>``: per run, 3-D frames per window (:mod:`collocate.report.scene`: the rod as a tapered
  tube with its tendons, or the links of a rigid system), base frame, target tip as a star, the final tip
  error written per window (Fig. 8; only for systems with a backbone curve to draw, else skipped with a note);
- ``energy``: H(t) of every run and, for runs whose controller has a Lyapunov function (PD+ (23)),
  V(t) − V(eq), V(eq) = U(q_d) of the active target (V's value at the target's equilibrium);
- ``tip_error``: the Cartesian tip error of every run on a log axis against both references (the equilibrium
  with θ_ad solid, the requested q_d dashed), target steps marked (only for systems with a
  ``tip_pose`` and runs with targets, else skipped with a note).

A run without targets (an open loop on its own inputs, an empty :class:`Schedule`) has one window over the
whole run ("no targets: t0–t1 s"), no target lines and no tip error. Units (``theta_unit``, ``q_unit``,
``u_unit``) are one string per group or one per coordinate (:mod:`collocate.report.units`): lines of mixed
units share a group's axis ("(see legend)") and each names its unit in the legend.

``<label>`` is the run label with characters other than letters, digits, ``-`` and ``_`` replaced by ``_``.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any, Iterator, Mapping, Sequence

import numpy as np
from matplotlib.figure import Figure
from matplotlib.lines import Line2D

from collocate.control.contract import Schedule
from collocate.core.progress import progress_bar
from collocate.core.system import System
from collocate.report.decimate import decimate, pixel_columns
from collocate.report.render import FigureJob, render_figures
from collocate.report.scene import body_at, draw_base_frame, draw_body, has_body, is_planar, scene_limits, set_cube
from collocate.report.style import (COLUMN_WIDTH, DPI, PAGE_WIDTH, STYLE, UnitSpec, axis_label, coordinate_groups,
                                    input_names, law_title, line_labels, line_style, per_line, run_color, safe_name,
                                    save_figure, short_coordinate, style)
from collocate.sim.metrics import tip_errors

Array = np.ndarray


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


def _window_title(i: int, t0: float, t1: float) -> str:
    """``target i: t0–t1 s``, or ``no targets: ...`` for the one window of a run without them."""
    return f"target {i + 1}: {t0:g}–{t1:g} s" if i >= 0 else f"no targets: {t0:g}–{t1:g} s"


def steady_state(t: Array, values: Array, target_times: Sequence[float], fraction: float = 0.1) -> Array:
    """Mean of ``values`` (k, m) over the last ``fraction`` of each target window, (windows, m); a run without
    targets is one window from its start."""
    times = [float(s) for s in target_times] or [float(t[0])]
    starts = times + [float(t[-1]) + 1e-12]
    out = []
    for t0, t1 in zip(starts[:-1], starts[1:]):
        sel = (t >= t1 - fraction * (t1 - t0)) & (t < t1)
        out.append(values[sel].mean(axis=0) if np.any(sel) else np.full(values.shape[1], np.nan))
    return np.array(out)


def trace(ax: Any, x: Array, y: Array, **kw: Any) -> list[Line2D]:
    """``ax.plot(x, y, **kw)`` of a line decimated to the pixel columns of its figure at :data:`DPI`
    (:mod:`collocate.report.decimate`: the same pixels, every extremum, step and plateau kept)."""
    columns = pixel_columns(float(ax.get_figure().get_figwidth()), DPI)
    return ax.plot(*decimate(x, y, columns), **kw)


def _legend_right(ax: Any, handles: Sequence[Any] | None = None, ncol: int = 1) -> None:
    """Legend outside the axes, to the right (never over the data)."""
    kw = {"handles": handles} if handles is not None else {}
    ax.legend(loc="upper left", bbox_to_anchor=(1.02, 1.0), ncol=ncol, handlelength=1.4, borderaxespad=0.0, **kw)


# --------------------------------------------------------------------------------------------------
# Fig. 6: inputs
# --------------------------------------------------------------------------------------------------


def figure_inputs(runs: Sequence[tuple[str, Any]], input_names: Sequence[str] | None = None,
                  u_unit: UnitSpec = "N") -> Figure:
    """Fig. 6: u(t) of each run (one row per run, shared time axis) and its steady state per window, 7 in wide.

    Parameters
    ----------
    runs : sequence of (label, SimResult)
        Each needs ``t`` (k,), ``u`` (k, m) and ``target_times``.
    input_names : names of the m inputs (default u1 … um), one colour each (:func:`line_style`)
    u_unit : unit of the inputs for the axis label, or one per input (mixed units go into the legend)
    """
    with style():
        k = len(runs)
        height = 1.0 + 1.55 * k
        fig = Figure(figsize=(PAGE_WIDTH, height))
        grid = fig.add_gridspec(k, 2, width_ratios=(4.2, 1.0), wspace=0.32, hspace=0.5)
        main = [fig.add_subplot(grid[i, 0]) for i in range(k)]
        side = [fig.add_subplot(grid[i, 1]) for i in range(k)]
        for ax in main[1:]:
            ax.sharex(main[0])
        for ax, ss_ax, (label, r) in zip(main, side, runs):
            m = r.u.shape[1]
            units = per_line(u_unit, m)
            names = line_labels(list(input_names) if input_names is not None else [f"u{j + 1}" for j in range(m)],
                                units)
            ss = steady_state(np.asarray(r.t), np.asarray(r.u), r.target_times)
            for j in range(m):
                c, ls = line_style(j)
                trace(ax, r.t, r.u[:, j], color=c, ls=ls, label=names[j])
                ss_ax.plot(np.arange(1, ss.shape[0] + 1), ss[:, j], color=c, ls=ls, marker="o", ms=3)
            for ts in r.target_times[1:]:
                ax.axvline(ts, color="0.5", lw=0.6, ls=":")
            ax.set_ylabel(axis_label("$u$", units))
            ax.set_title(law_title(label), loc="left")
            ss_ax.set_xticks(np.arange(1, ss.shape[0] + 1))
            ss_ax.set_xlim(0.6, ss.shape[0] + 0.4)
            ss_ax.set_ylabel(axis_label("$u$", units))
            ss_ax.set_title("steady state", loc="left")
        main[-1].set_xlabel("time (s)")
        side[-1].set_xlabel("target (#)")
        m0 = runs[0][1].u.shape[1]
        main[0].legend(loc="lower left", bbox_to_anchor=(0.0, 1.16), ncol=min(9, m0), handlelength=1.5,
                       columnspacing=1.0, borderaxespad=0.0)
        fig.subplots_adjust(left=0.1, right=0.985, bottom=0.45 / height, top=1 - 0.72 / height)
    return fig


# --------------------------------------------------------------------------------------------------
# Fig. 7: actuation coordinates and configuration per window
# --------------------------------------------------------------------------------------------------


def _coordinate_rows(m: int, n: int, theta_unit: UnitSpec, q_unit: UnitSpec, u_unit: UnitSpec,
                     q_names: Sequence[str] | None, input_names: Sequence[str] | None
                     ) -> list[tuple[str, list[int], list[str], str]]:
    """Rows of Fig. 7: (y label, indices, legend entries, "theta" | "q"); θ_a first, then one row per group
    of coordinates of one kind (:func:`coordinate_groups`), lines of mixed units labelled with their own."""
    # θ_a,j is actuator j's coordinate: named after it (t1, h1), or y_j where inputs are only numbered
    a_names = [nm if not (nm.startswith("u") and nm[1:].isdigit()) else f"y{nm[1:]}" for nm in input_names] \
        if input_names is not None else [f"y{j + 1}" for j in range(m)]
    th_units = per_line(theta_unit, m)
    names = list(q_names) if q_names is not None else [f"q{i + 1}" for i in range(n)]
    rows = [(axis_label(r"$\theta_a$", th_units), list(range(m)), line_labels(a_names, th_units), "theta")]
    for title, units, idx in coordinate_groups(names, q_unit, u_unit):
        ylabel = axis_label("$q$" if title == "q" else f"{title}\n", units).replace("\n (", "\n(")
        rows.append((ylabel, idx, line_labels([short_coordinate(names[i]) for i in idx], units), "q"))
    return rows


def figure_coordinates(result: Any, schedule: Schedule, label: str = "", window_length: float | None = 1.0,
                       theta_unit: UnitSpec = "m", q_unit: UnitSpec = "model units",
                       q_names: Sequence[str] | None = None,
                       input_names: Sequence[str] | None = None, u_unit: UnitSpec = "N") -> Figure:
    """Fig. 7: θ_a (targets θ_ad dashed) and q (equilibrium q_d dashed) in each target window, 7 in wide.

    Columns are target windows [t_i, t_i + window_length] (the whole window if None; one window over the
    whole run without targets); the first row is θ_a, then one row per group of coordinates of one kind
    (:func:`coordinate_groups`), legends to the right. ``theta_unit`` / ``q_unit`` / ``u_unit``: one unit
    per group or one per coordinate; mixed units label each line (names ``q_names``, default q1 … qn).
    """
    m, n = result.theta_a.shape[1], result.q.shape[1]
    rows = _coordinate_rows(m, n, theta_unit, q_unit, u_unit, q_names, input_names)
    with style():
        wins = list(_windows(schedule, float(result.t[-1]), window_length))
        T = max(1, len(wins))
        height = 0.9 + 1.55 * len(rows)
        fig = Figure(figsize=(PAGE_WIDTH, height))
        axes = fig.subplots(len(rows), T, squeeze=False)
        for c, (i, t0, t1) in enumerate(wins):
            sel = (result.t >= t0 - 1e-12) & (result.t <= t1 + 1e-12)
            tt, tg = result.t[sel], (schedule.targets[i] if i >= 0 else None)
            for row, (_, idx, _, kind) in enumerate(rows):
                ax = axes[row, c]
                values = result.theta_a if kind == "theta" else result.q
                for j_local, j in enumerate(idx):
                    col, ls = line_style(j_local)
                    trace(ax, tt, values[sel, j], color=col, ls=ls)
                    if tg is not None:
                        target = tg.theta_ad if kind == "theta" else tg.q_d
                        ax.axhline(float(np.asarray(target)[j]), color=col, ls="--", lw=0.7)
                ax.set_xlim(t0, t1)
            axes[0, c].set_title(_window_title(i, t0, t1))
            axes[-1, c].set_xlabel("time (s)")
        wide = max(len(r[1]) for r in rows) > 5 or max(len(nm) for r in rows for nm in r[2]) > 9  # x (m)-style
        right = 0.79 if wide else 0.86
        fig.subplots_adjust(left=0.1, right=right, bottom=0.45 / height, top=1 - 0.55 / height, wspace=0.3,
                            hspace=0.35)
        for row, (ylabel, idx, names, _) in enumerate(rows):
            axes[row, 0].set_ylabel(ylabel)
            handles = [Line2D([], [], color=line_style(j)[0], ls=line_style(j)[1], label=nm)
                       for j, nm in enumerate(names)]
            # the row's legend belongs to its first axes, drawn right of the last column
            box = axes[row, -1].get_position()
            axes[row, 0].legend(handles=handles, loc="upper left", bbox_to_anchor=(box.x1 + 0.012, box.y1),
                                bbox_transform=fig.transFigure, ncol=1 if len(handles) <= 6 else 2,
                                handlelength=1.4, borderaxespad=0.0)
        if schedule.targets:
            fig.legend(handles=[Line2D([], [], color="0.3", ls="--", lw=0.7, label="target")], loc="upper right",
                       bbox_to_anchor=(0.995, 1.0), handlelength=1.6, borderaxespad=0.2)
        if label:
            fig.suptitle(law_title(label), x=0.01, ha="left")
    return fig


# --------------------------------------------------------------------------------------------------
# Fig. 8: 3-D frames
# --------------------------------------------------------------------------------------------------


def figure_frames(result: Any, schedule: Schedule, system: System, label: str = "", frames: int = 6,
                  window_length: float | None = None, color: str | None = None) -> Figure | None:
    """Fig. 8: the robot (:mod:`collocate.report.scene`) at ``frames`` equally spaced samples of each target
    window; the first frame grey, the last in the run's colour with its tube and tendons, the others thin; the
    target tip (``tip_pose(q_d)``) as a star and the final tip error per window in the title (neither without
    targets). None when the system cannot be drawn (no backbone curve)."""
    if not has_body(system):
        return None
    color = color or run_color(0)
    tip_pose = system.tip_pose
    with style():
        wins = list(_windows(schedule, float(result.t[-1]), window_length))
        T = max(1, len(wins))
        fig = Figure(figsize=(PAGE_WIDTH, 3.1))
        axes = [fig.add_subplot(1, T, c + 1, projection="3d") for c in range(T)]
        bodies, targets = [], []
        for ax, (i, t0, t1) in zip(axes, wins):
            idx = np.nonzero((result.t >= t0 - 1e-12) & (result.t <= t1 + 1e-12))[0]
            pick = np.unique(np.round(np.linspace(0, idx.size - 1, max(2, frames))).astype(int))
            for p_i, p in enumerate(pick):
                body = body_at(system, result.q[idx[p]])
                bodies.append(body)
                first, last = p_i == 0, p_i == pick.size - 1
                draw_body(ax, body, "0.55" if first else color, highlight=first or last, tendons=last)
            title = _window_title(i, t0, t1)
            if tip_pose is not None and i >= 0:
                p_d = np.asarray(tip_pose(np.asarray(schedule.targets[i].q_d, dtype=float)), dtype=float)[:3, 3]
                targets.append(p_d)
                ax.scatter([p_d[0]], [p_d[1]], [p_d[2]], marker="*", s=50, color="k", depthshade=False, zorder=5)
                if bodies[-1].tip is not None:
                    title += f"\ntip error {1e3 * float(np.linalg.norm(bodies[-1].tip - p_d)):.3g} mm"
            ax.set_title(title)
            ax.set_xlabel("x (m)", labelpad=-6)
            ax.set_ylabel("y (m)", labelpad=-6)
            ax.set_zlabel("z (m)", labelpad=-6)
            ax.tick_params(pad=-2)
        centre, half = scene_limits(bodies, targets)
        for ax in axes:
            draw_base_frame(ax, 0.2 * half)
            set_cube(ax, centre, half, is_planar(bodies))
        handles = [Line2D([], [], color="0.55", lw=2, label="initial"), Line2D([], [], color=color, lw=2, label="final"),
                   Line2D([], [], color=color, lw=0.6, alpha=0.45, label="intermediate")]
        if targets:
            handles.append(Line2D([], [], color="k", marker="*", ls="", label="target tip (eq. of $\\theta_{ad}$)"))
        fig.legend(handles=handles, loc="lower center", ncol=len(handles), bbox_to_anchor=(0.5, 0.0), handlelength=1.4)
        if label:
            fig.suptitle(law_title(label), x=0.01, ha="left")
        fig.subplots_adjust(left=0.0, right=0.97, bottom=0.12, top=0.84, wspace=0.15)
    return fig


# --------------------------------------------------------------------------------------------------
# Energy and Lyapunov function
# --------------------------------------------------------------------------------------------------


def _v_equilibrium(r: Any, schedule: Schedule | None, system: System | None) -> Array | None:
    """V(eq) along the run, (k,): U(q_d) of the active target (V = H at θ̃_a = 0, q̇ = 0); None if unknown
    (also without targets: nothing to be relative to)."""
    if schedule is None or not schedule.targets or system is None or system.potential is None \
            or getattr(r, "target_index", None) is None:
        return None
    U = np.array([float(system.potential(np.asarray(tg.q_d, dtype=float))) for tg in schedule.targets])
    return U[np.asarray(r.target_index, dtype=int)]


def figure_energy(runs: Sequence[tuple[str, Any]], schedule: Schedule | None = None,
                  system: System | None = None) -> Figure:
    """H(t) of every run; a second panel with V(t) for runs that have a Lyapunov function; 3.5 in wide.

    With ``schedule`` and ``system`` V is drawn relative to its equilibrium value, V − V(eq), V(eq) = U(q_d)
    of the active target (so it decays towards 0 and its jumps at target steps are the steps' own).
    """
    with style():
        with_v = [(lb, r) for lb, r in runs if r.lyapunov is not None]
        rows = 2 if with_v else 1
        fig = Figure(figsize=(COLUMN_WIDTH, 1.1 + 1.5 * rows))
        axes = fig.subplots(rows, 1, sharex=True, squeeze=False)[:, 0]
        for k, (lb, r) in enumerate(runs):
            trace(axes[0], r.t, r.energy, color=run_color(k), label=law_title(lb))
        axes[0].set_ylabel("$H$ (J)")
        axes[0].legend(loc="best")
        shifted = False
        for k, (lb, r) in enumerate(runs):
            if r.lyapunov is None:
                continue
            v_eq = _v_equilibrium(r, schedule, system)
            shifted = v_eq is not None
            trace(axes[1], r.t, r.lyapunov if v_eq is None else r.lyapunov - v_eq, color=run_color(k),
                         label=law_title(lb))
        if with_v:
            axes[1].set_ylabel(r"$V - V(\mathrm{eq})$ (J)" if shifted else "$V$ (J)")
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
    with style():
        fig = Figure(figsize=(PAGE_WIDTH, 2.8))
        ax = fig.subplots()
        for k, (label, r, e) in enumerate(errs):
            c = run_color(k)
            for ref, (ls, name) in styles.items():
                v = e[ref]
                if not np.any(np.isfinite(v)):
                    continue
                # a zero error cannot be drawn on the log axis: masked rather than clipped
                trace(ax, r.t, np.where(v > 0, v, np.nan), color=c, ls=ls, label=f"{law_title(label)} vs {name}")
        for ts in np.asarray(errs[0][1].target_times)[1:]:
            ax.axvline(float(ts), color="0.5", lw=0.6, ls=":")
        ax.set_yscale("log")
        ax.set_xlim(float(errs[0][1].t[0]), max(float(r.t[-1]) for _, r, _ in errs))
        ax.set_xlabel("time (s)")
        ax.set_ylabel("tip error (m)")
        ax.legend(loc="lower left", bbox_to_anchor=(0.0, 1.02), ncol=2, borderaxespad=0.0)
        fig.subplots_adjust(left=0.09, right=0.98, bottom=0.15, top=0.8)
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
    with style():
        fig = Figure(figsize=(COLUMN_WIDTH, 2.6))
        ax = fig.subplots()
        for k, (g, pts) in enumerate(sorted(groups.items())):
            c = run_color(k)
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


def figure_jobs(runs: Sequence[tuple[str, Any]], schedule: Schedule, system: System, *,
                window_length: float | None = 1.0, theta_unit: UnitSpec = "m", q_unit: UnitSpec = "model units",
                u_unit: UnitSpec = "N") -> list[tuple[FigureJob, str | None]]:
    """Every figure of the module docstring for ``runs`` (label, SimResult), not yet built: each job with the
    note that says why, when it builds nothing, its figure is skipped. Costs: CPU s of build, PDF, Agg draw and
    PNG measured on the Sec. VII run (``benchmarks/bench_plot.py``: Fig. 7 ≈ 0.64 s, Fig. 8 ≈ 0.56 s, Fig. 6 ≈ 0.32 s,
    tip error ≈ 0.21 s, energy ≈ 0.1 s)."""
    m = runs[0][1].u.shape[1]
    names = input_names(system, m)
    jobs: list[tuple[FigureJob, str | None]] = [
        (FigureJob("fig6_inputs", lambda: figure_inputs(runs, names, u_unit=u_unit), 3.0), None)]
    for k, (label, r) in enumerate(runs):
        jobs.append((FigureJob(f"fig7_coordinates_{safe_name(label)}", lambda r=r, label=label: figure_coordinates(
            r, schedule, label, window_length, theta_unit, q_unit, system.coordinates, names, u_unit), 6.0), None))
        jobs.append((FigureJob(f"fig8_frames_{safe_name(label)}", lambda r=r, label=label, k=k: figure_frames(
            r, schedule, system, label, color=run_color(k)), 5.5),
            f"fig8 skipped for {label!r}: system {system.name!r} has no backbone curve to draw "
            "(Fig. 8 shows the robot's shape, e.g. a soft rod's centre line)"))
    jobs.append((FigureJob("energy", lambda: figure_energy(runs, schedule, system), 1.0), None))
    why = "has no tip_pose" if system.tip_pose is None else "runs without targets (open loop on its own inputs)"
    jobs.append((FigureJob("tip_error", lambda: figure_tip_error(runs, schedule, system), 2.0),
                 f"tip_error skipped: system {system.name!r} {why}"))
    return jobs


def plot_runs(runs: Sequence[tuple[str, Any]], schedule: Schedule, system: System, out_dir: str | Path, *,
              window_length: float | None = 1.0, theta_unit: UnitSpec = "m", q_unit: UnitSpec = "model units",
              u_unit: UnitSpec = "N", progress: bool | None = False, workers: int | str = 1) -> dict[str, Any]:
    """Write every figure of the module docstring for ``runs`` (label, SimResult) into ``out_dir``.

    Units are one string per group or one per coordinate (:class:`collocate.report.units.Units`).
    ``progress``: a tqdm bar over the figures, one tick per figure (None: only on a terminal, False: never).
    ``workers``: processes rendering the figures (:func:`collocate.core.parallel.resolve_workers`, ``"auto"``
    one per usable core); the files' bytes do not depend on it.

    Returns
    -------
    dict
        ``{"files": [paths...], "notes": [str...]}`` (a note per skipped figure).
    """
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    jobs = figure_jobs(runs, schedule, system, window_length=window_length, theta_unit=theta_unit, q_unit=q_unit,
                       u_unit=u_unit)
    with progress_bar(progress, len(jobs), "plot", unit="fig") as bar:
        rendered = render_figures([job for job, _ in jobs], workers, bar.update)
    files: list[Path] = []
    notes: list[str] = []
    for (_, note), result in zip(jobs, rendered):
        if result is None:
            notes.append(str(note))
            continue
        for name, data in result.items():
            (out / name).write_bytes(data)
            files.append(out / name)
    return {"files": files, "notes": notes}


__all__ = ["COLUMN_WIDTH", "DPI", "PAGE_WIDTH", "STYLE", "UnitSpec", "figure_coordinates", "figure_energy",
           "figure_frames", "figure_jobs", "figure_inputs", "figure_sweep", "figure_tip_error", "plot_runs", "save_figure",
           "steady_state"]

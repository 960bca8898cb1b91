"""Integration of the closed loop over the segments between input discontinuities.

scipy's ``BDF`` or ``Radau`` solver objects (or SUNDIALS CVODE, optional: :mod:`collocate.sim.cvode`) are
driven step by step (``solver.step()``), so that progress is exact, every accepted step can be checked
(non-finite state, :class:`~collocate.sim.watch.StateWatch`: the model's validity and domain) and the run stopped
with its partial trajectory. Outputs on the uniform grid come from each step's dense output. Steps of the
schedule (and of an open-loop input schedule, ``controller.starts``) are discontinuities of u: the solver is
stopped at each step time and restarted from the state reached, so it never steps over them; inside a
segment the controller sees the time clamped below the segment's end, so the last step of a segment
evaluates the old target at its right end (left limit), as it should. Each segment is integrated on a local
time origin (:func:`run_segment`), and a segment on which the solver fails is redone once with the fallback
solver (Radau by default), which the run's message and ``fallback_times`` record.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from collocate.core.progress import progress_bar
from collocate.sim import cvode
from collocate.sim.closed_loop import ClosedLoop, Stop
from collocate.sim.solver import SOLVERS, SolverSettings
from collocate.sim.watch import StateWatch

Array = np.ndarray


@dataclass
class _Recorder:
    """Grid samples and the last accepted state, filled while the segments are integrated (local to one run)."""

    grid: Array
    x: Array
    ts: list[float] = field(default_factory=list)
    xs: list[Array] = field(default_factory=list)
    gi: int = 1  # next grid index to fill
    t_reached: float = 0.0
    stats: dict[str, int] = field(default_factory=lambda: {"steps": 0, "nfev": 0, "njev": 0, "nlu": 0})

    def record(self, solver: Any, t_a: float, t_now: float, xn: Array) -> None:
        """Store the grid points up to t_now from the step just accepted (dense output on the local time)."""
        t_end = float(self.grid[-1])
        j = self.gi
        while j < self.grid.size and self.grid[j] <= t_now + 1e-12 * max(1.0, t_end):
            j += 1
        if j > self.gi:
            dense = solver.dense_output()
            for tk in self.grid[self.gi:j]:
                self.ts.append(float(tk))
                self.xs.append(xn.copy() if tk >= t_now else np.asarray(dense(min(tk, t_now) - t_a), dtype=float))
            self.gi = j
        self.x, self.t_reached = xn.copy(), t_now

    def sample(self, t: float, x: Array) -> None:
        """A state at exactly time t (the CVODE path stops on the grid): stored when t is the next grid time; it
        is the last state reached either way."""
        if self.gi < self.grid.size and abs(float(self.grid[self.gi]) - t) <= 1e-12 * max(1.0, float(self.grid[-1])):
            self.ts.append(float(self.grid[self.gi]))
            self.xs.append(x.copy())
            self.gi += 1
        self.x, self.t_reached = x.copy(), t


@dataclass(frozen=True)
class Integration:
    """Raw outcome of :func:`integrate_segments`.

    Attributes
    ----------
    t : (k,) array
        Grid times reached (s).
    x : (k, N) array
        States there.
    t_reached : float
        Last accepted solver time (s).
    status, message : str
        As :class:`collocate.sim.result.SimResult`; the message lists the segments redone by the fallback.
    segment_times : (s,) array
        Start times (s) of the segments.
    fallback_times : (f,) array
        Start times (s) of the segments the fallback solver redid.
    steps, nfev, njev, nlu, restarts : int
        Solver statistics summed over the segments, and the restarts at discontinuities.
    """

    t: Array
    x: Array
    t_reached: float
    status: str
    message: str
    segment_times: Array
    fallback_times: Array
    steps: int
    nfev: int
    njev: int
    nlu: int
    restarts: int


def run_segment(loop: ClosedLoop, method: str, t_a: float, t_b: float, x_a: Array, st: SolverSettings,
                rec: _Recorder, watch: StateWatch | None, bar: Any) -> tuple[str, str]:
    """Integrate [t_a, t_b] from x_a with ``method`` on the local time s = t − t_a; store grid samples.

    Why the local origin: scipy's BDF and Radau refuse steps below 10 ulp(t) ("Required step size is
    less than spacing between numbers"). After a target step the fast velocity modes of a stiff closed
    loop (rates ~ K_D Aᵀ M⁻¹ A, up to ~1e12 s⁻¹ on the soft arm with 1000× gains) have a boundary layer
    that the error control resolves with first steps ~1e-15 s: possible at t = 0 (ulp ~ 1e-323), not at
    t = 2 s (10 ulp = 4.4e-15 s) or t = 60 s (7.1e-14 s). With s starting at 0 every segment gets the
    same resolution as the first one.

    Returns
    -------
    (status, message)
        ("success", "reached t_end"), or the reason the segment stopped ("failed", "nan", "invalid",
        "left_domain"; the message names the time and, for the domain, the coordinate).
    """
    if method == "CVODE":
        return cvode.run_cvode_segment(loop, t_a, t_b, x_a, st, rec, watch, bar)
    n = loop.n
    fun_s = lambda s_, x_: loop.rhs(t_a + s_, x_, t_b)  # noqa: E731
    jac_fn = {"fd": loop.jacobian, "analytic": loop.jacobian_analytic}.get(st.jacobian)
    jac_s = None if jac_fn is None else (lambda s_, x_: jac_fn(t_a + s_, x_, t_b))  # noqa: E731
    extra = {} if st.first_step is None else {"first_step": st.first_step}
    solver = SOLVERS[method](fun_s, 0.0, x_a, t_b - t_a, rtol=st.rtol, atol=st.atol, max_step=st.max_step,
                             jac=jac_s, **extra)
    try:
        while solver.status == "running":
            t_prev = t_a + solver.t
            msg = solver.step()
            t_sol = t_a + float(solver.t)
            if solver.status == "failed":
                return "failed", f"solver failed at t = {t_sol:.6g}: {msg}"
            xn = solver.y
            if not np.all(np.isfinite(xn)):
                return "nan", f"non-finite state at t = {t_sol:.6g}"
            hit = None if watch is None else watch.violation(xn[:n])
            if hit is not None:  # stored up to the last grid point before the step that left
                return hit[0], f"{hit[1]} at t = {t_sol:.6g} s"
            rec.stats["steps"] += 1
            t_now = t_b if solver.status == "finished" else t_sol
            rec.record(solver, t_a, t_now, xn)
            bar.update(t_now - t_prev)
    except Stop as exc:
        return exc.status, str(exc)
    finally:
        rec.stats["nfev"] += int(solver.nfev)
        rec.stats["njev"] += int(solver.njev)
        rec.stats["nlu"] += int(solver.nlu)
    return "success", "reached t_end"


def _progress_bar(progress: bool | None, t_end: float, label: str) -> Any:
    return progress_bar(progress, t_end, label, unit="s",
                        bar_format="{l_bar}{bar}| {n:.3f}/{total:.3f} s [{elapsed}<{remaining}]")


def integrate_segments(loop: ClosedLoop, x0: Array, switches: Array, grid: Array, st: SolverSettings,
                       watch: StateWatch | None, progress: bool | None,
                       label: str = "simulate") -> Integration:
    """Integrate from x0 over [0, grid[-1]], restarting the solver at each time of ``switches`` (inside the
    horizon, sorted) and redoing a failed segment once with ``st.fallback``.

    Parameters
    ----------
    loop : ClosedLoop
    x0 : (N,) array
        Initial state (checked by the caller).
    switches : (s,) array
        Input discontinuities inside (0, t_end).
    grid : (k,) array
        Output grid from 0 to t_end (:func:`collocate.sim.solver.output_grid`).
    st : SolverSettings
    watch : StateWatch or None
        The model's validity and domain, checked at every accepted step.
    progress : bool or None
        tqdm bar over simulated time (None: only on a terminal).
    label : str
        The bar's description (the run's controller: one bar per controller).
    """
    t_end = float(grid[-1])
    bounds = np.concatenate([[0.0], switches, [t_end]])
    rec = _Recorder(grid=grid, x=x0.copy(), ts=[0.0], xs=[x0.copy()])
    status, message = "success", "reached t_end"
    fallback_times: list[float] = []
    notes: list[str] = []
    bar = _progress_bar(progress, t_end, label)
    restarts = 0
    method = st.method
    if method == "CVODE" and not cvode.available():  # optional dependency: scipy's BDF instead, and say so
        method = "BDF"
        notes.append("CVODE requested but scikit-sundae is not installed (pip install scikit-sundae); used BDF")
    try:
        for seg in range(len(bounds) - 1):
            t_a, t_b = float(bounds[seg]), float(bounds[seg + 1])
            restarts += int(seg > 0)
            x_a, kept, gi_a = rec.x.copy(), len(rec.ts), rec.gi
            status, message = run_segment(loop, method, t_a, t_b, x_a, st, rec, watch, bar)
            if status == "failed" and st.fallback is not None and st.fallback != method:
                # retry the whole segment from its start with the other implicit solver; say so
                notes.append(f"{method} {message} (segment {t_a:g}–{t_b:g} s); retried with {st.fallback}")
                fallback_times.append(t_a)
                del rec.ts[kept:], rec.xs[kept:]
                rec.gi, rec.x, rec.t_reached = gi_a, x_a, t_a
                bar.n = t_a
                status, message = run_segment(loop, st.fallback, t_a, t_b, x_a, st, rec, watch, bar)
            if status != "success":
                break
        if notes:
            message = f"{message}; " + "; ".join(notes)
    finally:
        bar.close()
    return Integration(
        t=np.array(rec.ts), x=np.array(rec.xs).reshape(-1, loop.size), t_reached=float(rec.t_reached),
        status=status, message=message, segment_times=bounds[:-1].copy(),
        fallback_times=np.array(fallback_times, dtype=float), steps=rec.stats["steps"], nfev=rec.stats["nfev"],
        njev=rec.stats["njev"], nlu=rec.stats["nlu"], restarts=restarts,
    )


__all__ = ["Integration", "integrate_segments", "run_segment"]

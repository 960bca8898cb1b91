"""SUNDIALS CVODE (BDF, dense direct solver) for one segment, through the optional ``scikit-sundae`` package.

``simulation.solver.method: CVODE`` (``pip install scikit-sundae``). Same right-hand side, Jacobian
(``jacobian: analytic | fd``; ``scipy`` lets CVODE difference internally), tolerances, local time origin and
stop conditions as the scipy solvers of :mod:`collocate.sim.segments`; CVODE is stepped to each output-grid
time (normal mode: its own interpolation between its internal steps, which the output times do not shorten;
``tstop`` at the segment's end, so it never steps over an input discontinuity), and every output state is checked
(non-finite, :class:`~collocate.sim.watch.StateWatch`: validity and domain). Without a progress bar a segment is one
``solve`` call (the loop over the output times in scikit-sundae's Cython, the same CVODE calls: bit-identical
states), checked afterwards and redone stop by stop when it did not succeed (:func:`run_cvode_segment`). Measured on
the Sec. VII closed loop (``benchmarks/bench_jacobian.py``): 2.3× faster than scipy's BDF at rtol 1e-6, the 6-s
states equal to 5e-9 relative. Without scikit-sundae :func:`available` is False and the simulator uses scipy's BDF
instead (and says so in the run's message). Statistics: ``steps`` counts the output stops (scikit-sundae does not
report CVODE's internal steps), ``nfev``/``njev`` are CVODE's, ``nlu`` is not reported (0).
"""

from __future__ import annotations

import importlib.util
from typing import Any, Callable

import numpy as np

from collocate.sim.closed_loop import ClosedLoop, Stop
from collocate.sim.watch import StateWatch

Array = np.ndarray


def available() -> bool:
    """True when scikit-sundae is installed (found without importing it: its import costs ≈ 1.5 s)."""
    return importlib.util.find_spec("sksundae") is not None


def _callables(loop: ClosedLoop, t_a: float, t_b: float, jacobian: str) -> tuple[Callable, Callable | None]:
    """CVODE's right-hand side and Jacobian on the local time s = t − t_a (they fill preallocated arrays)."""
    def rhs(s: float, y: Array, yp: Array) -> None:
        yp[:] = loop.rhs(t_a + s, np.array(y), t_b)

    jac_of = {"analytic": loop.jacobian_analytic, "fd": loop.jacobian}.get(jacobian)
    if jac_of is None:
        return rhs, None

    def jacfn(s: float, y: Array, yp: Array, JJ: Array) -> None:
        JJ[:, :] = jac_of(t_a + s, np.array(y), t_b)

    return rhs, jacfn


def solver_class() -> Any:
    """scikit-sundae's CVODE class, imported on first use (start-up speed, not a cycle: it is optional and its
    import costs ≈ 1 s; :func:`collocate.sim.simulation.prepare` calls this before worker processes fork)."""
    from sksundae.cvode import CVODE

    return CVODE


def _solver(loop: ClosedLoop, t_a: float, t_b: float, st: Any) -> Any:
    """A CVODE object on the local time s = t − t_a with the run's tolerances and Jacobian."""
    CVODE = solver_class()
    rhs, jacfn = _callables(loop, t_a, t_b, st.jacobian)
    opts: dict[str, Any] = {"method": "BDF", "rtol": st.rtol, "atol": st.atol, "max_num_steps": 10**7}
    if np.isfinite(st.max_step):
        opts["max_step"] = st.max_step
    if st.first_step is not None:
        opts["first_step"] = st.first_step
    return CVODE(rhs, jacfn=jacfn, **opts)


def _stops(rec: Any, t_b: float) -> list[float]:
    """The output-grid times left inside (t_a, t_b) and t_b itself: where CVODE returns a state."""
    t_end = float(rec.grid[-1])
    return [float(t) for t in rec.grid[rec.gi:] if t < t_b - 1e-12 * max(1.0, t_end)] + [t_b]


def _whole_segment(loop: ClosedLoop, t_a: float, t_b: float, x_a: Array, st: Any, rec: Any,
                   watch: StateWatch | None, stops: list[float]) -> bool:
    """Try the segment as one ``solve`` call: True when it succeeded with every output state finite and watched
    valid (then the outputs are recorded), False (nothing recorded) otherwise.

    Why: scikit-sundae's ``solve`` runs the loop over the output times in Cython, with the same calls to CVODE
    (normal mode to each output time, stop time t_b set once instead of before every call: CVODE's steps are
    the same, bit for bit, tested) and without the Python work per output stop of :func:`_stop_by_stop` (a
    result object, the bar: 3–6 % of the Sec. VII run's integration CPU, ``bench_jacobian.py``). The outputs are
    checked afterwards, so a segment that fails, stops (:class:`~collocate.sim.closed_loop.Stop`), or leaves the
    model's validity or domain is redone stop by stop, which decides what is stored and said; the evaluations of a
    discarded try are not counted (``loop.calls``, ``loop.jac_fev``: the counts stored with a run are those of the
    integration it stores). The price: a run that stops integrates its last segment twice, the try to the
    segment's end (or to its failure) past the state that stopped it."""
    counts = loop.calls, loop.jac_fev
    try:
        res = _solver(loop, t_a, t_b, st).solve(np.array([t_a, *stops]) - t_a, x_a)
        ys = np.asarray(res.y, dtype=float)
        ok = bool(res.success) and ys.shape[0] == len(stops) + 1 and bool(np.isfinite(ys).all()) and (
            watch is None or all(watch.violation(y[:loop.n]) is None for y in ys[1:]))
    except Stop:
        ok = False
    if not ok:
        loop.calls, loop.jac_fev = counts
        return False
    for tk, y in zip(stops, ys[1:]):
        rec.stats["steps"] += 1
        rec.sample(tk, y)
    rec.stats["nfev"] += int(res.nfev)
    rec.stats["njev"] += int(res.njev)
    return True


def _stop_by_stop(loop: ClosedLoop, t_a: float, t_b: float, x_a: Array, st: Any, rec: Any,
                  watch: StateWatch | None, bar: Any, stops: list[float]) -> tuple[str, str]:
    """Step CVODE to each output time in turn, checking and recording each state and moving the bar."""
    solver = _solver(loop, t_a, t_b, st)
    res = None
    try:
        solver.init_step(0.0, x_a)
        t_prev = t_a
        for tk in stops:
            res = solver.step(tk - t_a, tstop=t_b - t_a)
            if not res.success:
                return "failed", f"solver failed at t = {t_a + float(res.t):.6g}: {res.message}"
            xn = np.asarray(res.y, dtype=float)
            if not np.all(np.isfinite(xn)):
                return "nan", f"non-finite state at t = {tk:.6g}"
            hit = None if watch is None else watch.violation(xn[:loop.n])
            if hit is not None:  # stored up to the last grid point before the stop that left
                return hit[0], f"{hit[1]} at t = {tk:.6g} s"
            rec.stats["steps"] += 1
            rec.sample(tk, xn)
            bar.update(tk - t_prev)
            t_prev = tk
    except Stop as exc:
        return exc.status, str(exc)
    finally:
        if res is not None:
            rec.stats["nfev"] += int(res.nfev)
            rec.stats["njev"] += int(res.njev)
    return "success", "reached t_end"


def run_cvode_segment(loop: ClosedLoop, t_a: float, t_b: float, x_a: Array, st: Any, rec: Any,
                      watch: StateWatch | None, bar: Any) -> tuple[str, str]:
    """Integrate [t_a, t_b] from x_a with CVODE, storing the grid samples in ``rec`` (see module docstring).

    Without a progress bar to move (``bar.disable``: not a terminal, ``progress=False``, forked workers) and with
    at least one output time inside the segment, the segment is first tried as one ``solve`` call
    (:func:`_whole_segment`); otherwise, and when that try did not succeed, CVODE is stepped stop by stop
    (:func:`_stop_by_stop`). Both give the same states, statistics, status and message.

    Returns (status, message) like :func:`collocate.sim.segments.run_segment`.
    """
    stops = _stops(rec, t_b)
    if getattr(bar, "disable", False) and len(stops) > 1 and _whole_segment(loop, t_a, t_b, x_a, st, rec, watch, stops):
        bar.update(t_b - t_a)
        return "success", "reached t_end"
    return _stop_by_stop(loop, t_a, t_b, x_a, st, rec, watch, bar, stops)


__all__ = ["available", "run_cvode_segment", "solver_class"]

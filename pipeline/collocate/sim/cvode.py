"""SUNDIALS CVODE (BDF, dense direct solver) for one segment, through the optional ``scikit-sundae`` package.

``simulation.solver.method: CVODE`` (``pip install scikit-sundae``). Same right-hand side, Jacobian
(``jacobian: analytic | fd``; ``scipy`` lets CVODE difference internally), tolerances, local time origin and
stop conditions as the scipy solvers of :mod:`collocate.sim.segments`; CVODE is stepped to each output-grid
time (its own interpolation, ``tstop`` at the segment's end, so it never steps over an input discontinuity), and
every output state is checked (non-finite, :class:`~collocate.sim.watch.StateWatch`: validity and domain). Measured on the Sec. VII closed loop
(``benchmarks/bench_jacobian.py``): 2.3× faster than scipy's BDF at rtol 1e-6, the 6-s states equal to 5e-9
relative. Without scikit-sundae :func:`available` is False and the simulator uses scipy's BDF instead (and says
so in the run's message). Statistics: ``steps`` counts the output stops (scikit-sundae does not report CVODE's
internal steps), ``nfev``/``njev`` are CVODE's, ``nlu`` is not reported (0).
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


def run_cvode_segment(loop: ClosedLoop, t_a: float, t_b: float, x_a: Array, st: Any, rec: Any,
                      watch: StateWatch | None, bar: Any) -> tuple[str, str]:
    """Integrate [t_a, t_b] from x_a with CVODE, storing the grid samples in ``rec`` (see module docstring).

    Returns (status, message) like :func:`collocate.sim.segments.run_segment`.
    """
    CVODE = solver_class()
    rhs, jacfn = _callables(loop, t_a, t_b, st.jacobian)
    opts: dict[str, Any] = {"method": "BDF", "rtol": st.rtol, "atol": st.atol, "max_num_steps": 10**7}
    if np.isfinite(st.max_step):
        opts["max_step"] = st.max_step
    if st.first_step is not None:
        opts["first_step"] = st.first_step
    solver = CVODE(rhs, jacfn=jacfn, **opts)
    t_end = float(rec.grid[-1])
    stops = [float(t) for t in rec.grid[rec.gi:] if t < t_b - 1e-12 * max(1.0, t_end)] + [t_b]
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


__all__ = ["available", "run_cvode_segment", "solver_class"]

"""Implicit time integration of M(q) q̈ + bias(q, q̇) = A(q) u(t, q, q̇) (eq. (1)) for any `System`.

The first-order form x = (q, q̇), ẋ = (q̇, M⁻¹(A u − bias)) is integrated by driving a scipy
``BDF`` or ``Radau`` solver object step by step (``while solver.status == "running": solver.step()``), so
callers can observe or stop every step; outputs at ``t_eval`` come from each step's dense output, as in
``solve_ivp``. The Jacobian is a forward finite difference of the acceleration (the upper blocks are
``[0 I]`` exactly); its ``2n`` dynamics evaluations are counted in ``jac_fev``.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from typing import Callable

import numpy as np
from scipy.integrate import BDF, Radau

from collocate.system import ModelError, System

Array = np.ndarray
_SOLVERS = {"BDF": BDF, "Radau": Radau}


class _NonFinite(Exception):
    """Raised inside the right-hand side to abort a step whose state or inputs became non-finite."""


@dataclass(frozen=True)
class Trajectory:
    """Result of :func:`integrate`.

    Attributes
    ----------
    t : (k,) array
        Output times (s): the accepted steps, or ``t_eval`` when given (up to where the run stopped).
    q, qdot : (k, n) arrays
        Configuration and velocity at ``t``.
    status : str
        ``"success"`` (reached t_end), ``"nan"`` (non-finite state, dynamics or input: stopped at the
        last finite step), ``"stopped"`` (callback
        asked to stop) or ``"failed"`` (solver failure, see ``message``).
    message : str
    steps, nfev, njev, nlu : int
        Accepted steps, right-hand-side evaluations by the solver, Jacobian evaluations, LU decompositions.
    jac_fev : int
        Dynamics evaluations spent on finite-difference Jacobians.
    wall_time : float
        Seconds.
    """

    t: Array
    q: Array
    qdot: Array
    status: str
    message: str
    steps: int
    nfev: int
    njev: int
    nlu: int
    jac_fev: int
    wall_time: float


def integrate(
    system: System,
    u_fn: Callable[[float, Array, Array], Array],
    q0: Array,
    qdot0: Array,
    t_span: tuple[float, float],
    method: str = "BDF",
    rtol: float = 1e-6,
    atol: float = 1e-8,
    max_step: float = np.inf,
    t_eval: Array | None = None,
    callback: Callable[[float, Array, Array], bool | None] | None = None,
) -> Trajectory:
    """Integrate the equations of motion of ``system`` under inputs ``u_fn(t, q, q̇) -> (m,)``.

    Parameters
    ----------
    system : System
        Needs ``dynamics``.
    u_fn : callable
        Inputs at (t, q, q̇); called inside the right-hand side (feedback allowed).
    q0, qdot0 : (n,) arrays
        Initial state.
    t_span : (t0, t_end)
    method : {"BDF", "Radau"}
    rtol, atol, max_step : solver tolerances and largest step (s).
    t_eval : (k,) array or None
        Output times (within t_span, increasing); None = every accepted step.
    callback : callable or None
        ``callback(t, q, q̇)`` after every accepted step; returning True stops the run (status "stopped").

    Returns
    -------
    Trajectory
    """
    if system.dynamics is None:
        raise ModelError(f"system {system.name!r} has no dynamics: cannot simulate")
    if method not in _SOLVERS:
        raise ModelError(f"method must be one of {sorted(_SOLVERS)}, got {method!r}")
    n = system.n
    x0 = np.concatenate([np.asarray(q0, dtype=float), np.asarray(qdot0, dtype=float)])
    if x0.shape != (2 * n,):
        raise ModelError(f"q0 and qdot0 must have {n} components each")
    jac_fev = [0]

    def accel(t: float, q: Array, qd: Array) -> Array:
        dyn = system.dynamics(q, qd)
        rhs = dyn.A @ np.asarray(u_fn(t, q, qd), dtype=float) - dyn.bias
        if not np.all(np.isfinite(rhs)) or not np.all(np.isfinite(dyn.M)):
            raise _NonFinite(f"non-finite dynamics or input at t = {t:.6g}")
        return np.linalg.solve(dyn.M, rhs)

    def fun(t: float, x: Array) -> Array:
        return np.concatenate([x[n:], accel(t, x[:n], x[n:])])

    def jac(t: float, x: Array) -> Array:
        a0 = accel(t, x[:n], x[n:])
        J = np.zeros((2 * n, 2 * n))
        J[:n, n:] = np.eye(n)
        sq = np.sqrt(np.finfo(float).eps)
        for j in range(2 * n):
            xp = x.copy()
            dx = sq * max(1.0, abs(x[j]))
            xp[j] += dx
            J[n:, j] = (accel(t, xp[:n], xp[n:]) - a0) / dx
        jac_fev[0] += 2 * n + 1
        return J

    t0, t1 = float(t_span[0]), float(t_span[1])
    te = None if t_eval is None else np.asarray(t_eval, dtype=float)
    start = time.perf_counter()
    try:
        if not np.all(np.isfinite(fun(t0, x0))):
            raise _NonFinite("non-finite velocity")
    except _NonFinite as exc:
        raise ModelError(f"non-finite initial state or input: {exc}") from None
    solver = _SOLVERS[method](fun, t0, x0, t1, rtol=rtol, atol=atol, max_step=max_step, jac=jac)
    ts, xs = [], []
    if te is None:
        ts.append(t0)
        xs.append(x0.copy())
    else:
        sel = te == t0
        ts += [t0] * int(sel.sum())
        xs += [x0.copy()] * int(sel.sum())
    status, message, steps = "success", "reached t_end", 0
    while solver.status == "running":
        t_prev = solver.t
        try:
            msg = solver.step()
        except _NonFinite as exc:
            status, message = "nan", str(exc)
            break
        if solver.status == "failed":
            status, message = "failed", str(msg)
            break
        steps += 1
        x = solver.y
        if not np.all(np.isfinite(x)):
            status, message = "nan", f"non-finite state at t = {solver.t:.6g}"
            break
        if te is None:
            ts.append(solver.t)
            xs.append(x.copy())
        else:
            sel = (te > t_prev) & (te <= solver.t)
            if np.any(sel):
                dense = solver.dense_output()
                for tk in te[sel]:
                    ts.append(float(tk))
                    xs.append(dense(tk))
        if callback is not None and callback(solver.t, x[:n].copy(), x[n:].copy()):
            status, message = "stopped", f"stopped by callback at t = {solver.t:.6g}"
            break
    X = np.array(xs).reshape(-1, 2 * n)
    return Trajectory(
        t=np.array(ts),
        q=X[:, :n],
        qdot=X[:, n:],
        status=status,
        message=message,
        steps=steps,
        nfev=int(solver.nfev),
        njev=int(solver.njev),
        nlu=int(solver.nlu),
        jac_fev=jac_fev[0],
        wall_time=time.perf_counter() - start,
    )

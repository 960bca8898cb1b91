"""Open-loop integration of M(q) q̈ + bias(q, q̇) = A(q) u(t, q, q̇) (eq. (1)) for any `System`.

A thin front end of the simulator's own steps (:mod:`collocate.sim.simulation`): the input function becomes a
controller without integral state that reads no actuation coordinates, and the closed-loop right-hand side
(:class:`collocate.sim.closed_loop.ClosedLoop`) is integrated in one segment by the same driver
(:func:`collocate.sim.segments.integrate_segments`: implicit BDF/Radau step by step, finite-difference
Jacobian, stop on NaN or an invalid state). No targets, no gains: use it for validation runs and benchmarks
where the inputs are given as a function rather than by a regulator.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from typing import Callable

import numpy as np

from collocate.control.contract import ControllerDerivatives, Measurement
from collocate.control.laws.shared import derivatives
from collocate.core.system import ModelError, System
from collocate.sim.closed_loop import ClosedLoop, PositionDerivatives, ThetaA
from collocate.sim.segments import integrate_segments
from collocate.sim.simulation import initial_state, start_state
from collocate.sim.solver import checked_horizon, output_grid, solver_settings
from collocate.sim.watch import StateWatch

Array = np.ndarray


@dataclass(frozen=True)
class Trajectory:
    """Result of :func:`integrate`.

    Attributes
    ----------
    t : (k,) array
        Output times (s): the uniform grid of ``t_eval`` (or of ``output_dt``), up to where the run stopped.
    q, qdot : (k, n) arrays
        Configuration and velocity at ``t``.
    status : str
        ``"success"`` (reached t_end), ``"nan"`` (non-finite state, dynamics or input: stopped at the last
        finite step), ``"invalid"`` (``System.valid_state`` rejected the state), ``"left_domain"`` (q left the
        watched ``System.domain``) or ``"failed"``.
    message : str
    steps, nfev, njev, nlu : int
        Accepted steps, right-hand-side evaluations by the solver, Jacobian evaluations, LU decompositions.
    jac_fev : int
        Right-hand-side evaluations spent on finite-difference Jacobians.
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


@dataclass(frozen=True)
class _InputFunction:
    """A controller whose input is a given function u(t, q, q̇) and that has no integral state."""

    u_fn: Callable[[float, Array, Array], Array]
    name: str = "input_function"
    n_z: int = 0

    time_only: bool = False

    def __call__(self, meas: Measurement, z: Array) -> tuple[Array, Array]:
        return np.asarray(self.u_fn(meas.t, meas.q, meas.qdot), dtype=float), np.zeros(0)

    def derivatives(self, meas: Measurement, z: Array) -> ControllerDerivatives | None:
        """All zero for inputs of time only (the solver's Jacobian is then closed form in q too); None for
        feedback u(t, q, q̇), which the solver differences."""
        return derivatives(meas.A.shape[1], meas.qdot.size, 0) if self.time_only else None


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
    output_dt: float | None = None,
    jacobian: str = "analytic",
    time_only: bool = False,
) -> Trajectory:
    """Integrate the equations of motion of ``system`` under inputs ``u_fn(t, q, q̇) -> (m,)``.

    Parameters
    ----------
    system : System
        Needs ``dynamics``.
    u_fn : callable
        Inputs at (t, q, q̇) (feedback allowed); called inside the right-hand side.
    q0, qdot0 : (n,) arrays
        Initial state.
    t_span : (0, t_end)
        The simulator starts at t = 0.
    method : {"BDF", "Radau"}
    rtol, atol, max_step : solver tolerances and largest step (s).
    t_eval : (k,) array or None
        Uniform output times from 0 to t_end (as ``numpy.linspace(0, t_end, k)``).
    output_dt : float or None
        Output spacing when ``t_eval`` is None (default t_end / 100).
    jacobian : {"analytic", "fd", "scipy"}
        The solver's Jacobian (:data:`collocate.sim.solver.JACOBIANS`).
    time_only : bool
        ``u_fn`` reads t only (no feedback): the analytic Jacobian needs no differences of u in q or q̇.

    Returns
    -------
    Trajectory
    """
    t0, t_end = float(t_span[0]), float(t_span[1])
    if t0 != 0.0:
        raise ModelError(f"integrate starts at t = 0, got t_span = {t_span}")
    if t_eval is not None:
        te = np.asarray(t_eval, dtype=float)
        dt = float(te[1] - te[0]) if te.size > 1 else t_end
        if te[0] != 0.0 or not np.allclose(np.diff(te), dt, rtol=1e-9, atol=0.0) or not np.isclose(te[-1], t_end):
            raise ModelError("t_eval must be a uniform grid from 0 to t_end")
        output_dt = dt
    st = solver_settings({"method": method, "rtol": rtol, "atol": atol,
                          "max_step": None if np.isinf(max_step) else max_step,
                          "output_dt": output_dt or t_end / 100.0, "jacobian": jacobian})
    t_end = checked_horizon(t_end, st)
    q0, qdot0, dyn0 = initial_state(system, q0, qdot0)
    assert system.dynamics is not None  # initial_state refused a system without
    loop = ClosedLoop(system.dynamics, _InputFunction(u_fn, time_only=time_only), system.n, system.m, ThetaA(system.m, "none"),
                      system.bias_velocity_jacobian, PositionDerivatives.of(system))
    watch = StateWatch.of(system)
    x0 = start_state(loop, q0, qdot0, np.zeros(0), np.zeros(0), watch)
    start = time.perf_counter()
    run = integrate_segments(loop, x0, np.zeros(0), output_grid(t_end, st.output_dt), st, watch, progress=False)
    n = system.n
    return Trajectory(run.t, run.x[:, :n].copy(), run.x[:, n:2 * n].copy(), run.status, run.message, run.steps,
                      run.nfev, run.njev, run.nlu, loop.jac_fev, time.perf_counter() - start)

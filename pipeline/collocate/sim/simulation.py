"""Closed-loop simulation of M(q) q̈ + bias(q, q̇) = A(q) u with a registered controller (Sec. VII).

:func:`simulate` is a short pipeline: check the arguments, choose how θ_a is read, build the closed-loop
right-hand side (:class:`collocate.sim.closed_loop.ClosedLoop`: state layout, one dynamics and one
controller call per evaluation), check the initial state, integrate the segments between input
discontinuities on their local time origins with the fallback solver (:mod:`collocate.sim.segments`), and
recompute the outputs (u, θ_a, energy, the controller's Lyapunov function, tip position) from the stored
states — never accumulated inside the right-hand side.

Failure never raises: a solver failure gives status ``"failed"``, a non-finite state, dynamics or input
``"nan"``, a state rejected by ``System.valid_state(q) -> bool`` ``"invalid"``, a configuration outside the
model's domain ``"left_domain"`` (:mod:`collocate.sim.watch`; message with the time and the coordinate), and the
partial trajectory (grid points up to the last accepted step) is returned with a message.
"""

from __future__ import annotations

import dataclasses
import time
from typing import Any, Callable, Mapping, NamedTuple

import numpy as np

from collocate.control.contract import Controller, Schedule, active_index
from collocate.core.settings import ConfigError
from collocate.core.system import Dynamics, ModelError, System
from collocate.sim import cvode
from collocate.sim.closed_loop import ClosedLoop, Evaluation, PositionDerivatives, Stop, ThetaA
from collocate.sim.result import STATUSES, SimResult
from collocate.sim.segments import Integration, integrate_segments
from collocate.sim.watch import StateWatch
from collocate.sim.solver import SOLVER_KEYS, SolverSettings, checked_horizon, output_grid, solver_settings

Array = np.ndarray

#: θ_a modes: how the controller's actuation coordinates are obtained.
THETA_A_MODES: tuple[str, ...] = ("closed_form", "quadrature", "model", "online")


def _switch_times(schedule: Schedule, controller: Controller, t_end: float) -> Array:
    """Input discontinuities inside (0, t_end): target starts and the controller's own ``starts``."""
    times = {float(tg.t_start) for tg in schedule.targets}
    times |= {float(s) for s in getattr(controller, "starts", ())}
    return np.array(sorted(t for t in times if 0.0 < t < t_end))


def initial_state(system: System, q0: Array, qdot0: Array) -> tuple[Array, Array, Dynamics]:
    """(q0, q̇0) as (n,) float arrays and the dynamics there (ModelError without dynamics, ConfigError on
    wrong shapes)."""
    if system.dynamics is None:
        raise ModelError(f"system {system.name!r} has no dynamics: cannot simulate")
    q0 = np.asarray(q0, dtype=float).reshape(-1)
    qdot0 = np.asarray(qdot0, dtype=float).reshape(-1)
    if q0.shape != (system.n,) or qdot0.shape != (system.n,):
        raise ConfigError(f"q0 and qdot0 must have {system.n} components, got {q0.shape} and {qdot0.shape}")
    return q0, qdot0, system.dynamics(q0, qdot0)


def _theta_a(mode: str, y_fn: Callable[[Array], Array] | None, m: int, q0: Array, dyn0: Dynamics) -> ThetaA:
    """How θ_a is read in ``mode`` (see :func:`simulate`): the model's y when it agrees with y_fn at q0."""
    use_model_y = False
    if mode in ("model", "online") and dyn0.y is not None:
        y_model0 = np.asarray(dyn0.y, dtype=float).reshape(-1)[:m]
        if y_fn is None:
            use_model_y = True
        else:
            y_ref = ThetaA(m, "y_fn", y_fn).of_q(q0)
            use_model_y = y_ref.shape == y_model0.shape and bool(
                np.allclose(y_model0, y_ref, rtol=1e-12, atol=1e-12 * (1.0 + np.max(np.abs(y_ref), initial=0.0))))
    if y_fn is None and not use_model_y:
        raise ConfigError(f"theta_a_mode {mode!r} needs y_fn (the model gives no Dynamics.y)")
    return ThetaA(m, "online" if mode == "online" else ("dynamics" if use_model_y else "y_fn"), y_fn, use_model_y)


def start_state(loop: ClosedLoop, q0: Array, qdot0: Array, z0: Array, online0: Array,
                watch: StateWatch | None) -> Array:
    """x0 = (q0, q̇0, z0, y_o0) after one right-hand-side evaluation there (counted): ModelError when it is
    non-finite, M is singular or q0 is outside the model's validity or its watched domain."""
    x0 = np.concatenate([q0, qdot0, z0, online0])
    try:
        f_start = loop.rhs(0.0, x0)
    except Stop as exc:
        raise ModelError(f"non-finite or singular initial state: {exc}") from None
    if not np.all(np.isfinite(f_start)) or not np.all(np.isfinite(x0)):
        raise ModelError("non-finite initial state")
    hit = None if watch is None else watch.violation(q0)
    if hit is not None:
        raise ModelError(f"initial configuration q0 = {q0.tolist()}: {hit[1]}")
    return x0


class _Samples(NamedTuple):
    """Outputs recomputed at the k stored samples."""

    u: Array  # (k, m)
    theta_a: Array  # (k, m)
    A: Array  # (k, n, m)
    M: Array  # (k, n, n)
    evaluations: list[Evaluation | None]  # None where the evaluation stopped (its outputs are NaN)


def _resample(loop: ClosedLoop, T: Array, X: Array) -> _Samples:
    """One closed-loop evaluation per stored sample (controller time not clamped: right-continuous)."""
    k, n, m = T.size, loop.n, loop.m
    U, TH, As, Ms = np.empty((k, m)), np.empty((k, m)), np.empty((k, n, m)), np.empty((k, n, n))
    evs: list[Evaluation | None] = []
    for i in range(k):
        try:
            ev = loop.evaluate(float(T[i]), X[i])
        except Stop:  # keep the sample; its outputs are undefined
            U[i], TH[i], As[i], Ms[i] = np.nan, np.nan, np.nan, np.nan
            evs.append(None)
            continue
        U[i], TH[i], As[i], Ms[i] = ev.u, ev.theta_a, ev.A, ev.M
        evs.append(ev)
    return _Samples(U, TH, As, Ms, evs)


def _saturation(controller: Controller, loop: ClosedLoop, samples: _Samples, X: Array
                ) -> tuple[Array | None, Array | None, Array | None]:
    """(u_lower, u_upper, saturated): input j saturated at sample k when the same controller with its limits
    removed gives an output strictly outside them; (None, None, None) for a controller without ``limits``."""
    limits = getattr(controller, "limits", None)
    if limits is None or not dataclasses.is_dataclass(controller) or not hasattr(limits, "bounds"):
        return None, None, None
    m = loop.m
    u_lo, u_hi = (np.asarray(b, dtype=float) for b in limits.bounds(m))
    unclipped = dataclasses.replace(controller, limits=type(limits)(None, None))  # type: ignore[type-var]
    sat = np.zeros((X.shape[0], m), dtype=np.int8)
    for i, ev in enumerate(samples.evaluations):
        if ev is not None:
            raw = np.asarray(unclipped(ev.meas, loop.z(X[i]))[0], dtype=float).reshape(m)
            sat[i] = (raw < u_lo) | (raw > u_hi)
    return u_lo, u_hi, sat


def _lyapunov(controller: Controller, loop: ClosedLoop, samples: _Samples, X: Array, H: Array) -> Array | None:
    """``controller.lyapunov(meas, z, H)`` per sample (NaN where undefined); None when it has none."""
    lyapunov = getattr(controller, "lyapunov", None)
    if lyapunov is None:
        return None
    values = [None if ev is None else lyapunov(ev.meas, loop.z(X[i]), float(H[i]))
              for i, ev in enumerate(samples.evaluations)]
    if all(v is None for v in values):
        return None
    return np.array([np.nan if v is None else float(v) for v in values])


def _tips_and_potentials(system: System, Q: Array) -> tuple[Array | None, Array]:
    """(tip positions (k, 3) m or None without ``tip_pose``, U (k,) J, NaN without ``potential``) at the stored
    configurations Q (k, n): from the model's ``poses_and_potentials`` in one call when it has one (equal row by
    row), else one ``tip_pose`` and one ``potential`` call per row."""
    k = Q.shape[0]
    if system.poses_and_potentials is not None and system.tip_pose is not None and system.potential is not None:
        poses, pot = system.poses_and_potentials(Q)
        tip = np.ascontiguousarray(np.asarray(poses, dtype=float).reshape(k, 4, 4)[:, :3, 3])
        return tip, np.asarray(pot, dtype=float).reshape(k)
    tip = None if system.tip_pose is None else np.stack(
        [np.asarray(system.tip_pose(q), dtype=float)[:3, 3] for q in Q])
    pot = np.array([float(system.potential(q)) for q in Q]) if system.potential is not None else np.full(k, np.nan)
    return tip, pot


def _energies(system: System, Q: Array, QD: Array, samples: _Samples, pot: Array) -> tuple[Array, Array, Array]:
    """(H, input power, dissipated power) per sample: H = ½ q̇ᵀMq̇ + U (J; NaN without U, given: ``pot``), q̇ᵀA u
    and q̇ᵀD q̇ (W; NaN without D)."""
    k = QD.shape[0]
    kinetic = 0.5 * np.einsum("ki,kij,kj->k", QD, samples.M, QD)
    p_in = np.einsum("ki,kij,kj->k", QD, samples.A, samples.u)
    if system.damping_matrix is not None:
        Ds = np.stack([np.asarray(system.damping_matrix(q), dtype=float) for q in Q])
        p_diss = np.einsum("ki,kij,kj->k", QD, Ds, QD)
    else:
        p_diss = np.full(k, np.nan)
    return kinetic + pot, p_in, p_diss


def _result(system: System, controller: Controller, schedule: Schedule, loop: ClosedLoop, run: Integration,
            mode: str, st: SolverSettings, dynamics_calls: int, wall: float) -> SimResult:
    """Recompute the outputs from the stored samples and assemble the :class:`SimResult`."""
    t0 = time.perf_counter()
    n, m = system.n, system.m
    T, X = run.t, run.x
    if schedule.targets:
        tidx = active_index(schedule.starts, T)
        theta_ad_all = np.stack([np.asarray(tg.theta_ad, dtype=float).reshape(-1)[:m] for tg in schedule.targets])
        theta_target = theta_ad_all[tidx]
    else:  # a law on its own inputs (open loop): no target is ever active
        tidx, theta_target = np.full(T.size, -1), np.full((T.size, m), np.nan)
    samples = _resample(loop, T, X)
    u_lo, u_hi, sat = _saturation(controller, loop, samples, X)
    Q, QD = X[:, :n], X[:, n:2 * n]
    tip, pot = _tips_and_potentials(system, Q)
    H, p_in, p_diss = _energies(system, Q, QD, samples, pot)
    lyap = _lyapunov(controller, loop, samples, X, H)
    post = time.perf_counter() - t0
    return SimResult(
        t=T, q=Q.copy(), qdot=QD.copy(), z=loop.z(X).copy(), theta_a=samples.theta_a,
        theta_a_target=theta_target, target_index=tidx.astype(np.int64), u=samples.u, u_lower=u_lo,
        u_upper=u_hi, saturated=sat, tip=tip, energy=H, lyapunov=lyap, input_power=p_in, dissipated_power=p_diss,
        target_times=np.asarray(schedule.starts, dtype=float), segment_times=run.segment_times, fallback_times=run.fallback_times,
        t_reached=run.t_reached, status=run.status, message=run.message,
        controller=str(getattr(controller, "name", type(controller).__name__)), theta_a_mode=mode,
        theta_a_source=loop.theta_a.source, method=st.method, steps=run.steps, nfev=run.nfev, njev=run.njev,
        nlu=run.nlu, jac_fev=loop.jac_fev, dynamics_calls=dynamics_calls, restarts=run.restarts, wall_time=wall,
        postprocess_time=post,
    )


def prepare(system: System, solver_cfg: Mapping[str, Any] | SolverSettings | None, q0: Array, qdot0: Array) -> None:
    """Load, once, what every run of ``system`` needs before worker processes fork to simulate several: the
    solver's module (scikit-sundae for CVODE: ≈ 1 s to import) and the model's compiled kernels (one dynamics
    call and, when the model has one, one ∂bias/∂q̇ at (q0, q̇0): numba loads each from its cache, ≈ 0.3 s).
    Forked workers inherit them instead of each loading its own. A failure here is left to the runs to report."""
    st = solver_cfg if isinstance(solver_cfg, SolverSettings) else solver_settings(solver_cfg)
    if st.method == "CVODE" and cvode.available():
        cvode.solver_class()
    try:
        q, v = np.asarray(q0, dtype=float), np.asarray(qdot0, dtype=float)
        if system.dynamics is not None:
            system.dynamics(q, v)
        if system.bias_velocity_jacobian is not None and st.jacobian == "analytic":
            system.bias_velocity_jacobian(q, v)
    except Exception:  # noqa: BLE001 - only a warm-up: each run checks its initial state itself
        pass


def simulate(
    system: System,
    controller: Controller,
    schedule: Schedule,
    theta_a_mode: str,
    y_fn: Callable[[Array], Array] | None,
    q0: Array,
    qdot0: Array,
    t_end: float,
    solver_cfg: Mapping[str, Any] | SolverSettings | None = None,
    progress: bool | None = None,
    label: str = "simulate",
) -> SimResult:
    """Simulate the closed loop from (q0, q̇0) over [0, t_end].

    Parameters
    ----------
    system : System
        With ``dynamics``; ``potential`` and ``damping_matrix`` are used for the energy outputs when present,
        ``tip_pose`` (q -> (4, 4)) for the tip, and ``valid_state`` (q -> bool) and ``domain`` (when
        ``watch_domain``) to stop runs leaving the model's validity or domain.
    controller : Controller
        ``u, ż = controller(Measurement, z)``; initial z is ``controller.z0`` (0 when absent); its
        ``lyapunov(meas, z, energy)``, when it has one, gives the result's ``lyapunov``.
    schedule : Schedule
        Its targets' start times are the restart times; θ_ad of the active target is reported. Empty for a
        controller that reads no targets (an open loop on its own inputs): θ_a targets NaN, target index −1.
    theta_a_mode : {"closed_form", "quadrature", "model", "online"}
        How θ_a is obtained: ``y_fn(q)[:m]`` for "closed_form" and "quadrature"; for "model" the model's
        own y from the same dynamics call (``Dynamics.y``) when it agrees with ``y_fn`` at q0 (same columns
        and offset), ``y_fn`` otherwise; "online": m extra states ẏ_o = Aᵀq̇ started at ``y_fn(q0)`` (or
        ``Dynamics.y`` when y_fn is None).
    y_fn : callable (n,) -> (≥ m,) or None
        Actuation coordinates g(q) (e.g. a coordinates object's ``y``). May be None only in the "model" and
        "online" modes with a model that gives ``Dynamics.y``.
    q0, qdot0 : (n,) arrays
        Initial state.
    t_end : float
        Final time (s).
    solver_cfg : mapping or SolverSettings
        Keys of :func:`collocate.sim.solver.solver_settings`.
    progress : bool or None
        tqdm progress bar over simulated time: None = only on a terminal, False = never (multirun workers).
    label : str
        The bar's description (the stage passes the run's controller label).

    Returns
    -------
    SimResult
        Never raises for solver failures, NaN or invalid states (see ``status``); raises ModelError /
        ValueError for unusable arguments (no dynamics, wrong shapes, unknown mode, non-finite start).
    """
    q0, qdot0, dyn0 = initial_state(system, q0, qdot0)
    if theta_a_mode not in THETA_A_MODES:
        raise ConfigError(f"theta_a_mode must be one of {THETA_A_MODES}, got {theta_a_mode!r}")
    st = solver_cfg if isinstance(solver_cfg, SolverSettings) else solver_settings(solver_cfg)
    t_end = checked_horizon(t_end, st)
    m = system.m
    n_z = int(getattr(controller, "n_z", 0))
    z0 = np.broadcast_to(np.asarray(getattr(controller, "z0", 0.0), dtype=float), (n_z,)).copy()
    theta = _theta_a(theta_a_mode, y_fn, m, q0, dyn0)
    assert system.dynamics is not None  # initial_state refused a system without
    loop = ClosedLoop(system.dynamics, controller, system.n, m, theta, system.bias_velocity_jacobian,
                      PositionDerivatives.of(system))
    watch = StateWatch.of(system)
    x0 = start_state(loop, q0, qdot0, z0, theta.initial(q0, dyn0), watch)
    start = time.perf_counter()
    run = integrate_segments(loop, x0, _switch_times(schedule, controller, t_end), output_grid(t_end, st.output_dt),
                             st, watch, progress, label)
    wall = time.perf_counter() - start
    return _result(system, controller, schedule, loop, run, theta_a_mode, st, loop.calls, wall)


__all__ = ["STATUSES", "SOLVER_KEYS", "THETA_A_MODES", "SimResult", "SolverSettings", "initial_state", "prepare", "simulate",
           "solver_settings", "start_state"]

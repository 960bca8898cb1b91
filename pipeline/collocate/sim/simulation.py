"""Closed-loop simulation of M(q) q̈ + bias(q, q̇) = A(q) u with a registered controller (Sec. VII).

The state is x = (q, q̇, z[, y_o]): configuration, velocity, the controller's integral state z
(``controller.n_z`` components, e.g. z = ∫ tanh(θ̃_a) of the P-satI-D (24)) and, in the ``online``
θ_a mode, the actuation coordinates integrated along the motion, ẏ_o = Aᵀ(q) q̇ (as the paper does:
"y has been computed through numerical integration"), so

    q̇ = q̇,   q̈ = M⁻¹(A u − bias),   ż = controller's ż,   ẏ_o = Aᵀ q̇,   u = controller(meas, z).

Each right-hand-side evaluation makes exactly one ``System.dynamics(q, q̇)`` call (M, bias, A and, for
thread-like actuators, y) and one controller call.

Solver
    scipy's ``BDF`` or ``Radau`` solver objects driven step by step (``solver.step()``), so that progress is
    exact, every accepted step can be checked (non-finite state, ``System.extras["valid"]``) and the run
    stopped with its partial trajectory. Outputs on the uniform grid ``output_dt`` come from each step's dense
    output. Steps of the schedule (and of an open-loop input schedule, ``controller.starts``) are
    discontinuities of u: the solver is stopped at each step time and restarted from the state reached, so it
    never steps over them; inside a segment the controller sees the time clamped below the segment's end, so
    the last step of a segment evaluates the old target at its right end (left limit), as it should. Each
    segment is integrated on a local time origin (s = t − t_start: scipy refuses steps below 10 ulp of the
    solver's time, and the first steps after a target step can be shorter than that at t = 2 s), and a
    segment on which the solver fails is redone once with ``fallback`` (Radau by default), which the
    run's message and ``fallback_times`` record.

Jacobian (``jacobian`` key of the solver config)
    ``"fd"`` (default): forward differences of the right-hand side, N + 1 evaluations for N state
    components, with the exact [0 I 0 0] block of q̇; the (q̇, q̈, ż, ẏ_o) rows come from the differences.
    Step h_j = √ε · max(|x_j|, 1). ``"scipy"``: ``jac=None``, scipy's own adaptive ``num_jac`` (≈ N
    evaluations, plus retries when it refines steps). Either way both scipy solvers reuse a Jacobian across
    steps and recompute it only when Newton's iteration converges slowly, so ``njev`` ≪ ``steps``.
    Measured on the Section VII soft arm (N = 38, benchmarks/bench_closed_loop.py): over the first 0.2 s the
    hand FD needs 14 Jacobians (546 evaluations) and 374 steps, scipy's num_jac 116 Jacobians and 665 steps
    (4× the wall time), and with num_jac the 6-s run did not finish in 150 s (Newton failures make it
    recompute ever more often), against 1.5 s with the hand FD (70 Jacobians, 2476 steps). The hand FD's
    Jacobian evaluations are ~30 % of all dynamics calls there.

Failure never raises: a solver failure gives status ``"failed"``, a non-finite state, dynamics or input
``"nan"``, a state rejected by ``System.extras["valid"](q) -> bool`` ``"invalid"``, and the partial
trajectory (grid points up to the last accepted step) is returned with a message.

All outputs (u, θ_a, energy, Lyapunov function, tip position) are recomputed after the integration from
the stored states, never accumulated inside the right-hand side.
"""

from __future__ import annotations

import dataclasses
import time
from dataclasses import dataclass, fields
from typing import Any, Callable, Mapping

import numpy as np
from scipy.integrate import BDF, Radau

from collocate.control.contract import Controller, Measurement, Schedule
from collocate.core.settings import ConfigError
from collocate.core.system import ModelError, System

Array = np.ndarray
_SOLVERS = {"BDF": BDF, "Radau": Radau}

#: θ_a modes: how the controller's actuation coordinates are obtained.
THETA_A_MODES: tuple[str, ...] = ("closed_form", "quadrature", "model", "online")

#: Keys of the solver config read by :func:`solver_settings`.
#: Most points of the uniform output grid (t_end / output_dt); each holds a state of 2n (+ controller) values.
MAX_OUTPUT_POINTS = 1_000_000
SOLVER_KEYS: tuple[str, ...] = ("method", "rtol", "atol", "max_step", "output_dt", "jacobian", "first_step",
                                 "fallback")

#: Status values of :class:`SimResult`.
STATUSES: tuple[str, ...] = ("success", "nan", "failed", "invalid")


class _Stop(Exception):
    """Raised inside the right-hand side to abort the run (status, message)."""

    def __init__(self, status: str, message: str) -> None:
        super().__init__(message)
        self.status = status


@dataclass(frozen=True)
class SolverSettings:
    """Parsed solver config.

    Attributes
    ----------
    method : {"BDF", "Radau"}
    rtol, atol : float
        Relative and absolute tolerances of the solver (atol in the units of each state component).
    max_step : float
        Largest step (s); inf for none.
    output_dt : float
        Spacing (s) of the uniform output grid.
    jacobian : {"fd", "scipy"}
        Hand forward differences (with the exact q̇ block) or scipy's ``num_jac``.
    first_step : float or None
        Initial step (s) after each (re)start; None lets scipy choose.
    fallback : {"BDF", "Radau"} or None
        Solver that retries a segment (from its start) on which ``method`` failed; the run's message and
        ``fallback_times`` say so. None: no retry (the run stops with status "failed").
    """

    method: str = "BDF"
    rtol: float = 1e-6
    atol: float = 1e-8
    max_step: float = np.inf
    output_dt: float = 0.01
    jacobian: str = "fd"
    first_step: float | None = None
    fallback: str | None = "Radau"


def solver_settings(cfg: Mapping[str, Any] | None) -> SolverSettings:
    """Read ``method``, ``rtol``, ``atol``, ``max_step`` (null: ∞), ``output_dt``, ``jacobian``, ``first_step``,
    ``fallback``.

    Missing keys take the defaults of :class:`SolverSettings`; unknown keys are ignored (the config may be a
    larger group). OmegaConf containers are accepted.
    """
    cfg = {} if cfg is None else dict(cfg)
    d = SolverSettings()
    method = str(cfg.get("method", d.method))
    if method not in _SOLVERS:
        raise ConfigError(f"solver.method must be one of {sorted(_SOLVERS)}, got {method!r}")
    jac = str(cfg.get("jacobian", d.jacobian))
    if jac not in ("fd", "scipy"):
        raise ConfigError(f"solver.jacobian must be 'fd' or 'scipy', got {jac!r}")
    max_step = cfg.get("max_step", d.max_step)
    first = cfg.get("first_step", d.first_step)
    fallback = cfg.get("fallback", d.fallback)
    if fallback is not None and str(fallback) not in _SOLVERS:
        raise ConfigError(f"simulation.solver.fallback must be one of {sorted(_SOLVERS)} or null, got {fallback!r}")
    s = SolverSettings(
        method=method, rtol=float(cfg.get("rtol", d.rtol)), atol=float(cfg.get("atol", d.atol)),
        max_step=np.inf if max_step is None else float(max_step), output_dt=float(cfg.get("output_dt", d.output_dt)),
        jacobian=jac, first_step=None if first is None else float(first),
        fallback=None if fallback is None else str(fallback),
    )
    if not (s.rtol > 0 and s.atol > 0 and s.max_step > 0 and s.output_dt > 0):
        raise ConfigError(f"solver: rtol, atol, max_step and output_dt must be > 0, got {s}")
    return s


@dataclass(frozen=True)
class SimResult:
    """Outcome of :func:`simulate` (arrays, floats and strings only: storable as HDF5 datasets/attributes).

    k output samples on the uniform grid (fewer when the run stopped early), n coordinates, m inputs,
    n_z integral states, T targets.

    Attributes
    ----------
    t : (k,) array
        Output times (s).
    q, qdot : (k, n) arrays
        Configuration and velocity.
    z : (k, n_z) array
        Controller integral state.
    theta_a : (k, m) array
        Actuation coordinates the controller used (closed form / quadrature / model's y, or the online
        integral of ẏ = Aᵀq̇), units of y.
    theta_a_target : (k, m) array
        θ_ad of the target active at each sample.
    target_index : (k,) int array
        Index of the active target (right-continuous: at a step time the new target).
    u : (k, m) array
        Inputs (N for tendons), recomputed from the stored states by the controller.
    u_lower, u_upper : (m,) arrays or None
        The limits the controller applied (its ``limits``: its own ``u_min``/``u_max`` ∩ the model's input
        bounds), ±inf where none; None when the controller has no ``limits`` attribute.
    saturated : (k, m) int8 array or None
        1 where input j was saturated at sample k: the controller's unclipped output (the same controller
        with its limits removed, at the same state) lies strictly outside [u_lower, u_upper]; None as above.
    tip : (k, 3) array or None
        Tip position (m) from ``System.extras["tip_pose"]`` (None when the model has none).
    energy : (k,) array
        H = ½ q̇ᵀM(q)q̇ + U(q) (J); NaN when the model has no potential.
    lyapunov : (k,) array or None
        For the PD+ (23): V = H − u_ffᵀ(θ_a − θ_ad) + ½ θ̃_aᵀK_P θ̃_a, θ̃_a = θ_ad − θ_a, with the active
        target's θ_ad and u_ff (V̇ = −q̇ᵀDq̇ − θ̇_aᵀK_Dθ̇_a ≤ 0 between steps, see
        :func:`collocate.control.certificate.shaped_potential`); it jumps at target steps. None for the other controllers
        (no closed-form Lyapunov function implemented: the P-satI-D's needs the saturated-integral
        cross terms of [26]; the q-space PD+ (25) with A(q) is not a gradient law).
    input_power : (k,) array
        q̇ᵀA(q)u (W).
    dissipated_power : (k,) array
        q̇ᵀD(q)q̇ (W) from ``System.damping_matrix`` (NaN without one); Ḣ = input_power − dissipated_power.
    target_times : (T,) array
        Start times of the schedule's targets (s).
    segment_times : (s,) array
        Times (s) where the solver was (re)started: 0 and every input discontinuity inside (0, t_end). Each
        segment is integrated on its own local time origin (see ``run_segment`` in :func:`simulate`).
    fallback_times : (f,) array
        Start times (s) of the segments on which ``method`` failed and the fallback solver redid the segment
        (empty when none; the message names them).
    t_reached : float
        Last accepted solver time (s); t_end on success.
    status : {"success", "nan", "failed", "invalid"}
    message : str
    controller : str
        Controller name.
    theta_a_mode : str
    theta_a_source : {"y_fn", "dynamics", "online"}
        Where θ_a came from: ``y_fn(q)``, the model's ``Dynamics.y`` (mode "model" when it agrees with y_fn at
        q0 to 1e-12, or y_fn is None) or the online integral.
    method : str
        Solver.
    steps, nfev, njev, nlu : int
        Accepted steps, right-hand-side evaluations requested by the solver (including scipy's own FD
        Jacobian with ``jacobian: scipy``), Jacobian evaluations, LU decompositions (summed over segments).
    jac_fev : int
        Right-hand-side evaluations inside the hand FD Jacobian (0 with ``jacobian: scipy``).
    dynamics_calls : int
        All ``System.dynamics`` calls made during the integration (solver and Jacobian evaluations, plus
        one initial check), excluding the post-processing.
    restarts : int
        Solver restarts at input discontinuities.
    wall_time : float
        Seconds spent integrating.
    postprocess_time : float
        Seconds spent recomputing the outputs.
    """

    t: Array
    q: Array
    qdot: Array
    z: Array
    theta_a: Array
    theta_a_target: Array
    target_index: Array
    u: Array
    u_lower: Array | None
    u_upper: Array | None
    saturated: Array | None
    tip: Array | None
    energy: Array
    lyapunov: Array | None
    input_power: Array
    dissipated_power: Array
    target_times: Array
    segment_times: Array
    fallback_times: Array
    t_reached: float
    status: str
    message: str
    controller: str
    theta_a_mode: str
    theta_a_source: str
    method: str
    steps: int
    nfev: int
    njev: int
    nlu: int
    jac_fev: int
    dynamics_calls: int
    restarts: int
    wall_time: float
    postprocess_time: float

    @property
    def ok(self) -> bool:
        """The run reached t_end."""
        return self.status == "success"

    def as_dict(self) -> dict[str, Any]:
        """Field name → value (arrays, floats, ints, str); fields that are None are left out."""
        return {f.name: getattr(self, f.name) for f in fields(self) if getattr(self, f.name) is not None}


def _output_grid(t_end: float, dt: float) -> Array:
    """Uniform grid 0, dt, 2dt, ... ending exactly at t_end (the last interval shorter if dt ∤ t_end)."""
    k = int(np.floor(t_end / dt + 1e-9))
    grid = np.arange(k + 1) * dt
    if t_end - grid[-1] > 1e-9 * dt:
        grid = np.append(grid, t_end)
    else:
        grid[-1] = t_end
    return grid


def _switch_times(schedule: Schedule, controller: Controller, t_end: float) -> Array:
    """Input discontinuities inside (0, t_end): target starts and the controller's own ``starts``."""
    times = {float(tg.t_start) for tg in schedule.targets}
    times |= {float(s) for s in getattr(controller, "starts", ())}
    return np.array(sorted(t for t in times if 0.0 < t < t_end))


def _progress_bar(progress: bool | None, t_end: float) -> Any:
    from tqdm.auto import tqdm

    disable = None if progress is None else not progress
    return tqdm(total=t_end, unit="s", desc="simulate", disable=disable,
                bar_format="{l_bar}{bar}| {n:.3f}/{total:.3f} s [{elapsed}<{remaining}]")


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
) -> SimResult:
    """Simulate the closed loop from (q0, q̇0) over [0, t_end].

    Parameters
    ----------
    system : System
        With ``dynamics``; ``potential`` and ``damping_matrix`` are used for the energy outputs when present,
        ``extras["tip_pose"]`` (q -> (4, 4)) for the tip and ``extras["valid"]`` (q -> bool) to stop runs
        leaving the model's validity.
    controller : Controller
        ``u, ż = controller(Measurement, z)``; initial z is ``controller.z0`` (0 when absent).
    schedule : Schedule
        Its targets' start times are the restart times; θ_ad (and u_ff, K_P for the PD+ Lyapunov function)
        of the active target are reported.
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
        Keys of :func:`solver_settings`.
    progress : bool or None
        tqdm progress bar over simulated time: None = only on a terminal, False = never (multirun workers).

    Returns
    -------
    SimResult
        Never raises for solver failures, NaN or invalid states (see ``status``); raises ModelError /
        ValueError for unusable arguments (no dynamics, wrong shapes, unknown mode, non-finite start).
    """
    if system.dynamics is None:
        raise ModelError(f"system {system.name!r} has no dynamics: cannot simulate")
    if theta_a_mode not in THETA_A_MODES:
        raise ConfigError(f"theta_a_mode must be one of {THETA_A_MODES}, got {theta_a_mode!r}")
    st = solver_cfg if isinstance(solver_cfg, SolverSettings) else solver_settings(solver_cfg)
    t_end = float(t_end)
    if not (t_end > 0 and np.isfinite(t_end)):
        raise ConfigError(f"simulation.t_end: must be a positive, finite horizon in seconds, got {t_end!r}")
    if t_end / st.output_dt > MAX_OUTPUT_POINTS:
        raise ConfigError(
            f"simulation.solver.output_dt = {st.output_dt:g} s gives {t_end / st.output_dt:.3g} output points over "
            f"{t_end:g} s, more than {MAX_OUTPUT_POINTS:g}: choose a larger output_dt"
        )
    n, m = system.n, system.m
    n_z = int(getattr(controller, "n_z", 0))
    z0 = np.broadcast_to(np.asarray(getattr(controller, "z0", 0.0), dtype=float), (n_z,)).copy()
    q0 = np.asarray(q0, dtype=float).reshape(-1)
    qdot0 = np.asarray(qdot0, dtype=float).reshape(-1)
    if q0.shape != (n,) or qdot0.shape != (n,):
        raise ConfigError(f"q0 and qdot0 must have {n} components, got {q0.shape} and {qdot0.shape}")
    dynamics = system.dynamics
    dyn0 = dynamics(q0, qdot0)

    # --- how θ_a is read
    def y_of(q: Array) -> Array:
        assert y_fn is not None
        return np.asarray(y_fn(q), dtype=float).reshape(-1)[:m]

    use_model_y = False
    if theta_a_mode in ("model", "online") and dyn0.y is not None:
        y_model0 = np.asarray(dyn0.y, dtype=float).reshape(-1)[:m]
        if y_fn is None:
            use_model_y = True
        else:
            y_ref = y_of(q0)
            use_model_y = y_ref.shape == y_model0.shape and bool(
                np.allclose(y_model0, y_ref, rtol=1e-12, atol=1e-12 * (1.0 + np.max(np.abs(y_ref), initial=0.0))))
    if y_fn is None and not use_model_y:
        raise ConfigError(f"theta_a_mode {theta_a_mode!r} needs y_fn (the model gives no Dynamics.y)")
    online = theta_a_mode == "online"
    n_o = m if online else 0
    y_o0 = (np.asarray(dyn0.y, dtype=float).reshape(-1)[:m] if use_model_y else y_of(q0)) if online else np.zeros(0)
    N = 2 * n + n_z + n_o
    x0 = np.concatenate([q0, qdot0, z0, y_o0])
    i_z, i_o = 2 * n, 2 * n + n_z

    def theta_of(q: Array, y_dyn: Array | None, x: Array) -> Array:
        if online:
            return x[i_o:]
        if use_model_y and y_dyn is not None:
            return np.asarray(y_dyn, dtype=float).reshape(-1)[:m]
        return y_of(q)

    valid = system.extras.get("valid") if system.extras else None
    counter = {"rhs": 0}  # right-hand-side (= dynamics) evaluations
    t_cap = [np.inf]  # controller time is clamped below the current segment's end (left limit there)

    def evaluate(t: float, x: Array) -> tuple[Array, Array, Array, Array, Array, Measurement]:
        """(ẋ, u, θ_a, A, M, measurement) at (t, x); raises _Stop on non-finite values or singular M."""
        counter["rhs"] += 1
        q, qd, z = x[:n], x[n:2 * n], x[i_z:i_o]
        dyn = dynamics(q, qd)
        A = np.asarray(dyn.A, dtype=float).reshape(n, m)
        theta = theta_of(q, dyn.y, x)
        thd = A.T @ qd
        tc = t if t < t_cap[0] else np.nextafter(t_cap[0], -np.inf)
        meas = Measurement(tc, q, qd, theta, thd, A)
        u, zd = controller(meas, z)
        u = np.asarray(u, dtype=float).reshape(m)
        rhs = A @ u - np.asarray(dyn.bias, dtype=float)
        if not (np.all(np.isfinite(rhs)) and np.all(np.isfinite(dyn.M)) and np.all(np.isfinite(zd))):
            raise _Stop("nan", f"non-finite dynamics, input or integral rate at t = {t:.6g}")
        try:
            qdd = np.linalg.solve(dyn.M, rhs)
        except np.linalg.LinAlgError as exc:
            raise _Stop("failed", f"singular mass matrix at t = {t:.6g}: {exc}") from None
        parts = [qd, qdd, np.asarray(zd, dtype=float).reshape(n_z)]
        if online:
            parts.append(thd)
        return np.concatenate(parts), u, theta, A, np.asarray(dyn.M, dtype=float), meas

    def fun(t: float, x: Array) -> Array:
        return evaluate(t, x)[0]

    jac_fev = [0]
    sqrt_eps = np.sqrt(np.finfo(float).eps)

    def jac(t: float, x: Array) -> Array:
        f0 = fun(t, x)
        J = np.empty((N, N))
        for j in range(N):
            h = sqrt_eps * max(abs(x[j]), 1.0)
            xp = x.copy()
            xp[j] += h
            J[:, j] = (fun(t, xp) - f0) / (xp[j] - x[j])
        J[:n, :] = 0.0  # d q / dt = q̇: exact block
        J[:n, n:2 * n] = np.eye(n)
        jac_fev[0] += N + 1
        return J

    try:
        f_start = fun(0.0, x0)
    except _Stop as exc:
        raise ModelError(f"non-finite or singular initial state: {exc}") from None
    if not np.all(np.isfinite(f_start)) or not np.all(np.isfinite(x0)):
        raise ModelError("non-finite initial state")
    if valid is not None and not bool(valid(q0)):
        raise ModelError(f"initial configuration q0 = {q0.tolist()} is outside the model's validity")

    grid = _output_grid(t_end, st.output_dt)
    switches = _switch_times(schedule, controller, t_end)
    bounds = np.concatenate([[0.0], switches, [t_end]])
    ts: list[float] = [0.0]
    xs: list[Array] = [x0.copy()]
    gi = 1  # next grid index to fill
    stats = {"steps": 0, "nfev": 0, "njev": 0, "nlu": 0}
    status, message = "success", "reached t_end"
    x, t_reached = x0.copy(), 0.0
    extra = {} if st.first_step is None else {"first_step": st.first_step}
    bar = _progress_bar(progress, t_end)
    start = time.perf_counter()
    restarts = 0
    fallback_times: list[float] = []
    notes: list[str] = []

    def run_segment(method: str, t_a: float, t_b: float, x_a: Array) -> tuple[str, str]:
        """Integrate [t_a, t_b] from x_a with ``method`` on the local time s = t − t_a; store grid samples.

        Why the local origin: scipy's BDF and Radau refuse steps below 10 ulp(t) ("Required step size is
        less than spacing between numbers"). After a target step the fast velocity modes of a stiff closed
        loop (rates ~ K_D Aᵀ M⁻¹ A, up to ~1e12 s⁻¹ on the soft arm with 1000× gains) have a boundary layer
        that the error control resolves with first steps ~1e-15 s: possible at t = 0 (ulp ~ 1e-323), not at
        t = 2 s (10 ulp = 4.4e-15 s) or t = 60 s (7.1e-14 s). With s starting at 0 every segment gets the
        same resolution as the first one.
        """
        nonlocal gi, x, t_reached
        fun_s = lambda s_, x_: fun(t_a + s_, x_)  # noqa: E731
        jac_s = (lambda s_, x_: jac(t_a + s_, x_)) if st.jacobian == "fd" else None  # noqa: E731
        solver = _SOLVERS[method](fun_s, 0.0, x_a, t_b - t_a, rtol=st.rtol, atol=st.atol, max_step=st.max_step,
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
                if valid is not None and not bool(valid(xn[:n])):
                    return "invalid", f"state outside the model's validity at t = {t_sol:.6g}"
                stats["steps"] += 1
                t_now = t_b if solver.status == "finished" else t_sol
                j = gi
                while j < grid.size and grid[j] <= t_now + 1e-12 * max(1.0, t_end):
                    j += 1
                if j > gi:
                    dense = solver.dense_output()
                    for tk in grid[gi:j]:
                        ts.append(float(tk))
                        xs.append(xn.copy() if tk >= t_now else
                                  np.asarray(dense(min(tk, t_now) - t_a), dtype=float))
                    gi = j
                x, t_reached = xn.copy(), t_now
                bar.update(t_now - t_prev)
        except _Stop as exc:
            return exc.status, str(exc)
        finally:
            stats["nfev"] += int(solver.nfev)
            stats["njev"] += int(solver.njev)
            stats["nlu"] += int(solver.nlu)
        return "success", "reached t_end"

    try:
        for seg in range(len(bounds) - 1):
            t_a, t_b = float(bounds[seg]), float(bounds[seg + 1])
            t_cap[0] = t_b  # left limit at the segment's end (also at t_end, should a target start there)
            if seg > 0:
                restarts += 1
            x_a, kept, gi_a = x.copy(), len(ts), gi
            status, message = run_segment(st.method, t_a, t_b, x_a)
            if status == "failed" and st.fallback is not None and st.fallback != st.method:
                # retry the whole segment from its start with the other implicit solver; say so
                notes.append(f"{st.method} {message} (segment {t_a:g}–{t_b:g} s); retried with {st.fallback}")
                fallback_times.append(t_a)
                del ts[kept:], xs[kept:]
                gi, x, t_reached = gi_a, x_a, t_a
                bar.n = t_a
                status, message = run_segment(st.fallback, t_a, t_b, x_a)
            if status != "success":
                break
        if notes:
            message = f"{message}; " + "; ".join(notes)
    finally:
        bar.close()
    wall = time.perf_counter() - start

    # --- post-processing on the stored samples
    t0p = time.perf_counter()
    n_calls = counter["rhs"]
    T = np.array(ts)
    X = np.array(xs).reshape(-1, N)
    k = T.size
    t_cap[0] = np.inf
    starts = np.array([float(tg.t_start) for tg in schedule.targets])
    tidx = np.maximum(0, np.searchsorted(starts, T, side="right") - 1)
    theta_ad_all = np.stack([np.asarray(tg.theta_ad, dtype=float).reshape(-1)[:m] for tg in schedule.targets])
    U_arr = np.empty((k, m))
    TH = np.empty((k, m))
    Ms = np.empty((k, n, n))
    As = np.empty((k, n, m))
    limits = getattr(controller, "limits", None)
    unclipped = None  # the same controller without limits: its output tells whether u was saturated
    if limits is not None and dataclasses.is_dataclass(controller) and hasattr(limits, "bounds"):
        u_lo, u_hi = (np.asarray(b, dtype=float) for b in limits.bounds(m))
        unclipped = dataclasses.replace(controller, limits=type(limits)(None, None))  # type: ignore[type-var]
    sat = np.zeros((k, m), dtype=np.int8)
    for i in range(k):
        try:
            _, U_arr[i], TH[i], As[i], Ms[i], meas = evaluate(float(T[i]), X[i])
        except _Stop:  # keep the sample; its outputs are undefined
            U_arr[i], TH[i], As[i], Ms[i] = np.nan, np.nan, np.nan, np.nan
            continue
        if unclipped is not None:
            raw = np.asarray(unclipped(meas, X[i, i_z:i_o])[0], dtype=float).reshape(m)
            sat[i] = (raw < u_lo) | (raw > u_hi)
    Q, QD = X[:, :n], X[:, n:2 * n]
    kinetic = 0.5 * np.einsum("ki,kij,kj->k", QD, Ms, QD)
    pot = np.array([float(system.potential(q)) for q in Q]) if system.potential is not None else np.full(k, np.nan)
    H = kinetic + pot
    p_in = np.einsum("ki,kij,kj->k", QD, As, U_arr)
    if system.damping_matrix is not None:
        Ds = np.stack([np.asarray(system.damping_matrix(q), dtype=float) for q in Q])
        p_diss = np.einsum("ki,kij,kj->k", QD, Ds, QD)
    else:
        p_diss = np.full(k, np.nan)
    tip = None
    if system.extras and "tip_pose" in system.extras:
        tip = np.stack([np.asarray(system.extras["tip_pose"](q), dtype=float)[:3, 3] for q in Q])
    lyap = None
    if getattr(controller, "name", "") == "pd_plus" and all(hasattr(controller, a) for a in ("u_ff", "K_P", "theta_ad")):
        e = np.asarray(controller.theta_ad)[tidx] - TH  # type: ignore[attr-defined]
        uff = np.asarray(controller.u_ff)[tidx]  # type: ignore[attr-defined]
        K_P = np.asarray(controller.K_P)  # type: ignore[attr-defined]
        lyap = H + np.einsum("ki,ki->k", uff, e) + 0.5 * np.einsum("ki,ij,kj->k", e, K_P, e)
    post = time.perf_counter() - t0p
    return SimResult(
        t=T, q=Q.copy(), qdot=QD.copy(), z=X[:, i_z:i_o].copy(), theta_a=TH, theta_a_target=theta_ad_all[tidx],
        target_index=tidx.astype(np.int64), u=U_arr, u_lower=None if unclipped is None else u_lo,
        u_upper=None if unclipped is None else u_hi, saturated=None if unclipped is None else sat, tip=tip,
        energy=H, lyapunov=lyap, input_power=p_in,
        dissipated_power=p_diss, target_times=starts, segment_times=bounds[:-1].copy(),
        fallback_times=np.array(fallback_times, dtype=float), t_reached=float(t_reached),
        status=status, message=message, controller=str(getattr(controller, "name", type(controller).__name__)),
        theta_a_mode=theta_a_mode, theta_a_source="online" if online else ("dynamics" if use_model_y else "y_fn"),
        method=st.method, steps=stats["steps"], nfev=stats["nfev"], njev=stats["njev"],
        nlu=stats["nlu"], jac_fev=jac_fev[0], dynamics_calls=n_calls, restarts=restarts,
        wall_time=wall, postprocess_time=post,
    )


__all__ = ["STATUSES", "SOLVER_KEYS", "THETA_A_MODES", "SimResult", "SolverSettings", "simulate", "solver_settings"]

"""The shipped controllers of Sec. VII: PD+ (23), P-satI-D (24), q-space PD+ (25) and open loop.

Each factory ``factory(cfg, system, schedule, gains) -> Controller`` is registered with
:func:`collocate.control.contract.register_controller`. Controllers see only a
:class:`~collocate.control.contract.Measurement` and their integral state z; everything that depends on the target
(θ_ad, u_ff, A⁺(q_d)∇U(q_d)) is computed once in the factory, so a call is a handful of small matrix-vector
products (they run inside a stiff integrator). Nothing depends on the kind of model.

Controller config keys (common to all; other keys, e.g. the gains, are ignored here):

``u_min``, ``u_max``
    Optional input limits (N), a scalar or a list of m numbers (null: no limit). Every controller clips
    its output componentwise, u ← min(max(u, u_min), u_max), with these limits intersected with the
    model's physical ones (:attr:`collocate.core.system.System.input_bounds`: a tendon only pulls, u ≥ 0).
``respect_actuator_limits``
    true (default): apply the model's input bounds as above; false: only ``u_min``/``u_max`` (the
    unconstrained run, tendons may push).
``anti_windup``, ``anti_windup_band`` (``p_sati_d``)
    ``none`` (default, the paper's law: the integral keeps integrating tanh(θ̃_a) while saturated) or
    ``clamp`` (conditional integration, see :class:`PSatID`); the band (units of u, null: 1e-3 max(1, |limit|))
    over which the integration is switched off.
``z0`` (``p_sati_d``)
    Initial integral state: omitted/null → 0; a scalar or list of m numbers; ``"feedforward"`` →
    z0 = γ K_I⁻¹ u_ff of the first target (the integral starts at the holding input).
``reference`` (``pd_plus_q``)
    ``"requested"`` (default): the configuration a ``q_d`` schedule step asked for
    (:attr:`collocate.control.certificate.ScheduledTarget.q_requested`, as in the paper's Sec. VII), the equilibrium
    q_d of the target otherwise; ``"equilibrium"``: always the target's q_d.
``u``, ``steps`` (``open_loop``)
    Constant inputs ``u: [...]`` (m numbers), or a schedule ``steps: [{t: 0.0, u: [...]}, ...]``;
    neither: the feedforward u_ff of each target of the schedule.
"""

from __future__ import annotations

import bisect
from dataclasses import dataclass, field
from typing import Any, Callable, Mapping

import numpy as np

from collocate.control.contract import Controller, Gains, Measurement, Schedule
from collocate.core.registry import Registry
from collocate.core.settings import ConfigError, config_vector, to_plain
from collocate.core.system import System
from collocate.theory.potential import actuation_matrix, potential_gradient

Array = np.ndarray

ControllerFactory = Callable[[Mapping[str, Any], System, Schedule, Gains], Controller]
_CONTROLLERS: Registry[ControllerFactory] = Registry("controller")
#: Decorator registering a controller factory ``factory(cfg, system, schedule, gains)`` under a name.
register_controller = _CONTROLLERS.register

_EMPTY = np.zeros(0)
_EMPTY.setflags(write=False)


@dataclass(frozen=True)
class InputLimits:
    """Componentwise limits u_min ≤ u ≤ u_max ((m,) arrays with ±inf for no limit), or none at all."""

    lower: Array | None
    upper: Array | None

    def apply(self, u: Array) -> Array:
        """u clipped to the limits (u itself when there are none)."""
        if self.lower is None and self.upper is None:
            return u
        return np.clip(u, self.lower, self.upper)

    def bounds(self, m: int) -> tuple[Array, Array]:
        """(lower, upper) as (m,) arrays, ±inf where there is no limit."""
        lo = np.full(m, -np.inf) if self.lower is None else np.asarray(self.lower, dtype=float)
        hi = np.full(m, np.inf) if self.upper is None else np.asarray(self.upper, dtype=float)
        return lo, hi


def input_limits(cfg: Mapping[str, Any], m: int, physical: Array | None = None) -> InputLimits:
    """The controller's limits: ``u_min`` / ``u_max`` (scalar or list of m; null or absent: no limit)
    intersected with the model's physical bounds.

    Parameters
    ----------
    cfg : mapping
        Controller config.
    m : int
        Number of inputs.
    physical : (m, 2) array or None
        The model's input bounds (:attr:`collocate.core.system.System.input_bounds`, e.g. [0, ∞) per tendon),
        already dropped by the caller when ``respect_actuator_limits`` is false (see :func:`physical_bounds`).

    Raises
    ------
    ValueError
        u_min > u_max; ConfigError (a ValueError) for an empty intersection with the physical bounds.
    """

    def side(key: str) -> Array | None:
        v = cfg.get(key)
        if v is None:
            return None
        arr = np.broadcast_to(np.asarray(v, dtype=float), (m,)).copy() if np.ndim(v) == 0 else config_vector(v, m, key)
        return arr

    lo, hi = side("u_min"), side("u_max")
    if lo is not None and hi is not None and np.any(lo > hi):
        raise ConfigError(f"controller: u_min {lo.tolist()} exceeds u_max {hi.tolist()}")
    if physical is not None:
        b = np.asarray(physical, dtype=float).reshape(m, 2)
        lo = b[:, 0].copy() if lo is None else np.maximum(lo, b[:, 0])
        hi = b[:, 1].copy() if hi is None else np.minimum(hi, b[:, 1])
        if np.any(lo > hi):
            bad = [j + 1 for j in np.nonzero(lo > hi)[0]]
            raise ConfigError(f"controller: u_min/u_max exclude every input the actuators allow (inputs {bad}); "
                             "fix u_min/u_max or set controller.respect_actuator_limits=false")
        lo = None if np.all(np.isneginf(lo)) else lo
        hi = None if np.all(np.isposinf(hi)) else hi
    for a in (lo, hi):
        if a is not None:
            a.setflags(write=False)
    return InputLimits(lo, hi)


def physical_bounds(cfg: Mapping[str, Any], system: System) -> Array | None:
    """The model's input bounds unless ``respect_actuator_limits`` is false (then None: unconstrained)."""
    respect = cfg.get("respect_actuator_limits", True)
    if not isinstance(respect, bool):
        raise ConfigError(f"controller.respect_actuator_limits must be true or false, got {respect!r}")
    return system.input_bounds if respect else None


def _limits(cfg: Mapping[str, Any], system: System) -> InputLimits:
    return input_limits(cfg, system.m, physical_bounds(cfg, system))


#: Anti-windup modes of the P-satI-D (24) (``controller.anti_windup``).
ANTI_WINDUP: tuple[str, ...] = ("none", "clamp")


def _stack(schedule: Schedule, attr: str) -> Array:
    return np.stack([np.asarray(getattr(tg, attr), dtype=float) for tg in schedule.targets])


@dataclass(frozen=True)
class _Scheduled:
    """Common part: target start times and the index of the active target."""

    starts: tuple[float, ...]

    def _i(self, t: float) -> int:
        return max(0, bisect.bisect_right(self.starts, t) - 1)


@dataclass(frozen=True)
class PDPlus(_Scheduled):
    """PD+ with feedforward in actuation coordinates, eq. (23): u = u_ff + K_P(θ_ad − θ_a) − K_D θ̇_a.

    Attributes
    ----------
    theta_ad, u_ff : (T, m) arrays
        Per target.
    K_P, K_D : (m, m) arrays
    limits : InputLimits
    """

    theta_ad: Array = field(repr=False)
    u_ff: Array = field(repr=False)
    K_P: Array = field(repr=False)
    K_D: Array = field(repr=False)
    limits: InputLimits
    name: str = "pd_plus"
    n_z: int = 0
    z0: Array = field(repr=False, default_factory=lambda: _EMPTY)

    def __call__(self, meas: Measurement, z: Array) -> tuple[Array, Array]:
        i = self._i(meas.t)
        u = self.u_ff[i] + self.K_P @ (self.theta_ad[i] - meas.theta_a) - self.K_D @ meas.theta_a_dot
        return self.limits.apply(u), _EMPTY

    def lyapunov(self, meas: Measurement, z: Array, energy: float) -> float:
        """V = H − u_ffᵀ(θ_a − θ_ad) + ½ θ̃_aᵀK_P θ̃_a (J), θ̃_a = θ_ad − θ_a, with the active target's θ_ad
        and u_ff: V̇ = −q̇ᵀDq̇ − θ̇_aᵀK_Dθ̇_a ≤ 0 between target steps (Cor. 2; the potential part is
        :func:`collocate.control.certificate.shaped_potential`); it jumps at target steps."""
        i = self._i(meas.t)
        e = self.theta_ad[i] - meas.theta_a
        return float(energy + self.u_ff[i] @ e + 0.5 * e @ self.K_P @ e)


@dataclass(frozen=True)
class PSatID(_Scheduled):
    """P-satI-D, eq. (24), in the paper's form

        u = K_P θ̃_a − K_D θ̇_a + (K_I/γ) z,   ż = tanh(θ̃_a),   θ̃_a = θ_ad − θ_a,

    i.e. z = ∫₀ᵗ tanh(θ̃_a) (n_z = m). No model term: at steady state (K_I/γ) z equals the holding input.

    Attributes
    ----------
    theta_ad : (T, m) array
    K_P, K_D : (m, m) arrays
    K_I_over_gamma : (m, m) array
        K_I / γ.
    z0 : (m,) array
        Initial integral state.
    anti_windup : {"none", "clamp"}
        "none": the paper's law, z integrates tanh(θ̃_a) whatever the limits do. "clamp": conditional
        integration, ż_j = 0 while input j is saturated (its unclipped value beyond a limit by more than
        the band) and the integral term's rate ((K_I/γ) tanh(θ̃_a))_j pushes it further out; across the
        band ż_j is scaled linearly from 1 to 0. A hard switch would make the right-hand side
        discontinuous and chatter where the unclipped input sits on the limit (BDF then fails with
        "Required step size is less than spacing between numbers", measured on the 1-DOF test system);
        the band makes it Lipschitz. Component j of z is paired with input j, exact for a diagonal K_I
        (the shipped gains). Learned from Åström & Hägglund, "Advanced PID Control" (2006), Sec. 3.5
        (conditional integration); no code copied.
    band_lower, band_upper : (m,) arrays
        Width of the band beyond each limit (units of u): ``anti_windup_band`` or 1e-3 max(1, |limit|).
    """

    theta_ad: Array = field(repr=False)
    K_P: Array = field(repr=False)
    K_D: Array = field(repr=False)
    K_I_over_gamma: Array = field(repr=False)
    limits: InputLimits
    name: str = "p_sati_d"
    n_z: int = 0
    z0: Array = field(repr=False, default_factory=lambda: _EMPTY)
    anti_windup: str = "none"
    band_lower: Array = field(repr=False, default_factory=lambda: _EMPTY)
    band_upper: Array = field(repr=False, default_factory=lambda: _EMPTY)

    def __call__(self, meas: Measurement, z: Array) -> tuple[Array, Array]:
        e = self.theta_ad[self._i(meas.t)] - meas.theta_a
        u_raw = self.K_P @ e - self.K_D @ meas.theta_a_dot + self.K_I_over_gamma @ z
        u = self.limits.apply(u_raw)
        zd = np.tanh(e)
        if self.anti_windup == "clamp" and not (self.limits.lower is None and self.limits.upper is None):
            lo, hi = self.limits.bounds(u.size)
            push = self.K_I_over_gamma @ zd  # rate of the integral term of each input
            # gate ρ ∈ [0, 1]: 1 inside the limits, falling linearly to 0 over the band beyond a limit the
            # integral pushes against (continuous, so the stiff solver needs no switching logic)
            up = np.clip((hi + self.band_upper - u_raw) / self.band_upper, 0.0, 1.0)
            down = np.clip((u_raw - (lo - self.band_lower)) / self.band_lower, 0.0, 1.0)
            zd = zd * np.where(push > 0, up, np.where(push < 0, down, 1.0))
        return u, zd


@dataclass(frozen=True)
class PDPlusQ(_Scheduled):
    """PD+ in configuration space, eq. (25):

        u = −A⁺(q_d) (∂L_q(q_d, 0)/∂q)ᵀ + Aᵀ(q)[k_P(q_d − q) − k_D q̇]
          =  A⁺(q_d) ∇U(q_d)           + Aᵀ(q)[k_P(q_d − q) − k_D q̇]

    (L = T − U, so ∂L/∂q = −∂U/∂q at rest). A(q) is the measured one; A⁺(q_d)∇U(q_d) is precomputed.

    Attributes
    ----------
    q_d : (T, n) array
    u_ff : (T, m) array
        A⁺(q_d)∇U(q_d) per target.
    k_P, k_D : float
    """

    q_d: Array = field(repr=False)
    u_ff: Array = field(repr=False)
    k_P: float
    k_D: float
    limits: InputLimits
    name: str = "pd_plus_q"
    n_z: int = 0
    z0: Array = field(repr=False, default_factory=lambda: _EMPTY)

    def __call__(self, meas: Measurement, z: Array) -> tuple[Array, Array]:
        i = self._i(meas.t)
        u = self.u_ff[i] + meas.A.T @ (self.k_P * (self.q_d[i] - meas.q) - self.k_D * meas.qdot)
        return self.limits.apply(u), _EMPTY


@dataclass(frozen=True)
class OpenLoop(_Scheduled):
    """Open loop: u = u_k on [t_k, t_{k+1}) (a constant input is one step at t = 0).

    Attributes
    ----------
    u : (K, m) array
    """

    u: Array = field(repr=False)
    limits: InputLimits
    name: str = "open_loop"
    n_z: int = 0
    z0: Array = field(repr=False, default_factory=lambda: _EMPTY)

    def __call__(self, meas: Measurement, z: Array) -> tuple[Array, Array]:
        return self.limits.apply(self.u[self._i(meas.t)].copy()), _EMPTY


def _starts(schedule: Schedule) -> tuple[float, ...]:
    return tuple(float(tg.t_start) for tg in schedule.targets)


def _frozen(a: Array) -> Array:
    a = np.array(a, dtype=float)
    a.setflags(write=False)
    return a


@register_controller("pd_plus")
def pd_plus(cfg: Mapping[str, Any], system: System, schedule: Schedule, gains: Gains) -> PDPlus:
    """PD+ with feedforward (23); needs the schedule's u_ff (from the model, computed once per target)."""
    cfg = to_plain(cfg)
    return PDPlus(
        starts=_starts(schedule), theta_ad=_frozen(_stack(schedule, "theta_ad")), u_ff=_frozen(_stack(schedule, "u_ff")),
        K_P=_frozen(gains.K_P), K_D=_frozen(gains.K_D), limits=_limits(cfg, system),
    )


@register_controller("p_sati_d")
def p_sati_d(cfg: Mapping[str, Any], system: System, schedule: Schedule, gains: Gains) -> PSatID:
    """P-satI-D (24) (model-free law; the schedule supplies θ_ad only, u_ff only for ``z0: feedforward``)."""
    cfg = to_plain(cfg)
    m = system.m
    z0_cfg = cfg.get("z0")
    if z0_cfg is None:
        z0 = np.zeros(m)
    elif isinstance(z0_cfg, str) and z0_cfg == "feedforward":
        z0 = gains.gamma * np.linalg.solve(gains.K_I, np.asarray(schedule.targets[0].u_ff, dtype=float))
    else:
        z0 = np.full(m, float(z0_cfg)) if np.ndim(z0_cfg) == 0 else config_vector(z0_cfg, m, "z0")
    anti_windup = str(cfg.get("anti_windup") or "none")
    if anti_windup not in ANTI_WINDUP:
        raise ConfigError(f"controller.anti_windup must be one of {', '.join(ANTI_WINDUP)}, got {anti_windup!r}")
    limits = _limits(cfg, system)
    lo, hi = limits.bounds(m)
    band_cfg = cfg.get("anti_windup_band")
    if band_cfg is not None and not float(band_cfg) > 0:
        raise ConfigError(f"controller.anti_windup_band must be > 0 (units of u), got {band_cfg!r}")

    def band(limit: Array) -> Array:
        if band_cfg is not None:
            return np.full(m, float(band_cfg))
        return 1e-3 * np.maximum(1.0, np.where(np.isfinite(limit), np.abs(limit), 1.0))

    return PSatID(
        starts=_starts(schedule), theta_ad=_frozen(_stack(schedule, "theta_ad")), K_P=_frozen(gains.K_P),
        K_D=_frozen(gains.K_D), K_I_over_gamma=_frozen(np.asarray(gains.K_I, dtype=float) / gains.gamma),
        limits=limits, n_z=m, z0=_frozen(z0), anti_windup=anti_windup, band_lower=_frozen(band(lo)),
        band_upper=_frozen(band(hi)),
    )


@register_controller("pd_plus_q")
def pd_plus_q(cfg: Mapping[str, Any], system: System, schedule: Schedule, gains: Gains) -> PDPlusQ:
    """q-space PD+ (25); A⁺(q_d)∇U(q_d) once per target."""
    cfg = to_plain(cfg)
    ref = str(cfg.get("reference", "requested"))
    if ref not in ("requested", "equilibrium"):
        raise ConfigError(f"pd_plus_q: reference must be 'requested' or 'equilibrium', got {ref!r}")
    qs = []
    for tg in schedule.targets:
        q_req = getattr(tg, "q_requested", None)
        qs.append(np.asarray(q_req if (ref == "requested" and q_req is not None) else tg.q_d, dtype=float))
    u_ff = [np.linalg.pinv(actuation_matrix(system, q)) @ potential_gradient(system, q) for q in qs]
    return PDPlusQ(
        starts=_starts(schedule), q_d=_frozen(np.stack(qs)), u_ff=_frozen(np.stack(u_ff)),
        k_P=float(gains.k_P), k_D=float(gains.k_D), limits=_limits(cfg, system),
    )


@register_controller("open_loop")
def open_loop(cfg: Mapping[str, Any], system: System, schedule: Schedule, gains: Gains) -> OpenLoop:
    """Open loop: ``u`` constant, ``steps`` scheduled, or the schedule's feedforward."""
    cfg = to_plain(cfg)
    m = system.m
    if cfg.get("u") is not None and cfg.get("steps") is not None:
        raise ConfigError("open_loop: give either u or steps, not both")
    if cfg.get("u") is not None:
        starts, U = (0.0,), config_vector(cfg["u"], m, "open_loop.u")[None, :]
    elif cfg.get("steps") is not None:
        steps = sorted(cfg["steps"], key=lambda s: float(s["t"]))
        if not steps or float(steps[0]["t"]) != 0.0:
            raise ConfigError("open_loop.steps: the first step must start at t = 0")
        starts = tuple(float(s["t"]) for s in steps)
        U = np.stack([config_vector(s["u"], m, f"open_loop.steps t = {s['t']}: u") for s in steps])
    else:
        starts, U = _starts(schedule), _stack(schedule, "u_ff")
    return OpenLoop(starts=starts, u=_frozen(U), limits=_limits(cfg, system))


__all__ = ["ANTI_WINDUP", "InputLimits", "OpenLoop", "PDPlus", "PDPlusQ", "PSatID", "input_limits", "open_loop",
           "p_sati_d", "pd_plus", "pd_plus_q", "physical_bounds"]


def controllers() -> Mapping[str, ControllerFactory]:
    """Read-only view of the registered controllers (the shipped ones are defined in this module)."""
    return _CONTROLLERS.view()

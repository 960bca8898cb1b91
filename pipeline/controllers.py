"""The shipped controllers of Sec. VII: PD+ (23), P-satI-D (24), q-space PD+ (25) and open loop.

Each factory ``factory(cfg, system, schedule, gains) -> Controller`` is registered with
:func:`collocate.control.register_controller`. Controllers see only a
:class:`~collocate.control.Measurement` and their integral state z; everything that depends on the target
(θ_ad, u_ff, A⁺(q_d)∇U(q_d)) is computed once in the factory, so a call is a handful of small matrix-vector
products (they run inside a stiff integrator). Nothing depends on the kind of model.

Controller config keys (common to all; other keys, e.g. the gains, are ignored here):

``u_min``, ``u_max``
    Optional input limits (N), a scalar or a list of m numbers (null: no limit). Every controller clips
    its output componentwise, u ← min(max(u, u_min), u_max); e.g. ``u_min: 0`` for tendons that only pull.
    The P-satI-D integral keeps integrating tanh(θ̃_a) while saturated (no anti-windup: the paper's law).
``z0`` (``p_sati_d``)
    Initial integral state: omitted/null → 0; a scalar or list of m numbers; ``"feedforward"`` →
    z0 = γ K_I⁻¹ u_ff of the first target (the integral starts at the holding input).
``reference`` (``pd_plus_q``)
    ``"requested"`` (default): the configuration a ``q_d`` schedule step asked for
    (:attr:`collocate.gains.ScheduledTarget.q_requested`, as in the paper's Sec. VII), the equilibrium
    q_d of the target otherwise; ``"equilibrium"``: always the target's q_d.
``u``, ``steps`` (``open_loop``)
    Constant inputs ``u: [...]`` (m numbers), or a schedule ``steps: [{t: 0.0, u: [...]}, ...]``;
    neither: the feedforward u_ff of each target of the schedule.
"""

from __future__ import annotations

import bisect
from dataclasses import dataclass, field
from typing import Any, Mapping

import numpy as np

from collocate.control import Gains, Measurement, Schedule, register_controller
from collocate.gains import config_vector, actuation_matrix, potential_gradient
from collocate.settings import ConfigError
from collocate.system import System
from collocate.systems.yaml_system import to_plain

Array = np.ndarray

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


def input_limits(cfg: Mapping[str, Any], m: int) -> InputLimits:
    """Parse ``u_min`` / ``u_max`` (scalar or list of m; null or absent: no limit)."""

    def side(key: str) -> Array | None:
        v = cfg.get(key)
        if v is None:
            return None
        arr = np.broadcast_to(np.asarray(v, dtype=float), (m,)).copy() if np.ndim(v) == 0 else config_vector(v, m, key)
        return arr

    lo, hi = side("u_min"), side("u_max")
    if lo is not None and hi is not None and np.any(lo > hi):
        raise ConfigError(f"controller: u_min {lo.tolist()} exceeds u_max {hi.tolist()}")
    return InputLimits(lo, hi)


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
    """

    theta_ad: Array = field(repr=False)
    K_P: Array = field(repr=False)
    K_D: Array = field(repr=False)
    K_I_over_gamma: Array = field(repr=False)
    limits: InputLimits
    name: str = "p_sati_d"
    n_z: int = 0
    z0: Array = field(repr=False, default_factory=lambda: _EMPTY)

    def __call__(self, meas: Measurement, z: Array) -> tuple[Array, Array]:
        e = self.theta_ad[self._i(meas.t)] - meas.theta_a
        u = self.K_P @ e - self.K_D @ meas.theta_a_dot + self.K_I_over_gamma @ z
        return self.limits.apply(u), np.tanh(e)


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
        K_P=_frozen(gains.K_P), K_D=_frozen(gains.K_D), limits=input_limits(cfg, system.m),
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
    return PSatID(
        starts=_starts(schedule), theta_ad=_frozen(_stack(schedule, "theta_ad")), K_P=_frozen(gains.K_P),
        K_D=_frozen(gains.K_D), K_I_over_gamma=_frozen(np.asarray(gains.K_I, dtype=float) / gains.gamma),
        limits=input_limits(cfg, m), n_z=m, z0=_frozen(z0),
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
        k_P=float(gains.k_P), k_D=float(gains.k_D), limits=input_limits(cfg, system.m),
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
    return OpenLoop(starts=starts, u=_frozen(U), limits=input_limits(cfg, m))


__all__ = ["InputLimits", "OpenLoop", "PDPlus", "PDPlusQ", "PSatID", "input_limits", "open_loop", "p_sati_d",
           "pd_plus", "pd_plus_q"]

"""What every controller law shares: the registry, input limits and the scheduling helper.

A controller is one module of this package plus one ``conf/controller/<name>.yaml``: a frozen dataclass with
``name``, ``n_z``, ``z0``, ``__call__(meas, z) -> (u, ż)`` and, when the law has one, ``lyapunov(meas, z,
energy)`` (:class:`collocate.control.contract.Controller`), and a factory ``factory(cfg, system, schedule,
gains) -> Controller`` registered with :func:`register_controller`. Controllers see only a
:class:`~collocate.control.contract.Measurement` and their integral state z; everything that depends on the
target (θ_ad, u_ff, A⁺(q_d)∇U(q_d)) is computed once in the factory, so a call is a handful of small
matrix-vector products (they run inside a stiff integrator). Nothing depends on the kind of model.

Controller config keys (common to all; other keys, e.g. the gains, are ignored here):

``u_min``, ``u_max``
    Optional input limits (N), a scalar or a list of m numbers (null: no limit). Every controller clips
    its output componentwise, u ← min(max(u, u_min), u_max), with these limits intersected with the
    model's physical ones (:attr:`collocate.core.system.System.input_bounds`: a tendon only pulls, u ≥ 0).
``respect_actuator_limits``
    true (default): apply the model's input bounds as above; false: only ``u_min``/``u_max`` (the
    unconstrained run, tendons may push).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Callable, Mapping

import numpy as np

from collocate.control.contract import Controller, ControllerDerivatives, Gains, Schedule, active_index
from collocate.core.registry import Registry
from collocate.core.settings import ConfigError, config_vector
from collocate.core.system import System

Array = np.ndarray

ControllerFactory = Callable[[Mapping[str, Any], System, Schedule, Gains], Controller]
_CONTROLLERS: Registry[ControllerFactory] = Registry("controller")
#: Decorator registering a controller factory ``factory(cfg, system, schedule, gains)`` under a name.
register_controller = _CONTROLLERS.register

#: The empty integral state of laws without one (read-only).
EMPTY = np.zeros(0)
EMPTY.setflags(write=False)


def controllers() -> Mapping[str, ControllerFactory]:
    """Read-only view of the registered controllers (the shipped ones register when
    :mod:`collocate.control.laws` is imported, which importing this module does first)."""
    return _CONTROLLERS.view()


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

    def slope(self, u_raw: Array) -> Array:
        """∂ apply(u_raw)/∂u_raw: 1 where u_raw lies strictly inside its limits, 0 where it is clipped, (m,)."""
        if self.lower is None and self.upper is None:
            return np.ones(u_raw.shape)
        lo, hi = self.bounds(u_raw.size)
        return ((u_raw > lo) & (u_raw < hi)).astype(float)

    def bounds(self, m: int) -> tuple[Array, Array]:
        """(lower, upper) as (m,) arrays, ±inf where there is no limit."""
        lo = np.full(m, -np.inf) if self.lower is None else np.asarray(self.lower, dtype=float)
        hi = np.full(m, np.inf) if self.upper is None else np.asarray(self.upper, dtype=float)
        return lo, hi


def derivatives(m: int, n: int, n_z: int, **parts: Array) -> ControllerDerivatives:
    """A :class:`ControllerDerivatives` with the given parts and zeros elsewhere (shapes in its docstring)."""
    cols = {"dqdot": n, "dtheta": m, "dtheta_dot": m, "dz": n_z}
    return ControllerDerivatives(**{f"{out}_{c}": parts.get(f"{out}_{c}", np.zeros((rows, k)))
                                    for out, rows in (("du", m), ("dzd", n_z)) for c, k in cols.items()})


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


def limits_from_config(cfg: Mapping[str, Any], system: System) -> InputLimits:
    """The controller's limits from its config (``u_min``, ``u_max``, ``respect_actuator_limits``)."""
    return input_limits(cfg, system.m, physical_bounds(cfg, system))


@dataclass(frozen=True)
class Scheduled:
    """Common part of the scheduled laws: target (or input step) start times and the active index.

    Attributes
    ----------
    starts : tuple of float
        Start times (s), sorted; the first is 0.
    """

    starts: tuple[float, ...]

    def index(self, t: float) -> int:
        """Index of the step active at time t (right-continuous: at a start time the new step)."""
        return int(active_index(self.starts, t))


def stacked(schedule: Schedule, attr: str) -> Array:
    """(T, ·) array of one attribute of every target (``"theta_ad"``, ``"u_ff"``, ...)."""
    return np.stack([np.asarray(getattr(tg, attr), dtype=float) for tg in schedule.targets])


def frozen(a: Array) -> Array:
    """A read-only float copy of a (controllers are immutable)."""
    a = np.array(a, dtype=float)
    a.setflags(write=False)
    return a


__all__ = ["EMPTY", "ControllerFactory", "InputLimits", "Scheduled", "controllers", "derivatives", "frozen", "input_limits",
           "limits_from_config", "physical_bounds", "register_controller", "stacked"]

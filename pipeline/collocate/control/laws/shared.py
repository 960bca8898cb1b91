"""What every controller law shares: the registry, input limits and the scheduling helper.

A controller is one module of this package plus one ``conf/controller/<name>.yaml``: a frozen dataclass with
``name``, ``n_z``, ``z0``, ``__call__(meas, z) -> (u, ż)`` and, when the law has one, ``lyapunov(meas, z,
energy)`` (:class:`collocate.control.contract.Controller`), a small frozen settings dataclass with a
``parse(cfg, where)`` classmethod (the law's config section → typed settings, no model needed: the config
check calls it right after composition, so a bad value fails before any model is built) and a builder
``build(settings, system, schedule, gains) -> Controller``, registered together with
:func:`register_controller`. Laws without settings of their own take :class:`LimitSettings`. Controllers see only a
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
from collocate.core.settings import ConfigError, config_numbers, sized, to_plain
from collocate.core.system import System

Array = np.ndarray

#: A law's settings parser: (config section, its dotted path for messages) → typed settings.
SettingsParser = Callable[[Mapping[str, Any], str], Any]
#: A law's builder: (typed settings, system, schedule, gains) → controller; ``gains`` is None (and the
#: schedule may be empty) only for a law that reads neither, e.g. an open loop on its own inputs, which the
#: pipeline runs without a certificate.
ControllerBuilder = Callable[[Any, System, Schedule, Gains | None], Controller]


@dataclass(frozen=True)
class Law:
    """A registered controller law: how its config section is parsed and how the controller is built.

    Calling it parses and builds in one go (``law(cfg, system, schedule, gains)``); the stages parse at
    the edge (:attr:`settings`) and build later (:attr:`build`).
    """

    name: str
    settings: SettingsParser
    build: ControllerBuilder

    def __call__(self, cfg: Mapping[str, Any], system: System, schedule: Schedule, gains: Gains | None,
                 where: str = "controller") -> Controller:
        return self.build(self.settings(cfg, where), system, schedule, gains)


_CONTROLLERS: Registry[Law] = Registry("controller")

#: The empty integral state of laws without one (read-only).
EMPTY = np.zeros(0)
EMPTY.setflags(write=False)


def controllers() -> Mapping[str, Law]:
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
        # np.maximum / np.minimum, not np.clip: its wrapper cost 4× this call, made at every right-hand-side
        # evaluation. Same values as np.clip(u, lower, upper), ties (0.0 vs −0.0) and NaN included (tested)
        if self.lower is not None:
            u = np.maximum(u, self.lower)
        if self.upper is not None:
            u = np.minimum(u, self.upper)
        return u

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
    """A :class:`ControllerDerivatives` with the given parts and zeros elsewhere (shapes in its docstring), the
    direct q and A parts included: a law using this helper declares every dependence it has."""
    cols = {"dqdot": (n,), "dtheta": (m,), "dtheta_dot": (m,), "dz": (n_z,), "dq": (n,), "dA": (n, m)}
    return ControllerDerivatives(**{f"{out}_{c}": parts.get(f"{out}_{c}", np.zeros((rows, *k)))
                                    for out, rows in (("du", m), ("dzd", n_z)) for c, k in cols.items()})


def _limit(value: Any, where: str) -> float | tuple[float, ...] | None:
    return None if value is None else config_numbers(value, where)


@dataclass(frozen=True)
class LimitSettings:
    """The keys every controller section has: ``u_min``, ``u_max`` (a number or a list of m; None: no limit)
    and ``respect_actuator_limits`` (apply the model's input bounds too)."""

    u_min: float | tuple[float, ...] | None = None
    u_max: float | tuple[float, ...] | None = None
    respect_actuator_limits: bool = True

    @classmethod
    def parse(cls, cfg: Mapping[str, Any], where: str = "controller") -> LimitSettings:
        """The limit settings of a controller section (other keys are the law's or the gains')."""
        cfg = to_plain(cfg)
        respect = cfg.get("respect_actuator_limits", True)
        if not isinstance(respect, bool):
            raise ConfigError(f"{where}.respect_actuator_limits must be true or false, got {respect!r}")
        return cls(_limit(cfg.get("u_min"), f"{where}.u_min"), _limit(cfg.get("u_max"), f"{where}.u_max"), respect)

    def limits(self, system: System) -> InputLimits:
        """The limits the controller applies on ``system`` (:func:`input_limits` with :func:`physical_bounds`)."""
        return input_limits(self, system.m, physical_bounds(self, system))


def input_limits(settings: LimitSettings, m: int, physical: Array | None = None) -> InputLimits:
    """The controller's limits: ``u_min`` / ``u_max`` (scalar or list of m; None: no limit) intersected with
    the model's physical bounds.

    Parameters
    ----------
    settings : LimitSettings
        The controller's limit settings (:meth:`LimitSettings.parse`).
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
    lo = None if settings.u_min is None else sized(settings.u_min, m, "u_min")
    hi = None if settings.u_max is None else sized(settings.u_max, m, "u_max")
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


def physical_bounds(settings: LimitSettings, system: System) -> Array | None:
    """The model's input bounds unless ``respect_actuator_limits`` is false (then None: unconstrained)."""
    return system.input_bounds if settings.respect_actuator_limits else None


def register_controller(
    name: str, settings: SettingsParser = LimitSettings.parse
) -> Callable[[ControllerBuilder], ControllerBuilder]:
    """Decorator registering a controller builder ``build(settings, system, schedule, gains)`` under ``name``,
    with the parser of its settings (``settings(cfg, where)``; default :meth:`LimitSettings.parse`)."""

    def deco(build: ControllerBuilder) -> ControllerBuilder:
        _CONTROLLERS.register(name)(Law(name, settings, build))
        return build

    return deco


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


__all__ = ["EMPTY", "ControllerBuilder", "InputLimits", "Law", "LimitSettings", "Scheduled", "SettingsParser",
           "controllers", "derivatives", "frozen", "input_limits", "physical_bounds", "register_controller", "stacked"]

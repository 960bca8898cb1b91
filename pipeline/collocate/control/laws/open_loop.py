"""Open loop: scheduled or constant inputs, or the feedforward of the schedule's targets.

Config keys besides the common ones (:mod:`collocate.control.laws.shared`):

``u``, ``steps`` (``open_loop``)
    Constant inputs ``u: [...]`` (m numbers), or a schedule ``steps: [{t: 0.0, u: [...]}, ...]``;
    neither: the feedforward u_ff of each target of the schedule. With ``u`` or ``steps`` the law reads
    no target and no gain (:func:`has_own_inputs`), so the pipeline runs it without targets or certificate.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Mapping

import numpy as np

from collocate.control.contract import ControllerDerivatives, Gains, Measurement, Schedule
from collocate.control.laws.shared import (EMPTY, InputLimits, LimitSettings, Scheduled, derivatives, frozen,
                                           register_controller, stacked)
from collocate.core.settings import ConfigError, config_numbers, sized, to_plain
from collocate.core.system import System

Array = np.ndarray


@dataclass(frozen=True)
class OpenLoop(Scheduled):
    """Open loop: u = u_k on [t_k, t_{k+1}) (a constant input is one step at t = 0).

    Attributes
    ----------
    u : (K, m) array
    """

    u: Array = field(repr=False)
    limits: InputLimits
    name: str = "open_loop"
    n_z: int = 0
    z0: Array = field(repr=False, default_factory=lambda: EMPTY)

    def __call__(self, meas: Measurement, z: Array) -> tuple[Array, Array]:
        return self.limits.apply(self.u[self.index(meas.t)].copy()), EMPTY

    def derivatives(self, meas: Measurement, z: Array) -> ControllerDerivatives:
        """The input does not depend on the state: all zero."""
        return derivatives(self.u.shape[1], meas.qdot.size, 0)


def has_own_inputs(cfg: Mapping[str, Any]) -> bool:
    """An open-loop config with its own inputs (``u`` or ``steps``): it needs no schedule and no gains."""
    return cfg.get("u") is not None or cfg.get("steps") is not None


@dataclass(frozen=True)
class InputStep:
    """One step of an open-loop schedule: inputs ``u`` (a scalar or m numbers) from time ``t`` (s) on."""

    t: float
    u: float | tuple[float, ...]


@dataclass(frozen=True)
class OpenLoopSettings:
    """The ``open_loop`` config section, typed: its limits and either constant ``u`` or ``steps`` (neither:
    the schedule's feedforward)."""

    limits: LimitSettings
    u: float | tuple[float, ...] | None = None
    steps: tuple[InputStep, ...] | None = None

    @classmethod
    def parse(cls, cfg: Mapping[str, Any], where: str = "controller") -> OpenLoopSettings:
        """The settings of an ``open_loop`` section; steps sorted by time, the first at t = 0."""
        cfg = to_plain(cfg)
        if cfg.get("u") is not None and cfg.get("steps") is not None:
            raise ConfigError("open_loop: give either u or steps, not both")
        u = None if cfg.get("u") is None else config_numbers(cfg["u"], "open_loop.u")
        steps = None
        if cfg.get("steps") is not None:
            raw = cfg["steps"]
            if not isinstance(raw, list) or not all(isinstance(s, Mapping) and {"t", "u"} <= set(s) for s in raw):
                raise ConfigError(f"open_loop.steps: expected a list of {{t: ..., u: [...]}}, got {raw!r}")
            steps = tuple(sorted((InputStep(float(s["t"]), config_numbers(s["u"], f"open_loop.steps t = {s['t']}: u"))
                                  for s in raw), key=lambda s: s.t))
            if not steps or steps[0].t != 0.0:
                raise ConfigError("open_loop.steps: the first step must start at t = 0")
        return cls(LimitSettings.parse(cfg, where), u, steps)


@register_controller("open_loop", settings=OpenLoopSettings.parse)
def open_loop(settings: OpenLoopSettings, system: System, schedule: Schedule, gains: Gains | None) -> OpenLoop:
    """Open loop: ``u`` constant, ``steps`` scheduled, or the schedule's feedforward (``gains`` unused: None
    when the pipeline ran no certificate)."""
    m = system.m
    if settings.u is not None:
        starts, U = (0.0,), sized(settings.u, m, "open_loop.u", broadcast=False)[None, :]
    elif settings.steps is not None:
        starts = tuple(s.t for s in settings.steps)
        U = np.stack([sized(s.u, m, f"open_loop.steps t = {s.t}: u", broadcast=False) for s in settings.steps])
    elif not schedule.targets:
        raise ConfigError("open_loop: no inputs: give u or steps (or targets, whose holding inputs it then applies)")
    else:
        starts, U = schedule.starts, stacked(schedule, "u_ff")
    return OpenLoop(starts=starts, u=frozen(U), limits=settings.limits.limits(system))


__all__ = ["InputStep", "OpenLoop", "OpenLoopSettings", "has_own_inputs", "open_loop"]

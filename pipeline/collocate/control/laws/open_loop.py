"""Open loop: scheduled or constant inputs, or the feedforward of the schedule's targets.

Config keys besides the common ones (:mod:`collocate.control.laws.shared`):

``u``, ``steps`` (``open_loop``)
    Constant inputs ``u: [...]`` (m numbers), or a schedule ``steps: [{t: 0.0, u: [...]}, ...]``;
    neither: the feedforward u_ff of each target of the schedule.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Mapping

import numpy as np

from collocate.control.contract import ControllerDerivatives, Gains, Measurement, Schedule
from collocate.control.laws.shared import (EMPTY, derivatives, InputLimits, Scheduled, frozen, limits_from_config,
                                           register_controller, stacked)
from collocate.core.settings import ConfigError, config_vector, to_plain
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
        starts, U = schedule.starts, stacked(schedule, "u_ff")
    return OpenLoop(starts=starts, u=frozen(U), limits=limits_from_config(cfg, system))


__all__ = ["OpenLoop", "open_loop"]

"""Solver settings of the simulator and its uniform output grid.

The simulator drives scipy's implicit ``BDF`` or ``Radau`` solver objects step by step (see
:mod:`collocate.sim.simulation`); this module parses their config and lays out the output grid.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Mapping

import numpy as np
from scipy.integrate import BDF, Radau

from collocate.core.settings import ConfigError

Array = np.ndarray

#: The implicit solvers the simulator can drive, by config name.
SOLVERS = {"BDF": BDF, "Radau": Radau}

#: ``simulation.solver.method`` values: scipy's solvers and SUNDIALS CVODE (optional scikit-sundae,
#: :mod:`collocate.sim.cvode`; scipy's BDF when it is not installed).
METHODS: tuple[str, ...] = (*SOLVERS, "CVODE")

#: Most points of the uniform output grid (t_end / output_dt); each holds a state of 2n (+ controller) values.
MAX_OUTPUT_POINTS = 1_000_000

#: Jacobians the simulator can hand to the solver (``simulation.solver.jacobian``).
JACOBIANS: tuple[str, ...] = ("analytic", "fd", "scipy")

#: Keys of the solver config read by :func:`solver_settings`.
SOLVER_KEYS: tuple[str, ...] = ("method", "rtol", "atol", "max_step", "output_dt", "jacobian", "first_step",
                                 "fallback")


@dataclass(frozen=True)
class SolverSettings:
    """Parsed solver config.

    Attributes
    ----------
    method : {"BDF", "Radau", "CVODE"}
    rtol, atol : float
        Relative and absolute tolerances of the solver (atol in the units of each state component).
    max_step : float
        Largest step (s); inf for none.
    output_dt : float
        Spacing (s) of the uniform output grid.
    jacobian : {"analytic", "fd", "scipy"}
        The structured Jacobian (the model's ∂bias/∂q̇, one LU of M, forward differences only in q and of the
        controller; :meth:`collocate.sim.closed_loop.ClosedLoop.jacobian_analytic`), hand forward differences
        of the whole right-hand side (with the exact q̇ block), or scipy's ``num_jac``.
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
    jacobian: str = "analytic"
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
    if method not in METHODS:
        raise ConfigError(f"solver.method must be one of {sorted(METHODS)}, got {method!r}")
    jac = str(cfg.get("jacobian", d.jacobian))
    if jac not in JACOBIANS:
        raise ConfigError(f"solver.jacobian must be one of {', '.join(JACOBIANS)}, got {jac!r}")
    max_step = cfg.get("max_step", d.max_step)
    first = cfg.get("first_step", d.first_step)
    fallback = cfg.get("fallback", d.fallback)
    if fallback is not None and str(fallback) not in SOLVERS:
        raise ConfigError(f"simulation.solver.fallback must be one of {sorted(SOLVERS)} or null, got {fallback!r}")
    s = SolverSettings(
        method=method, rtol=float(cfg.get("rtol", d.rtol)), atol=float(cfg.get("atol", d.atol)),
        max_step=np.inf if max_step is None else float(max_step), output_dt=float(cfg.get("output_dt", d.output_dt)),
        jacobian=jac, first_step=None if first is None else float(first),
        fallback=None if fallback is None else str(fallback),
    )
    if not (s.rtol > 0 and s.atol > 0 and s.max_step > 0 and s.output_dt > 0):
        raise ConfigError(f"solver: rtol, atol, max_step and output_dt must be > 0, got {s}")
    return s


def checked_horizon(t_end: float, settings: SolverSettings) -> float:
    """t_end as a float after checking it is a positive, finite horizon with a grid of at most
    :data:`MAX_OUTPUT_POINTS` points (ConfigError otherwise)."""
    t_end = float(t_end)
    if not (t_end > 0 and np.isfinite(t_end)):
        raise ConfigError(f"simulation.t_end: must be a positive, finite horizon in seconds, got {t_end!r}")
    if t_end / settings.output_dt > MAX_OUTPUT_POINTS:
        raise ConfigError(
            f"simulation.solver.output_dt = {settings.output_dt:g} s gives {t_end / settings.output_dt:.3g} output "
            f"points over {t_end:g} s, more than {MAX_OUTPUT_POINTS:g}: choose a larger output_dt"
        )
    return t_end


def output_grid(t_end: float, dt: float) -> Array:
    """Uniform grid 0, dt, 2dt, ... ending exactly at t_end (the last interval shorter if dt ∤ t_end)."""
    k = int(np.floor(t_end / dt + 1e-9))
    grid = np.arange(k + 1) * dt
    if t_end - grid[-1] > 1e-9 * dt:
        grid = np.append(grid, t_end)
    else:
        grid[-1] = t_end
    return grid


__all__ = ["JACOBIANS", "MAX_OUTPUT_POINTS", "METHODS", "SOLVERS", "SOLVER_KEYS", "SolverSettings", "checked_horizon", "output_grid",
           "solver_settings"]

"""A shipped analytic system with its synthesis, certified gains and a controller: shared by the simulation
and plot tests (moved here from test_simulation.py so that tests do not import each other); and
:func:`certify`, :func:`target`, :func:`schedule`: the certificate and targets on config-shaped steps and
gains, parsed first (the library's numerics take only :class:`StepSpec` and :class:`GainSpec`)."""

from __future__ import annotations

from typing import Any

import numpy as np

from collocate.control.certificate import select_gains
from collocate.control.contract import Schedule, Target
from collocate.control.gain_report import GainReport
from collocate.control.gain_spec import parse_gains
from collocate.control.laws import controllers
from collocate.control.targets import build_schedule, make_target, parse_step, parse_steps
from collocate.core.system import System
from shipped_systems import synthesized

Array = np.ndarray

# One mass on a spring, force input: M = 1 kg, k = 1 N/m, c = 0.5 N s/m, A = 1, so y = q and u_ff = k θ_ad.
ONE_DOF: dict[str, Any] = {
    "name": "one_dof", "coordinates": ["x"], "parameters": {"k": 1.0, "c": 0.5},
    "mass_matrix": [["1"]], "potential_energy": "k/2*x**2", "damping_matrix": [["c"]],
    "actuation_matrix": [["1"]], "domain": {"x": [-3.0, 3.0]}, "reference": {"x": 0.0},
}


def certify(system: System, coords: Any, steps: Any, gains_cfg: Any, **kwargs: Any) -> GainReport:
    """:func:`select_gains` on config-shaped steps and gains, parsed first as the ``gains`` stage does."""
    return select_gains(system, coords, parse_steps(steps, system.n, system.m), parse_gains(gains_cfg, system.m),
                        **kwargs)


def target(system: System, coords: Any, step: Any, q_guess: Array | None = None) -> Target:
    """:func:`make_target` on one config-shaped step (parsed first)."""
    return make_target(system, coords, parse_step(step, system.n, system.m), q_guess)


def schedule(system: System, coords: Any, steps: Any) -> Schedule:
    """:func:`build_schedule` on config-shaped steps (parsed first)."""
    return build_schedule(system, coords, parse_steps(steps, system.n, system.m))


def setup(name: str, steps: list[dict], gains_cfg: dict, controller: str, domain: Array | None = None,
          cfg: dict | None = None) -> tuple[System, Any, Any, Any]:
    """The shipped system ``name``, its coordinates, the gains certified for ``steps`` and the controller."""
    system, synthesis = synthesized(name)
    syn = synthesis.coords
    report = certify(system, syn, steps, gains_cfg, samples=32, domain=domain)
    ctrl = controllers()[controller](cfg or {}, system, report.schedule, report.gains)
    return system, syn, report, ctrl

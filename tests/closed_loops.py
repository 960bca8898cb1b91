"""A shipped analytic system with its synthesis, certified gains and a controller: shared by the simulation
and plot tests (moved here from test_simulation.py so that tests do not import each other)."""

from __future__ import annotations

from typing import Any

import numpy as np

from collocate.control.certificate import select_gains
from collocate.control.laws import controllers
from collocate.core.system import System
from shipped_systems import synthesized

Array = np.ndarray

# One mass on a spring, force input: M = 1 kg, k = 1 N/m, c = 0.5 N s/m, A = 1, so y = q and u_ff = k θ_ad.
ONE_DOF: dict[str, Any] = {
    "name": "one_dof", "coordinates": ["x"], "parameters": {"k": 1.0, "c": 0.5},
    "mass_matrix": [["1"]], "potential_energy": "k/2*x**2", "damping_matrix": [["c"]],
    "actuation_matrix": [["1"]], "domain": {"x": [-3.0, 3.0]}, "reference": {"x": 0.0},
}


def setup(name: str, steps: list[dict], gains_cfg: dict, controller: str, domain: Array | None = None,
          cfg: dict | None = None) -> tuple[System, Any, Any, Any]:
    """The shipped system ``name``, its coordinates, the gains certified for ``steps`` and the controller."""
    system, synthesis = synthesized(name)
    syn = synthesis.coords
    report = select_gains(system, syn, steps, gains_cfg, samples=32, domain=domain)
    ctrl = controllers()[controller](cfg or {}, system, report.schedule, report.gains)
    return system, syn, report, ctrl

"""A controller is one module plus one YAML: a law defined here, registered, simulated through the same
registry and simulator as the shipped ones (the README's example in "Where to add")."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.integrate import simpson

from collocate.control.contract import Gains, Measurement, Schedule
from collocate.control.laws import controllers, register_controller
from collocate.control.laws.shared import EMPTY, InputLimits, LimitSettings, Scheduled, frozen
from collocate.core.system import System
from collocate.sim.simulation import simulate
from closed_loops import setup

Array = np.ndarray


@dataclass(frozen=True)
class Damping(Scheduled):
    """u = −K_D θ̇_a: pure damping in actuation coordinates; V = H, V̇ = −q̇ᵀDq̇ − θ̇_aᵀK_Dθ̇_a ≤ 0."""

    K_D: Array
    limits: InputLimits
    name: str = "damping_only"
    n_z: int = 0

    def __call__(self, meas: Measurement, z: Array) -> tuple[Array, Array]:
        return self.limits.apply(-self.K_D @ meas.theta_a_dot), EMPTY

    def lyapunov(self, meas: Measurement, z: Array, energy: float) -> float:
        return energy


@register_controller("damping_only")
def damping_only(settings: LimitSettings, system: System, schedule: Schedule, gains: Gains) -> Damping:
    return Damping(starts=schedule.starts, K_D=frozen(gains.K_D), limits=settings.limits(system))


def test_a_law_defined_outside_the_package_is_registered_and_its_lyapunov_function_reported() -> None:
    """On the double well (nonconvex U) from a displaced, moving start, V = H of the damping law never
    increases, strictly decreases, and its decrease is the dissipated work (power balance)."""
    assert "damping_only" in controllers()
    system, syn, report, ctrl = setup("double_well", [{"t": 0.0, "theta_a": [0.3]}], {"k_p": 20.0, "k_d": 4.0},
                                      "damping_only")
    assert isinstance(ctrl, Damping)
    q0 = np.asarray(system.reference, dtype=float) + 0.4
    r = simulate(system, ctrl, report.schedule, "closed_form", syn.y, q0, np.full(system.n, 0.5), 3.0,
                 {"rtol": 1e-10, "atol": 1e-12, "output_dt": 1e-3}, progress=False)
    assert r.status == "success" and r.controller == "damping_only" and r.lyapunov is not None
    np.testing.assert_array_equal(r.lyapunov, r.energy)
    V = r.lyapunov
    assert np.max(np.diff(V)) <= 1e-10 * np.max(np.abs(V))
    assert V[-1] < V[0] - 1e-2  # dissipating, not constant
    # the input's power is the damping's: q̇ᵀA u = −θ̇_aᵀK_Dθ̇_a ≤ 0 at every sample
    assert np.all(r.input_power <= 1e-12)
    work = simpson(r.dissipated_power - r.input_power, x=r.t)
    assert abs((V[0] - V[-1]) - work) <= 1e-6 * work, (V[0] - V[-1], work)

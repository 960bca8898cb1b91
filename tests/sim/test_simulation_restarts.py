"""Solver restarts at target steps: a local time origin per segment (scipy refuses steps below 10 ulp of its
time, which a stiff closed loop needs right after a late step) and the automatic retry with Radau."""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest
from scipy.integrate import BDF

from collocate.sim import simulation, solver
from collocate.control.laws import controllers
from collocate.theory.coordinates import synthesize
from collocate.theory.integrability import check_system
from collocate.sim.simulation import simulate
from collocate.models.registry import build_system
from closed_loops import ONE_DOF, certify

K, C, K_P = 1.0, 0.5, 10.0


def stiff(mass: float, k_d: float, t_step: float) -> tuple[Any, Any, Any]:
    """A 1e-9-kg mass on a spring under PD+ (23) with a large k_D: a fast velocity mode of rate k_D/mass
    (1e11-1e12 s⁻¹, like the soft arm's strain modes with 1000× gains) and a step 0 → 1 at ``t_step``."""
    cfg = {**ONE_DOF, "parameters": {"k": K, "c": C, "mm": mass}, "mass_matrix": [["mm"]]}
    system = build_system(cfg)
    syn = synthesize(system, check_system(system)).coords
    rep = certify(system, syn, [{"t": 0.0, "theta_a": [0.0]}, {"t": t_step, "theta_a": [1.0]}],
                  {"k_p": K_P, "k_d": k_d}, samples=8)
    return system, syn, rep


def exact(mass: float, k_d: float, t_step: float, t: float) -> float:
    """x(t) of m ẍ + (c + k_D) ẋ + (k + k_P) x = (k + k_P) θ_d from rest at x = 0, θ_d = 1 after t_step:
    x = 1 + a₁e^{s₁τ} + a₂e^{s₂τ}, s₁,₂ the roots of m s² + (c + k_D) s + (k + k_P) (stable quadratic
    formula: expm of the 1e12-stiff matrix loses the slow root), a₁ + a₂ = −1, a₁s₁ + a₂s₂ = 0."""
    b, k = C + k_d, K + K_P
    s1 = -(b + np.sqrt(b * b - 4.0 * mass * k)) / (2.0 * mass)  # fast
    s2 = k / (mass * s1)  # slow (product of the roots = k/m)
    a1 = s2 / (s1 - s2)
    a2 = -1.0 - a1
    tau = t - t_step
    return float(1.0 + a1 * np.exp(s1 * tau) + a2 * np.exp(s2 * tau))


@pytest.mark.parametrize("mass,k_d,t_step", [(1e-9, 1e3, 2.0), (1e-9, 1e2, 60.0)], ids=["2s", "60s"])
def test_bdf_restarts_after_a_late_step_on_a_stiff_loop(mass: float, k_d: float, t_step: float) -> None:
    """Without the local time origin BDF stopped at t_step: 'Required step size is less than spacing between
    numbers' (measured, both cases); now it succeeds with no fallback and matches the exact solution."""
    system, syn, rep = stiff(mass, k_d, t_step)
    ctrl = controllers()["pd_plus"]({}, system, rep.schedule, rep.gains)
    t_end = t_step + 1.0
    r = simulate(system, ctrl, rep.schedule, "closed_form", syn.y, system.reference, np.zeros(1), t_end,
                 {"method": "BDF", "fallback": None, "rtol": 1e-9, "atol": 1e-12}, progress=False)
    assert r.status == "success", r.message
    assert r.fallback_times.size == 0 and r.restarts == 1
    x_ref = exact(mass, k_d, t_step, t_end)
    assert r.q[-1, 0] == pytest.approx(x_ref, rel=1e-5)
    assert r.t[-1] == t_end and np.all(np.diff(r.t) > 0)


class _FailingBDF(BDF):
    """BDF that fails as soon as the mass has moved past 0.3 (i.e. after the target step)."""

    def _step_impl(self) -> tuple[bool, str | None]:
        if self.y[0] > 0.3:
            return False, "forced failure"
        return super()._step_impl()


def test_a_failed_segment_is_redone_with_radau_and_reported(monkeypatch: pytest.MonkeyPatch) -> None:
    mass, k_d, t_step = 1e-3, 1.0, 0.5
    system, syn, rep = stiff(mass, k_d, t_step)
    ctrl = controllers()["pd_plus"]({}, system, rep.schedule, rep.gains)
    monkeypatch.setitem(solver.SOLVERS, "BDF", _FailingBDF)
    args = (system, ctrl, rep.schedule, "closed_form", syn.y, system.reference, np.zeros(1), 1.5)
    r = simulate(*args, {"method": "BDF", "rtol": 1e-9, "atol": 1e-11}, progress=False)
    assert r.status == "success"
    np.testing.assert_array_equal(r.fallback_times, [t_step])
    assert "forced failure" in r.message and "retried with Radau" in r.message and "0.5–1.5 s" in r.message
    np.testing.assert_array_equal(r.t, solver.output_grid(1.5, 0.01))  # the grid, no duplicates
    assert r.q[-1, 0] == pytest.approx(exact(mass, k_d, t_step, 1.5), rel=1e-6)
    failed = simulate(*args, {"method": "BDF", "fallback": None}, progress=False)
    assert failed.status == "failed" and "forced failure" in failed.message and t_step < failed.t_reached < 1.5
    with pytest.raises(ValueError, match="fallback"):
        simulation.solver_settings({"fallback": "RK45"})

"""Invariants along trajectories: energy conservation without damping and input, and the power balance
Ḣ = q̇ᵀ A u − q̇ᵀ D q̇ (Property 1) with both; plus the generic integrator on an analytic oscillator."""

from dataclasses import replace

import numpy as np
import pytest
from gvs_helpers import build_system, rod_cfg, tendon
from scipy.integrate import simpson, solve_ivp

from collocate.sim.open_loop import integrate
from collocate.core.system import Dynamics, System


def _energy(s, q, qd):
    M = s.dynamics(q, qd).M
    return 0.5 * qd @ M @ qd + s.potential(q)


def _reference(s, u, q0, qd0, t_end, t_eval, rtol):
    """Explicit 8th-order reference (DOP853): the cheapest tight-tolerance solver for these small,
    non-stiff rods; the implicit driver is compared against it below."""
    n = s.n

    def f(t, x):
        d = s.dynamics(x[:n], x[n:])
        return np.concatenate([x[n:], np.linalg.solve(d.M, d.A @ u(t, x[:n], x[n:]) - d.bias)])

    sol = solve_ivp(f, (0.0, t_end), np.concatenate([q0, qd0]), method="DOP853", rtol=rtol, atol=rtol * 1e-2, t_eval=t_eval)
    assert sol.status == 0
    return sol.t, sol.y[:n].T, sol.y[n:].T


def _rod(viscosity=0.0):
    acts = [tendon(0.008, 0.0), tendon(0.008, 120.0)]
    return build_system(rod_cfg({"bend_y": 1, "bend_z": 0}, gravity=(0, 0, -9.81), actuators=acts, gauss=3, young=2e5, viscosity=viscosity))


Q0, QD0 = np.array([1.0, -0.5, 0.8]), np.array([0.0, 2.0, -1.0])


def test_energy_conserved_without_damping_or_input():
    s = _rod()
    zero = lambda t, q, qd: np.zeros(2)  # noqa: E731
    t, q, qd = _reference(s, zero, Q0, QD0, 1.0, np.linspace(0, 1, 21), 1e-9)
    H = np.array([_energy(s, a, b) for a, b in zip(q, qd)])
    kin = np.array([0.5 * b @ s.dynamics(a, b).M @ b for a, b in zip(q, qd)])
    assert np.ptp(kin) > 1e-1 * abs(H[0])  # energy really is exchanged
    assert np.abs(H - H[0]).max() <= 1e-6 * abs(H[0])


def test_power_balance_with_damping_and_input():
    """H(t) − H(0) = ∫ (q̇ᵀ A u − q̇ᵀ D q̇) dt (Property 1)."""
    s = _rod(viscosity=300.0)
    u = lambda t, q, qd: np.array([0.3 + 0.2 * np.sin(5 * t), 0.1])  # noqa: E731
    t, q, qd = _reference(s, u, np.zeros(s.n), np.zeros(s.n), 0.5, np.linspace(0.0, 0.5, 2001), 1e-10)
    H = np.array([_energy(s, a, b) for a, b in zip(q, qd)])
    inp = np.array([b @ s.actuation_matrix(a) @ u(tk, a, b) for tk, a, b in zip(t, q, qd)])
    diss = np.array([b @ s.damping_matrix(a) @ b for a, b in zip(q, qd)])
    work, lost = simpson(inp, x=t), simpson(diss, x=t)
    assert lost > 1e-2 * abs(work)  # damping matters in the balance
    assert abs((H[-1] - H[0]) - (work - lost)) <= 1e-6 * (abs(work) + lost)


@pytest.mark.parametrize("method", ["BDF", "Radau"])
def test_implicit_driver_matches_reference_on_rod(method):
    s = _rod(viscosity=300.0)
    u = lambda t, q, qd: np.array([0.3, 0.1])  # noqa: E731
    te = np.linspace(0.0, 0.3, 7)
    tr = integrate(s, u, Q0, QD0, (0.0, 0.3), method=method, rtol=1e-8, atol=1e-10, t_eval=te)
    assert tr.status == "success"
    _, q, qd = _reference(s, u, Q0, QD0, 0.3, te, 1e-11)
    np.testing.assert_allclose(tr.q, q, rtol=0, atol=1e-6 * np.abs(q).max())
    np.testing.assert_allclose(tr.qdot, qd, rtol=0, atol=1e-5 * np.abs(qd).max())


def _oscillator(k=4.0, nan_after=None):
    def dyn(q, qd):
        return Dynamics(np.eye(1), k * q, np.eye(1), None)

    return System(name="osc", description="", coordinates=("x",), n_inputs=1, domain=np.array([[-1.0, 1.0]]), reference=np.zeros(1), actuation_matrix=lambda q: np.eye(1), dynamics=dyn)


@pytest.mark.parametrize("method", ["BDF", "Radau"])
def test_integrator_on_harmonic_oscillator(method):
    s = _oscillator()
    te = np.linspace(0, 2, 11)
    tr = integrate(s, lambda t, q, qd: np.zeros(1), [1.0], [0.0], (0, 2), method=method, rtol=1e-10, atol=1e-12, t_eval=te)
    np.testing.assert_allclose(tr.t, te)
    np.testing.assert_allclose(tr.q[:, 0], np.cos(2 * te), atol=1e-7)
    np.testing.assert_allclose(tr.qdot[:, 0], -2 * np.sin(2 * te), atol=2e-7)
    assert tr.steps > 0 and tr.nfev > 0 and tr.njev >= 1 and tr.nlu >= 1
    # FD Jacobian of the 2 states (q, q̇): one evaluation per column, plus at most one at the base point
    assert tr.njev * 2 <= tr.jac_fev <= tr.njev * 3


def test_integrator_stops_on_nan_and_on_an_invalid_state():
    s = _oscillator()
    tr = integrate(s, lambda t, q, qd: np.array([np.nan if t > 0.5 else 0.0]), [1.0], [0.0], (0, 2))
    assert tr.status == "nan" and tr.t[-1] < 2.0
    guarded = replace(s, valid_state=lambda q: bool(q[0] > 0.0))  # cos(2t) > 0 until π/4
    tr = integrate(guarded, lambda t, q, qd: np.zeros(1), [1.0], [0.0], (0, 2))
    assert tr.status == "invalid" and 0.3 < tr.t[-1] < np.pi / 4


def test_energy_conserved_for_nonlinear_pcc_map(pcc_soft):
    """The PCC map's Coriolis term (J̇_φ q̇ from its second derivatives) conserves energy too."""
    s = pcc_soft
    rod = s.extras["rod"]()

    def undamped_dynamics(q, qd):
        d = rod.dynamics(q, qd)
        return d._replace(bias=d.bias - rod.damping_matrix(q) @ qd)

    undamped = replace(s, dynamics=undamped_dynamics)
    q0 = np.array([0.6, 0.4, 0.002, -0.5, 1.2, -0.001])
    qd0 = np.array([0.5, 1.0, 0.0, -1.0, 2.0, 0.0])
    zero = lambda t, q, qd: np.zeros(3)  # noqa: E731
    t, q, qd = _reference(undamped, zero, q0, qd0, 0.2, np.linspace(0, 0.2, 5), 1e-9)
    H = np.array([_energy(s, a, b) for a, b in zip(q, qd)])
    assert np.abs(H - H[0]).max() <= 1e-6 * abs(H[0])

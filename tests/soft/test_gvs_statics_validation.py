"""Analytic solutions: pure end moment (circular arc), straight tendon (section balance), cantilever
under weak gravity (Euler–Bernoulli), plus the forward/inverse equilibrium solvers."""

from dataclasses import replace

import numpy as np
import pytest
from gvs_helpers import build_system, rod_cfg, tendon
from scipy.integrate import quad

from collocate.soft.statics import StaticsError, equilibrium, inverse_equilibrium
from collocate.core.system import System

E, RHO, R, L = 1.0e6, 1000.0, 0.01, 0.4
EI, EA = E * np.pi * R**4 / 4, E * np.pi * R**2


def test_pure_end_moment_gives_circular_arc():
    """Constant-curvature basis + end moment M_z: κ = M/(EI) and the backbone is a circle, exactly."""
    s = build_system(rod_cfg({"bend_z": 0, "stretch": 0}, gauss=3))
    rod = s.extras["rod"]()
    kappa = 5.0  # 1/m: a 2-rad arc, far from the linear regime
    Mz = kappa * EI
    # the end moment as a one-input "actuator": τ = J(L)ᵀ (0, 0, 1, 0, 0, 0) M_z (body-frame wrench)
    moment = replace(s, n_inputs=1, actuation_matrix=lambda q: rod.tip_jacobian(q)[2:3, :].T)
    eq = equilibrium(moment, np.array([Mz]), tol=1e-12)
    np.testing.assert_allclose(eq.q, [kappa, 0.0], rtol=1e-12, atol=1e-14)
    X = np.linspace(0.0, L, 37)
    arc = np.stack([np.sin(kappa * X) / kappa, (1 - np.cos(kappa * X)) / kappa, 0 * X], 1)
    np.testing.assert_allclose(s.extras["backbone"](eq.q, 37), arc, rtol=0, atol=1e-15)
    g = rod.poses(eq.q, X)
    np.testing.assert_allclose(g[:, 0, 0], np.cos(kappa * X), atol=1e-15)  # tangent turns by κX
    np.testing.assert_allclose(g[:, 1, 0], np.sin(kappa * X), atol=1e-15)


@pytest.mark.parametrize("angle", [0.0, 90.0, 210.0])
def test_straight_tendon_gives_section_balance(angle):
    """No gravity: Σ(ξ − ξ*) = −T Φ_a with t = e_x exactly: |k| = T d/(EI) towards the tendon, ν_x − 1 = −T/(EA)."""
    d, T = 0.005, 0.4
    orders = {m: 2 for m in ("torsion", "bend_y", "bend_z", "stretch", "shear_y", "shear_z")}
    s = build_system(rod_cfg(orders, actuators=[tendon(d, angle)], gauss=4))
    eq = equilibrium(s, np.array([T]), tol=1e-13)
    rod = s.extras["rod"]()
    X = np.linspace(0.01, L - 0.01, 7)
    xi = rod.strain.xi(X, eq.q)
    a = np.deg2rad(angle)
    dvec = d * np.array([0.0, np.cos(a), np.sin(a)])
    k_expected = np.cross(dvec, [1.0, 0.0, 0.0]) * (-T / EI)  # −T (d × e_x)/(EI)
    np.testing.assert_allclose(xi[:, :3], np.tile(k_expected, (7, 1)), rtol=0, atol=1e-12)
    np.testing.assert_allclose(xi[:, 3], 1.0 - T / EA, rtol=0, atol=1e-13)
    np.testing.assert_allclose(xi[:, 4:], 0.0, atol=1e-13)
    # positive tension bends the rod towards its tendon and shortens it (y = L* − L > 0)
    tip = s.tip_pose(eq.q)[:3, 3]
    assert tip @ dvec > 0.99 * np.linalg.norm(tip[1:]) * d
    assert s.actuation_coordinates(eq.q)[0] > 0


def test_chamber_pressure_bends_away_and_elongates():
    d, a, P = 0.005, 2e-5, 2e3
    s = build_system(rod_cfg({"bend_y": 1, "bend_z": 1, "stretch": 0}, actuators=[tendon(d, 0.0, kind="chamber", area=a)]))
    eq = equilibrium(s, np.array([P]), tol=1e-13)
    xi = s.extras["rod"]().strain.xi(np.array([0.2]), eq.q)[0]
    np.testing.assert_allclose(xi[2], -P * a * d / EI, rtol=1e-10)  # Σ(ξ − ξ*) = +P a Φ_a
    np.testing.assert_allclose(xi[3], 1 + P * a / EA, rtol=1e-12)
    assert s.tip_pose(eq.q)[1, 3] < 0  # away from the chamber at +y
    assert s.actuation_coordinates(eq.q)[0] > 0  # volume grows


def _tip_deflection(order: int, gauss: int, radius, g: float) -> float:
    s = build_system(rod_cfg({"bend_y": order}, gravity=(0.0, 0.0, -g), gauss=gauss, radius=radius))
    eq = equilibrium(s, np.zeros(0), tol=1e-15)
    return -float(s.tip_pose(eq.q)[2, 3])


def test_cantilever_uniform_matches_euler_bernoulli():
    """Uniform rod: w L⁴/(8EI). The Ritz tip deflection ∫(L − X) k_h dX is exact once (L − X) is in the
    span (order ≥ 1): what remains is the geometric nonlinearity, (δ/L)² ~ 1e-9."""
    g = 1e-4
    w = RHO * np.pi * R**2 * g
    exact = w * L**4 / (8 * EI)
    err0 = abs(_tip_deflection(0, 4, R, g) - exact) / exact
    np.testing.assert_allclose(err0, 1 / 3, rtol=1e-6)  # constant curvature: 2/3 of the deflection
    for order in (1, 2):
        assert abs(_tip_deflection(order, 4, R, g) - exact) / exact < 2e-9


def test_cantilever_tapered_converges_in_order_and_gauss_points():
    """Tapered rod (R 0.01 → 0.005) under weak gravity: Euler–Bernoulli tip deflection by quadrature;
    the error falls monotonically with the Legendre order, and the discretization error (w.r.t. a
    64-point reference) with the number of Gauss points."""
    g, R0, R1 = 1e-4, 0.01, 0.005
    rad = lambda x: R0 + (R1 - R0) * x / L  # noqa: E731
    w = lambda x: RHO * np.pi * rad(x) ** 2 * g  # noqa: E731
    moment = lambda x: quad(lambda s: w(s) * (s - x), x, L, epsabs=0, epsrel=1e-13)[0]  # noqa: E731
    exact = quad(lambda x: (L - x) * moment(x) / (E * np.pi * rad(x) ** 4 / 4), 0, L, epsabs=0, epsrel=1e-12)[0]
    errors = [abs(_tip_deflection(p, 32, [R0, R1], g) - exact) / exact for p in range(6)]
    assert all(a > b for a, b in zip(errors, errors[1:])), errors
    assert errors[-1] < 1e-5
    ref = _tip_deflection(4, 64, [R0, R1], g)
    disc = [abs(_tip_deflection(4, gp, [R0, R1], g) - ref) / exact for gp in (6, 8, 12, 16, 24)]
    assert all(a > b for a, b in zip(disc, disc[1:])), disc
    assert disc[-1] < 1e-6


def test_inverse_equilibrium_recovers_forward_solution():
    acts = [tendon(0.008, a) for a in (0.0, 120.0, 240.0)]  # four at 90° would leave u non-unique
    s = build_system(rod_cfg({"torsion": 1, "bend_y": 2, "bend_z": 2, "stretch": 1}, gravity=(0, 0, -9.81), actuators=acts))
    u = np.array([0.8, 0.3, 0.1])
    fwd = equilibrium(s, u, tol=1e-11)
    theta_a = s.actuation_coordinates(fwd.q)
    inv = inverse_equilibrium(s, theta_a, tol=1e-11)
    np.testing.assert_allclose(inv.q, fwd.q, rtol=0, atol=1e-7 * np.abs(fwd.q).max())
    np.testing.assert_allclose(inv.u, u, rtol=0, atol=1e-7)


def test_statics_reports_non_convergence():
    """A potential without stationary point: ∂U/∂q = q² + 1 > 0."""
    s = System(
        name="no_equilibrium",
        description="",
        coordinates=("q",),
        n_inputs=1,
        domain=np.array([[-1.0, 1.0]]),
        reference=np.zeros(1),
        actuation_matrix=lambda q: np.zeros((1, 1)),
        potential_gradient=lambda q: q**2 + 1.0,
    )
    with pytest.raises(StaticsError, match="no convergence"):
        equilibrium(s, np.zeros(1))

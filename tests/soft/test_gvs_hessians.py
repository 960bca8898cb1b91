"""Analytic second derivatives of GVS rods (issue 12 item 1): ∇²U, ∂(A u)/∂q and the θ-Hessian of the certificate,
against finite differences at random configurations, and the certificate unchanged when they replace FD."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

import collocate.theory.potential as POT
from collocate.core.numeric import default_fd_step, domain_scale, fd_jacobian
from collocate.models.registry import build_system
from collocate.soft import rod_derivatives as RD
from collocate.soft.factory import build_rod
from collocate.soft.routing import wrench_and_length
from gvs_helpers import load_conf, random_q, rod_cfg, tendon
from shipped_systems import load, synthesized
import closed_loops as CL

RTOL = 1e-6  # the brief's bound; measured 1e-11 (Hessian) and 1e-10 (input stiffness) on the Sec. VII arm


def _rel(a: np.ndarray, b: np.ndarray) -> float:
    return float(np.max(np.abs(a - b)) / np.max(np.abs(b)))


def _cs_input_stiffness(rod, q: np.ndarray, u: np.ndarray) -> np.ndarray:  # noqa: ANN001
    """∂(A u)/∂q by the complex step (exact to round-off; central differences of A u lose ~6 digits here, since
    |A u| ≫ |∂(A u)/∂q|), on the quadrature of `Rod.actuation` (checked equal to it at the real q first)."""
    c = rod.W_act.T @ (rod.sign_act * u)

    def Au(x: np.ndarray) -> np.ndarray:
        phi, _ = wrench_and_length(rod.Phi_act @ x + rod.xi_star, rod.d_act, rod.dp_act, rod.dskew_act)
        return np.einsum("pai,pa,p->i", rod.Phi_act, phi, c)

    np.testing.assert_allclose(Au(q), rod.actuation_matrix(q) @ u, rtol=1e-12, atol=1e-14)
    eps = 1e-30
    return np.stack([Au(q + 1j * eps * e).imag / eps for e in np.eye(q.size)], axis=1)


def _fd(f, q: np.ndarray, system) -> np.ndarray:  # noqa: ANN001
    """Central differences, Richardson-extrapolated (error O(h⁴)): the oracle must be well below RTOL."""
    h = 2.0 * default_fd_step(domain_scale(system.domain))
    return (4.0 * fd_jacobian(f, q, h / 2) - fd_jacobian(f, q, h)) / 3.0


@pytest.mark.parametrize("name", ["soft_arm", "uniform_rod", "fluidic_rod"])
def test_potential_hessian_and_input_stiffness_match_finite_differences(name: str) -> None:
    system = load(name)
    rod = system.extras["rod"]()
    rng = np.random.default_rng(12)
    for _ in range(3):
        q = random_q(system, rng, frac=0.8)
        H = system.potential_hessian(q)
        np.testing.assert_array_equal(H, H.T)
        assert _rel(H, _fd(rod.potential_gradient, q, system)) <= RTOL
        u = rng.uniform(-20.0, 50.0, system.m)
        S = system.input_stiffness(q, u)
        assert _rel(S, _cs_input_stiffness(rod, q, u)) <= RTOL
        np.testing.assert_allclose(S, S.T, rtol=0, atol=1e-12 * np.max(np.abs(S)))


def test_gravity_hessian_with_a_rotated_base_and_a_helical_tendon() -> None:
    """The base pose enters through g_0 and Ad_g; gravity off the rod's axis; a helical d(X) with d' ≠ 0."""
    cfg = rod_cfg({"torsion": 1, "bend_y": 2, "bend_z": 1, "stretch": 1, "shear_y": 0}, gravity=(0.0, 0.0, -9.81),
                  segments=2, actuators=[tendon(0.006, 30.0), {"type": "tendon", "routing": {
        "kind": "helical", "radius": 0.005, "pitch": 0.2, "phase_deg": 0.0}}])
    cfg["base"] = {"position": [0.1, -0.2, 0.3], "rpy_deg": [20.0, -35.0, 50.0]}
    cfg["domain"] = {"angle": 0.6, "strain": 0.05}
    system = build_system(cfg)
    rod = build_rod(cfg)
    rng = np.random.default_rng(3)
    for _ in range(3):
        q = random_q(system, rng, frac=0.8)
        assert _rel(system.potential_hessian(q), _fd(rod.potential_gradient, q, system)) <= RTOL
        u = rng.uniform(0.0, 10.0, system.m)
        assert _rel(system.input_stiffness(q, u), _cs_input_stiffness(rod, q, u)) <= RTOL


def test_nonlinear_strain_maps_fall_back_to_finite_differences() -> None:
    system = load("pcc_soft")
    assert system.potential_hessian is None and system.input_stiffness is None
    with pytest.raises(ValueError, match="linear strain basis"):
        RD.potential_hessian(system.extras["rod"](), np.zeros(system.n))
    q = np.full(system.n, 0.1)
    H = POT.potential_hessian(system, q)  # the FD fallback still answers
    assert H.shape == (system.n, system.n) and np.all(np.isfinite(H))


def test_theta_hessian_closed_form_matches_the_finite_difference_path() -> None:
    system, syn = synthesized("uniform_rod")
    coords = syn.coords
    assert coords.h_curvature(np.zeros(system.n), np.ones(system.n)) is not None
    fd_coords = dataclasses.replace(coords, y_curvature_fn=None)  # no curvature: the nested FD of theta_gradient
    assert fd_coords.h_curvature(np.zeros(system.n), np.ones(system.n)) is None
    rng = np.random.default_rng(5)
    for _ in range(4):
        q = random_q(system, rng)
        H, err = POT.theta_hessian(system, coords, q, with_error=True)
        H_fd = POT.theta_hessian(system, fd_coords, q)
        assert _rel(H, H_fd) <= RTOL
        assert np.max(err) <= 1e-8 * np.max(np.abs(H))


def test_certificate_unchanged_with_analytic_hessians() -> None:
    """α, condition (22), K_U and the integral rates of the soft rod: closed-form vs FD θ-Hessians, within
    the certificate's Hessian tolerance (HESSIAN_RTOL = 1e-5 relative; measured ~1e-10)."""
    system, syn = synthesized("uniform_rod")
    steps = [{"t": 0.0, "u": [0.5, 0.2, 0.1]}]
    gains = {"k_p": 50.0, "k_d": 1.0, "k_i": 20.0, "gamma": 1.0}
    fd_system = dataclasses.replace(system, potential_hessian=None, input_stiffness=None)
    fd_coords = dataclasses.replace(syn.coords, y_curvature_fn=None)
    new = CL.certify(system, syn.coords, steps, gains, samples=16, refine=0)
    old = CL.certify(fd_system, fd_coords, steps, gains, samples=16, refine=0)
    tol = 1e-6
    np.testing.assert_allclose(new.alpha, old.alpha, rtol=tol)
    np.testing.assert_allclose(new.cond22_min_eig, old.cond22_min_eig, rtol=tol)
    np.testing.assert_allclose(new.target_theta_hessian, old.target_theta_hessian, rtol=tol,
                               atol=tol * np.max(np.abs(old.target_theta_hessian)))
    np.testing.assert_allclose(new.integral_rates, old.integral_rates, rtol=tol)
    np.testing.assert_allclose(new.tendon_stiffness, old.tendon_stiffness, rtol=tol)
    np.testing.assert_allclose(new.sati_abscissa, old.sati_abscissa, rtol=tol)
    assert new.violations == old.violations


def test_stacked_theta_hessians_equal_the_per_sample_ones() -> None:
    """theta_hessians (the survey's batch: stacked solves with J_h^T) gives theta_hessian's matrices bit for
    bit; a sample with singular J_h is flagged (NaN) without spoiling the others, and the FD fallback (no
    curvature) matches the per-sample FD path."""
    system, syn = synthesized("uniform_rod")
    rng = np.random.default_rng(11)
    Q = np.stack([random_q(system, rng) for _ in range(6)])
    H, ok = POT.theta_hessians(system, syn.coords, Q)
    assert ok.all() and H.shape == (6, system.n, system.n)
    assert np.array_equal(H, np.stack([POT.theta_hessian(system, syn.coords, q) for q in Q]))

    bad = Q[2].copy()
    jac, derivs = syn.coords.y_jac_fn, syn.coords.y_derivatives_fn
    assert syn.coords.h_derivatives(bad) is not None  # the one-pass (J_h, ∇²h) path is the one under test

    def zero_at_bad(q, d):  # noqa: ANN001, ANN202
        return (np.zeros_like(d[0]), d[1]) if np.array_equal(q, bad) else d

    singular = dataclasses.replace(  # J_y = 0 at one sample: J_h singular there only (both places J_h is read)
        syn.coords, y_jac_fn=lambda q: np.zeros_like(np.asarray(jac(q))) if np.array_equal(q, bad) else jac(q),
        y_derivatives_fn=lambda q: zero_at_bad(q, derivs(q)))
    H_s, ok_s = POT.theta_hessians(system, singular, Q)
    assert ok_s.tolist() == [True, True, False, True, True, True]
    assert np.all(np.isnan(H_s[2]))
    assert np.array_equal(np.delete(H_s, 2, axis=0), np.delete(H, 2, axis=0))

    fd_coords = dataclasses.replace(syn.coords, y_curvature_fn=None)
    H_fd, ok_fd = POT.theta_hessians(system, fd_coords, Q[:2])
    assert ok_fd.all()
    assert np.array_equal(H_fd, np.stack([POT.theta_hessian(system, fd_coords, q) for q in Q[:2]]))


@pytest.mark.parametrize("name", ["soft_arm", "uniform_rod"])
def test_potential_derivatives_give_the_gradient_and_the_hessian_in_one_pass(name: str) -> None:
    """System.potential_derivatives (one compiled pass): its ∇U is the dynamics kernel's bias at rest to round-off
    (the gravity force paired with the spatial instead of the body Jacobian), its ∇²U is potential_hessian's bit
    for bit and agrees with finite differences of that gradient."""
    system = load(name)
    rod = system.extras["rod"]()
    rng = np.random.default_rng(21)
    for _ in range(3):
        q = random_q(system, rng, frac=0.8)
        grad, H = system.potential_derivatives(q)
        np.testing.assert_allclose(grad, rod.potential_gradient(q), rtol=0,
                                   atol=1e-12 * np.max(np.abs(rod.potential_gradient(q))))
        assert np.array_equal(H, system.potential_hessian(q))
        assert _rel(H, _fd(lambda x: system.potential_derivatives(x)[0], q, system)) <= RTOL


def test_statics_newton_uses_the_closed_form_stiffness() -> None:
    """The equilibria's Newton Jacobian ∂(∇U − A u)/∂q comes from ∇²U − ∂(A u)/∂q when the model has both (one
    call each instead of 2n model evaluations); it agrees with finite differences, and the equilibrium it
    converges to is the finite-difference Newton's within the solver's tolerance."""
    from collocate.theory.equilibria import equilibrium_from_inputs, statics_stiffness

    system = load("uniform_rod")
    fd_system = dataclasses.replace(system, potential_hessian=None, input_stiffness=None)
    step = default_fd_step(domain_scale(system.domain))
    rng = np.random.default_rng(8)
    q, u = random_q(system, rng, frac=0.5), rng.uniform(0.0, 2.0, system.m)
    K = statics_stiffness(system, q, u, step)
    K_fd = statics_stiffness(fd_system, q, u, step)
    assert _rel(K, _fd(lambda x: POT.potential_gradient(system, x) - POT.actuation_matrix(system, x) @ u, q, system)) <= RTOL
    assert _rel(K, K_fd) <= 1e-6
    q_eq = equilibrium_from_inputs(system, u)
    q_eq_fd = equilibrium_from_inputs(fd_system, u)
    np.testing.assert_allclose(q_eq, q_eq_fd, rtol=0, atol=1e-9 * np.max(np.abs(q_eq_fd)))


@pytest.mark.parametrize("name", ["soft_arm", "fluidic_rod"])
def test_actuation_derivatives_and_h_derivatives_in_one_pass(name: str) -> None:
    """System.actuation_derivatives gives A and every ∂a_i/∂q from one evaluation of the actuation points: A is
    actuation_matrix's, Σ_i u_i ∂a_i/∂q is input_stiffness's (complex-step checked above), each ∂a_i/∂q exactly
    symmetric; Coordinates.h_derivatives turns them into J_h (h_jacobian's) and the ∇²h_k whose G-weighted sum
    is h_curvature's, to round-off."""
    system, syn = synthesized(name)
    rng = np.random.default_rng(4)
    for _ in range(3):
        q = random_q(system, rng, frac=0.6)
        u = rng.uniform(0.0, 30.0, system.m)
        A, dA = system.actuation_derivatives(q)
        assert dA.shape == (system.m, system.n, system.n) and np.array_equal(dA, np.swapaxes(dA, 1, 2))
        assert _rel(A, system.actuation_matrix(q)) <= 1e-13
        assert _rel(np.einsum("i,ijk->jk", u, dA), system.input_stiffness(q, u)) <= 1e-11
        Jh, Hh = syn.coords.h_derivatives(q)
        assert _rel(Jh, syn.coords.h_jacobian(q)) <= 1e-13
        G = rng.normal(size=system.n)
        assert _rel(np.einsum("k,kij->ij", G[: Hh.shape[0]], Hh), syn.coords.h_curvature(q, G)) <= 1e-11
    fd_coords = dataclasses.replace(syn.coords, y_curvature_fn=None)  # the FD path keeps no one-pass shortcut
    assert fd_coords.h_derivatives(q) is None

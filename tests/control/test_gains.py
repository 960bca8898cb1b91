"""Gain selection of Corollary 2: θ-space Hessians, equilibria, (21)/(22), α, linearized closed loops, γ̄."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
import sympy as sp

from collocate.artifacts.codec import to_payload
import collocate.control.certificate as G
import collocate.control.gain_spec as GS
import collocate.control.linearization as L
import collocate.control.targets as TG
import collocate.theory.potential as POT
from collocate.core.system import System
import closed_loops as CL
from shipped_systems import par, synthesized


def spring_mass_closed_form(system: System) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """M, D, K (Hessian of U), f (constant gradient part), a (A), J_h of spring_mass_2dof, by hand."""
    p = par(system)
    M = np.diag([p["m1"], p["m2"]])
    D = np.diag([p["c1"], p["c2"]])
    K = np.array([[p["k1"] + p["k2"], -p["k2"]], [-p["k2"], p["k2"]]])
    f = p["gs"] * np.array([p["m1"], p["m2"]])
    a = np.array([p["a1"], p["a2"]])
    J_h = np.array([[p["a1"], p["a2"]], [0.0, 1.0]])  # θ = (a·q, q2)
    return M, D, K, f, a, J_h


# --------------------------------------------------------------------------------------------------
# Linear 2-DOF spring–mass system: everything in closed form
# --------------------------------------------------------------------------------------------------


def test_spring_mass_coordinates_are_the_hand_computed_ones() -> None:
    system, syn = synthesized("spring_mass_2dof")
    _, _, _, _, a, J_h = spring_mass_closed_form(system)
    assert syn.actuation == "under" and syn.unactuated_rows == (1,)
    rng = np.random.default_rng(0)
    for q in rng.uniform(-1, 1, (5, 2)):
        np.testing.assert_allclose(syn.coords.h(q), [a @ q, q[1]], atol=1e-14)
        np.testing.assert_allclose(syn.coords.h_jacobian(q), J_h, atol=1e-14)


def test_spring_mass_theta_hessian_and_alpha_analytic() -> None:
    system, syn = synthesized("spring_mass_2dof")
    _, _, K, f, a, J_h = spring_mass_closed_form(system)
    Jinv = np.linalg.inv(J_h)
    H_exact = Jinv.T @ K @ Jinv  # U_θ(θ) = U(J_h⁻¹θ): constant Hessian
    np.testing.assert_allclose(H_exact, [[8.0, -14.0], [-14.0, 22.0]], atol=1e-12)  # as in the YAML comment
    rng = np.random.default_rng(1)
    for q in rng.uniform(-1, 1, (4, 2)):
        # G = J_h^{-T}(Kq + f) exactly, Property 2
        np.testing.assert_allclose(POT.theta_gradient(system, syn.coords, q), Jinv.T @ (K @ q + f), atol=1e-12)
        H, err = POT.theta_hessian(system, syn.coords, q, with_error=True)
        # G is affine: the central difference is exact up to round-off ε|G|/h ≈ 1e-10
        np.testing.assert_allclose(H, H_exact, atol=1e-8)
        assert np.all(np.abs(H - H_exact) <= err + 1e-12)
    # α = U_au U_uu⁻¹ U_ua − U_aa = −1 / (aᵀ K⁻¹ a) (Schur complement of H_θ = J_h^{-T} K J_h⁻¹)
    alpha_exact = -1.0 / (a @ np.linalg.solve(K, a))
    assert alpha_exact == pytest.approx(1.0 / 1.1, rel=1e-12)
    assert POT.schur_matrix(H_exact, 1)[0, 0] == pytest.approx(alpha_exact, rel=1e-12)
    rep = CL.certify(system, syn.coords, [{"t": 0.0, "theta_a": [0.2]}], {"k_p": 5.0, "k_d": 1.0}, samples=32)
    assert rep.alpha == pytest.approx(alpha_exact, rel=1e-8)
    assert rep.kp_margin == pytest.approx(5.0 - alpha_exact, rel=1e-8)
    assert rep.cond22_min_eig == pytest.approx(22.0, rel=1e-8)  # U_uu
    assert rep.cond21_min_eig == pytest.approx(min(par(system)["c1"], par(system)["c2"]))
    assert rep.violations == ()


def test_spring_mass_targets_hand_computed() -> None:
    """θ_ad, u and q_d steps against the linear statics K q + f = a u, aᵀq = θ_ad."""
    system, syn = synthesized("spring_mass_2dof")
    _, _, K, f, a, _ = spring_mass_closed_form(system)
    Kinv = np.linalg.inv(K)
    theta_ad = 0.2
    u_exact = (theta_ad + a @ Kinv @ f) / (a @ Kinv @ a)
    q_exact = Kinv @ (a * u_exact - f)
    sched = CL.schedule(system, syn.coords, [
        {"t": 2.0, "q_d": [0.1, 0.3]},
        {"t": 0.0, "theta_a": [theta_ad]},
        {"t": 1.0, "u": [1.0]},
    ])
    tg0, tg1, tg2 = sched.targets
    assert [tg.t_start for tg in sched.targets] == [0.0, 1.0, 2.0]
    np.testing.assert_allclose(tg0.q_d, q_exact, atol=1e-12)
    np.testing.assert_allclose(tg0.theta_ud, [q_exact[1]], atol=1e-12)
    np.testing.assert_allclose(tg0.u_ff, [u_exact], rtol=1e-9)
    assert tg0.kind == "theta_a" and tg0.equilibrium_residual < 1e-12
    # u step: statics
    q1 = Kinv @ (a * 1.0 - f)
    np.testing.assert_allclose(tg1.q_d, q1, atol=1e-12)
    np.testing.assert_allclose(tg1.theta_ad, [a @ q1], atol=1e-12)
    np.testing.assert_allclose(tg1.u_ff, [1.0], rtol=1e-9)
    # q_d step not at an equilibrium: θ_ad = aᵀq_d, the stored target is the equilibrium of that θ_ad
    q_req = np.array([0.1, 0.3])
    th = a @ q_req
    u2 = (th + a @ Kinv @ f) / (a @ Kinv @ a)
    np.testing.assert_allclose(tg2.theta_ad, [th], atol=1e-14)
    np.testing.assert_allclose(tg2.q_d, Kinv @ (a * u2 - f), atol=1e-12)
    np.testing.assert_array_equal(tg2.q_requested, q_req)
    # its residual: ‖(I − a a⁺)∇U‖ / (‖∇U‖ + ‖|K| w‖)
    g = K @ q_req + f
    r = g - a * (a @ g) / (a @ a)
    ref = np.linalg.norm(g) + np.linalg.norm(np.abs(K) @ np.array([2.0, 2.0]))
    assert tg2.equilibrium_residual == pytest.approx(np.linalg.norm(r) / ref, rel=1e-8)
    assert tg2.equilibrium_residual > 1e-2
    # a q_d that is an equilibrium is kept and has zero residual
    tg3 = CL.target(system, syn.coords, {"t": 0.0, "q_d": q1.tolist()})
    np.testing.assert_allclose(tg3.q_d, q1, atol=1e-12)
    assert tg3.equilibrium_residual < 1e-12


def _char_poly(M: np.ndarray, C: np.ndarray, K: np.ndarray, kappa: float | None, a: np.ndarray) -> np.ndarray:
    """Roots of det(λ²M + λC + K) (PD+), or of det(λ³M + λ²C + λK + κ a aᵀ)/λ (P-satI-D), 2×2 by hand."""
    P = np.polynomial.Polynomial
    if kappa is None:
        E = [[P([K[i, j], C[i, j], M[i, j]]) for j in range(2)] for i in range(2)]
        return (E[0][0] * E[1][1] - E[0][1] * E[1][0]).roots()
    B = kappa * np.outer(a, a)
    E = [[P([B[i, j], K[i, j], C[i, j], M[i, j]]) for j in range(2)] for i in range(2)]
    det = E[0][0] * E[1][1] - E[0][1] * E[1][0]
    assert abs(det.coef[0]) < 1e-12 * np.max(np.abs(det.coef))  # λ = 0 is spurious (rank-one κ a aᵀ)
    return P(det.coef[1:]).roots()


def _same_spectrum(x: np.ndarray, y: np.ndarray, tol: float) -> None:
    assert x.shape == y.shape
    for v in x:
        assert np.min(np.abs(y - v)) <= tol * max(1.0, abs(v)), (v, y)
    for v in y:
        assert np.min(np.abs(x - v)) <= tol * max(1.0, abs(v)), (v, x)


def test_spring_mass_linearized_eigenvalues_hand_computed() -> None:
    system, syn = synthesized("spring_mass_2dof")
    M, D, K, _, a, _ = spring_mass_closed_form(system)
    tg = CL.target(system, syn.coords, {"t": 0.0, "theta_a": [0.2]})
    lin = L.linearize(system, tg.q_d, tg.u_ff)
    np.testing.assert_allclose(lin.K_U, K, atol=1e-8)  # constant A: no Σ ∂a_j/∂q u_j term
    np.testing.assert_allclose(lin.M, M)
    np.testing.assert_allclose(lin.D, D)
    kp, kd, ki, gamma = 3.0, 0.7, 2.0, 1.5
    K1, C1 = K + kp * np.outer(a, a), D + kd * np.outer(a, a)
    F = L.closed_loop_matrix(lin, np.array([[kp]]), np.array([[kd]]))
    _same_spectrum(np.linalg.eigvals(F), _char_poly(M, C1, K1, None, a), 1e-7)
    F = L.closed_loop_matrix(lin, np.array([[kp]]), np.array([[kd]]), np.array([[ki]]), gamma)
    assert F.shape == (5, 5)
    _same_spectrum(np.linalg.eigvals(F), _char_poly(M, C1, K1, ki / gamma, a), 1e-7)
    # (25): K + k_P a aᵀ, D + k_D a aᵀ (constant A)
    F = L.q_pd_matrix(lin, kp, kd)
    _same_spectrum(np.linalg.eigvals(F), _char_poly(M, C1, K1, None, a), 1e-7)


def test_spring_mass_gamma_bar_against_routh_hurwitz() -> None:
    """γ̄ by scan + bisection equals k_I / κ̄, κ̄ the stability limit of κ = k_I/γ from the Hurwitz
    determinants of the exact characteristic polynomial (sympy, rational parameters)."""
    system, syn = synthesized("spring_mass_2dof")
    p = {k: sp.nsimplify(v, rational=True) for k, v in par(system).items()}
    kp, kd, ki, gamma = sp.Rational(3), sp.Rational(7, 10), sp.Rational(40), 1.0
    lam, kap = sp.symbols("lambda kappa")
    a = sp.Matrix([p["a1"], p["a2"]])
    Mx = sp.diag(p["m1"], p["m2"])
    Cx = sp.diag(p["c1"], p["c2"]) + kd * a * a.T
    Kx = sp.Matrix([[p["k1"] + p["k2"], -p["k2"]], [-p["k2"], p["k2"]]]) + kp * a * a.T
    det = sp.expand((lam**3 * Mx + lam**2 * Cx + lam * Kx + kap * a * a.T).det())
    poly = sp.Poly(sp.cancel(det / lam), lam)
    c = poly.all_coeffs()  # c0 λ⁵ + c1 λ⁴ + ... + c5
    deg = len(c) - 1
    Hm = sp.zeros(deg, deg)
    for i in range(deg):
        for j in range(deg):
            k = 2 * (j + 1) - (i + 1)
            Hm[i, j] = c[k] if 0 <= k <= deg else 0
    minors = [sp.expand(Hm[:k, :k].det()) for k in range(1, deg + 1)]
    # κ̄: the smallest positive κ where some Hurwitz determinant changes sign
    crit = sorted(float(r) for mnr in minors for r in sp.Poly(mnr, kap).real_roots() if r > 0)
    assert all(float(mnr.subs(kap, crit[0] / 2)) > 0 for mnr in minors)  # stable just below
    kappa_bar = crit[0]
    tg = CL.target(system, syn.coords, {"t": 0.0, "theta_a": [0.2]})
    lin = L.linearize(system, tg.q_d, tg.u_ff)
    gbar, grid = L.gamma_bar(lin, np.array([[3.0]]), np.array([[0.7]]), np.array([[40.0]]), gamma)
    assert gbar == pytest.approx(40.0 / kappa_bar, rel=1e-6)
    F = lambda g: L.closed_loop_matrix(lin, np.array([[3.0]]), np.array([[0.7]]), np.array([[40.0]]), g)  # noqa: E731
    assert L.spectral_abscissa(F(gbar * 1.01)) < 0 < L.spectral_abscissa(F(gbar * 0.99))
    assert grid.shape[1] == 2 and np.all(np.diff(grid[:, 0]) > 0)


def test_stacked_sati_matrices_and_gamma_scan_equal_the_per_gamma_ones() -> None:
    """sati_matrices (γ̄'s scan, one stacked eigvals call) gives closed_loop_matrix at each γ bit for bit, and
    the scanned abscissae are those of spectral_abscissa one γ at a time."""
    system, syn = synthesized("uniform_rod")
    tg = CL.target(system, syn.coords, {"t": 0.0, "u": [0.5, 0.2, 0.1]})
    lin = L.linearize(system, tg.q_d, tg.u_ff)
    K_P, K_D, K_I = 50.0 * np.eye(system.m), 1.0 * np.eye(system.m), 20.0 * np.eye(system.m)
    gs = np.logspace(-4, 4, 17)
    F = L.sati_matrices(lin, K_P, K_D, K_I, gs)
    assert np.array_equal(F, np.stack([L.closed_loop_matrix(lin, K_P, K_D, K_I, g) for g in gs]))
    _, grid = L.gamma_bar(lin, K_P, K_D, K_I, 1.0)
    loop = [L.spectral_abscissa(L.closed_loop_matrix(lin, K_P, K_D, K_I, g)) for g in grid[:, 0]]
    assert np.array_equal(grid[:, 1], np.array(loop))


@pytest.mark.parametrize("gains", [(50.0, 1.0, 20.0), (50.0, 0.05, 400.0), (5.0, 0.02, 900.0)])
def test_gamma_bar_stopping_rule_keeps_the_reported_value(gains: tuple[float, float, float]) -> None:
    """The bracket search stops at GAMMA_BAR_RTOL once both ends of its bracket print alike at GAMMA_BAR_DIGITS:
    the value equals the longest search (rtol = 0 never stops early: GAMMA_BAR_STEPS evaluations) at every
    reported precision and to rtol, in fewer solves; the top-down scan finds the full scan's largest unstable grid
    point."""
    system, syn = synthesized("uniform_rod")
    tg = CL.target(system, syn.coords, {"t": 0.0, "u": [0.5, 0.2, 0.1]})
    lin = L.linearize(system, tg.q_d, tg.u_ff)
    K_P, K_D, K_I = (g * np.eye(system.m) for g in gains)
    calls: list[float] = []
    abscissa = L.spectral_abscissa
    count = lambda F: calls.append(0.0) or abscissa(F)  # noqa: E731
    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(L, "spectral_abscissa", count)
        fast, grid = L.gamma_bar(lin, K_P, K_D, K_I, 1.0)
        n_fast = len(calls)
        calls.clear()
        full, _ = L.gamma_bar(lin, K_P, K_D, K_I, 1.0, rtol=0.0)
        n_full = len(calls)
    assert np.isfinite(full) and full > grid[0, 0]  # a crossing inside the scanned range: the bisection ran
    assert n_full == L.GAMMA_BAR_STEPS and n_fast < n_full
    for d in L.GAMMA_BAR_DIGITS:
        assert f"{fast:.{d}g}" == f"{full:.{d}g}"
    assert abs(fast - full) <= L.GAMMA_BAR_RTOL * full
    assert fast >= full  # both are the stable end of a bracket holding the crossing; the longer one is inside
    gs = np.logspace(-4, 4, 81)
    sa = np.max(np.linalg.eigvals(L.sati_matrices(lin, K_P, K_D, K_I, gs)).real, axis=-1)
    k = int(np.nonzero(sa >= 0)[0][-1])
    assert grid[0, 0] <= gs[k] < fast <= gs[k + 1]  # the scan reached the full scan's γ_u, γ̄ above it
    assert np.array_equal(grid[:, 1], sa[gs.size - len(grid):])  # the scanned values equal the full scan's
    assert full == pytest.approx(fast, rel=L.GAMMA_BAR_RTOL)


def _bisected_gamma_bar(lin: L.Linearization, K_P: np.ndarray, K_D: np.ndarray, K_I: np.ndarray) -> tuple[float, int]:
    """γ̄ as the earlier code gave it: the same scan, then 40 halvings of the grid bracket in log γ (and the
    halvings that its stopping rule at GAMMA_BAR_RTOL and GAMMA_BAR_DIGITS would have made)."""
    gs = np.logspace(-4, 4, 81)
    sa = np.max(np.linalg.eigvals(L.sati_matrices(lin, K_P, K_D, K_I, gs)).real, axis=-1)
    k = int(np.nonzero(sa >= 0)[0][-1])
    a, b, early = np.log(gs[k]), np.log(gs[k + 1]), 0
    for i in range(40):
        if not early and b - a <= np.log1p(L.GAMMA_BAR_RTOL) and all(
                f"{np.exp(a):.{d}g}" == f"{np.exp(b):.{d}g}" for d in L.GAMMA_BAR_DIGITS):
            early = i
        c = 0.5 * (a + b)
        a, b = (c, b) if L.spectral_abscissa(L.closed_loop_matrix(lin, K_P, K_D, K_I, float(np.exp(c)))) >= 0 else (a, c)
    return float(np.exp(b)), early


@pytest.mark.parametrize("gains", [(50.0, 1.0, 20.0), (50.0, 0.05, 400.0), (5.0, 0.02, 900.0)])
def test_gamma_bar_false_position_reports_the_bisected_value_in_fewer_steps(gains: tuple[float, float, float]) -> None:
    """The false-position search of γ̄'s bracket gives the earlier bisection's γ̄ at every precision the reports
    print and within GAMMA_BAR_RTOL (relative) of it, at a γ evaluated stable, in fewer eigenvalue calls than the
    bisection's stopping rule needed."""
    system, syn = synthesized("uniform_rod")
    tg = CL.target(system, syn.coords, {"t": 0.0, "u": [0.5, 0.2, 0.1]})
    lin = L.linearize(system, tg.q_d, tg.u_ff)
    K_P, K_D, K_I = (g * np.eye(system.m) for g in gains)
    ref, halvings = _bisected_gamma_bar(lin, K_P, K_D, K_I)
    calls: list[float] = []
    abscissa = L.spectral_abscissa
    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(L, "spectral_abscissa", lambda F: calls.append(0.0) or abscissa(F))
        new, _ = L.gamma_bar(lin, K_P, K_D, K_I, 1.0)
    for d in L.GAMMA_BAR_DIGITS:
        assert f"{new:.{d}g}" == f"{ref:.{d}g}"
    assert abs(new - ref) <= L.GAMMA_BAR_RTOL * ref
    assert L.spectral_abscissa(L.closed_loop_matrix(lin, K_P, K_D, K_I, new)) < 0  # γ̄ itself was shown stable
    assert 0 < len(calls) < halvings


def test_stacked_survey_spectra_equal_the_per_sample_ones() -> None:
    """sample_spectra (the survey's stacked eigvalsh/solve) gives per sample λ_min(U_uu) and λ_max(Schur) as
    lambda_min/lambda_max of schur_matrix one sample at a time (to round-off: the stacked matmul may sum in
    another order), ‖Schur‖₂ as the 2-norm, and a singular U_uu gives λ_max = inf without a norm."""
    from collocate.control.potential_survey import sample_spectra
    from collocate.core.numeric import lambda_max, lambda_min, sample_box

    system, syn = synthesized("uniform_rod")
    n_a = POT.n_actuated(system)
    Hs, ok = POT.theta_hessians(system, syn.coords, sample_box(system.domain, 8, seed=3, method="lhs"))
    assert ok.all()
    lu, a, norm, solved = sample_spectra(Hs, n_a)
    assert solved.all()
    for i, H in enumerate(Hs):
        S = POT.schur_matrix(H, n_a)
        assert lu[i] == lambda_min(H[n_a:, n_a:])
        assert a[i] == pytest.approx(lambda_max(S), rel=1e-12, abs=1e-12 * np.max(np.abs(S)))
        assert norm[i] == pytest.approx(np.linalg.norm(S, 2), rel=1e-12)
    bad = Hs.copy()
    bad[1, n_a:, n_a:] = 0.0  # U_uu singular at one sample only
    lu_b, a_b, norm_b, solved_b = sample_spectra(bad, n_a)
    assert solved_b.tolist() == [i != 1 for i in range(len(Hs))]
    assert a_b[1] == np.inf and np.isnan(norm_b[1])
    np.testing.assert_allclose(np.delete(a_b, 1), np.delete(a, 1), rtol=1e-12)


# --------------------------------------------------------------------------------------------------
# Cross-check of the FD θ-Hessian with the exact chain rule on nonlinear models
# --------------------------------------------------------------------------------------------------


def _exact_theta_hessian(system: System, h_exprs: list[sp.Expr]):
    """∇²_θU_θ = J_h^{-T} (∇²U − Σ_k G_k ∇²h_k) J_h⁻¹, G = J_h^{-T}∇U, all by sympy (independent of FD)."""
    sym = system.symbolic
    q = list(sym.q)
    subs = dict(sym.parameters)
    U = sym.U.xreplace(subs)
    h = [sp.sympify(e).xreplace(subs) for e in h_exprs]
    gradU = sp.lambdify([q], [sp.diff(U, x) for x in q], "numpy")
    hessU = sp.lambdify([q], sp.hessian(U, q).tolist(), "numpy")
    Jh = sp.lambdify([q], sp.Matrix(h).jacobian(q).tolist(), "numpy")
    hess_h = [sp.lambdify([q], sp.hessian(e, q).tolist(), "numpy") for e in h]

    def H(x: np.ndarray) -> np.ndarray:
        J = np.array(Jh(x), dtype=float)
        Gv = np.linalg.solve(J.T, np.array(gradU(x), dtype=float))
        inner = np.array(hessU(x), dtype=float) - sum(Gv[k] * np.array(hess_h[k](x), dtype=float) for k in range(len(h)))
        Ji = np.linalg.inv(J)
        return Ji.T @ inner @ Ji

    return H


def test_theta_hessian_fd_matches_exact_chain_rule_cartesian_forces() -> None:
    """Underactuated, nonlinear g (model y) and gravity: FD Hessian at non-equilibrium q vs exact."""
    system, syn = synthesized("cartesian_forces")
    y = list(system.symbolic.y)
    u_rows = syn.unactuated_rows
    h = [*y, *(system.symbolic.q[k] for k in u_rows)]
    H_exact = _exact_theta_hessian(system, h)
    rng = np.random.default_rng(3)
    checked = 0
    for q in rng.uniform(-2.5, 2.5, (12, 3)):
        if np.linalg.cond(syn.coords.h_jacobian(q)) > 1e3:
            continue  # near det J_h = 0 the FD error bound is large; skip such draws (deterministic seed)
        H_fd, err = POT.theta_hessian(system, syn.coords, q, with_error=True)
        He = H_exact(q)
        scale = np.max(np.abs(He))
        assert np.max(np.abs(H_fd - He)) <= 1e-6 * scale
        assert np.all(np.abs(H_fd - He) <= 10 * err + 1e-12 * scale)
        checked += 1
    assert checked >= 6


def test_theta_hessian_fd_matches_exact_chain_rule_spring_mechanism() -> None:
    """Fully actuated, θ = g(q) with nonlinear closed form (symbolic synthesis), M(q), gravity."""
    system, syn = synthesized("spring_mechanism")
    H_exact = _exact_theta_hessian(system, list(syn.theta_expressions))
    for q in ([0.9, -0.5], [0.4, 0.3], [2.0, -2.5], [-1.0, 0.7]):
        q = np.array(q)
        H_fd = POT.theta_hessian(system, syn.coords, q)
        He = H_exact(q)
        assert np.max(np.abs(H_fd - He)) <= 1e-6 * np.max(np.abs(He))


def test_stiffness_at_equilibrium_equals_pulled_back_theta_hessian() -> None:
    """At an equilibrium (G = (u_ff, 0)): ∇²U − Σ_j u_ff,j ∇²g_j = J_hᵀ ∇²_θU_θ J_h (two FD routes)."""
    system, syn = synthesized("cartesian_forces")
    tg = CL.target(system, syn.coords, {"t": 0.0, "u": [2.0, 15.0]}, q_guess=np.array([0.5, 0.9, 0.6]))
    np.testing.assert_allclose(tg.u_ff, [2.0, 15.0], rtol=1e-8)  # J_h^{-T} A = (I; 0)
    np.testing.assert_allclose(POT.theta_gradient(system, syn.coords, tg.q_d)[2:], 0.0, atol=1e-8)
    lin = L.linearize(system, tg.q_d, tg.u_ff)
    J = syn.coords.h_jacobian(tg.q_d)
    pulled = J.T @ POT.theta_hessian(system, syn.coords, tg.q_d) @ J
    np.testing.assert_allclose(lin.K_U, pulled, atol=1e-6 * np.max(np.abs(pulled)))


# --------------------------------------------------------------------------------------------------
# double_well: α = k2, violations
# --------------------------------------------------------------------------------------------------


def test_double_well_alpha_is_k2_and_low_kp_is_flagged() -> None:
    system, syn = synthesized("double_well")
    k2 = par(system)["k2"]
    sched = [{"t": 0.0, "theta_a": [0.5]}, {"t": 2.0, "theta_a": [0.3]}]
    low = CL.certify(system, syn.coords, sched, {"k_p": 0.5, "k_d": 1.0}, samples=64, seed=2)
    # sup_x1 (k2 − 3 k4 x1²) = k2 at x1 = 0; refined from the best sample (FD Hessian error ~1e-9)
    assert low.alpha == pytest.approx(k2, abs=1e-6)
    assert abs(low.alpha_argmax[0]) < 1e-3
    assert low.alpha <= k2 + 1e-7  # never above the true sup
    assert any("K_P > alpha I violated" in v for v in low.violations)
    assert low.kp_margin == pytest.approx(0.5 - k2, abs=1e-6)
    ok = CL.certify(system, syn.coords, sched, {"k_p": 8.0, "k_d": 1.0}, samples=64, seed=2)
    assert not any("K_P" in v for v in ok.violations) and ok.kp_margin > 3.9
    # targets: wells are natural equilibria (u_ff = 0); θ_ad = 0.3 needs u_ff = k4 x³ − k2 x
    t0, t1 = ok.schedule.targets
    np.testing.assert_allclose(t0.q_d, [0.5, 0.5], atol=1e-12)
    assert abs(t0.u_ff[0]) < 1e-9 and t0.equilibrium_residual < 1e-10
    p = par(system)
    np.testing.assert_allclose(t1.q_d, [0.3, 0.3], atol=1e-12)
    assert t1.u_ff[0] == pytest.approx(p["k4"] * 0.3**3 - k2 * 0.3, rel=1e-9)
    # U_uu = kc everywhere
    assert ok.cond22_min_eig == pytest.approx(p["kc"], rel=1e-8)
    np.testing.assert_allclose(ok.cond22_targets, p["kc"], rtol=1e-8)


def test_auto_kp_rule() -> None:
    system, syn = synthesized("double_well")
    rep = CL.certify(system, syn.coords, [{"t": 0.0, "theta_a": [0.5]}], {"k_p": "auto", "k_d": 1.0}, samples=32)
    assert rep.kp_auto
    expected = max(rep.alpha, 0) + 0.5 * max(abs(rep.alpha), rep.stiffness_scale)
    np.testing.assert_allclose(rep.gains.K_P, expected * np.eye(1))
    assert rep.kp_margin > 0 and not any("K_P" in v for v in rep.violations)
    # negative α (open-loop convex potential) still gives a positive K_P
    assert GS.auto_kp(-3.0, 1.0, 0.5) == pytest.approx(1.5)
    assert GS.auto_kp(4.0, 1.0, 0.5) == pytest.approx(6.0)


def test_condition_22_and_21_violations_are_reported() -> None:
    system, syn = synthesized("double_well", {"kc": -1.0, "c2": 0.0})
    rep = CL.certify(system, syn.coords, [{"t": 0.0, "theta_a": [0.0]}], {"k_p": 8.0, "k_d": 1.0},
                         samples=16, refine=0)
    assert rep.cond22_min_eig == pytest.approx(-1.0, rel=1e-8)
    assert rep.cond21_min_eig == pytest.approx(0.0, abs=1e-15)
    assert any("condition (22) violated" in v for v in rep.violations)
    assert any("condition (21) violated" in v for v in rep.violations)


def test_gain_config_parsing() -> None:
    spec = GS.parse_gains({"k_p": [1.0, 2.0], "k_d": 3.0, "k_i": [[1.0, 0.1], [0.1, 2.0]], "gamma": 2.0,
                          "k_p_q": 7.0, "name": "ignored"}, 2)
    np.testing.assert_array_equal(spec.K_P, np.diag([1.0, 2.0]))
    np.testing.assert_array_equal(spec.K_D, 3.0 * np.eye(2))
    np.testing.assert_array_equal(spec.K_I, [[1.0, 0.1], [0.1, 2.0]])
    assert spec.gamma == 2.0 and spec.k_P_q == 7.0 and spec.k_D_q is None
    assert GS.parse_gains({"k_d": 1.0}, 2).K_P is None  # k_p defaults to auto
    with pytest.raises(ValueError, match="k_d is required"):
        GS.parse_gains({"k_p": 1.0}, 2)
    with pytest.raises(ValueError, match="gamma"):
        GS.parse_gains({"k_d": 1.0, "gamma": 0.0}, 2)
    with pytest.raises(ValueError, match="shape"):
        GS.parse_gains({"k_d": [1.0, 2.0, 3.0]}, 2)


def test_schedule_config_errors() -> None:
    system, syn = synthesized("spring_mass_2dof")
    n, m = system.n, system.m
    with pytest.raises(ValueError, match="first step must start at t = 0"):
        TG.parse_steps([{"t": 1.0, "theta_a": [0.1]}], n, m)
    with pytest.raises(ValueError, match="exactly one of"):
        TG.parse_steps([{"t": 0.0, "theta_a": [0.1], "u": [1.0]}], n, m)
    with pytest.raises(ValueError, match="list of 2 numbers"):
        TG.parse_steps([{"t": 0.0, "q_d": [0.1]}], n, m)


def test_steps_are_parsed_once_into_frozen_step_specs() -> None:
    """Issue 9: the config is parsed at the edge (parse_steps, parse_gains); the numerics take typed values."""
    system, syn = synthesized("cartesian_forces")
    n, m = system.n, system.m
    steps = TG.parse_steps([{"t": 1.5, "q_d": [0.6, "4/5", 0.5]},
                            {"t": 0, "u": [2.0, 15.0], "q_guess": [0.5, 0.9, 0.6], "note": "ignored"}], n, m)
    assert [(s.t, s.kind) for s in steps] == [(0.0, "u"), (1.5, "q_d")]  # sorted by t
    np.testing.assert_array_equal(steps[0].value, [2.0, 15.0])
    np.testing.assert_array_equal(steps[0].q_guess, [0.5, 0.9, 0.6])
    np.testing.assert_array_equal(steps[1].value, [0.6, 0.8, 0.5])
    assert steps[1].q_guess is None
    with pytest.raises(dataclasses.FrozenInstanceError):
        steps[0].t = 2.0  # type: ignore[misc]
    with pytest.raises(ValueError, match="read-only"):
        steps[0].value[0] = 1.0
    with pytest.raises(ValueError, match="kind must be one of"):
        TG.StepSpec(t=0.0, kind="x_d", value=np.zeros(2))  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="needs 2 numbers"):  # a hand-built step of the wrong size
        TG.make_target(system, syn.coords, TG.StepSpec(t=0.0, kind="u", value=np.zeros(3)))
    # the typed steps give the targets of the config steps (same q_guess, same solves)
    by_spec = TG.build_schedule(system, syn.coords, steps)
    by_cfg = CL.schedule(system, syn.coords, [{"t": 0.0, "u": [2.0, 15.0], "q_guess": [0.5, 0.9, 0.6]},
                                              {"t": 1.5, "q_d": [0.6, 0.8, 0.5]}])
    for a, b in zip(by_spec.targets, by_cfg.targets):
        np.testing.assert_array_equal(a.q_d, b.q_d)
    # the numerics refuse raw config
    with pytest.raises(TypeError, match="StepSpec"):
        TG.make_target(system, syn.coords, {"t": 0.0, "u": [2.0, 15.0]})  # type: ignore[arg-type]
    with pytest.raises(TypeError, match="GainSpec"):
        G.select_gains(system, syn.coords, steps, {"k_p": 5.0, "k_d": 1.0}, samples=4)  # type: ignore[arg-type]


def test_sati_certificate_consistent_with_abscissa() -> None:
    """Report of the P-satI-D certificate: γ̄ per target consistent with the abscissa at the configured γ."""
    system, syn = synthesized("double_well")
    rep = CL.certify(system, syn.coords, [{"t": 0.0, "theta_a": [0.3]}],
                         {"k_p": 8.0, "k_d": 2.0, "k_i": 8.0, "gamma": 1.0}, samples=32)
    assert "numerical certificate" in rep.certificate
    gb = rep.gamma_bar[0]
    assert np.isfinite(gb) and rep.gamma_range[0] < gb < rep.gamma_range[1]
    assert (rep.sati_abscissa[0] < 0) == (1.0 > gb)
    lin = L.linearize(system, rep.schedule.targets[0].q_d, rep.schedule.targets[0].u_ff)
    F = lambda g: L.closed_loop_matrix(lin, rep.gains.K_P, rep.gains.K_D, rep.gains.K_I, g)  # noqa: E731
    assert L.spectral_abscissa(F(gb * 1.001)) < 0 <= L.spectral_abscissa(F(gb * 0.999))


def test_soft_rod_targets_round_trip() -> None:
    """GVS soft rod (pcc_soft, model y): the u step and the θ step of its θ_ad give the same equilibrium
    and holding input (two different solves: statics in q, and the (q, u) statics with g(q) = θ_ad)."""
    system, syn = synthesized("pcc_soft")
    u = np.array([0.6, 0.35, 0.1])
    by_u = CL.target(system, syn.coords, {"t": 0.0, "u": u.tolist()})
    by_theta = CL.target(system, syn.coords, {"t": 0.0, "theta_a": by_u.theta_ad.tolist()})
    assert np.max(np.abs(by_theta.q_d - by_u.q_d) / np.ptp(system.domain, axis=1)) <= 1e-8
    np.testing.assert_allclose(by_theta.u_ff, u, rtol=1e-7)
    # [∂U_θ/∂θ]_a = u and [∂U_θ/∂θ]_u = 0 at the equilibrium (Property 2 with J_h^{-T} A = (I; 0))
    Gq = POT.theta_gradient(system, syn.coords, by_u.q_d)
    np.testing.assert_allclose(Gq[:3], u, rtol=1e-8)
    np.testing.assert_allclose(Gq[3:], 0.0, atol=1e-8 * np.max(np.abs(u)))
    np.testing.assert_allclose(by_u.theta_ud, syn.coords.h(by_u.q_d)[3:])


def test_report_payload_is_flat_and_complete() -> None:
    """The codec stores a GainReport flat: targets stacked along T, gains beside them, text as str arrays."""
    system, syn = synthesized("spring_mass_2dof")
    rep = CL.certify(system, syn.coords, [{"t": 0.0, "theta_a": [0.2]}, {"t": 1.0, "q_d": [0.1, 0.3]},
                                             {"t": 2.0, "u": [1.0]}], {"k_p": 5.0, "k_d": 1.0, "k_i": 2.0},
                         samples=8, refine=0)
    d = to_payload(rep)
    assert d["q_d"].shape == (3, 2) and d["theta_ad"].shape == (3, 1) and d["theta_ud"].shape == (3, 1)
    assert list(d["kind"]) == ["theta_a", "q_d", "u"]
    assert np.isnan(d["q_requested"][0]).all() and not np.isnan(d["q_requested"][1]).any()
    np.testing.assert_array_equal(d["u_requested"][2], [1.0])
    assert d["alpha"] == rep.alpha and d["gamma_bar"].shape == (3,) and isinstance(d["certificate"], str)
    for v in d.values():
        assert isinstance(v, (np.ndarray, float, bool, str, np.floating)), type(v)


# --------------------------------------------------------------------------------------------------
# Quasi-static rates of the integral modes of (24) (issue 8, item 4)
# --------------------------------------------------------------------------------------------------


@pytest.mark.parametrize("k1", [2.0, -2.0], ids=["stiff_wall", "negative_wall"])
def test_integral_rates_closed_form_bound_and_spectral_abscissa(k1: float) -> None:
    """λ = k_I/(γ(k_P + κ)), κ = 1/(aᵀK⁻¹a) by hand; the bound k_I/(γ k_P) holds iff κ ≥ 0; and the slowest
    eigenvalue of the linearized (24) tends to −λ as the integral becomes slow next to the mechanics."""
    system, syn = synthesized("spring_mass_2dof", {"k1": k1, "c1": 3.0, "c2": 2.0})
    _, _, K, _, a, _ = spring_mass_closed_form(system)
    kappa = 1.0 / (a @ np.linalg.solve(K, a))
    tg = CL.target(system, syn.coords, {"t": 0.0, "theta_a": [0.2]})
    lin = L.linearize(system, tg.q_d, tg.u_ff)
    k_P, k_D, gamma = 5.0, 2.0, 0.7
    rel = []
    for k_I in (0.1, 0.01):
        KP, KD, KI = k_P * np.eye(1), k_D * np.eye(1), k_I * np.eye(1)
        rates, kap = L.integral_rates(lin, KP, KI, gamma)
        np.testing.assert_allclose(kap, [kappa], rtol=1e-6)
        np.testing.assert_allclose(rates, [k_I / (gamma * (k_P + kappa))], rtol=1e-6)
        bound = L.rate_bound(KP, KI, gamma)
        assert bound == pytest.approx(k_I / (gamma * k_P), rel=1e-12)
        assert (rates[0] <= bound) == (kappa >= 0)
        sa = L.spectral_abscissa(L.closed_loop_matrix(lin, KP, KD, KI, gamma))
        rel.append(abs(sa + rates[0]) / rates[0])
    assert rel[1] < 0.03 and rel[1] < 0.2 * rel[0]  # O(λ τ_mech): ten times slower, ten times closer


def test_gains_report_stores_rates_settling_times_and_windows() -> None:
    system, syn = synthesized("spring_mass_2dof", {"k1": 2.0, "c1": 3.0, "c2": 2.0})
    steps = [{"t": 0.0, "theta_a": [0.2]}, {"t": 3.0, "theta_a": [0.25]}]
    cfg = {"k_p": 5.0, "k_d": 2.0, "k_i": 0.1, "gamma": 1.0}
    rep = CL.certify(system, syn.coords, steps, cfg, samples=8, refine=0, settle_tolerance=1e-3, horizon=1000.0)
    lam = np.array([r[0] for r in rep.integral_rates])
    np.testing.assert_allclose(rep.initial_error, [0.2, 0.05], rtol=1e-12)
    np.testing.assert_allclose(rep.window, [3.0, 997.0])
    np.testing.assert_allclose(rep.settle_time, np.log(np.array([0.2, 0.05]) / 1e-3) / lam, rtol=1e-12)
    assert rep.rate_bound == pytest.approx(0.1 / 5.0)
    short = [n for n in rep.notes if "shorter than the quasi-static time" in n]
    assert len(short) == 1 and short[0].startswith("target 1:")  # 3 s < ln(200)/0.017 s; 997 s > ln(50)/0.017 s
    assert L.settle_time(1e-4, 1e-3, 0.5) == 0.0 and L.settle_time(1.0, 1e-3, 0.0) == np.inf

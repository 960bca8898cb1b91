"""Synthesis of actuation coordinates (Thm. 1, Cor. 1, Thm. 2) on the paper's examples.

Printed closed forms of the paper are checked against its printed A(q), never copied: see
``test_spring_printed_y_is_correct``, ``test_pcc_printed_y_has_the_sign_of_d_flipped`` and
``test_pcc_equation_17_misprints``.
"""

from __future__ import annotations

import dataclasses
from typing import Sequence

import numpy as np
import pytest
import scipy.integrate
import sympy as sp

from collocate.theory.coordinate_maps import CoordinateInverseError
from collocate.theory.coordinates import NotCollocatedError, synthesize
from collocate.theory.symbolic_integration import staircase_integral
from collocate.theory.verification import compare_printed
from collocate.theory.integrability import check_system
from collocate.theory.zero_decision import decide_zero_batch
from collocate.core.numeric import gauss_legendre_01
from collocate.core.system import System
from symbolic_systems import R, a, b, d, l1, l2, pcc, q, q1, q2, satellite, spring_mechanism, tendon_finger


q3 = sp.Symbol("q3")
r3 = sp.sqrt(3)


def exact_zero(M: sp.Matrix) -> bool:
    return all(sp.simplify(e) == 0 for e in M)


def jacobian_is_AT(system: System, syn) -> bool:  # noqa: ANN001
    sym = system.symbolic
    J = sp.Matrix(syn.y_expressions).jacobian(sym.q)
    return exact_zero(J - sym.A[:, list(syn.y_columns)].T)


# ------------------------------------------------------------------------------ Ex. 3


def test_spring_g_exact_and_vanishing_at_reference() -> None:
    s = spring_mechanism()
    syn = synthesize(s, check_system(s))
    assert syn.method == "symbolic" and syn.actuation == "fully" and syn.verified
    assert syn.jacobian_exact and syn.power_invariance_exact
    assert jacobian_is_AT(s, syn)
    at_ref = {q1: sp.Integer(1), q2: sp.Rational(1, 5)}
    assert all(sp.simplify(e.xreplace(at_ref)) == 0 for e in syn.y_expressions)
    np.testing.assert_allclose(syn.g_at_reference, 0.0, atol=1e-15)
    assert syn.theta_u_source == "none" and syn.theta_expressions == syn.y_expressions
    # det J_h = det Aᵀ = −l1 l2 s1 c12: vanishes on q1 ∈ {0, π} and q1 + q2 = π/2 (mod π)
    assert sp.simplify(syn.det_J_h + l1 * l2 * sp.sin(q1) * sp.cos(q1 + q2)) == 0
    zeros = {(z.lhs, sp.simplify(z.rhs)) for z in syn.det_J_h_zeros}
    assert {(q1, 0), (q1, sp.pi), (q1, sp.pi / 2 - q2)} <= zeros
    assert syn.verification.jacobian_residual < 1e-8 and syn.verification.jacobian_ratio <= 1.0
    assert syn.verification.power_invariance_residual < 1e-12


def test_spring_printed_y_is_correct() -> None:
    # Ex. 3 prints y = (l1 c1, l1 s1 + l2 s12): ∂y1/∂q = (−l1 s1, 0) = A_1ᵀ and
    # ∂y2/∂q = (l1 c1 + l2 c12, l2 c12) = A_2ᵀ, so it is right (up to the constant of g(q*) = 0).
    s = spring_mechanism()
    printed = [l1 * sp.cos(q1), l1 * sp.sin(q1) + l2 * sp.sin(q1 + q2)]
    chk = compare_printed(s, printed)
    assert chk.matches and chk.mismatches == ()
    syn = synthesize(s, check_system(s))
    for p, g in zip(printed, syn.y_expressions):
        diff = sp.simplify(p - g)
        assert not diff.has(q1) and not diff.has(q2)


# ------------------------------------------------------------------------------ Ex. 4


def test_tendon_printed_g_and_A_o_theta() -> None:
    s = tendon_finger()
    chk = check_system(s)
    printed = [-2 * sp.sqrt(a**2 + b**2) * sp.cos(sp.atan(a / b) + q / 2), -R * q]
    assert compare_printed(s, printed).matches  # Ex. 4's y is right
    syn = synthesize(s, chk)
    assert syn.actuation == "over" and syn.verified and syn.jacobian_exact
    # the check chose A_a = column 2 (−R): θ = −R (q − q*), and y keeps both integrable columns
    assert syn.y_columns == (1, 0) and syn.theta_columns == (1,)
    assert sp.simplify(syn.theta_expressions[0] - (-R * (q - sp.Rational(3, 10)))) == 0
    # eq. (8): A_{o,θ} = A_a⁻¹ A_o
    expected = -sp.sqrt(a**2 + b**2) * sp.sin(sp.atan(a / b) + q / 2) / R
    assert sp.simplify(syn.A_o_theta[0, 0] - expected) == 0
    assert syn.verification.power_invariance_residual < 1e-12
    # h is affine here: h⁻¹ is exact from any guess
    qs = np.array([[0.1], [0.7], [1.4]])
    np.testing.assert_allclose(syn.coords.h_inverse(syn.coords.h(qs)), qs, atol=1e-13)


def test_tendon_with_first_column_as_A_a() -> None:
    s = tendon_finger()
    chk = dataclasses.replace(check_system(s), selected_columns=(0,), other_columns=(1,))
    syn = synthesize(s, chk)
    assert syn.y_columns == (0, 1) and syn.verified
    expected = -R / (sp.sqrt(a**2 + b**2) * sp.sin(sp.atan(a / b) + q / 2))
    assert sp.simplify(syn.A_o_theta[0, 0] - expected) == 0
    # det J_h = A_1 vanishes at the singular configuration q = −2 atan(a/b) of Ex. 4
    assert any(sp.simplify(z.rhs + 2 * sp.atan(a / b)) == 0 for z in syn.det_J_h_zeros)
    qs = np.array([[0.2], [1.1]])
    np.testing.assert_allclose(syn.coords.h_inverse(syn.coords.h(qs)), qs, atol=1e-12)


# ------------------------------------------------------------------------------ Ex. 5


def pcc_printed_y(q: Sequence[sp.Symbol]) -> list[sp.Expr]:
    k1, p1, L1, k2, p2, L2 = q
    C = k1 * sp.cos(p1) + k2 * sp.cos(p2)
    S = k1 * sp.sin(p1) + k2 * sp.sin(p2)
    return [L1 + L2 + d * C, L1 + L2 - d / 2 * C + r3 / 2 * d * S, L1 + L2 - d / 2 * C - r3 / 2 * d * S]


def pcc_printed_theta_u(q: Sequence[sp.Symbol]) -> list[sp.Expr]:
    k1, p1, L1 = q[:3]
    c, s = sp.cos(p1), sp.sin(p1)
    return [L1 + d * k1 * c, L1 - d / 2 * k1 * c + r3 / 2 * d * k1 * s, L1 - d / 2 * k1 * c - r3 / 2 * d * k1 * s]


def test_pcc_printed_y_has_the_sign_of_d_flipped() -> None:
    s = pcc(2)
    q = s.symbolic.q
    printed = pcc_printed_y(q)
    chk = compare_printed(s, printed)
    assert not chk.matches
    # exactly the κ and φ entries disagree (each by a factor −1); the δL entries agree
    assert {(c, k) for c, k, _, _ in chk.mismatches} == {(c, k) for c in range(3) for k in (0, 1, 3, 4)}
    for c, k, printed_derivative, A_entry in chk.mismatches:
        assert sp.simplify(printed_derivative + A_entry) == 0
    # with d → −d the printed y integrates eq. (15)
    assert compare_printed(s, [e.subs(d, -d) for e in printed]).matches
    syn = synthesize(s, check_system(s))
    for p, g in zip(printed, syn.y_expressions):
        diff = sp.simplify(p.subs(d, -d) - g)
        assert not any(diff.has(x) for x in q)


def test_pcc_with_paper_theta_u() -> None:
    s = pcc(2)
    q = s.symbolic.q
    # det J_h is a report item under its own budget: generous here so the test does not depend on load
    syn = synthesize(s, check_system(s), theta_u=pcc_printed_theta_u(q), det_max_ops=None)
    assert syn.theta_u_source == "user" and syn.verified
    assert syn.jacobian_exact and syn.power_invariance_exact
    assert syn.verification.power_invariance_residual < 1e-10
    assert syn.det_J_h is not None and sp.simplify(syn.det_J_h + sp.Rational(27, 4) * d**4 * q[0] * q[3]) == 0
    assert np.isfinite(syn.verification.max_condition) and syn.verification.min_abs_det > 0.0
    Q = syn.verification.samples[:4]
    guess = Q + 1e-2 * np.array([1.0, 0.1, 1e-3] * 2)
    np.testing.assert_allclose(syn.coords.h_inverse(syn.coords.h(Q), guess), Q, atol=1e-10)


def printed_eq17(q: Sequence[sp.Symbol], fixed: bool) -> sp.Matrix:
    """J_h^{-T} as printed in eq. (17); ``fixed`` replaces entries (5, 2) and (6, 2) (1-based)."""
    k1, p1, _, k2, p2, _ = q
    c2, s2, c5, s5 = sp.cos(p1), sp.sin(p1), sp.cos(p2), sp.sin(p2)
    h, t = sp.Rational(1, 2), sp.Rational(1, 3)
    u = 2 / (3 * d)
    P = sp.Matrix([
        [0, 0, 0, -u * c5, u / k2 * s5, t],
        [0, 0, 0, u * (h * c5 - r3 / 2 * s5), -u / k2 * (h * s5 + r3 / 2 * c5), t],
        [0, 0, 0, u * (h * c5 + r3 / 2 * s5), -u / k2 * (h * s5 - r3 / 2 * c5), t],
        [-u * c2, u / k1 * s2, t, u * c5, -u / k2 * s5, -t],
        [u * (h * c2 - r3 / 2 * s2), -u * (h * c2 + r3 / 2 * s2), t, -u * (h * c5 - r3 / 2 * s5), u / k2 * (h * s5 + r3 / 2 * c5), -t],
        [u * (h * c2 + r3 / 2 * s2), -u * (h * c2 - r3 / 2 * s2), t, -u * (h * c5 + r3 / 2 * s5), u / k2 * (h * s5 - r3 / 2 * c5), -t],
    ])
    if fixed:  # the pattern of entries (2, 5) and (3, 5), body 1 instead of body 2
        P[4, 1] = -u / k1 * (h * s2 + r3 / 2 * c2)
        P[5, 1] = -u / k1 * (h * s2 - r3 / 2 * c2)
    return P


def _zero_entries(M: sp.Matrix, s: System) -> list[bool]:
    status, _, _ = decide_zero_batch(list(M), s.symbolic.q, s.symbolic.parameters, s.domain, timeout=10.0)
    return [st == "zero" for st in status]


def test_pcc_equation_17_misprints() -> None:
    # (17) is J_h^{-T} for y = g (the sign of eq. (15)) and θ_u = the first-body tendon elongations
    # with the same sign (the printed θ_u with d → −d), except entries (5, 2) and (6, 2), which must
    # read −2/(3 d q1) (½ s2 ± √3/2 c2). Checked without inverses: P = J_h^{-T} ⇔ P J_hᵀ = I.
    s = pcc(2)
    q = s.symbolic.q
    theta_u = [e.subs(d, -d) for e in pcc_printed_theta_u(q)]
    syn = synthesize(s, check_system(s), theta_u=theta_u)
    J_h = sp.Matrix(syn.theta_expressions).jacobian(q)
    assert all(_zero_entries(printed_eq17(q, fixed=True) * J_h.T - sp.eye(6), s))
    ok = np.array(_zero_entries(printed_eq17(q, fixed=False) * J_h.T - sp.eye(6), s)).reshape(6, 6)
    assert ok[:4].all() and not ok[4:].any()  # only rows 5 and 6 of the product are wrong
    # and (17) as printed does not map A to (I; 0): rows 5, 6 of P A are nonzero
    PA = printed_eq17(q, fixed=False) * s.symbolic.A
    zero_rows = np.array(_zero_entries(PA[3:, :], s)).reshape(3, 3)
    assert zero_rows[0].all() and not zero_rows[1:].all()


@pytest.mark.parametrize("bodies", [2, 4])
def test_pcc_complementary_theta_u(bodies: int) -> None:
    s = pcc(bodies)
    chk = check_system(s)
    syn = synthesize(s, chk, det_max_ops=None)  # det J_h of any size (Ex. 5: above DET_MAX_OPS)
    assert syn.method == "symbolic" and syn.verified and syn.theta_u_source == "complementary"
    assert jacobian_is_AT(s, syn)
    q = s.symbolic.q
    assert syn.theta_u_expressions == tuple(q[k] for k in chk.unactuated_rows)
    # with unit rows for θ_u, det J_h = ± det A_a (eq. (12))
    A_a = s.symbolic.A[list(chk.actuated_rows), :]
    assert sp.simplify(syn.det_J_h ** 2 - A_a.det() ** 2) == 0
    Q = syn.verification.samples[:3]
    np.testing.assert_allclose(syn.coords.h_inverse(syn.coords.h(Q), Q + 1e-3), Q, atol=1e-10)


# ------------------------------------------------------------------------------ both paths


@pytest.mark.parametrize("factory", [spring_mechanism, tendon_finger, pcc], ids=["spring", "tendon", "pcc"])
def test_symbolic_and_quadrature_agree(factory) -> None:  # noqa: ANN001
    s = factory()
    chk = check_system(s)
    sym_syn = synthesize(s, chk, method="symbolic")
    num_syn = synthesize(s, chk, method="numeric")
    assert sym_syn.method == "symbolic" and num_syn.method == "quadrature"
    assert num_syn.verified and num_syn.y_expressions is None
    Q = sym_syn.verification.samples
    y_s, y_n = sym_syn.coords.y(Q), num_syn.coords.y(Q)
    scale = np.max(np.abs(y_s)) + 1.0
    np.testing.assert_allclose(y_n, y_s, rtol=0, atol=1e-12 * scale)
    np.testing.assert_allclose(num_syn.coords.h(Q), sym_syn.coords.h(Q), rtol=0, atol=1e-12 * scale)
    np.testing.assert_allclose(num_syn.coords.h_jacobian(Q), sym_syn.coords.h_jacobian(Q), rtol=0, atol=1e-12)


def test_symbolic_timeout_falls_back_to_quadrature() -> None:
    s = spring_mechanism()
    syn = synthesize(s, check_system(s), symbolic_timeout=0.0)
    assert syn.method == "quadrature" and syn.verified
    assert any("quadrature" in note for note in syn.notes)


def test_not_collocated_raises_naming_the_column() -> None:
    s = satellite()
    with pytest.raises(NotCollocatedError, match=r"columns \[2\] of A"):
        synthesize(s, check_system(s))


def test_staircase_integral_general_potential() -> None:
    # A = ∇φ with φ = q1² q2 + sin(q2 q3) + exp(q1) q3: g = φ − φ(q*), exactly
    phi = q1**2 * q2 + sp.sin(q2 * q3) + sp.exp(q1) * q3
    qs = (q1, q2, q3)
    ref = (sp.Rational(1, 2), sp.Integer(-1), sp.Rational(1, 3))
    g = staircase_integral([sp.diff(phi, x) for x in qs], qs, ref)
    assert sp.simplify(g - (phi - phi.subs(dict(zip(qs, ref))))) == 0


def test_batched_shapes_and_errors() -> None:
    s = spring_mechanism()
    syn = synthesize(s, check_system(s))
    Q = syn.verification.samples[:6].reshape(2, 3, 2)
    assert syn.coords.y(Q).shape == (2, 3, 2) and syn.coords.h(Q).shape == (2, 3, 2)
    assert syn.coords.y_jacobian(Q).shape == (2, 3, 2, 2) and syn.coords.h_jacobian(Q).shape == (2, 3, 2, 2)
    np.testing.assert_allclose(syn.coords.y_jacobian(Q)[1, 2], s.actuation_matrix(Q[1, 2]).T, atol=1e-14)
    with pytest.raises(ValueError):
        syn.coords.y(np.zeros(3))
    with pytest.raises(CoordinateInverseError):
        syn.coords.h_inverse(np.array([10.0, 10.0]))  # |y1| ≤ l1 = 0.5: outside the image of h


# ------------------------------------------------------------------------------ no closed form


_X, _W = gauss_legendre_01(40)


def _phi(q: np.ndarray) -> np.ndarray:
    """Potentials without elementary closed form, by scipy.integrate.quad (independent of _A)."""
    f1 = scipy.integrate.quad(lambda x: np.exp(-(q[0] * x) ** 2) * np.cos(q[1] * x), 0, 1, epsabs=1e-14)[0] + q[2]
    f2 = scipy.integrate.quad(lambda x: np.sin(q[0] * x + q[2] * x**2) / (1 + x), 0, 1, epsabs=1e-14)[0]
    return np.array([f1, f2])


def _A_no_closed_form(q: np.ndarray) -> np.ndarray:
    """A = [∇φ1, ∇φ2], differentiating under the integral sign, by 40-point Gauss-Legendre."""
    x, w = _X, _W
    e = np.exp(-(q[0] * x) ** 2)
    arg = q[0] * x + q[2] * x**2
    col1 = [w @ (-2 * q[0] * x**2 * e * np.cos(q[1] * x)), w @ (-x * e * np.sin(q[1] * x)), 1.0]
    col2 = [w @ (x * np.cos(arg) / (1 + x)), 0.0, w @ (x**2 * np.cos(arg) / (1 + x))]
    return np.array([col1, col2]).T


def numeric_only_system() -> System:
    return System(
        name="no_closed_form", description="gradients of integrals", coordinates=("x1", "x2", "x3"),
        n_inputs=2, domain=np.array([[-1.0, 1.5], [-2.0, 2.0], [-1.0, 1.0]]),
        reference=np.array([0.2, 0.1, -0.3]), actuation_matrix=_A_no_closed_form,
    )


def test_no_closed_form_end_to_end_path_independence() -> None:
    s = numeric_only_system()
    chk = check_system(s)
    assert chk.collocated and all(c.decided_by == "numeric" and c.symbolic_status == "unavailable" for c in chk.columns)
    syn = synthesize(s, chk)
    assert syn.method == "quadrature" and syn.verified and syn.y_expressions is None
    assert syn.theta_u_source == "complementary" and len(chk.unactuated_rows) == 1
    q_star = s.reference
    rng = np.random.default_rng(11)
    for q in rng.uniform(s.domain[:, 0], s.domain[:, 1], size=(4, 3)):
        g = syn.coords.y(q)
        # (1) the potentials themselves, by adaptive quadrature
        np.testing.assert_allclose(g, _phi(q) - _phi(q_star), rtol=0, atol=1e-11)
        # (2) path independence: the staircase path q* → (q1, q2*, q3*) → (q1, q2, q3*) → q
        total = np.zeros(2)
        corner = q_star.copy()
        for k in range(3):
            def integrand(t: float, k: int = k, corner: np.ndarray = corner.copy(), col: int = 0) -> float:
                x = corner.copy()
                x[k] = t
                return _A_no_closed_form(x)[k, col]
            for col in range(2):
                total[col] += scipy.integrate.quad(lambda t: integrand(t, col=col), corner[k], q[k], epsabs=1e-13)[0]
            corner[k] = q[k]
        np.testing.assert_allclose(g, total, rtol=0, atol=1e-11)
    Q = syn.verification.samples[:3]
    np.testing.assert_allclose(syn.coords.h_inverse(syn.coords.h(Q), Q + 1e-3), Q, atol=1e-10)


def test_model_coordinates_are_used_and_verified() -> None:
    s0 = pcc(2)
    q = s0.symbolic.q
    y_true = [e.subs(d, -d) for e in pcc_printed_y(q)]  # correct y up to a constant
    f = sp.lambdify([list(q)], [e.subs(d, 0.01) + 5.0 for e in y_true], "numpy")
    own_y = lambda x: np.asarray(f(np.asarray(x, float)), float)  # noqa: E731
    # Without a closed form of A (as for soft rods) the model's y is used and verified numerically.
    s = dataclasses.replace(s0, actuation_coordinates=own_y, symbolic=None)
    chk = check_system(s)
    syn = synthesize(s, chk)
    assert syn.method == "model" and syn.verified and syn.verification.jacobian_ratio <= 1.0
    np.testing.assert_allclose(syn.g_at_reference, f(s.reference), atol=1e-14)
    quad = synthesize(s, chk, method="numeric")
    assert quad.method == "quadrature"
    Q = syn.verification.samples
    np.testing.assert_allclose(syn.coords.y(Q) - syn.g_at_reference, quad.coords.y(Q), atol=1e-12)


def test_closed_form_is_derived_and_compared_with_the_models_own_y() -> None:
    """With a closed form, g is derived from A even when the model knows y; the model's y must agree up
    to a constant. The paper's printed y of Ex. 5 (d-terms of the wrong sign) is caught."""
    s0 = pcc(2)
    q = s0.symbolic.q
    chk = check_system(s0)
    for y_exprs, agrees in (([e.subs(d, -d) for e in pcc_printed_y(q)], True), (pcc_printed_y(q), False)):
        f = sp.lambdify([list(q)], [e.subs(d, 0.01) + 5.0 for e in y_exprs], "numpy")
        s = dataclasses.replace(s0, actuation_coordinates=lambda x, f=f: np.asarray(f(np.asarray(x, float)), float))
        syn = synthesize(s, chk)
        assert syn.method == "symbolic" and syn.jacobian_exact
        assert syn.verified is agrees
        assert any(("agrees with" if agrees else "DISAGREES with") in note for note in syn.notes)

"""pcc_soft (Ex. 5) against eq. (15) as printed, implemented here independently with sympy."""

import numpy as np
import sympy as sp
from gvs_helpers import random_q
from shipped_systems import load

q1, q2, q3, q4, q5, q6, d = sp.symbols("q1:7 d")
c2, s2, c5, s5 = sp.cos(q2), sp.sin(q2), sp.cos(q5), sp.sin(q5)
r3 = sp.sqrt(3) / 2
A15 = sp.Matrix(
    [
        [-d * c2, d * (c2 / 2 - r3 * s2), d * (c2 / 2 + r3 * s2)],
        [d * q1 * s2, -d * q1 * (s2 / 2 + r3 * c2), -d * q1 * (s2 / 2 - r3 * c2)],
        [1, 1, 1],
        [-d * c5, d * (c5 / 2 - r3 * s5), d * (c5 / 2 + r3 * s5)],
        [d * q4 * s5, -d * q4 * (s5 / 2 + r3 * c5), -d * q4 * (s5 / 2 - r3 * c5)],
        [1, 1, 1],
    ]
)
Y_PRINTED = sp.Matrix(
    [
        q3 + q6 + d * (q1 * c2 + q4 * c5),
        q3 + q6 - d / 2 * (q1 * c2 + q4 * c5) + r3 * d * (q1 * s2 + q4 * s5),
        q3 + q6 - d / 2 * (q1 * c2 + q4 * c5) - r3 * d * (q1 * s2 + q4 * s5),
    ]
)
Q = (q1, q2, q3, q4, q5, q6)


def test_actuation_matrix_equals_minus_eq15(pcc_soft):
    """Our u is the tension and A = −∂L/∂q; eq. (15) is +∂L/∂q (u = −T): A = −A_(15) at random q."""
    dval = 0.008
    f = sp.lambdify(Q, A15.subs(d, dval), "numpy")
    rng = np.random.default_rng(4)
    for _ in range(10):
        q = random_q(pcc_soft, rng, 1.0)
        np.testing.assert_allclose(pcc_soft.actuation_matrix(q), -np.array(f(*q), dtype=float), rtol=0, atol=1e-15)


def test_tendon_lengths_integrate_eq15(pcc_soft):
    """J_L = A_(15)ᵀ for the lengths L_i = Σ_bodies (ℓ + δL − d κ cos(φ − σ_i))."""
    rod = pcc_soft.extras["rod"]()
    rng = np.random.default_rng(8)
    for _ in range(5):
        q = random_q(pcc_soft, rng, 1.0)
        kap, phi, dl = q[0::3], q[1::3], q[2::3]
        sig = np.deg2rad([0.0, 120.0, 240.0])
        Lexp = [np.sum(0.2 + dl - 0.008 * kap * np.cos(phi - s)) for s in sig]
        np.testing.assert_allclose(rod.actuator_lengths(q), Lexp, rtol=1e-14)


def test_printed_y_of_example5_disagrees_with_eq15_in_bending_sign():
    """Misprint check: ∂y/∂q of the printed y equals A_(15)ᵀ with the bending rows (κ_i, φ_i) negated."""
    Jy = Y_PRINTED.jacobian(Q)
    flip = sp.diag(-1, -1, 1, -1, -1, 1)
    assert sp.simplify(Jy.T - flip * A15) == sp.zeros(6, 3)
    assert sp.simplify(Jy.T - A15) != sp.zeros(6, 3)


def test_rank_loss_at_straight_configuration(pcc_soft):
    q = np.zeros(6)
    q[[1, 4]] = [0.3, 0.3]
    assert np.linalg.matrix_rank(pcc_soft.actuation_matrix(q), tol=1e-12) < 3
    q[[0, 3]] = [0.4, -0.2]
    assert np.linalg.matrix_rank(pcc_soft.actuation_matrix(q), tol=1e-12) == 3


def test_cross_check_with_analytic_pcc_system(pcc_soft):
    """Two independent computations: the GVS quadrature of pcc_soft vs the foundation's symbolic eq. (15)
    (``system=pcc``, A only). Ours has u = tension (A = −∂L/∂q) and κ_i = bending angle; theirs is eq. (15)
    as printed, so A_gvs = −A_pcc coordinate by coordinate."""
    analytic = load("pcc", {"d": 0.008}, bodies=2)
    assert analytic.coordinates == ("kappa_1", "phi_1", "delta_L_1", "kappa_2", "phi_2", "delta_L_2")
    rng = np.random.default_rng(21)
    for _ in range(10):
        q = random_q(pcc_soft, rng, 1.0)
        np.testing.assert_allclose(pcc_soft.actuation_matrix(q), -analytic.actuation_matrix(q), rtol=0, atol=1e-15)
        # actuation coordinates: ours y = L(q*) − L(q), theirs Σ_i ℓ_ij = L(q) − L(0)
        theirs = analytic.actuation_coordinates(q) - analytic.actuation_coordinates(pcc_soft.reference)
        np.testing.assert_allclose(pcc_soft.actuation_coordinates(q), -theirs, rtol=0, atol=1e-15)

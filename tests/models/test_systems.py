"""Shipped systems (the paper's examples) and the error paths of YAML-described systems."""

from __future__ import annotations

import copy
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import sympy as sp
from omegaconf import OmegaConf

from collocate.core.expressions import expression_text, parse_expression, symbol
from collocate.core.system import ModelError, System
from collocate.models.registry import build_system, factories
from collocate.models.builtin import pcc_actuation_matrix, pcc_tendon_lengths
from shipped_systems import SYSTEM_DIR, load, par, system_config

SHIPPED = {
    "satellite": (2, 2),
    "spring_mechanism": (2, 2),
    "tendon_finger": (1, 2),
    "cartesian_forces": (3, 2),
    "pcc": (6, 3),
    "double_well": (2, 1),
    "no_closed_form": (2, 1),
    "spring_mass_2dof": (2, 1),
}


def substituted(system: System, expr: sp.Basic) -> sp.Basic:
    return expr.xreplace({k: sp.Rational(repr(v)) for k, v in system.symbolic.parameters.items()})


def samples(system: System, count: int, seed: int) -> np.ndarray:
    rng = np.random.default_rng(seed)
    lo, hi = system.domain[:, 0], system.domain[:, 1]
    return lo + (hi - lo) * rng.random((count, system.n))


def jacobian(expr: sp.Matrix, q: tuple[sp.Symbol, ...]) -> sp.Matrix:
    return sp.Matrix(expr).jacobian(q)


def is_zero(matrix: sp.Matrix) -> bool:
    return matrix.applyfunc(sp.simplify).is_zero_matrix


# --------------------------------------------------------------------------------------------------
# Every shipped system
# --------------------------------------------------------------------------------------------------


def test_every_shipped_file_is_tested() -> None:
    """Each file of conf/system/ is tested: the analytic ones here (SHIPPED, by shapes and closed forms),
    the GVS ones (``factory: gvs``) by tests/soft/, which must build them by name; and nothing is listed
    here without a file."""
    files = {p.stem: system_config(p.stem).get("factory", "yaml") for p in SYSTEM_DIR.glob("*.yaml")}
    assert set(files) >= set(SHIPPED)
    soft_tests = "".join(p.read_text() for p in (Path(__file__).resolve().parents[1] / "soft").glob("test_*.py"))
    untested = {n for n, f in files.items() if (f != "gvs" and n not in SHIPPED) or (f == "gvs" and f'"{n}"' not in soft_tests)}
    assert not untested, f"shipped system files without a test: {sorted(untested)}"
    assert {"yaml", "cartesian_forces", "pcc"} <= set(factories())


@pytest.mark.parametrize("name", sorted(SHIPPED))
def test_shipped_system_builds_with_right_shapes(name: str) -> None:
    system = load(name)
    n, m = SHIPPED[name]
    assert system.name == name and system.description
    assert (system.n, system.m) == (n, m)
    assert system.domain.shape == (n, 2) and np.all(system.domain[:, 0] < system.domain[:, 1])
    assert np.all(system.domain[:, 0] <= system.reference) and np.all(system.reference <= system.domain[:, 1])
    assert system.symbolic is not None and system.symbolic.A.shape == (n, m)
    A_ref = system.actuation_matrix(system.reference)
    assert A_ref.shape == (n, m)
    # The reference is a configuration where A has full rank min(n, m).
    assert np.linalg.matrix_rank(A_ref) == min(n, m)
    # A's closed form and its lambdified version agree at samples.
    for q in samples(system, 5, 3):
        exact = np.array(substituted(system, system.symbolic.A).subs(dict(zip(system.symbolic.q, q))).evalf(), float)
        np.testing.assert_allclose(system.actuation_matrix(q), exact, rtol=1e-12, atol=1e-14)


@pytest.mark.parametrize("name", sorted(n for n in SHIPPED if n != "pcc"))
def test_mass_matrix_is_spd_and_bias_consistent_at_samples(name: str) -> None:
    system = load(name)
    assert system.dynamics is not None
    rng = np.random.default_rng(11)
    for q in samples(system, 20, 7):
        qd = rng.normal(size=system.n)
        dyn = system.dynamics(q, qd)
        assert np.array_equal(dyn.M, dyn.M.T)
        assert np.linalg.eigvalsh(dyn.M)[0] > 0
        # bias(q, 0) = ∂U/∂q, and ∂U/∂q matches central differences of U.
        np.testing.assert_allclose(system.dynamics(q, 0 * qd).bias, system.potential_gradient(q), rtol=1e-12, atol=1e-12)
        scale = np.maximum(1e-6 * np.abs(q), 1e-6)
        fd = [(system.potential(q + s * e) - system.potential(q - s * e)) / (2 * s) for s, e in zip(scale, np.eye(system.n))]
        np.testing.assert_allclose(system.potential_gradient(q), fd, rtol=1e-6, atol=1e-8 * (1 + np.max(np.abs(fd))))
        D = system.damping_matrix(q)
        assert np.array_equal(D, D.T) and np.linalg.eigvalsh(D)[0] >= 0


@pytest.mark.parametrize("name", sorted(SHIPPED))
def test_closed_forms_round_trip_through_text(name: str) -> None:
    """What the model artifact stores (expression_text) reads back to the same expressions."""
    sym = load(name).symbolic
    names = {s.name: s for s in (*sym.q, *sym.qdot, *sym.parameters)}
    exprs = list(sym.A) + (list(sym.M) if sym.M is not None else []) + [e for e in (sym.U, sym.F) if e is not None]
    for expr in exprs:
        assert parse_expression(expression_text(expr), names, name) == expr


# --------------------------------------------------------------------------------------------------
# The paper's examples, entry by entry
# --------------------------------------------------------------------------------------------------


def test_satellite_matches_example_2() -> None:
    system = load("satellite")
    r, phi = system.symbolic.q
    assert system.symbolic.A == sp.Matrix([[1, 0], [0, r]])
    # Column 2 fails eq. (4): ∂A_12/∂q_2 = 0 ≠ 1 = ∂A_22/∂q_1.
    A = system.symbolic.A
    assert A[0, 1].diff(phi) == 0 and A[1, 1].diff(r) == 1
    mass, mu = symbol("m"), symbol("mu")
    assert system.symbolic.M == sp.Matrix([[mass, 0], [0, mass * r**2]])
    assert system.symbolic.U == -mu * mass / r
    # Circular orbit at the reference radius: centrifugal balance c_r = −m r φ̇² against ∂U/∂r = μ m/r².
    r0 = system.reference[0]
    omega = np.sqrt(par(system)["mu"] / r0**3)
    bias = system.dynamics(system.reference, np.array([0.0, omega])).bias
    assert abs(bias[0]) < 1e-12 * par(system)["m"] * r0 * omega**2
    assert abs(2 * np.pi / omega / 86164.1 - 1) < 1e-3  # one sidereal day: geostationary


def test_spring_mechanism_matches_example_3() -> None:
    system = load("spring_mechanism")
    q1, q2 = system.symbolic.q
    l1, l2 = symbol("l1"), symbol("l2")
    A = sp.Matrix([[-l1 * sp.sin(q1), l1 * sp.cos(q1) + l2 * sp.cos(q1 + q2)], [0, l2 * sp.cos(q1 + q2)]])
    assert system.symbolic.A == A
    y = sp.Matrix([l1 * sp.cos(q1), l1 * sp.sin(q1) + l2 * sp.sin(q1 + q2)])  # as printed
    assert is_zero(jacobian(y, (q1, q2)) - A.T)
    assert sp.simplify(A.det() + l1 * l2 * sp.sin(q1) * sp.cos(q1 + q2)) == 0  # singular on s1 = 0, c12 = 0
    for q in ([0.0, 0.3], [np.pi, -1.0], [0.7, np.pi / 2 - 0.7], [0.2, -np.pi / 2 - 0.2]):
        assert np.linalg.matrix_rank(system.actuation_matrix(np.array(q)), tol=1e-12) == 1


def test_spring_mechanism_dynamics_are_the_two_rod_arm() -> None:
    """M of the chosen dynamics equals the textbook two-rod arm (relative angle q2)."""
    system = load("spring_mechanism")
    q1, q2 = system.symbolic.q
    l1, l2, m1, m2 = (symbol(s) for s in ("l1", "l2", "m1", "m2"))
    c2 = sp.cos(q2)
    M_hand = sp.Matrix(
        [
            [m1 * l1**2 / 3 + m2 * (l1**2 + l2**2 / 3 + l1 * l2 * c2), m2 * (l2**2 / 3 + l1 * l2 * c2 / 2)],
            [m2 * (l2**2 / 3 + l1 * l2 * c2 / 2), m2 * l2**2 / 3],
        ]
    )
    assert is_zero(system.symbolic.M - M_hand)


def test_tendon_finger_matches_example_4() -> None:
    system = load("tendon_finger")
    (q,) = system.symbolic.q
    a, b_, R = symbol("a"), symbol("b"), symbol("R")
    A = sp.Matrix([[sp.sqrt(a**2 + b_**2) * sp.sin(sp.atan(a / b_) + q / 2), -R]])
    assert system.symbolic.A == A
    g = sp.Matrix([-2 * sp.sqrt(a**2 + b_**2) * sp.cos(sp.atan(a / b_) + q / 2), -R * q])  # as printed
    assert is_zero(jacobian(g, (q,)) - A.T)
    # Column 1 vanishes at q = −2 atan(a/b), outside the q > 0 domain.
    q_sing = -2 * np.arctan(par(system)["a"] / par(system)["b"])
    assert abs(system.actuation_matrix(np.array([q_sing]))[0, 0]) < 1e-15
    assert q_sing < system.domain[0, 0] and system.domain[0, 0] > 0
    grid = np.linspace(*system.domain[0], 200)
    assert min(abs(system.actuation_matrix(np.array([x]))[0, 0]) for x in grid) > 1e-3


def test_cartesian_forces_columns_are_gradients_of_d_dot_p() -> None:
    """Example 1: A_i = J_{p_i}ᵀ d_i integrates to g_i = d_iᵀ p_i (stored as the known y)."""
    system = load("cartesian_forces")
    q = system.symbolic.q
    y = system.symbolic.y
    assert y.shape == (2, 1)
    assert is_zero(jacobian(y, q) - system.symbolic.A.T)
    # Independently: f_1 horizontal at the tip of link 2, f_2 vertical at the end effector.
    l1, l2, l3 = symbol("l1"), symbol("l2"), symbol("l3")
    q1, q2, q3 = q
    x2 = l1 * sp.cos(q1) + l2 * sp.cos(q1 + q2)
    y3 = l1 * sp.sin(q1) + l2 * sp.sin(q1 + q2) + l3 * sp.sin(q1 + q2 + q3)
    assert is_zero(y - sp.Matrix([x2, y3]))
    # Numeric y and its finite-difference Jacobian agree with the numeric A (two code paths).
    for qv in samples(system, 5, 1):
        h = 1e-6
        fd = np.array([(system.actuation_coordinates(qv + h * e) - system.actuation_coordinates(qv - h * e)) / (2 * h) for e in np.eye(3)])
        np.testing.assert_allclose(fd, system.actuation_matrix(qv), atol=1e-8)
    sigma = np.linalg.svd(system.actuation_matrix(system.reference), compute_uv=False)
    assert sigma[-1] > 0.1
    # The tip of the arm at q = 0 is at (l1 + l2 + l3, 0).
    np.testing.assert_allclose(system.extras["points"](np.zeros(3))[-1], [1.2, 0.0], atol=1e-15)


def test_cartesian_forces_kinetic_energy_from_point_velocities() -> None:
    """½ q̇ᵀ M q̇ equals Σ ½ m_k |v_ck|² + ½ (m_k l_k²/12) ω_k² with v_ck from differences of the joint points."""
    system = load("cartesian_forces")
    masses = [par(system)[k] for k in ("m1", "m2", "m3")]
    lengths = [par(system)[k] for k in ("l1", "l2", "l3")]
    rng = np.random.default_rng(4)
    for qv in samples(system, 5, 9):
        qd = rng.normal(size=3)
        h = 1e-6
        pts_p, pts_m = system.extras["points"](qv + h * qd), system.extras["points"](qv - h * qd)
        v = ((pts_p[:-1] + pts_p[1:]) - (pts_m[:-1] + pts_m[1:])) / (4 * h)  # centre velocities (3, 2)
        omega = np.cumsum(qd)
        T = sum(0.5 * mk * v[k] @ v[k] + 0.5 * mk * lengths[k] ** 2 / 12 * omega[k] ** 2 for k, mk in enumerate(masses))
        M = system.dynamics(qv, qd).M
        assert abs(0.5 * qd @ M @ qd - T) < 1e-8 * T


def test_cartesian_forces_gravity_is_minus_the_weight_work() -> None:
    """∂U/∂q = −Σ_k J_ck ᵀ m_k g (0, −1): checked numerically from the joint points."""
    system = load("cartesian_forces")
    masses = [par(system)[k] for k in ("m1", "m2", "m3")]
    grav = par(system)["g"]
    for qv in samples(system, 3, 5):
        def centres(qq: np.ndarray) -> np.ndarray:
            pts = system.extras["points"](qq)
            return (pts[:-1] + pts[1:]) / 2

        h = 1e-6
        expected = np.zeros(3)
        for j, e in enumerate(np.eye(3)):
            dc = (centres(qv + h * e) - centres(qv - h * e)) / (2 * h)  # (3 links, 2)
            expected[j] = sum(mk * grav * dc[k, 1] for k, mk in enumerate(masses))
        np.testing.assert_allclose(system.potential_gradient(qv), expected, rtol=1e-7, atol=1e-8)


def test_pcc_matches_eq_15_and_generalizes_body_by_body() -> None:
    system = load("pcc")
    q = system.symbolic.q
    d = symbol("d")
    k1, p1, L1, k2, p2, L2 = q
    c2, s2, c5, s5 = sp.cos(p1), sp.sin(p1), sp.cos(p2), sp.sin(p2)
    h, r3 = sp.Rational(1, 2), sp.sqrt(3) / 2
    printed = sp.Matrix(
        [
            [-d * c2, d * (h * c2 - r3 * s2), d * (h * c2 + r3 * s2)],
            [d * k1 * s2, -d * k1 * (h * s2 + r3 * c2), -d * k1 * (h * s2 - r3 * c2)],
            [1, 1, 1],
            [-d * c5, d * (h * c5 - r3 * s5), d * (h * c5 + r3 * s5)],
            [d * k2 * s5, -d * k2 * (h * s5 + r3 * c5), -d * k2 * (h * s5 - r3 * c5)],
            [1, 1, 1],
        ]
    )
    assert system.symbolic.A == printed
    assert system.dynamics is None and system.potential is None
    # The stored tendon length changes integrate A exactly; θ_u = tendon changes of body 1.
    y = system.symbolic.y
    assert is_zero(jacobian(y, q) - printed.T)
    theta_u = system.symbolic.theta_u
    J_h = jacobian(sp.Matrix.vstack(y, theta_u), q)
    assert is_zero(J_h.T * sp.Matrix.vstack(sp.eye(3), sp.zeros(3, 3)) - printed)  # power invariance, Thm. 2
    qv = system.reference
    assert abs(np.linalg.det(np.array(substituted(system, J_h).subs(dict(zip(q, qv))).evalf(), float))) > 1e-9
    # bodies = 4: n = 12 and each body's block is eq. (15)'s block.
    big = load("pcc", bodies=4)
    assert (big.n, big.m) == (12, 3)
    qb = big.symbolic.q
    for i in range(4):
        block = big.symbolic.A[3 * i : 3 * i + 3, :]
        assert block == pcc_actuation_matrix(qb[3 * i : 3 * i + 3], 1, d)
    assert is_zero(jacobian(big.symbolic.y, qb) - big.symbolic.A.T)
    assert big.symbolic.theta_u.shape == (9, 1)


def test_pcc_printed_y_has_the_opposite_sign_of_its_d_terms() -> None:
    """Misprint in Example 5: the printed y does not integrate the printed eq. (15).

    ∂y_1/∂κ_1 = d cos φ_1 for the printed y_1 = q3 + q6 + d(q1 c2 + q4 c5), but A_11 = −d cos φ_1. Flipping the
    sign of the d terms of y (equivalently of eq. (15)) makes J_y = Aᵀ.
    """
    system = load("pcc")
    q = system.symbolic.q
    d = symbol("d")
    k1, p1, L1, k2, p2, L2 = q
    bend_c = k1 * sp.cos(p1) + k2 * sp.cos(p2)
    bend_s = k1 * sp.sin(p1) + k2 * sp.sin(p2)
    r3 = sp.sqrt(3) / 2

    def y_printed(sign: int) -> sp.Matrix:
        return sp.Matrix(
            [
                L1 + L2 + sign * d * bend_c,
                L1 + L2 - sign * d / 2 * bend_c + sign * r3 * d * bend_s,
                L1 + L2 - sign * d / 2 * bend_c - sign * r3 * d * bend_s,
            ]
        )

    A = system.symbolic.A
    assert not is_zero(jacobian(y_printed(+1), q) - A.T)
    assert is_zero(jacobian(y_printed(-1), q) - A.T)
    assert is_zero(y_printed(-1) - system.symbolic.y)


def test_pcc_rank_drops_only_in_the_stretched_configuration() -> None:
    system = load("pcc")

    def rank(qv: list[float]) -> int:
        return int(np.linalg.matrix_rank(system.actuation_matrix(np.array(qv)), tol=1e-12))

    assert rank([0, 0.3, 0.01, 0, 0.3, 0.0]) == 2  # κ = 0, φ_1 = φ_2
    assert rank([0, 0.3, 0.01, 0, 0.3 + np.pi, 0.0]) == 2  # φ_1 = φ_2 + π
    assert rank([0, 0.3, 0.01, 0, 1.3, 0.0]) == 3  # κ = 0 but different directions
    assert rank([1e-3, 0.3, 0.0, 0, 0.3, 0.0]) == 3  # bent
    for qv in samples(system, 20, 2):
        assert rank(list(qv)) == 3


def test_pcc_helpers_are_consistent() -> None:
    q = tuple(symbol(f"x{i}") for i in range(6))
    d = symbol("d")
    ell = pcc_tendon_lengths(q, 2, d)
    y = sp.Matrix([ell[0][j] + ell[1][j] for j in range(3)])
    assert is_zero(jacobian(y, q) - pcc_actuation_matrix(q, 2, d).T)


def test_double_well_equilibria_and_gain_bound() -> None:
    system = load("double_well")
    x1, x2 = system.symbolic.q
    U = system.symbolic.U
    k2, k4 = symbol("k2"), symbol("k4")
    well = np.sqrt(par(system)["k2"] / par(system)["k4"])
    assert well == 0.5
    for e in (0.0, well, -well):
        np.testing.assert_allclose(system.potential_gradient(np.array([e, e])), 0.0, atol=1e-14)
    H = sp.hessian(U, (x1, x2))
    Hw = np.array(substituted(system, H).subs({x1: well, x2: well}), float)
    H0 = np.array(substituted(system, H).subs({x1: 0, x2: 0}), float)
    assert np.linalg.eigvalsh(Hw)[0] > 0 and np.linalg.eigvalsh(H0)[0] < 0  # two wells, one saddle
    # Schur bound of the PD+ gain (U_uu = k_c > 0): U_au U_uu^-1 U_ua − U_aa = k2 − 3 k4 x1², sup = k2.
    schur = sp.simplify(H[0, 1] ** 2 / H[1, 1] - H[0, 0])
    assert sp.expand(schur - (k2 - 3 * k4 * x1**2)) == 0
    assert system.symbolic.A == sp.Matrix([[1], [0]])
    assert system.damping_matrix(np.zeros(2)).tolist() == [[0.2, 0.0], [0.0, 0.2]]


def test_no_closed_form_is_collocated_and_sympy_cannot_integrate_it() -> None:
    system = load("no_closed_form")
    q1, q2 = system.symbolic.q
    col = system.symbolic.A[:, 0]
    assert sp.simplify(col[0].diff(q2) - col[1].diff(q1)) == 0  # eq. (4)
    s = sp.Symbol("s")
    q_star = system.reference
    path = {q1: q_star[0] + s * (q1 - q_star[0]), q2: q_star[1] + s * (q2 - q_star[1])}
    integrand = (col.T * sp.Matrix([q1 - q_star[0], q2 - q_star[1]]))[0, 0].xreplace(path)
    result = sp.integrate(substituted(system, integrand), (s, 0, 1), conds="none")
    assert result.has(sp.Integral)  # no elementary antiderivative of exp(sin)
    # A never vanishes and det J_h = A_11 stays positive on the domain (θ_u = q2).
    grid = np.array([[a, b] for a in np.linspace(-2, 2, 41) for b in np.linspace(-2, 2, 41)])
    A11 = np.array([system.actuation_matrix(x)[0, 0] for x in grid])
    assert A11.min() > 0.16


# --------------------------------------------------------------------------------------------------
# YAML error paths
# --------------------------------------------------------------------------------------------------

BASE: dict[str, Any] = {
    "name": "toy",
    "source": "conf/system/toy.yaml",
    "coordinates": ["x", "th"],
    "parameters": {"m": 2.0, "k": "1e-3"},
    "kinetic_energy": "m/2*(x_dot**2 + th_dot**2)",
    "potential_energy": "k/2*x**2",
    "dissipation": "0",
    "actuation_matrix": [["1"], ["x"]],
    "domain": {"x": [-1, 1], "th": ["-pi/2", "pi/2"]},
    "reference": {"x": 0.5, "th": 0.0},
}


def toy(**changes: Any) -> dict[str, Any]:
    cfg = copy.deepcopy(BASE)
    for key, value in changes.items():
        if value is None:
            cfg.pop(key, None)
        else:
            cfg[key] = value
    return cfg


def test_toy_builds_exactly() -> None:
    system = build_system(toy())
    x, th = system.symbolic.q
    assert system.symbolic.A == sp.Matrix([[1], [x]])
    assert {str(k): v for k, v in system.symbolic.parameters.items()} == {"m": 2.0, "k": 1e-3}
    np.testing.assert_allclose(system.domain, [[-1, 1], [-np.pi / 2, np.pi / 2]], rtol=1e-15)
    assert system.description == ""
    # Missing reference: centre of the domain.
    assert np.array_equal(build_system(toy(reference=None)).reference, [0.0, 0.0])
    # mass_matrix and damping_matrix forms give the same terms as T and F.
    alt = build_system(
        toy(kinetic_energy=None, mass_matrix=[["m", 0], [0, "m"]], dissipation=None, damping_matrix=[["0.5", 0], [0, 1]])
    )
    assert alt.symbolic.M == system.symbolic.M
    np.testing.assert_allclose(alt.damping_matrix(np.zeros(2)), [[0.5, 0], [0, 1]])
    # An only-A model.
    only_a = build_system(toy(kinetic_energy=None, potential_energy=None, dissipation=None))
    assert only_a.dynamics is None and only_a.symbolic.M is None


ERRORS = [
    (dict(actuation_matrix=[["1"], ["x"], ["0"]]), "actuation_matrix: has 3 rows, expected 2"),
    (dict(actuation_matrix=[[], []]), "m = 0"),
    (dict(actuation_matrix=[["1", "0"], ["x"]]), "ragged rows"),
    (dict(actuation_matrix=["1", "x"]), "list of rows"),
    (dict(actuation_matrix=[["1"], ["x_dot"]]), "actuation_matrix[1][0]: unknown name"),
    (dict(actuation_matrix=[["1"], ["__import__('os').system('true')"]]), "actuation_matrix[1][0]: only whitelisted"),
    (dict(actuation_matrix=[["1"], ["x.real"]]), "actuation_matrix[1][0]: attribute access"),
    (dict(actuation_matrix=[["1"], ["1/(x - 1/2)"]]), "not finite at the reference"),
    (dict(domain={"x": [-1, 1], "th": [0, 1], "z": [0, 1]}), "domain names unknown coordinate(s) ['z']"),
    (dict(domain={"x": [-1, 1]}), "domain misses coordinate(s) ['th']"),
    (dict(domain={"x": [1, -1], "th": [0, 1]}), "lower bound 1.0 ≥ upper bound -1.0"),
    (dict(domain={"x": [-1, 1], "th": [0]}), "domain.th must be [lower, upper]"),
    (dict(domain={"x": [-1, "oops"], "th": [0, 1]}), "domain.x[1]: unknown name"),
    (dict(reference={"x": 2.0, "th": 0.0}), "reference x = 2.0 is outside the domain"),
    (dict(reference={"x": 0.0}), "reference misses coordinate(s) ['th']"),
    (dict(reference={"x": 0.0, "th": 0.0, "y": 1}), "reference names unknown coordinate(s) ['y']"),
    (dict(parameters={"x": 1.0}), "parameter name 'x' collides with the coordinate"),
    (dict(parameters={"th_dot": 1.0}), "'th_dot' collides with the velocity of 'th'"),
    (dict(parameters={"E": 1.0}), "parameter name 'E' is reserved"),
    (dict(parameters={"m": "abc"}), "parameters.m: unknown name"),
    (dict(coordinates=["x", "x"]), "collides with the coordinate"),
    (dict(coordinates="x"), "coordinates must be a non-empty list"),
    (dict(mass_matrix=[["m", 0], [0, "m"]]), "either kinetic_energy or mass_matrix"),
    (dict(kinetic_energy=None, mass_matrix=[[1, 1], [1, 1]]), "singular or indefinite"),
    (dict(kinetic_energy=None, mass_matrix=[[1, 0], [0, -1]]), "singular or indefinite"),
    (dict(kinetic_energy=None, mass_matrix=[[1, "0.5"], [0, 1]]), "not symmetric"),
    (dict(kinetic_energy=None, mass_matrix=[[1, 0], [0]]), "mass_matrix: ragged rows"),
    (dict(kinetic_energy="m*x_dot**2*th_dot"), "homogeneous quadratic form"),
    (dict(kinetic_energy="m/2*(x_dot**2 + th_dot**2) + x_dot"), "homogeneous quadratic form"),
    (dict(dissipation="abs(x_dot)**3"), "only linear Rayleigh damping"),
    (dict(damping_matrix=[[1, 0], [0, 1]]), "either dissipation or damping_matrix"),
    (dict(dissipation=None, damping_matrix=[[1, 2], [0, 1]]), "damping_matrix must be symmetric"),
    (dict(potential_energy="k*x_dot"), "potential_energy: unknown name"),
    (dict(theta_u=["th", "x"]), "theta_u: has 2 entries, expected 1"),
    (dict(actuation_matrix=[["1", "0"], ["0", "1"]], theta_u=["th"]), "only meaningful for underactuated"),
    (dict(actuation_coordinates=["x", "th"]), "actuation_coordinates: has 2 entries, expected 1"),
    (dict(potential="x"), "unknown key(s) ['potential']"),
    (dict(name=None), "'name' is required"),
    (dict(actuation_matrix=None), "'actuation_matrix' is required"),
    (dict(domain=None), "'domain' is required"),
]


@pytest.mark.parametrize("changes, message", ERRORS)
def test_malformed_yaml_system_is_refused_with_a_clear_message(changes: dict[str, Any], message: str) -> None:
    with pytest.raises(ModelError) as info:
        build_system(toy(**changes))
    text = str(info.value)
    assert message in text
    if changes.get("name", "") is not None:
        assert text.startswith("conf/system/toy.yaml")  # names the file


def test_the_unknown_key_error_lists_experiment_among_the_allowed_keys() -> None:
    # a system file may hold an `experiment:` block (targets, t_end, units) beside the model's keys
    with pytest.raises(ModelError, match=r"unknown key\(s\) \['experimnet'\]; allowed: .*\bexperiment\b"):
        build_system(toy(experimnet={"t_end": 1.0}))
    build_system(toy(experiment={"t_end": 1.0}))  # and it is accepted


def test_error_messages_fall_back_to_the_system_name() -> None:
    with pytest.raises(ModelError, match=r"^system 'toy': reference x = 2.0"):
        build_system(toy(source=None, reference={"x": 2.0, "th": 0.0}))
    with pytest.raises(ModelError, match="unknown factory 'nope'"):
        build_system(toy(factory="nope"))


def test_omegaconf_config_and_known_coordinates() -> None:
    cfg = OmegaConf.create(toy(actuation_coordinates=["x + x**2/2"], theta_u=["th"], description="toy system"))
    system = build_system(cfg)
    x, th = system.symbolic.q
    assert system.description == "toy system"
    assert system.symbolic.y == sp.Matrix([x + x**2 / 2])
    assert system.symbolic.theta_u == sp.Matrix([th])
    np.testing.assert_allclose(system.dynamics(np.array([0.5, 0.1]), np.zeros(2)).y, [0.625])


def test_builtin_factories_refuse_bad_configs() -> None:
    cases = [
        ("pcc", {"bodies": 0}, "bodies must be a positive integer"),
        ("pcc", {"parameters": {"d": -0.01}}, "must be positive"),
        ("pcc", {"parameters": {"e": 1.0}}, "unknown parameter(s) ['e']"),
        ("pcc", {"reference": {"kappa": [1.0, 2.0, 3.0], "phi": 0.0, "delta_L": 0.0}}, "one per body"),
        ("pcc", {"domain": {"kappa": [-1, 1], "phi": [-1, 1]}}, "domain must give"),
        ("pcc", {"reference": {"kappa": 20.0, "phi": 0.0, "delta_L": 0.0}}, "outside the domain"),
        ("cartesian_forces", {"forces": [{"link": 4, "at": 1.0, "direction": 0.0}]}, "forces[0].link must be 1, 2 or 3"),
        ("cartesian_forces", {"forces": [{"link": 1, "at": 1.5, "direction": 0.0}]}, "must lie in [0, 1]"),
        ("cartesian_forces", {"forces": []}, "non-empty list"),
        ("cartesian_forces", {"forces": [{"link": 1, "direction": "__class__"}]}, "forbidden name"),
        ("cartesian_forces", {"gravity": 1.0}, "unknown key(s) ['gravity']"),
    ]
    for name, changes, message in cases:
        cfg = system_config(name)
        cfg.update(changes)
        with pytest.raises(ModelError) as info:
            build_system(cfg)
        assert message in str(info.value), (name, changes, str(info.value))


def test_pcc_reference_per_body_and_single_body() -> None:
    cfg = system_config("pcc")
    cfg["reference"] = {"kappa": [1.0, 3.0], "phi": [0.1, 0.2], "delta_L": 0.0}
    system = build_system(cfg)
    assert system.coordinates == ("kappa_1", "phi_1", "delta_L_1", "kappa_2", "phi_2", "delta_L_2")
    np.testing.assert_allclose(system.reference, [1.0, 0.1, 0.0, 3.0, 0.2, 0.0])
    del cfg["reference"]
    default = build_system(cfg)
    np.testing.assert_allclose(default.reference, [2.0, 0.5, 0.0] * 2)
    assert np.linalg.matrix_rank(default.actuation_matrix(default.reference)) == 3
    one = load("pcc", bodies=1)
    assert (one.n, one.m) == (3, 3) and one.symbolic.theta_u is None

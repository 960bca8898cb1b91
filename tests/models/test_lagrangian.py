"""Lagrangian derivation: M from T, Christoffel Coriolis terms, damping, and the numeric System."""

from __future__ import annotations

import numpy as np
import pytest
import sympy as sp
from scipy.integrate import solve_ivp

from collocate.core.expressions import symbol
from collocate.models.lagrangian import (
    coriolis_matrix,
    coriolis_vector,
    damping_matrix_from_rayleigh,
    derive_terms,
    mass_matrix_from_kinetic_energy,
    system_from_model,
)
from collocate.core.system import ModelError, SymbolicModel

q1, q2 = symbol("q1"), symbol("q2")
q1d, q2d = symbol("q1_dot"), symbol("q2_dot")
m1, m2, l1, l2, g, b = (symbol(s) for s in ("m1", "m2", "l1", "l2", "g", "b"))
Q, QD = (q1, q2), (q1d, q2d)
VALUES = {m1: 1.3, m2: 0.7, l1: 0.9, l2: 0.6, g: 9.81, b: 0.4}


def double_pendulum() -> tuple[sp.Expr, sp.Expr]:
    """Point-mass double pendulum with absolute angles from the downward vertical: T and U."""
    p1 = sp.Matrix([l1 * sp.sin(q1), -l1 * sp.cos(q1)])
    p2 = p1 + sp.Matrix([l2 * sp.sin(q2), -l2 * sp.cos(q2)])
    v1 = p1.jacobian(Q) * sp.Matrix(QD)
    v2 = p2.jacobian(Q) * sp.Matrix(QD)
    T = m1 * (v1.T * v1)[0, 0] / 2 + m2 * (v2.T * v2)[0, 0] / 2
    U = m1 * g * p1[1] + m2 * g * p2[1]
    return T, U


def model(F: sp.Expr | None = None) -> SymbolicModel:
    T, U = double_pendulum()
    M = mass_matrix_from_kinetic_energy(T, QD, "test")
    A = sp.Matrix([[1], [0]])
    return SymbolicModel(q=Q, qdot=QD, parameters=VALUES, A=A, M=M, U=U, F=F)


def test_mass_matrix_from_kinetic_energy_equals_the_hand_derived_one() -> None:
    T, _ = double_pendulum()
    M = mass_matrix_from_kinetic_energy(T, QD, "test")
    M_hand = sp.Matrix(
        [[(m1 + m2) * l1**2, m2 * l1 * l2 * sp.cos(q1 - q2)], [m2 * l1 * l2 * sp.cos(q1 - q2), m2 * l2**2]]
    )
    assert (M - M_hand).applyfunc(sp.simplify) == sp.zeros(2, 2)
    # and T = ½ q̇ᵀ M q̇ exactly
    qd = sp.Matrix(QD)
    assert sp.simplify(T - (qd.T * M * qd)[0, 0] / 2) == 0


def test_pendulum_terms() -> None:
    m, l, th, thd = symbol("m"), symbol("l"), symbol("th"), symbol("th_dot")
    M = mass_matrix_from_kinetic_energy(m * l**2 * thd**2 / 2, (thd,), "t")
    assert M == sp.Matrix([[m * l**2]])
    terms = derive_terms(
        SymbolicModel(q=(th,), qdot=(thd,), parameters={}, A=sp.Matrix([[1]]), M=M, U=-m * g * l * sp.cos(th)), "t"
    )
    assert terms.c == sp.Matrix([0])
    assert terms.dU == sp.Matrix([m * g * l * sp.sin(th)])


def test_Mdot_minus_2C_is_skew_symmetric_exactly() -> None:
    M = model().M
    C = coriolis_matrix(M, Q, QD)
    Mdot = sum((M.diff(qk) * qkd for qk, qkd in zip(Q, QD)), sp.zeros(2, 2))
    N = Mdot - 2 * C
    assert (N + N.T).applyfunc(sp.simplify) == sp.zeros(2, 2)
    assert (C * sp.Matrix(QD) - coriolis_vector(M, Q, QD)).applyfunc(sp.expand) == sp.zeros(2, 1)


def test_equations_of_motion_match_euler_lagrange() -> None:
    """M q̈ + c + ∂U/∂q equals d/dt ∂L/∂q̇ − ∂L/∂q computed independently with sympy functions of time."""
    T, U = double_pendulum()
    t = sp.Symbol("t")
    f1, f2 = sp.Function("f1")(t), sp.Function("f2")(t)
    sub = {q1: f1, q2: f2, q1d: f1.diff(t), q2d: f2.diff(t)}
    L = (T - U).xreplace(sub)
    el = [sp.diff(L.diff(fd), t) - L.diff(f) for f, fd in ((f1, f1.diff(t)), (f2, f2.diff(t)))]
    terms = derive_terms(model(), "t")
    qdd = sp.Matrix([symbol("a1"), symbol("a2")])
    ours = terms.M * qdd + terms.c + terms.dU
    back = {f1.diff(t, 2): qdd[0], f2.diff(t, 2): qdd[1], f1.diff(t): q1d, f2.diff(t): q2d}
    for i in range(2):
        theirs = el[i].subs(back).subs({f1: q1, f2: q2})
        assert sp.simplify(theirs - ours[i]) == 0


def _rhs(system, with_work: bool):
    def rhs(_t: float, x: np.ndarray) -> np.ndarray:
        n = system.n
        q, qd = x[:n], x[n : 2 * n]
        dyn = system.dynamics(q, qd)
        qdd = np.linalg.solve(dyn.M, -dyn.bias)
        out = [qd, qdd]
        if with_work:  # dissipated power q̇ᵀ D q̇
            out.append([qd @ system.damping_matrix(q) @ qd])
        return np.concatenate(out)

    return rhs


def _energy(system, x: np.ndarray) -> float:
    n = system.n
    q, qd = x[:n], x[n : 2 * n]
    return 0.5 * qd @ system.dynamics(q, qd).M @ qd + system.potential(q)


def test_energy_is_conserved_along_a_trajectory() -> None:
    system = system_from_model(
        model(), name="dp", description="", coordinates=("q1", "q2"), domain=[[-4, 4], [-4, 4]],
        reference=[0, 0], where="t",
    )
    x0 = np.array([1.2, -0.7, 0.3, 1.1])
    sol = solve_ivp(_rhs(system, False), (0.0, 5.0), x0, method="DOP853", rtol=1e-12, atol=1e-12, dense_output=True)
    assert sol.success
    H0 = _energy(system, x0)
    drift = max(abs(_energy(system, sol.sol(t)) - H0) for t in np.linspace(0, 5, 51))
    assert drift < 1e-9 * max(abs(H0), 1.0)
    assert np.max(np.abs(sol.y[:2])) > 0.5  # it actually moved


def test_damped_energy_balance() -> None:
    """H(t) − H(0) = −∫ q̇ᵀ D q̇ dt with F = ½ b (q̇₁² + (q̇₂ − q̇₁)²) (Property 1 with u = 0)."""
    F = b / 2 * (q1d**2 + (q2d - q1d) ** 2)
    system = system_from_model(
        model(F), name="dp", description="", coordinates=("q1", "q2"), domain=[[-4, 4], [-4, 4]],
        reference=[0, 0], where="t",
    )
    D = system.damping_matrix(np.zeros(2))
    np.testing.assert_allclose(D, [[2 * 0.4, -0.4], [-0.4, 0.4]], rtol=0, atol=1e-15)
    x0 = np.array([1.2, -0.7, 0.3, 1.1, 0.0])
    sol = solve_ivp(_rhs(system, True), (0.0, 4.0), x0, method="DOP853", rtol=1e-12, atol=1e-12)
    xT = sol.y[:, -1]
    lost = _energy(system, x0[:4]) - _energy(system, xT[:4])
    assert lost > 0.1
    assert abs(lost - xT[4]) < 1e-9 * lost


def test_dynamics_bias_and_gradient_consistency() -> None:
    F = b / 2 * (q1d**2 + q2d**2)
    system = system_from_model(
        model(F), name="dp", description="", coordinates=("q1", "q2"), domain=[[-4, 4], [-4, 4]],
        reference=[0.1, 0.2], where="t",
    )
    q, qd = np.array([0.4, -1.1]), np.array([0.0, 0.0])
    dyn = system.dynamics(q, qd)
    np.testing.assert_allclose(dyn.bias, system.potential_gradient(q), rtol=1e-14, atol=1e-14)
    h = 1e-6
    fd = [(system.potential(q + h * e) - system.potential(q - h * e)) / (2 * h) for e in np.eye(2)]
    np.testing.assert_allclose(system.potential_gradient(q), fd, rtol=1e-8)
    assert dyn.A.shape == (2, 1) and dyn.y is None
    np.testing.assert_allclose(dyn.M, dyn.M.T, rtol=0, atol=0)


def test_non_quadratic_forms_are_refused() -> None:
    with pytest.raises(ModelError, match="homogeneous quadratic"):
        mass_matrix_from_kinetic_energy(q1d**2 + q1d, QD, "f.yaml: kinetic_energy")
    with pytest.raises(ModelError, match="quadratic form"):
        mass_matrix_from_kinetic_energy(sp.cos(q1d), QD, "f.yaml: kinetic_energy")
    with pytest.raises(ModelError, match="only linear Rayleigh damping"):
        damping_matrix_from_rayleigh(q1d**4, QD, "f.yaml: dissipation")
    with pytest.raises(ModelError, match="only linear Rayleigh damping"):
        damping_matrix_from_rayleigh(sp.Abs(q1d), QD, "f.yaml: dissipation")
    assert damping_matrix_from_rayleigh(sp.Integer(0), QD, "t") == sp.zeros(2, 2)


def test_velocity_dependent_terms_are_refused() -> None:
    base = model()
    for bad in (
        SymbolicModel(q=Q, qdot=QD, parameters={}, A=sp.Matrix([[q1d], [0]])),
        SymbolicModel(q=Q, qdot=QD, parameters={}, A=sp.Matrix([[1], [0]]), M=base.M + sp.eye(2) * q2d**2),
        SymbolicModel(q=Q, qdot=QD, parameters={}, A=sp.Matrix([[1], [0]]), U=q1d),
    ):
        with pytest.raises(ModelError, match="velocities"):
            derive_terms(bad, "t")


def test_only_A_model_with_known_y_and_theta_u() -> None:
    sym = SymbolicModel(q=Q, qdot=QD, parameters={l1: 2.0}, A=sp.Matrix([[l1 * sp.cos(q1)], [0]]))
    system = system_from_model(
        sym, name="a", description="", coordinates=("q1", "q2"), domain=[[-1, 1], [-1, 1]], reference=[0, 0],
        actuation_coordinates=sp.Matrix([l1 * sp.sin(q1)]), theta_u=sp.Matrix([q2 + q1]), where="t",
    )
    assert system.dynamics is None and system.potential is None and system.damping_matrix is None
    np.testing.assert_allclose(system.actuation_matrix(np.array([0.5, 0.0])), [[2 * np.cos(0.5)], [0.0]])
    np.testing.assert_allclose(system.actuation_coordinates(np.array([0.5, 0.0])), [2 * np.sin(0.5)])
    assert system.symbolic.y == sp.Matrix([l1 * sp.sin(q1)])
    assert system.symbolic.theta_u == sp.Matrix([q2 + q1])

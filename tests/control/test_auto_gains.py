"""The `auto` gains' stated physics (control/auto_gains.py, README "Gains for any system"), checked against
independent computations: the eigenvalues of the project's own linearized closed loops, and the cart-pole's
actuated inertia and pendulum frequency derived by hand."""

from __future__ import annotations

import numpy as np
import pytest

import collocate.control.auto_gains as AG
import collocate.control.linearization as L


def _free_mass(m: float, stiffness: float = 0.0) -> L.Linearization:
    """A 1-DOF mass m (kg) on a spring (N/m), force input, no damping, at rest at 0."""
    return L.Linearization(q_d=np.zeros(1), M=np.array([[m]]), D=np.zeros((1, 1)), K_U=np.array([[stiffness]]),
                           A=np.eye(1), u_ff=np.zeros(1))


@pytest.mark.parametrize("zeta", [0.3, 0.7, 1.0])
def test_auto_kd_gives_the_actuated_loop_its_damping_ratio(zeta: float) -> None:
    """PD+ (23) on a free mass: the poles of m s² + k_D s + k_P, from the linearized closed-loop matrix, have
    natural frequency √(k_P/m) and damping ratio ζ (a double pole at −ω_n for ζ = 1)."""
    lin, k_P = _free_mass(2.0), 50.0
    loop = AG.actuated_loop(lin)
    assert loop.inertia == pytest.approx(2.0, rel=1e-12) and loop.omega_sq == 1.0  # no positive stiffness: 1 s⁻²
    k_D = AG.auto_kd(k_P, loop, zeta)
    poles = np.linalg.eigvals(L.closed_loop_matrix(lin, np.array([[k_P]]), np.array([[k_D]])))
    w_n = np.sqrt(k_P / 2.0)
    assert np.allclose(np.abs(poles), w_n, rtol=1e-6)
    assert np.allclose(-poles.real / np.abs(poles), zeta, rtol=1e-6)


def test_auto_ki_puts_the_rate_bound_at_its_fraction_of_the_natural_frequency_and_stays_hurwitz() -> None:
    """k_I/(γ k_P) = φ √(k_P/m_a) (the rate bound of (24)), and with ζ = 1, φ = 0.1 (2ζ > φ) the linearized
    P-satI-D loop m s³ + k_D s² + k_P s + k_I/γ is stable."""
    lin, k_P, gamma, phi = _free_mass(2.0), 50.0, 0.5, 0.1
    loop = AG.actuated_loop(lin)
    k_D, k_I = AG.auto_kd(k_P, loop, 1.0), AG.auto_ki(k_P, loop, gamma, phi)
    K_P, K_I = np.array([[k_P]]), np.array([[k_I]])
    assert L.rate_bound(K_P, K_I, gamma) == pytest.approx(phi * np.sqrt(k_P / 2.0), rel=1e-12)
    F = L.closed_loop_matrix(lin, K_P, np.array([[k_D]]), K_I, gamma)
    assert L.spectral_abscissa(F) < 0
    assert np.allclose(np.sort_complex(np.linalg.eigvals(F)), np.sort_complex(np.roots([2.0, k_D, k_P, k_I / gamma])))


def test_the_cartpoles_actuated_loop_is_the_hand_derived_one() -> None:
    """Cart m_c, point mass m_p on a rod l, force on the cart, hanging at rest: with the pendulum free the cart
    feels m_a = 1/(M⁻¹)₁₁ = m_c, and the one positive mode of (K_U, M) is ω₀² = (m_c + m_p) g / (m_c l)."""
    m_c, m_p, l, g = 1.0, 0.2, 0.5, 9.81
    M = np.array([[m_c + m_p, m_p * l], [m_p * l, m_p * l**2]])
    lin = L.Linearization(q_d=np.zeros(2), M=M, D=np.zeros((2, 2)), K_U=np.diag([0.0, m_p * g * l]),
                          A=np.array([[1.0], [0.0]]), u_ff=np.zeros(1))
    loop = AG.actuated_loop(lin)
    assert loop.inertia == pytest.approx(m_c, rel=1e-12)
    assert loop.omega_sq == pytest.approx((m_c + m_p) * g / (m_c * l), rel=1e-12)
    assert loop.stiffness == pytest.approx(m_c * loop.omega_sq, rel=1e-12)

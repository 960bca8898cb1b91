"""The ``auto`` gains: K_P, K_D and K_I derived for the selected system (never another system's numbers).

Everything is read from the closed loop linearized at the first target (:class:`Linearization`, at rest with its
holding input u_ff), in the actuation coordinates θ_a = y (J_g = Aᵀ):

* the **actuated inertia** M_a = (Aᵀ M⁻¹ A)⁺, the inertia the inputs feel along θ_a with the unactuated
  coordinates free (kg for a force on a position; its largest eigenvalue m_a is used, the heaviest direction);
* the **open-loop frequency** ω₀², the smallest positive generalized eigenvalue of (K_U, M) (the slowest
  elastic or gravitational mode, 1/s²); 1 s⁻² when there is none (no stiffness anywhere);
* the **dynamic stiffness scale** s_dyn = m_a ω₀² (units of K_P): the stiffness that gives the actuated
  loop the frequency of the slowest open-loop mode. ``k_p: auto`` (:func:`~collocate.control.gain_spec.auto_kp`)
  uses max(s, s_dyn), s the median Schur-complement norm, so a system whose potential has no stiffness at
  the actuated coordinates (a cart, s = α = 0) still gets a positive K_P of its own scale;
* ``k_d: auto``: k_D = 2 ζ √(k_P m_a), a damping ratio ζ (``auto_damping_ratio``, 1) of the actuated loop
  m_a θ̈ + k_D θ̇ + k_P θ = 0 (K_D = k_D I);
* ``k_i: auto``: from the rate bound λ ≤ k_I/(γ k_P) of the quasi-static integral modes of (24): the bound is
  put at a fraction φ (``auto_rate_fraction``, 0.1) of the actuated loop's natural frequency ω_a = √(k_P/m_a),
  k_I = φ γ k_P ω_a (K_I = k_I I), so the integral is an order of magnitude slower than the PD loop. For the
  loop m_a s³ + k_D s² + k_P s + k_I/γ, Routh's condition k_D k_P > m_a k_I/γ reads 2ζ > φ: ζ = 1, φ = 0.1
  keep it by a factor 20 (the certificate then checks the linearization of the full model and γ̄).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.linalg

from collocate.control.linearization import Linearization

Array = np.ndarray

#: Eigenvalues below this fraction of the largest one count as zero (free directions: a cart, a rigid rotation).
ZERO_RELATIVE: float = 1e-9


@dataclass(frozen=True)
class ActuatedLoop:
    """The actuated loop at the first target (see the module docstring).

    Attributes
    ----------
    inertia : float
        m_a = λ_max((Aᵀ M⁻¹ A)⁺) (units of u / θ̈_a, kg for a force on a position).
    omega_sq : float
        ω₀², the smallest positive generalized eigenvalue of (K_U, M) (1/s²; 1 when none is positive).
    """

    inertia: float
    omega_sq: float

    @property
    def stiffness(self) -> float:
        """s_dyn = m_a ω₀² (units of K_P)."""
        return self.inertia * self.omega_sq


def actuated_loop(lin: Linearization) -> ActuatedLoop:
    """m_a and ω₀² of the linearization ``lin`` at the first target."""
    M = 0.5 * (lin.M + lin.M.T)
    Minv_A = np.linalg.solve(M, lin.A)
    G = lin.A.T @ Minv_A
    M_a = np.linalg.pinv(0.5 * (G + G.T), rcond=1e-12, hermitian=True)  # m > n: the range of Aᵀ only
    inertia = float(np.max(np.linalg.eigvalsh(M_a)))
    K = 0.5 * (lin.K_U + lin.K_U.T)  # the input stiffness makes K_U slightly non-symmetric; ω₀ is a scale
    w = scipy.linalg.eigh(K, M, eigvals_only=True)
    scale = float(np.max(np.abs(w))) if w.size else 0.0
    positive = w[w > ZERO_RELATIVE * scale] if scale > 0 else w[:0]
    return ActuatedLoop(inertia=inertia, omega_sq=float(np.min(positive)) if positive.size else 1.0)


def auto_kd(k_P: float, loop: ActuatedLoop, damping_ratio: float) -> float:
    """k_D = 2 ζ √(k_P m_a) (N s/m for tendons): damping ratio ζ of the actuated loop."""
    return 2.0 * damping_ratio * float(np.sqrt(k_P * loop.inertia))


def auto_ki(k_P: float, loop: ActuatedLoop, gamma: float, rate_fraction: float) -> float:
    """k_I = φ γ k_P √(k_P/m_a): the rate bound k_I/(γ k_P) at a fraction φ of the actuated loop's frequency."""
    return rate_fraction * gamma * k_P * float(np.sqrt(k_P / loop.inertia))


__all__ = ["ActuatedLoop", "ZERO_RELATIVE", "actuated_loop", "auto_kd", "auto_ki"]

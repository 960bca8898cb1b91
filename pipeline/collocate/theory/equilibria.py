"""Equilibria of a `System` for a target (Sec. VII, Cor. 2): given θ_ad, given the inputs, and how close a
requested configuration is to one.

An equilibrium q_d of the target θ_ad solves g_a(q_d) = θ_ad and [∂U_θ/∂θ]_u(q_d) = 0 (unique under
condition (22)); its holding input is u_ff = [∂U_θ/∂θ]_a(q_d), the feedforward of eq. (23). Both solves
use the package's one damped Newton solver (:func:`collocate.core.newton.damped_newton`) on residuals
scaled so that the tolerance is relative.
"""

from __future__ import annotations

from typing import Callable

import numpy as np

from collocate.core.newton import NewtonError, damped_newton
from collocate.core.numeric import default_fd_step, domain_scale, fd_jacobian
from collocate.core.system import System
from collocate.theory.potential import (
    CoordinatesLike,
    actuation_matrix,
    input_stiffness,
    n_actuated,
    potential_gradient,
    potential_hessian,
    theta_gradient,
)

Array = np.ndarray


class EquilibriumError(RuntimeError):
    """No equilibrium found for a target; the message gives the target and the residual reached."""


def range_residual(system: System, q: Array) -> float:
    """Relative residual of ∇U(q) outside range A(q): ‖∇U − A A⁺∇U‖₂ / (‖∇U‖₂ + F_ref).

    F_ref = ‖ |∇²U(q)| · w ‖₂ (w the domain widths) is how much ∇U varies across the domain, so that a
    round-off ∇U ≈ 0 at a natural equilibrium does not give a residual of order 1. Returns 0 for ∇U ≡ 0.
    """
    q = np.asarray(q, dtype=float)
    gradU = potential_gradient(system, q)
    ref = float(np.linalg.norm(gradU)) + float(np.linalg.norm(np.abs(potential_hessian(system, q))
                                                              @ domain_scale(system.domain)))
    if ref == 0.0:
        return 0.0
    A = actuation_matrix(system, q)
    coef, *_ = np.linalg.lstsq(A, gradU, rcond=None)
    return float(np.linalg.norm(gradU - A @ coef)) / ref


def feedforward(system: System, coords: CoordinatesLike, q_d: Array) -> Array:
    """u_ff of eq. (23), shape (m,): [∂U_θ/∂θ]_a at q_d for m ≤ n; A⁺(q_d)∇U(q_d) when m > n.

    For m ≤ n and an equilibrium q_d, J_h^{-T}A = S gives A u_ff = ∇U(q_d) exactly. When overactuated the
    holding input is not unique; the minimum-norm one is returned.
    """
    if system.m > system.n:
        return np.linalg.pinv(actuation_matrix(system, q_d)) @ potential_gradient(system, q_d)
    return theta_gradient(system, coords, q_d)[: system.m]


def theta_scale(system: System, coords: CoordinatesLike, q: Array) -> Array:
    """How much each θ_i varies across the domain (|J_h| · widths), for residual tolerances."""
    return np.abs(np.asarray(coords.h_jacobian(q), dtype=float)) @ domain_scale(system.domain)


def statics_stiffness(system: System, q: Array, u: Array, step: Array) -> Array:
    """∂(∇U(q) − A(q) u)/∂q at fixed u, (n, n): ∇²U − ∂(A u)/∂q from the model's closed forms when it has both
    (one call each: a GVS rod's compiled recursion), else central differences of ∇U − A u with ``step``
    (2n evaluations of the model)."""
    if system.potential_hessian is not None and system.input_stiffness is not None:
        return potential_hessian(system, q) - input_stiffness(system, q, u)
    return fd_jacobian(lambda z: potential_gradient(system, z) - actuation_matrix(system, z) @ u, q, step)


def _newton(residual: Callable[[Array], Array], jacobian: Callable[[Array], Array], x0: Array, tol: float,
            max_iter: int, what: str) -> Array:
    """:func:`~collocate.core.newton.damped_newton` on a scaled residual (‖r‖∞ ≤ tol: converged), least-squares
    steps where the Jacobian is singular, failures as :class:`EquilibriumError`."""
    try:
        return damped_newton(residual, jacobian, x0, tol=tol, max_iter=max_iter, singular="lstsq", what=what).x
    except NewtonError as exc:
        raise EquilibriumError(str(exc)) from exc



def equilibrium_from_theta(
    system: System, coords: CoordinatesLike, theta_ad: Array, q_guess: Array | None = None, *,
    tol: float = 1e-10, max_iter: int = 50,
) -> tuple[Array, Array]:
    """Equilibrium q_d with g_a(q_d) = θ_ad and its holding input u_ff, by Newton's method.

    For m < n the n equations g_a(q) = θ_ad, [∂U_θ/∂θ]_u(q) = 0 are solved in the equivalent, inverse-free
    form of the statics with the input as unknown (n + m equations in (q, u)):

        ∇U(q) − A(q) u = 0,   g(q) − θ_ad = 0,

    equivalent because A = J_hᵀ S (power invariance): A u = ∇U ⇔ J_h^{-T}∇U = (u; 0), i.e. u = [∂U_θ/∂θ]_a
    and [∂U_θ/∂θ]_u = 0. It needs no J_h⁻¹, so it also works where J_h is singular (straight rods). The
    Jacobian [[∇²U − ∂(Au)/∂q, −A], [Aᵀ, 0]] takes its first block from :func:`statics_stiffness` (the model's
    closed forms, else central differences) and J_g = Aᵀ.
    The initial guess is projected first, q₀ = h⁻¹(θ_ad, θ_u(q_guess)) (default guess q*; q_guess itself if
    that inverse fails), u₀ = A(q₀)⁺∇U(q₀). Residual rows are scaled by |∇U| + |Au| + |∇²U|·widths and by
    |θ_ad| + the variation of g across the domain, so ``tol`` is relative.
    For m ≥ n: q_d = h⁻¹(θ_ad) (first n components when m > n) and u_ff from :func:`feedforward`.

    Returns
    -------
    q_d : (n,) array
    u_ff : (m,) array

    Raises
    ------
    EquilibriumError
    """
    n, n_a = system.n, n_actuated(system)
    theta_ad = np.asarray(theta_ad, dtype=float).reshape(-1)
    guess = np.asarray(system.reference if q_guess is None else q_guess, dtype=float)
    theta0 = np.asarray(coords.h(guess), dtype=float).copy()
    theta0[:n_a] = theta_ad[:n_a]
    try:
        q0 = np.asarray(coords.h_inverse(theta0, guess), dtype=float)
    except (RuntimeError, np.linalg.LinAlgError):
        if n_a == n:
            raise
        q0 = guess.copy()
    if n_a == n:
        return q0, feedforward(system, coords, q0)
    x = _solve_statics_for_theta(system, coords, theta_ad, q0, tol, max_iter)
    return x[:n], x[n:]


def _solve_statics_for_theta(system: System, coords: CoordinatesLike, theta_ad: Array, q0: Array, tol: float,
                             max_iter: int) -> Array:
    """Newton on (∇U(q) − A(q)u, g(q) − θ_ad) = 0 for x = (q, u), rows scaled (see :func:`equilibrium_from_theta`)."""
    n, m = system.n, system.m
    width = domain_scale(system.domain)
    step = default_fd_step(width)
    A0 = actuation_matrix(system, q0)
    gradU0 = potential_gradient(system, q0)
    u0 = np.linalg.lstsq(A0, gradU0, rcond=None)[0]
    F_ref = np.abs(gradU0) + np.abs(A0 @ u0) + np.abs(potential_hessian(system, q0)) @ width
    F_ref = np.where(F_ref > 0, F_ref, 1.0)
    th_ref = np.abs(theta_ad[:m]) + np.abs(A0.T) @ width
    th_ref = np.where(th_ref > 0, th_ref, 1.0)

    def residual(x: Array) -> Array:
        q, u = x[:n], x[n:]
        rf = (potential_gradient(system, q) - actuation_matrix(system, q) @ u) / F_ref
        rg = (np.asarray(coords.y(q), dtype=float)[:m] - theta_ad[:m]) / th_ref
        return np.concatenate([rf, rg])

    def jacobian(x: Array) -> Array:
        q, u = x[:n], x[n:]
        A = actuation_matrix(system, q)
        Kq = statics_stiffness(system, q, u, step)
        return np.block([[Kq / F_ref[:, None], -A / F_ref[:, None]], [A.T / th_ref[:, None], np.zeros((m, m))]])

    return _newton(residual, jacobian, np.concatenate([q0, u0]), tol, max_iter,
                   f"equilibrium for theta_ad = {theta_ad.tolist()}")


def equilibrium_from_inputs(
    system: System, u: Array, q_guess: Array | None = None, *, tol: float = 1e-10, max_iter: int = 50
) -> Array:
    """q solving the statics ∇U(q) = A(q) u (n equations), by Newton's method from q_guess (default q*).

    Residual scaled by |∇U| + |A u| + (variation of ∇U − A u across the domain).
    """
    u = np.asarray(u, dtype=float).reshape(system.m)
    q0 = np.asarray(system.reference if q_guess is None else q_guess, dtype=float)
    width = domain_scale(system.domain)
    step = default_fd_step(width)
    f = lambda x: potential_gradient(system, x) - actuation_matrix(system, x) @ u  # noqa: E731
    J0 = statics_stiffness(system, q0, u, step)
    ref = np.abs(potential_gradient(system, q0)) + np.abs(actuation_matrix(system, q0) @ u) + np.abs(J0) @ width
    ref = np.where(ref > 0, ref, 1.0)

    return _newton(lambda q: f(q) / ref, lambda q: statics_stiffness(system, q, u, step) / ref[:, None], q0, tol,
                   max_iter, f"equilibrium for u = {u.tolist()}")

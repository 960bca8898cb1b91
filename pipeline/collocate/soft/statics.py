"""Static equilibria of any `System` with a potential: forward (given u) and inverse (given θ_a).

Forward:  r(q) = ∂U/∂q(q) − A(q) u = 0   (K q + ∂U_g/∂q = A(q) u for a GVS rod; eq. (1) at rest).
Inverse:  [∂U/∂q(q) − A(q) u; y(q) − θ_a] = 0 for (q, u) jointly (n + m equations), the equilibrium that
Corollary 2 associates with the actuation coordinates θ_a (unique under condition (22)).

Both use the package's damped Newton solver (:func:`collocate.core.newton.damped_newton`) with a central
finite-difference Jacobian and ``tol`` on the ∞-norm of the residual; failure raises `StaticsError` with the
residual reached.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

import numpy as np

from collocate.core.newton import NewtonError, damped_newton
from collocate.core.numeric import fd_jacobian
from collocate.core.system import ModelError, System

Array = np.ndarray


#: Newton steps past the tolerance (kept while they decrease the residual): the rods' small stiffnesses
#: make |q − q_exact| larger than the force residual, and the analytic checks need q to the round-off floor.
POLISH_STEPS = 3


class StaticsError(ModelError):
    """The equilibrium solver did not converge (the message gives the residual and the solver status)."""


@dataclass(frozen=True)
class Equilibrium:
    """An equilibrium: configuration q (n,), inputs u (m,), residual ∞-norm and function evaluations."""

    q: Array
    u: Array
    residual: float
    nfev: int


def _solve(fun: Callable[[Array], Array], x0: Array, tol: float, what: str, step: float) -> tuple[Array, float, int]:
    """Damped Newton on fun(x) = 0 to ‖fun‖∞ ≤ tol with a central-difference Jacobian (step ``step``·max(1, |x|)).

    Returns the root, its residual ∞-norm and the number of residual evaluations (not counting the FD ones).
    """
    jac = lambda x: fd_jacobian(fun, x, step * np.maximum(1.0, np.abs(x)))  # noqa: E731 - central differences
    try:
        sol = damped_newton(fun, jac, x0, tol=tol, polish=POLISH_STEPS, what=what)
    except NewtonError as exc:
        raise StaticsError(f"{what}: no convergence (residual {exc.residual:.3e} > {tol:.1e}; {exc.reason}: {exc})") from exc
    return sol.x, sol.residual, sol.evaluations


def _require(system: System) -> None:
    if system.potential_gradient is None:
        raise ModelError(f"system {system.name!r} has no potential_gradient: statics undefined")


def equilibrium(
    system: System, u: Array, q0: Array | None = None, tol: float = 1e-9, fd_step: float = 1e-6
) -> Equilibrium:
    """Solve ∂U/∂q(q) = A(q) u for q.

    Parameters
    ----------
    system : System
    u : (m,) array
        Inputs (tensions in N / pressures in Pa for GVS rods).
    q0 : (n,) array or None
        Initial guess (default: the reference q*).
    tol : float
        Accepted ∞-norm of the residual (generalized force units).

    Raises
    ------
    StaticsError
        No convergence.
    """
    _require(system)
    u = np.asarray(u, dtype=float)
    x0 = np.array(system.reference if q0 is None else q0, dtype=float)

    def fun(q: Array) -> Array:
        return system.potential_gradient(q) - system.actuation_matrix(q) @ u

    q, res, nfev = _solve(fun, x0, tol, f"equilibrium of {system.name!r}", fd_step)
    return Equilibrium(q, u, res, nfev)


def inverse_equilibrium(
    system: System,
    theta_a: Array,
    q0: Array | None = None,
    u0: Array | None = None,
    tol: float = 1e-9,
    fd_step: float = 1e-6,
) -> Equilibrium:
    """Find (q, u) with ∂U/∂q(q) = A(q) u and y(q) = θ_a (actuation coordinates, eq. (20)).

    ``tol`` applies to both blocks (force units and actuation-coordinate units); the returned residual
    is the larger of the two ∞-norms.
    """
    _require(system)
    if system.actuation_coordinates is None:
        raise ModelError(f"system {system.name!r} has no actuation coordinates")
    n, m = system.n, system.m
    theta_a = np.asarray(theta_a, dtype=float)
    q_init = np.array(system.reference if q0 is None else q0, dtype=float)
    u_init = np.zeros(m) if u0 is None else np.asarray(u0, dtype=float)

    def fun(x: Array) -> Array:
        q, u = x[:n], x[n:]
        return np.concatenate(
            [system.potential_gradient(q) - system.actuation_matrix(q) @ u, system.actuation_coordinates(q) - theta_a]
        )

    what = f"inverse equilibrium of {system.name!r}"
    x, _, nfev = _solve(fun, np.concatenate([q_init, u_init]), tol, what, fd_step)
    q, u = x[:n], x[n:]
    res = float(np.max(np.abs(fun(x)[:n])))
    err_y = float(np.max(np.abs(system.actuation_coordinates(q) - theta_a)))
    if res > tol or err_y > tol:
        raise StaticsError(f"inverse equilibrium of {system.name!r}: residual {res:.3e}, |y − θ_a| {err_y:.3e}")
    return Equilibrium(q, u, max(res, err_y), nfev)

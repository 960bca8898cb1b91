"""The one damped Newton solver of the package: square systems r(x) = 0 with a given Jacobian.

Used by the equilibria of targets (:mod:`collocate.theory.equilibria`) and the statics of soft rods
(:mod:`collocate.soft.statics`). Newton's step J(x) Δx = −r(x) is damped by a backtracking line search on
‖r‖₂ (Armijo's sufficient decrease with c = 1e-4, the step halved until accepted); convergence is a
residual test in the caller's own scales, |r_i(x)| ≤ tol_i, not a relative step size (which is what
scipy.optimize.root's hybr/lm stop on).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable, Literal

import numpy as np

Array = np.ndarray

#: ``tol`` of :func:`damped_newton`: a number, per-component tolerances (shape of r), or a function
#: ``tol(x, J) -> (k,) array`` for tolerances that depend on where the solver is (e.g. the variation of
#: each residual component across the domain, |J| · widths).
Tolerance = float | Array | Callable[[Array, Array], Array]


class NewtonError(RuntimeError):
    """Newton's method failed.

    Attributes
    ----------
    reason : {"singular", "stalled", "max_iter"}
        The Jacobian was singular, the line search could not decrease ‖r‖, or the iterations ran out.
    x : array
        The last accepted iterate.
    residual : float
        max_i |r_i(x)| there.
    """

    def __init__(self, message: str, reason: str, x: Array, residual: float) -> None:
        super().__init__(message)
        self.reason = reason
        self.x = x
        self.residual = residual


@dataclass(frozen=True)
class NewtonResult:
    """A converged Newton solve: the root x, max_i |r_i(x)|, iterations and residual evaluations."""

    x: Array
    residual: float
    iterations: int
    evaluations: int


def _tolerances(tol: Tolerance, x: Array, J: Array) -> Array:
    return np.asarray(tol(x, J) if callable(tol) else tol, dtype=float)


def _newton_step(J: Array, r: Array, singular: str, x: Array, what: str) -> Array:
    """Δx solving J Δx = −r; a singular J raises, or (``singular="lstsq"``) gives the least-squares step."""
    try:
        dx = np.linalg.solve(J, -r)
        if np.all(np.isfinite(dx)):
            return dx
    except np.linalg.LinAlgError:
        pass
    if singular == "raise":
        raise NewtonError(f"{what}: singular Jacobian at x = {x.tolist()}, residual {np.max(np.abs(r)):.3e}",
                          "singular", x, float(np.max(np.abs(r))))
    return np.linalg.lstsq(J, -r, rcond=None)[0]


def _polish(residual: Callable[[Array], Array], jacobian: Callable[[Array], Array], x: Array, r: Array, J: Array,
            steps: int) -> tuple[Array, Array, int]:
    """Up to ``steps`` full Newton steps from a converged x, each kept only if it decreases ‖r‖₂."""
    evaluations = 0
    for k in range(steps):
        if k:
            J = np.asarray(jacobian(x), dtype=float)
        try:
            x_new = x + np.linalg.solve(J, -r)
        except np.linalg.LinAlgError:
            break
        r_new = np.asarray(residual(x_new), dtype=float)
        evaluations += 1
        if not (np.all(np.isfinite(r_new)) and np.linalg.norm(r_new) < np.linalg.norm(r)):
            break
        x, r = x_new, r_new
    return x, r, evaluations


def damped_newton(
    residual: Callable[[Array], Array],
    jacobian: Callable[[Array], Array],
    x0: Array,
    *,
    tol: Tolerance,
    max_iter: int = 50,
    singular: Literal["raise", "lstsq"] = "raise",
    armijo: float = 1e-4,
    min_damping: float = 1e-10,
    polish: int = 0,
    what: str = "Newton",
) -> NewtonResult:
    """Solve r(x) = 0 (k equations, k unknowns) by Newton's method with a backtracking line search.

    Each iteration: J = J(x); stop if |r_i(x)| ≤ tol_i for all i; Δx from J Δx = −r; then the damping
    s = 1, ½, ¼, … until r(x + sΔx) is finite and ‖r(x + sΔx)‖₂ ≤ (1 − armijo·s)‖r(x)‖₂; x ← x + sΔx.
    The Jacobian is evaluated only at accepted iterates (an FD Jacobian costs 2k residuals), so a full
    step near the root costs one residual and one Jacobian and convergence is quadratic there.

    Parameters
    ----------
    residual : callable x (k,) -> r (k,)
        Residual, in the units in which ``tol`` is given.
    jacobian : callable x (k,) -> J (k, k)
        ∂r/∂x (exact or finite differences).
    x0 : (k,) array
    tol : float, (k,) array or callable (x, J) -> (k,) array
        Componentwise tolerance on |r_i| (see :data:`Tolerance`).
    max_iter : int
        Newton iterations (each with its own line search).
    singular : {"raise", "lstsq"}
        On a singular J: raise :class:`NewtonError`, or take the least-squares step (which fails as
        ``stalled`` if it cannot decrease ‖r‖).
    armijo : float
        Sufficient-decrease constant c of the line search.
    min_damping : float
        Smallest damping s tried before giving up (``stalled``).
    polish : int
        After convergence, up to this many further full Newton steps, each kept only while it decreases
        ‖r‖₂ (towards the round-off floor). A residual test stops as soon as |r_i| ≤ tol_i, which on a
        soft problem (small ∂r/∂x) can leave x less accurate than |r| suggests.
    what : str
        What is being solved, for the error messages.

    Returns
    -------
    NewtonResult

    Raises
    ------
    NewtonError
        Singular Jacobian, stalled line search or no convergence in ``max_iter`` iterations.
    """
    x = np.array(x0, dtype=float)
    r = np.asarray(residual(x), dtype=float)
    evaluations = 1
    for iteration in range(max_iter + 1):
        J = np.asarray(jacobian(x), dtype=float)
        if np.all(np.abs(r) <= _tolerances(tol, x, J)):
            x, r, extra = _polish(residual, jacobian, x, r, J, polish)
            return NewtonResult(x, float(np.max(np.abs(r), initial=0.0)), iteration, evaluations + extra)
        if iteration == max_iter:
            break
        dx = _newton_step(J, r, singular, x, what)
        norm0, s = float(np.linalg.norm(r)), 1.0
        while True:
            x_new = x + s * dx
            r_new = np.asarray(residual(x_new), dtype=float)
            evaluations += 1
            if np.all(np.isfinite(r_new)) and np.linalg.norm(r_new) <= (1.0 - armijo * s) * norm0:
                break
            s *= 0.5
            if s < min_damping:
                raise NewtonError(f"{what}: line search stalled at x = {x.tolist()}, residual {np.max(np.abs(r)):.3e}",
                                  "stalled", x, float(np.max(np.abs(r))))
        x, r = x_new, r_new
    res = float(np.max(np.abs(r)))
    raise NewtonError(f"{what}: no convergence in {max_iter} iterations, residual {res:.3e} at x = {x.tolist()}",
                      "max_iter", x, res)

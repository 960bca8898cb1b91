"""The one coordinates object: y = g(q), θ = h(q) = (y_a, θ_u) and q = h⁻¹(θ) as numpy maps.

:class:`Coordinates` is what the synthesis (:func:`collocate.theory.coordinates.synthesize`) returns and
what a ``synthesize`` artifact is read back as (:mod:`collocate.stages.views`); both build it with
:func:`build_coordinates`, so that g, θ_u, their Jacobians and the scaling of the Newton inverse are
made in one place. g comes from one of three sources (``Synthesis.method``): a closed form
(``"symbolic"``, lambdified), the radial homotopy integral ∫₀¹ A(q* + s(q − q*))ᵀ (q − q*) ds by
Gauss–Legendre quadrature (``"quadrature"``), or the model's own actuation coordinates (``"model"``,
e.g. tendon lengths); without a closed form J_g = Aᵀ by eq. (3).
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass, field
from typing import Any, Callable, Mapping, Sequence

import numpy as np

from collocate.core.deferred import deferred
from collocate.core.newton import NewtonError, damped_newton
from collocate.core.numeric import domain_scale, gauss_legendre_01
from collocate.core.system import System
from collocate.theory.potential import actuation_matrix

sp = deferred("sympy")  # imported on first use: a soft (GVS) model never needs it (start-up)

Array = np.ndarray

#: Sources of g (``Synthesis.method``).
Y_SOURCES = ("symbolic", "quadrature", "model")


class CoordinateInverseError(RuntimeError):
    """Newton's method for q = h⁻¹(θ) did not converge; the message gives the residual reached."""


class DomainWarning(UserWarning):
    """q = h⁻¹(θ) lies outside the model's domain (after wrapping the angle coordinates into it)."""


def _batched(fn: Callable[[Array], Array], q: Array, n: int) -> Array:
    """Apply fn (defined on one (n,) point) over the leading axes of q (..., n)."""
    q = np.asarray(q, dtype=float)
    if q.ndim == 0 and n == 1:  # a bare scalar configuration of a 1-DOF system
        q = q.reshape(1)
    if q.ndim == 0 or q.shape[-1] != n:
        raise ValueError(f"expected configurations with last axis of length {n}, got shape {q.shape}")
    if q.ndim == 1:
        return np.asarray(fn(q), dtype=float)
    flat = q.reshape(-1, n)
    out = np.stack([np.asarray(fn(x), dtype=float) for x in flat])
    return out.reshape(q.shape[:-1] + out.shape[1:])


@dataclass(frozen=True)
class Coordinates:
    """Numeric actuation coordinates y = g(q) and change of coordinates θ = h(q) = (y_a, θ_u).

    Attributes
    ----------
    n : int
        Number of coordinates q.
    n_y : int
        Number of actuation coordinates y (m, or the integrable columns when overactuated).
    n_a : int
        Number of y components in θ (min(n, m)); θ = (y[:n_a], θ_u) with θ_u of length n − n_a.
    reference : (n,) array
        q*, default initial guess of :meth:`h_inverse`.
    scale : (n,) array
        Characteristic length of each coordinate (domain widths), for convergence tests.
    y_fn, y_jac_fn : callables (n,) -> (n_y,), (n,) -> (n_y, n)
        g and J_g at one configuration.
    theta_u_fn, theta_u_jac_fn : callables (n,) -> (n − n_a,), (n,) -> (n − n_a, n), or None
        θ_u and its Jacobian (None when n_a = n).
    domain : (n, 2) array or None
        The model's domain: :meth:`h_inverse` warns (:class:`DomainWarning`) when its answer leaves it.
    periodic : tuple of (int, float) pairs
        Angle coordinates (index, period, ``System.periodic``), wrapped into the domain by :meth:`h_inverse`.
    names : tuple of str
        The coordinates' names, for messages.
    y_curvature_fn : callable ((n,), (n_y,)) -> (n, n), or None
        Σ_k w_k ∇²g_k(q) (the second derivatives of y contracted with weights w), when known without finite
        differences (J_g = Aᵀ and the model's ``System.input_stiffness``: Σ_k w_k ∇²g_k = ∂(A w)/∂q); None: not
        available, :func:`collocate.theory.potential.theta_hessian` differentiates numerically.
    theta_u_linear : bool
        θ_u is linear in q (the complementary coordinates of eq. (11)), so its second derivatives vanish.
    y_derivatives_fn : callable (n,) -> ((n_y, n), (n_y, n, n)), or None
        (J_g, ∇²g_k stacked) from one evaluation of the model (J_g = Aᵀ and ``System.actuation_derivatives``),
        the one-pass form of ``y_jac_fn`` and ``y_curvature_fn`` for :meth:`h_derivatives`; None: not available.
    """

    n: int
    n_y: int
    n_a: int
    reference: Array
    scale: Array
    y_fn: Callable[[Array], Array] = field(repr=False)
    y_jac_fn: Callable[[Array], Array] = field(repr=False)
    theta_u_fn: Callable[[Array], Array] | None = field(default=None, repr=False)
    theta_u_jac_fn: Callable[[Array], Array] | None = field(default=None, repr=False)
    domain: Array | None = field(default=None, repr=False)
    periodic: tuple[tuple[int, float], ...] = ()
    names: tuple[str, ...] = ()
    y_curvature_fn: Callable[[Array, Array], Array] | None = field(default=None, repr=False)
    theta_u_linear: bool = False
    y_derivatives_fn: Callable[[Array], tuple[Array, Array]] | None = field(default=None, repr=False)

    def y(self, q: Array) -> Array:
        """Actuation coordinates g(q), shape (..., n_y) for q of shape (..., n)."""
        return _batched(self.y_fn, q, self.n)

    def y_jacobian(self, q: Array) -> Array:
        """J_g(q) = Aᵀ(q) (selected columns), shape (..., n_y, n)."""
        return _batched(self.y_jac_fn, q, self.n)

    def _h1(self, q: Array) -> Array:
        y = np.asarray(self.y_fn(q), float)[: self.n_a]
        if self.theta_u_fn is None:
            return y
        return np.concatenate([y, np.asarray(self.theta_u_fn(q), float).reshape(-1)])

    def _Jh1(self, q: Array) -> Array:
        Jy = np.asarray(self.y_jac_fn(q), float).reshape(self.n_y, self.n)[: self.n_a]
        if self.theta_u_jac_fn is None:
            return Jy
        Ju = np.asarray(self.theta_u_jac_fn(q), float).reshape(self.n - self.n_a, self.n)
        return np.vstack([Jy, Ju])

    def h(self, q: Array) -> Array:
        """θ = h(q), shape (..., n); eq. (11) for underactuated systems."""
        return _batched(self._h1, q, self.n)

    def h_jacobian(self, q: Array) -> Array:
        """J_h(q), shape (..., n, n); eq. (12) for the complementary θ_u."""
        return _batched(self._Jh1, q, self.n)

    def h_curvature(self, q: Array, w: Array) -> Array | None:
        """Σ_k w_k ∇²h_k(q), shape (n, n), for one q (n,) and weights w (n,) on θ's components; None when h's
        second derivatives are not known in closed form (then callers use finite differences)."""
        if self.y_curvature_fn is None or (self.theta_u_fn is not None and not self.theta_u_linear):
            return None
        w_y = np.zeros(self.n_y)
        w_y[: self.n_a] = np.asarray(w, dtype=float)[: self.n_a]
        return np.asarray(self.y_curvature_fn(np.asarray(q, dtype=float), w_y), dtype=float)

    def h_derivatives(self, q: Array) -> tuple[Array, Array] | None:
        """(J_h(q) (n, n), ∇²h_k(q) for the n_a actuated components (n_a, n, n)) from one evaluation of the
        model, for one q (n,): Σ_k w_k ∇²h_k = Σ_{k < n_a} w_k ∇²h_k since θ_u is linear. None where
        :meth:`h_curvature` has no closed form, or without the one-pass ``y_derivatives_fn`` (then callers use
        :meth:`h_jacobian` and :meth:`h_curvature`)."""
        if self.y_derivatives_fn is None or self.y_curvature_fn is None or (
                self.theta_u_fn is not None and not self.theta_u_linear):
            return None
        q = np.asarray(q, dtype=float)
        Jy, Hy = self.y_derivatives_fn(q)
        Jy = np.asarray(Jy, dtype=float).reshape(self.n_y, self.n)[: self.n_a]
        if self.theta_u_jac_fn is not None:
            Jy = np.vstack([Jy, np.asarray(self.theta_u_jac_fn(q), float).reshape(self.n - self.n_a, self.n)])
        return Jy, np.asarray(Hy, dtype=float)[: self.n_a]

    def _inverse1(self, theta: Array, q0: Array, tol: float, max_iter: int) -> Array:
        """Damped Newton on h₁(q) − θ (the project's one solver, :func:`collocate.core.newton.damped_newton`)
        with the analytic J_h and a componentwise tolerance in θ's own units: tol·(|θ_i| + how much θ_i
        changes across the domain)."""
        what = f"inverting h for θ = {theta.tolist()}"
        try:
            return damped_newton(
                lambda q: self._h1(q) - theta, self._Jh1, q0,
                tol=lambda q, J: tol * (np.abs(theta) + np.abs(J) @ self.scale),
                max_iter=max_iter, singular="raise", what=what,
            ).x
        except NewtonError as exc:
            hints = {
                "singular": "J_h is singular there; start from another q_guess",
                "stalled": "the line search stalled; θ may lie outside the image of h near q_guess",
                "max_iter": f"no convergence in {max_iter} iterations",
            }
            raise CoordinateInverseError(
                f"{what}: {hints.get(exc.reason, exc.reason)} (q = {np.asarray(exc.x).tolist()}, "
                f"|h(q) - θ| = {exc.residual:.3e})"
            ) from exc

    def h_inverse(self, theta: Array, q_guess: Array | None = None, *, tol: float = 1e-12, max_iter: int = 50) -> Array:
        """q = h⁻¹(θ) by Newton's method with the analytic J_h and a backtracking line search.

        h is a local diffeomorphism (where J_h is nonsingular), so the solution found is the one
        connected to ``q_guess`` (default q*).

        Parameters
        ----------
        theta : (..., n) array
        q_guess : (n,) or (..., n) array, optional
        tol : float
            Relative tolerance per component of θ (w.r.t. |θ_i| + its variation over the domain).
        max_iter : int

        Returns
        -------
        (..., n) array

        Raises
        ------
        CoordinateInverseError
            On a singular J_h, a stalled line search or no convergence.
        """
        theta = np.asarray(theta, dtype=float)
        if theta.shape[-1] != self.n:
            raise ValueError(f"θ must have last axis of length {self.n}, got shape {theta.shape}")
        guess = self.reference if q_guess is None else np.asarray(q_guess, dtype=float)
        guess = np.broadcast_to(guess, theta.shape)
        flat_t, flat_g = theta.reshape(-1, self.n), guess.reshape(-1, self.n)
        out = np.stack([self._in_domain(self._inverse1(t, g, tol, max_iter), t) for t, g in zip(flat_t, flat_g)])
        return out.reshape(theta.shape)

    def _in_domain(self, q: Array, theta: Array) -> Array:
        """q with every angle coordinate wrapped into [lower, lower + period) of the domain when h takes the
        same value there (h is periodic in that angle: θ = (y(q), θ_u) with y trigonometric and θ_u not the
        angle itself); a warning when the answer still lies outside the domain.

        Newton from a far guess converges to a solution that is correct modulo the period (e.g. q = [107.6,
        −861.5] for angles of [−π, π]); wrapping gives the configuration the domain describes.
        """
        if self.domain is None:
            return q
        lo, hi = self.domain[:, 0], self.domain[:, 1]
        wrapped = q.copy()
        for k, period in self.periodic:
            wrapped[k] = lo[k] + np.mod(q[k] - lo[k], period)
        if self.periodic and not np.array_equal(wrapped, q):
            # the same θ? componentwise, in θ's units (as the Newton tolerance), loose enough for the
            # round-off of shifting q by many periods
            limit = 1e-8 * (np.abs(theta) + np.abs(self._Jh1(q)) @ self.scale)
            if np.all(np.abs(self._h1(wrapped) - theta) <= limit):
                q = wrapped
        slack = 1e-9 * self.scale
        outside = [k for k in range(self.n) if not lo[k] - slack[k] <= q[k] <= hi[k] + slack[k]]
        if outside:
            where = ", ".join(f"{self.names[k] if k < len(self.names) else f'q{k + 1}'} = {q[k]:.6g} "
                              f"(domain [{lo[k]:.6g}, {hi[k]:.6g}])" for k in outside)
            warnings.warn(f"q = h⁻¹(θ) lies outside the model's domain (where the checks and the certificate "
                          f"sample): {where}",
                          DomainWarning, stacklevel=3)
        return q



def quadrature_coordinates(system: System, columns: Sequence[int], nodes: int = 24) -> Callable[[Array], Array]:
    """g(q) = ∫₀¹ A(q* + s(q − q*))ᵀ (q − q*) ds by Gauss–Legendre quadrature (numeric A only).

    Parameters
    ----------
    system : System
    columns : sequence of int
        Columns of A to integrate (the components of g, in order).
    nodes : int
        Quadrature nodes; exact for A polynomial of degree ≤ 2·nodes − 2 along the ray.

    Returns
    -------
    callable (n,) -> (len(columns),)
    """
    s, w = gauss_legendre_01(nodes)
    q_star = np.asarray(system.reference, dtype=float)
    cols = list(columns)

    def g(q: Array) -> Array:
        dq = np.asarray(q, dtype=float) - q_star
        acc = np.zeros(len(cols))
        for sl, wl in zip(s, w):
            acc += wl * (actuation_matrix(system, q_star + sl * dq)[:, cols].T @ dq)
        return acc

    return g


def lambdify_vector(exprs: Sequence[sp.Expr], q: Sequence[sp.Symbol], values: Mapping[sp.Symbol, sp.Expr]) -> Callable[[Array], Array]:
    """numpy f(q) -> (k,) of k expressions, ``values`` (parameters) substituted."""
    subs = [as_expr(e).xreplace(dict(values)) for e in exprs]
    f = sp.lambdify([list(q)], subs, "numpy", cse=True)
    size = len(subs)
    return lambda x: np.asarray(f(np.asarray(x, float)), dtype=float).reshape(size)


def lambdify_matrix(M: sp.Matrix, q: Sequence[sp.Symbol], values: Mapping[sp.Symbol, sp.Expr]) -> Callable[[Array], Array]:
    """numpy f(q) -> M.shape of a sympy matrix, ``values`` (parameters) substituted."""
    Mn = M.xreplace(dict(values))
    f = sp.lambdify([list(q)], Mn, "numpy", cse=True)
    shape = M.shape
    return lambda x: np.asarray(f(np.asarray(x, float)), dtype=float).reshape(shape)


def as_expr(e: Any) -> sp.Expr:
    """A sympy expression from a sympy object or a number; text is refused (parse it with the whitelist
    parser, :func:`collocate.core.expressions.parse_expression`, never with sympify)."""
    if isinstance(e, sp.Basic):
        return e  # type: ignore[return-value]
    if isinstance(e, (int, float)) and not isinstance(e, bool):
        return sp.Float(e) if isinstance(e, float) else sp.Integer(e)
    raise TypeError(f"expected a sympy expression or a number, got {type(e).__name__}")



def _model_y(system: System, columns: Sequence[int]) -> Callable[[Array], Array]:
    """The model's own y (``System.actuation_coordinates``), components ``columns``."""
    model_y = system.actuation_coordinates
    if model_y is None:
        raise ValueError(f"system {system.name!r} has no actuation coordinates of its own")
    idx = list(columns)

    def y(q: Array) -> Array:
        return np.asarray(model_y(q), dtype=float).reshape(-1)[idx]

    return y


def _complementary(n: int, rows: Sequence[int]) -> tuple[Callable[[Array], Array], Callable[[Array], Array]]:
    """θ_u = q_u (the coordinates of the unactuated rows, eq. (11)) and its constant Jacobian."""
    rows_list = list(rows)
    eye = np.eye(n)[rows_list]

    def theta_u(q: Array) -> Array:
        return np.asarray(q, dtype=float)[rows_list]

    def theta_u_jacobian(q: Array) -> Array:
        return eye

    return theta_u, theta_u_jacobian


def _y_curvature(system: System, cols: Sequence[int]) -> Callable[[Array, Array], Array] | None:
    """Σ_k w_k ∇²g_k(q) = ∂(A_cols w)/∂q (since J_g = Aᵀ) from the model's input stiffness; None without it."""
    input_stiffness = system.input_stiffness
    if input_stiffness is None:
        return None

    def y_curvature(x: Array, w: Array) -> Array:
        u = np.zeros(system.m)
        u[list(cols)] = w
        return input_stiffness(x, u)

    return y_curvature


def _y_derivatives(system: System, cols: Sequence[int]) -> Callable[[Array], tuple[Array, Array]] | None:
    """(J_g, ∇²g_k) = (A_colsᵀ, ∂a_k/∂q for k in cols) from the model's one-pass actuation derivatives; None
    without them."""
    derivatives = system.actuation_derivatives
    if derivatives is None:
        return None
    idx = list(cols)

    def y_derivatives(x: Array) -> tuple[Array, Array]:
        A, dA = derivatives(x)
        return np.asarray(A, dtype=float)[:, idx].T, np.asarray(dA, dtype=float)[idx]

    return y_derivatives


def build_coordinates(
    system: System,
    y_source: str,
    y_columns: Sequence[int],
    n_a: int,
    *,
    q: Sequence[sp.Symbol] = (),
    parameters: Mapping[sp.Symbol, float] | None = None,
    y_expressions: Sequence[sp.Expr] | None = None,
    quadrature_nodes: int = 24,
    complementary_rows: Sequence[int] | None = None,
    theta_u_expressions: Sequence[sp.Expr] | None = None,
) -> Coordinates:
    """The :class:`Coordinates` of a synthesis: g from ``y_source``, θ = (g_a, θ_u) (Thm. 1, Cor. 1, Thm. 2).

    Parameters
    ----------
    system : System
        The model (reference q*, domain, A(q), its own y).
    y_source : {"symbolic", "quadrature", "model"}
        "symbolic": g = ``y_expressions`` lambdified, J_g their symbolic Jacobian; otherwise g by
        quadrature of A (:func:`quadrature_coordinates`) or the model's own y, and J_g = Aᵀ (eq. (3)).
    y_columns : sequence of int
        The column of A of each component of y (A_a columns first when overactuated).
    n_a : int
        Components of y in θ, min(n, m).
    q : sequence of sympy.Symbol
        Symbols of q in the expressions (by position).
    parameters : mapping of sympy.Symbol to float, optional
        Parameter values substituted into the expressions.
    y_expressions : sequence of sympy.Expr, optional
        g(q) in closed form (required for "symbolic").
    quadrature_nodes : int
        Gauss–Legendre nodes of the "quadrature" source.
    complementary_rows : sequence of int, optional
        θ_u = q_k for k in these rows (eq. (11)); exclusive with ``theta_u_expressions``.
    theta_u_expressions : sequence of sympy.Expr, optional
        θ_u(q) given as expressions (Thm. 2).

    Returns
    -------
    Coordinates
        With ``scale`` the domain widths (:func:`collocate.core.numeric.domain_scale`) and ``reference`` q*.
    """
    if y_source not in Y_SOURCES:
        raise ValueError(f"y_source must be one of {Y_SOURCES}, got {y_source!r}")
    if complementary_rows is not None and theta_u_expressions is not None:
        raise ValueError("θ_u is either the complementary coordinates or expressions, not both")
    values = {s: sp.Float(float(v)) for s, v in (parameters or {}).items()}
    cols = list(y_columns)
    y_curvature_fn: Callable[[Array, Array], Array] | None = None
    y_derivatives_fn: Callable[[Array], tuple[Array, Array]] | None = None
    if y_source == "symbolic":
        if y_expressions is None:
            raise ValueError("the symbolic source needs y_expressions")
        y_fn = lambdify_vector(y_expressions, q, values)
        y_jac_fn = lambdify_matrix(sp.Matrix(list(y_expressions)).jacobian(list(q)), q, values)
    else:
        y_fn = _model_y(system, cols) if y_source == "model" else quadrature_coordinates(system, cols, quadrature_nodes)

        def y_jac_fn(x: Array) -> Array:  # J_g = Aᵀ by eq. (3) (verified by finite differences)
            return actuation_matrix(system, x)[:, cols].T

        y_curvature_fn = _y_curvature(system, cols)
        y_derivatives_fn = _y_derivatives(system, cols)

    theta_u_fn: Callable[[Array], Array] | None = None
    theta_u_jac_fn: Callable[[Array], Array] | None = None
    if complementary_rows is not None:
        theta_u_fn, theta_u_jac_fn = _complementary(system.n, complementary_rows)
    elif theta_u_expressions is not None:
        theta_u_fn = lambdify_vector(theta_u_expressions, q, values)
        theta_u_jac_fn = lambdify_matrix(sp.Matrix([as_expr(e) for e in theta_u_expressions]).jacobian(list(q)),
                                         q, values)
    return Coordinates(
        n=system.n, n_y=len(cols), n_a=n_a, reference=np.asarray(system.reference, dtype=float).copy(),
        scale=domain_scale(system.domain), y_fn=y_fn, y_jac_fn=y_jac_fn,
        theta_u_fn=theta_u_fn, theta_u_jac_fn=theta_u_jac_fn, y_curvature_fn=y_curvature_fn,
        y_derivatives_fn=y_derivatives_fn,
        theta_u_linear=complementary_rows is not None,
        domain=np.asarray(system.domain, dtype=float).copy(), periodic=tuple(system.periodic),
        names=tuple(system.coordinates),
    )


__all__ = [
    "CoordinateInverseError",
    "DomainWarning",
    "Coordinates",
    "Y_SOURCES",
    "as_expr",
    "build_coordinates",
    "lambdify_matrix",
    "lambdify_vector",
    "quadrature_coordinates",
]

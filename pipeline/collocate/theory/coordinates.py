"""Synthesis of actuation coordinates and of the collocating change of coordinates.

Given a collocated system (:func:`collocate.theory.integrability.check_system`), build

* the actuation coordinates y = g(q) with J_g = Aᵀ (eq. (3)), g(q*) = 0;
* the change of coordinates θ = h(q): θ = g for fully actuated systems (Thm. 1), θ = g_a (the A_a
  columns of eq. (7)) for overactuated ones (Cor. 1), θ = (g(q), θ_u(q)) for underactuated ones
  (Thm. 2, eq. (11)) with θ_u the complementary coordinates or user expressions;

and verify it: J_g = Aᵀ exactly (sympy) and by finite differences, J_h nonsingular, power
invariance J_hᵀ (I; 0) = A (no inverse needed) and J_h^{-T} A = (I; 0) (resp. (I A_{o,θ}) of
eq. (8)) at samples.

g is obtained in one of three ways (``Synthesis.method``):

"symbolic"
    Exact line integral of the 1-form Aᵢᵀ dq from q* along the coordinate-axis (staircase) path,
    g_i(q) = Σ_k ∫_{q*_k}^{q_k} r_ik(t) dt with r_ik = A_ki − ∂/∂q_k (terms so far) and the
    coordinates before k set to q* (exact, because r_ik does not depend on them when eq. (4)
    holds). Every piece is a one-dimensional antiderivative, which sympy finds quickly. The radial
    homotopy path ∫₀¹ A(q* + s(q − q*))ᵀ (q − q*) ds gives the same g (path independence) but sympy
    handles it badly (measured, sympy 1.14): removable singularities such as
    (sin q₂ − sin q₂*)/(q₂ − q₂*) and Piecewise results for q_k = q*_k (Ex. 3, column 1: 0.5 s), an
    unevaluated Integral after 4.1 s (Ex. 3, column 2), 2.3 s + 0.5 s of simplification for Ex. 5;
    the staircase path takes 0.1–0.3 s for all of them. The quadrature path below does use the
    radial formula, so the symbolic/numeric agreement tests are also a path-independence check.
"quadrature"
    The radial homotopy formula by Gauss–Legendre quadrature, which needs only numeric A(q).
"model"
    The model's own actuation coordinates (``System.actuation_coordinates``, e.g. tendon lengths),
    used when there is no closed form of A (soft rods). When the model has both a closed form and its
    own y (Ex. 1, Ex. 5), g is still derived from A and compared with the model's y at the samples
    (they must differ by a constant only).
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import Any, Callable, Mapping, Sequence

import numpy as np
import sympy as sp
from sympy.combinatorics import Permutation

from collocate.theory.integrability import (
    FD_SAFETY,
    CheckResult,
    decide_zero_batch,
)
from collocate.core.numeric import (
    TimedCall,
    call_within_budget,
    default_fd_step,
    domain_scale,
    fd_jacobian_with_error,
    gauss_legendre_01,
    sample_box,
)
from collocate.core.system import System

Array = np.ndarray

#: det J_h is a report item (J_h is verified nonsingular numerically at the samples either way). Which
#: determinants are attempted is decided by size, never by time, so that reruns store the same thing:
#: det J_h is computed when the entries of the matrix have at most DET_MAX_OPS operations (sympy's
#: count_ops; Ex. 3: 12, Ex. 1: 30, Ex. 5 with the complementary θ_u: 127 and ≈ 1–3 s of simplify).
DET_MAX_OPS = 100
#: Largest A_o^θ entry (count_ops of A_a⁻¹ A_o) that is simplified; larger ones are stored as computed.
SIMPLIFY_MAX_OPS = 200
#: det J_h = 0 is solved factor by factor, for factors that depend on q through one atom only (a
#: coordinate, or one elementary function of a combination of coordinates) and are polynomials of
#: degree ≤ SOLVE_MAX_DEGREE in it: sympy.solve of anything else may run for minutes (Ex. 1's factor
#: l2 sin q2 − l3 sin q1 cos(q1 + q2 + q3) does).
SOLVE_MAX_DEGREE = 2


class NotCollocatedError(ValueError):
    """The system fails the integrability check; the message names the failing columns."""


class CoordinateInverseError(RuntimeError):
    """Newton's method for q = h⁻¹(θ) did not converge; the message gives the residual reached."""


# --------------------------------------------------------------------------------------------------
# Batched evaluation
# --------------------------------------------------------------------------------------------------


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


# --------------------------------------------------------------------------------------------------
# Numeric coordinates
# --------------------------------------------------------------------------------------------------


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

    def _inverse1(self, theta: Array, q0: Array, tol: float, max_iter: int) -> Array:
        q = np.array(q0, dtype=float)
        r = self._h1(q) - theta
        for _ in range(max_iter):
            J = self._Jh1(q)
            # Componentwise tolerance in θ's own units: how much θ_i changes across the domain.
            theta_scale = np.abs(J) @ self.scale
            if np.all(np.abs(r) <= tol * (np.abs(theta) + theta_scale)):
                return q
            try:
                dq = np.linalg.solve(J, -r)
            except np.linalg.LinAlgError as exc:
                raise CoordinateInverseError(
                    f"J_h is singular at q = {q.tolist()} while inverting h for θ = {theta.tolist()}; "
                    "start from another q_guess"
                ) from exc
            norm0 = np.linalg.norm(r)
            alpha = 1.0
            while True:  # backtracking line search on ‖h(q) − θ‖ (Armijo with c = 1e-4)
                q_new = q + alpha * dq
                r_new = self._h1(q_new) - theta
                if np.all(np.isfinite(r_new)) and np.linalg.norm(r_new) <= (1.0 - 1e-4 * alpha) * norm0:
                    break
                alpha *= 0.5
                if alpha < 1e-10:
                    raise CoordinateInverseError(
                        f"Newton line search stalled at q = {q.tolist()} with |h(q) - θ| = {norm0:.3e} "
                        f"(θ = {theta.tolist()}); θ may lie outside the image of h near q_guess"
                    )
            q, r = q_new, r_new
        raise CoordinateInverseError(
            f"Newton did not converge in {max_iter} iterations for θ = {theta.tolist()}: "
            f"|h(q) - θ| = {np.linalg.norm(r):.3e} at q = {q.tolist()}"
        )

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
        out = np.stack([self._inverse1(t, g, tol, max_iter) for t, g in zip(flat_t, flat_g)])
        return out.reshape(theta.shape)


# --------------------------------------------------------------------------------------------------
# Result
# --------------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class Synthesis:
    """Outcome of :func:`synthesize`.

    Attributes
    ----------
    system : str
    method : {"symbolic", "quadrature", "model"}
        How g was obtained (see the module docstring).
    actuation : {"fully", "over", "under"}
    coordinates : tuple of str
        Names of q.
    y_columns : tuple of int
        Column of A integrated by each component of y (A_a columns first when overactuated).
    theta_columns : tuple of int
        The y components in θ (y_columns[:min(n, m)]).
    actuated_rows, unactuated_rows : tuple of int
        Partition of eq. (9) from the check (unactuated rows give the complementary θ_u).
    theta_u_source : {"none", "complementary", "user"}
    q_symbols : tuple of sympy.Symbol or None
        Symbols of q in the expressions.
    parameters : mapping of sympy.Symbol to float
        Parameter values (expressions keep parameters symbolic).
    y_expressions : tuple of sympy.Expr or None
        g(q) in closed form (None for "quadrature"/"model").
    theta_expressions : tuple of sympy.Expr or None
        h(q) in closed form (None when g has none).
    theta_u_expressions : tuple of sympy.Expr or None
        θ_u(q) (also available when g has no closed form, if θ_u does).
    det_J_h : sympy.Expr or None
        det J_h(q), simplified within the budget (None without closed form).
    det_J_h_zeros : tuple of sympy.Eq or None
        Solutions of det J_h = 0, factor by factor, for one coordinate each (None when not solved
        within budget or no closed form).
    A_o_theta : sympy.Matrix or None
        A_a⁻¹ A_o as a function of q, eq. (8) (overactuated, closed form only).
    jacobian_exact : bool or None
        J_g − Aᵀ simplified to zero exactly (None when not symbolic).
    power_invariance_exact : bool or None
        J_hᵀ (I; 0) − A (resp. J_hᵀ − A_a) simplified to zero exactly.
    samples : (N, n) array
        Verification configurations.
    jacobian_residual : float
        max over samples of |FD(J_g) − Aᵀ| / max|A|, with FD central differences of the numeric g.
    jacobian_ratio : float
        max over samples of |FD(J_g) − Aᵀ| / tolerance (FD error estimate × FD_SAFETY); ≤ 1 passes.
    analytic_jacobian_residual : float
        max over samples of |J_g(q) − Aᵀ(q)| / max|A| with the analytic J_g.
    power_invariance_residual : float
        max over samples of |J_h^{-T} A − target| / max(1, |target|), target (I; 0) or (I A_{o,θ}).
    min_abs_det : float
        Smallest |det J_h| at the samples (raw units).
    max_condition : float
        Largest 2-norm condition number of diag(1/s_θ) J_h diag(s) at the samples (s the domain
        widths, s_θ the resulting row norms): unit-free.
    g_at_reference : (n_y,) array
        g(q*) (0 unless the model gives its own y).
    verified : bool
        All numeric verifications passed (and the exact ones, where attempted).
    notes : tuple of str
        Fallbacks taken and findings.
    seconds : float
    timings : tuple of (str, float)
    printed_form_matches : bool or None
        Left None here; set by whoever compares with a printed closed form
        (see :func:`compare_printed`).
    coords : Coordinates
        The numeric functions (also exposed as methods of this object).
    """

    system: str
    method: str
    actuation: str
    coordinates: tuple[str, ...]
    y_columns: tuple[int, ...]
    theta_columns: tuple[int, ...]
    actuated_rows: tuple[int, ...]
    unactuated_rows: tuple[int, ...]
    theta_u_source: str
    q_symbols: tuple[sp.Symbol, ...] | None
    parameters: Mapping[sp.Symbol, float]
    y_expressions: tuple[sp.Expr, ...] | None
    theta_expressions: tuple[sp.Expr, ...] | None
    theta_u_expressions: tuple[sp.Expr, ...] | None
    det_J_h: sp.Expr | None
    det_J_h_zeros: tuple[sp.Eq, ...] | None
    A_o_theta: sp.Matrix | None
    jacobian_exact: bool | None
    power_invariance_exact: bool | None
    samples: Array
    jacobian_residual: float
    jacobian_ratio: float
    analytic_jacobian_residual: float
    power_invariance_residual: float
    min_abs_det: float
    max_condition: float
    g_at_reference: Array
    verified: bool
    notes: tuple[str, ...]
    seconds: float
    timings: tuple[tuple[str, float], ...]
    coords: Coordinates = field(repr=False)
    printed_form_matches: bool | None = None

    def y(self, q: Array) -> Array:
        """g(q), shape (..., n_y)."""
        return self.coords.y(q)

    def y_jacobian(self, q: Array) -> Array:
        """J_g(q), shape (..., n_y, n)."""
        return self.coords.y_jacobian(q)

    def h(self, q: Array) -> Array:
        """θ = h(q), shape (..., n)."""
        return self.coords.h(q)

    def h_jacobian(self, q: Array) -> Array:
        """J_h(q), shape (..., n, n)."""
        return self.coords.h_jacobian(q)

    def h_inverse(self, theta: Array, q_guess: Array | None = None, **kw: Any) -> Array:
        """q = h⁻¹(θ), see :meth:`Coordinates.h_inverse`."""
        return self.coords.h_inverse(theta, q_guess, **kw)


# --------------------------------------------------------------------------------------------------
# Symbolic integration (runs in a worker under the time budget)
# --------------------------------------------------------------------------------------------------


def _integrate_in(expr: sp.Expr, t: sp.Symbol) -> sp.Expr:
    """An antiderivative of ``expr`` in ``t``, term by term (constant factors pulled out).

    sympy's heuristic integrator (risch=False) is tried first because it is ~10 times faster on the
    trigonometric/polynomial terms of actuation matrices; manual integration and the full algorithm
    follow. Raises ValueError when every method leaves an unevaluated Integral.
    """
    total = sp.Integer(0)
    for term in sp.Add.make_args(expr):
        coef, dep = term.as_independent(t, as_Add=False)
        if dep == 1:
            total += coef * t
            continue
        for kwargs in ({"risch": False}, {"manual": True}, {}):
            try:
                F = sp.integrate(dep, t, conds="none", **kwargs)
            except Exception:  # a failing strategy is not fatal; try the next one
                continue
            if not F.has(sp.Integral):
                break
        else:
            raise ValueError(f"sympy could not integrate {dep} with respect to {t}")
        total += coef * F
    return total


def _antiderivative(expr: sp.Expr, x: sp.Symbol, a: sp.Expr) -> sp.Expr:
    """∫_a^x expr dt as F(x) − F(a) with F an antiderivative in x."""
    t = sp.Dummy("t")
    F = _integrate_in(expr.xreplace({x: t}), t)
    return F.xreplace({t: x}) - F.xreplace({t: a})


def staircase_integral(column: Sequence[sp.Expr], q: Sequence[sp.Symbol], q_star: Sequence[sp.Expr]) -> sp.Expr:
    """g_i(q) with ∂g_i/∂q = A_i(q)ᵀ and g_i(q*) = 0, for an integrable column A_i (eq. (3)).

    Line integral of A_iᵀ dq from q* along the coordinate axes: for k = 1..n, integrate the part
    r_k = A_ki − ∂g/∂q_k not yet accounted for, with q_1..q_{k−1} set to their reference values
    (r_k does not depend on them when eq. (4) holds, so the substitution is exact and avoids
    simplifying). Each step adds ∫_{q*_k}^{q_k} r_k dq_k, which vanishes at q*.

    Parameters
    ----------
    column : sequence of n sympy.Expr
        A_i(q).
    q : sequence of n sympy.Symbol
    q_star : sequence of n exact numbers
        Reference configuration.

    Returns
    -------
    sympy.Expr
    """
    g = sp.Integer(0)
    for k, (qk, ak) in enumerate(zip(q, column)):
        r = ak - sp.diff(g, qk)
        fixed = r.xreplace({q[j]: q_star[j] for j in range(k)})
        if not fixed.has(sp.zoo, sp.nan, sp.oo, -sp.oo):
            r = fixed
        if r == 0:
            continue
        # expand merges the F(x) − F(a) pieces that later steps cancel (no trigonometric expansion).
        g = sp.expand(g + _antiderivative(r, qk, q_star[k]))
    return g


def _integrate_columns(A: sp.Matrix, cols: Sequence[int], q: Sequence[sp.Symbol], q_star: Sequence[sp.Expr]) -> list[sp.Expr]:
    return [staircase_integral([A[k, i] for k in range(A.rows)], q, q_star) for i in cols]


def _simplify_det(matrix: sp.Matrix, sign: int = 1) -> sp.Expr:
    """Simplified ``sign * det(matrix)`` (worker)."""
    det = sign * matrix.det(method="berkowitz")
    # expand + trigsimp first: ~10 times faster than simplify on Berkowitz determinants of
    # trigonometric matrices (0.7 s against 5.4 s for Ex. 5 with the paper's θ_u).
    det_s = sp.trigsimp(sp.expand(det))
    if sp.count_ops(det_s) > 40:
        det_s = sp.simplify(det_s)
    try:
        return sp.factor(det_s)
    except sp.PolynomialError:
        return det_s


def solvable_factor(f: sp.Expr, q: Sequence[sp.Symbol]) -> bool:
    """Whether ``f`` = 0 is solved for the report: f depends on q through a single atom (a coordinate,
    or one function application / non-integer power whose arguments are linear in q) and is a
    polynomial of degree ≤ SOLVE_MAX_DEGREE in it. Decided by structure only (deterministic)."""
    qset = set(q)
    atoms = {a for a in f.atoms(sp.Function) if a.free_symbols & qset}
    atoms |= {a for a in f.atoms(sp.Pow) if a.free_symbols & qset and not a.exp.is_Integer}
    if len(atoms) > 1:
        return False
    if atoms:
        (atom,) = atoms
        for arg in atom.args:
            if not arg.free_symbols & qset:
                continue
            if not arg.is_polynomial(*qset) or sp.Poly(arg, *sorted(arg.free_symbols & qset, key=str)).total_degree() > 1:
                return False
        gen = sp.Dummy("a")
        g = f.xreplace({atom: gen})
    else:
        syms = sorted(f.free_symbols & qset, key=str)
        if len(syms) != 1:
            return False
        gen, g = syms[0], f
    if g.free_symbols & qset:
        return False
    try:
        return sp.Poly(g, gen).degree() <= SOLVE_MAX_DEGREE
    except sp.PolynomialError:
        return False


def _solve_det(det_s: sp.Expr, q: Sequence[sp.Symbol]) -> tuple[tuple[sp.Eq, ...], int]:
    """Solutions of det J_h = 0, factor by factor, each for its first coordinate (worker).

    Returns the solutions and the number of factors not attempted (:func:`solvable_factor`).
    """
    try:
        factors = [f for f, _mult in sp.factor_list(det_s)[1]]
    except sp.PolynomialError:  # not a polynomial in its generators (e.g. sqrt·sin): use the product
        factors = list(sp.Mul.make_args(det_s))
    zeros: list[sp.Eq] = []
    skipped = 0
    for f in factors:
        if isinstance(f, sp.Pow) and f.exp.is_positive:
            f = f.base
        syms = [s for s in q if f.has(s)]
        if not syms:
            continue
        if not solvable_factor(f, q):
            skipped += 1
            continue
        x = syms[0]
        try:
            solutions = sp.solve(f, x)
        except NotImplementedError:
            continue
        zeros.extend(sp.Eq(x, sol) for sol in solutions)
    return tuple(zeros), skipped


def _simplify_list(exprs: Sequence[sp.Expr]) -> list[sp.Expr]:
    return [sp.simplify(e) for e in exprs]


# --------------------------------------------------------------------------------------------------
# Printed forms
# --------------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class PrintedFormCheck:
    """Comparison of a printed closed form of y with A, eq. (3).

    Attributes
    ----------
    matches : bool
        J_y = Aᵀ exactly for the given columns.
    mismatches : tuple of (int, int, sympy.Expr, sympy.Expr)
        (component c, coordinate k, ∂y_c/∂q_k, A_k,col(c)) for every entry that differs.
    """

    matches: bool
    mismatches: tuple[tuple[int, int, sp.Expr, sp.Expr], ...]


def compare_printed(
    system: System, printed: Sequence[sp.Expr], columns: Sequence[int] | None = None, timeout: float = 5.0
) -> PrintedFormCheck:
    """Check a printed y (sympy expressions in ``system.symbolic.q``) against J_y = Aᵀ exactly.

    Parameters
    ----------
    system : System
        With a symbolic model.
    printed : sequence of sympy.Expr
        y_c(q), one per column in ``columns`` (default all columns, in order).
    columns : sequence of int, optional
    timeout : float
        Budget of each zero proof.
    """
    sym = system.symbolic
    if sym is None:
        raise ValueError("compare_printed needs a symbolic model")
    columns = list(range(system.m)) if columns is None else list(columns)
    entries = [(c, k) for c in range(len(printed)) for k in range(system.n)]
    diffs = [sp.diff(printed[c], sym.q[k]) - sym.A[k, columns[c]] for c, k in entries]
    status, _, _ = decide_zero_batch(diffs, sym.q, sym.parameters, system.domain, timeout=timeout)
    mism = tuple(
        (c, k, sp.diff(printed[c], sym.q[k]), sym.A[k, columns[c]])
        for (c, k), st in zip(entries, status)
        if st != "zero"
    )
    return PrintedFormCheck(not mism, mism)


# --------------------------------------------------------------------------------------------------
# The synthesis
# --------------------------------------------------------------------------------------------------


def _A(system: System, q: Array) -> Array:
    return np.asarray(system.actuation_matrix(np.asarray(q, dtype=float)), dtype=float).reshape(system.n, system.m)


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
            acc += wl * (_A(system, q_star + sl * dq)[:, cols].T @ dq)
        return acc

    return g


def lambdify_vector(exprs: Sequence[sp.Expr], q: Sequence[sp.Symbol], values: Mapping[sp.Symbol, sp.Expr]) -> Callable[[Array], Array]:
    """numpy f(q) -> (k,) of k expressions, ``values`` (parameters) substituted."""
    subs = [_as_expr(e).xreplace(dict(values)) for e in exprs]
    f = sp.lambdify([list(q)], subs, "numpy", cse=True)
    size = len(subs)
    return lambda x: np.asarray(f(np.asarray(x, float)), dtype=float).reshape(size)


def lambdify_matrix(M: sp.Matrix, q: Sequence[sp.Symbol], values: Mapping[sp.Symbol, sp.Expr]) -> Callable[[Array], Array]:
    """numpy f(q) -> M.shape of a sympy matrix, ``values`` (parameters) substituted."""
    Mn = M.xreplace(dict(values))
    f = sp.lambdify([list(q)], Mn, "numpy", cse=True)
    shape = M.shape
    return lambda x: np.asarray(f(np.asarray(x, float)), dtype=float).reshape(shape)


def _as_expr(e: Any) -> sp.Expr:
    """A sympy expression from a sympy object or a number; text is refused (parse it with the whitelist
    parser, :func:`collocate.core.expressions.parse_expression`, never with sympify)."""
    if isinstance(e, sp.Basic):
        return e  # type: ignore[return-value]
    if isinstance(e, (int, float)) and not isinstance(e, bool):
        return sp.Float(e) if isinstance(e, float) else sp.Integer(e)
    raise TypeError(f"expected a sympy expression or a number, got {type(e).__name__}")


def _exact(x: float) -> sp.Expr:
    """Exact image of a float: a simple multiple of π or surd when it reproduces x to rounding
    (π/6 from 0.5235987755982988 keeps closed forms readable), else the exact rational."""
    x = float(x)
    tol = 4.0 * np.finfo(float).eps * max(1.0, abs(x))
    guess = sp.nsimplify(x, [sp.pi], tolerance=tol)
    if guess.is_number and sp.count_ops(guess) <= 4 and abs(float(guess) - x) <= tol:
        return guess
    return sp.nsimplify(x, rational=True)


def synthesize(
    system: System,
    check: CheckResult,
    method: str = "auto",
    theta_u: Sequence[sp.Expr] | None = None,
    quadrature_nodes: int = 24,
    samples: int = 16,
    seed: int = 1,
    symbolic_timeout: float = 10.0,
    det_max_ops: int | None = DET_MAX_OPS,
) -> Synthesis:
    """Actuation coordinates g and change of coordinates θ = h(q) (Thm. 1, Cor. 1, Thm. 2).

    Parameters
    ----------
    system : System
    check : CheckResult
        Result of :func:`collocate.theory.integrability.check_system` for the same system; supplies the
        verdict and the partitions (A_a columns, A_a rows).
    method : {"auto", "symbolic", "numeric"}
        "auto": closed form if the model has one (compared with the model's own y when it has one),
        else the model's own y, else quadrature. "symbolic":
        closed form required (falls back to quadrature, with a note, if sympy fails or runs out of
        time). "numeric": quadrature (the model's y is ignored).
    theta_u : sequence of sympy.Expr, optional
        n − m expressions in q (and parameters) for θ_u of an underactuated system; default the
        complementary coordinates q_k, k in ``check.unactuated_rows`` (eq. (11)).
    quadrature_nodes : int
        Gauss–Legendre nodes of the quadrature path.
    samples : int
        Verification configurations (Latin hypercube in the domain).
    seed : int
        Seed of those samples.
    symbolic_timeout : float
        Budget (s) of the symbolic integration and of each exact verification.
    det_max_ops : int or None
        det J_h is computed only when the entries of the matrix have at most this many operations
        (``count_ops``; None: always). Every sympy step runs under ``symbolic_timeout``; one that
        runs out raises :class:`collocate.core.numeric.BudgetExceeded` (a budget of 0 is a deterministic
        "not attempted": the closed form is skipped).

    Returns
    -------
    Synthesis

    Raises
    ------
    NotCollocatedError
        If ``check`` says the system is not collocated.
    """
    if method not in ("auto", "symbolic", "numeric"):
        raise ValueError(f"method must be 'auto', 'symbolic' or 'numeric', got {method!r}")
    if check.system != system.name or check.n != system.n or check.m != system.m:
        raise ValueError(f"check result is for {check.system!r} (n={check.n}, m={check.m}), not {system.name!r}")
    if not check.collocated:
        raise NotCollocatedError(
            f"{system.name} is not collocated: columns {[c + 1 for c in check.failing_columns]} of A violate eq. (4)"
            if check.failing_columns
            else f"{system.name} is not collocated: {'; '.join(check.reasons)}"
        )
    sym = system.symbolic
    if method == "symbolic" and sym is None:
        raise ValueError(f"system {system.name!r} has no symbolic model; use method='auto' or 'numeric'")
    t_start = time.perf_counter()
    timings: list[tuple[str, float]] = []
    notes: list[str] = []
    n, m = system.n, system.m
    actuation = check.actuation

    # Which columns become y, and which of them enter θ.
    if m > n:
        y_cols = tuple(check.selected_columns) + tuple(c for c in check.integrable_columns if c not in check.selected_columns)
        n_a = n
    else:
        y_cols = tuple(range(m))
        n_a = m
    theta_cols = y_cols[:n_a]
    rows, unact = tuple(check.actuated_rows), tuple(check.unactuated_rows)

    # θ_u.
    if n_a == n:
        if theta_u is not None and len(theta_u) > 0:
            raise ValueError(f"{system.name} is {actuation}actuated: θ = g has no θ_u part")
        theta_u_source = "none"
    else:
        theta_u_source = "user" if theta_u is not None else "complementary"
        if theta_u is not None and len(theta_u) != n - n_a:
            raise ValueError(f"θ_u needs {n - n_a} expressions, got {len(theta_u)}")

    q_syms: tuple[sp.Symbol, ...] = tuple(sym.q) if sym is not None else tuple(sp.Symbol(c) for c in system.coordinates)
    params: Mapping[sp.Symbol, float] = dict(sym.parameters) if sym is not None else {}
    pvals = {s: sp.Float(float(v)) for s, v in params.items()}
    if theta_u_source == "user":
        allowed = set(q_syms) | set(params)
        for e in theta_u:  # type: ignore[union-attr]
            extra = _as_expr(e).free_symbols - allowed
            if extra:
                raise ValueError(f"θ_u expression {e} uses unknown symbols {sorted(map(str, extra))}")
        theta_u_exprs: tuple[sp.Expr, ...] | None = tuple(_as_expr(e) for e in theta_u)  # type: ignore[union-attr]
    elif theta_u_source == "complementary":
        theta_u_exprs = tuple(q_syms[k] for k in unact)
    else:
        theta_u_exprs = None

    # ---------------------------------------------------------------- g
    t0 = time.perf_counter()
    y_exprs: tuple[sp.Expr, ...] | None = None
    if method == "auto" and system.actuation_coordinates is not None and sym is None:
        chosen = "model"
    elif method == "numeric" or sym is None:
        chosen = "quadrature"
    else:
        q_star = [_exact(x) for x in system.reference]
        call = call_within_budget(
            _integrate_columns, (sym.A, y_cols, sym.q, q_star), symbolic_timeout,
            "symbolic integration of A (synthesize.symbolic_timeout)",
        )
        if call.status == "ok":
            y_exprs = tuple(call.value)
            chosen = "symbolic"
        else:
            chosen = "quadrature"
            # No seconds here: notes are stored, and must not depend on the machine's speed.
            why = "not attempted (budget 0 s)" if call.status == "timeout" else f"failed ({call.value})"
            notes.append(f"symbolic integration {why}; using Gauss-Legendre quadrature")
    timings.append(("integrate", time.perf_counter() - t0))

    t0 = time.perf_counter()
    jacobian_exact: bool | None = None
    if chosen == "symbolic":
        assert sym is not None and y_exprs is not None
        diffs = [sp.diff(y_exprs[c], sym.q[k]) - sym.A[k, y_cols[c]] for c in range(len(y_cols)) for k in range(n)]
        status, _, _ = decide_zero_batch(diffs, sym.q, params, system.domain, timeout=symbolic_timeout, seed=seed,
                                         what="proving J_g = Aᵀ (synthesize.symbolic_timeout)")
        jacobian_exact = all(s == "zero" for s in status)
        if not jacobian_exact:
            bad = [s for s in status if s != "zero"]
            notes.append(f"J_g - A^T not proven zero for {len(bad)} entries ({sorted(set(bad))})")
        # Tidy the (expanded) closed form by pulling out common factors: cheap, unlike simplify,
        # which costs ~0.6 s on Ex. 5 for a cosmetic gain.
        y_exprs = tuple(sp.factor_terms(e) for e in y_exprs)
        Jg_sym = sp.Matrix(y_exprs).jacobian(sym.q)
        y_fn = lambdify_vector(y_exprs, sym.q, pvals)
        y_jac_fn = lambdify_matrix(Jg_sym, sym.q, pvals)
    else:
        if chosen == "model":
            model_y = system.actuation_coordinates
            assert model_y is not None
            idx = list(y_cols)

            def y_fn(q: Array) -> Array:
                return np.asarray(model_y(q), dtype=float).reshape(-1)[idx]
        else:
            y_fn = quadrature_coordinates(system, y_cols, quadrature_nodes)
        cols_list = list(y_cols)

        def y_jac_fn(q: Array) -> Array:  # J_g = Aᵀ by eq. (3) (verified by FD below)
            return _A(system, q)[:, cols_list].T
    timings.append(("verify_exact", time.perf_counter() - t0))

    # ---------------------------------------------------------------- θ_u and h
    if theta_u_exprs is not None:
        if theta_u_source == "complementary":
            unact_list = list(unact)
            eye = np.eye(n)[unact_list]

            def theta_u_fn(q: Array) -> Array:
                return np.asarray(q, dtype=float)[unact_list]

            def theta_u_jac_fn(q: Array) -> Array:
                return eye
        else:
            theta_u_fn = lambdify_vector(theta_u_exprs, q_syms, pvals)
            theta_u_jac_fn = lambdify_matrix(sp.Matrix(theta_u_exprs).jacobian(q_syms), q_syms, pvals)
    else:
        theta_u_fn = theta_u_jac_fn = None  # type: ignore[assignment]
    scale = domain_scale(system.domain)
    coords = Coordinates(
        n=n, n_y=len(y_cols), n_a=n_a, reference=np.asarray(system.reference, float).copy(), scale=scale,
        y_fn=y_fn, y_jac_fn=y_jac_fn, theta_u_fn=theta_u_fn, theta_u_jac_fn=theta_u_jac_fn,
    )

    # ---------------------------------------------------------------- exact θ-level checks
    t0 = time.perf_counter()
    theta_exprs = det_J_h = A_o_theta = None
    det_zeros = None
    power_exact: bool | None = None
    if y_exprs is not None:
        assert sym is not None
        theta_exprs = tuple(y_exprs[:n_a]) + (tuple(theta_u_exprs) if theta_u_exprs is not None else ())
        J_h = sp.Matrix(theta_exprs).jacobian(sym.q)
        target = sym.A[:, list(theta_cols)]  # J_hᵀ (I; 0) must equal A (resp. A_a)
        lhs = J_h.T[:, :n_a]
        diffs = [lhs[k, c] - target[k, c] for k in range(n) for c in range(n_a)]
        status, _, _ = decide_zero_batch(diffs, sym.q, params, system.domain, timeout=symbolic_timeout,
                                         seed=seed + 1, what="proving J_hᵀ (I; 0) = A (synthesize.symbolic_timeout)")
        power_exact = all(s == "zero" for s in status)
        # det J_h: by blocks for the complementary θ_u (unit rows), directly otherwise.
        if theta_u_source == "complementary":
            perm = list(rows) + list(unact)
            det_args = (sp.Matrix(sym.A[list(rows), list(theta_cols)]), Permutation(perm).signature())
        else:
            det_args = (J_h, 1)
        det_ops = sum(sp.count_ops(e) for e in det_args[0])
        if det_max_ops is not None and det_ops > det_max_ops:
            notes.append(f"det J_h not attempted: its matrix has {det_ops} operations (limit {det_max_ops}); "
                         "J_h is verified nonsingular numerically at the samples")
        else:
            ds = call_within_budget(_simplify_det, det_args, symbolic_timeout, "det J_h (synthesize.symbolic_timeout)")
            if ds.status == "ok":
                det_J_h = ds.value
                dz = call_within_budget(_solve_det, (det_J_h, sym.q), symbolic_timeout,
                                        "solving det J_h = 0 (synthesize.symbolic_timeout)")
                if dz.status == "ok":
                    det_zeros, skipped = dz.value
                    if skipped:
                        notes.append(f"det J_h = 0 not solved for {skipped} factor(s) that are not polynomial "
                                     f"in a single function of q (degree ≤ {SOLVE_MAX_DEGREE})")
                else:
                    notes.append(f"det J_h = 0 not solved ({dz.status}: {dz.value})")
            else:
                notes.append(f"det J_h not computed ({ds.status}: {ds.value}); "
                             "J_h is verified nonsingular numerically at the samples")
        if m > n and check.other_columns:
            A_a = sym.A[:, list(check.selected_columns)]
            A_o = sym.A[:, list(check.other_columns)]
            raw = A_a.LUsolve(A_o)
            if max(sp.count_ops(e) for e in raw) <= SIMPLIFY_MAX_OPS:
                ao = call_within_budget(_simplify_list, (list(raw),), symbolic_timeout,
                                        "simplifying A_o^θ (synthesize.symbolic_timeout)")
            else:
                ao = TimedCall("not attempted", None, 0.0)
            A_o_theta = sp.Matrix(raw.rows, raw.cols, ao.value) if ao.status == "ok" else raw
    timings.append(("exact_theta", time.perf_counter() - t0))

    # ---------------------------------------------------------------- numeric verification
    t0 = time.perf_counter()
    Q = sample_box(system.domain, samples, seed=seed, method="lhs")
    step = default_fd_step(scale)
    jac_res = jac_ratio = an_res = pow_res = 0.0
    min_det, max_cond = np.inf, 0.0
    perm_cols = list(theta_cols) + [c for c in range(m) if c not in theta_cols]
    nonfinite = False  # a NaN must fail the verification: max(0.0, nan) would silently keep 0.0
    for q in Q:
        A = _A(system, q)
        Amax = max(float(np.max(np.abs(A))), np.finfo(float).tiny)
        with np.errstate(all="ignore"):
            Jfd, err = fd_jacobian_with_error(y_fn, q, step)
            Jh = coords._Jh1(q)
        if not (np.all(np.isfinite(A)) and np.all(np.isfinite(Jfd)) and np.all(np.isfinite(err))
                and np.all(np.isfinite(Jh)) and np.all(np.isfinite(np.asarray(y_jac_fn(q), dtype=float)))):
            nonfinite = True
            continue
        At = A[:, list(y_cols)].T
        R = np.abs(Jfd - At)
        tol = FD_SAFETY * err + 64.0 * np.finfo(float).eps * Amax
        jac_res = max(jac_res, float(R.max()) / Amax)
        jac_ratio = max(jac_ratio, float(np.max(R / tol)))
        an_res = max(an_res, float(np.max(np.abs(np.asarray(y_jac_fn(q)) - At))) / Amax)
        min_det = min(min_det, abs(float(np.linalg.det(Jh))))
        Jh_s = Jh * scale[None, :]
        rn = np.linalg.norm(Jh_s, axis=1)
        Jh_s = Jh_s / np.where(rn > 0, rn, 1.0)[:, None]
        sv = np.linalg.svd(Jh_s, compute_uv=False)
        max_cond = max(max_cond, float(sv[0] / sv[-1]) if sv[-1] > 0 else np.inf)
        try:
            T = np.linalg.solve(Jh.T, A[:, perm_cols])  # J_h^{-T} A, eq. (30)
        except np.linalg.LinAlgError:
            pow_res = np.inf
            continue
        target = np.zeros((n, m))
        target[:n_a, :n_a] = np.eye(n_a)
        if m > n:  # (I A_{o,θ}) with A_{o,θ} = A_a⁻¹ A_o computed independently, eq. (8)
            target[:, n:] = np.linalg.solve(A[:, list(theta_cols)], A[:, perm_cols[n:]])
        pow_res = max(pow_res, float(np.max(np.abs(T - target))) / max(1.0, float(np.max(np.abs(target)))))
    g_ref = np.asarray(y_fn(system.reference), dtype=float)
    model_y_deviation = None
    if chosen != "model" and system.actuation_coordinates is not None and len(Q):
        # The model's own y may differ from g by a constant only (Remark after eq. (4)).
        own = np.asarray(system.actuation_coordinates(system.reference), dtype=float).reshape(-1)[list(y_cols)]
        dev = [np.asarray(system.actuation_coordinates(q), dtype=float).reshape(-1)[list(y_cols)] - own
               - (np.asarray(y_fn(q), dtype=float) - g_ref) for q in Q]
        model_y_deviation = float(np.max(np.abs(dev))) / max(1.0, float(np.max(np.abs(g_ref))), float(np.max(np.abs(own))))
        agree = "agrees with" if model_y_deviation <= 1e-9 else "DISAGREES with"
        notes.append(f"the model's own y {agree} g up to a constant (max deviation {model_y_deviation:.2e})")
    timings.append(("verify_numeric", time.perf_counter() - t0))

    verified = bool(
        # J_h's nonsingularity and J_h^{-T} A = (I; 0) are only ever checked at the samples:
        # without samples nothing about h was verified, whatever the exact checks say.
        samples > 0
        and not nonfinite
        and jac_ratio <= 1.0
        and pow_res <= 1e-8
        and np.isfinite(max_cond)
        and jacobian_exact is not False
        and power_exact is not False
        and (model_y_deviation is None or model_y_deviation <= 1e-9)
    )
    if not np.isfinite(max_cond) or min_det == 0.0:
        notes.append("J_h is singular at some verification sample")
    if nonfinite:
        notes.append("g, θ_u or their Jacobians are not finite at some verification sample")
    if chosen != "model" and np.max(np.abs(g_ref), initial=0.0) > 1e-12 * max(1.0, float(np.max(np.abs(g_ref)))):
        notes.append(f"g(q*) = {g_ref.tolist()} is not 0")

    return Synthesis(
        system=system.name,
        method=chosen,
        actuation=actuation,
        coordinates=tuple(system.coordinates),
        y_columns=tuple(y_cols),
        theta_columns=tuple(theta_cols),
        actuated_rows=rows,
        unactuated_rows=unact,
        theta_u_source=theta_u_source,
        q_symbols=q_syms,
        parameters=params,
        y_expressions=y_exprs,
        theta_expressions=theta_exprs,
        theta_u_expressions=theta_u_exprs,
        det_J_h=det_J_h,
        det_J_h_zeros=det_zeros,
        A_o_theta=A_o_theta,
        jacobian_exact=jacobian_exact,
        power_invariance_exact=power_exact,
        samples=Q,
        jacobian_residual=jac_res,
        jacobian_ratio=jac_ratio,
        analytic_jacobian_residual=an_res,
        power_invariance_residual=pow_res,
        min_abs_det=float(min_det),
        max_condition=float(max_cond),
        g_at_reference=g_ref,
        verified=verified,
        notes=tuple(notes),
        seconds=time.perf_counter() - t_start,
        timings=tuple(timings),
        coords=coords,
    )


__all__ = [
    "CoordinateInverseError",
    "Coordinates",
    "NotCollocatedError",
    "PrintedFormCheck",
    "Synthesis",
    "compare_printed",
    "quadrature_coordinates",
    "staircase_integral",
    "synthesize",
]

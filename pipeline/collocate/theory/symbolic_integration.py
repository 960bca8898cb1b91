"""Closed-form actuation coordinates: g_i(q) with ∂g_i/∂q = A_iᵀ and g_i(q*) = 0 (eq. (3)).

Exact line integral of the 1-form A_iᵀ dq from q* along the coordinate-axis (staircase) path,
g_i(q) = Σ_k ∫_{q*_k}^{q_k} r_ik(t) dt with r_ik = A_ki − ∂/∂q_k (terms so far) and the coordinates
before k set to q* (exact, because r_ik does not depend on them when eq. (4) holds). Every piece is a
one-dimensional antiderivative, which sympy finds quickly. The radial homotopy path
∫₀¹ A(q* + s(q − q*))ᵀ (q − q*) ds gives the same g (path independence) but sympy handles it badly
(removable singularities such as (sin q₂ − sin q₂*)/(q₂ − q₂*), Piecewise results, unevaluated integrals;
timings in ``benchmarks/bench_pipeline.py``). The quadrature source of
:mod:`collocate.theory.coordinate_maps` does use the radial formula, so the symbolic/numeric agreement
tests are also a path-independence check. :func:`integrate_columns` runs in a worker under the
synthesis' time budget.
"""

from __future__ import annotations

from typing import Sequence

import numpy as np

from collocate.core.deferred import deferred

sp = deferred("sympy")  # imported on first use: a soft (GVS) model never needs it (start-up)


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


def integrate_columns(A: sp.Matrix, cols: Sequence[int], q: Sequence[sp.Symbol], q_star: Sequence[sp.Expr]) -> list[sp.Expr]:
    """g_c(q) of :func:`staircase_integral` for each column c in ``cols`` of the (n, m) matrix A (worker)."""
    return [staircase_integral([A[k, i] for k in range(A.rows)], q, q_star) for i in cols]


def exact_number(x: float) -> sp.Expr:
    """Exact image of a float: a simple multiple of π or surd when it reproduces x to rounding
    (π/6 from 0.5235987755982988 keeps closed forms readable), else the exact rational."""
    x = float(x)
    tol = 4.0 * np.finfo(float).eps * max(1.0, abs(x))
    guess = sp.nsimplify(x, [sp.pi], tolerance=tol)
    if guess.is_number and sp.count_ops(guess) <= 4 and abs(float(guess) - x) <= tol:
        return guess
    return sp.nsimplify(x, rational=True)


__all__ = ["exact_number", "integrate_columns", "staircase_integral"]

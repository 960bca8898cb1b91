"""Verification of a synthesis: exact checks in closed form, det J_h, and numeric checks at samples.

* exact (sympy, under the time budget): J_g = Aᵀ (eq. (3)) and the power invariance J_hᵀ (I; 0) = A
  (resp. J_hᵀ = A_a when overactuated), which needs no inverse;
* det J_h in closed form and where it vanishes (a report item: J_h is verified nonsingular numerically
  either way);
* numeric, at Latin-hypercube samples: J_g against Aᵀ by finite differences, J_h^{-T} A = (I; 0) (resp.
  (I A_{o,θ}) of eq. (8)), |det J_h| and the conditioning of J_h, and the model's own y against g up to
  a constant;
* a printed closed form of y against J_y = Aᵀ (:func:`compare_printed`).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable, Sequence

import numpy as np

from collocate.core.deferred import deferred
from collocate.core.stored import stored
from collocate.core.parallel import call_within_budget
from collocate.core.numeric import default_fd_step, fd_jacobian_with_error, sample_box
from collocate.core.system import SymbolicModel, System
from collocate.theory.coordinate_maps import Coordinates
from collocate.theory.potential import actuation_matrix
from collocate.theory.fd_symmetry import FD_SAFETY
from collocate.theory.zero_decision import decide_zero_batch

sp = deferred("sympy")  # imported on first use: a soft (GVS) model never needs it (start-up)
_combinatorics = deferred("sympy.combinatorics")

Array = np.ndarray

#: det J_h is a report item (J_h is verified nonsingular numerically at the samples either way). Which
#: determinants are attempted is decided by size, never by time, so that reruns store the same thing:
#: det J_h is computed when the entries of the matrix have at most DET_MAX_OPS operations (sympy's
#: count_ops; Ex. 3: 12, Ex. 1: 30, Ex. 5 with the complementary θ_u: 127 and ≈ 1–3 s of simplify).
DET_MAX_OPS = 100
#: det J_h = 0 is solved factor by factor, for factors that depend on q through one atom only (a
#: coordinate, or one elementary function of a combination of coordinates) and are polynomials of
#: degree ≤ SOLVE_MAX_DEGREE in it: sympy.solve of anything else may run for minutes (Ex. 1's factor
#: l2 sin q2 − l3 sin q1 cos(q1 + q2 + q3) does).
SOLVE_MAX_DEGREE = 2
#: Largest J_h^{-T} A residual (relative) accepted at a sample.
POWER_INVARIANCE_TOL = 1e-8
#: Largest deviation (relative) of the model's own y from g − g(q*) + y(q*).
MODEL_Y_TOL = 1e-9


# --------------------------------------------------------------------------------------------------
# Exact checks
# --------------------------------------------------------------------------------------------------


def prove_jacobian(
    sym: SymbolicModel, y_expressions: Sequence[sp.Expr], y_columns: Sequence[int], domain: Array,
    timeout: float, seed: int,
) -> tuple[bool, str | None]:
    """J_g − Aᵀ ≡ 0 exactly (eq. (3)) for g = ``y_expressions`` of the columns ``y_columns``.

    Returns
    -------
    proven : bool
    note : str or None
        Which entries were not proven zero (None when proven).
    """
    n = len(sym.q)
    diffs = [sp.diff(y_expressions[c], sym.q[k]) - sym.A[k, y_columns[c]] for c in range(len(y_columns))
             for k in range(n)]
    status, _, _ = decide_zero_batch(diffs, sym.q, dict(sym.parameters), domain, timeout=timeout, seed=seed,
                                     what="proving J_g = Aᵀ (synthesize.symbolic_timeout)")
    bad = [s for s in status if s != "zero"]
    if not bad:
        return True, None
    return False, f"J_g - A^T not proven zero for {len(bad)} entries ({sorted(set(bad))})"


def prove_power_invariance(
    sym: SymbolicModel, J_h: sp.Matrix, theta_columns: Sequence[int], domain: Array, timeout: float, seed: int
) -> bool:
    """J_hᵀ (I; 0) − A_θ ≡ 0 exactly, A_θ the columns of A in θ (Thm. 2; A_a when overactuated)."""
    n_a = len(theta_columns)
    target = sym.A[:, list(theta_columns)]
    lhs = J_h.T[:, :n_a]
    diffs = [lhs[k, c] - target[k, c] for k in range(J_h.rows) for c in range(n_a)]
    status, _, _ = decide_zero_batch(diffs, sym.q, dict(sym.parameters), domain, timeout=timeout, seed=seed,
                                     what="proving J_hᵀ (I; 0) = A (synthesize.symbolic_timeout)")
    return all(s == "zero" for s in status)


# --------------------------------------------------------------------------------------------------
# det J_h (workers)
# --------------------------------------------------------------------------------------------------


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


def determinant(
    sym: SymbolicModel, J_h: sp.Matrix, block: tuple[Sequence[int], Sequence[int], Sequence[int]] | None,
    timeout: float, max_ops: int | None,
) -> tuple[sp.Expr | None, tuple[sp.Eq, ...] | None, list[str]]:
    """det J_h, simplified, and the solutions of det J_h = 0 (a report item; deterministic by size).

    Parameters
    ----------
    sym : SymbolicModel
    J_h : (n, n) sympy.Matrix
        Jacobian of the closed-form θ = h(q).
    block : (actuated rows, unactuated rows, θ columns) or None
        For the complementary θ_u (eq. (12)) det J_h = ± det A_a (rows × θ columns), the sign that of
        the permutation (rows, unactuated rows); None: the determinant of J_h itself.
    timeout : float
        Budget of each sympy step (s).
    max_ops : int or None
        det J_h is attempted only when the matrix has at most this many operations (None: always).

    Returns
    -------
    det : sympy.Expr or None
    zeros : tuple of sympy.Eq or None
    notes : list of str
    """
    if block is not None:
        rows, unact, cols = block
        args = (sp.Matrix(sym.A[list(rows), list(cols)]), _combinatorics.Permutation(list(rows) + list(unact)).signature())
    else:
        args = (J_h, 1)
    ops = sum(sp.count_ops(e) for e in args[0])
    if max_ops is not None and ops > max_ops:
        return None, None, [f"det J_h not attempted: its matrix has {ops} operations (limit {max_ops}); "
                            "J_h is verified nonsingular numerically at the samples"]
    ds = call_within_budget(_simplify_det, args, timeout, "det J_h (synthesize.symbolic_timeout)")
    if ds.status != "ok":
        return None, None, [f"det J_h not computed ({ds.status}: {ds.value}); "
                            "J_h is verified nonsingular numerically at the samples"]
    dz = call_within_budget(_solve_det, (ds.value, sym.q), timeout, "solving det J_h = 0 (synthesize.symbolic_timeout)")
    if dz.status != "ok":
        return ds.value, None, [f"det J_h = 0 not solved ({dz.status}: {dz.value})"]
    zeros, skipped = dz.value
    notes = [f"det J_h = 0 not solved for {skipped} factor(s) that are not polynomial "
             f"in a single function of q (degree ≤ {SOLVE_MAX_DEGREE})"] if skipped else []
    return ds.value, zeros, notes


# --------------------------------------------------------------------------------------------------
# Numeric checks
# --------------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class NumericVerification:
    """The checks of a synthesis at sampled configurations (see :class:`collocate.theory.coordinates.Synthesis`).

    Attributes
    ----------
    samples : (N, n) array
    jacobian_residual, jacobian_ratio, analytic_jacobian_residual, power_invariance_residual : float
    min_abs_det, max_condition : float
    nonfinite : bool
        g, θ_u, A or a Jacobian is not finite at some sample (which then fails the verification).
    """

    samples: Array = stored("(N, n) verification configurations (Latin hypercube of the domain)", "model units")
    jacobian_residual: float = stored("max over samples of |FD(J_g) − Aᵀ| / max|A| (eq. (3))")
    jacobian_ratio: float = stored("max over samples of |FD(J_g) − Aᵀ| / FD tolerance; ≤ 1 passes")
    analytic_jacobian_residual: float = stored("max over samples of |J_g − Aᵀ| / max|A| with the analytic J_g")
    power_invariance_residual: float = stored("max over samples of |J_h^{-T} A − (I; 0)| (eq. (30)), relative")
    min_abs_det: float = stored("smallest |det J_h| at the samples (raw units of J_h)")
    max_condition: float = stored("largest condition number of the domain-scaled J_h at the samples")
    nonfinite: bool = stored("g, θ_u, A or a Jacobian is not finite at some sample")

    @property
    def passed(self) -> bool:
        """Every numeric check passed. Without samples nothing about h was verified (J_h's
        nonsingularity and J_h^{-T} A = (I; 0) are only ever checked at samples)."""
        return bool(len(self.samples) > 0 and not self.nonfinite and self.jacobian_ratio <= 1.0
                    and self.power_invariance_residual <= POWER_INVARIANCE_TOL and np.isfinite(self.max_condition))


def _condition(Jh: Array, scale: Array) -> float:
    """2-norm condition number of diag(1/s_θ) J_h diag(s), s the domain widths, s_θ the row norms."""
    Jh_s = Jh * scale[None, :]
    rn = np.linalg.norm(Jh_s, axis=1)
    Jh_s = Jh_s / np.where(rn > 0, rn, 1.0)[:, None]
    sv = np.linalg.svd(Jh_s, compute_uv=False)
    return float(sv[0] / sv[-1]) if sv[-1] > 0 else np.inf


def _power_target(A: Array, theta_columns: Sequence[int], order: Sequence[int], n: int) -> Array:
    """(I; 0), or (I A_{o,θ}) with A_{o,θ} = A_a⁻¹ A_o computed independently (eq. (8)), columns in ``order``."""
    m = A.shape[1]
    n_a = len(theta_columns)
    target = np.zeros((n, m))
    target[:n_a, :n_a] = np.eye(n_a)
    if m > n:
        target[:, n:] = np.linalg.solve(A[:, list(theta_columns)], A[:, list(order)[n:]])
    return target


def verify_numerically(
    system: System, coords: Coordinates, y_columns: Sequence[int], theta_columns: Sequence[int], samples: int,
    seed: int,
) -> NumericVerification:
    """J_g = Aᵀ by finite differences, J_h^{-T} A = (I; 0) (eq. (30)), |det J_h| and cond J_h at samples."""
    n, m = system.n, system.m
    Q = sample_box(system.domain, samples, seed=seed, method="lhs")
    step = default_fd_step(coords.scale)
    jac_res = jac_ratio = an_res = pow_res = 0.0
    min_det, max_cond = np.inf, 0.0
    order = list(theta_columns) + [c for c in range(m) if c not in theta_columns]
    nonfinite = False  # a NaN must fail the verification: max(0.0, nan) would silently keep 0.0
    for q in Q:
        A = actuation_matrix(system, q)
        Amax = max(float(np.max(np.abs(A))), np.finfo(float).tiny)
        with np.errstate(all="ignore"):
            Jfd, err = fd_jacobian_with_error(coords.y_fn, q, step)
            Jh = coords.h_jacobian(q)
            Jg = np.asarray(coords.y_jac_fn(q), dtype=float)
        if not all(np.all(np.isfinite(x)) for x in (A, Jfd, err, Jh, Jg)):
            nonfinite = True
            continue
        At = A[:, list(y_columns)].T
        R = np.abs(Jfd - At)
        tol = FD_SAFETY * err + 64.0 * np.finfo(float).eps * Amax
        jac_res = max(jac_res, float(R.max()) / Amax)
        jac_ratio = max(jac_ratio, float(np.max(R / tol)))
        an_res = max(an_res, float(np.max(np.abs(Jg - At))) / Amax)
        min_det = min(min_det, abs(float(np.linalg.det(Jh))))
        max_cond = max(max_cond, _condition(Jh, coords.scale))
        try:
            T = np.linalg.solve(Jh.T, A[:, order])  # J_h^{-T} A, eq. (30)
        except np.linalg.LinAlgError:
            pow_res = np.inf
            continue
        target = _power_target(A, theta_columns, order, n)
        pow_res = max(pow_res, float(np.max(np.abs(T - target))) / max(1.0, float(np.max(np.abs(target)))))
    return NumericVerification(Q, jac_res, jac_ratio, an_res, pow_res, float(min_det), float(max_cond), nonfinite)


def model_y_deviation(system: System, y_fn: Callable[[Array], Array], y_columns: Sequence[int],
                      samples: Array) -> float | None:
    """max |y_model(q) − y_model(q*) − (g(q) − g(q*))| over the samples, relative to max(1, |g(q*)|, |y_model(q*)|).

    The model's own y may differ from g by a constant only (Remark after eq. (4)). None when the model
    has no y of its own or there are no samples.
    """
    own_y = system.actuation_coordinates
    if own_y is None or not len(samples):
        return None
    cols = list(y_columns)
    g_ref = np.asarray(y_fn(system.reference), dtype=float)
    own = np.asarray(own_y(system.reference), dtype=float).reshape(-1)[cols]
    dev = [np.asarray(own_y(q), dtype=float).reshape(-1)[cols] - own - (np.asarray(y_fn(q), dtype=float) - g_ref)
           for q in samples]
    return float(np.max(np.abs(dev))) / max(1.0, float(np.max(np.abs(g_ref))), float(np.max(np.abs(own))))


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



__all__ = [
    "DET_MAX_OPS",
    "NumericVerification",
    "PrintedFormCheck",
    "compare_printed",
    "determinant",
    "model_y_deviation",
    "prove_jacobian",
    "prove_power_invariance",
    "solvable_factor",
    "verify_numerically",
]

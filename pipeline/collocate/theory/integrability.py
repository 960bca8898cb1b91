"""Integrability check of the passive output (Sec. III of Pustina et al. 2024).

A system (1) is *collocated* when ẏ = Aᵀ(q) q̇ is integrable, eq. (3): every needed column A_i of the
actuation matrix is a gradient, which for C¹ columns is the symmetry condition eq. (4)

    ∂A_ji/∂q_k = ∂A_ki/∂q_j   for all j, k.

:func:`check_system` classifies the actuation (fully / over / underactuated), samples the rank of
A(q), decides eq. (4) column by column (symbolically with sympy under a time budget, numerically with
central finite differences otherwise) and chooses the partitions used by the synthesis: the n
independent integrable columns A_a of eq. (7) (Cor. 1) and the m independent rows A_a of eq. (9)
(Thm. 2).
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from typing import Mapping, Sequence

import numpy as np
import scipy.linalg
import sympy as sp

from collocate.core.numeric import (
    EPS,
    call_within_budget,
    default_fd_step,
    domain_scale,
    fd_jacobian_with_error,
    fd_step_floor,
    sample_box,
    validate_fd_step,
)
from collocate.core.system import ModelError, System

Array = np.ndarray

#: Relative threshold on σ_min/σ_max of the equilibrated A below which the rank is taken as deficient.
RANK_RTOL = 1e-8
#: Safety factor between the finite-difference error estimate and the symmetry tolerance.
FD_SAFETY = 10.0
#: Number of random points at which a symbolic residual is evaluated (50 digits) before any proof.
N_PROBES = 4
#: Precision (decimal digits) of the probe evaluations, and the relative size of a probe value
#: (w.r.t. the magnitude of the residual's terms) above which the residual is certainly nonzero.
PROBE_DIGITS = 50
PROBE_RTOL = 1e-30
#: Failing residuals of eq. (4) with at most this many operations in all are simplified for the report.
RESIDUAL_SIMPLIFY_MAX_OPS = 200
#: A finite-difference symmetry test that passes only because, at every sample, the tolerance of some
#: pair exceeds this fraction of the largest derivative |∂A_ji/∂q_k| of the column is undecided.
UNDECIDED_TOL_FRACTION = 0.1


# --------------------------------------------------------------------------------------------------
# Result types
# --------------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class FailingPair:
    """One violated symmetry condition of eq. (4) for column ``column``.

    Attributes
    ----------
    column : int
        Column index i of A (0-based).
    j, k : int
        Coordinate indices (0-based, j < k) with ∂A_ji/∂q_k ≠ ∂A_ki/∂q_j.
    coordinates : tuple of str
        Names of q_j and q_k.
    residual : sympy.Expr or None
        ∂A_ji/∂q_k − ∂A_ki/∂q_j (parameters symbolic) when decided symbolically, else None.
    value : float
        Largest |∂A_ji/∂q_k − ∂A_ki/∂q_j| found numerically (at the probe points or FD samples).
    """

    column: int
    j: int
    k: int
    coordinates: tuple[str, str]
    residual: sp.Expr | None
    value: float


@dataclass(frozen=True)
class NumericSymmetryTest:
    """Finite-difference test of eq. (4) for one column at sampled configurations.

    The Jacobian J = ∂A_i/∂q (n × n, J_jk = ∂A_ji/∂q_k) is computed by central differences with an
    elementwise error estimate e_jk (:func:`collocate.core.numeric.fd_jacobian_with_error`); the pair
    (j, k) is symmetric at a sample when |J_jk − J_kj| ≤ tol_jk = FD_SAFETY (e_jk + e_kj) + 64 ε max|J|.

    Attributes
    ----------
    samples : int
        Number N of configurations.
    step : (n,) array
        Finite-difference step per coordinate (units of q).
    max_asymmetry : float
        max over samples and pairs of |J_jk − J_kj| (units of A_i per unit q_j q_k).
    relative_asymmetry : float
        max over samples of max_jk |J_jk − J_kj| / max_jk |J_jk| (0 when J vanishes).
    tolerance : float
        Relative tolerance at the decisive pair and sample: tol_jk / max|J| there.
    worst_ratio : float
        max over samples and pairs of |J_jk − J_kj| / tol_jk; the column passes iff ≤ 1.
    worst_pair : tuple of int
        (j, k) where ``worst_ratio`` is attained (0-based).
    worst_point : (n,) array
        Sample where ``worst_ratio`` is attained.
    pair_ratio : (n, n) array
        max over samples of |J_jk − J_kj| / tol_jk (upper triangle; zeros elsewhere).
    pair_asymmetry : (n, n) array
        max over samples of |J_jk − J_kj| (upper triangle).
    symmetric : bool
        ``worst_ratio <= 1`` and the test was decisive.
    decisive : bool
        False when the differences cannot decide eq. (4) (then ``symmetric`` is False too): a
        difference or its error estimate is NaN/inf, every difference is exactly zero although the
        column varies between samples (the step does not resolve A), or the column passes only
        because the tolerance of some pair exceeds UNDECIDED_TOL_FRACTION × the largest derivative
        of the column at every sample (noise as large as the quantity tested).
    undecided_reason : str
        Why the test was not decisive ("" when it was).
    """

    samples: int
    step: Array
    max_asymmetry: float
    relative_asymmetry: float
    tolerance: float
    worst_ratio: float
    worst_pair: tuple[int, int]
    worst_point: Array
    pair_ratio: Array
    pair_asymmetry: Array
    symmetric: bool
    decisive: bool = True
    undecided_reason: str = ""


@dataclass(frozen=True)
class ColumnCheck:
    """Verdict of eq. (4) for one column A_i.

    Attributes
    ----------
    index : int
        Column i (0-based).
    integrable : bool
        Verdict.
    decided_by : {"symbolic", "numeric", "undecided"}
        Which test gave the verdict; "undecided" when sympy could not decide and the finite-difference
        test was not decisive (then ``integrable`` is False: never "yes" without a decision).
    symbolic_status : {"zero", "nonzero", "undecided", "timeout", "unavailable", "skipped"}
        Outcome of the symbolic test: all residuals proven zero; some residual nonzero; sympy could
        not prove the (numerically vanishing) residuals; the time budget ran out; no closed form
        (``system.symbolic`` is None); not attempted (``method="numeric"``).
    failing_pairs : tuple of FailingPair
        Every violated pair (empty when integrable).
    symbolic_seconds : float
        Wall time of the symbolic test of this column.
    numeric : NumericSymmetryTest or None
        The finite-difference test (always run when samples > 0: it decides when sympy cannot and
        confirms a symbolic verdict otherwise).
    """

    index: int
    integrable: bool
    decided_by: str
    symbolic_status: str
    failing_pairs: tuple[FailingPair, ...]
    symbolic_seconds: float
    numeric: NumericSymmetryTest | None


@dataclass(frozen=True)
class RankReport:
    """Rank of A(q) at the reference and at sampled configurations.

    Rank is decided on the equilibrated matrix Ã = diag(s) A diag(1/c), with s the domain widths and
    c_i the largest norm of column i of diag(s) A over reference and samples, so that coordinates and
    inputs of different units are comparable (fixed row and column scalings do not change the rank).
    The raw singular values of A are reported as well.

    Attributes
    ----------
    samples : (N, n) array
        Sampled configurations.
    sigma_min, sigma_max : (N,) arrays
        Smallest (the min(n, m)-th) and largest singular value of the raw A at each sample.
    scaled_ratio : (N,) array
        σ_min/σ_max of Ã at each sample.
    ranks : (N,) int array
        Numerical rank of Ã (singular values above ``rtol`` σ_max).
    rtol : float
        Relative threshold used.
    reference_rank : int
    reference_sigma_min, reference_sigma_max, reference_scaled_ratio : float
        Same quantities at q*.
    deficient : tuple of int
        Indices of samples where rank(Ã) < min(n, m).
    min_sigma_min : float
        Smallest raw σ_min over reference and samples.
    argmin_sigma_min : (n,) array
        Configuration where it is attained.
    min_scaled_ratio : float
        Smallest σ_min/σ_max of Ã over reference and samples.
    argmin_scaled_ratio : (n,) array
        Configuration where it is attained.
    """

    samples: Array
    sigma_min: Array
    sigma_max: Array
    scaled_ratio: Array
    ranks: Array
    rtol: float
    reference_rank: int
    reference_sigma_min: float
    reference_sigma_max: float
    reference_scaled_ratio: float
    deficient: tuple[int, ...]
    min_sigma_min: float
    argmin_sigma_min: Array
    min_scaled_ratio: float
    argmin_scaled_ratio: Array


@dataclass(frozen=True)
class CheckResult:
    """Outcome of :func:`check_system`.

    Attributes
    ----------
    system : str
        System name.
    coordinates : tuple of str
        Names of q.
    n, m : int
        Number of coordinates and of inputs.
    actuation : {"fully", "over", "under"}
        m = n, m > n, m < n.
    method : {"auto", "symbolic", "numeric"}
        Method requested.
    rank : RankReport
    columns : tuple of ColumnCheck
        One per column of A, in order.
    integrable_columns : tuple of int
        Columns satisfying eq. (4).
    selected_columns : tuple of int
        Columns forming A_a of eq. (7): all columns when m ≤ n; for m > n the n independent
        integrable columns chosen greedily (Cor. 1), possibly fewer when there are not enough.
    other_columns : tuple of int
        Remaining columns (A_o of eq. (7); empty when m ≤ n).
    actuated_rows : tuple of int
        Rows of A forming A_a of eq. (9) (Thm. 2), chosen by pivoted QR of the equilibrated Aᵀ at
        ``row_selection_point``; all rows when m ≥ n. Sorted increasingly.
    unactuated_rows : tuple of int
        The other rows (A_u of eq. (9)); their coordinates are the default θ_u of eq. (11).
    row_selection_point : (n,) array
        Where the rows were chosen: q*, or the best-conditioned sample when A(q*) is rank deficient.
    A_a_condition : float
        2-norm condition number of the square A_a (raw) at ``row_selection_point``.
    A_a_condition_scaled : float
        Same for the equilibrated A_a.
    A_a_condition_worst : float
        Largest condition number of the equilibrated A_a over the samples (inf when singular).
    full_rank_reference : bool
        rank A(q*) = min(n, m).
    collocated : bool
        Verdict: every needed column integrable (all columns when m ≤ n; n independent integrable
        columns when m > n).
    reasons : tuple of str
        Human-readable explanation of the verdict and of notable findings.
    seconds : float
        Total wall time.
    timings : tuple of (str, float)
        Wall time per phase ("rank", "numeric", "symbolic", "partition").
    """

    system: str
    coordinates: tuple[str, ...]
    n: int
    m: int
    actuation: str
    method: str
    rank: RankReport
    columns: tuple[ColumnCheck, ...]
    integrable_columns: tuple[int, ...]
    selected_columns: tuple[int, ...]
    other_columns: tuple[int, ...]
    actuated_rows: tuple[int, ...]
    unactuated_rows: tuple[int, ...]
    row_selection_point: Array
    A_a_condition: float
    A_a_condition_scaled: float
    A_a_condition_worst: float
    full_rank_reference: bool
    collocated: bool
    reasons: tuple[str, ...]
    seconds: float
    timings: tuple[tuple[str, float], ...]

    @property
    def failing_columns(self) -> tuple[int, ...]:
        """Columns not shown to satisfy eq. (4): violating or undecided."""
        return tuple(c.index for c in self.columns if not c.integrable)

    @property
    def undecided_columns(self) -> tuple[int, ...]:
        """Columns neither sympy nor finite differences could decide (counted as not integrable)."""
        return tuple(c.index for c in self.columns if c.decided_by == "undecided")


# --------------------------------------------------------------------------------------------------
# Symbolic zero test (shared with collocate.theory.coordinates)
# --------------------------------------------------------------------------------------------------


def rational_parameters(parameters: Mapping[sp.Symbol, float]) -> dict[sp.Symbol, sp.Expr]:
    """Exact rational images of numeric parameter values (for exact zero tests with values)."""
    return {s: sp.nsimplify(float(v), rational=True) for s, v in parameters.items()}


def probe_points(domain: Array, k: int, seed: int) -> Array:
    """k configurations (uniform in the domain) at which residuals are evaluated before proofs."""
    return sample_box(domain, k, seed=seed, method="uniform")


def probe_nonzero(
    expr: sp.Expr,
    q: Sequence[sp.Symbol],
    parameters: Mapping[sp.Symbol, float],
    points: Array,
) -> tuple[bool | None, float]:
    """Evaluate ``expr`` at ``points`` with 50-digit arithmetic: is it certainly nonzero?

    An identically vanishing expression evaluates to ≲ 10⁻⁴⁵ times the size of its terms; a value
    above PROBE_RTOL times that size proves the expression is not identically zero.

    Returns
    -------
    nonzero : bool or None
        True when some probe is clearly nonzero, False when all probes vanish, None when no probe
        could be evaluated (non-numeric result: undefined functions, poles at every probe).
    value : float
        Largest |expr| seen (0 when none).
    """
    terms = sp.Add.make_args(expr)
    base = {s: sp.Float(float(v), PROBE_DIGITS) for s, v in parameters.items()}
    conclusive = False
    largest = 0.0
    for p in points:
        subs = dict(base)
        subs.update({qi: sp.Float(float(x), PROBE_DIGITS) for qi, x in zip(q, p)})
        try:
            vals = [t.evalf(PROBE_DIGITS, subs=subs) for t in terms]
            # Sum at 50 digits: converting the terms to doubles first would leave 1e-17 residues.
            total = abs(complex(sp.Add(*vals).evalf(PROBE_DIGITS)))
            size = sum(abs(complex(v)) for v in vals)
        except (TypeError, ValueError, ZeroDivisionError):
            continue
        if not np.isfinite(size):
            continue
        conclusive = True
        largest = max(largest, total)
        if total > PROBE_RTOL * (1.0 + size):
            return True, largest
    return (False if conclusive else None), largest


def trig_polynomial_zero(expr: sp.Expr, q: Sequence[sp.Symbol]) -> bool | None:
    """Exact zero test for expressions rational in q and in sin/cos of (sums of) single coordinates.

    After ``expand_trig`` every trigonometric atom is sin(a) or cos(a) with arguments a that share
    no coordinate; replacing them by variables S_a, C_a turns the numerator into a polynomial P.
    The relations between sin a and cos a of independent arguments form the prime ideal generated by
    S_a² + C_a² − 1, and these generators are a Gröbner basis (pairwise coprime leading terms S_a²),
    so the expression vanishes identically iff P reduces to 0 modulo them. Milliseconds where
    ``trigsimp``/``simplify`` take seconds (products J_h^{-T} J_hᵀ of Ex. 5: 0.16 s against 3 s).

    Returns
    -------
    True when proven zero; False when P does not reduce to 0 (then the expression is nonzero unless
    the coefficients hide relations, e.g. sin(atan(a/b)) next to a/√(a²+b²): callers treat False as
    "not proven"); None when the method does not apply.
    """
    qset = set(q)
    e = sp.expand_trig(expr)
    atoms = [t for t in e.atoms(sp.sin, sp.cos) if t.args[0].free_symbols & qset]
    seen: set[sp.Symbol] = set()
    args = []
    for arg in {t.args[0] for t in atoms}:
        vars_ = arg.free_symbols & qset
        if vars_ & seen:  # e.g. sin(q/2) next to cos(q): dependent arguments
            return None
        seen |= vars_
        args.append(arg)
    S = {arg: sp.Dummy("S") for arg in args}
    C = {arg: sp.Dummy("C") for arg in args}
    e2 = e.xreplace({t: (S if isinstance(t, sp.sin) else C)[t.args[0]] for t in atoms})
    if any(f.free_symbols & qset for f in e2.atoms(sp.Function)):
        return None  # other transcendental functions of q
    try:
        num = sp.expand(sp.numer(sp.together(e2)))
        if num == 0:
            return True
        if not args:
            return False
        gens = [g for arg in args for g in (S[arg], C[arg])]
        others = sorted(num.free_symbols & qset, key=str)  # parameters stay in the coefficients
        _, rem = sp.reduced(num, [S[a] ** 2 + C[a] ** 2 - 1 for a in args], *gens, *others, order="lex")
    except (sp.polys.polyerrors.BasePolynomialError, NotImplementedError):
        return None
    return bool(sp.expand(rem) == 0)


def _prove_zero(expr: sp.Expr, rational_params: Mapping[sp.Symbol, sp.Expr], q: Sequence[sp.Symbol]) -> bool:
    """Try progressively stronger sympy simplifiers to show that ``expr`` is identically zero.

    Cheap rewritings first (expand, the trigonometric-polynomial reduction of
    :func:`trig_polynomial_zero`, trigonometric expansion, rational cancellation, trigsimp), the
    general ``simplify`` last; then the same with the parameters replaced by their exact values (a
    residual may vanish only for the model's parameter values). Runs inside a worker under a budget.
    """
    for candidate in (expr, expr.xreplace(dict(rational_params))):
        if candidate == 0:
            return True
        for step in (
            sp.expand,
            lambda e: 0 if trig_polynomial_zero(e, q) else e,
            lambda e: sp.expand(sp.expand_trig(e)),
            lambda e: sp.cancel(sp.together(e)),
            sp.trigsimp,
            sp.simplify,
        ):
            if step(candidate) == 0:
                return True
    return False


def _prove_zero_batch(
    exprs: list[sp.Expr], rational_params: Mapping[sp.Symbol, sp.Expr], q: Sequence[sp.Symbol]
) -> list[bool]:
    return [_prove_zero(e, rational_params, q) for e in exprs]


def _simplify_batch(exprs: list[sp.Expr]) -> list[sp.Expr]:
    return [sp.simplify(e) for e in exprs]


def decide_zero_batch(
    exprs: Sequence[sp.Expr],
    q: Sequence[sp.Symbol],
    parameters: Mapping[sp.Symbol, float],
    domain: Array,
    *,
    timeout: float,
    seed: int = 0,
    what: str = "proving residuals zero (check.symbolic_timeout)",
) -> tuple[list[str], list[float], float]:
    """Decide whether each expression is identically zero: cheap tests first, proofs under a budget.

    1. structural zero (sympy's automatic simplification already gave 0, or ``expand`` does, for
       small expressions);
    2. 50-digit evaluation at random points of the domain: a clearly nonzero value proves "nonzero";
    3. the numerically vanishing rest is proven zero by :func:`_prove_zero` in a worker process
       killed after ``timeout`` seconds.

    Parameters
    ----------
    exprs : sequence of sympy.Expr
        Expressions in q and the parameters.
    q : sequence of sympy.Symbol
        Coordinates.
    parameters : mapping of sympy.Symbol to float
        Parameter values (for the probes and the exact retry).
    domain : (n, 2) array
        Where probes are drawn.
    timeout : float
        Budget of the proof step, seconds. 0: no proof is attempted (status "timeout", deterministic);
        a positive budget that runs out raises :class:`collocate.core.numeric.BudgetExceeded`, since a
        verdict that depends on the machine's load must not be stored.
    seed : int
        Seed of the probe points.
    what : str
        The step and its budget setting, for the BudgetExceeded message.

    Returns
    -------
    status : list of {"zero", "nonzero", "undecided", "timeout"}
    values : list of float
        Largest |expr| at the probes.
    seconds : float
        Wall time of the proof step (0 when not needed).
    """
    status: list[str] = []
    values: list[float] = []
    pending: list[int] = []
    points = probe_points(domain, N_PROBES, seed)
    for idx, e in enumerate(exprs):
        if e == 0 or (sp.count_ops(e) < 200 and sp.expand(e) == 0):  # cheap, in-process
            status.append("zero")
            values.append(0.0)
            continue
        nonzero, value = probe_nonzero(e, q, parameters, points)
        values.append(value)
        if nonzero:
            status.append("nonzero")
        else:
            status.append("undecided")
            pending.append(idx)
    seconds = 0.0
    if pending:
        call = call_within_budget(
            _prove_zero_batch, ([exprs[i] for i in pending], rational_parameters(parameters), tuple(q)), timeout, what
        )
        seconds = call.seconds
        if call.status == "ok":
            for i, proven in zip(pending, call.value):
                status[i] = "zero" if proven else "undecided"
        elif call.status == "timeout":
            for i in pending:
                status[i] = "timeout"
    return status, values, seconds


# --------------------------------------------------------------------------------------------------
# Numeric pieces
# --------------------------------------------------------------------------------------------------


def _A(system: System, q: Array) -> Array:
    A = np.asarray(system.actuation_matrix(np.asarray(q, dtype=float)), dtype=float)
    return A.reshape(system.n, system.m)


def equilibrate(A: Array, scale: Array, col_scale: Array) -> Array:
    """Ã = diag(scale) A diag(1/col_scale); rank(Ã) = rank(A).

    The column scales are fixed (not per configuration), so a column that vanishes at some q still
    shows up as small there.
    """
    return (scale[:, None] * A) / col_scale[None, :]


def column_scale(system: System, points: Array) -> Array:
    """Largest norm of each column of diag(s) A over ``points`` (1 for columns vanishing everywhere)."""
    scale = domain_scale(system.domain)
    norms = np.max([np.linalg.norm(scale[:, None] * _A(system, q), axis=0) for q in points], axis=0)
    return np.where(norms > 0.0, norms, 1.0)


def _ratio(M: Array) -> tuple[float, float, float]:
    """(σ_min, σ_max, σ_min/σ_max) with σ_min the min(rows, cols)-th singular value."""
    s = np.linalg.svd(M, compute_uv=False)
    smax = float(s[0]) if s.size else 0.0
    smin = float(s[-1]) if s.size else 0.0
    return smin, smax, (smin / smax if smax > 0.0 else 0.0)


def rank_report(system: System, samples: Array, rtol: float = RANK_RTOL) -> RankReport:
    """Rank and singular values of A at q* and at ``samples`` (see :class:`RankReport`)."""
    scale = domain_scale(system.domain)
    r = min(system.n, system.m)
    all_q = np.vstack([np.asarray(system.reference, float)[None, :], samples])
    cs = column_scale(system, all_q)

    def one(q: Array) -> tuple[float, float, float, int]:
        A = _A(system, q)
        if not np.all(np.isfinite(A)):
            # An SVD of NaN/inf fails obscurely ("SVD did not converge"); the model is at fault.
            raise ModelError(
                f"{system.name}: actuation matrix A(q) is not finite at q = {np.asarray(q).tolist()} "
                "(in the domain or at the reference): fix actuation_matrix or narrow the domain"
            )
        smin, smax, _ = _ratio(A)
        s_eq = np.linalg.svd(equilibrate(A, scale, cs), compute_uv=False)
        ratio = float(s_eq[-1] / s_eq[0]) if s_eq[0] > 0.0 else 0.0
        rank = int(np.sum(s_eq > rtol * s_eq[0])) if s_eq[0] > 0.0 else 0
        return smin, smax, ratio, rank

    rows = [one(q) for q in samples]
    ref = one(system.reference)
    smin = np.array([x[0] for x in rows])
    smax = np.array([x[1] for x in rows])
    ratio = np.array([x[2] for x in rows])
    ranks = np.array([x[3] for x in rows], dtype=int)
    all_smin = np.concatenate([[ref[0]], smin])
    all_ratio = np.concatenate([[ref[2]], ratio])
    return RankReport(
        samples=samples,
        sigma_min=smin,
        sigma_max=smax,
        scaled_ratio=ratio,
        ranks=ranks,
        rtol=rtol,
        reference_rank=ref[3],
        reference_sigma_min=ref[0],
        reference_sigma_max=ref[1],
        reference_scaled_ratio=ref[2],
        deficient=tuple(int(i) for i in np.flatnonzero(ranks < r)),
        min_sigma_min=float(all_smin.min()),
        argmin_sigma_min=all_q[int(np.argmin(all_smin))].copy(),
        min_scaled_ratio=float(all_ratio.min()),
        argmin_scaled_ratio=all_q[int(np.argmin(all_ratio))].copy(),
    )


def actuation_jacobians(system: System, samples: Array, fd_step: Array | float | None = None) -> tuple[Array, Array, Array]:
    """Central-difference ∂A/∂q and its error estimate at each sample.

    Returns
    -------
    J : (N, n, m, n) array
        J[s, j, i, k] = ∂A_ji/∂q_k at sample s.
    err : (N, n, m, n) array
        Error estimate of J (:func:`collocate.core.numeric.fd_jacobian_with_error`).
    step : (n,) array
        Step used: ``fd_step`` (positive, finite; ValueError otherwise) or ε^{1/3} × domain width,
        raised to :func:`collocate.core.numeric.fd_step_floor` of the largest sampled |q_k|.
    """
    scale = domain_scale(system.domain)
    if fd_step is None:
        step = default_fd_step(scale)
    else:
        step = validate_fd_step(fd_step, system.n)
    # One step for every sample, raised to the floor at the largest |q_k| sampled: a step that q ± h
    # cannot resolve makes every difference zero, which would read as "symmetric" (issue 7, item 1).
    magnitude = np.max(np.abs(samples), axis=0) if len(samples) else np.zeros(system.n)
    step = np.maximum(step, fd_step_floor(magnitude, scale))
    Js, errs = [], []
    for q in samples:
        J, err = fd_jacobian_with_error(lambda x: _A(system, x), q, step)
        # Round-off of an entry computed by quadrature (soft models) scales with the largest entries
        # of its column, not with the entry itself: a near-zero entry still carries their noise.
        colmax = np.max(np.abs(_A(system, q)), axis=0)  # (m,)
        err = err + 8.0 * EPS * colmax[None, :, None] / step[None, None, :]
        Js.append(J)
        errs.append(err)
    shape = (0, system.n, system.m, system.n)
    J_all = np.stack(Js) if Js else np.zeros(shape)
    err_all = np.stack(errs) if errs else np.zeros(shape)
    return J_all, err_all, step


def symmetry_test(
    J: Array,
    err: Array,
    samples: Array,
    step: Array,
    safety: float = FD_SAFETY,
    values: Array | None = None,
) -> NumericSymmetryTest:
    """Eq. (4) from finite differences for one column.

    Parameters
    ----------
    J, err : (N, n, n) arrays
        J[s, j, k] = ∂A_ji/∂q_k at sample s and its error estimate.
    samples : (N, n) array
    step : (n,) array
    safety : float
        Factor between error estimate and tolerance.
    values : (N, n) array, optional
        The column A_i at the samples. With it, differences that are all exactly zero although the
        column varies between samples make the test undecided (the step does not resolve A).
    """
    N, n, _ = J.shape
    finite = bool(np.all(np.isfinite(J)) and np.all(np.isfinite(err)))
    # Non-finite entries are replaced so that the statistics below stay defined; the test is then
    # undecided whatever they say.
    Jf = np.where(np.isfinite(J), J, 0.0)
    errf = np.where(np.isfinite(err), err, 0.0)
    R = np.abs(Jf - np.swapaxes(Jf, 1, 2))
    jmax = np.max(np.abs(Jf), axis=(1, 2)) if N else np.zeros(0)  # (N,)
    tol = safety * (errf + np.swapaxes(errf, 1, 2)) + 64.0 * EPS * jmax[:, None, None]
    with np.errstate(divide="ignore", invalid="ignore"):
        ratio = np.where(tol > 0.0, R / tol, np.where(R > 0.0, np.inf, 0.0))
    iu = np.triu_indices(n, 1)
    upper = np.zeros((n, n), dtype=bool)
    upper[iu] = True
    ratio = np.where(upper[None], ratio, 0.0)
    R_up = np.where(upper[None], R, 0.0)
    if N == 0 or n < 2:
        return NumericSymmetryTest(
            samples=N, step=step, max_asymmetry=0.0, relative_asymmetry=0.0, tolerance=0.0, worst_ratio=0.0,
            worst_pair=(0, 0), worst_point=np.asarray(samples[0] if N else np.zeros(n), float),
            pair_ratio=np.zeros((n, n)), pair_asymmetry=np.zeros((n, n)), symmetric=N > 0 or n < 2,
            decisive=N > 0 or n < 2, undecided_reason="" if N > 0 or n < 2 else "no samples",
        )
    s, j, k = np.unravel_index(int(np.argmax(ratio)), ratio.shape)
    with np.errstate(divide="ignore", invalid="ignore"):
        rel = np.where(jmax > 0.0, R_up.reshape(N, -1).max(axis=1) / jmax, 0.0)
    worst = float(ratio[s, j, k])
    reason = ""
    if not finite:
        bad = int(np.flatnonzero(~(np.isfinite(J) & np.isfinite(err)).reshape(N, -1).all(axis=1))[0])
        reason = f"A or its differences are not finite near q = {np.asarray(samples[bad]).tolist()}"
    elif values is not None and not np.any(J) and np.ptp(np.asarray(values, float), axis=0).max() > 0.0:
        reason = "every difference is exactly zero although A varies between samples (step too small for A)"
    elif worst <= 1.0:
        # Passing is only evidence when the tolerance could have caught an asymmetry of the size of
        # the column's derivatives: a pair whose tolerance exceeds it at every sample tested nothing.
        jscale = float(jmax.max())
        if jscale > 0.0:
            insensitive = np.all(tol >= UNDECIDED_TOL_FRACTION * jscale, axis=0) & upper  # (n, n)
            if np.any(insensitive):
                a, b = (int(v) for v in np.argwhere(insensitive)[0])
                reason = (f"the finite-difference tolerance of pair ({a}, {b}) exceeds "
                          f"{UNDECIDED_TOL_FRACTION:g} × the largest derivative {jscale:.3g} at every sample")
    decisive = not reason
    return NumericSymmetryTest(
        samples=N,
        step=step,
        max_asymmetry=float(R_up.max()),
        relative_asymmetry=float(rel.max()),
        tolerance=float(tol[s, j, k] / jmax[s]) if jmax[s] > 0.0 else float(tol[s, j, k]),
        worst_ratio=worst,
        worst_pair=(int(j), int(k)),
        worst_point=np.asarray(samples[s], float).copy(),
        pair_ratio=ratio.max(axis=0),
        pair_asymmetry=R_up.max(axis=0),
        symmetric=bool(decisive and worst <= 1.0),
        decisive=decisive,
        undecided_reason=reason,
    )


# --------------------------------------------------------------------------------------------------
# Partitions (Cor. 1 and Thm. 2)
# --------------------------------------------------------------------------------------------------


def select_independent_columns(
    system: System, candidates: Sequence[int], points: Array, rtol: float = RANK_RTOL
) -> tuple[int, ...]:
    """Greedy choice of n independent columns among ``candidates`` (Cor. 1, eq. (7)).

    At each step the candidate maximizing the worst (over ``points``) smallest singular value of the
    equilibrated chosen columns is added; ties go to the lower index. Stops early when no candidate
    keeps that value above ``rtol``.
    """
    scale = domain_scale(system.domain)
    cs = column_scale(system, points)
    mats = [equilibrate(_A(system, q), scale, cs) for q in points]
    chosen: list[int] = []
    while len(chosen) < system.n:
        best, best_score = None, -1.0
        for c in candidates:
            if c in chosen:
                continue
            score = min(_ratio(M[:, chosen + [c]])[0] for M in mats)
            if score > best_score * (1.0 + 1e-9) + 1e-15:
                best, best_score = c, score
        if best is None or best_score < rtol:
            break
        chosen.append(best)
    return tuple(chosen)


def select_actuated_rows(system: System, q: Array) -> tuple[int, ...]:
    """m independent rows of A (Thm. 2, eq. (9)) by QR with column pivoting of the equilibrated Aᵀ at q.

    Rows are scaled by the domain widths (so rows of coordinates in different units compare as
    energies per unit input) and columns to unit norm at q.
    """
    As = domain_scale(system.domain)[:, None] * _A(system, q)
    norms = np.linalg.norm(As, axis=0)
    At = (As / np.where(norms > 0.0, norms, 1.0)).T  # (m, n)
    _, _, piv = scipy.linalg.qr(At, pivoting=True, mode="economic")
    return tuple(sorted(int(p) for p in piv[: system.m]))


def _square_block(system: System, q: Array, rows: Sequence[int], cols: Sequence[int], col_scale: Array | None) -> Array:
    A = _A(system, q)
    if col_scale is not None:
        A = equilibrate(A, domain_scale(system.domain), col_scale)
    return A[np.ix_(list(rows), list(cols))]


def _cond(M: Array) -> float:
    s = np.linalg.svd(M, compute_uv=False)
    return float(s[0] / s[-1]) if s.size and s[-1] > 0.0 else float("inf")


# --------------------------------------------------------------------------------------------------
# The check
# --------------------------------------------------------------------------------------------------


def _symbolic_column(system: System, i: int, timeout: float, seed: int) -> tuple[str, list[FailingPair], float]:
    sym = system.symbolic
    assert sym is not None
    q = sym.q
    A = sym.A
    n = system.n
    t0 = time.perf_counter()
    pairs = [(j, k) for j in range(n) for k in range(j + 1, n)]
    residuals = [sp.diff(A[j, i], q[k]) - sp.diff(A[k, i], q[j]) for j, k in pairs]
    status, values, _ = decide_zero_batch(
        residuals, q, sym.parameters, system.domain, timeout=timeout, seed=seed + 7919 * (i + 1)
    )
    failing_idx = [p for p, st in enumerate(status) if st == "nonzero"]
    failing: list[FailingPair] = []
    if failing_idx:
        # Nicer residuals for the report, within what is left of the budget.
        raw = [residuals[p] for p in failing_idx]
        # Simplified by size, not by time left, so the stored residuals are the same on every run.
        nice = raw
        if timeout > 0.0 and sum(sp.count_ops(e) for e in raw) <= RESIDUAL_SIMPLIFY_MAX_OPS:
            call = call_within_budget(_simplify_batch, (raw,), timeout, "simplifying residuals (check.symbolic_timeout)")
            nice = call.value if call.status == "ok" else raw
        for p, expr in zip(failing_idx, nice):
            j, k = pairs[p]
            failing.append(FailingPair(i, j, k, (system.coordinates[j], system.coordinates[k]), expr, values[p]))
        verdict = "nonzero"
    elif all(st == "zero" for st in status):
        verdict = "zero"
    elif any(st == "timeout" for st in status):
        verdict = "timeout"
    else:
        verdict = "undecided"
    return verdict, failing, time.perf_counter() - t0


def check_system(
    system: System,
    method: str = "auto",
    samples: int = 64,
    seed: int = 0,
    symbolic_timeout: float = 5.0,
    fd_step: Array | float | None = None,
    rank_rtol: float = RANK_RTOL,
) -> CheckResult:
    """Integrability check of Sec. III (eqs. (3)–(4)) with the partitions of Cor. 1 and Thm. 2.

    Parameters
    ----------
    system : System
        The model; only ``actuation_matrix``, ``domain``, ``reference`` and (optionally)
        ``symbolic`` are used.
    method : {"auto", "symbolic", "numeric"}
        "auto": symbolic test where a closed form exists, finite differences where sympy cannot
        decide within ``symbolic_timeout`` or there is no closed form. "symbolic": the same, but a
        closed form is required (ValueError otherwise). "numeric": finite differences only.
    samples : int
        Number N of configurations (Latin hypercube in ``system.domain``) for rank and FD tests.
    seed : int
        Seed of the samples.
    symbolic_timeout : float
        Budget in seconds of the symbolic proof of each column.
    fd_step : (n,) array or float, optional
        Finite-difference step; default ε^{1/3} × domain width.
    rank_rtol : float
        Relative singular-value threshold of the rank decision.

    Returns
    -------
    CheckResult
    """
    if method not in ("auto", "symbolic", "numeric"):
        raise ValueError(f"method must be 'auto', 'symbolic' or 'numeric', got {method!r}")
    if method == "symbolic" and system.symbolic is None:
        raise ValueError(f"system {system.name!r} has no symbolic model; use method='auto' or 'numeric'")
    t_start = time.perf_counter()
    timings: list[tuple[str, float]] = []
    n, m = system.n, system.m
    actuation = "fully" if m == n else ("over" if m > n else "under")
    Q = sample_box(system.domain, samples, seed=seed, method="lhs")
    reasons: list[str] = []

    t0 = time.perf_counter()
    rank = rank_report(system, Q, rank_rtol)
    timings.append(("rank", time.perf_counter() - t0))
    r = min(n, m)
    full_rank_reference = rank.reference_rank == r
    if not full_rank_reference:
        reasons.append(f"A(q*) has rank {rank.reference_rank} < {r} at the reference")
    if rank.deficient:
        reasons.append(f"rank of A drops below {r} at {len(rank.deficient)} of {samples} samples")

    t0 = time.perf_counter()
    if samples > 0:
        J, err, step = actuation_jacobians(system, Q, fd_step)
        A_samples = np.stack([_A(system, q) for q in Q])  # (N, n, m), for the all-zero-difference test
        numeric_tests = [
            symmetry_test(J[:, :, i, :], err[:, :, i, :], Q, step, values=A_samples[:, :, i]) for i in range(m)
        ]
    else:
        numeric_tests = [None] * m
    timings.append(("numeric", time.perf_counter() - t0))

    t0 = time.perf_counter()
    columns: list[ColumnCheck] = []
    for i in range(m):
        nt = numeric_tests[i]
        if method == "numeric":
            sym_status, failing, sym_sec = "skipped", [], 0.0
        elif system.symbolic is None:
            sym_status, failing, sym_sec = "unavailable", [], 0.0
        else:
            sym_status, failing, sym_sec = _symbolic_column(system, i, symbolic_timeout, seed)
        if sym_status in ("zero", "nonzero"):
            integrable = sym_status == "zero"
            decided_by = "symbolic"
            if nt is not None and nt.symmetric != integrable:
                reasons.append(
                    f"column {i}: symbolic verdict ({sym_status} residual) and finite differences "
                    f"(worst ratio {nt.worst_ratio:.3g}) disagree; the symbolic verdict stands"
                )
        else:
            if nt is None:
                raise ValueError(
                    f"column {i} of {system.name!r} could not be decided symbolically ({sym_status}) "
                    "and samples=0 leaves no numeric test"
                )
            integrable = nt.symmetric
            decided_by = "numeric" if nt.decisive else "undecided"
            if not nt.decisive:
                reasons.append(f"column {i + 1}: undecided (sympy: {sym_status}; finite differences: "
                               f"{nt.undecided_reason}); not counted as integrable")
            elif not integrable:
                iu = zip(*np.nonzero(nt.pair_ratio > 1.0))
                failing = [
                    FailingPair(i, int(j), int(k), (system.coordinates[j], system.coordinates[k]), None,
                                float(nt.pair_asymmetry[j, k]))
                    for j, k in iu
                ]
        columns.append(ColumnCheck(i, bool(integrable), decided_by, sym_status, tuple(failing), sym_sec, nt))
    timings.append(("symbolic", time.perf_counter() - t0))

    t0 = time.perf_counter()
    integrable_cols = tuple(c.index for c in columns if c.integrable)
    failing_cols = [c.index for c in columns if not c.integrable]
    points = np.vstack([np.asarray(system.reference, float)[None, :], Q])
    if m > n:
        selected = select_independent_columns(system, integrable_cols, points, rank_rtol)
        others = tuple(c for c in range(m) if c not in selected)
        rows: tuple[int, ...] = tuple(range(n))
        collocated = len(selected) == n
        if collocated:
            reasons.append(f"overactuated: columns {[c + 1 for c in selected]} are integrable and independent (Cor. 1)")
        else:
            reasons.append(
                f"overactuated: only {len(selected)} independent integrable columns, {n} needed "
                f"(failing columns {[c + 1 for c in failing_cols]})"
            )
    else:
        selected = tuple(range(m))
        others = ()
        collocated = not failing_cols
        if collocated:
            reasons.append("every column of A satisfies eq. (4)")
        else:
            violating = [c.index + 1 for c in columns if not c.integrable and c.decided_by != "undecided"]
            undecided = [c.index + 1 for c in columns if c.decided_by == "undecided"]
            if violating:
                reasons.append(f"columns {violating} violate eq. (4)")
            if undecided:
                reasons.append(f"columns {undecided} could not be decided: not shown collocated")
        rows = tuple(range(n))
    if full_rank_reference or samples == 0:
        row_point = np.asarray(system.reference, float).copy()
    else:
        # A_a(q*) singular: choose the rows where A is best conditioned instead.
        row_point = Q[int(np.argmax(rank.scaled_ratio))].copy()
        reasons.append("rows and A_a conditioning evaluated at the best-conditioned sample instead of q*")
    if m < n:
        rows = select_actuated_rows(system, row_point)
    unact = tuple(k for k in range(n) if k not in rows)
    cols_a = selected if len(selected) == min(n, m) else tuple(range(min(n, m)))
    block_rows = rows if m <= n else tuple(range(n))
    cs = column_scale(system, points)
    A_a_cond = _cond(_square_block(system, row_point, block_rows, cols_a, None))
    A_a_cond_s = _cond(_square_block(system, row_point, block_rows, cols_a, cs))
    worst = max((_cond(_square_block(system, q, block_rows, cols_a, cs)) for q in Q), default=A_a_cond_s)
    timings.append(("partition", time.perf_counter() - t0))

    return CheckResult(
        system=system.name,
        coordinates=tuple(system.coordinates),
        n=n,
        m=m,
        actuation=actuation,
        method=method,
        rank=rank,
        columns=tuple(columns),
        integrable_columns=integrable_cols,
        selected_columns=tuple(selected),
        other_columns=tuple(others),
        actuated_rows=tuple(rows),
        unactuated_rows=unact,
        row_selection_point=row_point,
        A_a_condition=A_a_cond,
        A_a_condition_scaled=A_a_cond_s,
        A_a_condition_worst=float(worst),
        full_rank_reference=bool(full_rank_reference),
        collocated=bool(collocated),
        reasons=tuple(reasons),
        seconds=time.perf_counter() - t_start,
        timings=tuple(timings),
    )


__all__ = [
    "CheckResult",
    "ColumnCheck",
    "FailingPair",
    "NumericSymmetryTest",
    "RankReport",
    "check_system",
    "decide_zero_batch",
    "equilibrate",
    "probe_nonzero",
    "rank_report",
    "select_actuated_rows",
    "select_independent_columns",
    "symmetry_test",
    "trig_polynomial_zero",
]

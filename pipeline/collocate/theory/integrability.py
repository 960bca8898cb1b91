"""Integrability check of the passive output (Sec. III of Pustina et al. 2024), a pipeline of named steps.

A system (1) is *collocated* when ẏ = Aᵀ(q) q̇ is integrable, eq. (3): every needed column A_i of the
actuation matrix is a gradient, which for C¹ columns is the symmetry condition eq. (4)

    ∂A_ji/∂q_k = ∂A_ki/∂q_j   for all j, k.

:func:`check_system` classifies the actuation (fully / over / underactuated) and then

1. surveys the rank of A(q) at q* and at samples (:mod:`collocate.theory.rank`);
2. runs the finite-difference test of eq. (4) on every column (:mod:`collocate.theory.fd_symmetry`);
3. decides each column (:func:`decide_column`): symbolically with sympy under the time budget
   (:mod:`collocate.theory.zero_decision`), by the finite differences where sympy cannot;
4. selects the columns (:func:`select_columns`): all of them, or n independent integrable columns A_a
   of eq. (7) when overactuated (Cor. 1);
5. chooses the m independent rows A_a of eq. (9) (:func:`choose_rows`, Thm. 2) and reports the
   conditioning of the square A_a.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from typing import Sequence

import numpy as np

from collocate.core.deferred import deferred
from collocate.core.parallel import call_within_budget
from collocate.core.numeric import sample_box
from collocate.core.system import System
from collocate.theory.fd_symmetry import NumericSymmetryTest, actuation_jacobians, symmetry_test
from collocate.theory.potential import actuation_matrices
from collocate.theory.rank import (
    RANK_RTOL,
    RankReport,
    column_scale,
    condition_number,
    rank_report,
    select_actuated_rows,
    select_independent_columns,
    square_block,
)
from collocate.theory.zero_decision import decide_zero_batch

sp = deferred("sympy")  # imported on first use: a soft (GVS) model never needs it (start-up)

Array = np.ndarray
METHODS = ("auto", "symbolic", "numeric")

#: Failing residuals of eq. (4) with at most this many operations in all are simplified for the report.
RESIDUAL_SIMPLIFY_MAX_OPS = 200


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
# Steps
# --------------------------------------------------------------------------------------------------


def _simplify_batch(exprs: list[sp.Expr]) -> list[sp.Expr]:
    return [sp.simplify(e) for e in exprs]


def symbolic_column(system: System, i: int, timeout: float, seed: int) -> tuple[str, list[FailingPair], float]:
    """Eq. (4) for column i in closed form: every residual ∂A_ji/∂q_k − ∂A_ki/∂q_j decided under the budget.

    Returns
    -------
    status : {"zero", "nonzero", "timeout", "undecided"}
    failing : list of FailingPair
        The residuals shown nonzero (simplified for the report when small).
    seconds : float
    """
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
        # Nicer residuals for the report, simplified by size, not by time left, so that the stored
        # residuals are the same on every run.
        raw = [residuals[p] for p in failing_idx]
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


def numeric_tests(system: System, samples: Array, fd_step: Array | float | None) -> list[NumericSymmetryTest | None]:
    """The finite-difference test of eq. (4) for every column (None for all when there are no samples)."""
    if not len(samples):
        return [None] * system.m
    J, err, step = actuation_jacobians(system, samples, fd_step)
    A_samples = actuation_matrices(system, samples)  # (N, n, m), for the all-zero test
    return [symmetry_test(J[:, :, i, :], err[:, :, i, :], samples, step, values=A_samples[:, :, i])
            for i in range(system.m)]


def decide_column(system: System, i: int, nt: NumericSymmetryTest | None, method: str, timeout: float,
                  seed: int) -> tuple[ColumnCheck, list[str]]:
    """Verdict of eq. (4) for column i: sympy's when it decides, else the finite differences' (or undecided).

    Returns the column's verdict and the reasons worth reporting (a disagreement, an undecided column).
    """
    reasons: list[str] = []
    if method == "numeric":
        sym_status, failing, sym_sec = "skipped", [], 0.0
    elif system.symbolic is None:
        sym_status, failing, sym_sec = "unavailable", [], 0.0
    else:
        sym_status, failing, sym_sec = symbolic_column(system, i, timeout, seed)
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
            failing = [
                FailingPair(i, int(j), int(k), (system.coordinates[j], system.coordinates[k]), None,
                            float(nt.pair_asymmetry[j, k]))
                for j, k in zip(*np.nonzero(nt.pair_ratio > 1.0))
            ]
    return ColumnCheck(i, bool(integrable), decided_by, sym_status, tuple(failing), sym_sec, nt), reasons


def select_columns(system: System, columns: Sequence[ColumnCheck], points: Array,
                   rtol: float) -> tuple[tuple[int, ...], tuple[int, ...], bool, list[str]]:
    """The columns forming A_a of eq. (7): all (m ≤ n), or n independent integrable ones (m > n, Cor. 1).

    Returns
    -------
    selected, others : tuple of int
    collocated : bool
    reasons : list of str
    """
    n, m = system.n, system.m
    failing = [c.index for c in columns if not c.integrable]
    if m > n:
        selected = select_independent_columns(system, tuple(c.index for c in columns if c.integrable), points, rtol)
        others = tuple(c for c in range(m) if c not in selected)
        if len(selected) == n:
            return selected, others, True, [f"overactuated: columns {[c + 1 for c in selected]} are integrable "
                                            "and independent (Cor. 1)"]
        return selected, others, False, [f"overactuated: only {len(selected)} independent integrable columns, {n} "
                                         f"needed (failing columns {[c + 1 for c in failing]})"]
    if not failing:
        return tuple(range(m)), (), True, ["every column of A satisfies eq. (4)"]
    reasons = []
    violating = [c.index + 1 for c in columns if not c.integrable and c.decided_by != "undecided"]
    undecided = [c.index + 1 for c in columns if c.decided_by == "undecided"]
    if violating:
        reasons.append(f"columns {violating} violate eq. (4)")
    if undecided:
        reasons.append(f"columns {undecided} could not be decided: not shown collocated")
    return tuple(range(m)), (), False, reasons


@dataclass(frozen=True)
class RowChoice:
    """The rows A_a of eq. (9) and the conditioning of the square A_a (see :class:`CheckResult`)."""

    actuated_rows: tuple[int, ...]
    unactuated_rows: tuple[int, ...]
    row_selection_point: Array
    A_a_condition: float
    A_a_condition_scaled: float
    A_a_condition_worst: float


def choose_rows(system: System, rank: RankReport, samples: Array, selected: Sequence[int],
                reference_full_rank: bool) -> tuple[RowChoice, list[str]]:
    """m independent rows of A (Thm. 2, eq. (9); all rows when m ≥ n), at q* or, where A(q*) is rank
    deficient, at the best-conditioned sample; the condition numbers of A_a there and over the samples."""
    n, m = system.n, system.m
    reasons = []
    if reference_full_rank or not len(samples):
        row_point = np.asarray(system.reference, float).copy()
    else:
        row_point = samples[int(np.argmax(rank.scaled_ratio))].copy()
        reasons.append("rows and A_a conditioning evaluated at the best-conditioned sample instead of q*")
    rows = select_actuated_rows(system, row_point) if m < n else tuple(range(n))
    unact = tuple(k for k in range(n) if k not in rows)
    cols_a = tuple(selected) if len(selected) == min(n, m) else tuple(range(min(n, m)))
    block_rows = rows if m <= n else tuple(range(n))
    cs = column_scale(system, np.vstack([np.asarray(system.reference, float)[None, :], samples]))
    cond = condition_number(square_block(system, row_point, block_rows, cols_a, None))
    cond_s = condition_number(square_block(system, row_point, block_rows, cols_a, cs))
    worst = max((condition_number(square_block(system, q, block_rows, cols_a, cs)) for q in samples), default=cond_s)
    return RowChoice(tuple(rows), unact, row_point, cond, cond_s, float(worst)), reasons


def rank_reasons(rank: RankReport, r: int, samples: int) -> list[str]:
    """What the rank survey found worth reporting: A(q*) or sampled A(q) of rank below r = min(n, m)."""
    reasons = []
    if rank.reference_rank != r:
        reasons.append(f"A(q*) has rank {rank.reference_rank} < {r} at the reference")
    if rank.deficient:
        reasons.append(f"rank of A drops below {r} at {len(rank.deficient)} of {samples} samples")
    return reasons


# --------------------------------------------------------------------------------------------------
# The check
# --------------------------------------------------------------------------------------------------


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
        The model; only ``actuation_matrix`` (``actuation_matrices`` when it has it), ``domain``, ``reference`` and (optionally)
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
    if method not in METHODS:
        raise ValueError(f"method must be 'auto', 'symbolic' or 'numeric', got {method!r}")
    if method == "symbolic" and system.symbolic is None:
        raise ValueError(f"system {system.name!r} has no symbolic model; use method='auto' or 'numeric'")
    t_start = time.perf_counter()
    n, m = system.n, system.m
    Q = sample_box(system.domain, samples, seed=seed, method="lhs")

    t0 = time.perf_counter()
    rank = rank_report(system, Q, rank_rtol)
    reasons = rank_reasons(rank, min(n, m), samples)
    timings = [("rank", time.perf_counter() - t0)]
    t0 = time.perf_counter()
    tests = numeric_tests(system, Q, fd_step)
    timings.append(("numeric", time.perf_counter() - t0))
    t0 = time.perf_counter()
    columns = []
    for i in range(m):
        column, why = decide_column(system, i, tests[i], method, symbolic_timeout, seed)
        columns.append(column)
        reasons += why
    timings.append(("symbolic", time.perf_counter() - t0))
    t0 = time.perf_counter()
    points = np.vstack([np.asarray(system.reference, float)[None, :], Q])
    selected, others, collocated, why = select_columns(system, columns, points, rank_rtol)
    full_rank_reference = rank.reference_rank == min(n, m)
    rows, why_rows = choose_rows(system, rank, Q, selected, full_rank_reference)
    reasons += why + why_rows
    timings.append(("partition", time.perf_counter() - t0))

    return CheckResult(
        system=system.name, coordinates=tuple(system.coordinates), n=n, m=m,
        actuation="fully" if m == n else ("over" if m > n else "under"), method=method, rank=rank,
        columns=tuple(columns), integrable_columns=tuple(c.index for c in columns if c.integrable),
        selected_columns=tuple(selected), other_columns=tuple(others), actuated_rows=rows.actuated_rows,
        unactuated_rows=rows.unactuated_rows, row_selection_point=rows.row_selection_point,
        A_a_condition=rows.A_a_condition, A_a_condition_scaled=rows.A_a_condition_scaled,
        A_a_condition_worst=rows.A_a_condition_worst, full_rank_reference=bool(full_rank_reference),
        collocated=bool(collocated), reasons=tuple(reasons), seconds=time.perf_counter() - t_start,
        timings=tuple(timings),
    )


__all__ = [
    "CheckResult",
    "ColumnCheck",
    "FailingPair",
    "RowChoice",
    "check_system",
    "choose_rows",
    "decide_column",
    "numeric_tests",
    "select_columns",
    "symbolic_column",
]

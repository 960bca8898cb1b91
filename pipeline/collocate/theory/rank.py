"""Rank of A(q) over the domain and the partitions of Cor. 1 (eq. (7)) and Thm. 2 (eq. (9)).

Rank and column choices are decided on the equilibrated matrix Ã = diag(s) A diag(1/c), s the domain
widths and c fixed column scales, so that coordinates and inputs of different units compare.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Sequence

import numpy as np
from collocate.core.stored import stored
import scipy.linalg

from collocate.core.numeric import domain_scale
from collocate.core.system import ModelError, System
from collocate.theory.potential import actuation_matrix

Array = np.ndarray

#: Relative threshold on σ_min/σ_max of the equilibrated A below which the rank is taken as deficient.
RANK_RTOL = 1e-8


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

    samples: Array = stored("(N, n) sampled configurations", "model units")
    sigma_min: Array = stored("(N,) smallest (min(n, m)-th) singular value of A per sample")
    sigma_max: Array = stored("(N,) largest singular value of A per sample")
    scaled_ratio: Array = stored("(N,) σ_min/σ_max of the equilibrated A per sample")
    ranks: Array = stored("(N,) numerical rank of the equilibrated A per sample")
    rtol: float = stored("relative singular-value threshold of the rank")
    reference_rank: int = stored("rank at q*")
    reference_sigma_min: float = stored("σ_min of A at q*")
    reference_sigma_max: float = stored("σ_max of A at q*")
    reference_scaled_ratio: float = stored("σ_min/σ_max of the equilibrated A at q*")
    deficient: tuple[int, ...] = stored("samples (0-based) where A loses rank")
    min_sigma_min: float = stored("smallest σ_min over q* and the samples")
    argmin_sigma_min: Array = stored("(n,) where it is attained", "model units")
    min_scaled_ratio: float = stored("smallest equilibrated σ_min/σ_max over q* and the samples")
    argmin_scaled_ratio: Array = stored("(n,) where it is attained", "model units")


def equilibrate(A: Array, scale: Array, col_scale: Array) -> Array:
    """Ã = diag(scale) A diag(1/col_scale); rank(Ã) = rank(A).

    The column scales are fixed (not per configuration), so a column that vanishes at some q still
    shows up as small there.
    """
    return (scale[:, None] * A) / col_scale[None, :]


def column_scale(system: System, points: Array) -> Array:
    """Largest norm of each column of diag(s) A over ``points`` (1 for columns vanishing everywhere)."""
    scale = domain_scale(system.domain)
    norms = np.max([np.linalg.norm(scale[:, None] * actuation_matrix(system, q), axis=0) for q in points], axis=0)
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
        A = actuation_matrix(system, q)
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
    mats = [equilibrate(actuation_matrix(system, q), scale, cs) for q in points]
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
    As = domain_scale(system.domain)[:, None] * actuation_matrix(system, q)
    norms = np.linalg.norm(As, axis=0)
    At = (As / np.where(norms > 0.0, norms, 1.0)).T  # (m, n)
    _, _, piv = scipy.linalg.qr(At, pivoting=True, mode="economic")
    return tuple(sorted(int(p) for p in piv[: system.m]))


def square_block(system: System, q: Array, rows: Sequence[int], cols: Sequence[int], col_scale: Array | None) -> Array:
    A = actuation_matrix(system, q)
    if col_scale is not None:
        A = equilibrate(A, domain_scale(system.domain), col_scale)
    return A[np.ix_(list(rows), list(cols))]


def condition_number(M: Array) -> float:
    s = np.linalg.svd(M, compute_uv=False)
    return float(s[0] / s[-1]) if s.size and s[-1] > 0.0 else float("inf")


__all__ = [
    "RANK_RTOL",
    "RankReport",
    "column_scale",
    "condition_number",
    "equilibrate",
    "rank_report",
    "select_actuated_rows",
    "select_independent_columns",
    "square_block",
]

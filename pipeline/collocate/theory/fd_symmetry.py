"""Finite-difference test of eq. (4): is ∂A_i/∂q symmetric at sampled configurations?

Decides the columns sympy cannot (no closed form, or an undecided residual) and confirms a symbolic
verdict otherwise. A test that cannot decide (non-finite differences, a step that does not resolve A,
a tolerance as large as the derivatives) says so (``decisive`` False): never "integrable" by default.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from collocate.core.stored import stored

from collocate.core.numeric import (
    EPS,
    default_fd_step,
    domain_scale,
    fd_jacobian_with_error,
    fd_step_floor,
    validate_fd_step,
)
from collocate.core.system import System
from collocate.theory.potential import actuation_matrices

Array = np.ndarray

#: Safety factor between the finite-difference error estimate and the symmetry tolerance.
FD_SAFETY = 10.0
#: A finite-difference symmetry test that passes only because, at every sample, the tolerance of some
#: pair exceeds this fraction of the largest derivative |∂A_ji/∂q_k| of the column is undecided.
UNDECIDED_TOL_FRACTION = 0.1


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

    samples: int = stored("number N of sampled configurations")
    step: Array = stored("(n,) finite-difference step per coordinate", "model units")
    max_asymmetry: float = stored("max |J_jk − J_kj| over samples and pairs (eq. (4))")
    relative_asymmetry: float = stored("max over samples of max |J_jk − J_kj| / max |J_jk|")
    tolerance: float = stored("relative tolerance at the decisive pair and sample")
    worst_ratio: float = stored("max |J_jk − J_kj| / tol_jk; the column passes iff ≤ 1")
    worst_pair: tuple[int, int] = stored("(2,) pair (j, k) of the worst ratio (0-based)")
    worst_point: Array = stored("(n,) sample of the worst ratio", "model units")
    pair_ratio: Array = stored("(n, n) max over samples of |J_jk − J_kj| / tol_jk (upper triangle)")
    pair_asymmetry: Array = stored("(n, n) max over samples of |J_jk − J_kj| (upper triangle)")
    symmetric: bool = stored("worst ratio ≤ 1 and the test was decisive")
    decisive: bool = stored("the differences could decide eq. (4)", default=True)
    undecided_reason: str = stored("why the test was not decisive (empty when it was)", default="")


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
    # cannot resolve makes every difference zero, which would read as "symmetric".
    magnitude = np.max(np.abs(samples), axis=0) if len(samples) else np.zeros(system.n)
    step = np.maximum(step, fd_step_floor(magnitude, scale))
    Js, errs = [], []
    A_samples = actuation_matrices(system, samples)  # (N, n, m)
    for q, A_q in zip(samples, A_samples):
        # the 4n points of one sample's differences in one call (a GVS rod evaluates them together)
        J, err = fd_jacobian_with_error(lambda X: actuation_matrices(system, X), q, step, vectorized=True)
        # Round-off of an entry computed by quadrature (soft models) scales with the largest entries
        # of its column, not with the entry itself: a near-zero entry still carries their noise.
        colmax = np.max(np.abs(A_q), axis=0)  # (m,)
        err = err + 8.0 * EPS * colmax[None, :, None] / step[None, None, :]
        Js.append(J)
        errs.append(err)
    shape = (0, system.n, system.m, system.n)
    J_all = np.stack(Js) if Js else np.zeros(shape)
    err_all = np.stack(errs) if errs else np.zeros(shape)
    return J_all, err_all, step


def _undecided_reason(
    J: Array, err: Array, samples: Array, values: Array | None, finite: bool, worst: float,
    tol: Array, jmax: Array, upper: Array,
) -> str:
    """Why the finite differences of one column decide nothing about eq. (4), or "" when they do.

    Undecided: non-finite A or differences; differences all exactly zero although A varies (the step
    does not resolve A); or a pass whose tolerance ``tol`` (N, n, n) exceeds
    ``UNDECIDED_TOL_FRACTION`` × the largest derivative (``jmax``, (N,)) at every sample for a pair of
    the upper triangle ``upper`` (n, n).
    """
    N = J.shape[0]
    if not finite:
        bad = int(np.flatnonzero(~(np.isfinite(J) & np.isfinite(err)).reshape(N, -1).all(axis=1))[0])
        return f"A or its differences are not finite near q = {np.asarray(samples[bad]).tolist()}"
    if values is not None and not np.any(J) and np.ptp(np.asarray(values, float), axis=0).max() > 0.0:
        return "every difference is exactly zero although A varies between samples (step too small for A)"
    if worst <= 1.0:
        # Passing is only evidence when the tolerance could have caught an asymmetry of the size of
        # the column's derivatives: a pair whose tolerance exceeds it at every sample tested nothing.
        jscale = float(jmax.max())
        if jscale > 0.0:
            insensitive = np.all(tol >= UNDECIDED_TOL_FRACTION * jscale, axis=0) & upper  # (n, n)
            if np.any(insensitive):
                a, b = (int(v) for v in np.argwhere(insensitive)[0])
                return (f"the finite-difference tolerance of pair ({a}, {b}) exceeds "
                        f"{UNDECIDED_TOL_FRACTION:g} × the largest derivative {jscale:.3g} at every sample")
    return ""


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
    reason = _undecided_reason(J, err, samples, values, finite, worst, tol, jmax, upper)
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


__all__ = ["FD_SAFETY", "NumericSymmetryTest", "UNDECIDED_TOL_FRACTION", "actuation_jacobians", "symmetry_test"]

"""Numerical helpers shared by the check, the synthesis and later stages.

Central finite differences with an error estimate (used for the numeric integrability test of eq. (4)
and for verifying J_g = Aᵀ, eq. (3)), Gauss–Legendre quadrature on [0, 1] (numeric homotopy integral
of the passive output), and seeded sampling of box domains (forked workers under a wall-clock budget: :mod:`collocate.core.parallel`).
"""

from __future__ import annotations

from typing import Any, Callable

import numpy as np

Array = np.ndarray

EPS = float(np.finfo(float).eps)


# --------------------------------------------------------------------------------------------------
# Finite differences
# --------------------------------------------------------------------------------------------------


def default_fd_step(scale: Array | float) -> Array:
    """Step of a central difference balancing truncation and round-off error.

    The central difference D(h) = (f(x + h) − f(x − h)) / (2h) has truncation error h² f‴/6 and
    round-off error ≈ ε |f| / h; their sum is smallest for h ≈ (3ε)^{1/3} · scale, where scale is the
    length over which f changes appreciably (the domain width of that coordinate). We use
    h = ε^{1/3} · scale ≈ 6.1e-6 · scale.

    Parameters
    ----------
    scale : (n,) array or float
        Characteristic length of each coordinate, in the coordinate's units (positive).

    Returns
    -------
    (n,) array
        Step per coordinate, same units as ``scale``.
    """
    scale = np.asarray(scale, dtype=float)
    return np.cbrt(EPS) * np.where(scale > 0.0, scale, 1.0)


#: Smallest step of a central difference, in units of ε · max(|x_k|, scale_k): below ~ε |x_k| the
#: perturbed coordinate x_k ± h rounds back to x_k and every difference is exactly zero, and until
#: ~1e3 ε |x_k| the difference carries fewer than three significant digits (a zero difference would read
#: as a symmetric Jacobian, i.e. as integrable).
FD_STEP_FLOOR = 1e3


def fd_step_floor(magnitude: Array | float, scale: Array | float = 0.0) -> Array:
    """Smallest usable central-difference step per coordinate: FD_STEP_FLOOR · ε · max(|x|, scale).

    Parameters
    ----------
    magnitude : (n,) array or float
        Largest |x_k| at which the difference is taken (units of x_k).
    scale : (n,) array or float
        Characteristic length of each coordinate (0 when unknown), same units.

    Returns
    -------
    (n,) array
        Step floor, same units (0 only when both magnitude and scale are 0).
    """
    return FD_STEP_FLOOR * EPS * np.maximum(np.abs(np.asarray(magnitude, dtype=float)), np.asarray(scale, dtype=float))


def validate_fd_step(step: Array | float, n: int) -> Array:
    """A user-given finite-difference step as an (n,) array; ValueError unless positive and finite.

    A zero, negative, NaN or infinite step makes every difference meaningless (zero, NaN or of the
    wrong sign), which a symmetry test would otherwise read as "symmetric".
    """
    try:
        h = np.broadcast_to(np.asarray(step, dtype=float), (n,)).copy()
    except ValueError:
        raise ValueError(f"finite-difference step must be one number or {n} numbers, got {step!r}") from None
    if not np.all(np.isfinite(h)) or np.any(h <= 0.0):
        raise ValueError(f"finite-difference step must be positive and finite, got {np.asarray(step).tolist()!r}")
    return h


def domain_scale(domain: Array) -> Array:
    """Characteristic length of each coordinate of a box domain: its width (1 where the width is 0).

    Parameters
    ----------
    domain : (n, 2) array
        Lower and upper bounds.

    Returns
    -------
    (n,) array
    """
    domain = np.asarray(domain, dtype=float)
    width = domain[:, 1] - domain[:, 0]
    return np.where(width > 0.0, width, 1.0)


def _evaluate_stack(f: Callable[[Array], Array], X: Array, vectorized: bool) -> Array:
    """f at every row of X, stacked along a new leading axis."""
    if vectorized:
        return np.asarray(f(X), dtype=float)
    return np.stack([np.asarray(f(x), dtype=float) for x in X])


def fd_jacobian(
    f: Callable[[Array], Array],
    x: Array,
    step: Array | float | None = None,
    *,
    scale: Array | float | None = None,
    vectorized: bool = False,
) -> Array:
    """Central finite-difference Jacobian ∂f/∂x, error O(h²).

    Parameters
    ----------
    f : callable (n,) -> array of shape S
        Function to differentiate. With ``vectorized=True`` it must accept a (k, n) stack of points
        and return shape (k,) + S, so all 2n perturbations are evaluated in one call.
    x : (n,) array
        Point.
    step : (n,) array or float, optional
        Step h per coordinate (positive, finite; ValueError otherwise). Default :func:`default_fd_step`
        of ``scale`` (or of max(|x|, 1) when no scale is given). Either is raised to
        :func:`fd_step_floor` of (|x|, scale) so that x ± h differs from x. Truncation error is h² |f‴| / 6, round-off ε |f| / h.
    scale : (n,) array or float, optional
        Characteristic length of each coordinate (e.g. :func:`domain_scale`), used for the default step.
    vectorized : bool
        Whether f accepts stacks of points.

    Returns
    -------
    array of shape S + (n,)
        J[..., k] = ∂f/∂x_k.
    """
    J, _ = fd_jacobian_with_error(f, x, step, scale=scale, vectorized=vectorized, estimate=False)
    return J


def fd_jacobian_with_error(
    f: Callable[[Array], Array],
    x: Array,
    step: Array | float | None = None,
    *,
    scale: Array | float | None = None,
    vectorized: bool = False,
    estimate: bool = True,
) -> tuple[Array, Array | None]:
    """Central finite-difference Jacobian and an elementwise estimate of its error.

    The error estimate combines truncation and round-off: with D(h) the central difference,
    D(h) − D(2h) = −3 c h² + O(h⁴) + (round-off of both), so |D(h) − D(2h)| bounds the truncation
    error of D(h) (which is c h²) by a factor ≈ 3 and also samples its round-off noise; to it we add
    the round-off bound 8 ε max|f(x ± h e_k)| / h_k so that an accidentally exact Richardson
    difference does not give a zero estimate.

    Parameters
    ----------
    f, x, step, scale, vectorized
        As in :func:`fd_jacobian`.
    estimate : bool
        Whether to also evaluate D(2h) and return the error estimate (2n more evaluations).

    Returns
    -------
    J : array of shape S + (n,)
        Central difference D(h).
    err : array of shape S + (n,) or None
        Estimated absolute error of each entry of J (None when ``estimate`` is False).
    """
    x = np.asarray(x, dtype=float)
    n = x.shape[0]
    if step is None:
        if scale is None:
            scale = np.maximum(np.abs(x), 1.0)
        h = default_fd_step(np.broadcast_to(np.asarray(scale, dtype=float), (n,)))
    else:
        h = validate_fd_step(step, n)
    # Never a step that x ± h cannot resolve (see FD_STEP_FLOOR).
    h = np.maximum(h, fd_step_floor(x, 0.0 if scale is None else scale))
    E = np.diag(h)
    multiples = (1.0, 2.0) if estimate else (1.0,)
    X = np.concatenate([np.concatenate([x + c * E, x - c * E]) for c in multiples])
    F = _evaluate_stack(f, X, vectorized)  # (len(multiples) * 2n,) + S
    F = np.moveaxis(F, 0, -1)  # S + (rows,)
    fp1, fm1 = F[..., :n], F[..., n : 2 * n]
    D1 = (fp1 - fm1) / (2.0 * h)
    if not estimate:
        return D1, None
    fp2, fm2 = F[..., 2 * n : 3 * n], F[..., 3 * n :]
    D2 = (fp2 - fm2) / (4.0 * h)
    fmax = np.maximum.reduce([np.abs(fp1), np.abs(fm1), np.abs(fp2), np.abs(fm2)])
    err = np.abs(D1 - D2) + 8.0 * EPS * fmax / h
    return D1, err


# --------------------------------------------------------------------------------------------------
# Quadrature and sampling
# --------------------------------------------------------------------------------------------------


def lambda_min(S: Array) -> float:
    """Smallest eigenvalue of the symmetric part ½(S + Sᵀ) of a square S; +inf for an empty matrix."""
    S = np.asarray(S, dtype=float)
    return float(np.linalg.eigvalsh(0.5 * (S + S.T))[0]) if S.size else np.inf


def lambda_max(S: Array) -> float:
    """Largest eigenvalue of the symmetric part ½(S + Sᵀ) of a square S; −inf for an empty matrix."""
    S = np.asarray(S, dtype=float)
    return float(np.linalg.eigvalsh(0.5 * (S + S.T))[-1]) if S.size else -np.inf


def gauss_legendre_01(k: int) -> tuple[Array, Array]:
    """Gauss–Legendre nodes and weights on [0, 1] (exact for polynomials of degree ≤ 2k − 1).

    Parameters
    ----------
    k : int
        Number of nodes (≥ 1).

    Returns
    -------
    s : (k,) array
        Nodes in (0, 1), increasing.
    w : (k,) array
        Weights, summing to 1.
    """
    if k < 1:
        raise ValueError(f"number of Gauss-Legendre nodes must be >= 1, got {k}")
    t, w = np.polynomial.legendre.leggauss(k)
    return 0.5 * (t + 1.0), 0.5 * w


def sample_box(domain: Array, n_samples: int, seed: int, method: str = "lhs") -> Array:
    """Deterministic samples of a box domain.

    Parameters
    ----------
    domain : (n, 2) array
        Lower and upper bounds per coordinate.
    n_samples : int
        Number of samples N (0 gives an empty (0, n) array).
    seed : int
        Seed of the numpy Generator; the same seed gives the same samples.
    method : {"lhs", "uniform"}
        Latin hypercube (each coordinate's range split in N strata, one sample per stratum, strata
        paired by independent random permutations) or independent uniform draws.

    Returns
    -------
    (N, n) array
        Samples strictly inside the box (with probability one).
    """
    domain = np.asarray(domain, dtype=float)
    lo, hi = domain[:, 0], domain[:, 1]
    n = domain.shape[0]
    rng = np.random.default_rng(seed)
    if method == "lhs":
        strata = np.stack([rng.permutation(n_samples) for _ in range(n)], axis=1)
        u = (strata + rng.random((n_samples, n))) / max(n_samples, 1)
    elif method == "uniform":
        u = rng.random((n_samples, n))
    else:
        raise ValueError(f"unknown sampling method {method!r} (use 'lhs' or 'uniform')")
    return lo + u * (hi - lo)


__all__ = [
    "EPS",
    "FD_STEP_FLOOR",
    "default_fd_step",
    "domain_scale",
    "fd_jacobian",
    "fd_jacobian_with_error",
    "fd_step_floor",
    "validate_fd_step",
    "gauss_legendre_01",
    "lambda_max",
    "lambda_min",
    "sample_box",
]

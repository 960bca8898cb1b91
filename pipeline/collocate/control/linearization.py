"""The closed loops (23)–(25) linearized at a target, their spectral abscissae, γ̄ of (24) and the
quasi-static integral rates of (24) (Cor. 2 and the rate bound of the gains stage)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

import numpy as np

from collocate.core.numeric import default_fd_step, fd_jacobian
from collocate.core.settings import ConfigError
from collocate.core.system import System
from collocate.theory.potential import actuation_matrix, input_stiffness, potential_hessian

Array = np.ndarray


#: Range of γ scanned for γ̄, relative to the configured γ: [1e-4 γ, 1e4 γ], 10 points per decade.
GAMMA_SCAN_DECADES: float = 4.0
GAMMA_SCAN_PER_DECADE: int = 10
#: Points of the γ grid per stacked eigvals call of the top-down scan (:func:`gamma_bar`).
GAMMA_SCAN_CHUNK: int = 10
#: Relative width of the final γ̄ bracket (the stored γ̄ is within it of the exact crossing of the grid's bracket).
GAMMA_BAR_RTOL: float = 1e-8
#: Most evaluations of the final γ̄ bracket: every step that does not halve it is followed by a halving, so this
#: is at least the 40 halvings of the earlier bisection (:func:`_false_position`).
GAMMA_BAR_STEPS: int = 80
#: Significant digits at which the reports print γ̄ (text summary 3, violations 4): the bracket search runs until
#: both ends of its bracket print the same at each of them.
GAMMA_BAR_DIGITS: tuple[int, ...] = (3, 4)


@dataclass(frozen=True)
class Linearization:
    """Gain-independent terms of the closed loops linearized at an equilibrium q_d (at rest).

    Attributes
    ----------
    q_d : (n,) array
    M, D : (n, n) arrays
        M(q_d), D(q_d) (``System.damping_matrix``, else ∂bias/∂q̇ at rest by central differences).
    K_U : (n, n) array
        ∇²U(q_d) − Σ_j ∂a_j/∂q u_ff,j: the open-loop stiffness under the constant holding input u_ff.
    A : (n, m) array
        A(q_d).
    u_ff : (m,) array
    """

    q_d: Array
    M: Array
    D: Array
    K_U: Array
    A: Array
    u_ff: Array


def linearize(system: System, q_d: Array, u_ff: Array) -> Linearization:
    """Terms of the linearization at (q_d, q̇ = 0) with holding input u_ff (see :func:`closed_loop_matrix`)."""
    if system.dynamics is None:
        raise ConfigError(f"system {system.name!r} has no dynamics; gains need M, D and U")
    q_d = np.asarray(q_d, dtype=float)
    zero = np.zeros(system.n)
    M = np.asarray(system.dynamics(q_d, zero).M, dtype=float)
    if system.damping_matrix is not None:
        D = np.asarray(system.damping_matrix(q_d), dtype=float)
    else:
        D = fd_jacobian(lambda v: np.asarray(system.dynamics(q_d, v).bias, float), zero,
                        default_fd_step(np.ones(system.n)))
    K_U = potential_hessian(system, q_d) - input_stiffness(system, q_d, u_ff)
    return Linearization(q_d, M, D, K_U, actuation_matrix(system, q_d), np.asarray(u_ff, dtype=float))


def closed_loop_matrix(lin: Linearization, K_P: Array, K_D: Array, K_I: Array | None = None,
                       gamma: float = 1.0) -> Array:
    """State matrix of the closed loop of (23) (K_I None) or (24) linearized at the target.

    Closed loop: M(q)q̈ + c + ∇U + D q̇ = A(q)u, u = K_P θ̃_a − K_D θ̇_a + (K_I/γ) z (+ u_ff for (23)),
    ż = tanh(θ̃_a). At the equilibrium (q_d, 0, z*) with (K_I/γ)z* = u_ff (resp. the feedforward), q̈ = 0 and
    q̇ = 0 kill the variations of M, c and Aᵀq̇; A(q)u varies as Σ_j ∂a_j/∂q u_ff,j δq + A δu, and
    δθ̃_a = −Aᵀδq (J_g = Aᵀ), δθ̇_a = Aᵀδq̇, tanh'(0) = 1. Hence, with K = K_U + A K_P Aᵀ, C = D + A K_D Aᵀ,

        d/dt (δq, δq̇, δz) = [[0, I, 0], [−M⁻¹K, −M⁻¹C, M⁻¹A K_I/γ], [−Aᵀ, 0, 0]] (δq, δq̇, δz).

    Returns
    -------
    (2n, 2n) array for (23), (2n + m, 2n + m) for (24).
    """
    n, m = lin.A.shape
    A = lin.A
    K = lin.K_U + A @ K_P @ A.T
    C = lin.D + A @ K_D @ A.T
    Minv_K = np.linalg.solve(lin.M, K)
    Minv_C = np.linalg.solve(lin.M, C)
    if K_I is None:
        return np.block([[np.zeros((n, n)), np.eye(n)], [-Minv_K, -Minv_C]])
    Minv_AKI = np.linalg.solve(lin.M, A @ K_I) / gamma
    return np.block([
        [np.zeros((n, n)), np.eye(n), np.zeros((n, m))],
        [-Minv_K, -Minv_C, Minv_AKI],
        [-A.T, np.zeros((m, n)), np.zeros((m, m))],
    ])


def sati_matrices(lin: Linearization, K_P: Array, K_D: Array, K_I: Array, gammas: Array) -> Array:
    """:func:`closed_loop_matrix` of (24) for every γ of ``gammas`` (k,), shape (k, 2n + m, 2n + m).

    Only the block M⁻¹A K_I/γ depends on γ: the matrix at γ = 1 is built once and that block divided by
    each γ, which gives :func:`closed_loop_matrix`'s entries bit for bit (x/1 = x) without k solves with M.
    """
    return _at_gammas(closed_loop_matrix(lin, K_P, K_D, K_I, 1.0), lin.A.shape[0], gammas)


def _at_gammas(base: Array, n: int, gammas: Array) -> Array:
    """(k, 2n + m, 2n + m): the (24) matrix ``base`` built at γ = 1 with its block M⁻¹A K_I divided by each γ
    (:func:`sati_matrices`; γ̄'s scan and bracket search build ``base`` once per target, not once per γ)."""
    gammas = np.asarray(gammas, dtype=float).reshape(-1)
    F = np.repeat(base[None], gammas.size, axis=0)
    F[:, n:2 * n, 2 * n:] = base[None, n:2 * n, 2 * n:] / gammas[:, None, None]
    return F


def q_pd_matrix(lin: Linearization, k_P: float, k_D: float) -> Array:
    """State matrix of the q-space PD+ (25) linearized at q_d (when q_d is an equilibrium).

    u = A⁺(q_d)∇U(q_d) + Aᵀ(q)[k_P(q_d − q) − k_D q̇]: the feedback term vanishes at q_d, so
    K = K_U + k_P A Aᵀ, C = D + k_D A Aᵀ.
    """
    m = lin.A.shape[1]
    return closed_loop_matrix(lin, k_P * np.eye(m), k_D * np.eye(m))


def spectral_abscissa(F: Array) -> float:
    """max Re λ(F)."""
    return float(np.max(np.linalg.eigvals(F).real))


def integral_rates(lin: Linearization, K_P: Array, K_I: Array, gamma: float) -> tuple[Array, Array]:
    """Quasi-static decay rates of the integral modes of (24) at a target, and the tendon-space stiffnesses.

    In the quasi-static small-error limit (q̈, q̇ negligible: the mechanical modes are fast next to the
    integral), force balance at (q_d + δq, z* + δz) with θ_ad fixed reads K_U δq = A (K_P δθ̃_a + (K_I/γ) δz)
    with δθ̃_a = −Aᵀδq (J_g = Aᵀ). With the compliance C = Aᵀ K_U⁻¹ A (m, m) this gives
    δθ̃_a = −C (I + K_P C)⁻¹ (K_I/γ) δz and, tanh'(0) = 1, δż = δθ̃_a: the integral state (and with it θ̃_a)
    decays with the eigenvalues of R = C (I + K_P C)⁻¹ K_I / γ. For scalar gains R = k_I/γ (K_t + k_P)⁻¹ with
    K_t = C⁻¹ the tendon-space stiffness, so λ_i = k_I / (γ (k_P + κ_i)), κ_i = eig(K_t); κ_i ≥ 0 (K_U ≻ 0)
    gives λ_i ≤ k_I/(γ k_P) whatever the model. The form with C also holds when C is singular (m > n:
    directions of ker A(q_d) do not move q and have rate 0).

    Parameters
    ----------
    lin : Linearization
        At the target (K_U = ∇²U − ∂(A u_ff)/∂q, A = A(q_d)).
    K_P, K_I : (m, m) arrays
    gamma : float

    Returns
    -------
    rates : (m,) array
        Real parts of eig(R), ascending (1/s; NaN if K_U is singular).
    kappa : (m,) array
        Eigenvalues of K_t = C⁻¹, ascending (units of K_P; ±inf where C has a zero eigenvalue).
    """
    m = lin.A.shape[1]
    try:
        C = lin.A.T @ np.linalg.solve(lin.K_U, lin.A)
    except np.linalg.LinAlgError:
        return np.full(m, np.nan), np.full(m, np.nan)
    C = 0.5 * (C + C.T)  # K_U is symmetric (∂a_j/∂q are Hessians of g_j when collocated)
    R = C @ np.linalg.solve(np.eye(m) + K_P @ C, K_I) / gamma
    rates = np.sort(np.linalg.eigvals(R).real)
    c = np.linalg.eigvalsh(C)
    with np.errstate(divide="ignore"):
        kappa = np.sort(np.where(c != 0.0, 1.0 / np.where(c != 0.0, c, 1.0), np.inf))
    return rates, kappa


def rate_bound(K_P: Array, K_I: Array, gamma: float) -> float:
    """λ_max(K_P⁻¹ K_I)/γ (= k_I/(γ k_P) for scalar gains): no integral mode of (24) decays faster
    quasi-statically when the tendon-space stiffness is ⪰ 0, since (K_t + K_P)⁻¹ ⪯ K_P⁻¹ (see
    :func:`integral_rates`)."""
    return float(np.max(np.linalg.eigvals(np.linalg.solve(K_P, K_I)).real)) / gamma


def settle_time(e0: float, tol: float, rate: float) -> float:
    """Quasi-static time (s) for an error |e0| to decay to ``tol`` at ``rate``: ln(|e0|/tol)/rate.

    0 when |e0| ≤ tol already, inf when the rate is not positive (or NaN).
    """
    if abs(e0) <= tol:
        return 0.0
    if not rate > 0:
        return float("inf")
    return float(np.log(abs(e0) / tol) / rate)


def _reported_equal(x: float, y: float) -> bool:
    """Whether x and y print the same at every precision a report gives γ̄ (:data:`GAMMA_BAR_DIGITS`)."""
    return all(f"{x:.{d}g}" == f"{y:.{d}g}" for d in GAMMA_BAR_DIGITS)


def _scan_top_down(base: Array, n: int, gs: Array) -> tuple[int, Array]:
    """The largest index k with abscissa(γ_k) ≥ 0 (−1 if none) and the abscissae scanned (of gs[-len:]), from the top of the
    grid ``gs`` down in chunks of :data:`GAMMA_SCAN_CHUNK` (one stacked eigvals call each), stopping at the
    first chunk holding an unstable point: the points below it cannot change k. Each matrix's eigenvalues are
    those of its own LAPACK call, so the scanned values equal a full scan's bit for bit. ``base`` is the (24)
    matrix at γ = 1 (:func:`_at_gammas`), n the number of coordinates."""
    sa = np.full(gs.size, np.nan)
    top = gs.size
    while top > 0:
        lo = max(top - GAMMA_SCAN_CHUNK, 0)
        sa[lo:top] = np.max(np.linalg.eigvals(_at_gammas(base, n, gs[lo:top])).real, axis=-1)
        unstable = np.nonzero(sa[lo:top] >= 0.0)[0]
        if unstable.size:
            return lo + int(unstable[-1]), sa[lo:]
        top = lo
    return -1, sa


def _false_position(f: Callable[[float], float], a: float, fa: float, b: float, fb: float, width: float,
                    steps: int) -> float:
    """The stable end b of a bracket [a, b] of a crossing of f (f(a) ≥ 0 unstable, f(b) < 0 stable), narrowed by
    the Illinois variant of false position until b − a ≤ ``width`` and exp(a), exp(b) print alike
    (:func:`_reported_equal`), or after ``steps`` evaluations of f.

    Each step evaluates f at c = b − f_b (b − a)/(f_b − f_a), strictly inside the bracket, and keeps the side
    of the crossing; the value kept on the side that did not move twice in a row is halved (Illinois), so both
    ends converge, superlinearly where f is smooth (5–9 evaluations per target instead of ~25 halvings on the
    Sec. VII arm), and a step that did not halve the bracket is followed by a bisection (never slower than
    bisection by more than a factor of two: :data:`GAMMA_BAR_STEPS` evaluations narrow it at least as much as the
    earlier 40 halvings). The brackets are nested, so the result is as close as the
    bisection's to the crossing and prints as it does."""
    side, stuck = 0, False
    for _ in range(steps):
        if b - a <= width and _reported_equal(float(np.exp(a)), float(np.exp(b))):
            break
        c = 0.5 * (a + b) if stuck else b - fb * (b - a) / (fb - fa)
        if not a < c < b:  # round-off at the ends (or a NaN): halve instead
            c = 0.5 * (a + b)
        before = b - a
        fc = f(c)
        if fc >= 0.0:
            a, fa = c, fc
            fb = 0.5 * fb if side == -1 else fb
            side = -1
        else:
            b, fb = c, fc
            fa = 0.5 * fa if side == 1 else fa
            side = 1
        stuck = not stuck and b - a > 0.5 * before
    return b


def gamma_bar(lin: Linearization, K_P: Array, K_D: Array, K_I: Array, gamma: float, *,
              decades: float = GAMMA_SCAN_DECADES, per_decade: int = GAMMA_SCAN_PER_DECADE,
              steps: int = GAMMA_BAR_STEPS, rtol: float = GAMMA_BAR_RTOL) -> tuple[float, Array]:
    """Smallest γ for which the linearized (24) is stable for every scanned γ' ≥ γ.

    γ is scanned on a log grid over [10^-decades γ_cfg, 10^decades γ_cfg] (``per_decade`` points per decade),
    from the top down (:func:`_scan_top_down`); the crossing between the largest unstable grid point γ_u and the
    next grid point (stable) is then bracketed in log γ by false position (:func:`_false_position`, started
    from the scanned abscissae). Instability is abscissa ≥ 0. The abscissa
    tends to 0⁻ as γ → ∞ (the integral modes are ≈ −eig(Aᵀ K⁻¹ A K_I)/γ), so large γ is stabilizing, as in
    Cor. 2 (γ > γ̄).

    **Stopping rule.** The bracket is narrowed until it is narrower than ``rtol`` relative
    (b − a ≤ ln(1 + rtol) in ln γ) and both ends print the same at every precision the reports use
    (:data:`GAMMA_BAR_DIGITS`), or for ``steps`` evaluations. The result γ_b (an evaluated stable γ) and every
    later iterate of a longer search lie in [γ_a, γ_b], and rounding to d significant digits is monotone, so
    any value in the bracket prints as its ends do: with one crossing in the grid interval, the reported γ̄ is
    the one 40 halvings give (the earlier bisection), and the stored one is within ``rtol`` of it (relative).

    Returns
    -------
    gamma_bar : float
        The lower end of the range if stable everywhere on it (γ̄ is then at most that), inf if unstable at
        its upper end.
    grid : (k, 2) array
        The scanned (γ, spectral abscissa), ascending in γ (the top of the grid down to the chunk of γ_u).
    """
    lo, hi = gamma * 10.0 ** (-decades), gamma * 10.0 ** decades
    gs = np.logspace(np.log10(lo), np.log10(hi), int(round(2 * decades * per_decade)) + 1)
    n = lin.A.shape[0]
    base = closed_loop_matrix(lin, K_P, K_D, K_I, 1.0)  # every γ's matrix is this one rescaled (bit for bit)
    k, sa = _scan_top_down(base, n, gs)
    grid = np.column_stack([gs[gs.size - sa.size:], sa])
    if k < 0:
        return float(lo), grid
    if k == gs.size - 1:
        return float("inf"), grid
    j = k - (gs.size - sa.size)  # γ_u's row of the grid: abscissa ≥ 0 there, < 0 at the next row
    b = _false_position(lambda x: spectral_abscissa(_at_gammas(base, n, np.exp(x))[0]),
                        float(np.log(gs[k])), float(sa[j]), float(np.log(gs[k + 1])), float(sa[j + 1]),
                        float(np.log1p(rtol)), steps)
    return float(np.exp(b)), grid

"""Targets, gain selection and the numerical certificates of Corollary 2 (Sec. VII, eqs. (21)–(25)).

Everything here works on any :class:`~collocate.core.system.System` with dynamics and any object with the
coordinate methods ``y``, ``h``, ``h_jacobian``, ``h_inverse`` (:class:`~collocate.theory.coordinates.Coordinates`
or :class:`~collocate.stages.views.SynthesisView`); nothing branches on the kind of model.

Notation (paper, Property 2 and Sec. VII): θ = h(q) = (θ_a, θ_u), θ_a = g(q) (m components, n_a = min(n, m)
of them in θ), U_θ(θ) = U(h⁻¹(θ)) the potential in actuation coordinates, S = (I; 0) and

    G(q) := ∂U_θ/∂θ |_{θ = h(q)} = J_h(q)^{-T} ∇U(q)                       (Property 2)
    ∇²_θ U_θ |_{θ = h(q)} = (∂G/∂q)(q) · J_h(q)^{-1}                         (chain rule: ∂G/∂q = ∇²_θU_θ J_h)

The Hessian is computed at any q (not only equilibria) by central finite differences of G in q, step
h_k = ε^{1/3}·(domain width of q_k): error ≈ h²|∂³G|/6 + ε|G|/h, i.e. relative ~1e-10 for smooth models
(:func:`theta_hessian` can return the estimate of :func:`collocate.core.numeric.fd_jacobian_with_error`).

Corollary 2 asks for (21) D(q) ≻ 0, (22) U_uu ≻ 0 and K_P ≻ αI. With the closed-loop potential of the
PD+ (23), U_cl = U_θ(θ) − u_ffᵀ(θ_a − θ_ad) + ½ θ̃_aᵀ K_P θ̃_a, ∇²U_cl = ∇²U_θ + blkdiag(K_P, 0), and by the
Schur complement (U_uu ≻ 0) ∇²U_cl ≻ 0 iff K_P ≻ U_au U_uu⁻¹ U_ua − U_aa, hence

    α = sup_q λ_max(U_au U_uu⁻¹ U_ua − U_aa).

We estimate the sup over seeded Latin-hypercube samples of ``System.domain`` and the targets, then refine
it locally (bounded Nelder–Mead from the best point); it is a lower estimate of the true sup. The P-satI-D
(24) has no closed-form γ̄ in the paper: we linearize the closed loop at each target and report the spectral
abscissa and the smallest γ making it negative, a numerical, local certificate (see
:func:`closed_loop_matrix`).
"""

from __future__ import annotations

from dataclasses import dataclass, field, fields
from typing import Any, Mapping, Protocol, Sequence

import numpy as np
import scipy.optimize

from collocate.control.contract import Gains, Schedule, Target
from collocate.core.numeric import default_fd_step, domain_scale, fd_jacobian, fd_jacobian_with_error, sample_box
from collocate.core.settings import ConfigError
from collocate.core.system import System
from collocate.core.settings import config_vector, to_plain
from collocate.theory.potential import actuation_matrix, potential_gradient

Array = np.ndarray

#: Keys of the gains config read by :func:`parse_gains` (others are ignored: the config may be the whole
#: controller group).
GAIN_KEYS: tuple[str, ...] = ("k_p", "k_d", "k_i", "gamma", "k_p_q", "k_d_q", "auto_margin")

#: Largest relative FD error estimate of ∇²_θU_θ accepted at a refined argmax of α.
HESSIAN_RTOL: float = 1e-5

#: Range of γ scanned for γ̄, relative to the configured γ: [1e-4 γ, 1e4 γ], 10 points per decade.
GAMMA_SCAN_DECADES: float = 4.0
GAMMA_SCAN_PER_DECADE: int = 10

CERTIFICATE_TEXT = (
    "numerical certificate: alpha is the largest Schur-complement eigenvalue over seeded domain samples "
    "and targets, refined locally (a lower estimate of the sup of Cor. 2); gamma_bar is the smallest gamma "
    "for which the closed loop of (24) linearized at each target has negative spectral abscissa (local "
    "stability only; the paper gives no closed form)"
)


class CoordinatesLike(Protocol):
    """What gain selection needs of the coordinates (Coordinates or SynthesisView)."""

    def y(self, q: Array) -> Array: ...

    def h(self, q: Array) -> Array: ...

    def h_jacobian(self, q: Array) -> Array: ...

    def h_inverse(self, theta: Array, q_guess: Array | None = None, **kw: Any) -> Array: ...


class EquilibriumError(RuntimeError):
    """No equilibrium found for a target; the message gives the target and the residual reached."""


# --------------------------------------------------------------------------------------------------
# Potential in θ coordinates
# --------------------------------------------------------------------------------------------------


def n_actuated(system: System) -> int:
    """n_a = min(n, m): number of actuation coordinates inside θ."""
    return min(system.n, system.m)


def theta_gradient(system: System, coords: CoordinatesLike, q: Array) -> Array:
    """G(q) = ∂U_θ/∂θ at θ = h(q) = J_h(q)^{-T} ∇U(q), shape (n,) (Property 2)."""
    q = np.asarray(q, dtype=float)
    return np.linalg.solve(np.asarray(coords.h_jacobian(q), dtype=float).T, potential_gradient(system, q))


def theta_hessian(
    system: System, coords: CoordinatesLike, q: Array, *, with_error: bool = False
) -> Array | tuple[Array, Array]:
    """∇²_θ U_θ at θ = h(q), shape (n, n), at any q.

    H = (∂G/∂q) J_h⁻¹ with G of :func:`theta_gradient` differentiated by central differences (step
    ε^{1/3} × domain width), then symmetrized (the exact Hessian is symmetric; the skew part is FD error).

    Returns
    -------
    H : (n, n) array
    err : (n, n) array, only with ``with_error``
        Entrywise error estimate of H (Richardson difference plus round-off bound, mapped through J_h⁻¹).
    """
    q = np.asarray(q, dtype=float)
    step = default_fd_step(domain_scale(system.domain))
    f = lambda x: theta_gradient(system, coords, x)  # noqa: E731
    if with_error:
        DG, err = fd_jacobian_with_error(f, q, step)
    else:
        DG, err = fd_jacobian(f, q, step), None
    Jh = np.asarray(coords.h_jacobian(q), dtype=float)
    H = np.linalg.solve(Jh.T, DG.T).T  # DG J_h⁻¹
    H = 0.5 * (H + H.T)
    if not with_error:
        return H
    assert err is not None
    return H, np.abs(err) @ np.abs(np.linalg.inv(Jh))


def potential_hessian(system: System, q: Array) -> Array:
    """∇²U(q) in q coordinates, shape (n, n), by central differences of ∇U (symmetrized)."""
    step = default_fd_step(domain_scale(system.domain))
    H = fd_jacobian(lambda x: potential_gradient(system, x), np.asarray(q, dtype=float), step)
    return 0.5 * (H + H.T)


def input_stiffness(system: System, q: Array, u: Array) -> Array:
    """∂(A(q) u)/∂q = Σ_j ∂a_j/∂q u_j at fixed u, shape (n, n) (central differences)."""
    u = np.asarray(u, dtype=float)
    step = default_fd_step(domain_scale(system.domain))
    return fd_jacobian(lambda x: actuation_matrix(system, x) @ u, np.asarray(q, dtype=float), step)


def schur_matrix(H: Array, n_a: int) -> Array:
    """U_au U_uu⁻¹ U_ua − U_aa of a θ-Hessian H, shape (n_a, n_a) (−U_aa when fully actuated)."""
    Haa, Hau, Huu = H[:n_a, :n_a], H[:n_a, n_a:], H[n_a:, n_a:]
    if Huu.size == 0:
        return -Haa
    S = Hau @ np.linalg.solve(Huu, Hau.T) - Haa
    return 0.5 * (S + S.T)


def _lam_max(S: Array) -> float:
    return float(np.linalg.eigvalsh(S)[-1]) if S.size else -np.inf


def _lam_min(S: Array) -> float:
    return float(np.linalg.eigvalsh(0.5 * (S + S.T))[0]) if S.size else np.inf


# --------------------------------------------------------------------------------------------------
# Targets (equilibria)
# --------------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class ScheduledTarget(Target):
    """A :class:`~collocate.control.contract.Target` with what was requested and how well it is an equilibrium.

    Attributes (besides those of Target)
    ------------------------------------
    kind : {"theta_a", "q_d", "u"}
        How the step was given in the config.
    q_requested : (n,) array or None
        The configuration requested by a ``q_d`` step (used by the q-space PD+ (25)); None otherwise.
    u_requested : (m,) array or None
        The inputs requested by a ``u`` step; None otherwise.
    equilibrium_residual : float
        :func:`range_residual` at the requested configuration (``q_d`` steps) or at ``q_d`` (others):
        the relative part of ∇U outside range A, 0 for an exact equilibrium.
    """

    kind: str = "theta_a"
    q_requested: Array | None = None
    u_requested: Array | None = None
    equilibrium_residual: float = 0.0


def range_residual(system: System, q: Array) -> float:
    """Relative residual of ∇U(q) outside range A(q): ‖∇U − A A⁺∇U‖₂ / (‖∇U‖₂ + F_ref).

    F_ref = ‖ |∇²U(q)| · w ‖₂ (w the domain widths) is how much ∇U varies across the domain, so that a
    round-off ∇U ≈ 0 at a natural equilibrium does not give a residual of order 1. Returns 0 for ∇U ≡ 0.
    """
    q = np.asarray(q, dtype=float)
    gradU = potential_gradient(system, q)
    ref = float(np.linalg.norm(gradU)) + float(np.linalg.norm(np.abs(potential_hessian(system, q))
                                                              @ domain_scale(system.domain)))
    if ref == 0.0:
        return 0.0
    A = actuation_matrix(system, q)
    coef, *_ = np.linalg.lstsq(A, gradU, rcond=None)
    return float(np.linalg.norm(gradU - A @ coef)) / ref


def feedforward(system: System, coords: CoordinatesLike, q_d: Array) -> Array:
    """u_ff of eq. (23), shape (m,): [∂U_θ/∂θ]_a at q_d for m ≤ n; A⁺(q_d)∇U(q_d) when m > n.

    For m ≤ n and an equilibrium q_d, J_h^{-T}A = S gives A u_ff = ∇U(q_d) exactly. When overactuated the
    holding input is not unique; the minimum-norm one is returned.
    """
    if system.m > system.n:
        return np.linalg.pinv(actuation_matrix(system, q_d)) @ potential_gradient(system, q_d)
    return theta_gradient(system, coords, q_d)[: system.m]


def _theta_scale(system: System, coords: CoordinatesLike, q: Array) -> Array:
    """How much each θ_i varies across the domain (|J_h| · widths), for residual tolerances."""
    return np.abs(np.asarray(coords.h_jacobian(q), dtype=float)) @ domain_scale(system.domain)


def _newton(fun: Any, x0: Array, tol: float, max_iter: int, what: str) -> Array:
    """Newton's method on a scaled residual with backtracking line search (Armijo, c = 1e-4).

    ``fun(x) -> (r, J)`` with r already scaled so that ‖r‖∞ ≤ tol means converged. Hand-written (a dozen
    lines) because scipy.optimize.root's hybr/lm stop on the relative step size, not on a residual in
    the physical scales we need, and we want the central-difference Jacobian we already compute.
    """
    x = np.array(x0, dtype=float)
    r, J = fun(x)
    for _ in range(max_iter):
        if np.all(np.abs(r) <= tol):
            return x
        try:
            dx = np.linalg.solve(J, -r)
        except np.linalg.LinAlgError:
            dx = np.linalg.lstsq(J, -r, rcond=None)[0]
        norm0, step = float(np.linalg.norm(r)), 1.0
        while True:
            x_new = x + step * dx
            r_new, J_new = fun(x_new)
            if np.all(np.isfinite(r_new)) and np.linalg.norm(r_new) <= (1.0 - 1e-4 * step) * norm0:
                break
            step *= 0.5
            if step < 1e-10:
                raise EquilibriumError(f"{what}: line search stalled at q = {x.tolist()}, scaled residual {norm0:.3e}")
        x, r, J = x_new, r_new, J_new
    if np.all(np.abs(r) <= tol):
        return x
    raise EquilibriumError(f"{what}: no convergence in {max_iter} iterations, scaled residual {np.max(np.abs(r)):.3e} "
                           f"at q = {x.tolist()}")


def equilibrium_from_theta(
    system: System, coords: CoordinatesLike, theta_ad: Array, q_guess: Array | None = None, *,
    tol: float = 1e-10, max_iter: int = 50,
) -> tuple[Array, Array]:
    """Equilibrium q_d with g_a(q_d) = θ_ad and its holding input u_ff, by Newton's method.

    For m < n the n equations g_a(q) = θ_ad, [∂U_θ/∂θ]_u(q) = 0 are solved in the equivalent, inverse-free
    form of the statics with the input as unknown (n + m equations in (q, u)):

        ∇U(q) − A(q) u = 0,   g(q) − θ_ad = 0,

    equivalent because A = J_hᵀ S (power invariance): A u = ∇U ⇔ J_h^{-T}∇U = (u; 0), i.e. u = [∂U_θ/∂θ]_a
    and [∂U_θ/∂θ]_u = 0. It needs no J_h⁻¹, so it also works where J_h is singular (straight rods). The
    Jacobian [[∇²U − ∂(Au)/∂q, −A], [Aᵀ, 0]] uses central differences for the first block and J_g = Aᵀ.
    The initial guess is projected first, q₀ = h⁻¹(θ_ad, θ_u(q_guess)) (default guess q*; q_guess itself if
    that inverse fails), u₀ = A(q₀)⁺∇U(q₀). Residual rows are scaled by |∇U| + |Au| + |∇²U|·widths and by
    |θ_ad| + the variation of g across the domain, so ``tol`` is relative.
    For m ≥ n: q_d = h⁻¹(θ_ad) (first n components when m > n) and u_ff from :func:`feedforward`.

    Returns
    -------
    q_d : (n,) array
    u_ff : (m,) array

    Raises
    ------
    EquilibriumError
    """
    n, m, n_a = system.n, system.m, n_actuated(system)
    theta_ad = np.asarray(theta_ad, dtype=float).reshape(-1)
    guess = np.asarray(system.reference if q_guess is None else q_guess, dtype=float)
    theta0 = np.asarray(coords.h(guess), dtype=float).copy()
    theta0[:n_a] = theta_ad[:n_a]
    try:
        q0 = np.asarray(coords.h_inverse(theta0, guess), dtype=float)
    except (RuntimeError, np.linalg.LinAlgError):
        if n_a == n:
            raise
        q0 = guess.copy()
    if n_a == n:
        return q0, feedforward(system, coords, q0)
    width = domain_scale(system.domain)
    step = default_fd_step(width)
    A0 = actuation_matrix(system, q0)
    gradU0 = potential_gradient(system, q0)
    u0 = np.linalg.lstsq(A0, gradU0, rcond=None)[0]
    F_ref = np.abs(gradU0) + np.abs(A0 @ u0) + np.abs(potential_hessian(system, q0)) @ width
    F_ref = np.where(F_ref > 0, F_ref, 1.0)
    th_ref = np.abs(theta_ad[:m]) + np.abs(A0.T) @ width
    th_ref = np.where(th_ref > 0, th_ref, 1.0)

    def fun(x: Array) -> tuple[Array, Array]:
        q, u = x[:n], x[n:]
        A = actuation_matrix(system, q)
        rf = (potential_gradient(system, q) - A @ u) / F_ref
        rg = (np.asarray(coords.y(q), dtype=float)[:m] - theta_ad[:m]) / th_ref
        Kq = fd_jacobian(lambda z: potential_gradient(system, z) - actuation_matrix(system, z) @ u, q, step)
        J = np.block([[Kq / F_ref[:, None], -A / F_ref[:, None]], [A.T / th_ref[:, None], np.zeros((m, m))]])
        return np.concatenate([rf, rg]), J

    x = _newton(fun, np.concatenate([q0, u0]), tol, max_iter, f"equilibrium for theta_ad = {theta_ad.tolist()}")
    return x[:n], x[n:]


def equilibrium_from_inputs(
    system: System, u: Array, q_guess: Array | None = None, *, tol: float = 1e-10, max_iter: int = 50
) -> Array:
    """q solving the statics ∇U(q) = A(q) u (n equations), by Newton's method from q_guess (default q*).

    Residual scaled by |∇U| + |A u| + (variation of ∇U − A u across the domain).
    """
    u = np.asarray(u, dtype=float).reshape(system.m)
    q0 = np.asarray(system.reference if q_guess is None else q_guess, dtype=float)
    width = domain_scale(system.domain)
    step = default_fd_step(width)
    f = lambda x: potential_gradient(system, x) - actuation_matrix(system, x) @ u  # noqa: E731
    J0 = fd_jacobian(f, q0, step)
    ref = np.abs(potential_gradient(system, q0)) + np.abs(actuation_matrix(system, q0) @ u) + np.abs(J0) @ width
    ref = np.where(ref > 0, ref, 1.0)

    def fun(q: Array) -> tuple[Array, Array]:
        return f(q) / ref, fd_jacobian(f, q, step) / ref[:, None]

    return _newton(fun, q0, tol, max_iter, f"equilibrium for u = {u.tolist()}")


def make_target(
    system: System, coords: CoordinatesLike, step: Mapping[str, Any], q_guess: Array | None = None
) -> ScheduledTarget:
    """One schedule step ``{t, theta_a | q_d | u [, q_guess]}`` → :class:`ScheduledTarget`.

    - ``theta_a`` (m,): θ_ad directly; q_d from :func:`equilibrium_from_theta`.
    - ``u`` (m,): q_d from the statics ∇U(q) = A(q)u; θ_ad = g(q_d).
    - ``q_d`` (n,): θ_ad = g(q_d); θ_ud, the stored ``q_d`` and u_ff are those of the equilibrium reached for
      that θ_ad (what (23)-(24) converge to), the requested q is kept in ``q_requested`` with its
      ``equilibrium_residual`` (is ∇U(q_d) in range A(q_d)?).

    θ_ud = θ_u(q_d); u_ff is the holding input of the solve (= [∂U_θ/∂θ]_a of :func:`feedforward`).
    """
    step = to_plain(step)
    keys = [k for k in ("theta_a", "q_d", "u") if k in step]
    t = float(step.get("t", 0.0))
    if len(keys) != 1:
        raise ConfigError(f"schedule step at t = {t}: give exactly one of theta_a, q_d, u (got {keys or 'none'})")
    kind = keys[0]
    n, m, n_a = system.n, system.m, n_actuated(system)
    if step.get("q_guess") is not None:
        q_guess = config_vector(step["q_guess"], n, f"schedule step t = {t}: q_guess")
    q_req = u_req = None
    if kind == "theta_a":
        theta_ad = config_vector(step["theta_a"], m, f"schedule step t = {t}: theta_a")
        q_d, u_ff = equilibrium_from_theta(system, coords, theta_ad, q_guess)
    elif kind == "u":
        u_req = config_vector(step["u"], m, f"schedule step t = {t}: u")
        q_d = equilibrium_from_inputs(system, u_req, q_guess)
        theta_ad = np.asarray(coords.y(q_d), dtype=float)[:m]
        # the given input holds q_d; for m ≤ n it is also [∂U_θ/∂θ]_a (tested), unique
        u_ff = u_req.copy()
    else:
        q_req = config_vector(step["q_d"], n, f"schedule step t = {t}: q_d")
        theta_ad = np.asarray(coords.y(q_req), dtype=float)[:m]
        q_d, u_ff = equilibrium_from_theta(system, coords, theta_ad, q_req)
    if kind == "theta_a" and m > n:  # the other actuation coordinates follow from q_d: must agree
        y_d = np.asarray(coords.y(q_d), dtype=float)[:m]
        scale = _theta_scale(system, coords, q_d)
        if y_d.shape != theta_ad.shape or np.any(np.abs(y_d - theta_ad) > 1e-8 * (np.abs(theta_ad) + np.max(scale))):
            raise ConfigError(f"schedule step t = {t}: theta_a = {theta_ad.tolist()} is not reachable (overactuated: "
                             f"the first {n} components give g(q_d) = {y_d.tolist()})")
    theta_ud = np.asarray(coords.h(q_d), dtype=float)[n_a:]
    residual = range_residual(system, q_req if q_req is not None else q_d)
    return ScheduledTarget(
        t_start=t, theta_ad=theta_ad, theta_ud=theta_ud, q_d=q_d, u_ff=u_ff,
        kind=kind, q_requested=q_req, u_requested=u_req, equilibrium_residual=residual,
    )


def build_schedule(system: System, coords: CoordinatesLike, steps: Sequence[Mapping[str, Any]]) -> Schedule:
    """Schedule from a config list of steps, e.g.
    ``[{t: 0.0, theta_a: [...]}, {t: 2.0, q_d: [...]}, {t: 4.0, u: [...]}]``.

    Steps are sorted by ``t``; the first must start at t = 0. Each step's Newton solve starts from the
    previous target's q_d (the first from q*), unless the step gives ``q_guess``.
    """
    steps = to_plain(steps)
    if not steps:
        raise ConfigError("schedule: needs at least one step")
    ordered = sorted(steps, key=lambda s: float(s.get("t", 0.0)))
    if float(ordered[0].get("t", 0.0)) != 0.0:
        raise ConfigError(f"schedule: the first step must start at t = 0, got t = {ordered[0].get('t')}")
    times = [float(s.get("t", 0.0)) for s in ordered]
    if len(set(times)) != len(times):
        raise ConfigError(f"schedule: two steps start at the same time ({times})")
    targets: list[ScheduledTarget] = []
    guess: Array | None = None
    for st in ordered:
        tg = make_target(system, coords, st, guess)
        targets.append(tg)
        guess = tg.q_d
    return Schedule(tuple(targets))


# --------------------------------------------------------------------------------------------------
# Gains
# --------------------------------------------------------------------------------------------------


def _matrix_gain(value: Any, m: int, name: str) -> Array:
    """Scalar → value·I_m, list of m → diag, m×m nested list → matrix."""
    arr = np.asarray(value, dtype=float)
    if arr.ndim == 0:
        return float(arr) * np.eye(m)
    if arr.shape == (m,):
        return np.diag(arr)
    if arr.shape == (m, m):
        return arr.copy()
    raise ConfigError(f"gain {name}: expected a scalar, {m} diagonal entries or an {m}x{m} matrix, got shape {arr.shape}")


@dataclass(frozen=True)
class GainSpec:
    """Parsed gains config (before ``auto`` is resolved).

    Attributes
    ----------
    K_P : (m, m) array or None
        None for ``k_p: auto``.
    K_D, K_I : (m, m) arrays
    gamma : float
    k_P_q, k_D_q : float or None
        Scalar gains of (25); None means "derive" (k_P_q = λ_min(K_P), k_D_q = λ_min(K_D)).
    auto_margin : float
        Relative margin of the auto rule (see :func:`auto_kp`).
    """

    K_P: Array | None
    K_D: Array
    K_I: Array
    gamma: float
    k_P_q: float | None
    k_D_q: float | None
    auto_margin: float


def parse_gains(gains_cfg: Mapping[str, Any], m: int) -> GainSpec:
    """Read the gains config.

    Keys (scalars mean multiples of I_m; a list of m numbers a diagonal; an m×m list a full matrix):

    ``k_p``
        K_P of (23)-(24) (N/m for tendons), or ``"auto"`` (default): (α + margin)·I, :func:`auto_kp`.
    ``k_d``
        K_D (N s/m), required.
    ``k_i``
        K_I of (24) (N/(m s)), default 0 (then no P-satI-D certificate is computed).
    ``gamma``
        γ of (24), default 1 (as in the paper).
    ``k_p_q``, ``k_d_q``
        Scalars k_P, k_D of the q-space PD+ (25); default λ_min(K_P), λ_min(K_D).
    ``auto_margin``
        Relative margin of ``k_p: auto``, default 0.5.

    Other keys are ignored (the config may be the whole controller group). OmegaConf containers are
    accepted (converted to plain Python first).
    """
    gains_cfg = to_plain(gains_cfg)
    if "k_d" not in gains_cfg or gains_cfg["k_d"] is None:
        raise ConfigError("gains: k_d is required (a scalar, a list of m or an m x m matrix)")
    kp = gains_cfg.get("k_p", "auto")
    K_P = None if (isinstance(kp, str) and kp == "auto") else _matrix_gain(kp, m, "k_p")
    K_D = _matrix_gain(gains_cfg["k_d"], m, "k_d")
    ki = gains_cfg.get("k_i")
    K_I = np.zeros((m, m)) if ki is None else _matrix_gain(ki, m, "k_i")
    gamma = float(gains_cfg.get("gamma", 1.0))
    if not gamma > 0:
        raise ConfigError(f"gains: gamma must be > 0, got {gamma}")
    kpq, kdq = gains_cfg.get("k_p_q"), gains_cfg.get("k_d_q")
    margin = float(gains_cfg.get("auto_margin", 0.5))
    if not margin > 0:
        raise ConfigError(f"gains: auto_margin must be > 0, got {margin}")
    return GainSpec(K_P, K_D, K_I, gamma, None if kpq is None else float(kpq), None if kdq is None else float(kdq),
                    margin)


def auto_kp(alpha: float, stiffness_scale: float, margin: float) -> float:
    """The ``auto`` rule: k_P = max(α, 0) + margin · max(|α|, s), K_P = k_P I.

    s is the typical effective stiffness at the actuation coordinates, the median over the samples of
    ‖U_au U_uu⁻¹ U_ua − U_aa‖₂ (units of K_P), so the margin stays meaningful when α ≈ 0 or α < 0 (an
    open-loop stable potential still gets a positive K_P).
    With margin = 0.5 and α > s this is K_P = 1.5 α I.
    """
    return max(alpha, 0.0) + margin * max(abs(alpha), stiffness_scale)


# --------------------------------------------------------------------------------------------------
# Linearized closed loops
# --------------------------------------------------------------------------------------------------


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


def input_kinds(system: System) -> tuple[tuple[str, ...], tuple[str, ...]]:
    """Names and kinds of the inputs: the actuators of a soft rod (``tendon`` / ``chamber``), else
    ``u1..um`` of kind ``input`` (generalized forces, no sign constraint)."""
    rod_fn = system.extras.get("rod") if system.extras else None
    if rod_fn is None:
        return tuple(f"u{j + 1}" for j in range(system.m)), ("input",) * system.m
    acts = rod_fn().actuators
    return tuple(str(a.name) for a in acts), tuple(str(a.kind) for a in acts)


def tip_distance(system: System, q_a: Array | None, q_b: Array) -> float:
    """‖p_tip(q_a) − p_tip(q_b)‖₂ (m) when the model has a ``tip_pose`` and q_a is given, else NaN."""
    tip = system.tip_pose
    if tip is None or q_a is None:
        return float("nan")
    pa = np.asarray(tip(np.asarray(q_a, dtype=float)), dtype=float)[:3, 3]
    pb = np.asarray(tip(np.asarray(q_b, dtype=float)), dtype=float)[:3, 3]
    return float(np.linalg.norm(pa - pb))


def gamma_bar(lin: Linearization, K_P: Array, K_D: Array, K_I: Array, gamma: float, *,
              decades: float = GAMMA_SCAN_DECADES, per_decade: int = GAMMA_SCAN_PER_DECADE,
              bisections: int = 40) -> tuple[float, Array]:
    """Smallest γ for which the linearized (24) is stable for every scanned γ' ≥ γ.

    γ is scanned on a log grid over [10^-decades γ_cfg, 10^decades γ_cfg] (``per_decade`` points per decade);
    the largest unstable grid point γ_u is followed by bisection in log γ between γ_u and the next grid
    point (final bracket ln(10)/per_decade · 2^-bisections in ln γ). Instability is abscissa ≥ 0. The
    abscissa tends to 0⁻ as γ → ∞ (the integral modes are ≈ −eig(Aᵀ K⁻¹ A K_I)/γ), so large γ is
    stabilizing, as in Cor. 2 (γ > γ̄).

    Returns
    -------
    gamma_bar : float
        The lower end of the range if stable everywhere on it (γ̄ is then at most that), inf if unstable at
        its upper end.
    grid : (k, 2) array
        Scanned (γ, spectral abscissa).
    """
    lo, hi = gamma * 10.0 ** (-decades), gamma * 10.0 ** decades
    gs = np.logspace(np.log10(lo), np.log10(hi), int(round(2 * decades * per_decade)) + 1)
    sa = np.array([spectral_abscissa(closed_loop_matrix(lin, K_P, K_D, K_I, g)) for g in gs])
    grid = np.column_stack([gs, sa])
    unstable = np.nonzero(sa >= 0.0)[0]
    if unstable.size == 0:
        return float(lo), grid
    k = int(unstable[-1])
    if k == gs.size - 1:
        return float("inf"), grid
    a, b = np.log(gs[k]), np.log(gs[k + 1])  # unstable at a, stable at b
    for _ in range(bisections):
        c = 0.5 * (a + b)
        if spectral_abscissa(closed_loop_matrix(lin, K_P, K_D, K_I, float(np.exp(c)))) >= 0.0:
            a = c
        else:
            b = c
    return float(np.exp(b)), grid


# --------------------------------------------------------------------------------------------------
# Closed-loop potential (Lyapunov function of (23))
# --------------------------------------------------------------------------------------------------


def shaped_potential(system: System, coords: CoordinatesLike, target: Target, K_P: Array, q: Array) -> float:
    """U_cl(q) = U(q) − u_ffᵀ(θ_a − θ_ad) + ½ θ̃_aᵀ K_P θ̃_a, θ_a = g(q) (J).

    V = ½ q̇ᵀM q̇ + U_cl satisfies V̇ = −q̇ᵀDq̇ − θ̇_aᵀK_Dθ̇_a under the PD+ (23) (power balance, with
    q̇ᵀ(½Ṁq̇ − c) = 0).
    """
    if system.potential is None:
        raise ConfigError(f"system {system.name!r} has no potential U(q)")
    theta_a = np.asarray(coords.y(q), dtype=float)[: system.m]
    e = target.theta_ad - theta_a
    return float(system.potential(np.asarray(q, dtype=float))) + float(target.u_ff @ e) + 0.5 * float(e @ K_P @ e)


# --------------------------------------------------------------------------------------------------
# Entry point
# --------------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class GainReport:
    """Outcome of :func:`select_gains` (all arrays, floats and strings: storable as HDF5 datasets/attrs).

    Attributes
    ----------
    schedule : Schedule
        Targets (:class:`ScheduledTarget`), T of them.
    gains : Gains
    kp_auto : bool
        K_P was chosen by the ``auto`` rule (:func:`auto_kp`).
    alpha : float
        Estimate of α = sup λ_max(U_au U_uu⁻¹ U_ua − U_aa) (units of K_P).
    alpha_argmax : (n,) array
        q where it was attained.
    alpha_source : {"sample", "target", "refined"}
    kp_margin : float
        λ_min(K_P) − α (> 0 is the gain condition of Cor. 2).
    stiffness_scale : float
        Median over samples of ‖U_au U_uu⁻¹ U_ua − U_aa‖₂ (units of K_P; used by the auto rule).
    cond22_min_eig, cond22_argmin : float, (n,) array
        min over samples (and targets) of λ_min(U_uu) and where (inf, q* when fully actuated).
    cond22_targets : (T,) array
        λ_min(U_uu) at each target.
    cond21_min_eig, cond21_argmin : float, (n,) array
        min over samples of λ_min(D(q)) (nan if the model has no damping matrix).
    samples : (N, n) array
        The domain samples (Latin hypercube, ``seed``).
    target_theta_hessian : (T, n, n) array
        ∇²_θU_θ at each q_d.
    equilibrium_residual : (T,) array
        ScheduledTarget.equilibrium_residual per target.
    pd_plus_abscissa : (T,) array
        Spectral abscissa of (23) linearized at each target.
    pd_plus_q_abscissa : (T,) array
        Spectral abscissa of (25) linearized at each target (with its k_P, k_D).
    sati_abscissa : (T,) array
        Spectral abscissa of (24) linearized at each target for the configured γ (nan if K_I = 0).
    gamma_bar : (T,) array
        Smallest stabilizing γ per target (:func:`gamma_bar`; nan if K_I = 0).
    gamma_range : (2,) array
        Scanned range of γ.
    tip_distance : (T,) array
        ‖p_tip(q_requested) − p_tip(q_d)‖ (m): how far the requested configuration is, at the tip, from the
        equilibrium with the same θ_ad (NaN without a requested q_d or a tip).
    input_names, input_kinds : (m,) tuples of str
        Inputs (:func:`input_kinds`); ``tendon`` inputs are tensions and only pull.
    negative_holding : (T, m) bool array
        Tendon inputs whose holding input u_ff is negative (the target cannot be held by pulling).
    tendon_stiffness : (T, m) array
        κ_i, eigenvalues of (Aᵀ K_U⁻¹ A)⁻¹ at each target (units of K_P; :func:`integral_rates`).
    integral_rates : (T, m) array
        Quasi-static decay rates λ_i of the integral modes of (24) (1/s, ascending; NaN if K_I = 0).
    rate_bound : float
        λ_max(K_P⁻¹K_I)/γ = k_I/(γ k_P) (1/s): no λ_i exceeds it when every κ_i ≥ 0 (nan if K_I = 0).
    settle_tolerance : float
        Requested |θ̃_a| (units of θ_a) for ``settle_time``.
    initial_error : (T,) array
        ‖θ_ad,i − θ_ad,i−1‖₂ (for the first target from θ_a(q0)): the error each step starts from.
    settle_time : (T,) array
        ln(initial_error / settle_tolerance) / λ_min (s), the quasi-static time to the tolerance.
    window : (T,) array
        How long each target is held in the schedule (s; the last until the horizon, inf without one).
    certificate : str
        Statement that these are numerical (sampled, local) certificates.
    violations : tuple of str
        Human-readable warnings (violated (21), (22), K_P ≤ α, γ ≤ γ̄, unstable linearizations...).
    notes : tuple of str
    """

    schedule: Schedule
    gains: Gains
    kp_auto: bool
    alpha: float
    alpha_argmax: Array
    alpha_source: str
    kp_margin: float
    stiffness_scale: float
    cond22_min_eig: float
    cond22_argmin: Array
    cond22_targets: Array
    cond21_min_eig: float
    cond21_argmin: Array
    samples: Array = field(repr=False)
    target_theta_hessian: Array = field(repr=False)
    equilibrium_residual: Array
    pd_plus_abscissa: Array
    pd_plus_q_abscissa: Array
    sati_abscissa: Array
    gamma_bar: Array
    gamma_range: Array
    tip_distance: Array
    input_names: tuple[str, ...]
    input_kinds: tuple[str, ...]
    negative_holding: Array
    tendon_stiffness: Array
    integral_rates: Array
    rate_bound: float
    settle_tolerance: float
    initial_error: Array
    settle_time: Array
    window: Array
    certificate: str
    violations: tuple[str, ...]
    notes: tuple[str, ...]

    def as_dict(self) -> dict[str, Any]:
        """Flat mapping name → numpy array, float, bool or str (for HDF5 datasets and attributes).

        Targets are stacked along a leading axis T: ``t_start`` (T,), ``theta_ad`` (T, m), ``theta_ud``
        (T, n − n_a), ``q_d`` (T, n), ``u_ff`` (T, m), ``q_requested`` (T, n) and ``u_requested`` (T, m) with
        NaN rows where not given, ``kind`` (T,) str; gains ``K_P``, ``K_D``, ``K_I`` (m, m), ``gamma``,
        ``k_P``, ``k_D``; ``violations`` and ``notes`` joined by newlines; every other field by its name.
        """
        tg = self.schedule.targets
        n, m = tg[0].q_d.size, tg[0].u_ff.size

        def opt(attr: str, size: int) -> Array:
            rows = [getattr(t, attr, None) for t in tg]
            return np.stack([np.full(size, np.nan) if r is None else np.asarray(r, dtype=float) for r in rows])

        out: dict[str, Any] = {
            "t_start": np.array([t.t_start for t in tg]),
            "theta_ad": np.stack([t.theta_ad for t in tg]),
            "theta_ud": np.stack([t.theta_ud for t in tg]),
            "q_d": np.stack([t.q_d for t in tg]),
            "u_ff": np.stack([t.u_ff for t in tg]),
            "q_requested": opt("q_requested", n),
            "u_requested": opt("u_requested", m),
            "kind": np.array([getattr(t, "kind", "theta_a") for t in tg], dtype=str),
            "K_P": self.gains.K_P, "K_D": self.gains.K_D, "K_I": self.gains.K_I,
            "gamma": float(self.gains.gamma), "k_P": float(self.gains.k_P), "k_D": float(self.gains.k_D),
            "violations": "\n".join(self.violations), "notes": "\n".join(self.notes),
        }
        for f in fields(self):
            if f.name not in ("schedule", "gains", "violations", "notes"):
                value = getattr(self, f.name)
                out[f.name] = np.array(value, dtype=str) if isinstance(value, tuple) else value
        return out


def _refine_alpha(system: System, coords: CoordinatesLike, box: Array, q0: Array, n_a: int,
                  max_evals: int) -> tuple[float, Array]:
    """Local maximization of λ_max(Schur) by bounded Nelder–Mead from q0 (derivative free: the
    objective comes from FD Hessians, whose noise would spoil FD gradients)."""
    bounds = [tuple(b) for b in box]

    def neg(q: Array) -> float:
        try:
            H = theta_hessian(system, coords, q)
            return -_lam_max(schur_matrix(H, n_a))
        except (np.linalg.LinAlgError, ValueError, RuntimeError):
            return np.inf

    width = domain_scale(box)
    res = scipy.optimize.minimize(neg, q0, method="Nelder-Mead", bounds=bounds,
                                  options={"maxfev": max_evals, "xatol": 1e-7 * float(np.min(width)),
                                           "fatol": 1e-12, "initial_simplex": np.vstack([q0, q0 + np.diag(0.02 * width)])})
    return -float(res.fun), np.asarray(res.x, dtype=float)


def select_gains(
    system: System,
    coords: CoordinatesLike,
    schedule_cfg: Sequence[Mapping[str, Any]] | Schedule,
    gains_cfg: Mapping[str, Any],
    samples: int = 256,
    seed: int = 0,
    refine: int | None = None,
    domain: Array | None = None,
    settle_tolerance: float = 1e-4,
    horizon: float | None = None,
    q0: Array | None = None,
) -> GainReport:
    """Targets, gains and the certificates of Corollary 2.

    Parameters
    ----------
    system : System
        With dynamics (M, D, ∇U).
    coords : Coordinates or SynthesisView
    schedule_cfg : list of steps (see :func:`build_schedule`) or a ready Schedule
    gains_cfg : mapping
        Keys of :func:`parse_gains` (``k_p``, ``k_d``, ``k_i``, ``gamma``, ``k_p_q``, ``k_d_q``, ``auto_margin``).
    samples : int
        Number N of Latin-hypercube samples of ``system.domain`` for (21), (22) and α.
    seed : int
        Seed of those samples.
    refine : int or None
        Max function evaluations of the local refinement of α (default min(40·n, 200); 0 disables it;
        each evaluation is one FD θ-Hessian, 2n gradient evaluations).
    domain : (n, 2) array, optional
        Box sampled for (21), (22) and α (default ``system.domain``). Use a smaller box when the model's
        domain contains singularities of J_h, near which ∇²_θU_θ (hence α) is unbounded.
    settle_tolerance : float
        |θ̃_a| (units of θ_a) whose quasi-static settling time is reported per target.
    horizon : float or None
        End time (s) of the schedule (the last target's window ends there); None: open-ended.
    q0 : (n,) array or None
        Initial configuration (default q*): the first step's error is θ_ad,1 − θ_a(q0).

    Returns
    -------
    GainReport
    """
    n, m, n_a = system.n, system.m, n_actuated(system)
    spec = parse_gains(gains_cfg, m)
    schedule = schedule_cfg if isinstance(schedule_cfg, Schedule) else build_schedule(system, coords, schedule_cfg)
    violations: list[str] = []
    notes: list[str] = []
    if m > n:
        notes.append("overactuated: theta = g_a (first n actuation coordinates); alpha and (22) refer to them, "
                     "u_ff is the minimum-norm holding input; the linearization of (24) has m - n zero "
                     "eigenvalues (integral directions in ker A(q_d) K_I, which do not move q), so its "
                     "spectral abscissa is 0 at best")

    box = np.asarray(system.domain if domain is None else domain, dtype=float)
    Q = sample_box(box, samples, seed=seed, method="lhs")
    T = len(schedule.targets)
    # --- Hessians, (22), α over samples and targets
    alpha, alpha_q, alpha_src = -np.inf, np.asarray(system.reference, float).copy(), "sample"
    c22, c22_q = np.inf, np.asarray(system.reference, float).copy()
    norms: list[float] = []
    for q in Q:
        try:
            H = theta_hessian(system, coords, q)
        except np.linalg.LinAlgError:
            notes.append(f"J_h singular at sample q = {q.tolist()}; skipped")
            continue
        lu = _lam_min(H[n_a:, n_a:])
        if lu < c22:
            c22, c22_q = lu, q.copy()
        try:
            Sq = schur_matrix(H, n_a)
            a = _lam_max(Sq)
            norms.append(float(np.linalg.norm(Sq, 2)))
        except np.linalg.LinAlgError:
            a = np.inf
        if a > alpha:
            alpha, alpha_q = a, q.copy()
    target_H = np.stack([theta_hessian(system, coords, tg.q_d) for tg in schedule.targets])
    c22_t = np.array([_lam_min(H[n_a:, n_a:]) for H in target_H])
    for tg, H, lu in zip(schedule.targets, target_H, c22_t):
        if lu < c22:
            c22, c22_q = float(lu), tg.q_d.copy()
        a = _lam_max(schur_matrix(H, n_a))
        if a > alpha:
            alpha, alpha_q, alpha_src = a, tg.q_d.copy(), "target"
    max_evals = min(40 * n, 200) if refine is None else int(refine)
    if max_evals > 0 and np.isfinite(alpha):
        a_ref, q_ref = _refine_alpha(system, coords, box, alpha_q, n_a, max_evals)
        if a_ref > alpha:
            H_ref, H_err = theta_hessian(system, coords, q_ref, with_error=True)
            rel = float(np.max(H_err) / max(float(np.max(np.abs(H_ref))), np.finfo(float).tiny))
            if rel <= HESSIAN_RTOL:
                alpha, alpha_q, alpha_src = a_ref, q_ref, "refined"
            else:
                violations.append(f"local refinement of alpha reached q = {np.round(q_ref, 6).tolist()} where the FD "
                                  f"theta-Hessian is unreliable (relative error {rel:.2g}; near a singularity of J_h?) "
                                  f"with alpha = {a_ref:.4g}: alpha may be unbounded on this domain; kept the sampled "
                                  f"{alpha:.6g}; sample a smaller domain")
    cond_arg = float(np.linalg.cond(np.asarray(coords.h_jacobian(alpha_q), dtype=float)))
    if not np.isfinite(alpha) or cond_arg > 1e6:
        violations.append(f"alpha = {alpha:.4g} attained where J_h is (nearly) singular (cond {cond_arg:.3g} at q = "
                          f"{np.round(alpha_q, 6).tolist()}): the theta-Hessian is unbounded on this domain; "
                          "sample a smaller domain")
    if n_a < n and c22 <= 0:
        violations.append(f"condition (22) violated: lambda_min(U_uu) = {c22:.4g} <= 0 at q = {np.round(c22_q, 6).tolist()}"
                          " (alpha is then not a valid bound)")
    bad_t = [i for i, v in enumerate(c22_t) if v <= 0]
    if n_a < n and bad_t:
        violations.append(f"condition (22) violated at target(s) {bad_t}")
    stiff = float(np.median(norms)) if norms else 1.0

    # --- (21) D ≻ 0 over samples
    c21, c21_q = np.nan, np.asarray(system.reference, float).copy()
    if system.damping_matrix is not None:
        c21 = np.inf
        for q in Q:
            d = _lam_min(np.asarray(system.damping_matrix(q), dtype=float))
            if d < c21:
                c21, c21_q = d, q.copy()
        if c21 <= 0:
            violations.append(f"condition (21) violated: lambda_min(D) = {c21:.4g} <= 0 at q = {np.round(c21_q, 6).tolist()}")
    else:
        notes.append("no damping_matrix: condition (21) not checked")

    # --- gains
    kp_auto = spec.K_P is None
    K_P = auto_kp(alpha, stiff, spec.auto_margin) * np.eye(m) if kp_auto else spec.K_P
    assert K_P is not None
    if kp_auto:
        notes.append(f"K_P auto: k_P = max(alpha, 0) + {spec.auto_margin} * max(|alpha|, stiffness scale "
                     f"{stiff:.4g}) = {K_P[0, 0]:.6g}")
    for name, K in (("K_P", K_P), ("K_D", spec.K_D)):
        if not np.allclose(K, K.T) or _lam_min(K) <= 0:
            violations.append(f"{name} is not symmetric positive definite (Cor. 2 requires {name} > 0)")
    kp_margin = _lam_min(K_P) - alpha
    if kp_margin <= 0:
        violations.append(f"K_P > alpha I violated: lambda_min(K_P) = {_lam_min(K_P):.6g} <= alpha = {alpha:.6g} "
                          f"(attained at q = {np.round(alpha_q, 6).tolist()}); the shaped potential is not convex and "
                          "the closed loop may have other equilibria")
    has_i = bool(np.any(spec.K_I != 0))
    if has_i and (not np.allclose(spec.K_I, spec.K_I.T) or _lam_min(spec.K_I) <= 0):
        violations.append("K_I is not symmetric positive definite (Cor. 2 requires K_I > 0)")
    k_P_q = spec.k_P_q if spec.k_P_q is not None else _lam_min(K_P)
    k_D_q = spec.k_D_q if spec.k_D_q is not None else _lam_min(spec.K_D)
    gains = Gains(K_P=K_P, K_D=spec.K_D, K_I=spec.K_I, gamma=spec.gamma, k_P=float(k_P_q), k_D=float(k_D_q))

    # --- linearized closed loops per target
    resid = np.array([getattr(tg, "equilibrium_residual", range_residual(system, tg.q_d)) for tg in schedule.targets])
    pd_sa, pdq_sa = np.empty(T), np.empty(T)
    sat_sa, gbar = np.full(T, np.nan), np.full(T, np.nan)
    lins = [linearize(system, tg.q_d, tg.u_ff) for tg in schedule.targets]
    for i, tg in enumerate(schedule.targets):
        lin = lins[i]
        pd_sa[i] = spectral_abscissa(closed_loop_matrix(lin, K_P, spec.K_D))
        pdq_sa[i] = spectral_abscissa(q_pd_matrix(lin, gains.k_P, gains.k_D))
        if pd_sa[i] >= 0:
            violations.append(f"target {i + 1}: PD+ (23) linearization unstable (spectral abscissa {pd_sa[i]:.4g})")
        if has_i:
            sat_sa[i] = spectral_abscissa(closed_loop_matrix(lin, K_P, spec.K_D, spec.K_I, spec.gamma))
            gbar[i], _ = gamma_bar(lin, K_P, spec.K_D, spec.K_I, spec.gamma)
            if not sat_sa[i] < 0:
                violations.append(f"target {i + 1}: P-satI-D (24) linearization unstable for gamma = {spec.gamma:.4g} "
                                  f"(spectral abscissa {sat_sa[i]:.4g}; gamma_bar = {gbar[i]:.4g})")
        q_req = getattr(tg, "q_requested", None)
        if q_req is not None and resid[i] > 1e-6:
            notes.append(f"target {i + 1}: requested q_d is not an equilibrium (relative residual of grad U outside "
                         f"range A: {resid[i]:.3g}); (23)-(24) regulate to the equilibrium with the same theta_ad")
    # --- how far the requested q_d are from equilibria; holding inputs that would push a tendon
    names, kinds = input_kinds(system)
    tipd = np.array([tip_distance(system, getattr(tg, "q_requested", None), tg.q_d) for tg in schedule.targets])
    tendon = np.array([k == "tendon" for k in kinds])
    neg = np.stack([tendon & (tg.u_ff < 0) for tg in schedule.targets])
    for i, tg in enumerate(schedule.targets):
        if np.isfinite(tipd[i]):
            notes.append(f"target {i + 1}: the tip of the requested q_d is {tipd[i]:.3g} m from the tip of the "
                         "equilibrium with the same theta_ad")
        if np.any(neg[i]):
            bad = ", ".join(f"{names[j]} = {tg.u_ff[j]:.3g}" for j in np.nonzero(neg[i])[0])
            notes.append(f"target {i + 1}: negative holding tension(s) {bad}: tendons only pull, so this equilibrium "
                         "cannot be held by tendon tensions")
    # --- quasi-static integral rates of (24) (see integral_rates) and the time to the tolerance
    kap, rates = np.full((T, m), np.nan), np.full((T, m), np.nan)
    bound = rate_bound(K_P, spec.K_I, spec.gamma) if has_i else float("nan")
    starts = np.array([tg.t_start for tg in schedule.targets])
    ends = np.append(starts[1:], np.inf if horizon is None else float(horizon))
    window = ends - starts
    q_start = np.asarray(system.reference if q0 is None else q0, dtype=float)
    prev = np.asarray(coords.y(q_start), dtype=float)[:m]
    e0, t_settle = np.empty(T), np.full(T, np.nan)
    for i, tg in enumerate(schedule.targets):
        e0[i] = float(np.linalg.norm(tg.theta_ad - prev))
        prev = tg.theta_ad
        if not has_i:
            continue
        rates[i], kap[i] = integral_rates(lins[i], K_P, spec.K_I, spec.gamma)
        t_settle[i] = settle_time(e0[i], settle_tolerance, float(rates[i][0]))
        if np.min(kap[i]) < 0:
            notes.append(f"target {i + 1}: tendon-space stiffness kappa_min = {np.min(kap[i]):.4g} < 0 (open loop "
                         "unstable there): the integral rates may exceed k_I/(gamma k_P)")
        if t_settle[i] > window[i]:
            notes.append(f"target {i + 1}: its window ({window[i]:.3g} s) is shorter than the quasi-static time "
                         f"{t_settle[i]:.3g} s for |theta_a error| to fall from {e0[i]:.3g} to {settle_tolerance:.3g} "
                         f"(slowest integral rate {rates[i][0]:.4g} 1/s, bound k_I/(gamma k_P) = {bound:.4g} 1/s)")
    if not has_i:
        notes.append("k_i not given: no P-satI-D (24) certificate")
    gr = np.array([spec.gamma * 10.0 ** (-GAMMA_SCAN_DECADES), spec.gamma * 10.0 ** GAMMA_SCAN_DECADES])
    return GainReport(
        schedule=schedule, gains=gains, kp_auto=kp_auto, alpha=float(alpha), alpha_argmax=alpha_q,
        alpha_source=alpha_src, kp_margin=float(kp_margin), stiffness_scale=stiff,
        cond22_min_eig=float(c22), cond22_argmin=c22_q, cond22_targets=c22_t,
        cond21_min_eig=float(c21), cond21_argmin=c21_q, samples=Q, target_theta_hessian=target_H,
        equilibrium_residual=resid, pd_plus_abscissa=pd_sa, pd_plus_q_abscissa=pdq_sa,
        sati_abscissa=sat_sa, gamma_bar=gbar, gamma_range=gr, tip_distance=tipd, input_names=names,
        input_kinds=kinds, negative_holding=neg, tendon_stiffness=kap, integral_rates=rates, rate_bound=bound,
        settle_tolerance=float(settle_tolerance), initial_error=e0, settle_time=t_settle, window=window,
        certificate=CERTIFICATE_TEXT,
        violations=tuple(violations), notes=tuple(notes),
    )


__all__ = [
    "CERTIFICATE_TEXT", "GAIN_KEYS", "EquilibriumError", "GainReport", "GainSpec", "Linearization",
    "ScheduledTarget", "actuation_matrix", "auto_kp", "build_schedule", "closed_loop_matrix", "config_vector",
    "equilibrium_from_inputs", "equilibrium_from_theta", "feedforward", "gamma_bar", "input_kinds", "input_stiffness",
    "integral_rates", "rate_bound", "settle_time", "tip_distance",
    "linearize", "make_target", "n_actuated", "parse_gains", "potential_gradient", "potential_hessian",
    "q_pd_matrix", "range_residual", "schur_matrix", "select_gains", "shaped_potential", "spectral_abscissa",
    "theta_gradient", "theta_hessian",
]

"""The potential of a `System` in q and in the coordinates θ = h(q) (Sec. IV, Property 2), as plain arrays.

Notation (paper, Property 2 and Sec. VII): θ = h(q) = (θ_a, θ_u), θ_a = g(q) (m components, n_a = min(n, m)
of them in θ), U_θ(θ) = U(h⁻¹(θ)) the potential in actuation coordinates, S = (I; 0) and

    G(q) := ∂U_θ/∂θ |_{θ = h(q)} = J_h(q)^{-T} ∇U(q)                       (Property 2)
    ∇²_θ U_θ |_{θ = h(q)} = (∂G/∂q)(q) · J_h(q)^{-1}                         (chain rule: ∂G/∂q = ∇²_θU_θ J_h)

Differentiating G = J_h^{-T}∇U once more (∂J_h^{-T}/∂q_j = −J_h^{-T} (∂J_h/∂q_j)ᵀ J_h^{-T}) gives the closed form

    ∇²_θ U_θ |_{θ = h(q)} = J_h^{-T} (∇²U(q) − Σ_k G_k ∇²h_k(q)) J_h^{-1},                   (chain rule)

used when the model gives ∇²U (``System.potential_hessian``; with ∇U from the same pass when it has
``System.potential_derivatives``) and the coordinates give Σ_k G_k ∇²h_k
(:meth:`~collocate.theory.coordinate_maps.Coordinates.h_curvature`: for y with J_y = Aᵀ it is ∂(A G_a)/∂q,
``System.input_stiffness``; θ_u of eq. (11) is linear; J_h and the ∇²h_k together from one evaluation of the
model when the coordinates have :meth:`~collocate.theory.coordinate_maps.Coordinates.h_derivatives`).
Otherwise the Hessian is computed at any q (not only
equilibria) by central finite differences of G in q, step h_k = ε^{1/3}·(domain width of q_k): error
≈ h²|∂³G|/6 + ε|G|/h, i.e. relative ~1e-10 for smooth models (:func:`theta_hessian` can return the estimate
of :func:`collocate.core.numeric.fd_jacobian_with_error`). :func:`theta_hessians` gives the same matrices for
a stack of samples (the certificate's survey), with the solves with J_h^T stacked.
Its Schur complement U_au U_uu⁻¹ U_ua − U_aa (:func:`schur_matrix`) is the matrix whose sup of λ_max is the
α of Corollary 2 (:mod:`collocate.control.certificate`).

Everything here works on any :class:`~collocate.core.system.System` with a potential and any object with the
coordinate methods of :class:`CoordinatesLike`; nothing branches on the kind of model.
"""

from __future__ import annotations

from typing import Any, Protocol

import numpy as np

from collocate.core.numeric import default_fd_step, domain_scale, fd_jacobian, fd_jacobian_with_error
from collocate.core.settings import ConfigError
from collocate.core.system import System

Array = np.ndarray


class CoordinatesLike(Protocol):
    """What gain selection needs of the coordinates (Coordinates or SynthesisView)."""

    def y(self, q: Array) -> Array: ...

    def h(self, q: Array) -> Array: ...

    def h_jacobian(self, q: Array) -> Array: ...  # q (n,) → (n, n), or (N, n) → (N, n, n) (theta_hessians)

    def h_inverse(self, theta: Array, q_guess: Array | None = None, **kw: Any) -> Array: ...

    def h_curvature(self, q: Array, w: Array) -> Array | None: ...

    def h_derivatives(self, q: Array) -> tuple[Array, Array] | None: ...  # (J_h, ∇²h_k of θ_a) in one pass


def potential_gradient(system: System, q: Array) -> Array:
    """∇U(q), shape (n,): ``System.potential_gradient``, else the bias of the dynamics at rest.

    At q̇ = 0 the bias c(q, 0) + ∇U(q) + ∂F/∂q̇(q, 0) reduces to ∇U(q) (c is quadratic in q̇ and a
    dissipation function has zero gradient at rest).
    """
    q = np.asarray(q, dtype=float)
    if system.potential_gradient is not None:
        return np.asarray(system.potential_gradient(q), dtype=float).reshape(system.n)
    if system.dynamics is None:
        raise ConfigError(f"system {system.name!r} has neither a potential gradient nor dynamics")
    return np.asarray(system.dynamics(q, np.zeros_like(q)).bias, dtype=float).reshape(system.n)


def actuation_matrix(system: System, q: Array) -> Array:
    """A(q), shape (n, m)."""
    return np.asarray(system.actuation_matrix(np.asarray(q, dtype=float)), dtype=float).reshape(system.n, system.m)


def actuation_matrices(system: System, Q: Array) -> Array:
    """A at each row of Q (k, n), shape (k, n, m): ``System.actuation_matrices`` in one call when the model has
    it (the same numbers as row by row), else :func:`actuation_matrix` per row."""
    Q = np.asarray(Q, dtype=float).reshape(-1, system.n)
    if system.actuation_matrices is not None:
        return np.asarray(system.actuation_matrices(Q), dtype=float).reshape(len(Q), system.n, system.m)
    if not len(Q):
        return np.zeros((0, system.n, system.m))
    return np.stack([actuation_matrix(system, q) for q in Q])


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

    Closed form J_h^{-T}(∇²U − Σ_k G_k ∇²h_k)J_h^{-1} (module docstring) when the system has
    ``potential_hessian`` and the coordinates a curvature (:func:`_theta_hessian_analytic`); otherwise
    H = (∂G/∂q) J_h⁻¹ with G of :func:`theta_gradient` differentiated by central differences (step
    ε^{1/3} × domain width). Either is symmetrized (the exact Hessian is symmetric).

    Returns
    -------
    H : (n, n) array
    err : (n, n) array, only with ``with_error``
        Entrywise error estimate of H: the Richardson difference plus round-off bound mapped through J_h⁻¹ (FD),
        or the round-off bound ε·cond(J_h)²·|H| of the two solves with J_h (closed form).
    """
    q = np.asarray(q, dtype=float)
    analytic = _theta_hessian_analytic(system, coords, q)
    if analytic is not None:
        H, Jh = analytic
        if not with_error:
            return H
        cond = float(np.linalg.cond(Jh))
        return H, np.finfo(float).eps * cond**2 * np.abs(H) + np.finfo(float).eps * float(np.max(np.abs(H)))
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


def _theta_hessian_analytic(system: System, coords: CoordinatesLike, q: Array) -> tuple[Array, Array] | None:
    """(∇²_θU_θ, J_h) at h(q) in closed form, or None when ∇²U or Σ_k G_k ∇²h_k is not available.

    Raises ``np.linalg.LinAlgError`` where J_h is singular, like the finite-difference path.
    """
    if system.potential_hessian is None:
        return None
    derivs = coords.h_derivatives(q)
    Jh = np.asarray(coords.h_jacobian(q), dtype=float) if derivs is None else derivs[0]
    grad, hess = _gradient_and_hessian(system, q)
    G = np.linalg.solve(Jh.T, grad)
    curv = coords.h_curvature(q, G) if derivs is None else _curvature(G, derivs[1])
    if curv is None:
        return None
    inner = hess - curv
    X = np.linalg.solve(Jh.T, inner)  # J_h^{-T} (∇²U − Σ G_k ∇²h_k)
    H = np.linalg.solve(Jh.T, X.T).T  # ... J_h^{-1}
    return 0.5 * (H + H.T), Jh


def theta_hessians(system: System, coords: CoordinatesLike, Q: Array) -> tuple[Array, Array]:
    """∇²_θU_θ at θ = h(q) for every sample q of Q (N, n), as :func:`theta_hessian` gives it for each.

    In closed form the three solves with J_h^T (G, then both sides of ∇²U − Σ G_k ∇²h_k) are stacked over the
    samples (one LAPACK call each instead of N); ∇²U, ∇U and the curvature stay one call per sample into the
    model. Samples where J_h is singular, and models without the closed form, go through :func:`theta_hessian`
    one at a time.

    Returns
    -------
    H : (N, n, n) array
        NaN where J_h is singular.
    ok : (N,) bool array
        False where J_h is singular (``np.linalg.LinAlgError``).
    """
    Q = np.asarray(Q, dtype=float).reshape(-1, system.n)
    stacked = _theta_hessians_stacked(system, coords, Q) if system.potential_hessian is not None else None
    if stacked is not None:
        return stacked, np.ones(len(Q), dtype=bool)
    H, ok = np.full((len(Q), system.n, system.n), np.nan), np.ones(len(Q), dtype=bool)
    for i, q in enumerate(Q):
        try:
            H[i] = theta_hessian(system, coords, q)
        except np.linalg.LinAlgError:
            ok[i] = False
    return H, ok


def _theta_hessians_stacked(system: System, coords: CoordinatesLike, Q: Array) -> Array | None:
    """The closed form of :func:`_theta_hessian_analytic` over the samples Q (N, n) with stacked solves; None
    when some J_h is singular or the curvature is not available (the caller then goes sample by sample)."""
    h_derivs = [coords.h_derivatives(q) for q in Q]
    one_pass = all(d is not None for d in h_derivs)
    Jh = np.stack([d[0] for d in h_derivs]) if one_pass else np.asarray(coords.h_jacobian(Q), dtype=float)  # type: ignore[index]
    JhT = np.swapaxes(Jh.reshape(len(Q), system.n, system.n), 1, 2)
    derivs = [_gradient_and_hessian(system, q) for q in Q]
    grad = np.stack([d[0] for d in derivs])
    try:
        G = np.linalg.solve(JhT, grad[..., None])[..., 0]
    except np.linalg.LinAlgError:
        return None
    curv = ([_curvature(g, d[1]) for g, d in zip(G, h_derivs)] if one_pass  # type: ignore[index]
            else [coords.h_curvature(q, g) for q, g in zip(Q, G)])
    if any(c is None for c in curv):
        return None
    inner = np.stack([d[1] for d in derivs]) - np.stack(curv)
    X = np.linalg.solve(JhT, inner)  # J_h^{-T} (∇²U − Σ G_k ∇²h_k)
    H = np.swapaxes(np.linalg.solve(JhT, np.swapaxes(X, 1, 2)), 1, 2)  # ... J_h^{-1}
    return 0.5 * (H + np.swapaxes(H, 1, 2))


def _curvature(G: Array, hessians: Array) -> Array:
    """Σ_k G_k ∇²h_k over the actuated components (``hessians`` (n_a, n, n) from ``h_derivatives``; θ_u is
    linear), shape (n, n); one call per sample in both the single and the stacked path (same bits)."""
    return np.einsum("k,kij->ij", G[: hessians.shape[0]], hessians)


def _gradient_and_hessian(system: System, q: Array) -> tuple[Array, Array]:
    """(∇U(q), ∇²U(q)) of a model with ``potential_hessian``: one call of ``System.potential_derivatives`` when
    the model has it (one compiled pass for a GVS rod), else the gradient and the Hessian separately."""
    if system.potential_derivatives is not None:
        grad, hess = system.potential_derivatives(q)
    else:
        grad, hess = potential_gradient(system, q), system.potential_hessian(q)  # type: ignore[misc]
    return np.asarray(grad, dtype=float).reshape(system.n), np.asarray(hess, dtype=float)


def potential_hessian(system: System, q: Array) -> Array:
    """∇²U(q) in q coordinates, shape (n, n): ``System.potential_hessian``, else central differences of ∇U
    (symmetrized)."""
    q = np.asarray(q, dtype=float)
    if system.potential_hessian is not None:
        return np.asarray(system.potential_hessian(q), dtype=float)
    step = default_fd_step(domain_scale(system.domain))
    H = fd_jacobian(lambda x: potential_gradient(system, x), q, step)
    return 0.5 * (H + H.T)


def input_stiffness(system: System, q: Array, u: Array) -> Array:
    """∂(A(q) u)/∂q = Σ_j ∂a_j/∂q u_j at fixed u, shape (n, n): ``System.input_stiffness``, else central
    differences."""
    u = np.asarray(u, dtype=float)
    q = np.asarray(q, dtype=float)
    if system.input_stiffness is not None:
        return np.asarray(system.input_stiffness(q, u), dtype=float)
    step = default_fd_step(domain_scale(system.domain))
    return fd_jacobian(lambda x: actuation_matrix(system, x) @ u, q, step)


def schur_matrix(H: Array, n_a: int) -> Array:
    """U_au U_uu⁻¹ U_ua − U_aa of a θ-Hessian H, shape (n_a, n_a) (−U_aa when fully actuated)."""
    Haa, Hau, Huu = H[:n_a, :n_a], H[:n_a, n_a:], H[n_a:, n_a:]
    if Huu.size == 0:
        return -Haa
    S = Hau @ np.linalg.solve(Huu, Hau.T) - Haa
    return 0.5 * (S + S.T)

"""Analytic second derivatives of a linear-basis GVS rod: ∇²U(q) and the input stiffness ∂(A(q) u)/∂q.

What the certificate of Cor. 2, the linearizations and the solver's Jacobian need (``System.potential_hessian``,
``System.input_stiffness``, ``System.actuation_jacobian``, ``System.bias_velocity_jacobian``,
``System.inverse_dynamics_jacobian``), in place of finite differences:

- ∇²U = K + ∇²U_g: the elastic part is the constant K = ∫ Φᵀ Σ Φ dX, gravity's Hessian comes from the
  recursive kinematics differentiated once more (compiled: :mod:`collocate.soft.kernel_hessian`);
- ∂(A u)/∂q at fixed u: A(q) u = Σ_p c_p Φ_pᵀ φ_a(ξ_p) over the actuation quadrature points (c_p = Σ_i W_ip s_i u_i,
  s_i the sign convention of `collocate.soft.routing`), with φ_a = (d̃ t; t), t = τ/‖τ‖ and
  τ = ν + d' − d̃ k (eq. (19)). With B_p = [−d̃_p, I₃] (∂τ/∂ξ) and ∂t/∂τ = (I − t tᵀ)/‖τ‖,

      ∂φ_a/∂ξ = B_pᵀ (I − t tᵀ) B_p / ‖τ‖,   ∂(A u)/∂q = Σ_p (c_p/‖τ_p‖) (B_p Φ_p)ᵀ (I − t_p t_pᵀ) (B_p Φ_p),

  symmetric, as it must be (A = ∇y, so ∂(A u)/∂q = Σ_i u_i ∇²y_i).

Only linear bases have these (a nonlinear strain map would add ∂J_φ/∂q terms): the factory leaves the
``System`` fields None otherwise, and :mod:`collocate.theory.potential` falls back to finite differences.
"""

from __future__ import annotations

import numpy as np

from collocate.soft.rod import Rod
from collocate.soft.routing import wrench_and_length

Array = np.ndarray


def potential_derivatives(rod: Rod, q: Array) -> tuple[Array, Array]:
    """(∇U(q), ∇²U(q)) = (K q + ∇U_g, K + ∇²U_g) from one pass of the compiled recursion, (n,) in J per unit q
    and (n, n) in J per unit q², the Hessian symmetric (linear bases only).

    The gradient agrees with :meth:`~collocate.soft.rod.Rod.potential_gradient` (the bias at rest) to round-off:
    the kernel pairs the spatial Jacobian with the gravity force, the dynamics kernel the body one."""
    # Local on purpose (start-up speed, not a cycle): the compiled kernel imports numba (≈ 0.5 s).
    from collocate.soft.kernel_hessian import gravity_derivatives_kernel

    a = rod.kernel_arrays
    if a is None:
        raise ValueError("analytic potential Hessian needs a linear strain basis")
    q = np.ascontiguousarray(q, dtype=float)
    grad_g, Hg = gravity_derivatives_kernel(q, *a[:8], a[10])
    H = rod.K + Hg
    return rod.K @ q + grad_g, 0.5 * (H + H.T)  # exact Hessian is symmetric; this removes round-off asymmetry only


def potential_hessian(rod: Rod, q: Array) -> Array:
    """∇²U(q) = K + ∇²U_g(q), (n, n) in J per unit q², symmetric (linear bases only)."""
    return potential_derivatives(rod, q)[1]


def input_stiffness(rod: Rod, q: Array, u: Array) -> Array:
    """∂(A(q) u)/∂q at fixed u, (n, n) (linear bases only; see the module docstring)."""
    if not rod.strain.linear:
        raise ValueError("analytic input stiffness needs a linear strain basis")
    u = np.asarray(u, dtype=float).reshape(rod.m)
    if not rod.m:
        return np.zeros((rod.n, rod.n))
    X, PX, nrm = _tangent_projections(rod, q)
    c = rod.W_act.T @ (rod.sign_act * u)  # (P,)
    out = np.einsum("pai,paj->ij", X, (c / nrm)[:, None, None] * PX)
    return 0.5 * (out + out.T)


def _tangent_projections(rod: Rod, q: Array) -> tuple[Array, Array, Array]:
    """(X_p = B_p Φ_p = ∂τ_p/∂q (P, 3, n), (I − t_p t_pᵀ) X_p (P, 3, n), ‖τ_p‖ (P,)) at the actuation points."""
    q = np.asarray(q, dtype=float)
    Phi = rod.Phi_act  # (P, 6, n)
    xi = Phi @ q + rod.xi_star
    phi_a, nrm = wrench_and_length(xi, rod.d_act, rod.dp_act, rod.dskew_act)
    t = phi_a[:, 3:]  # unit tangents (P, 3)
    X = Phi[:, 3:, :] - rod.dskew_act @ Phi[:, :3, :]
    PX = X - t[:, :, None] * np.einsum("pa,pai->pi", t, X)[:, None, :]
    return X, PX, nrm


def actuation_jacobian(rod: Rod, q: Array) -> Array:
    """∂A/∂q (n, m, n), entry [k, i, j] = ∂A_ki/∂q_j (linear bases only): column i of A is
    s_i Σ_p W_ip Φ_pᵀ φ_a(ξ_p), so ∂A e_i/∂q = s_i Σ_p (W_ip/‖τ_p‖) (B_p Φ_p)ᵀ (I − t_p t_pᵀ) (B_p Φ_p) (module
    docstring; ∂(A u)/∂q = Σ_i u_i ∂A e_i/∂q is :func:`input_stiffness`)."""
    if not rod.strain.linear:
        raise ValueError("analytic actuation Jacobian needs a linear strain basis")
    if not rod.m:
        return np.zeros((rod.n, 0, rod.n))
    X, PX, nrm = _tangent_projections(rod, q)
    n = rod.n
    G = (X.transpose(0, 2, 1) @ PX).reshape(-1, n * n)  # (P, n²): batched products, not einsum (≈ 3x faster)
    dA = ((rod.sign_act[:, None] * rod.W_act / nrm) @ G).reshape(rod.m, n, n)  # [i, k, j]
    return dA.transpose(1, 0, 2)


def actuation_derivatives(rod: Rod, q: Array) -> tuple[Array, Array]:
    """(A(q) (n, m), ∂a_i/∂q = ∇²y_i (m, n, n)) from one compiled evaluation of the actuation points (linear bases
    only): what J_h and its curvature Σ_i w_i ∇²y_i both need (:mod:`collocate.soft.kernel_hessian`).

    Agrees with :meth:`~collocate.soft.rod.Rod.actuation_matrix` and :func:`input_stiffness` to round-off
    (∂(A u)/∂q = Σ_i u_i ∂a_i/∂q)."""
    # Local on purpose (start-up speed, not a cycle): the compiled kernel imports numba (≈ 0.5 s).
    from collocate.soft.kernel_hessian import actuation_derivatives_kernel

    a = rod.kernel_arrays
    if a is None:
        raise ValueError("analytic actuation derivatives need a linear strain basis")
    return actuation_derivatives_kernel(np.ascontiguousarray(q, dtype=float), a[11], a[12], a[13], a[14], a[15], a[10])


def bias_velocity_jacobian(rod: Rod, q: Array, qdot: Array) -> Array:
    """∂bias/∂q̇ at (q, q̇), (n, n) in N s per unit q (linear bases only; :mod:`collocate.soft.kernel_velocity`)."""
    # Local on purpose (start-up speed, not a cycle): the compiled kernel imports numba (≈ 0.5 s).
    from collocate.soft.kernel_velocity import bias_velocity_kernel

    a = rod.kernel_arrays
    if a is None:
        raise ValueError("analytic velocity Jacobian needs a linear strain basis")
    return bias_velocity_kernel(np.ascontiguousarray(q, dtype=float), np.ascontiguousarray(qdot, dtype=float),
                                *a[:7], a[9], a[10])


def inverse_dynamics_position_jacobian(rod: Rod, q: Array, qdot: Array, qddot: Array) -> Array:
    """∂(M(q) q̈ + bias(q, q̇))/∂q at fixed q̇, q̈, (n, n) in N per unit q (linear bases only;
    :mod:`collocate.soft.kernel_position`)."""
    # Local on purpose (start-up speed, not a cycle): the compiled kernel imports numba (≈ 0.5 s).
    from collocate.soft.kernel_position import inverse_dynamics_position_kernel

    a = rod.kernel_arrays
    if a is None:
        raise ValueError("analytic position Jacobian needs a linear strain basis")
    f = np.ascontiguousarray
    return inverse_dynamics_position_kernel(f(q, dtype=float), f(qdot, dtype=float), f(qddot, dtype=float),
                                            *a[:9], a[10])

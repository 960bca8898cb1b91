"""Geometric variable strain (GVS) Cosserat rod: kinematics, dynamics and thread-like actuation.

Conventions
-----------
- Abscissa X ∈ [0, L] over one or more segments in series; pose g(X) = [R p; 0 1] of the cross-section.
- Strain ξ = (k; ν) ∈ R⁶, angular part first, g' = g ξ̂; straight unstretched rod along the local x axis:
  ξ* = (0, 0, 0, 1, 0, 0) (the paper prints (0 0 1 0 0 0); with angular-first ordering that would be a
  curvature, so we read it as "unit stretch along the rod axis" and put the axis on x).
- Twist η = (ω; v) with ġ = g η̂; body Jacobian η(X) = J(X, q) q̇; fixed base, J(0) = 0, base pose g_0.

Discretization
--------------
The rod is split into elements at segment ends and at the jumps declared by the strain basis (actuator span
ends of the Σ⁻¹Φ_a basis); each element carries Gauss–Legendre points. Nodes are the element ends and the
Gauss points; between consecutive nodes X_k, X_{k+1} = X_k + h the 4th-order Magnus (Zanna) step is

    Z_{1,2} = X_k + h(1/2 ∓ √3/6),  Ω = h/2 (ξ_1 + ξ_2) + √3 h²/12 ad_{ξ_1} ξ_2,  g_{k+1} = g_k exp(Ω̂),
    Ψ = ∂Ω/∂q = h/2 (J_1 + J_2) + √3 h²/12 (ad_{ξ_1} J_2 − ad_{ξ_2} J_1),
    J_{k+1} = Ad_{exp Ω̂}⁻¹ (J_k + T_Ω Ψ).

The recursion is evaluated in the spatial (base) frame, where it is a sum: S_k = Ad_{g_k} J_k satisfies
S_{k+1} = S_k + Ad_{g_k} T_{Ω_k} Ψ_k, so S is a cumulative sum over intervals and only the poses g_k need a
sequential product. The same holds for the time derivative (Coriolis term):

    (J̇ q̇)_k = Ad_{g_k}⁻¹ Σ_{j<k} Ad_{g_j} [ad_{η_j} T_j Ω̇_j + (dT_j[Ω̇_j]) Ω̇_j + T_j Ψ̇_j q̇],

with Ω̇ = Ψ q̇, Ψ̇ q̇ = h/2 (J̇_1 + J̇_2) q̇ + √3 h²/12 (ad_{ξ̇_1} ξ̇_2 − ad_{ξ̇_2} ξ̇_1 + ad_{ξ_1} J̇_2 q̇
− ad_{ξ_2} J̇_1 q̇) and the directional derivative of the tangent operator by the complex step (exact to
round-off since T's closed form is analytic in Ω).

Dynamics (integrals by the Gauss points, weights w)
--------------------------------------------------
M = ∫ Jᵀ M_s J dX;  c = ∫ Jᵀ (M_s J̇ q̇ − ad_ηᵀ M_s η) dX;  τ_g = ∫ Jᵀ M_s Ad_g⁻¹ (0; g_vec) dX;
U_g = −∫ ρ A g_vecᵀ p dX;  U_K = ½ ∫ (ξ − ξ*)ᵀ Σ (ξ − ξ*) dX (= ½ qᵀ K q, K = ∫ Φᵀ Σ Φ for linear bases);
F = ½ q̇ᵀ D q̇ with D = ∫ J_φᵀ Υ J_φ dX;  M q̈ + c + ∂U/∂q + D q̇ = A(q) u.
Thread-like actuation (A, y) uses its own Gauss points on each actuator's span (see `collocate.soft.routing`).

Backends: for linear bases `Rod.dynamics` runs the compiled kernel of `collocate.soft.kernel` when numba is
importable (same formulas, explicit loops; ~5x faster); `Rod.dynamics_numpy` is the vectorized reference
and the only path for nonlinear maps. Every other method is numpy.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Callable

import numpy as np

from collocate.soft.bases import StrainMap
from collocate.soft.geometry import XI_STAR, Segment
from collocate.soft.lie import Ad, Ad_inv, ad, ad_vec, coad_vec, exp_se3, tangent_apply, tangent_se3
from collocate.soft.routing import wrench_and_length
from collocate.core.system import Dynamics, ModelError

Array = np.ndarray
_C4 = np.sqrt(3.0) / 12.0
ZANNA = np.array([0.5 - np.sqrt(3.0) / 6.0, 0.5 + np.sqrt(3.0) / 6.0])
_CSTEP = 1e-30  # complex-step size for dT[Ω̇]Ω̇


@dataclass(frozen=True)
class Kinematics:
    """Kinematic quantities at the rod's nodes for one (q, q̇).

    Attributes
    ----------
    g : (N+1, 4, 4)
        Node poses (base frame), node 0 at X = 0.
    J : (G, 6, n)
        Body Jacobians at the Gauss points.
    eta : (G, 6) or None
        Body twists J q̇ at the Gauss points.
    Jdot_qdot : (G, 6) or None
        J̇ q̇ at the Gauss points.
    J_tip : (6, n)
        Body Jacobian at X = L.
    """

    g: Array
    J: Array
    eta: Array | None
    Jdot_qdot: Array | None
    J_tip: Array


def actuator_tau(xi: Array, dp: Array, dskew: Array) -> Array:
    """τ = ν + d' − d̃ k at the actuation points, (P, 3), from the strain ξ (P, 6) there."""
    return xi[:, 3:] + dp - (dskew @ xi[:, :3, None])[:, :, 0]


@dataclass(frozen=True, eq=False)
class Rod:
    """A GVS rod with thread-like actuators, discretized once (immutable; arrays read-only).

    Built by :func:`collocate.soft.discretization.discretize_rod` from segments, a strain map and actuators;
    the fields are its quadrature grids and precomputed matrices. G Gauss points, I Magnus steps, P
    actuation points, n coordinates, m actuators.

    Attributes
    ----------
    segments : tuple of Segment
    strain : StrainMap
        Linear basis (`LinearBasis`) or nonlinear map (e.g. `collocate.soft.pcc.PCCMap`).
    actuators : tuple of Actuator
        Inputs, in the order of the columns of A.
    gravity : (3,) array
        g_vec in the base frame (m/s²).
    g0 : (4, 4) array
        Pose of the base frame w.r.t. the world frame.
    L : float
        Length (m).
    n, m : int
    reference : (n,) array
        q* where the actuation coordinates vanish, y(q*) = 0.
    backend : {"numba", "numpy"}
        How :meth:`dynamics` is evaluated (``kernel_args`` None: numpy).
    X_nodes, h, Z, gauss_idx, X_gauss, w : arrays
        Nodes (element ends and Gauss points), Magnus steps (I,), Zanna points (I, 2), Gauss node indices,
        Gauss abscissae (G,) and weights (G,).
    sigma, Ms, ups, rhoA : arrays
        Section stiffness Σ, inertia M_s, damping Υ (G, 6) diagonals and ρA (G,).
    Phi1, Phi2, PhiG, K, D, xi_star : arrays or None
        Linear bases only: Φ at the Zanna and Gauss points, K = ∫ΦᵀΣΦ, D = ∫ΦᵀΥΦ, ξ*.
    X_act, W_act, sign_act, d_act, dp_act, dskew_act, Phi_act : arrays or None
        Actuated rods only: actuation points (P,), weights (m, P), signs (m,), offsets d, d' (P, 3), d̃ and Φ there.
    xi_act_ref, tau_act_ref, nrm_act_ref : arrays or None
        ξ, τ and ‖τ‖ at the actuation points at q* (the zero of y).
    kernel_arrays : tuple or None
        The compiled kernels' arrays for a linear basis (also read by the Hessian and velocity-Jacobian
        kernels of :mod:`collocate.soft.rod_derivatives`); None for a nonlinear map.
    kernel_args : tuple or None
        The compiled kernel's arguments (:mod:`collocate.soft.kernel`), None for the numpy path.
    dynamics_kernel : callable or None
        The compiled dynamics kernel itself (with ``kernel_args``), resolved once when the rod is discretized: the
        solver calls :meth:`dynamics` ≈ 4500 times a run, and an import statement per call cost 0.7 µs of each.
    """

    segments: tuple[Segment, ...]
    strain: StrainMap
    actuators: tuple
    gravity: Array
    g0: Array
    L: float
    n: int
    m: int
    reference: Array
    X_nodes: Array
    h: Array
    Z: Array
    gauss_idx: Array
    X_gauss: Array
    w: Array
    sigma: Array
    Ms: Array
    ups: Array
    rhoA: Array
    Phi1: Array | None = None
    Phi2: Array | None = None
    PhiG: Array | None = None
    K: Array | None = None
    D: Array | None = None
    xi_star: Array | None = None
    X_act: Array | None = None
    W_act: Array | None = None
    sign_act: Array | None = None
    d_act: Array | None = None
    dp_act: Array | None = None
    dskew_act: Array | None = None
    Phi_act: Array | None = None
    xi_act_ref: Array | None = None
    tau_act_ref: Array | None = None
    nrm_act_ref: Array | None = None
    kernel_args: tuple | None = field(default=None, repr=False)
    kernel_arrays: tuple | None = field(default=None, repr=False)
    dynamics_kernel: Callable[..., tuple] | None = field(default=None, repr=False)
    backend: str = "numpy"

    # ------------------------------------------------------------------ strain evaluation
    def _strain(self, which: str, q: Array) -> tuple[Array, Array]:
        """(ξ, J_φ) at the points ``which`` ∈ {z1, z2, gauss, act}."""
        if self.strain.linear:
            Phi = {"z1": self.Phi1, "z2": self.Phi2, "gauss": self.PhiG, "act": self.Phi_act}[which]
            return Phi @ q + self.xi_star, Phi
        X = {"z1": self.Z[:, 0], "z2": self.Z[:, 1], "gauss": self.X_gauss, "act": self.X_act}[which]
        return self.strain.xi(X, q), self.strain.jac(X, q)

    # ------------------------------------------------------------------ kinematics
    def kinematics(self, q: Array, qdot: Array | None = None) -> Kinematics:
        """Node poses, Gauss-point Jacobians and (with q̇) twists and J̇ q̇ (see module docstring)."""
        q = np.asarray(q, dtype=float)
        xi1, J1 = self._strain("z1", q)
        xi2, J2 = self._strain("z2", q)
        h = self.h
        h2 = (h / 2)[:, None]
        ch2 = (_C4 * h**2)[:, None]
        Om = self._magnus(xi1, xi2)
        Psi = h2[:, :, None] * (J1 + J2) + ch2[:, :, None] * (ad(xi1) @ J2 - ad(xi2) @ J1)
        g = self._chain(Om)
        I = h.size
        AdG = Ad(g[:-1, :3, :3], g[:-1, :3, 3])  # (I, 6, 6) at interval starts
        T = tangent_se3(Om)
        S = np.cumsum(AdG @ (T @ Psi), axis=0)  # S_{k+1}
        gi = self.gauss_idx
        gG = g[gi]
        AdinvG = Ad_inv(gG[:, :3, :3], gG[:, :3, 3])
        J = AdinvG @ S[gi - 1]
        J_tip = Ad_inv(g[-1, :3, :3], g[-1, :3, 3]) @ S[-1]
        if qdot is None:
            return Kinematics(g, J, None, None, J_tip)
        qdot = np.asarray(qdot, dtype=float)
        Omd = Psi @ qdot  # (I, 6)
        TOmd = np.einsum("kab,kb->ka", T, Omd)
        Sq = np.cumsum(np.einsum("kab,kb->ka", AdG, TOmd), axis=0)  # spatial twist at nodes 1..I
        # body twist at interval starts (node 0 is the fixed base: zero)
        eta_start = np.zeros((I, 6))
        if I > 1:
            Ainv = Ad_inv(g[1:-1, :3, :3], g[1:-1, :3, 3])
            eta_start[1:] = np.einsum("kab,kb->ka", Ainv, Sq[:-1])
        xid1 = J1 @ qdot
        xid2 = J2 @ qdot
        Psid = 2.0 * ch2 * ad_vec(xid1, xid2)
        if not self.strain.linear:
            dd1 = self.strain.second(self.Z[:, 0], q, qdot)
            dd2 = self.strain.second(self.Z[:, 1], q, qdot)
            Psid = Psid + h2 * (dd1 + dd2) + ch2 * (ad_vec(xi1, dd2) - ad_vec(xi2, dd1))
        dT = tangent_apply(Om + 1j * _CSTEP * Omd, Omd).imag / _CSTEP
        inner = ad_vec(eta_start, TOmd) + dT + np.einsum("kab,kb->ka", T, Psid)
        Sd = np.cumsum(np.einsum("kab,kb->ka", AdG, inner), axis=0)
        eta = np.einsum("gab,gb->ga", AdinvG, Sq[gi - 1])
        Jdq = np.einsum("gab,gb->ga", AdinvG, Sd[gi - 1])
        return Kinematics(g, J, eta, Jdq, J_tip)

    def _magnus(self, xi1: Array, xi2: Array) -> Array:
        """Ω of each Magnus step (I, 6) from ξ at its two Zanna points (module docstring)."""
        h = self.h
        return (h / 2)[:, None] * (xi1 + xi2) + (_C4 * h**2)[:, None] * ad_vec(xi1, xi2)

    def _chain(self, Om: Array) -> Array:
        """Node poses g_0, g_0 exp(Ω̂_0), ... (..., I + 1, 4, 4) from the Magnus steps Ω (..., I, 6), over any
        leading axes (a stack of configurations: each pose the same 4x4 products as for one)."""
        R, p = exp_se3(Om)
        lead, I = Om.shape[:-2], Om.shape[-2]
        E = np.zeros((*lead, I, 4, 4))
        E[..., :3, :3] = R
        E[..., :3, 3] = p
        E[..., 3, 3] = 1.0
        g = np.empty((*lead, I + 1, 4, 4))
        g[..., 0, :, :] = self.g0
        for k in range(I):  # the only sequential part: 4x4 products (one batched product per step for a stack)
            g[..., k + 1, :, :] = g[..., k, :, :] @ E[..., k, :, :]
        return g

    def _node_strains(self, q: Array) -> tuple[Array, Array]:
        """ξ at the two Zanna points of every Magnus step, (I, 6) each, as :meth:`_strain` (no map Jacobian)."""
        if self.strain.linear:  # ξ = Φ q + ξ*
            return self._strain("z1", q)[0], self._strain("z2", q)[0]
        return self.strain.xi(self.Z[:, 0], q), self.strain.xi(self.Z[:, 1], q)

    def node_poses(self, q: Array) -> Array:
        """The node poses of :meth:`kinematics` (I + 1, 4, 4) alone: no Jacobians, so the tip, the gravity
        potential and the backbone of a stored trajectory (hundreds of samples) cost a fraction of it.

        q may be a stack (b, n), giving (b, I + 1, 4, 4): the strains per configuration (Φ q, the products of one
        configuration), the exponentials and the chain of 4x4 products for the whole stack at once, so each pose
        has the bits it has for its q alone (tested) at a fraction of the cost of b calls (the chain's Python loop
        runs once; a stored run has 601 samples)."""
        q = np.asarray(q, dtype=float)
        if q.ndim == 1:
            return self._chain(self._magnus(*self._node_strains(q)))
        strains = [self._node_strains(qq) for qq in q]
        xi1 = np.stack([a for a, _ in strains]).reshape(q.shape[0], self.h.size, 6)
        xi2 = np.stack([b for _, b in strains]).reshape(q.shape[0], self.h.size, 6)
        return self._chain(self._magnus(xi1, xi2))

    def jacobian_dot(self, q: Array, qdot: Array) -> Array:
        """J̇(X, q, q̇) at the Gauss points, (G, 6, n) (the matrix; `kinematics` gives J̇ q̇ cheaper).

        J̇_k = Ad_{g_k}⁻¹ Ṡ_k − ad_{η_k} J_k with Ṡ_{k+1} = Ṡ_k + Ad_{g_k}(ad_{η_k} T_k Ψ_k + Ṫ_k Ψ_k + T_k Ψ̇_k);
        Ṫ and J̇_φ by the complex step (exact to round-off for analytic maps).
        """
        q = np.asarray(q, dtype=float)
        qdot = np.asarray(qdot, dtype=float)
        eps = _CSTEP
        xi1, J1 = self._strain("z1", q)
        xi2, J2 = self._strain("z2", q)
        if self.strain.linear:
            Jd1 = np.zeros_like(J1)
            Jd2 = np.zeros_like(J2)
        else:
            Jd1 = self.strain.jac(self.Z[:, 0], q + 1j * eps * qdot).imag / eps
            Jd2 = self.strain.jac(self.Z[:, 1], q + 1j * eps * qdot).imag / eps
        xid1, xid2 = J1 @ qdot, J2 @ qdot
        h2 = (self.h / 2)[:, None, None]
        ch2 = (_C4 * self.h**2)[:, None, None]
        Om = h2[:, :, 0] * (xi1 + xi2) + ch2[:, :, 0] * ad_vec(xi1, xi2)
        Psi = h2 * (J1 + J2) + ch2 * (ad(xi1) @ J2 - ad(xi2) @ J1)
        Psid = h2 * (Jd1 + Jd2) + ch2 * (ad(xid1) @ J2 + ad(xi1) @ Jd2 - ad(xid2) @ J1 - ad(xi2) @ Jd1)
        Omd = Psi @ qdot
        T = tangent_se3(Om)
        Tdot = tangent_se3(Om + 1j * eps * Omd).imag / eps
        kin = self.kinematics(q, qdot)
        g = kin.g
        I = self.h.size
        AdG = Ad(g[:-1, :3, :3], g[:-1, :3, 3])
        Sq = np.cumsum(np.einsum("kab,kb->ka", AdG, np.einsum("kab,kb->ka", T, Omd)), axis=0)
        eta_start = np.zeros((I, 6))
        if I > 1:
            eta_start[1:] = np.einsum("kab,kb->ka", Ad_inv(g[1:-1, :3, :3], g[1:-1, :3, 3]), Sq[:-1])
        TPsi = T @ Psi
        Sdot = np.cumsum(AdG @ (ad(eta_start) @ TPsi + Tdot @ Psi + T @ Psid), axis=0)
        gi = self.gauss_idx
        AdinvG = Ad_inv(g[gi, :3, :3], g[gi, :3, 3])
        return AdinvG @ Sdot[gi - 1] - ad(kin.eta) @ kin.J

    def poses(self, q: Array, X: Array) -> Array:
        """Poses g(X) (k, 4, 4) at arbitrary abscissae X ∈ [0, L] (one partial Magnus step from a node).

        q may be one configuration (n,) or a stack (b, n), giving (b, k, 4, 4): a linear basis is then
        evaluated at X once for the whole stack (the basis, not the products, is what costs: a stored run's
        200 backbone frames took 0.2 s, one basis evaluation per frame); each pose is computed as for one q.
        """
        q = np.asarray(q, dtype=float)
        X = np.atleast_1d(np.asarray(X, dtype=float))
        if np.any(X < -1e-12) or np.any(X > self.L * (1 + 1e-12)):
            raise ModelError(f"abscissae must lie in [0, {self.L}]")
        k = np.clip(np.searchsorted(self.X_nodes, X, side="right") - 1, 0, self.h.size - 1)
        hp = X - self.X_nodes[k]
        Z1 = self.X_nodes[k] + hp * ZANNA[0]
        Z2 = self.X_nodes[k] + hp * ZANNA[1]
        if self.strain.linear:  # ξ = Φ(Z) q + ξ*, as LinearBasis.xi, with Φ(Z) once
            B1, B2, xs = self.strain.basis(Z1), self.strain.basis(Z2), self.strain.xi_star  # type: ignore[attr-defined]
            strains = lambda qq: (B1 @ qq + xs, B2 @ qq + xs)  # noqa: E731
        else:
            strains = lambda qq: (self.strain.xi(Z1, qq), self.strain.xi(Z2, qq))  # noqa: E731
        Qs = q.reshape(-1, self.n)
        pairs = [strains(qq) for qq in Qs]
        xi1 = np.stack([a for a, _ in pairs]).reshape(Qs.shape[0], X.size, 6)
        xi2 = np.stack([b for _, b in pairs]).reshape(Qs.shape[0], X.size, 6)
        # the partial steps and the products for the whole stack at once: per pose the operations of one q
        Om = (hp / 2)[:, None] * (xi1 + xi2) + (_C4 * hp**2)[:, None] * ad_vec(xi1, xi2)
        R, p = exp_se3(Om)
        E = np.zeros((Qs.shape[0], X.size, 4, 4))
        E[..., :3, :3] = R
        E[..., :3, 3] = p
        E[..., 3, 3] = 1.0
        out = self.node_poses(Qs)[:, k] @ E
        return out[0] if q.ndim == 1 else out

    def tip_pose(self, q: Array) -> Array:
        """g(L), (4, 4)."""
        return self.node_poses(q)[-1]

    def tip_jacobian(self, q: Array) -> Array:
        """Body Jacobian J(L, q), (6, n): tip twist η(L) = J(L) q̇; an end wrench W gives τ = J(L)ᵀ W."""
        return self.kinematics(q).J_tip

    def backbone(self, q: Array, k: int = 60) -> Array:
        """Backbone curve p(X) at k equally spaced abscissae, (k, 3); (b, k, 3) for a stack q (b, n)."""
        return self.poses(q, np.linspace(0.0, self.L, k))[..., :3, 3]

    # ------------------------------------------------------------------ energies and forces
    def _elastic(self, q: Array) -> tuple[float, Array]:
        """U_K and ∂U_K/∂q."""
        if self.strain.linear:
            Kq = self.K @ q
            return 0.5 * float(q @ Kq), Kq
        xi, Jp = self._strain("gauss", q)
        e = xi - XI_STAR
        se = self.w[:, None] * self.sigma * e
        return 0.5 * float(np.sum(se * e)), np.einsum("gai,ga->i", Jp, se)

    def damping_matrix(self, q: Array) -> Array:
        """D(q) = ∫ J_φᵀ Υ J_φ dX, (n, n) (constant for linear bases)."""
        if self.strain.linear:
            return np.array(self.D)
        _, Jp = self._strain("gauss", np.asarray(q, dtype=float))
        return np.einsum("gai,gaj->ij", Jp, (self.w[:, None] * self.ups)[:, :, None] * Jp)

    def gravity_potential(self, q: Array, kin: Kinematics | None = None) -> float:
        """U_g = −∫ ρ A g_vecᵀ p dX (p in the world frame), J."""
        g = self.node_poses(q) if kin is None else kin.g
        return float(self._gravity_potentials(g[None])[0])

    def _gravity_potentials(self, g: Array) -> Array:
        """U_g (b,) from the node poses (b, I + 1, 4, 4) of b configurations (each as for one: same products)."""
        p = np.ascontiguousarray(g[:, self.gauss_idx][..., :3, 3])  # (b, G, 3), laid out as one q's (G, 3)
        return -np.sum(self.w * self.rhoA * (p @ self.gravity), axis=-1)

    def gravity_force(self, q: Array, kin: Kinematics | None = None) -> Array:
        """τ_g = ∫ Jᵀ M_s Ad_g⁻¹ (0; g_vec) dX = −∂U_g/∂q, (n,)."""
        kin = kin or self.kinematics(q)
        f = self._gravity_wrench(kin)
        return np.einsum("gai,ga->i", kin.J, f)

    def _gravity_wrench(self, kin: Kinematics) -> Array:
        R = kin.g[self.gauss_idx, :3, :3]
        f = np.zeros((self.gauss_idx.size, 6))
        f[:, 3:] = (self.w * self.rhoA)[:, None] * np.einsum("gba,b->ga", R, self.gravity)
        return f

    def potential(self, q: Array) -> float:
        """U = U_g + U_K, J."""
        q = np.asarray(q, dtype=float)
        return self.gravity_potential(q) + self._elastic(q)[0]

    def tips_and_potentials(self, Q: Array) -> tuple[Array, Array]:
        """(g(L) (k, 4, 4), U (k,) J) of each configuration of a stack Q (k, n): :meth:`tip_pose` and :meth:`potential`
        row by row (same bits), from one chain of node poses for the whole stack (``System.poses_and_potentials``)."""
        Q = np.asarray(Q, dtype=float).reshape(-1, self.n)
        g = self.node_poses(Q)
        U_g = self._gravity_potentials(g)
        return g[:, -1], np.array([float(u) + self._elastic(q)[0] for u, q in zip(U_g, Q)])

    def potential_gradient(self, q: Array) -> Array:
        """∂U/∂q = −τ_g + ∂U_K/∂q, (n,): the compiled bias at rest when available (c(q, 0) = 0, D·0 = 0)."""
        q = np.asarray(q, dtype=float)
        if self.kernel_args is not None:
            return self.dynamics(q, np.zeros(self.n)).bias
        return self._elastic(q)[1] - self.gravity_force(q)

    def mass_matrix(self, q: Array, kin: Kinematics | None = None) -> Array:
        """M(q) = ∫ Jᵀ M_s J dX, (n, n)."""
        kin = kin or self.kinematics(q)
        B = np.sqrt(self.w[:, None] * self.Ms)[:, :, None] * kin.J
        B = B.reshape(-1, self.n)
        return B.T @ B

    # ------------------------------------------------------------------ actuation
    def _tau(self, xi: Array) -> Array:
        """τ = ν + d' − d̃ k at the actuation points, (P, 3)."""
        return actuator_tau(xi, self.dp_act, self.dskew_act)

    def _actuation_raw(self, q: Array) -> tuple[Array, Array]:
        """(∫ w Φ_ξᵀ Φ_a dX (n, m), ∫ w ‖τ‖ dX (m,)) before the sign convention."""
        xi, Jp = self._strain("act", q)
        phi_a, nrm = wrench_and_length(xi, self.d_act, self.dp_act, self.dskew_act)
        G = np.einsum("pai,pa->ip", Jp, phi_a)
        return G @ self.W_act.T, self.W_act @ nrm

    def actuation(self, q: Array) -> tuple[Array, Array]:
        """A(q) (n, m) and y(q) (m,) with the sign convention of `collocate.soft.routing` (J_y = Aᵀ).

        y is accumulated as ∫ w (‖τ‖ − ‖τ*‖) dX with ‖τ‖ − ‖τ*‖ = (τ − τ*)·(τ + τ*)/(‖τ‖ + ‖τ*‖) and
        τ − τ* computed from ξ(q) − ξ(q*) directly: its round-off is relative to y itself, not to the
        actuator length (L − L* would lose ~log10(L/|y|) digits, which finite-difference checks of
        J_y = Aᵀ would see as noise).
        """
        if not self.m:
            return np.zeros((self.n, 0)), np.zeros(0)
        q = np.asarray(q, dtype=float)
        xi, Jp = self._strain("act", q)
        phi_a, nrm = wrench_and_length(xi, self.d_act, self.dp_act, self.dskew_act)
        A = np.einsum("pai,pa->ip", Jp, phi_a) @ self.W_act.T * self.sign_act
        if self.strain.linear:
            dxi = self.Phi_act @ (q - self.reference)
        else:
            dxi = xi - self.xi_act_ref
        dtau = dxi[:, 3:] - (self.dskew_act @ dxi[:, :3, None])[:, :, 0]
        tau = self._tau(xi)
        dnrm = np.einsum("pi,pi->p", dtau, tau + self.tau_act_ref) / (nrm + self.nrm_act_ref)
        return A, self.sign_act * (self.W_act @ dnrm)

    def actuator_lengths(self, q: Array) -> Array:
        """Lengths L_i (tendons, m) or volumes V_i (chambers, m³), (m,)."""
        return self._actuation_raw(np.asarray(q, dtype=float))[1]

    def actuation_matrix(self, q: Array) -> Array:
        return self.actuation(q)[0]

    def actuation_matrices(self, Q: Array) -> Array:
        """A at a stack of configurations Q (k, n) -> (k, n, m), in one pass over the actuation points: the
        operations of :meth:`actuation` on a leading axis (ξ by the same matrix–vector products), so every A
        equals ``actuation_matrix(Q[j])`` bit for bit (tested) at a fraction of k calls' cost."""
        Q = np.asarray(Q, dtype=float).reshape(-1, self.n)
        if not len(Q):
            return np.zeros((0, self.n, self.m))
        if not self.m or not self.strain.linear:
            return np.stack([self.actuation_matrix(q) for q in Q])
        xi = np.stack([self.Phi_act @ q for q in Q]) + self.xi_star  # (k, P, 6), as _strain per row
        phi_a = wrench_and_length(xi, self.d_act, self.dp_act, self.dskew_act)[0]
        return np.einsum("pai,kpa->kip", self.Phi_act, phi_a) @ self.W_act.T * self.sign_act

    def actuation_coordinates(self, q: Array) -> Array:
        return self.actuation(q)[1]

    # ------------------------------------------------------------------ all at once
    def dynamics(self, q: Array, qdot: Array) -> Dynamics:
        """M(q), bias = c + ∂U/∂q + D q̇, A(q), y(q) at one state (see module docstring)."""
        q = np.asarray(q, dtype=float)
        qdot = np.asarray(qdot, dtype=float)
        kernel = self.dynamics_kernel
        if kernel is not None:
            return Dynamics(*kernel(q, qdot, *self.kernel_args))
        return self.dynamics_numpy(q, qdot)

    def dynamics_numpy(self, q: Array, qdot: Array) -> Dynamics:
        """The vectorized numpy evaluation of :meth:`dynamics` (reference for the compiled kernel)."""
        q = np.asarray(q, dtype=float)
        qdot = np.asarray(qdot, dtype=float)
        kin = self.kinematics(q, qdot)
        Msw = self.w[:, None] * self.Ms
        B = np.sqrt(Msw)[:, :, None] * kin.J
        M = np.einsum("gai,gaj->ij", B, B)
        Meta = Msw * kin.eta
        wrench = Msw * kin.Jdot_qdot - coad_vec(kin.eta, Meta) - self._gravity_wrench(kin)
        bias = np.einsum("gai,ga->i", kin.J, wrench) + self._elastic(q)[1]
        bias = bias + (self.D @ qdot if self.strain.linear else self.damping_matrix(q) @ qdot)
        A, y = self.actuation(q)
        return Dynamics(M, bias, A, y)

"""Compiled (numba) velocity Jacobian ∂bias/∂q̇ of a linear-basis GVS rod, for the implicit solver.

bias = c(q, q̇) + ∂U/∂q + D q̇ with (module docstring of :mod:`collocate.soft.rod`)

    c = Σ_g J_gᵀ w_g (M_s (J̇ q̇)_g − ad_{η_g}ᵀ M_s η_g),   η_g = J_g q̇,

so, J depending on q only,

    ∂bias/∂q̇ = D + Σ_g J_gᵀ w_g (M_s ∂(J̇ q̇)_g/∂q̇ − ad_{J_g e_j}ᵀ M_s η_g − ad_{η_g}ᵀ M_s J_g e_j)_j.

J̇ q̇ at node k is Ad_{g_k}⁻¹ Σ_{l<k} Ad_{g_l} ι_l with ι_l = ad_{η_l} T_l Ω̇_l + dT_l[Ω̇_l] Ω̇_l + T_l Ψ̇_l q̇ (η_l the
body twist at the interval's start node, Ω̇ = Ψ q̇, Ψ̇ q̇ = 2 √3 h²/12 ad_{ξ̇_1} ξ̇_2 for a linear basis), hence

    ∂ι_l/∂q̇_j = −ad_{T_l Ω̇_l} J_l e_j + ad_{η_l} T_l Ψ_l e_j + dT_l[Ψ_l e_j] Ω̇_l + dT_l[Ω̇_l] Ψ_l e_j
                + 2 √3 h²/12 T_l (ad_{ξ̇_1} Φ_2 − ad_{ξ̇_2} Φ_1) e_j,

with J_l the body Jacobian at node l and dT the directional derivative of the tangent operator (complex step,
exact to round-off; dT is linear in its direction, so six tangents per interval serve every column).
Why hand-written: no library differentiates a GVS rod; tests compare with finite differences of the bias.
"""

from __future__ import annotations

import numpy as np

from collocate.soft.kernel import _CSTEP, _Ad, _ad, _matvec, _mm, _mm_add, _mv_add, _njit
from collocate.soft.kernel_hessian import _advance_pose, _magnus_step, _tangent


@_njit
def _dT_matrix(Om, d, out, Tc, c1, c2, c3, c4):  # noqa: ANN001, ANN202, PLR0913 - dT_Ω[d] (6, 6), complex step
    z = np.empty(6, dtype=np.complex128)
    for a in range(6):
        z[a] = Om[a] + 1j * _CSTEP * d[a]
    _tangent(z, Tc, c1, c2, c3, c4)
    for a in range(6):
        for b in range(6):
            out[a, b] = Tc[a, b].imag / _CSTEP


@_njit
def _strain_rates(k, qd, Phi1, Phi2, xd1, xd2):  # noqa: ANN001, ANN202 - ξ̇ = Φ q̇ at the Zanna points of interval k
    for a in range(6):
        v1, v2 = 0.0, 0.0
        for j in range(qd.size):
            v1 += Phi1[k, a, j] * qd[j]
            v2 += Phi2[k, a, j] * qd[j]
        xd1[a], xd2[a] = v1, v2


@_njit
def bias_velocity_kernel(q, qd, Phi1, Phi2, h, is_gauss, w_node, Ms_node, g0, D, xs):  # noqa: ANN001, ANN201, PLR0913, PLR0915
    """∂bias/∂q̇ (n, n) of a linear-basis rod at (q, q̇); arguments are the `Rod`'s kernel arrays."""
    I = h.size
    n = q.size
    out = D.copy()
    g = g0.copy()
    S = np.zeros((6, n))  # spatial Jacobian at the current node
    Sq = np.zeros(6)
    dSd = np.zeros((6, n))  # ∂(spatial J̇ q̇)/∂q̇
    eta = np.zeros(6)
    Jn = np.zeros((6, n))  # body Jacobian at the current node
    xi1 = np.empty(6)
    xi2 = np.empty(6)
    xd1 = np.empty(6)
    xd2 = np.empty(6)
    Om = np.empty(6)
    Omd = np.empty(6)
    TOmd = np.empty(6)
    e = np.empty(6)
    ad1 = np.empty((6, 6))
    ad2 = np.empty((6, 6))
    adm = np.empty((6, 6))
    AdG = np.empty((6, 6))
    Ainv = np.empty((6, 6))
    T = np.empty((6, 6))
    dT = np.empty((6, 6))
    dTa = np.empty((6, 6))
    Psi = np.empty((6, n))
    TPsi = np.empty((6, n))
    dinner = np.empty((6, n))
    tmpn = np.empty((6, n))
    J = np.empty((6, n))
    dJdq = np.empty((6, n))
    Tc = np.empty((6, 6), dtype=np.complex128)
    c1 = np.empty((6, 6), dtype=np.complex128)
    c2 = np.empty((6, 6), dtype=np.complex128)
    c3 = np.empty((6, 6), dtype=np.complex128)
    c4 = np.empty((6, 6), dtype=np.complex128)
    z = np.empty(6, dtype=np.complex128)
    E = np.empty((4, 4))
    gn = np.empty((4, 4))
    col = np.empty(6)
    for k in range(I):
        c = _magnus_step(k, q, Phi1, Phi2, h, xs, xi1, xi2, ad1, ad2, Om, Psi)
        _strain_rates(k, qd, Phi1, Phi2, xd1, xd2)
        for a in range(6):
            z[a] = Om[a] + 0j
        _tangent(z, Tc, c1, c2, c3, c4)
        for a in range(6):
            for b in range(6):
                T[a, b] = Tc[a, b].real
        _Ad(g, AdG, False)
        _mm(T, Psi, TPsi)
        _matvec(Psi, qd, Omd)
        _matvec(T, Omd, TOmd)
        # ∂ι/∂q̇: −ad_{TΩ̇} J_l + ad_η T Ψ + dT[Ω̇] Ψ + (dT[Ψ e_j] Ω̇)_j + 2c T (ad_{ξ̇1} Φ2 − ad_{ξ̇2} Φ1)
        _ad(TOmd, adm)
        _mm(adm, Jn, dinner)
        for a in range(6):
            for j in range(n):
                dinner[a, j] = -dinner[a, j]
        _ad(eta, adm)
        _mm_add(adm, TPsi, dinner)
        # dT is linear in its direction: with dT_a = dT[e_a] (six complex tangents per interval),
        # dT[Ω̇] Ψ = Σ_a Ω̇_a dT_a Ψ and dT[Ψ e_j] Ω̇ = Σ_a Ψ_aj dT_a Ω̇
        for r in range(6):
            for b in range(6):
                dT[r, b] = 0.0
        for a in range(6):
            for b in range(6):
                e[b] = 1.0 if a == b else 0.0
            _dT_matrix(Om, e, dTa, Tc, c1, c2, c3, c4)
            _matvec(dTa, Omd, col)
            for r in range(6):
                for b in range(6):
                    dT[r, b] += Omd[a] * dTa[r, b]
                for j in range(n):
                    dinner[r, j] += Psi[a, j] * col[r]
        _mm_add(dT, Psi, dinner)
        _ad(xd1, ad1)
        _ad(xd2, ad2)
        for a in range(6):
            for j in range(n):
                acc = 0.0
                for b in range(6):
                    acc += ad1[a, b] * Phi2[k, b, j] - ad2[a, b] * Phi1[k, b, j]
                tmpn[a, j] = 2.0 * c * acc
        _mm_add(T, tmpn, dinner)
        _mm_add(AdG, dinner, dSd)
        _mm_add(AdG, TPsi, S)
        _mv_add(AdG, TOmd, Sq)
        _advance_pose(Om, g, E, gn)
        _Ad(g, Ainv, True)
        _matvec(Ainv, Sq, eta)
        _mm(Ainv, S, Jn)
        if not is_gauss[k + 1]:
            continue
        wk = w_node[k + 1]
        Msk = Ms_node[k + 1]
        _mm(Ainv, dSd, dJdq)
        for a in range(6):
            e[a] = Msk[a] * eta[a]  # M_s η
        # ∂f/∂q̇_j = w (M_s ∂(J̇q̇)/∂q̇_j − ad_{J e_j}ᵀ M_s η − ad_ηᵀ M_s J e_j)
        _ad(eta, adm)
        for j in range(n):
            for a in range(6):
                col[a] = Jn[a, j]
            _ad(col, ad1)
            for a in range(6):
                acc = Msk[a] * dJdq[a, j]
                for b in range(6):
                    acc -= ad1[b, a] * e[b] + adm[b, a] * Msk[b] * Jn[b, j]
                J[a, j] = wk * acc
        for i in range(n):
            for j in range(n):
                acc = 0.0
                for a in range(6):
                    acc += Jn[a, i] * J[a, j]
                out[i, j] += acc
    return out

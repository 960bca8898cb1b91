"""Compiled (numba) second derivatives of a linear-basis GVS rod: the gravity Hessian ∇²U_g(q).

Same recursion as :mod:`collocate.soft.kernel` (Magnus/Zanna steps, spatial-frame cumulative sums; module
docstring of :mod:`collocate.soft.rod`), differentiated once more in q. With S_k = Ad_{g_k} J_k the spatial
Jacobian at node k (S_0 = 0, fixed base) and B_k = Ad_{g_k} T_{Ω_k} Ψ_k its increment, S_{k+1} = S_k + B_k and

    ∂B_k/∂q_j = ad_{S_k e_j} B_k + Ad_{g_k} (dT_{Ω_k}[Ψ_k e_j] Ψ_k + T_{Ω_k} ∂Ψ_k/∂q_j),
    ∂Ψ_k/∂q_j = √3 h²/12 (ad_{Φ_1 e_j} Φ_2 − ad_{Φ_2 e_j} Φ_1)                 (linear basis: ∂ξ/∂q_j = Φ e_j),

using ∂Ad_g/∂q_j = ad_{S e_j} Ad_g (spatial twist of the variation) and the directional derivative dT of the
tangent operator by the complex step (exact to round-off: T's closed form is analytic in Ω). The position of
a cross-section moves as ∂p/∂q_i = v_i + ω_i × p with (ω_i; v_i) = S e_i, so with U_g = −Σ_g m_g g_vecᵀ p_g
(m_g = w_g ρA_g, Gauss quadrature of −∫ ρA g_vecᵀ p dX)

    ∂²U_g/∂q_i∂q_j = −Σ_g m_g g_vecᵀ (∂v_i/∂q_j + ∂ω_i/∂q_j × p + ω_i × (v_j + ω_j × p)).

Cost O(I n² ·6²) per call (six complex tangents per interval: dT is linear in its direction) (I Magnus intervals); the elastic part K and the actuation term ∂(A u)/∂q are
added by :meth:`collocate.soft.rod.Rod.potential_hessian` / :meth:`~collocate.soft.rod.Rod.input_stiffness`.
Why hand-written: no library differentiates a GVS rod; tests compare with finite differences of τ_g.
"""

from __future__ import annotations

import numpy as np

from collocate.soft.kernel import _C4, _CSTEP, _Ad, _ad, _coeffs, _mm, _mm_add, _njit
from collocate.soft.lie import _EXP_COEFFS, _TAN_COEFFS


@_njit
def _cmm(A, B, out):  # noqa: ANN001, ANN202 - complex 6x6 product by hand (numba's @ calls BLAS: µs of overhead)
    for i in range(6):
        for j in range(6):
            acc = 0j
            for k in range(6):
                acc += A[i, k] * B[k, j]
            out[i, j] = acc


@_njit
def _tangent(z, out, a1, a2, a3, a4):  # noqa: ANN001, ANN202 - T(z) = I + f1 ad + f2 ad² + f3 ad³ + f4 ad⁴ (complex z)
    s = z[0] * z[0] + z[1] * z[1] + z[2] * z[2]
    f = _coeffs(s, _TAN_COEFFS, 1)
    _ad(z, a1)
    _cmm(a1, a1, a2)
    _cmm(a2, a1, a3)
    _cmm(a2, a2, a4)
    for i in range(6):
        for j in range(6):
            out[i, j] = f[0] * a1[i, j] + f[1] * a2[i, j] + f[2] * a3[i, j] + f[3] * a4[i, j]
        out[i, i] += 1.0


@_njit
def _ad_add(x, Y, out, scale):  # noqa: ANN001, ANN202 - out += scale · ad_x Y column by column (cross products)
    w0, w1, w2, v0, v1, v2 = x[0], x[1], x[2], x[3], x[4], x[5]
    for i in range(Y.shape[1]):
        a0, a1, a2, b0, b1, b2 = Y[0, i], Y[1, i], Y[2, i], Y[3, i], Y[4, i], Y[5, i]
        out[0, i] += scale * (w1 * a2 - w2 * a1)
        out[1, i] += scale * (w2 * a0 - w0 * a2)
        out[2, i] += scale * (w0 * a1 - w1 * a0)
        out[3, i] += scale * (v1 * a2 - v2 * a1 + w1 * b2 - w2 * b1)
        out[4, i] += scale * (v2 * a0 - v0 * a2 + w2 * b0 - w0 * b2)
        out[5, i] += scale * (v0 * a1 - v1 * a0 + w0 * b1 - w1 * b0)


@_njit
def _exp_pose(Om, E):  # noqa: ANN001, ANN202 - exp(Ω̂) (4, 4) in closed form / series (kernel.py's formulas)
    w0, w1, w2 = Om[0], Om[1], Om[2]
    fe = _coeffs(w0 * w0 + w1 * w1 + w2 * w2 + 0j, _EXP_COEFFS, 0)
    fa, fb, fc = fe[0].real, fe[1].real, fe[2].real
    W = np.array([[0.0, -w2, w1], [w2, 0.0, -w0], [-w1, w0, 0.0]])
    W2 = np.empty((3, 3))
    _mm(W, W, W2)
    for i in range(4):
        for j in range(4):
            E[i, j] = 1.0 if i == j else 0.0
    for i in range(3):
        for j in range(3):
            E[i, j] += fa * W[i, j] + fb * W2[i, j]
        E[i, 3] = Om[3 + i]
        for j in range(3):
            E[i, 3] += (fb * W[i, j] + fc * W2[i, j]) * Om[3 + j]


@_njit
def _magnus_step(k, q, Phi1, Phi2, h, xs, xi1, xi2, ad1, ad2, Om, Psi):  # noqa: ANN001, ANN201, PLR0913
    """The Zanna strains ξ_1, ξ_2 of interval k (into xi1, xi2; ad_ξ into ad1, ad2), its Magnus step
    Ω = h/2 (ξ_1 + ξ_2) + √3 h²/12 ad_{ξ_1} ξ_2 and Ψ = ∂Ω/∂q (linear basis); returns c = √3 h²/12.

    The forward pass shared by the derivative kernels (this one, :mod:`collocate.soft.kernel_velocity`,
    :mod:`collocate.soft.kernel_position`); the dynamics kernel keeps its own (fused with the velocities)."""
    n = q.size
    hk = h[k]
    c = _C4 * hk * hk
    for a in range(6):
        s1 = xs[a]
        s2 = xs[a]
        for j in range(n):
            s1 += Phi1[k, a, j] * q[j]
            s2 += Phi2[k, a, j] * q[j]
        xi1[a], xi2[a] = s1, s2
    _ad(xi1, ad1)
    _ad(xi2, ad2)
    for a in range(6):
        acc = 0.5 * hk * (xi1[a] + xi2[a])
        for b in range(6):
            acc += c * ad1[a, b] * xi2[b]
        Om[a] = acc
        for j in range(n):
            acc = 0.5 * hk * (Phi1[k, a, j] + Phi2[k, a, j])
            for b in range(6):
                acc += c * (ad1[a, b] * Phi2[k, b, j] - ad2[a, b] * Phi1[k, b, j])
            Psi[a, j] = acc
    return c


@_njit
def _jacobian_step_tangent(k, Phi1, Phi2, c, Psi, T, dTs, AdG, S, B, dS, P, Pa, AT, dPsi, e1, e2, e3):  # noqa: ANN001, ANN201, PLR0913
    """dS[j] += ∂B_k/∂q_j for every j (module docstring): the tangent of the spatial Jacobian's increment
    B_k = Ad_{g_k} T Ψ, with S = S_k (before the increment), dTs[a] = dT[e_a] and work arrays P, Pa, AT, dPsi,
    e1..e3. Shared with :mod:`collocate.soft.kernel_position`."""
    n = Psi.shape[1]
    for a in range(6):
        _mm(dTs[a], Psi, Pa)
        _mm(AdG, Pa, P[a])  # Ad_g dT[e_a] Ψ
    _mm(AdG, T, AT)
    for j in range(n):
        # ∂B/∂q_j = ad_{S e_j} B + Ad_g dT[Ψ e_j] Ψ + (Ad_g T) ∂Ψ/∂q_j
        D = dS[j]
        for r in range(6):
            for i in range(n):
                acc = 0.0
                for a in range(6):
                    acc += Psi[a, j] * P[a, r, i]
                D[r, i] += acc
        for a in range(6):
            e1[a] = Phi1[k, a, j]
            e2[a] = Phi2[k, a, j]
            e3[a] = S[a, j]
        for i in range(n):
            dPsi[:, i] = 0.0
        _ad_add(e1, Phi2[k], dPsi, c)
        _ad_add(e2, Phi1[k], dPsi, -c)
        _mm_add(AT, dPsi, D)
        _ad_add(e3, B, D, 1.0)


@_njit
def gravity_hessian_kernel(q, Phi1, Phi2, h, is_gauss, w_node, Ms_node, g0, grav, xs):  # noqa: ANN001, ANN201, PLR0913, PLR0915
    """∇²U_g(q), (n, n), of a linear-basis rod; arguments are the `Rod`'s precomputed arrays (kernel.py)."""
    I = h.size
    n = q.size
    H = np.zeros((n, n))
    g = g0.copy()
    S = np.zeros((6, n))
    dS = np.zeros((n, 6, n))  # dS[j] = ∂S/∂q_j at the current node
    xi1 = np.empty(6)
    xi2 = np.empty(6)
    Om = np.empty(6)
    ad1 = np.empty((6, 6))
    ad2 = np.empty((6, 6))
    AdG = np.empty((6, 6))
    Psi = np.empty((6, n))
    dPsi = np.empty((6, n))
    Tc = np.empty((6, 6), dtype=np.complex128)
    c1 = np.empty((6, 6), dtype=np.complex128)
    c2 = np.empty((6, 6), dtype=np.complex128)
    c3 = np.empty((6, 6), dtype=np.complex128)
    c4 = np.empty((6, 6), dtype=np.complex128)
    T = np.empty((6, 6))
    dTs = np.empty((6, 6, 6))  # dTs[a] = dT[e_a]
    TPsi = np.empty((6, n))
    B = np.empty((6, n))
    E = np.empty((4, 4))
    gn = np.empty((4, 4))
    z = np.empty(6, dtype=np.complex128)
    e1 = np.empty(6)
    e2 = np.empty(6)
    dp = np.empty((3, n))
    P = np.empty((6, 6, n))  # P[a] = Ad_g dT[e_a] Ψ
    Pa = np.empty((6, n))
    AT = np.empty((6, 6))
    e3 = np.empty(6)
    for k in range(I):
        c = _magnus_step(k, q, Phi1, Phi2, h, xs, xi1, xi2, ad1, ad2, Om, Psi)
        for a in range(6):
            z[a] = Om[a] + 0j
        _tangent(z, Tc, c1, c2, c3, c4)
        for a in range(6):
            for b in range(6):
                T[a, b] = Tc[a, b].real
        _Ad(g, AdG, False)
        _mm(T, Psi, TPsi)
        _mm(AdG, TPsi, B)
        # dT is linear in its direction: dT[Ψ e_j] Ψ = Σ_a Ψ_aj (dT[e_a] Ψ), six complex tangents per interval
        for a in range(6):
            for b in range(6):
                z[b] = Om[b] + (1j * _CSTEP if a == b else 0j)
            _tangent(z, Tc, c1, c2, c3, c4)
            for r in range(6):
                for b in range(6):
                    dTs[a, r, b] = Tc[r, b].imag / _CSTEP
        _jacobian_step_tangent(k, Phi1, Phi2, c, Psi, T, dTs, AdG, S, B, dS, P, Pa, AT, dPsi, e1, e2, e3)
        for a in range(6):
            for i in range(n):
                S[a, i] += B[a, i]
        _exp_pose(Om, E)
        _mm(g, E, gn)
        for a in range(4):
            for b in range(4):
                g[a, b] = gn[a, b]
        if not is_gauss[k + 1]:
            continue
        mass = w_node[k + 1] * Ms_node[k + 1, 3]
        px, py, pz = g[0, 3], g[1, 3], g[2, 3]
        for j in range(n):  # ∂p/∂q_j = v_j + ω_j × p
            dp[0, j] = S[3, j] + S[1, j] * pz - S[2, j] * py
            dp[1, j] = S[4, j] + S[2, j] * px - S[0, j] * pz
            dp[2, j] = S[5, j] + S[0, j] * py - S[1, j] * px
        for j in range(n):
            D = dS[j]
            for i in range(n):
                # ∂v_i/∂q_j + ∂ω_i/∂q_j × p + ω_i × ∂p/∂q_j
                r0 = D[3, i] + D[1, i] * pz - D[2, i] * py + S[1, i] * dp[2, j] - S[2, i] * dp[1, j]
                r1 = D[4, i] + D[2, i] * px - D[0, i] * pz + S[2, i] * dp[0, j] - S[0, i] * dp[2, j]
                r2 = D[5, i] + D[0, i] * py - D[1, i] * px + S[0, i] * dp[1, j] - S[1, i] * dp[0, j]
                H[i, j] -= mass * (grav[0] * r0 + grav[1] * r1 + grav[2] * r2)
    return H

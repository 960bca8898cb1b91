"""Compiled (numba) derivatives of a linear-basis GVS rod's gravity potential: ∇U_g(q) and ∇²U_g(q), one pass.

Same recursion as :mod:`collocate.soft.kernel` (Magnus/Zanna steps, spatial-frame cumulative sums; module
docstring of :mod:`collocate.soft.rod`), differentiated once more in q. With S_k = Ad_{g_k} J_k the spatial
Jacobian at node k (S_0 = 0, fixed base) and B_k = Ad_{g_k} T_{Ω_k} Ψ_k its increment, S_{k+1} = S_k + B_k and

    ∂B_k/∂q_j = ad_{S_k e_j} B_k + Ad_{g_k} (dT_{Ω_k}[Ψ_k e_j] Ψ_k + T_{Ω_k} ∂Ψ_k/∂q_j),
    ∂Ψ_k/∂q_j = √3 h²/12 (ad_{Φ_1 e_j} Φ_2 − ad_{Φ_2 e_j} Φ_1)                 (linear basis: ∂ξ/∂q_j = Φ e_j),

using ∂Ad_g/∂q_j = ad_{S e_j} Ad_g (spatial twist of the variation) and the directional derivative dT of the
tangent operator T = I + Σ_p f_p(s) ad_Ω^p along the unit twists, in real arithmetic (product rule on the powers
of ad_Ω, f_p' by the complex step on the scalar s: exact to round-off, f_p is analytic in s). The position of
a cross-section moves as ∂p/∂q_i = v_i + ω_i × p with (ω_i; v_i) = S e_i, so with U_g = −Σ_g m_g g_vecᵀ p_g
(m_g = w_g ρA_g, Gauss quadrature of −∫ ρA g_vecᵀ p dX)

    ∂U_g/∂q_i = −Σ_g m_g g_vecᵀ (v_i + ω_i × p),
    ∂²U_g/∂q_i∂q_j = −Σ_g m_g g_vecᵀ (∂v_i/∂q_j + ∂ω_i/∂q_j × p + ω_i × (v_j + ω_j × p)),

the gradient on the way (the certificate needs both at each sample: one call instead of a dynamics call
beside the Hessian's). Only the triangle i ≥ j of ∂S_i/∂q_j is accumulated (see the kernel). Cost
O(I n² ·6²) per call (I Magnus intervals); the elastic part K and the actuation term ∂(A u)/∂q are added by
:mod:`collocate.soft.rod_derivatives`. Why hand-written: no library differentiates a GVS rod; tests compare with
finite differences of τ_g and with the dynamics kernel's gravity force.
"""

from __future__ import annotations

import numpy as np

from collocate.soft.kernel import _C4, _CSTEP, _Ad, _ad, _coeffs, _mm, _njit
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
def _mm_v(A, B, out):  # noqa: ANN001, ANN202 - out = A @ B with the innermost loop over B's rows (SIMD, no reduction)
    for i in range(A.shape[0]):
        for j in range(B.shape[1]):
            out[i, j] = 0.0
        for k in range(A.shape[1]):
            a = A[i, k]
            for j in range(B.shape[1]):
                out[i, j] += a * B[k, j]


@_njit
def _sparse_left(S, Y, out, scale):  # noqa: ANN001, ANN202 - out += scale · S @ Y for a sparse S (ad of a unit twist)
    for i in range(6):
        for k in range(6):
            s = S[i, k]
            if s != 0.0:
                for j in range(Y.shape[1]):
                    out[i, j] += scale * s * Y[k, j]


@_njit
def _sparse_right(Y, S, out, scale):  # noqa: ANN001, ANN202 - out += scale · Y @ S for a sparse S (6, 6)
    for k in range(6):
        for j in range(6):
            s = S[k, j]
            if s != 0.0:
                for i in range(Y.shape[0]):
                    out[i, j] += scale * Y[i, k] * s


@_njit
def _tangent_derivatives(Om, T, dT):  # noqa: ANN001, ANN202 - T(Ω) and dT[e_a] (6, 6, 6), real
    """T = I + Σ_p f_p X^p (X = ad_Ω, f_p(s), s = ω·ω) and its directional derivatives along the unit twists e_a:

        dT[e_a] = 2 ω_a Σ_p f_p'(s) X^p + f_1 D + f_2 (D X + X D) + f_3 (D X² + X D X + X² D)
                  + f_4 (D X³ + X D X² + X² D X + X³ D),   D = ad_{e_a} (ω_a = 0 for the linear a ≥ 3),

    with f_p' by the complex step on the scalar s (f_p is analytic in s); the products with the sparse D cost a
    few operations each, only X D X, X D X² and X² D X are dense (real arithmetic throughout).
    """
    X = np.empty((6, 6))
    X2 = np.empty((6, 6))
    X3 = np.empty((6, 6))
    X4 = np.empty((6, 6))
    _ad(Om, X)
    _mm_v(X, X, X2)
    _mm_v(X2, X, X3)
    _mm_v(X2, X2, X4)
    s = Om[0] * Om[0] + Om[1] * Om[1] + Om[2] * Om[2]
    fc = _coeffs(s + 0j, _TAN_COEFFS, 1)
    fd = _coeffs(s + 1j * _CSTEP, _TAN_COEFFS, 1)
    f1, f2, f3, f4 = fc[0].real, fc[1].real, fc[2].real, fc[3].real
    for i in range(6):
        for j in range(6):
            T[i, j] = f1 * X[i, j] + f2 * X2[i, j] + f3 * X3[i, j] + f4 * X4[i, j]
        T[i, i] += 1.0
    e = np.zeros(6)
    D = np.empty((6, 6))
    L1 = np.empty((6, 6))
    L2 = np.empty((6, 6))
    XL = np.empty((6, 6))
    for a in range(6):
        e[:] = 0.0
        e[a] = 1.0
        _ad(e, D)
        out = dT[a]
        ds = 2.0 * Om[a] if a < 3 else 0.0
        g1, g2, g3, g4 = (ds * fd[0].imag / _CSTEP, ds * fd[1].imag / _CSTEP, ds * fd[2].imag / _CSTEP,
                          ds * fd[3].imag / _CSTEP)
        for i in range(6):
            for j in range(6):
                out[i, j] = g1 * X[i, j] + g2 * X2[i, j] + g3 * X3[i, j] + g4 * X4[i, j] + f1 * D[i, j]
        L1[:, :] = 0.0
        L2[:, :] = 0.0
        _sparse_left(D, X, L1, 1.0)  # D X
        _sparse_left(D, X2, L2, 1.0)  # D X²
        _sparse_left(D, X, out, f2)
        _sparse_right(X, D, out, f2)
        _sparse_left(D, X2, out, f3)
        _sparse_right(X2, D, out, f3)
        _sparse_left(D, X3, out, f4)
        _sparse_right(X3, D, out, f4)
        _mm_v(X, L1, XL)  # X D X
        for i in range(6):
            for j in range(6):
                out[i, j] += f3 * XL[i, j]
        _mm_v(X, L2, XL)  # X D X²
        for i in range(6):
            for j in range(6):
                out[i, j] += f4 * XL[i, j]
        _mm_v(X2, L1, XL)  # X² D X
        for i in range(6):
            for j in range(6):
                out[i, j] += f4 * XL[i, j]


@_njit
def _ad_add_from(x, Y, out, scale, start):  # noqa: ANN001, ANN202 - out[:, i] += scale · ad_x Y[:, i] for i ≥ start
    w0, w1, w2, v0, v1, v2 = x[0], x[1], x[2], x[3], x[4], x[5]
    for i in range(start, Y.shape[1]):
        a0, a1, a2, b0, b1, b2 = Y[0, i], Y[1, i], Y[2, i], Y[3, i], Y[4, i], Y[5, i]
        out[0, i] += scale * (w1 * a2 - w2 * a1)
        out[1, i] += scale * (w2 * a0 - w0 * a2)
        out[2, i] += scale * (w0 * a1 - w1 * a0)
        out[3, i] += scale * (v1 * a2 - v2 * a1 + w1 * b2 - w2 * b1)
        out[4, i] += scale * (v2 * a0 - v0 * a2 + w2 * b0 - w0 * b2)
        out[5, i] += scale * (v0 * a1 - v1 * a0 + w0 * b1 - w1 * b0)


@_njit
def gravity_derivatives_kernel(q, Phi1, Phi2, h, is_gauss, w_node, Ms_node, g0, grav, xs):  # noqa: ANN001, ANN201, PLR0913, PLR0915
    """(∇U_g (n,), ∇²U_g (n, n)) of a linear-basis rod in one pass; arguments are the `Rod`'s precomputed arrays
    (kernel.py). Only the columns i ≥ j of ∂S/∂q_j are accumulated: ∂B_i/∂q_j needs S, B and Ψ alone, never
    another entry of ∂S, and the Hessian entry (i, j) reads column i of ∂S/∂q_j only, so the triangle is
    self-contained; H is filled by symmetry (exactly symmetric)."""
    I = h.size
    n = q.size
    H = np.zeros((n, n))
    grad = np.zeros(n)
    g = g0.copy()
    S = np.zeros((6, n))
    dS = np.zeros((n, 6, n))  # dS[j][:, i] = ∂S_i/∂q_j at the current node (i ≥ j)
    xi1 = np.empty(6)
    xi2 = np.empty(6)
    Om = np.empty(6)
    ad1 = np.empty((6, 6))
    ad2 = np.empty((6, 6))
    AdG = np.empty((6, 6))
    Psi = np.empty((6, n))
    dPsi = np.empty((6, n))
    T = np.empty((6, 6))
    dT = np.empty((6, 6, 6))
    AdT = np.empty((6, 6))
    TPsi = np.empty((6, n))
    B = np.empty((6, n))
    E = np.empty((4, 4))
    gn = np.empty((4, 4))
    e1 = np.empty(6)
    e2 = np.empty(6)
    e3 = np.empty(6)
    dp = np.empty((3, n))
    P = np.empty((6, 6, n))  # P[a] = Ad_g dT[e_a] Ψ
    AT = np.empty((6, 6))
    for k in range(I):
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
        _tangent_derivatives(Om, T, dT)
        _Ad(g, AdG, False)
        _mm_v(T, Psi, TPsi)
        _mm_v(AdG, TPsi, B)
        for a in range(6):  # dT is linear in its direction: dT[Ψ e_j] Ψ = Σ_a Ψ_aj (dT[e_a] Ψ)
            _mm_v(AdG, dT[a], AdT)
            _mm_v(AdT, Psi, P[a])
        _mm_v(AdG, T, AT)
        for j in range(n):
            # ∂B/∂q_j = ad_{S e_j} B + Ad_g dT[Ψ e_j] Ψ + (Ad_g T) ∂Ψ/∂q_j, columns i ≥ j
            D = dS[j]
            for a in range(6):
                w = Psi[a, j]
                for r in range(6):
                    for i in range(j, n):
                        D[r, i] += w * P[a, r, i]
            for a in range(6):
                e1[a] = Phi1[k, a, j]
                e2[a] = Phi2[k, a, j]
                e3[a] = S[a, j]
            for a in range(6):
                for i in range(j, n):
                    dPsi[a, i] = 0.0
            _ad_add_from(e1, Phi2[k], dPsi, c, j)
            _ad_add_from(e2, Phi1[k], dPsi, -c, j)
            for r in range(6):
                for b in range(6):
                    w = AT[r, b]
                    for i in range(j, n):
                        D[r, i] += w * dPsi[b, i]
            _ad_add_from(e3, B, D, 1.0, j)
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
        for j in range(n):  # ∂p/∂q_j = v_j + ω_j × p;  ∂U_g/∂q_j = −m g_vecᵀ ∂p/∂q_j
            dp[0, j] = S[3, j] + S[1, j] * pz - S[2, j] * py
            dp[1, j] = S[4, j] + S[2, j] * px - S[0, j] * pz
            dp[2, j] = S[5, j] + S[0, j] * py - S[1, j] * px
            grad[j] -= mass * (grav[0] * dp[0, j] + grav[1] * dp[1, j] + grav[2] * dp[2, j])
        for j in range(n):
            D = dS[j]
            for i in range(j, n):
                # ∂v_i/∂q_j + ∂ω_i/∂q_j × p + ω_i × ∂p/∂q_j
                r0 = D[3, i] + D[1, i] * pz - D[2, i] * py + S[1, i] * dp[2, j] - S[2, i] * dp[1, j]
                r1 = D[4, i] + D[2, i] * px - D[0, i] * pz + S[2, i] * dp[0, j] - S[0, i] * dp[2, j]
                r2 = D[5, i] + D[0, i] * py - D[1, i] * px + S[0, i] * dp[1, j] - S[1, i] * dp[0, j]
                H[i, j] -= mass * (grav[0] * r0 + grav[1] * r1 + grav[2] * r2)
    for j in range(n):
        for i in range(j + 1, n):
            H[j, i] = H[i, j]
    return grad, H

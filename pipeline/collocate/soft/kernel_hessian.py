"""Compiled (numba) derivatives of a linear-basis GVS rod's gravity potential: ∇U_g(q) and ∇²U_g(q), one call.

Same recursion as :mod:`collocate.soft.kernel` (Magnus/Zanna steps, spatial-frame cumulative sums; module
docstring of :mod:`collocate.soft.rod`), differentiated once more in q. With S_k = Ad_{g_k} J_k the spatial
Jacobian at node k (S_0 = 0, fixed base) and B_k = Ad_{g_k} T_{Ω_k} Ψ_k its increment, S_{k+1} = S_k + B_k.
A cross-section moves as ∂p/∂q_i = v_i + ω_i × p with (ω_i; v_i) = S e_i, so with U_g = −Σ_g m_g g_vecᵀ p_g
(m_g = w_g ρA_g, Gauss quadrature of −∫ ρA g_vecᵀ p dX) and the spatial gravity wrench of a node
w_g = m_g (p_g × g_vec; g_vec),

    ∂U_g/∂q_i = −Σ_g m_g g_vecᵀ (v_i + ω_i × p_g) = −Σ_k (B_k e_i)ᵀ W_k,    W_k = Σ_{g > k} w_g,

the wrench of everything beyond interval k (a backward sum). Differentiating once more (adjoint form: only
contractions with the 6-vector W_k, never the (6, n, n) tensor ∂S/∂q),

    ∂²U_g/∂q_i∂q_j = −Σ_k [ (∂B_k/∂q_j e_i)ᵀ W_k + (B_k e_i)ᵀ (Z_k e_j × g_vec; 0) ],   Z_k = Σ_{g > k} m_g ∂p_g/∂q,
    ∂B_k/∂q_j = ad_{S_k e_j} B_k + Ad_{g_k} (dT_{Ω_k}[Ψ_k e_j] Ψ_k + T_{Ω_k} ∂Ψ_k/∂q_j),
    ∂Ψ_k/∂q_j = √3 h²/12 (ad_{Φ_1 e_j} Φ_2 − ad_{Φ_2 e_j} Φ_1)                 (linear basis: ∂ξ/∂q_j = Φ e_j),

using ∂Ad_g/∂q_j = ad_{S e_j} Ad_g (spatial twist of the variation). Each term is a pairing: with
W̄ = Ad_gᵀ W and w̃ = Tᵀ W̄, (ad_s b)ᵀ W = (ad_sᵀ W)ᵀ b, (Ad_g dT[Ψ e_j] Ψ e_i)ᵀ W = Σ_a Ψ_aj ρ_aᵀ Ψ e_i with
ρ_a = dT[e_a]ᵀ W̄ (matrix-free: the product rule on the powers of ad_Ωᵀ applied to W̄, the coefficients'
derivatives f_p'(s) by the complex step on the scalar s, exact to round-off since f_p is analytic in s), and (Ad_g T ad_x y)ᵀ W = (ad_xᵀ w̃)ᵀ y. A forward sweep
stores Ω, Ψ, T, Ad_g, B, S per interval and ∂p/∂q, p at the Gauss nodes (and accumulates ∇U_g); a backward
sweep accumulates W, Z and the triangle i ≥ j of H (symmetric: filled by symmetry). Cost ≈ 27 I n²/2 products
(I Magnus intervals), against 6²·2 I n² of differentiating S itself; the gradient comes on the way (the
certificate needs both at each sample: one call instead of a dynamics call beside the Hessian's). The elastic
part K and the actuation term ∂(A u)/∂q are added by :mod:`collocate.soft.rod_derivatives`. Why hand-written:
no library differentiates a GVS rod; tests compare with finite differences of τ_g and with the dynamics
kernel's gravity force.
"""

from __future__ import annotations

import numpy as np

from collocate.soft.kernel import _C4, _CSTEP, _actuation_point, _Ad, _ad, _coeffs, _mm, _mm_add, _njit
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
def _advance_pose(Om, g, E, gn):  # noqa: ANN001, ANN202 - g ← g exp(Ω̂) (E, gn: (4, 4) work arrays)
    _exp_pose(Om, E)
    _mm(g, E, gn)
    for a in range(4):
        for b in range(4):
            g[a, b] = gn[a, b]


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
def _adT_apply(x, w, out):  # noqa: ANN001, ANN202 - out = ad_xᵀ w = (−ω × a − v × b; −ω × b), x = (ω; v), w = (a; b)
    o0, o1, o2, v0, v1, v2 = x[0], x[1], x[2], x[3], x[4], x[5]
    a0, a1, a2, b0, b1, b2 = w[0], w[1], w[2], w[3], w[4], w[5]
    out[0] = -(o1 * a2 - o2 * a1) - (v1 * b2 - v2 * b1)
    out[1] = -(o2 * a0 - o0 * a2) - (v2 * b0 - v0 * b2)
    out[2] = -(o0 * a1 - o1 * a0) - (v0 * b1 - v1 * b0)
    out[3] = -(o1 * b2 - o2 * b1)
    out[4] = -(o2 * b0 - o0 * b2)
    out[5] = -(o0 * b1 - o1 * b0)


@_njit
def _tangent_transpose_derivatives(Om, w, Rho):  # noqa: ANN001, ANN202 - Rho[a] = dT[e_a]ᵀ w, a = 0..5 (real)
    """The rows ρ_a = dT_Ω[e_a]ᵀ w of T(Ω)ᵀ w = Σ_p f_p(s) (Xᵀ)^p w (X = ad_Ω, s = ω·ω, f_0 = 1) differentiated
    along the unit twists: with v_r = (Xᵀ)^r w and D = ad_{e_a},

        ρ_a = 2 ω_a Σ_p f_p'(s) v_p + Dᵀu_0 + Xᵀ(Dᵀu_1 + Xᵀ(Dᵀu_2 + Xᵀ Dᵀu_3)),   u_r = Σ_{p > r} f_p v_{p−1−r}

    (product rule on (Xᵀ)^p, grouped by the power of Xᵀ left of D; ω_a = 0 for a ≥ 3). f_p' by the complex step
    on the scalar s (f_p is analytic in s): one complex coefficient evaluation per interval, the rest real."""
    s = Om[0] * Om[0] + Om[1] * Om[1] + Om[2] * Om[2]
    fc = _coeffs(s + 0j, _TAN_COEFFS, 1)
    fd = _coeffs(s + 1j * _CSTEP, _TAN_COEFFS, 1)
    V = np.empty((5, 6))
    for i in range(6):
        V[0, i] = w[i]
    for p in range(4):
        _adT_apply(Om, V[p], V[p + 1])
    f = np.empty(5)
    f[0] = 1.0
    wp = np.zeros(6)
    for p in range(4):
        f[p + 1] = fc[p].real
        fpp = fd[p].imag / _CSTEP
        for i in range(6):
            wp[i] += fpp * V[p + 1, i]
    U = np.zeros((4, 6))
    for r in range(4):
        for p in range(r + 1, 5):
            for i in range(6):
                U[r, i] += f[p] * V[p - 1 - r, i]
    e = np.zeros(6)
    t = np.empty(6)
    x = np.empty(6)
    y = np.empty(6)
    for a in range(6):
        e[:] = 0.0
        e[a] = 1.0
        _adT_apply(e, U[3], t)
        for r in (2, 1, 0):  # t ← Dᵀu_r + Xᵀ t
            _adT_apply(Om, t, x)
            _adT_apply(e, U[r], y)
            for i in range(6):
                t[i] = y[i] + x[i]
        ds = 2.0 * Om[a] if a < 3 else 0.0
        for i in range(6):
            Rho[a, i] = t[i] + ds * wp[i]


@_njit
def _tangent_real(Om, T):  # noqa: ANN001, ANN202 - T(Ω) = I + f1 X + f2 X² + f3 X³ + f4 X⁴, X = ad_Ω (real)
    X = np.empty((6, 6))
    X2 = np.empty((6, 6))
    X3 = np.empty((6, 6))
    X4 = np.empty((6, 6))
    _ad(Om, X)
    _mm(X, X, X2)
    _mm(X2, X, X3)
    _mm(X2, X2, X4)
    f = _coeffs(Om[0] * Om[0] + Om[1] * Om[1] + Om[2] * Om[2] + 0j, _TAN_COEFFS, 1)
    f1, f2, f3, f4 = f[0].real, f[1].real, f[2].real, f[3].real
    for i in range(6):
        for j in range(6):
            T[i, j] = f1 * X[i, j] + f2 * X2[i, j] + f3 * X3[i, j] + f4 * X4[i, j]
        T[i, i] += 1.0


@_njit
def _forward(q, Phi1, Phi2, h, is_gauss, w_node, Ms_node, g0, grav, xs, Om, Psi, T, AdG, B, S0, dp, pos, grad):  # noqa: ANN001, ANN202, PLR0913
    """Forward sweep: per interval k, Ω_k, Ψ_k, T_k, Ad_{g_k}, B_k and S_k (before the step) into the arrays; at
    each Gauss node ∂p/∂q (3, n) into dp[k + 1], p into pos[k + 1] and its share of ∇U_g into grad (the wrench's pairing)."""
    I = h.size
    n = q.size
    g = g0.copy()
    S = np.zeros((6, n))
    xi1 = np.empty(6)
    xi2 = np.empty(6)
    ad1 = np.empty((6, 6))
    ad2 = np.empty((6, 6))
    TPsi = np.empty((6, n))
    E = np.empty((4, 4))
    gn = np.empty((4, 4))
    for k in range(I):
        _magnus_step(k, q, Phi1, Phi2, h, xs, xi1, xi2, ad1, ad2, Om[k], Psi[k])
        _tangent_real(Om[k], T[k])
        _Ad(g, AdG[k], False)
        _mm(T[k], Psi[k], TPsi)
        _mm(AdG[k], TPsi, B[k])
        for a in range(6):
            for i in range(n):
                S0[k, a, i] = S[a, i]
                S[a, i] += B[k, a, i]
        _advance_pose(Om[k], g, E, gn)
        if not is_gauss[k + 1]:
            continue
        mass = w_node[k + 1] * Ms_node[k + 1, 3]
        px, py, pz = g[0, 3], g[1, 3], g[2, 3]
        D = dp[k + 1]
        for j in range(n):  # ∂p/∂q_j = v_j + ω_j × p;  ∂U_g/∂q_j = −m g_vecᵀ ∂p/∂q_j
            D[0, j] = S[3, j] + S[1, j] * pz - S[2, j] * py
            D[1, j] = S[4, j] + S[2, j] * px - S[0, j] * pz
            D[2, j] = S[5, j] + S[0, j] * py - S[1, j] * px
            grad[j] -= mass * (grav[0] * D[0, j] + grav[1] * D[1, j] + grav[2] * D[2, j])
        pos[k + 1, 0], pos[k + 1, 1], pos[k + 1, 2] = px, py, pz


@_njit
def gravity_derivatives_kernel(q, Phi1, Phi2, h, is_gauss, w_node, Ms_node, g0, grav, xs):  # noqa: ANN001, ANN201, PLR0913, PLR0915
    """(∇U_g (n,), ∇²U_g (n, n)) of a linear-basis rod in one forward and one backward sweep; arguments are the
    `Rod`'s precomputed arrays (kernel.py). See the module docstring for the adjoint form."""
    I = h.size
    n = q.size
    Om = np.empty((I, 6))
    Psi = np.empty((I, 6, n))
    T = np.empty((I, 6, 6))
    AdG = np.empty((I, 6, 6))
    B = np.empty((I, 6, n))
    S0 = np.empty((I, 6, n))
    dp = np.zeros((I + 1, 3, n))
    pos = np.zeros((I + 1, 3))
    grad = np.zeros(n)
    _forward(q, Phi1, Phi2, h, is_gauss, w_node, Ms_node, g0, grav, xs, Om, Psi, T, AdG, B, S0, dp, pos, grad)
    H = np.zeros((n, n))
    W = np.zeros(6)  # Σ_{g > k} w_g, w_g = m_g (p_g × g_vec; g_vec)
    Z = np.zeros((3, n))  # Σ_{g > k} m_g ∂p_g/∂q
    Wb = np.empty(6)
    wt = np.empty(6)
    Rho = np.empty((6, 6))
    M2 = np.empty((6, n))
    u = np.empty(6)
    al = np.empty(6)
    be = np.empty(6)
    x = np.empty(6)
    zg = np.empty(3)
    for k in range(I - 1, -1, -1):
        if is_gauss[k + 1]:
            mass = w_node[k + 1] * Ms_node[k + 1, 3]
            px, py, pz = pos[k + 1, 0], pos[k + 1, 1], pos[k + 1, 2]
            W[0] += mass * (py * grav[2] - pz * grav[1])
            W[1] += mass * (pz * grav[0] - px * grav[2])
            W[2] += mass * (px * grav[1] - py * grav[0])
            for a in range(3):
                W[3 + a] += mass * grav[a]
                for j in range(n):
                    Z[a, j] += mass * dp[k + 1, a, j]
        hk = h[k]
        c = _C4 * hk * hk
        for a in range(6):  # W̄ = Ad_gᵀ W, w̃ = Tᵀ W̄
            acc = 0.0
            for b in range(6):
                acc += AdG[k, b, a] * W[b]
            Wb[a] = acc
        for a in range(6):
            acc = 0.0
            for b in range(6):
                acc += T[k, b, a] * Wb[b]
            wt[a] = acc
        _tangent_transpose_derivatives(Om[k], Wb, Rho)
        _mm(Rho, Psi[k], M2)  # M2[a, i] = ρ_a · Ψ e_i
        for j in range(n):
            for a in range(6):
                x[a] = S0[k, a, j]
            _adT_apply(x, W, u)  # u_j = ad_{S e_j}ᵀ W
            for a in range(6):
                x[a] = Phi1[k, a, j]
            _adT_apply(x, wt, al)  # α_j = ad_{Φ1 e_j}ᵀ w̃
            for a in range(6):
                x[a] = Phi2[k, a, j]
            _adT_apply(x, wt, be)  # β_j = ad_{Φ2 e_j}ᵀ w̃
            zg[0] = Z[1, j] * grav[2] - Z[2, j] * grav[1]  # Z e_j × g_vec
            zg[1] = Z[2, j] * grav[0] - Z[0, j] * grav[2]
            zg[2] = Z[0, j] * grav[1] - Z[1, j] * grav[0]
            for i in range(j, n):
                acc = 0.0
                for a in range(6):
                    acc += u[a] * B[k, a, i] + Psi[k, a, j] * M2[a, i] \
                        + c * (al[a] * Phi2[k, a, i] - be[a] * Phi1[k, a, i])
                for a in range(3):
                    acc += B[k, a, i] * zg[a]
                H[i, j] -= acc
    for j in range(n):
        for i in range(j + 1, n):
            H[j, i] = H[i, j]
    return grad, H


@_njit
def actuation_derivatives_kernel(q, Phi_a, d_a, dp_a, W_a, sign, xs):  # noqa: ANN001, ANN201
    """(A(q) (n, m), ∂a_i/∂q (m, n, n)) of thread-like actuators from one evaluation of the actuation points.

    At point p, τ = ν + d' − d̃ k, t = τ/‖τ‖, φ_a = (d̃ t; t) (eq. (19)) and X_p = ∂τ/∂q = Φ_p[3:] − d̃ Φ_p[:3];
    a_i = s_i Σ_p W_ip Φ_pᵀ φ_a,p and, since ∂φ_a/∂ξ = B_pᵀ(I − t tᵀ)B_p/‖τ‖ (:mod:`collocate.soft.rod_derivatives`),

        ∂a_i/∂q = s_i Σ_p (W_ip/‖τ_p‖) (X_pᵀ X_p − b_p b_pᵀ),   b_p = X_pᵀ t_p,

    symmetric (a_i = ∇y_i): only the triangle is summed, then mirrored. Points outside actuator i's span
    (W_ip = 0) are skipped."""
    n = q.size
    m = W_a.shape[0]
    P = Phi_a.shape[0]
    A = np.zeros((n, m))
    dA = np.zeros((m, n, n))
    X = np.empty((3, n))
    b = np.empty(n)
    Gp = np.empty(n)
    xi = np.empty(6)
    tau = np.empty(3)
    t = np.empty(3)
    phi = np.empty(6)
    for p in range(P):
        d = d_a[p]
        nrm = _actuation_point(Phi_a, p, xs, q, d, dp_a[p], xi, tau, t, phi)
        t0, t1, t2 = t[0], t[1], t[2]
        for j in range(n):
            acc = 0.0
            for a in range(6):
                acc += Phi_a[p, a, j] * phi[a]
            Gp[j] = acc
            X[0, j] = Phi_a[p, 3, j] + Phi_a[p, 1, j] * d[2] - Phi_a[p, 2, j] * d[1]
            X[1, j] = Phi_a[p, 4, j] + Phi_a[p, 2, j] * d[0] - Phi_a[p, 0, j] * d[2]
            X[2, j] = Phi_a[p, 5, j] + Phi_a[p, 0, j] * d[1] - Phi_a[p, 1, j] * d[0]
            b[j] = X[0, j] * t0 + X[1, j] * t1 + X[2, j] * t2
        for i in range(m):
            w = W_a[i, p]
            if w == 0.0:
                continue
            for j in range(n):
                A[j, i] += sign[i] * w * Gp[j]
            c = sign[i] * w / nrm
            D = dA[i]
            for j in range(n):
                for k in range(j, n):
                    D[j, k] += c * (X[0, j] * X[0, k] + X[1, j] * X[1, k] + X[2, j] * X[2, k] - b[j] * b[k])
    for i in range(m):
        for j in range(n):
            for k in range(j + 1, n):
                dA[i, k, j] = dA[i, j, k]
    return A, dA

"""Compiled (numba) position Jacobian of the inverse dynamics of a linear-basis GVS rod, for the implicit solver.

The inverse dynamics ID(q, q̇, q̈) = M(q) q̈ + bias(q, q̇) is, with the recursion of :mod:`collocate.soft.kernel`
(module docstring of :mod:`collocate.soft.rod`; body acceleration η̇_g = J_g q̈ + (J̇ q̇)_g),

    ID = K q + D q̇ + Σ_g J_gᵀ F_g,   F_g = w_g (M_s η̇_g − ad_{η_g}ᵀ M_s η_g) − w_g ρA_g (0; R_gᵀ g_vec).

This kernel propagates forward-mode tangents in all n directions q_j at once through the same recursion. In the
spatial frame (S = Ad_g J, σ_j = S e_j the spatial twist of the variation, δg g⁻¹ = σ̂_j, so δAd_g = ad_σ Ad_g):

    δB_k        = ad_{σ_j} B_k + Ad_{g_k}(dT[Ψ e_j] Ψ + T ∂Ψ/∂q_j)                 (:mod:`.kernel_hessian`),
    δ(Ad_g ι)_k = ad_{σ_j} Ad_{g_k} ι_k + Ad_{g_k} δι_k,
    δι = −ad_{TΩ̇} δη + ad_η (dT[Ψ e_j] Ω̇ + T δΩ̇) + d²T[Ψ e_j][Ω̇] Ω̇ + dT[δΩ̇] Ω̇ + dT[Ω̇] δΩ̇ + dT[Ψ e_j] Ψ̇q̇,
    δΩ̇ = √3 h²/12 (ad_{ξ̇_1} Φ_2 − ad_{ξ̇_2} Φ_1) e_j,   δη = Ad_g⁻¹(δS q̇ + ad_{S q̇} σ_j)

(ι and Ψ̇q̇ = 2 √3 h²/12 ad_{ξ̇_1} ξ̇_2 as in :mod:`collocate.soft.kernel_velocity`; Ψ̇q̇ does not depend on q for a
linear basis), and at a Gauss point, with the spatial wrench F^s = Ad_g^{-T} F and a = (Σ_l Ad ι)_g + S q̈,

    ∂(J_gᵀ F_g)/∂q_j = (δS e_i)ᵀ F^s + J_gᵀ δF_g + (ad_{S e_i} σ_j)ᵀ F^s   (row i),
    δF = w (M_s δη̇ − (C(M_s η) + ad_ηᵀ M_s) δη) − w ρA Rᵀ (g_vec × σ_j,ω),
    δη̇ = Ad_g⁻¹(δ(Σ Ad ι) + δS q̈ + ad_a σ_j),   C(m; f) = [m̃ f̃; f̃ 0]  (ad_yᵀ x = C(x) y).

The tangent operator T = I + Σ_p f_p(s) ad_Ω^p (s = ω·ω of Ω, p = 1..4, the closed forms of
:mod:`collocate.soft.lie`) and its first and second directional derivatives are evaluated in closed form
(:func:`_tangent_jet`, :func:`_tangent_curvature`): the f_p are combinations of c_k(s) = Σ_i (−s)^i/(2i + k)!,
f_1 = 2c_2 − c_1/2, f_2 = (5c_3 − c_2)/2, f_3 = c_3/2 − c_4, f_4 = (c_4 − 3c_5)/2, with c_k' = −(c_{k+1} − k c_{k+2})/2,
so no complex step is nested (the second derivative d²T would need one inside another).

Cost O(I n² 6²) per call, like the gravity Hessian. Why hand-written: no library differentiates a GVS rod;
tests compare with central differences of the dynamics (:mod:`tests.soft.test_gvs_position_jacobian`).
"""

from __future__ import annotations

import math

import numpy as np

from collocate.soft.kernel import _Ad, _ad, _coadjoint_momentum, _matvec, _mm, _mm_add, _mv_add, _njit
from collocate.soft.kernel_hessian import _ad_add, _advance_pose, _jacobian_step_tangent, _magnus_step
from collocate.soft.kernel_velocity import _strain_rates

#: Below this s = θ² the c_k are summed as series (exact to round-off with _C_TERMS terms up to θ = 2), above it
#: from cos θ, sin θ/θ and the recurrence c_{k+2} = (1/k! − c_k)/s, which is stable there (errors shrink by 1/s).
_C_SERIES_S = 4.0
_C_TERMS = 16
_C_MAX = 10  # c_0 … c_9: f_4'' needs c_9
#: 1/(2i + k)! (k, i) of the series and 1/k! of the recurrence, tabulated once (numba reads them as constants)
_C_TABLE = np.array([[1.0 / math.factorial(2 * i + k) for i in range(_C_TERMS)] for k in range(_C_MAX)])
_INV_FACT = np.array([1.0 / math.factorial(k) for k in range(_C_MAX)])


@_njit
def _c_functions(s, out):  # noqa: ANN001, ANN202 - c_k(s) = Σ_i (−s)^i/(2i + k)!, k = 0 … _C_MAX − 1
    if s < _C_SERIES_S:
        for k in range(_C_MAX):
            acc = 0.0
            for i in range(_C_TERMS - 1, -1, -1):  # Horner in −s
                acc = acc * (-s) + _C_TABLE[k, i]
            out[k] = acc
        return
    t = math.sqrt(s)
    out[0] = math.cos(t)
    out[1] = math.sin(t) / t
    for k in range(_C_MAX - 2):
        out[k + 2] = (_INV_FACT[k] - out[k]) / s


@_njit
def _f_derivatives(s, f0, f1, f2):  # noqa: ANN001, ANN202 - f_p(s), f_p'(s), f_p''(s) of T, p = 1..4 (module docstring)
    c = np.empty(_C_MAX)
    _c_functions(s, c)
    d1 = np.empty(_C_MAX - 2)  # c_k'
    for k in range(_C_MAX - 2):
        d1[k] = -(c[k + 1] - k * c[k + 2]) / 2.0
    d2 = np.empty(_C_MAX - 4)  # c_k''
    for k in range(_C_MAX - 4):
        d2[k] = -(d1[k + 1] - k * d1[k + 2]) / 2.0
    for out, x in ((f0, c), (f1, d1), (f2, d2)):
        out[0] = 2.0 * x[2] - 0.5 * x[1]
        out[1] = 0.5 * (5.0 * x[3] - x[2])
        out[2] = 0.5 * x[3] - x[4]
        out[3] = 0.5 * (x[4] - 3.0 * x[5])


@_njit
def _tangent_jet(Om, T, dTs, pw, f0, f1, f2, work):  # noqa: ANN001, ANN202, PLR0913
    """T(Ω) (6, 6), dTs[a] = ∂T/∂Ω_a (6, 6, 6), the powers pw[p] = ad_Ω^p (p = 0..4) and f_p, f_p', f_p''.

    T = I + Σ_p f_p ad^p, ∂T/∂Ω_a = Σ_p (f_p' 2ω_a ad^p + f_p D_p[e_a]) with D_1[d] = ad_d and
    D_p[d] = ad_d ad^{p−1} + ad D_{p−1}[d] (ω_a = 0 for the linear components a ≥ 3)."""
    s = Om[0] * Om[0] + Om[1] * Om[1] + Om[2] * Om[2]
    _f_derivatives(s, f0, f1, f2)
    for i in range(6):
        for j in range(6):
            pw[0, i, j] = 1.0 if i == j else 0.0
    _ad(Om, pw[1])
    for p in range(2, 5):
        _mm(pw[p - 1], pw[1], pw[p])
    for i in range(6):
        for j in range(6):
            acc = pw[0, i, j]
            for p in range(4):
                acc += f0[p] * pw[p + 1, i, j]
            T[i, j] = acc
    e = np.zeros(6)
    D = work[0]
    Dn = work[1]
    for a in range(6):
        e[:] = 0.0
        e[a] = 1.0
        ds = 2.0 * Om[a] if a < 3 else 0.0
        out = dTs[a]
        for i in range(6):
            for j in range(6):
                D[i, j] = 0.0
        for p in range(4):  # D ← ad_e ad^p + ad D (D_{p+1}), out += f_p' ds ad^{p+1} + f_p D_{p+1}
            _mm(pw[1], D, Dn)
            _ad_add(e, pw[p], Dn, 1.0)
            for i in range(6):
                for j in range(6):
                    D[i, j] = Dn[i, j]
                    v = f0[p] * D[i, j] + f1[p] * ds * pw[p + 1, i, j]
                    out[i, j] = v if p == 0 else out[i, j] + v


@_njit
def _tangent_curvature(Om, v, pw, f0, f1, f2, out):  # noqa: ANN001, ANN202, PLR0913
    """∂(dT_Ω[v] v)/∂Ω (6, 6): the second directional derivative d²T[·][v] v of the tangent operator.

    With a_p = ad^p v, Q_p = ∂a_p/∂Ω = −ad_{a_{p−1}} + ad Q_{p−1}, R_p = D_p[v] v = ad_v a_{p−1} + ad R_{p−1} (R_1 = 0)
    and ∂R_p/∂Ω = ad_v Q_{p−1} + (−ad_{R_{p−1}}) + ad ∂R_{p−1}/∂Ω, dT[v] v = Σ_p f_p' (2ω·v_ω) a_p + f_p R_p gives

        Σ_p f_p'' (2ω·v_ω) a_p dsᵀ + f_p' a_p (2v_ω; 0)ᵀ + f_p' (2ω·v_ω) Q_p + f_p' R_p dsᵀ + f_p ∂R_p/∂Ω,

    ds = (2ω; 0) the gradient of s."""
    dsv = 2.0 * (Om[0] * v[0] + Om[1] * v[1] + Om[2] * v[2])
    a_prev = v.copy()
    Q = np.zeros((6, 6))
    Qn = np.empty((6, 6))
    R = np.zeros(6)
    Rn = np.empty(6)
    dR = np.zeros((6, 6))
    dRn = np.empty((6, 6))
    ap = np.empty(6)
    adv = np.empty((6, 6))
    _ad(v, adv)
    neg = np.empty(6)
    eye = np.eye(6)
    for i in range(6):
        for j in range(6):
            out[i, j] = 0.0
    for p in range(4):
        # dR_{p+1} = ad_v Q_p − ad_{R_p} + ad dR_p;  R_{p+1} = ad_v a_p + ad R_p;  Q_{p+1} = −ad_{a_p} + ad Q_p
        _mm(pw[1], dR, dRn)
        _mm_add(adv, Q, dRn)
        for i in range(6):
            neg[i] = -R[i]
        _ad_add(neg, eye, dRn, 1.0)
        _matvec(pw[1], R, Rn)
        _mv_add(adv, a_prev, Rn)
        _mm(pw[1], Q, Qn)
        for i in range(6):
            neg[i] = -a_prev[i]
        _ad_add(neg, eye, Qn, 1.0)
        _matvec(pw[1], a_prev, ap)
        for i in range(6):
            for j in range(6):
                dR[i, j] = dRn[i, j]
                Q[i, j] = Qn[i, j]
            R[i] = Rn[i]
        for i in range(6):
            for j in range(6):
                acc = f1[p] * dsv * Q[i, j] + f0[p] * dR[i, j]
                if j < 3:
                    acc += (f2[p] * dsv * ap[i] + f1[p] * R[i]) * 2.0 * Om[j] + f1[p] * ap[i] * 2.0 * v[j]
                out[i, j] += acc
        for i in range(6):
            a_prev[i] = ap[i]


@_njit
def _add_wrench_tangent(n, S, dS, J, dF, Fs, out):  # noqa: ANN001, ANN202, PLR0913
    """out[i, j] += (δS e_i)ᵀ F^s + (J e_i)ᵀ δF_j + (ad_{S e_i} S e_j)ᵀ F^s (module docstring)."""
    # W[:, i] = ad_{S e_i}ᵀ F^s: (F^s_m × ω_i + F^s_f × v_i; F^s_f × ω_i)
    W = np.empty((6, n))
    for i in range(n):
        w0, w1, w2, v0, v1, v2 = S[0, i], S[1, i], S[2, i], S[3, i], S[4, i], S[5, i]
        W[0, i] = Fs[1] * w2 - Fs[2] * w1 + Fs[4] * v2 - Fs[5] * v1
        W[1, i] = Fs[2] * w0 - Fs[0] * w2 + Fs[5] * v0 - Fs[3] * v2
        W[2, i] = Fs[0] * w1 - Fs[1] * w0 + Fs[3] * v1 - Fs[4] * v0
        W[3, i] = Fs[4] * w2 - Fs[5] * w1
        W[4, i] = Fs[5] * w0 - Fs[3] * w2
        W[5, i] = Fs[3] * w1 - Fs[4] * w0
    for i in range(n):
        for j in range(n):
            acc = 0.0
            for a in range(6):
                acc += dS[j, a, i] * Fs[a] + J[a, i] * dF[a, j] + W[a, i] * S[a, j]
            out[i, j] += acc


@_njit
def _gauss_point(n, wk, Msk, grav, g, S, dS, Sq, Sd, dSd, eta, dEta, qdd, Ainv, out):  # noqa: ANN001, ANN202, PLR0913, PLR0915
    """out += ∂(J_gᵀ F_g)/∂q at a Gauss node (module docstring): pose g, spatial S, its tangents dS, twists."""
    J = np.empty((6, n))
    _mm(Ainv, S, J)
    acc_s = Sd.copy()  # a = Σ Ad ι + S q̈ (spatial)
    _mv_add(S, qdd, acc_s)
    etad = np.empty(6)
    _matvec(Ainv, acc_s, etad)
    Meta = np.empty(6)
    F = np.empty(6)
    co = np.empty(6)  # ad_ηᵀ (M_s η), as in the dynamics kernel
    _coadjoint_momentum(Msk, eta, Meta, co)
    for a in range(6):
        F[a] = wk * (Msk[a] * etad[a] - co[a])
    rg = np.empty(3)  # Rᵀ g_vec
    for a in range(3):
        rg[a] = g[0, a] * grav[0] + g[1, a] * grav[1] + g[2, a] * grav[2]
        F[3 + a] -= wk * Msk[3] * rg[a]
    Fs = np.empty(6)  # spatial wrench Ad_g^{-T} F
    for a in range(6):
        acc = 0.0
        for b in range(6):
            acc += Ainv[b, a] * F[b]
        Fs[a] = acc
    # δη̇ = Ad⁻¹(δΣ + δS q̈ + ad_a S)
    X = dSd.copy()
    _ad_add(acc_s, S, X, 1.0)
    for j in range(n):
        for a in range(6):
            acc = 0.0
            for i in range(n):
                acc += dS[j, a, i] * qdd[i]
            X[a, j] += acc
    dEd = np.empty((6, n))
    _mm(Ainv, X, dEd)
    # δF = w (M_s δη̇ − (C(M_s η) + ad_ηᵀ M_s) δη) − w ρA Rᵀ(g_vec × σ_ω)
    C = np.zeros((6, 6))
    m0, m1, m2, f0, f1, f2 = Meta[0], Meta[1], Meta[2], Meta[3], Meta[4], Meta[5]
    C[0, 1], C[0, 2], C[1, 0], C[1, 2], C[2, 0], C[2, 1] = -m2, m1, m2, -m0, -m1, m0
    C[0, 4], C[0, 5], C[1, 3], C[1, 5], C[2, 3], C[2, 4] = -f2, f1, f2, -f0, -f1, f0
    C[3, 1], C[3, 2], C[4, 0], C[4, 2], C[5, 0], C[5, 1] = -f2, f1, f2, -f0, -f1, f0
    ade = np.empty((6, 6))
    _ad(eta, ade)
    for a in range(6):
        for b in range(6):
            C[a, b] += ade[b, a] * Msk[b]
    dF = np.empty((6, n))
    _mm(C, dEta, dF)
    gx = np.empty(3)
    for j in range(n):
        w0, w1, w2 = S[0, j], S[1, j], S[2, j]
        gx[0] = grav[1] * w2 - grav[2] * w1
        gx[1] = grav[2] * w0 - grav[0] * w2
        gx[2] = grav[0] * w1 - grav[1] * w0
        for a in range(6):
            dF[a, j] = wk * (Msk[a] * dEd[a, j] - dF[a, j])
        for a in range(3):
            dF[3 + a, j] -= wk * Msk[3] * (g[0, a] * gx[0] + g[1, a] * gx[1] + g[2, a] * gx[2])
    _add_wrench_tangent(n, S, dS, J, dF, Fs, out)


@_njit
def _coriolis_tangent(k, c, Phi1, Phi2, Om, Psi, Omd, TOmd, xd1, xd2, eta, dEta, T, dTs, pw, f0, f1, f2, AdG, S,  # noqa: ANN001, ANN202, PLR0913
                      dSd, iota, tmp, vec, mat, matn):
    """ι_k = ad_η TΩ̇ + dT[Ω̇] Ω̇ + T Ψ̇q̇ of interval k (into iota, Ad_{g_k} ι_k into tmp) and dSd += δ(Ad_{g_k} ι_k)
    for every direction q_j (module docstring), S = S_k; vec, mat, matn are work arrays."""
    n = Psi.shape[1]
    p2, col = vec[0], vec[3]
    DTo, P1, P2, H2, adm = mat[0], mat[1], mat[2], mat[3], mat[4]
    dOmd, dI, X = matn[0], matn[1], matn[2]
    _ad(xd1, adm)
    _matvec(adm, xd2, p2)
    for a in range(6):
        p2[a] *= 2.0 * c  # Ψ̇ q̇
    for r in range(6):
        for b in range(6):
            acc = 0.0
            for a in range(6):
                acc += Omd[a] * dTs[a, r, b]
            DTo[r, b] = acc  # dT[Ω̇]
    for a in range(6):
        _matvec(dTs[a], Omd, col)
        _matvec(dTs[a], p2, tmp)
        for r in range(6):
            P1[r, a] = col[r]  # ∂(T Ω̇)/∂Ω at fixed Ω̇
            P2[r, a] = tmp[r]
    # ι = ad_η TΩ̇ + dT[Ω̇] Ω̇ + T Ψ̇q̇
    _ad(eta, adm)
    _matvec(adm, TOmd, iota)
    _mv_add(DTo, Omd, iota)
    _mv_add(T, p2, iota)
    # δΩ̇ (6, n)
    for j in range(n):
        dOmd[:, j] = 0.0
    _ad_add(xd1, Phi2[k], dOmd, c)
    _ad_add(xd2, Phi1[k], dOmd, -c)
    _tangent_curvature(Om, Omd, pw, f0, f1, f2, H2)
    # δι = −ad_{TΩ̇} δη + ad_η (P1 Ψ + T δΩ̇) + H2 Ψ + P1 δΩ̇ + dT[Ω̇] δΩ̇ + P2 Ψ
    _mm(P1, Psi, X)
    _mm_add(T, dOmd, X)
    _mm(adm, X, dI)
    _ad_add(TOmd, dEta, dI, -1.0)
    _mm_add(H2, Psi, dI)
    _mm_add(P1, dOmd, dI)
    _mm_add(DTo, dOmd, dI)
    _mm_add(P2, Psi, dI)
    # δ(Ad_g ι) = ad_{σ_j} Ad_g ι + Ad_g δι = −ad_{Ad_g ι} S + Ad_g δι   (S = S_k)
    _matvec(AdG, iota, tmp)
    _mm_add(AdG, dI, dSd)
    _ad_add(tmp, S, dSd, -1.0)


@_njit
def inverse_dynamics_position_kernel(q, qd, qdd, Phi1, Phi2, h, is_gauss, w_node, Ms_node, g0, grav, K, xs):  # noqa: ANN001, ANN201, PLR0913, PLR0915
    """∂(M(q) q̈ + bias(q, q̇))/∂q (n, n) at fixed q̇, q̈ of a linear-basis rod (module docstring); arguments are the
    `Rod`'s kernel arrays."""
    I = h.size
    n = q.size
    out = K.copy()
    g = g0.copy()
    S = np.zeros((6, n))
    dS = np.zeros((n, 6, n))
    Sq = np.zeros(6)
    Sd = np.zeros(6)
    dSd = np.zeros((6, n))
    eta = np.zeros(6)
    dEta = np.zeros((6, n))
    v6 = np.empty((14, 6))  # work vectors, matrices (views: numba has no generator unpacking)
    xi1, xi2, xd1, xd2, Om, Omd, TOmd = v6[0], v6[1], v6[2], v6[3], v6[4], v6[5], v6[6]
    p2, iota, tmp, col, e1, e2, e3 = v6[7], v6[8], v6[9], v6[10], v6[11], v6[12], v6[13]
    m6 = np.empty((11, 6, 6))
    ad1, ad2, AdG, Ainv, T, AT, DTo, P1, P2, H2, adm = (m6[0], m6[1], m6[2], m6[3], m6[4], m6[5], m6[6], m6[7],
                                                        m6[8], m6[9], m6[10])
    m6n = np.empty((8, 6, n))
    Psi, TPsi, B, dOmd, dI, dPsi, Pa, X = m6n[0], m6n[1], m6n[2], m6n[3], m6n[4], m6n[5], m6n[6], m6n[7]
    dTs = np.empty((6, 6, 6))
    pw = np.empty((5, 6, 6))
    work = np.empty((2, 6, 6))
    P = np.empty((6, 6, n))
    f0, f1, f2 = np.empty(4), np.empty(4), np.empty(4)
    E = np.empty((4, 4))
    gn = np.empty((4, 4))
    for k in range(I):
        c = _magnus_step(k, q, Phi1, Phi2, h, xs, xi1, xi2, ad1, ad2, Om, Psi)
        _strain_rates(k, qd, Phi1, Phi2, xd1, xd2)
        _tangent_jet(Om, T, dTs, pw, f0, f1, f2, work)
        _Ad(g, AdG, False)
        _mm(T, Psi, TPsi)
        _mm(AdG, TPsi, B)
        _matvec(Psi, qd, Omd)
        _matvec(T, Omd, TOmd)
        _coriolis_tangent(k, c, Phi1, Phi2, Om, Psi, Omd, TOmd, xd1, xd2, eta, dEta, T, dTs, pw, f0, f1, f2, AdG, S,
                          dSd, iota, tmp, v6[7:], m6[6:], m6n[3:6])
        _jacobian_step_tangent(k, Phi1, Phi2, c, Psi, T, dTs, AdG, S, B, dS, P, Pa, AT, dPsi, e1, e2, e3)
        for a in range(6):
            Sd[a] += tmp[a]
            for j in range(n):
                S[a, j] += B[a, j]
        _mv_add(AdG, TOmd, Sq)
        _advance_pose(Om, g, E, gn)
        _Ad(g, Ainv, True)
        _matvec(Ainv, Sq, eta)
        # δη = Ad⁻¹(δS q̇ + ad_{S q̇} S) at the new node
        for j in range(n):
            for a in range(6):
                acc = 0.0
                for i in range(n):
                    acc += dS[j, a, i] * qd[i]
                X[a, j] = acc
        _ad_add(Sq, S, X, 1.0)
        _mm(Ainv, X, dEta)
        if is_gauss[k + 1]:
            _gauss_point(n, w_node[k + 1], Ms_node[k + 1], grav, g, S, dS, Sq, Sd, dSd, eta, dEta, qdd, Ainv, out)
    return out

"""Optional compiled (numba) kernel of `Rod.dynamics` for linear strain bases.

Same mathematics as the numpy path in `collocate.soft.rod` (module docstring there: Magnus/Zanna steps,
spatial-frame cumulative sums for J and J̇ q̇, complex-step derivative of the tangent operator, Gauss
quadrature of M, c, τ_g, and the actuation quadrature of A, y), written as explicit loops over the Magnus
intervals so one call costs a few tens of µs instead of the ~100 numpy calls (each ~2-5 µs of overhead)
of the vectorized path. Why hand-written: no library provides a compiled GVS rod; the numpy path stays the
reference and the tests require both to agree to round-off.

`available()` tells whether numba can be imported; nothing here is imported by the package otherwise.
"""

from __future__ import annotations

import math

import numpy as np

try:
    import numba as _nb
except ImportError:  # pragma: no cover - depends on the environment
    _nb = None

from collocate.soft.lie import _EXP_COEFFS, _NTERMS, _SERIES_S, _TAN_COEFFS


def available() -> bool:
    """True when numba is importable."""
    return _nb is not None


def _njit(fn):  # noqa: ANN001, ANN202
    return _nb.njit(cache=True, fastmath=False)(fn) if _nb is not None else fn


def _njit_inline(fn):  # noqa: ANN001, ANN202
    # a helper shared by several kernels, inlined into each at numba's IR level: called, it cost the dynamics
    # kernel ≈ 4 % (58.4 → 60.8 µs on the Sec. VII arm); inlined ≈ 1 µs, the machine's noise (same bits either way)
    return _nb.njit(cache=True, fastmath=False, inline="always")(fn) if _nb is not None else fn


_C4 = math.sqrt(3.0) / 12.0
_CSTEP = 1e-30


@_njit
def _ad(x, out):  # noqa: ANN001, ANN202 - ad_x = [w~ 0; v~ w~] into out (6, 6)
    for i in range(6):
        for j in range(6):
            out[i, j] = 0.0
    w0, w1, w2, v0, v1, v2 = x[0], x[1], x[2], x[3], x[4], x[5]
    for o in (0, 3):
        out[o + 0, o + 1] = -w2
        out[o + 0, o + 2] = w1
        out[o + 1, o + 0] = w2
        out[o + 1, o + 2] = -w0
        out[o + 2, o + 0] = -w1
        out[o + 2, o + 1] = w0
    out[3, 1] = -v2
    out[3, 2] = v1
    out[4, 0] = v2
    out[4, 2] = -v0
    out[5, 0] = -v1
    out[5, 1] = v0


@_njit
def _matvec(A, x, out):  # noqa: ANN001, ANN202
    for i in range(A.shape[0]):
        acc = 0.0 * x[0]
        for j in range(A.shape[1]):
            acc += A[i, j] * x[j]
        out[i] = acc


@_njit
def _mm(A, B, out):  # noqa: ANN001, ANN202 - small matmul without BLAS call overhead
    for i in range(A.shape[0]):
        for j in range(B.shape[1]):
            acc = 0.0
            for k in range(A.shape[1]):
                acc += A[i, k] * B[k, j]
            out[i, j] = acc


@_njit
def _mm_add(A, B, out):  # noqa: ANN001, ANN202 - out += A @ B
    for i in range(A.shape[0]):
        for j in range(B.shape[1]):
            acc = 0.0
            for k in range(A.shape[1]):
                acc += A[i, k] * B[k, j]
            out[i, j] += acc


@_njit
def _mv_add(A, x, out):  # noqa: ANN001, ANN202 - out += A @ x
    for i in range(A.shape[0]):
        acc = 0.0
        for j in range(A.shape[1]):
            acc += A[i, j] * x[j]
        out[i] += acc


@_njit
def _coeffs_into(s, table, kind, out):  # noqa: ANN001, ANN202 - series or closed forms of exp (0) / tangent (1)
    k = table.shape[1]
    for j in range(k):
        out[j] = 0.0
    if abs(s) < _SERIES_S:
        p = 1.0 + 0.0j
        for i in range(_NTERMS):
            for j in range(k):
                out[j] += table[i, j] * p
            p *= s
        return
    t = np.sqrt(s + 0.0j)
    st, ct = np.sin(t), np.cos(t)
    if kind == 0:
        out[0] = st / t
        out[1] = (1 - ct) / t**2
        out[2] = (t - st) / t**3
    else:
        out[0] = (4 - 4 * ct - t * st) / (2 * t**2)
        out[1] = (4 * t - 5 * st + t * ct) / (2 * t**3)
        out[2] = (2 - 2 * ct - t * st) / (2 * t**4)
        out[3] = (2 * t - 3 * st + t * ct) / (2 * t**5)


@_njit
def _coeffs(s, table, kind):  # noqa: ANN001, ANN202 - as _coeffs_into, into a new array
    out = np.zeros(table.shape[1], dtype=np.complex128)
    _coeffs_into(s, table, kind, out)
    return out


@_njit
def _dT_apply_into(Om, d, tan_table, out, cw, adz):  # noqa: ANN001, ANN202 - d/dε T(Ω + ε d) d, complex step
    # cw (5, 6) complex work rows: z, a, b, acc and (row 4) the tangent's coefficients; adz (6, 6) complex
    z, a, b, acc, f = cw[0], cw[1], cw[2], cw[3], cw[4]
    for i in range(6):
        z[i] = Om[i] + 1j * _CSTEP * d[i]
    s = z[0] * z[0] + z[1] * z[1] + z[2] * z[2]
    _coeffs_into(s, tan_table, 1, f)
    _ad(z, adz)
    for i in range(6):
        a[i] = d[i] + 0j
        acc[i] = d[i] + 0j
    for p in range(4):
        _matvec(adz, a, b)
        for i in range(6):
            acc[i] += f[p] * b[i]
            a[i] = b[i]
    for i in range(6):
        out[i] = acc[i].imag / _CSTEP


@_njit
def _dT_apply(Om, d, tan_table):  # noqa: ANN001, ANN202 - as _dT_apply_into, into a new array
    out = np.empty(6)
    _dT_apply_into(Om, d, tan_table, out, np.empty((5, 6), dtype=np.complex128),
                   np.empty((6, 6), dtype=np.complex128))
    return out


@_njit
def _Ad(g, out, inverse):  # noqa: ANN001, ANN202 - Ad_g or Ad_g⁻¹ of a 4x4 pose into out (6, 6)
    # R and p as scalars (no heap arrays: this runs twice per Magnus step); same arithmetic as before
    if inverse:
        R = ((g[0, 0], g[1, 0], g[2, 0]), (g[0, 1], g[1, 1], g[2, 1]), (g[0, 2], g[1, 2], g[2, 2]))
        p0 = -(R[0][0] * g[0, 3] + R[0][1] * g[1, 3] + R[0][2] * g[2, 3])
        p1 = -(R[1][0] * g[0, 3] + R[1][1] * g[1, 3] + R[1][2] * g[2, 3])
        p2 = -(R[2][0] * g[0, 3] + R[2][1] * g[1, 3] + R[2][2] * g[2, 3])
    else:
        R = ((g[0, 0], g[0, 1], g[0, 2]), (g[1, 0], g[1, 1], g[1, 2]), (g[2, 0], g[2, 1], g[2, 2]))
        p0, p1, p2 = g[0, 3], g[1, 3], g[2, 3]
    for i in range(6):
        for j in range(6):
            out[i, j] = 0.0
    for i in range(3):
        for j in range(3):
            out[i, j] = R[i][j]
            out[i + 3, j + 3] = R[i][j]
    # lower-left p~ R
    P = ((0.0, -p2, p1), (p2, 0.0, -p0), (-p1, p0, 0.0))
    for i in range(3):
        for j in range(3):
            out[i + 3, j] = P[i][0] * R[0][j] + P[i][1] * R[1][j] + P[i][2] * R[2][j]


@_njit_inline
def _actuation_point(Phi_a, p, xs, q, d, dp, xi, tau, t, phi):  # noqa: ANN001, ANN202
    """At actuation point p: ξ = Φ_p q + ξ*, τ = ν + d' − d̃ k, t = τ/‖τ‖ and φ_a = (d̃ t; t) (eq. (19)) into
    xi, tau, t, phi; returns ‖τ‖. Shared by the dynamics kernel and the actuation-derivative kernel."""
    n = q.size
    for a in range(6):
        acc = xs[a]
        for j in range(n):
            acc += Phi_a[p, a, j] * q[j]
        xi[a] = acc
    tau[0] = xi[3] + dp[0] + xi[1] * d[2] - xi[2] * d[1]
    tau[1] = xi[4] + dp[1] + xi[2] * d[0] - xi[0] * d[2]
    tau[2] = xi[5] + dp[2] + xi[0] * d[1] - xi[1] * d[0]
    nrm = math.sqrt(tau[0] ** 2 + tau[1] ** 2 + tau[2] ** 2)
    for a in range(3):
        t[a] = tau[a] / nrm
    phi[0] = d[1] * t[2] - d[2] * t[1]
    phi[1] = d[2] * t[0] - d[0] * t[2]
    phi[2] = d[0] * t[1] - d[1] * t[0]
    phi[3], phi[4], phi[5] = t[0], t[1], t[2]
    return nrm


@_njit_inline
def _coadjoint_momentum(Msk, eta, Meta, co):  # noqa: ANN001, ANN202
    """M_s η into Meta and ad_ηᵀ (M_s η) = (m × ω + f × v; f × ω) into co (6,) each, at one Gauss node."""
    for a in range(6):
        Meta[a] = Msk[a] * eta[a]
    co[0] = Meta[1] * eta[2] - Meta[2] * eta[1] + Meta[4] * eta[5] - Meta[5] * eta[4]
    co[1] = Meta[2] * eta[0] - Meta[0] * eta[2] + Meta[5] * eta[3] - Meta[3] * eta[5]
    co[2] = Meta[0] * eta[1] - Meta[1] * eta[0] + Meta[3] * eta[4] - Meta[4] * eta[3]
    co[3] = Meta[4] * eta[2] - Meta[5] * eta[1]
    co[4] = Meta[5] * eta[0] - Meta[3] * eta[2]
    co[5] = Meta[3] * eta[1] - Meta[4] * eta[0]


@_njit
def dynamics_kernel(  # noqa: ANN201, PLR0913, PLR0915 - one flat kernel on purpose
    q, qd, Phi1, Phi2, h, is_gauss, w_node, Ms_node, g0, grav, K, D, xs, Phi_a, d_a, dp_a, W_a, sign, q_ref, tau_ref, nrm_ref
):
    """(M, bias, A, y) of a linear-basis rod; arguments are the `Rod`'s precomputed arrays."""
    I = h.size
    n = q.size
    exp_table = _EXP_COEFFS
    tan_table = _TAN_COEFFS
    M = np.zeros((n, n))
    bias = np.zeros(n)
    _mv_add(K, q, bias)
    _mv_add(D, qd, bias)
    g = g0.copy()
    S = np.zeros((6, n))
    Sq = np.zeros(6)
    Sd = np.zeros(6)
    eta = np.zeros(6)
    ad1 = np.empty((6, 6))
    ad2 = np.empty((6, 6))
    AdG = np.empty((6, 6))
    Ainv = np.empty((6, 6))
    Psi = np.empty((6, n))
    T = np.empty((6, 6))
    xi1 = np.empty(6)
    xi2 = np.empty(6)
    xd1 = np.empty(6)
    xd2 = np.empty(6)
    Om = np.empty(6)
    tmp = np.empty(6)
    ada = np.empty((6, 6))
    A2 = np.empty((6, 6))
    A3 = np.empty((6, 6))
    A4 = np.empty((6, 6))
    TPsi = np.empty((6, n))
    Omd = np.empty(6)
    TOmd = np.empty(6)
    inner = np.empty(6)
    gn = np.empty((4, 4))
    J = np.empty((6, n))
    Jdq = np.empty(6)
    # work arrays, allocated once per call (not per Magnus step: numba heap-allocates every np.empty)
    fe = np.empty(3, dtype=np.complex128)
    ft = np.empty(4, dtype=np.complex128)
    W = np.empty((3, 3))
    W2 = np.empty((3, 3))
    E = np.empty((4, 4))
    dT = np.empty(6)
    cw = np.empty((5, 6), dtype=np.complex128)
    adz = np.empty((6, 6), dtype=np.complex128)
    f = np.empty(6)
    Meta = np.empty(6)
    co = np.empty(6)
    for k in range(I):
        hk = h[k]
        for a in range(6):
            s1 = xs[a]
            s2 = xs[a]
            v1 = 0.0
            v2 = 0.0
            for j in range(n):
                s1 += Phi1[k, a, j] * q[j]
                s2 += Phi2[k, a, j] * q[j]
                v1 += Phi1[k, a, j] * qd[j]
                v2 += Phi2[k, a, j] * qd[j]
            xi1[a], xi2[a], xd1[a], xd2[a] = s1, s2, v1, v2
        _ad(xi1, ad1)
        _ad(xi2, ad2)
        c = _C4 * hk * hk
        _matvec(ad1, xi2, tmp)
        for a in range(6):
            Om[a] = 0.5 * hk * (xi1[a] + xi2[a]) + c * tmp[a]
        for a in range(6):
            for j in range(n):
                acc = 0.5 * hk * (Phi1[k, a, j] + Phi2[k, a, j])
                for b in range(6):
                    acc += c * (ad1[a, b] * Phi2[k, b, j] - ad2[a, b] * Phi1[k, b, j])
                Psi[a, j] = acc
        # exponential
        w0, w1, w2 = Om[0], Om[1], Om[2]
        s = w0 * w0 + w1 * w1 + w2 * w2
        _coeffs_into(s + 0j, exp_table, 0, fe)
        fa, fb, fc = fe[0].real, fe[1].real, fe[2].real
        W[0, 0], W[0, 1], W[0, 2] = 0.0, -w2, w1
        W[1, 0], W[1, 1], W[1, 2] = w2, 0.0, -w0
        W[2, 0], W[2, 1], W[2, 2] = -w1, w0, 0.0
        np.dot(W, W, W2)  # BLAS, as W @ W was (its rounding: _mm would change the last bits)
        for i in range(4):
            for j in range(4):
                E[i, j] = 1.0 if i == j else 0.0
        for i in range(3):
            for j in range(3):
                E[i, j] += fa * W[i, j] + fb * W2[i, j]
            E[i, 3] = Om[3 + i]
            for j in range(3):
                E[i, 3] += (fb * W[i, j] + fc * W2[i, j]) * Om[3 + j]
        # tangent operator
        _coeffs_into(s + 0j, tan_table, 1, ft)
        _ad(Om, ada)
        _mm(ada, ada, A2)
        _mm(A2, ada, A3)
        _mm(A2, A2, A4)
        f1, f2, f3, f4 = ft[0].real, ft[1].real, ft[2].real, ft[3].real
        for i in range(6):
            for j in range(6):
                T[i, j] = f1 * ada[i, j] + f2 * A2[i, j] + f3 * A3[i, j] + f4 * A4[i, j]
            T[i, i] += 1.0
        _Ad(g, AdG, False)
        _mm(T, Psi, TPsi)
        _mm_add(AdG, TPsi, S)
        _matvec(Psi, qd, Omd)
        _matvec(T, Omd, TOmd)
        # ad_{η_k} T Ω̇ with η_k the body twist at the interval start (eta holds it)
        _ad(eta, ad1)
        _dT_apply_into(Om, Omd, tan_table, dT, cw, adz)
        _matvec(ad1, TOmd, inner)
        _ad(xd1, ad2)
        _matvec(ad2, xd2, tmp)
        for a in range(6):
            tmp[a] *= 2.0 * c
            inner[a] += dT[a]
        _mv_add(T, tmp, inner)
        _mv_add(AdG, TOmd, Sq)
        _mv_add(AdG, inner, Sd)
        _mm(g, E, gn)
        for i in range(4):
            for j in range(4):
                g[i, j] = gn[i, j]
        _Ad(g, Ainv, True)
        _matvec(Ainv, Sq, eta)
        if is_gauss[k + 1]:
            _mm(Ainv, S, J)
            _matvec(Ainv, Sd, Jdq)
            wk = w_node[k + 1]
            Msk = Ms_node[k + 1]
            _coadjoint_momentum(Msk, eta, Meta, co)
            for a in range(6):
                f[a] = wk * (Msk[a] * Jdq[a] - co[a])
            # gravity: (0; ρA Rᵀ g_vec)
            for a in range(3):
                f[3 + a] -= wk * Msk[3] * (g[0, a] * grav[0] + g[1, a] * grav[1] + g[2, a] * grav[2])
            for i in range(n):
                acc = 0.0
                for a in range(6):
                    acc += J[a, i] * f[a]
                bias[i] += acc
            for i in range(n):
                for j in range(i, n):
                    acc = 0.0
                    for a in range(6):
                        acc += J[a, i] * Msk[a] * J[a, j]
                    M[i, j] += wk * acc
    for i in range(n):
        for j in range(i):
            M[i, j] = M[j, i]
    # actuation
    m = W_a.shape[0]
    P = Phi_a.shape[0]
    A = np.zeros((n, m))
    Lw = np.zeros(m)
    if m > 0:
        G = np.empty((n, P))
        xi = np.empty(6)
        tau = np.empty(3)
        t = np.empty(3)
        phi = np.empty(6)
        dx = np.empty(6)
        for p in range(P):
            d = d_a[p]
            nrm = _actuation_point(Phi_a, p, xs, q, d, dp_a[p], xi, tau, t, phi)
            for j in range(n):
                acc = 0.0
                for a in range(6):
                    acc += Phi_a[p, a, j] * phi[a]
                G[j, p] = acc
            # ‖τ‖ − ‖τ*‖ = (τ − τ*)·(τ + τ*)/(‖τ‖ + ‖τ*‖), τ − τ* from Φ (q − q*) (see Rod.actuation)
            for a in range(6):
                acc = 0.0
                for j in range(n):
                    acc += Phi_a[p, a, j] * (q[j] - q_ref[j])
                dx[a] = acc
            dt0 = dx[3] + dx[1] * d[2] - dx[2] * d[1]
            dt1 = dx[4] + dx[2] * d[0] - dx[0] * d[2]
            dt2 = dx[5] + dx[0] * d[1] - dx[1] * d[0]
            dn = (dt0 * (tau[0] + tau_ref[p, 0]) + dt1 * (tau[1] + tau_ref[p, 1]) + dt2 * (tau[2] + tau_ref[p, 2])) / (
                nrm + nrm_ref[p]
            )
            for i in range(m):
                Lw[i] += W_a[i, p] * dn
        for i in range(m):
            for j in range(n):
                acc = 0.0
                for p in range(P):
                    acc += G[j, p] * W_a[i, p]
                A[j, i] = sign[i] * acc
    y = sign * Lw
    return M, bias, A, y

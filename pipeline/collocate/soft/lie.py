"""SE(3) operations for Cosserat rods, batched over leading axes (numpy, real or complex).

Conventions (see module `collocate.soft.rod`): a twist or strain is ``(ω; v)`` with the angular part first;
``ad_η = [ω̃ 0; ṽ ω̃]``, ``Ad_g = [R 0; p̃R R]``. Functions accept arrays with arbitrary leading batch axes
(``(..., 3)``, ``(..., 6)``) and work for complex input too, which the complex-step derivative of the
tangent operator needs (the closed forms only use ``s = ω·ω`` without conjugation, so they are analytic).

Why hand-written: scipy's ``expm`` is generic (Padé, ~50 µs per 4x4) and has no batched SE(3) tangent
operator; the closed forms below cost a few vectorized numpy operations for all Magnus intervals at once.
"""

from __future__ import annotations

from math import factorial

import numpy as np

Array = np.ndarray

# Below this rotation angle squared the Taylor series replace the closed forms (θ < 0.5): the closed
# forms of f3, f4 lose ~θ^-4 digits to cancellation, while 10 series terms are exact to 1e-18 at θ = 0.5.
_SERIES_S = 0.25
_NTERMS = 10


def _coeffs(fn) -> Array:  # noqa: ANN001 - tiny local helper
    return np.array([fn(k) for k in range(_NTERMS)], dtype=float)


# Series in s = θ² (coefficient k multiplies s^k), derived from the cos/sin series (see docstrings).
_A = _coeffs(lambda k: (-1) ** k / factorial(2 * k + 1))  # sin θ / θ
_B = _coeffs(lambda k: (-1) ** k / factorial(2 * k + 2))  # (1 - cos θ)/θ²
_C = _coeffs(lambda k: (-1) ** k / factorial(2 * k + 3))  # (θ - sin θ)/θ³
# Tangent operator T = I + f1 ad + f2 ad² + f3 ad³ + f4 ad⁴ (SE(3) ad has minimal polynomial x(x²+θ²)²).
_F1 = _coeffs(lambda k: (-1) ** (k + 1) * (2 * (k + 1) - 4) / (2 * factorial(2 * k + 2)))
_F2 = _coeffs(lambda k: (-1) ** (k + 1) * (2 * (k + 1) - 4) / (2 * factorial(2 * k + 3)))
_F3 = _coeffs(lambda k: (-1) ** (k + 2) * (2 * (k + 2) - 2) / (2 * factorial(2 * k + 4)))
_F4 = _coeffs(lambda k: (-1) ** (k + 2) * (2 * (k + 2) - 2) / (2 * factorial(2 * k + 5)))


_POW = np.arange(_NTERMS)
_EXP_COEFFS = np.stack([_A, _B, _C], -1)  # (K, 3)
_TAN_COEFFS = np.stack([_F1, _F2, _F3, _F4], -1)  # (K, 4)


def _exp_closed(t: Array) -> Array:
    st, ct = np.sin(t), np.cos(t)
    return np.stack([st / t, (1 - ct) / t**2, (t - st) / t**3], -1)


def _tan_closed(t: Array) -> Array:
    st, ct = np.sin(t), np.cos(t)
    return np.stack(
        [
            (4 - 4 * ct - t * st) / (2 * t**2),
            (4 * t - 5 * st + t * ct) / (2 * t**3),
            (2 - 2 * ct - t * st) / (2 * t**4),
            (2 * t - 3 * st + t * ct) / (2 * t**5),
        ],
        -1,
    )


def _functions(s: Array, coeffs: Array, closed) -> Array:  # noqa: ANN001
    """Coefficient functions (..., k) of s = θ²: Taylor series where θ < 0.5, closed forms elsewhere.

    The series is evaluated for all functions at once as a product of the powers of s with the
    coefficient table (one matmul instead of a Horner loop per function).
    """
    series = (s[..., None] ** _POW) @ coeffs
    small = np.abs(s) < _SERIES_S
    if small.all():  # the usual case between close Gauss points: skip the closed form
        return series
    th = np.sqrt(np.where(small, 1.0, s))
    return np.where(small[..., None], series, closed(th))


def _linear_map(rows: int, cols: int, entries: list[tuple[int, int, int, float]], dim: int) -> Array:
    """Constant tensor B (dim, rows*cols) with matrix(v) = (v @ B).reshape(rows, cols)."""
    B = np.zeros((dim, rows * cols))
    for r, c, k, sgn in entries:
        B[k, r * cols + c] = sgn
    return B


_SKEW_E = [(0, 1, 2, -1.0), (0, 2, 1, 1.0), (1, 0, 2, 1.0), (1, 2, 0, -1.0), (2, 0, 1, -1.0), (2, 1, 0, 1.0)]
_SKEW_B = _linear_map(3, 3, _SKEW_E, 3)
# ad_η = [ω̃ 0; ṽ ω̃]: ω̃ in both diagonal blocks (components 0..2), ṽ in the lower-left (components 3..5)
_AD_B = _linear_map(
    6,
    6,
    [(r, c, k, s) for r, c, k, s in _SKEW_E]
    + [(r + 3, c + 3, k, s) for r, c, k, s in _SKEW_E]
    + [(r + 3, c, k + 3, s) for r, c, k, s in _SKEW_E],
    6,
)


def skew(w: Array) -> Array:
    """Skew matrix w̃ (..., 3, 3) of w (..., 3), so that w̃ a = w × a (one matmul with a constant map)."""
    return (w @ _SKEW_B).reshape(w.shape[:-1] + (3, 3))


def cross(a: Array, b: Array) -> Array:
    """a × b over the last axis (np.cross has ~50 µs of overhead per call on small batches)."""
    return (skew(a) @ b[..., None])[..., 0]


def ad(eta: Array) -> Array:
    """Adjoint of a twist, ``ad_η = [ω̃ 0; ṽ ω̃]``, shape (..., 6, 6)."""
    return (eta @ _AD_B).reshape(eta.shape[:-1] + (6, 6))


def ad_vec(a: Array, b: Array) -> Array:
    """``ad_a b`` for twists a, b (..., 6)."""
    return (ad(a) @ b[..., None])[..., 0]


def coad_vec(a: Array, b: Array) -> Array:
    """``ad_aᵀ b`` for a twist a and a wrench b (..., 6)."""
    return (np.swapaxes(ad(a), -1, -2) @ b[..., None])[..., 0]


def exp_se3(omega: Array) -> tuple[Array, Array]:
    """Closed-form exponential of a twist Ω (..., 6): rotation R (..., 3, 3) and translation p (..., 3).

    ``exp(Ω̂) = [R V v; 0 1]`` with ``R = I + a w̃ + b w̃²``, ``V = I + b w̃ + c w̃²``,
    ``a = sin θ/θ``, ``b = (1 − cos θ)/θ²``, ``c = (θ − sin θ)/θ³``, θ = |w| (Rodrigues).
    """
    w, v = omega[..., :3], omega[..., 3:]
    s = np.einsum("...i,...i->...", w, w)
    fn = _functions(s, _EXP_COEFFS, _exp_closed)
    a, b, c = fn[..., 0], fn[..., 1], fn[..., 2]
    W = skew(w)
    W2 = W @ W
    eye = np.eye(3)
    R = eye + a[..., None, None] * W + b[..., None, None] * W2
    Vv = v + ((b[..., None, None] * W + c[..., None, None] * W2) @ v[..., None])[..., 0]
    return R, Vv


def tangent_se3(omega: Array) -> Array:
    """Tangent operator ``T_Ω = Σ_j ad_Ω^j/(j+1)!`` (..., 6, 6) in closed form.

    ``T = I + f1 ad + f2 ad² + f3 ad³ + f4 ad⁴`` with
    ``f1 = (4 − 4cos θ − θ sin θ)/(2θ²)``, ``f2 = (4θ − 5 sin θ + θ cos θ)/(2θ³)``,
    ``f3 = (2 − 2cos θ − θ sin θ)/(2θ⁴)``, ``f4 = (2θ − 3 sin θ + θ cos θ)/(2θ⁵)`` (θ = |ω|),
    verified in the tests against the series evaluated by ``scipy.linalg.expm``.
    """
    w = omega[..., :3]
    s = np.einsum("...i,...i->...", w, w)
    fn = _functions(s, _TAN_COEFFS, _tan_closed)
    f1, f2, f3, f4 = fn[..., 0], fn[..., 1], fn[..., 2], fn[..., 3]
    a1 = ad(omega)
    a2 = a1 @ a1
    a3 = a2 @ a1
    a4 = a2 @ a2
    e = lambda f: f[..., None, None]  # noqa: E731
    return np.eye(6) + e(f1) * a1 + e(f2) * a2 + e(f3) * a3 + e(f4) * a4


def Ad(R: Array, p: Array) -> Array:
    """``Ad_g = [R 0; p̃R R]`` (..., 6, 6)."""
    out = np.zeros(R.shape[:-2] + (6, 6), dtype=R.dtype)
    out[..., :3, :3] = R
    out[..., 3:, 3:] = R
    out[..., 3:, :3] = skew(p) @ R
    return out


def Ad_inv(R: Array, p: Array) -> Array:
    """``Ad_g⁻¹ = [Rᵀ 0; −Rᵀp̃ Rᵀ]`` (..., 6, 6)."""
    Rt = np.swapaxes(R, -1, -2)
    out = np.zeros(R.shape[:-2] + (6, 6), dtype=R.dtype)
    out[..., :3, :3] = Rt
    out[..., 3:, 3:] = Rt
    out[..., 3:, :3] = -Rt @ skew(p)
    return out


def tangent_apply(omega: Array, vec: Array) -> Array:
    """``T_Ω v`` (..., 6) through repeated ``ad_Ω`` on the vector (cheaper than forming T; complex-safe)."""
    w = omega[..., :3]
    s = np.einsum("...i,...i->...", w, w)
    fn = _functions(s, _TAN_COEFFS, _tan_closed)
    f1, f2, f3, f4 = fn[..., 0], fn[..., 1], fn[..., 2], fn[..., 3]
    adm = ad(omega)
    a1 = (adm @ vec[..., None])[..., 0]
    a2 = (adm @ a1[..., None])[..., 0]
    a3 = (adm @ a2[..., None])[..., 0]
    a4 = (adm @ a3[..., None])[..., 0]
    e = lambda f: f[..., None]  # noqa: E731
    return vec + e(f1) * a1 + e(f2) * a2 + e(f3) * a3 + e(f4) * a4

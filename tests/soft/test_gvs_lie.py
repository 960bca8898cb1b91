"""SE(3) closed forms against scipy's matrix exponential, on both sides of the Taylor switch."""

import numpy as np
import pytest
import scipy.linalg as sl

from collocate.soft.lie import Ad, Ad_inv, ad, ad_vec, coad_vec, exp_se3, skew, tangent_apply, tangent_se3


def _twists():
    rng = np.random.default_rng(0)
    # round-off of expm grows with θ (~1e-14 at 3 rad), hence the absolute tolerances; angles straddling the series/closed-form switch at θ = 0.5, down to 1e-9 and up to ~3 rad
    scales = [1e-9, 1e-4, 0.1, 0.28, 0.3, 0.8, 1.7]
    return np.concatenate([rng.normal(size=(4, 6)) * s for s in scales])


def test_exp_matches_expm():
    Om = _twists()
    R, p = exp_se3(Om)
    for k, w in enumerate(Om):
        H = np.zeros((4, 4))
        H[:3, :3] = skew(w[:3])
        H[:3, 3] = w[3:]
        E = sl.expm(H)
        np.testing.assert_allclose(R[k], E[:3, :3], rtol=0, atol=5e-14)
        np.testing.assert_allclose(p[k], E[:3, 3], rtol=0, atol=5e-14)
        # Ad of the exponential is the exponential of ad
        np.testing.assert_allclose(Ad(R[k], p[k]), sl.expm(ad(w)), rtol=0, atol=5e-14)
        np.testing.assert_allclose(Ad_inv(R[k], p[k]) @ Ad(R[k], p[k]), np.eye(6), atol=5e-15)


def test_tangent_matches_series():
    """T_Ω = Σ ad^j/(j+1)! = top-right block of expm([[ad, I], [0, 0]])."""
    Om = _twists()
    T = tangent_se3(Om)
    v = np.arange(1.0, 7.0)
    for k, w in enumerate(Om):
        B = np.zeros((12, 12))
        B[:6, :6] = ad(w)
        B[:6, 6:] = np.eye(6)
        ref = sl.expm(B)[:6, 6:]
        np.testing.assert_allclose(T[k], ref, rtol=0, atol=1e-13)
        np.testing.assert_allclose(tangent_apply(w, v), ref @ v, rtol=0, atol=5e-13)


@pytest.mark.parametrize("scale", [0.2, 1.5])
def test_tangent_complex_step_is_directional_derivative(scale):
    rng = np.random.default_rng(3)
    w, d, v = rng.normal(size=(3, 6)) * scale
    h = 1e-6
    fd = (tangent_se3(w + h * d) - tangent_se3(w - h * d)) @ v / (2 * h)
    cs = tangent_apply(w + 1e-30j * d, v).imag / 1e-30
    np.testing.assert_allclose(cs, fd, rtol=0, atol=1e-9)


def test_ad_identities():
    rng = np.random.default_rng(1)
    a, b = rng.normal(size=(2, 6))
    np.testing.assert_allclose(ad_vec(a, b), ad(a) @ b, atol=1e-15)
    np.testing.assert_allclose(coad_vec(a, b), ad(a).T @ b, atol=1e-15)
    np.testing.assert_allclose(ad_vec(a, a), 0.0, atol=1e-15)
    np.testing.assert_allclose(skew(a[:3]) @ b[:3], np.cross(a[:3], b[:3]), atol=1e-15)

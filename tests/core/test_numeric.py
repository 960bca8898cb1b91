"""Finite differences, Gauss–Legendre quadrature, sampling and the time-budget helper."""

from __future__ import annotations

import time

import numpy as np
import pytest

from collocate.core.parallel import call_with_timeout
from collocate.core.numeric import (
    EPS,
    default_fd_step,
    domain_scale,
    fd_jacobian,
    fd_jacobian_with_error,
    gauss_legendre_01,
    sample_box,
)


def f_vec(x: np.ndarray) -> np.ndarray:
    """(sin(x0 x1), exp(x1), x0³) and its exact Jacobian below."""
    return np.array([np.sin(x[0] * x[1]), np.exp(x[1]), x[0] ** 3])


def jac_exact(x: np.ndarray) -> np.ndarray:
    return np.array(
        [
            [x[1] * np.cos(x[0] * x[1]), x[0] * np.cos(x[0] * x[1])],
            [0.0, np.exp(x[1])],
            [3 * x[0] ** 2, 0.0],
        ]
    )


def test_fd_jacobian_matches_exact_jacobian() -> None:
    x = np.array([0.7, -0.4])
    J = fd_jacobian(f_vec, x, scale=1.0)
    assert J.shape == (3, 2)
    np.testing.assert_allclose(J, jac_exact(x), atol=1e-9)


def test_fd_error_is_second_order() -> None:
    x = np.array([0.7, -0.4])
    e1 = np.abs(fd_jacobian(f_vec, x, 1e-2) - jac_exact(x)).max()
    e2 = np.abs(fd_jacobian(f_vec, x, 5e-3) - jac_exact(x)).max()
    # halving h divides the truncation error h² f'''/6 by 4
    assert 3.8 < e1 / e2 < 4.2


def test_fd_error_estimate_bounds_actual_error() -> None:
    rng = np.random.default_rng(3)
    for h in (1e-1, 1e-2, default_fd_step(1.0)):
        for _ in range(10):
            x = rng.uniform(-1.0, 1.0, 2)
            J, err = fd_jacobian_with_error(f_vec, x, h)
            assert np.all(np.abs(J - jac_exact(x)) <= err + 1e-15)


def test_fd_vectorized_equals_loop() -> None:
    def g(X: np.ndarray) -> np.ndarray:
        X = np.atleast_2d(X)
        return np.stack([np.sin(X[:, 0]) * X[:, 1], X[:, 0] ** 2], axis=-1)

    x = np.array([0.3, 1.1])
    J_loop = fd_jacobian(lambda v: g(v)[0], x, 1e-4)
    J_vec = fd_jacobian(g, x, 1e-4, vectorized=True)
    np.testing.assert_allclose(J_vec, J_loop, rtol=0, atol=1e-15)


def test_fd_matrix_valued_function_shape() -> None:
    def A(q: np.ndarray) -> np.ndarray:
        return np.array([[q[0] * q[1], 1.0], [0.0, q[1] ** 2], [np.cos(q[0]), q[0]]])

    J = fd_jacobian(A, np.array([0.2, 0.5]), 1e-5)
    assert J.shape == (3, 2, 2)
    np.testing.assert_allclose(J[0, 0], [0.5, 0.2], atol=1e-9)
    np.testing.assert_allclose(J[2, 0], [-np.sin(0.2), 0.0], atol=1e-9)


def test_default_step_and_domain_scale() -> None:
    dom = np.array([[0.0, 2.0], [1.0, 1.0], [-5.0, 5.0]])
    s = domain_scale(dom)
    np.testing.assert_array_equal(s, [2.0, 1.0, 10.0])
    np.testing.assert_allclose(default_fd_step(s), np.cbrt(EPS) * s)


@pytest.mark.parametrize("k", [1, 2, 5, 24])
def test_gauss_legendre_01_exact_to_degree_2k_minus_1(k: int) -> None:
    s, w = gauss_legendre_01(k)
    assert np.all((s > 0) & (s < 1)) and np.all(np.diff(s) > 0)
    assert abs(w.sum() - 1.0) < 1e-14
    for p in range(2 * k):
        assert abs(w @ s**p - 1.0 / (p + 1)) < 1e-13
    # degree 2k is not integrated exactly
    assert abs(w @ s ** (2 * k) - 1.0 / (2 * k + 1)) > 1e-16


def test_gauss_legendre_rejects_zero_nodes() -> None:
    with pytest.raises(ValueError):
        gauss_legendre_01(0)


@pytest.mark.parametrize("method", ["lhs", "uniform"])
def test_sample_box_deterministic_and_inside(method: str) -> None:
    dom = np.array([[-1.0, 2.0], [10.0, 20.0], [0.0, 1e-3]])
    a = sample_box(dom, 50, seed=7, method=method)
    b = sample_box(dom, 50, seed=7, method=method)
    c = sample_box(dom, 50, seed=8, method=method)
    assert a.shape == (50, 3)
    np.testing.assert_array_equal(a, b)
    assert not np.array_equal(a, c)
    assert np.all(a >= dom[:, 0]) and np.all(a <= dom[:, 1])


def test_latin_hypercube_one_sample_per_stratum() -> None:
    dom = np.array([[0.0, 1.0], [-2.0, 2.0]])
    N = 40
    X = sample_box(dom, N, seed=0, method="lhs")
    for k in range(2):
        u = (X[:, k] - dom[k, 0]) / (dom[k, 1] - dom[k, 0])
        strata = np.floor(u * N).astype(int)
        np.testing.assert_array_equal(np.sort(strata), np.arange(N))


def test_sample_box_unknown_method() -> None:
    with pytest.raises(ValueError, match="unknown sampling method"):
        sample_box(np.array([[0.0, 1.0]]), 3, seed=0, method="sobolish")


def _square(x: int) -> int:
    return x * x


def _sleep(t: float) -> str:
    time.sleep(t)
    return "done"


def _boom() -> None:
    raise RuntimeError("kaput")


def test_call_with_timeout_ok_timeout_error() -> None:
    ok = call_with_timeout(_square, (7,), 5.0)
    assert ok.status == "ok" and ok.value == 49
    t0 = time.perf_counter()
    slow = call_with_timeout(_sleep, (30.0,), 0.3)
    assert slow.status == "timeout" and slow.value is None
    assert time.perf_counter() - t0 < 5.0  # the worker was killed, not waited for
    err = call_with_timeout(_boom, (), 5.0)
    assert err.status == "error" and "kaput" in err.value
    assert call_with_timeout(_square, (2,), 0.0).status == "timeout"

"""The damped Newton solver: quadratic convergence, damping where the full step diverges, clear failures."""

import numpy as np
import pytest

from collocate.core.newton import NewtonError, damped_newton


def test_converges_quadratically_to_a_known_root():
    """r(x) = (x0² − 2, x1 − x0³) from (1, 0): e_{k+1} ≤ C e_k² with C ≈ |r''/2r'| = 1/(2√2) for x0."""
    root = np.array([np.sqrt(2.0), 2.0 * np.sqrt(2.0)])
    iterates: list[np.ndarray] = []

    def jacobian(x: np.ndarray) -> np.ndarray:
        iterates.append(x.copy())  # evaluated once per accepted iterate
        return np.array([[2.0 * x[0], 0.0], [-3.0 * x[0] ** 2, 1.0]])

    res = damped_newton(lambda x: np.array([x[0] ** 2 - 2.0, x[1] - x[0] ** 3]), jacobian, np.array([1.0, 0.0]),
                        tol=1e-14)
    np.testing.assert_allclose(res.x, root, rtol=0, atol=1e-14)
    assert res.residual <= 1e-14 and res.iterations == len(iterates) - 1
    e = np.array([abs(x[0] - root[0]) for x in iterates])
    e = e[e > 1e-12]  # before round-off
    assert e.size >= 4
    ratios = e[1:] / e[:-1] ** 2
    assert np.all(ratios[1:] < 0.5), ratios  # quadratic (a linear rate would make these blow up)
    np.testing.assert_allclose(ratios[-1], 1.0 / (2.0 * np.sqrt(2.0)), rtol=0.05)


def test_line_search_damps_a_full_step_that_diverges():
    """atan from x0 = 3: the full Newton step goes to −(1 + x²)atan(x) + x ≈ −9.5 and beyond (|x| grows
    without bound for |x0| > 1.39); the damped iteration converges to 0."""
    r = lambda x: np.arctan(x)  # noqa: E731
    J = lambda x: np.atleast_2d(1.0 / (1.0 + x**2))  # noqa: E731
    x0 = np.array([3.0])
    x = x0.copy()
    for _ in range(4):  # undamped Newton: diverges
        x = x - r(x) * (1.0 + x**2)
    assert abs(x[0]) > 1e3
    res = damped_newton(r, J, x0, tol=1e-13)
    assert abs(res.x[0]) <= 1e-13
    assert res.evaluations > res.iterations + 1  # some steps were damped (each halving costs one residual)


def test_singular_jacobian_fails_clearly():
    """r = x² + 1 has no root and J = 2x vanishes at x0 = 0: a NewtonError naming the singular Jacobian."""
    r = lambda x: x**2 + 1.0  # noqa: E731
    J = lambda x: np.atleast_2d(2.0 * x)  # noqa: E731
    with pytest.raises(NewtonError, match="singular Jacobian") as exc:
        damped_newton(r, J, np.zeros(1), tol=1e-12, what="test")
    assert exc.value.reason == "singular" and exc.value.residual == 1.0
    # the least-squares fallback cannot decrease |r| either: it stalls, also as a NewtonError
    with pytest.raises(NewtonError, match="stalled") as exc:
        damped_newton(r, J, np.zeros(1), tol=1e-12, singular="lstsq")
    assert exc.value.reason == "stalled"


def test_no_convergence_within_max_iter_and_callable_tolerances():
    r = lambda x: np.array([x[0] ** 2 - 4.0])  # noqa: E731
    J = lambda x: np.atleast_2d(2.0 * x)  # noqa: E731
    with pytest.raises(NewtonError, match="no convergence in 2 iterations") as exc:
        damped_newton(r, J, np.array([100.0]), tol=1e-12, max_iter=2)
    assert exc.value.reason == "max_iter"
    # a tolerance that depends on where the solver is (here 1e-6 |J|): stops at |r| ≤ 4e-6
    res = damped_newton(r, J, np.array([3.0]), tol=lambda x, Jx: 1e-6 * np.abs(Jx).sum(axis=1))
    assert abs(res.x[0] ** 2 - 4.0) <= 1e-6 * 2 * abs(res.x[0])


def test_polish_steps_go_beyond_the_residual_tolerance():
    """A soft residual (1e-6 x − 1e-6): |r| ≤ 1e-9 allows |x − 1| up to 1e-3; one polishing step reaches 1."""
    r = lambda x: 1e-6 * (x + 0.1 * x**3 - 1.1)  # noqa: E731
    J = lambda x: np.atleast_2d(1e-6 * (1.0 + 0.3 * x**2))  # noqa: E731
    coarse = damped_newton(r, J, np.array([3.0]), tol=1e-9)
    fine = damped_newton(r, J, np.array([3.0]), tol=1e-9, polish=3)
    assert abs(fine.x[0] - 1.0) <= 1e-15 < abs(coarse.x[0] - 1.0)

"""The one coordinates object: :func:`collocate.theory.coordinate_maps.build_coordinates`."""

from __future__ import annotations

import numpy as np
import pytest
import sympy as sp

from collocate.theory.coordinate_maps import build_coordinates
from symbolic_systems import make_system

q1, q2 = sp.symbols("q1 q2")
k = sp.Symbol("k", positive=True)


def underactuated():
    """A = (1, k q2)ᵀ: y = q1 + k q2²/2 (n = 2, m = 1), the second coordinate's domain of zero width."""
    A = sp.Matrix([[1], [k * q2]])
    return make_system("grad", (q1, q2), A, {k: 2.0}, [[-1.0, 1.0], [0.5, 0.5]], [0.0, 0.5])


def test_sources_agree_and_the_scale_is_the_domain_width_one_where_it_is_zero() -> None:
    """Closed form, quadrature: the same g, θ = (g, q2) and J_h; scale 1 on the zero-width coordinate
    (a scale of 0 would make the Newton tolerance of h⁻¹ vanish in that component)."""
    s = underactuated()
    y = [q1 + k * (q2**2 - sp.Rational(1, 4)) / 2]
    closed = build_coordinates(s, "symbolic", [0], 1, q=(q1, q2), parameters={k: 2.0}, y_expressions=y,
                               complementary_rows=[1])
    quad = build_coordinates(s, "quadrature", [0], 1, quadrature_nodes=8, complementary_rows=[1])
    np.testing.assert_array_equal(closed.scale, [2.0, 1.0])
    np.testing.assert_array_equal(quad.scale, closed.scale)
    Q = np.array([[0.3, 0.5], [-0.7, 0.9], [0.1, -0.2]])
    np.testing.assert_allclose(quad.h(Q), closed.h(Q), rtol=0, atol=1e-14)
    np.testing.assert_allclose(closed.h(Q), np.c_[Q[:, 0] + (Q[:, 1] ** 2 - 0.25), Q[:, 1]], rtol=0, atol=1e-15)
    np.testing.assert_allclose(quad.h_jacobian(Q), closed.h_jacobian(Q), rtol=0, atol=1e-15)
    np.testing.assert_allclose(closed.h_inverse(closed.h(Q), Q + 0.01), Q, rtol=0, atol=1e-12)
    # user θ_u given as an expression equals the complementary q2
    user = build_coordinates(s, "symbolic", [0], 1, q=(q1, q2), parameters={k: 2.0}, y_expressions=y,
                             theta_u_expressions=[q2])
    np.testing.assert_array_equal(user.h(Q), closed.h(Q))


def test_bad_requests_are_refused() -> None:
    s = underactuated()
    with pytest.raises(ValueError, match="y_source"):
        build_coordinates(s, "closed_form", [0], 1)
    with pytest.raises(ValueError, match="y_expressions"):
        build_coordinates(s, "symbolic", [0], 1, q=(q1, q2))
    with pytest.raises(ValueError, match="not both"):
        build_coordinates(s, "quadrature", [0], 1, complementary_rows=[1], theta_u_expressions=[q2])
    with pytest.raises(ValueError, match="no actuation coordinates of its own"):
        build_coordinates(s, "model", [0], 1)

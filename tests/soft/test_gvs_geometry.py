"""Tests of collocate.soft.geometry: the quadrature grids of the rod and of actuator spans."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from collocate.soft.geometry import Segment, gauss_grid, span_quadrature


def _segments() -> tuple[Segment, ...]:
    common = dict(radius_base=0.01, radius_tip=0.01, density=1000.0, young=1e6, poisson=0.5, viscosity=0.0)
    return (Segment(start=0.0, length=0.3, gauss_points=3, **common),
            Segment(start=0.3, length=0.2, gauss_points=2, **common))


def test_gauss_grid_elements_and_exact_quadrature():
    X, gauss_idx, w = gauss_grid(_segments(), breakpoints=(0.1, 0.3 + 1e-15, 0.7), L=0.5)
    # Elements [0, 0.1], [0.1, 0.3], [0.3, 0.5] (0.3 + 1e-15 merged, 0.7 outside): 3 + 3 + 2 Gauss points.
    assert gauss_idx.size == w.size == 8
    assert X.size == 8 + 4 and X[0] == 0.0 and X[-1] == 0.5 and np.all(np.diff(X) > 0)
    assert np.allclose(X[[0, 4, 8, 11]], [0.0, 0.1, 0.3, 0.5])
    Xg = X[gauss_idx]
    assert abs(w.sum() - 0.5) < 1e-15
    # Two points per element of the second segment integrate cubics exactly.
    assert abs(np.sum(w * Xg**3) - 0.5**4 / 4) < 1e-15


@dataclass(frozen=True)
class _Actuator:
    span: tuple[float, float]

    def weight(self, X: np.ndarray) -> np.ndarray:
        return 2.0 * np.ones_like(X)


def test_span_quadrature_cuts_spans_at_segment_ends():
    X, w, idx = span_quadrature(_segments(), [_Actuator((0.0, 0.5)), _Actuator((0.1, 0.2))], L=0.5, points=None)
    # Actuator 0 crosses the segment end 0.3: 3 + 2 points; actuator 1 lies in segment 0: 3 points.
    assert idx.tolist() == [0] * 5 + [1] * 3
    assert abs(w[idx == 0].sum() - 2.0 * 0.5) < 1e-14 and abs(w[idx == 1].sum() - 2.0 * 0.1) < 1e-14
    assert np.all((X[idx == 1] > 0.1) & (X[idx == 1] < 0.2))
    assert span_quadrature(_segments(), [_Actuator((0.0, 0.5))], L=0.5, points=4)[0].size == 8

"""Rod segments: geometry, material and cross-section matrices as functions of the abscissa X.

Strain and twist ordering is angular first, ``(k_x, k_y, k_z, ν_x, ν_y, ν_z)`` for a rod along its local
x axis; mode names: ``torsion, bend_y, bend_z, stretch, shear_y, shear_z``.

Circular section of radius R(X) (linear taper per segment): ``A = πR²``, ``I = πR⁴/4``, ``J_p = πR⁴/2``;
``G = E / (2(1+ν))``.

- Stiffness ``Σ = diag(G J_p, E I, E I, E A, G A, G A)`` (shear correction factor 1).
- Screw inertia density ``M_s = ρ diag(J_p, I, I, A, A, A)``.
- Kelvin–Voigt damping ``Υ = (η/G) Σ = η diag(J_p, 2(1+ν) I, 2(1+ν) I, 2(1+ν) A, A, A)`` with η the
  material (shear) viscosity in Pa·s; for ν = 0.5 this is SoRoSim's ``η diag(J_p, 3I, 3I, 3A, A, A)``.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Iterable, Sequence

import numpy as np

MODES = ("torsion", "bend_y", "bend_z", "stretch", "shear_y", "shear_z")
XI_STAR = np.array([0.0, 0.0, 0.0, 1.0, 0.0, 0.0])  # straight, unstretched along local x


@dataclass(frozen=True)
class Segment:
    """One segment of the rod, ``X ∈ [start, start + length]``.

    Attributes
    ----------
    start, length : float
        Abscissa of the segment's base and rest length (m).
    radius_base, radius_tip : float
        Radius at both ends (m), linear in between.
    density, young, poisson, viscosity : float
        ρ (kg/m³), E (Pa), ν (-), η (Pa·s).
    gauss_points : int
        Gauss–Legendre points of each element of the segment.
    """

    start: float
    length: float
    radius_base: float
    radius_tip: float
    density: float
    young: float
    poisson: float
    viscosity: float
    gauss_points: int

    @property
    def end(self) -> float:
        return self.start + self.length

    @property
    def shear_modulus(self) -> float:
        return self.young / (2.0 * (1.0 + self.poisson))

    def radius(self, X: np.ndarray) -> np.ndarray:
        s = (np.asarray(X, dtype=float) - self.start) / self.length
        return self.radius_base + (self.radius_tip - self.radius_base) * s

    def section(self, X: np.ndarray) -> dict[str, np.ndarray]:
        """Area, second moment and polar moment at X (arrays shaped like X)."""
        R = self.radius(X)
        return {"A": np.pi * R**2, "I": np.pi * R**4 / 4.0, "J": np.pi * R**4 / 2.0}

    def stiffness(self, X: np.ndarray) -> np.ndarray:
        """Diagonal of Σ(X), shape (p, 6), N·m² / N."""
        s = self.section(X)
        E, G = self.young, self.shear_modulus
        return np.stack([G * s["J"], E * s["I"], E * s["I"], E * s["A"], G * s["A"], G * s["A"]], -1)

    def inertia(self, X: np.ndarray) -> np.ndarray:
        """Diagonal of M_s(X), shape (p, 6), kg·m / kg/m."""
        s = self.section(X)
        return self.density * np.stack([s["J"], s["I"], s["I"], s["A"], s["A"], s["A"]], -1)

    def damping(self, X: np.ndarray) -> np.ndarray:
        """Diagonal of Υ(X) = (η/G) Σ(X), shape (p, 6)."""
        return self.stiffness(X) * (self.viscosity / self.shear_modulus)


def segment_of(segments: tuple[Segment, ...], X: np.ndarray) -> np.ndarray:
    """Index of the segment containing each abscissa (the last one for X = L)."""
    ends = np.array([s.end for s in segments])
    return np.minimum(np.searchsorted(ends, np.asarray(X, dtype=float), side="right"), len(segments) - 1)


def section_field(segments: tuple[Segment, ...], X: np.ndarray, what: str) -> np.ndarray:
    """``what`` ∈ {stiffness, inertia, damping} diagonals (p, 6) at abscissae spread over segments."""
    X = np.asarray(X, dtype=float)
    out = np.empty(X.shape + (6,))
    idx = segment_of(segments, X)
    for i, seg in enumerate(segments):
        sel = idx == i
        if np.any(sel):
            out[sel] = getattr(seg, what)(X[sel])
    return out


def gauss_grid(
    segments: tuple[Segment, ...], breakpoints: Iterable[float], L: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Nodes of the rod's discretization: element ends and Gauss–Legendre points between them.

    Elements end at the segment ends and at the strain basis' ``breakpoints`` inside (0, L) (ends closer
    than 1e-12 L merged); each element carries its segment's ``gauss_points``.

    Returns
    -------
    X : (N,) array
        Nodes (m), increasing from 0 to L: each element's start, its Gauss points, …, then L.
    gauss_idx : (G,) int array
        Indices of the Gauss points in ``X``.
    weights : (G,) array
        Their quadrature weights (m): ∫ f dX ≈ Σ weights f(X[gauss_idx]).
    """
    brk = {0.0, L} | {s.end for s in segments}
    brk |= {float(b) for b in breakpoints if 0.0 < b < L}
    edges = np.array(sorted(brk))
    edges = edges[np.concatenate([[True], np.diff(edges) > 1e-12 * L])]
    nodes, gauss_idx, weights = [0.0], [], []
    for a, b in zip(edges[:-1], edges[1:]):
        seg = segments[int(segment_of(segments, np.array([(a + b) / 2]))[0])]
        x, w = np.polynomial.legendre.leggauss(seg.gauss_points)
        for xi_, wi in zip(x, w):
            nodes.append(a + (b - a) * (xi_ + 1) / 2)
            gauss_idx.append(len(nodes) - 1)
            weights.append(wi * (b - a) / 2)
        nodes.append(b)
    return np.array(nodes), np.array(gauss_idx), np.array(weights)


def span_quadrature(
    segments: tuple[Segment, ...], actuators: Sequence[Any], L: float, points: int | None
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Gauss–Legendre points of each actuator's span, the span cut at the segment ends it crosses.

    Each actuator gives ``span`` (X_0, X_1) and ``weight(X)`` (1 for tendons, the area for chambers);
    ``points`` per piece, default the segment's ``gauss_points``; at least one actuator.

    Returns
    -------
    X, w, idx : (P,) arrays
        Points (m), weights (m, × ``weight``) and the index of the actuator each belongs to, actuator by
        actuator and piece by piece.
    """
    Xs, ws, idx = [], [], []
    seg_edges = sorted({0.0, L} | {s.end for s in segments})
    for i, act in enumerate(actuators):
        a0, a1 = act.span
        cuts = sorted({a0, a1} | {e for e in seg_edges if a0 < e < a1})
        for a, b in zip(cuts[:-1], cuts[1:]):
            seg = segments[int(segment_of(segments, np.array([(a + b) / 2]))[0])]
            x, w = np.polynomial.legendre.leggauss(points or seg.gauss_points)
            Xp = a + (b - a) * (x + 1) / 2
            Xs.append(Xp)
            ws.append(w * (b - a) / 2 * act.weight(Xp))
            idx.append(np.full(x.size, i))
    return np.concatenate(Xs), np.concatenate(ws), np.concatenate(idx)

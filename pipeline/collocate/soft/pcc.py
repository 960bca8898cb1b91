"""Piecewise-constant-curvature (PCC) strain map of Example 5, as a nonlinear GVS map ξ = φ(X, q).

Body i (= segment i, rest length ℓ_i) has coordinates ``(κ_i, φ_i, δL_i)``:

    ξ(X, q) = (0, −(κ_i/ℓ_i) sin φ_i, (κ_i/ℓ_i) cos φ_i, 1 + δL_i/ℓ_i, 0, 0)   for X in body i.

κ_i is the body's curvature times its rest length, i.e. its total bending angle (rad; for unit-length bodies
it is the curvature); φ_i is the direction towards which the body bends (measured in the cross-section
from the local y axis towards z); δL_i is the elongation of the backbone (m). With this normalization a
tendon at offset d (0, cos σ, sin σ) has length ``L = Σ_i (ℓ_i + δL_i − d κ_i cos(φ_i − σ))``, so
``∂L/∂q`` is exactly the matrix of eq. (15) for σ = 0°, 120°, 240°, for any body length.

Signs: eq. (15) is ``+∂L/∂q`` (row 3 = (1, 1, 1): a tension lengthening the rod), i.e. τ_q = A u holds with
u = −T, not with u = tension as the paper states; with this package's convention (u = T ≥ 0,
A = −∂L/∂q, `collocate.soft.routing`) our A(q) = −A_(15)(q). The printed y of Ex. 5,
``y_1 = q_3 + q_6 + d(q_1 c_2 + q_4 c_5)``, has ``∂y_1/∂q_1 = +d c_2`` while eq. (15) has −d c_2: the printed
y and A disagree in the sign of their bending terms (J_y ≠ Aᵀ as printed); the lengths above satisfy
J_L = A_(15)ᵀ.

At κ_i = 0 the φ_i column of J_φ vanishes: A and M lose rank at the straight configuration (the paper's
remark after eq. (15)); simulations must start with κ_i ≠ 0.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from collocate.soft.geometry import XI_STAR, Segment, segment_of

Array = np.ndarray


@dataclass(frozen=True)
class PCCMap:
    """Nonlinear PCC strain map over the rod's segments (three coordinates per segment)."""

    segments: tuple[Segment, ...]
    linear: bool = False

    @property
    def n(self) -> int:
        return 3 * len(self.segments)

    @property
    def labels(self) -> tuple[str, ...]:
        return tuple(f"{c}_{i + 1}" for i in range(len(self.segments)) for c in ("kappa", "phi", "dL"))

    @property
    def breakpoints(self) -> tuple[float, ...]:
        return tuple(s.end for s in self.segments)

    def _split(self, X: Array, q: Array) -> tuple[Array, Array, Array, Array, Array]:
        X = np.atleast_1d(np.asarray(X, dtype=float))
        idx = segment_of(self.segments, X)
        ell = np.array([s.length for s in self.segments])[idx]
        Q = np.asarray(q).reshape(-1, 3)[idx]  # real, or complex for complex-step derivatives
        return idx, ell, Q[:, 0], Q[:, 1], Q[:, 2]

    def xi(self, X: Array, q: Array) -> Array:
        """ξ (p, 6), ξ* included."""
        _, ell, kap, phi, dl = self._split(X, q)
        out = np.tile(XI_STAR.astype(np.result_type(kap, float)), (ell.size, 1))
        out[:, 1] = -kap * np.sin(phi) / ell
        out[:, 2] = kap * np.cos(phi) / ell
        out[:, 3] += dl / ell
        return out

    def jac(self, X: Array, q: Array) -> Array:
        """J_φ = ∂ξ/∂q (p, 6, n)."""
        idx, ell, kap, phi, _ = self._split(X, q)
        p = ell.size
        out = np.zeros((p, 6, self.n), dtype=np.result_type(kap, float))
        r = np.arange(p)
        s, c = np.sin(phi), np.cos(phi)
        out[r, 1, 3 * idx] = -s / ell
        out[r, 2, 3 * idx] = c / ell
        out[r, 1, 3 * idx + 1] = -kap * c / ell
        out[r, 2, 3 * idx + 1] = -kap * s / ell
        out[r, 3, 3 * idx + 2] = 1.0 / ell
        return out

    def second(self, X: Array, q: Array, qdot: Array) -> Array:
        """J̇_φ q̇ = Σ_ab ∂²ξ/∂q_a∂q_b q̇_a q̇_b (p, 6)."""
        idx, ell, kap, phi, _ = self._split(X, q)
        Qd = np.asarray(qdot).reshape(-1, 3)[idx]
        kd, pd = Qd[:, 0], Qd[:, 1]
        s, c = np.sin(phi), np.cos(phi)
        out = np.zeros((ell.size, 6), dtype=np.result_type(kap, Qd, float))
        out[:, 1] = (-2.0 * kd * pd * c + kap * pd**2 * s) / ell
        out[:, 2] = (-2.0 * kd * pd * s - kap * pd**2 * c) / ell
        return out

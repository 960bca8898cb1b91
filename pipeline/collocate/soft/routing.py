"""Thread-like actuators: routings d(X) from a registry, tendons and thin fluidic chambers (eqs. (19)-(20)).

An actuator i runs at offset ``d_i(X) = (0, d_y, d_z)`` (cross-section frame, m) over its span
``[X_start, X_end]``; nothing acts outside the span. With ``τ_i = k × d_i + ν + d_i'`` (``ξ = (k; ν)``),
``t_i = τ_i/‖τ_i‖`` and the distributed wrench per unit input ``Φ_{a,i} = (d_i × t_i; t_i)`` (eq. (19)):

- length ``L_i(q) = ∫ ‖τ_i‖ dX`` (eq. (20)), and ``∂L_i/∂q = ∫ Φ_ξᵀ Φ_{a,i} dX`` (exactly, for the
  quadrature used for both);
- thin chamber of cross-section area a_i(X): volume ``V_i(q) = ∫ a_i ‖τ_i‖ dX`` (Appendix C).

Sign convention (chosen here; the paper's eq. (15) uses the opposite one, see `collocate.soft.pcc`):

- tendon: input ``u_i = T_i ≥ 0`` is the tension (N); a tendon can only pull, so it does negative work on
  the rod when it shortens: ``τ_q = A u`` with ``A_i = −(∂L_i/∂q)ᵀ``; actuation coordinate
  ``y_i = L_i* − L_i`` (shortening, m), so that ``J_y = Aᵀ``. Positive tension bends the rod towards the
  tendon and compresses it.
- chamber: input ``u_i = P_i`` is the pressure (Pa), ``A_i = +(∂V_i/∂q)ᵀ`` and ``y_i = V_i − V_i*`` (m³,
  Appendix C's δV). Positive pressure lengthens the chamber side, bending the rod away from it.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Callable, Mapping

import numpy as np

from collocate.soft.abscissa import expression_function
from collocate.soft.lie import skew
from collocate.core.registry import Registry
from collocate.core.system import ModelError

Array = np.ndarray
OffsetFn = Callable[[Array], Array]  # X (p,) -> (p, 3)
RoutingBuilder = Callable[[Mapping[str, Any], float, float, float], tuple[OffsetFn, OffsetFn]]

_ROUTINGS: Registry[RoutingBuilder] = Registry("routing")
#: Register ``builder(spec, x_start, x_end, total_length) -> (d, d')`` under a kind.
register_routing = _ROUTINGS.register
routings = _ROUTINGS.names


def _planar(spec: Mapping[str, Any], key: str, dist_key: str, angle_key: str = "angle_deg") -> Array:
    """Offset (d_y, d_z) from ``key: [y, z]`` or ``dist_key`` + ``angle_deg`` (angle from y towards z)."""
    if key in spec:
        yz = np.asarray(spec[key], dtype=float)
        if yz.shape != (2,):
            raise ModelError(f"routing {key} must be [y, z], got {spec[key]!r}")
        return yz
    if dist_key in spec:
        a = np.deg2rad(float(spec.get(angle_key, 0.0)))
        return float(spec[dist_key]) * np.array([np.cos(a), np.sin(a)])
    raise ModelError(f"routing needs {key!r} or {dist_key!r} (+ {angle_key!r})")


def _embed(yz: Array) -> Array:
    out = np.zeros(yz.shape[:-1] + (3,))
    out[..., 1:] = yz
    return out


@register_routing("straight")
def _straight(spec: Mapping[str, Any], xs: float, xe: float, L: float) -> tuple[OffsetFn, OffsetFn]:
    """Constant offset: ``offset: [y, z]`` or ``distance`` + ``angle_deg``."""
    d = _embed(_planar(spec, "offset", "distance"))
    return (lambda X: np.broadcast_to(d, np.shape(X) + (3,)).copy(), lambda X: np.zeros(np.shape(X) + (3,)))


@register_routing("oblique")
def _oblique(spec: Mapping[str, Any], xs: float, xe: float, L: float) -> tuple[OffsetFn, OffsetFn]:
    """Offset linear in X from the span start to its end: ``offset_start/offset_end: [y, z]`` or
    ``distance_start/distance_end`` + ``angle_deg`` (same angle at both ends)."""
    d0 = _embed(_planar(spec, "offset_start", "distance_start"))
    d1 = _embed(_planar(spec, "offset_end", "distance_end"))
    slope = (d1 - d0) / (xe - xs)
    return (
        lambda X: d0 + (np.asarray(X, dtype=float)[..., None] - xs) * slope,
        lambda X: np.broadcast_to(slope, np.shape(X) + (3,)).copy(),
    )


@register_routing("helical")
def _helical(spec: Mapping[str, Any], xs: float, xe: float, L: float) -> tuple[OffsetFn, OffsetFn]:
    """``d = r (0, cos ψ, sin ψ)``, ``ψ = 2π X / pitch + phase`` (pitch: rise per turn, m; phase_deg)."""
    r = float(spec["radius"])
    w = 2.0 * np.pi / float(spec["pitch"])
    ph = np.deg2rad(float(spec.get("phase_deg", 0.0)))

    def d(X: Array) -> Array:
        psi = w * np.asarray(X, dtype=float) + ph
        return _embed(r * np.stack([np.cos(psi), np.sin(psi)], -1))

    def dd(X: Array) -> Array:
        psi = w * np.asarray(X, dtype=float) + ph
        return _embed(r * w * np.stack([-np.sin(psi), np.cos(psi)], -1))

    return d, dd


@register_routing("expression")
def _expression(spec: Mapping[str, Any], xs: float, xe: float, L: float) -> tuple[OffsetFn, OffsetFn]:
    """User offsets ``y: "<expr of X, L>"``, ``z: "<expr>"`` (whitelisted, differentiated symbolically)."""
    fy, dfy = expression_function(spec.get("y", 0.0), L)
    fz, dfz = expression_function(spec.get("z", 0.0), L)
    return (
        lambda X: _embed(np.stack([fy(X), fz(X)], -1)),
        lambda X: _embed(np.stack([dfy(X), dfz(X)], -1)),
    )


@dataclass(frozen=True)
class Actuator:
    """One thread-like actuator.

    Attributes
    ----------
    name : str
    kind : {"tendon", "chamber"}
    span : (float, float)
        [X_start, X_end] in m.
    d, d_prime : callables X (p,) -> (p, 3)
        Offset and its derivative in the cross-section frame.
    area : callable X -> (p,) or None
        Chamber section a(X) in m² (None for tendons).
    bounds : (float, float)
        Physical input limits [u_min, u_max]: a tendon only pulls, [0, inf) N by default; a chamber is
        unbounded by default (a pressure relative to ambient may be negative); the spec keys ``u_min`` /
        ``u_max`` override either side.
    """

    name: str
    kind: str
    span: tuple[float, float]
    d: OffsetFn
    d_prime: OffsetFn
    area: Callable[[Array], Array] | None = None
    bounds: tuple[float, float] = (-np.inf, np.inf)

    @property
    def sign(self) -> float:
        """−1 for tendons (u = tension, A = −∂L/∂q), +1 for chambers (u = pressure, A = ∂V/∂q)."""
        return -1.0 if self.kind == "tendon" else 1.0

    def weight(self, X: Array) -> Array:
        """Integrand weight: 1 for tendons, a(X) for chambers."""
        return np.ones_like(X) if self.area is None else self.area(X)


def build_actuator(spec: Mapping[str, Any], total_length: float, index: int) -> Actuator:
    """Actuator from a config entry ``{name, type: tendon|chamber, span: [a, b], routing: {kind, ...},
    area: <m² or expression> (chambers), u_min, u_max}`` (limits: see :class:`Actuator`)."""
    kind = str(spec.get("type", "tendon"))
    if kind not in ("tendon", "chamber"):
        raise ModelError(f"actuator {index}: type must be tendon or chamber, got {kind!r}")
    span = spec.get("span", [0.0, total_length])
    xs, xe = float(span[0]), float(span[1])
    if not 0.0 <= xs < xe <= total_length + 1e-12:
        raise ModelError(f"actuator {index}: span {span!r} must satisfy 0 <= X_start < X_end <= L")
    routing = dict(spec.get("routing", {}))
    rkind = str(routing.get("kind", "straight"))
    if rkind not in _ROUTINGS:
        raise ModelError(f"actuator {index}: unknown routing {rkind!r} (known: {', '.join(routings())})")
    d, dd = _ROUTINGS[rkind](routing, xs, xe, total_length)
    area = None
    if kind == "chamber":
        if "area" not in spec:
            raise ModelError(f"actuator {index}: a chamber needs an area (m² or expression of X)")
        area = expression_function(spec["area"], total_length)[0]
    lo_default = 0.0 if kind == "tendon" else -np.inf  # a tendon only pulls: tension u = T ≥ 0
    lo = lo_default if spec.get("u_min") is None else float(spec["u_min"])
    hi = np.inf if spec.get("u_max") is None else float(spec["u_max"])
    if not lo <= hi:
        raise ModelError(f"actuator {index}: u_min {lo} exceeds u_max {hi}")
    return Actuator(str(spec.get("name", f"{kind}{index + 1}")), kind, (xs, xe), d, dd, area, (lo, hi))


def wrench_and_length(
    xi: Array, d: Array, dprime: Array, d_skew: Array | None = None
) -> tuple[Array, Array]:
    """Φ_a (..., p, 6) and ‖τ‖ (..., p) of eq. (19) at points with strain ξ (..., p, 6), offset d and d' (p, 3).

    ``τ = k × d + ν + d' = ν + d' − d̃ k``; ``d_skew`` = d̃ (p, 3, 3) may be passed precomputed. Leading axes of ξ
    (a stack of configurations) get the operations of one configuration each (same bits per row).
    """
    ds = skew(d) if d_skew is None else d_skew
    tau = xi[..., 3:] + dprime - (ds @ xi[..., :3, None])[..., 0]
    nrm = np.sqrt(np.einsum("...i,...i->...", tau, tau))
    t = tau / nrm[..., None]
    return np.concatenate([(ds @ t[..., None])[..., 0], t], -1), nrm

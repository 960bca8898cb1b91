"""Strain parameterizations ξ(X, q) (eq. (18)): linear bases from a registry of blocks, and the interface
of nonlinear strain maps.

Linear: ``ξ(X, q) = Φ_ξ(X) q + ξ*`` with ``ξ* = (0,0,0,1,0,0)`` (rod along local x, angular part first).
Φ_ξ is the horizontal stack of blocks, each a callable X (p,) -> (p, 6, n_b), registered by kind:

- ``legendre`` / ``monomial``: per-mode polynomials on each segment (zero outside it), in the local
  coordinate x = (X − X_a)/ℓ ∈ [0, 1]: shifted Legendre P_k(2x − 1) (P_1 = 2x − 1, P_2 = 6x² − 6x + 1 as
  in Sec. VII) or x^k. Spec ``{kind, orders: {mode: order, ...}, segments: [i, ...] (default all)}``.
- ``piecewise_constant``: indicator columns of ``pieces`` equal sub-intervals of each listed segment.
- ``expression``: user columns ``columns: [{mode: "<expr of X, L>", ...}, ...]`` (whitelisted parser),
  optionally restricted to ``interval: [a, b]``.
- ``actuation``: the columns ``Σ(X)⁻¹ Φ_{a,i}(X, q*)`` of Sec. VII (weighted by a(X) for chambers), zero
  outside each actuator's span; the actuators are the system's own (``basis_actuators`` or ``actuators``),
  so swapping the input routing does not change the rod.

Blocks may declare breakpoints (discontinuities); the rod places element boundaries there so that the
Gauss quadrature and the Magnus steps never straddle a jump.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Callable, Mapping, Protocol, Sequence

import numpy as np
from numpy.polynomial import legendre as npleg

from collocate.soft.abscissa import expression_function
from collocate.soft.geometry import MODES, XI_STAR, Segment, section_field
from collocate.soft.routing import Actuator, wrench_and_length
from collocate.core.registry import Registry
from collocate.core.system import ModelError

Array = np.ndarray


@dataclass(frozen=True)
class BasisBlock:
    """Columns of Φ_ξ: ``evaluate(X) -> (p, 6, n)``, their names and the abscissae where they jump."""

    evaluate: Callable[[Array], Array]
    labels: tuple[str, ...]
    breakpoints: tuple[float, ...] = ()

    @property
    def n(self) -> int:
        return len(self.labels)


@dataclass(frozen=True)
class BasisContext:
    """What block builders may use: the segments, total length and the system's own actuators."""

    segments: tuple[Segment, ...]
    total_length: float
    actuators: tuple[Actuator, ...] = ()


BlockBuilder = Callable[[Mapping[str, Any], BasisContext], BasisBlock]
_BLOCKS: Registry[BlockBuilder] = Registry("basis")
#: Register a block builder ``builder(spec, context) -> BasisBlock`` under a kind.
register_basis = _BLOCKS.register
basis_kinds = _BLOCKS.names


def _mode_index(name: str) -> int:
    if name not in MODES:
        raise ModelError(f"unknown strain mode {name!r} (modes: {', '.join(MODES)})")
    return MODES.index(name)


def _segments(spec: Mapping[str, Any], ctx: BasisContext) -> list[int]:
    segs = spec.get("segments", "all")
    idx = list(range(len(ctx.segments))) if segs in ("all", None) else [int(s) for s in segs]
    for i in idx:
        if not 0 <= i < len(ctx.segments):
            raise ModelError(f"basis block refers to segment {i}, rod has {len(ctx.segments)}")
    return idx


def _inside(seg: Segment, X: Array) -> Array:
    """Indicator of the open segment (Gauss and Magnus points are never on boundaries)."""
    return ((X >= seg.start) & (X <= seg.end)).astype(float)


def _polynomial(spec: Mapping[str, Any], ctx: BasisContext, legendre: bool) -> BasisBlock:
    orders = spec.get("orders")
    if not isinstance(orders, Mapping) or not orders:
        raise ModelError("polynomial basis needs orders: {mode: order, ...}")
    items = [(_mode_index(str(k)), int(v)) for k, v in orders.items()]
    seg_idx = _segments(spec, ctx)
    labels = []
    cols: list[tuple[int, int, int]] = []  # (segment, mode, degree)
    for si in seg_idx:
        for mode, order in items:
            for k in range(order + 1):
                cols.append((si, mode, k))
                labels.append(f"s{si}_{MODES[mode]}_{'P' if legendre else 'x'}{k}")
    segs = ctx.segments
    max_order = max(o for _, o in items)

    def evaluate(X: Array) -> Array:
        X = np.asarray(X, dtype=float)
        out = np.zeros((X.size, 6, len(cols)))
        for j, (si, mode, k) in enumerate(cols):
            seg = segs[si]
            x = (X - seg.start) / seg.length
            v = npleg.legvander(2 * x - 1, max_order)[:, k] if legendre else x**k
            out[:, mode, j] = v * _inside(seg, X)
        return out

    return BasisBlock(evaluate, tuple(labels), tuple(s.end for s in segs))


@register_basis("legendre")
def _legendre(spec: Mapping[str, Any], ctx: BasisContext) -> BasisBlock:
    return _polynomial(spec, ctx, True)


@register_basis("monomial")
def _monomial(spec: Mapping[str, Any], ctx: BasisContext) -> BasisBlock:
    return _polynomial(spec, ctx, False)


@register_basis("piecewise_constant")
def _piecewise(spec: Mapping[str, Any], ctx: BasisContext) -> BasisBlock:
    modes = [_mode_index(str(m)) for m in spec.get("modes", [])]
    pieces = int(spec.get("pieces", 1))
    if not modes or pieces < 1:
        raise ModelError("piecewise_constant basis needs modes: [...] and pieces >= 1")
    cols, labels, brk = [], [], []
    for si in _segments(spec, ctx):
        seg = ctx.segments[si]
        edges = seg.start + seg.length * np.arange(pieces + 1) / pieces
        brk.extend(edges.tolist())
        for p in range(pieces):
            for m in modes:
                cols.append((edges[p], edges[p + 1], m))
                labels.append(f"s{si}_{MODES[m]}_c{p}")

    def evaluate(X: Array) -> Array:
        X = np.asarray(X, dtype=float)
        out = np.zeros((X.size, 6, len(cols)))
        for j, (a, b, m) in enumerate(cols):
            out[:, m, j] = ((X >= a) & (X <= b)).astype(float)
        return out

    return BasisBlock(evaluate, tuple(labels), tuple(brk))


@register_basis("expression")
def _expression(spec: Mapping[str, Any], ctx: BasisContext) -> BasisBlock:
    columns = spec.get("columns")
    if not columns:
        raise ModelError("expression basis needs columns: [{mode: expr, ...}, ...]")
    a, b = (float(v) for v in spec.get("interval", [0.0, ctx.total_length]))
    fns = []
    for c in columns:
        fns.append([(_mode_index(str(m)), expression_function(e, ctx.total_length)[0]) for m, e in c.items()])
    labels = tuple(spec.get("labels", [f"expr{j}" for j in range(len(fns))]))

    def evaluate(X: Array) -> Array:
        X = np.asarray(X, dtype=float)
        out = np.zeros((X.size, 6, len(fns)))
        ind = ((X >= a) & (X <= b)).astype(float)
        for j, col in enumerate(fns):
            for mode, f in col:
                out[:, mode, j] = f(X) * ind
        return out

    return BasisBlock(evaluate, labels, (a, b))


@register_basis("actuation")
def _actuation(spec: Mapping[str, Any], ctx: BasisContext) -> BasisBlock:
    acts = ctx.actuators
    if not acts:
        raise ModelError("actuation basis needs the system's actuators (basis_actuators or actuators)")
    segs = ctx.segments

    def evaluate(X: Array) -> Array:
        X = np.asarray(X, dtype=float)
        out = np.zeros((X.size, 6, len(acts)))
        xi = np.broadcast_to(XI_STAR, (X.size, 6))
        sigma = section_field(segs, X, "stiffness")
        for j, a in enumerate(acts):
            phi_a, _ = wrench_and_length(xi, a.d(X), a.d_prime(X))
            ind = ((X >= a.span[0]) & (X <= a.span[1])).astype(float)
            out[:, :, j] = phi_a * (a.weight(X) * ind)[:, None] / sigma
        return out

    brk = tuple(v for a in acts for v in a.span)
    return BasisBlock(evaluate, tuple(f"act_{a.name}" for a in acts), brk)


def build_blocks(specs: Sequence[Mapping[str, Any]], ctx: BasisContext) -> tuple[BasisBlock, ...]:
    blocks = []
    for i, spec in enumerate(specs):
        kind = str(spec.get("kind", ""))
        if kind not in _BLOCKS:
            raise ModelError(f"strain block {i}: unknown kind {kind!r} (known: {', '.join(basis_kinds())})")
        blocks.append(_BLOCKS[kind](spec, ctx))
    return tuple(blocks)


class StrainMap(Protocol):
    """ξ = φ(X, q) (eq. (18)); what the rod needs of any parameterization.

    ``linear`` maps also provide ``basis(X) -> (p, 6, n)`` and are evaluated through constant matrices.
    """

    n: int
    labels: tuple[str, ...]
    linear: bool
    breakpoints: tuple[float, ...]

    def xi(self, X: Array, q: Array) -> Array: ...  # (p, 6), includes ξ*

    def jac(self, X: Array, q: Array) -> Array: ...  # J_φ = ∂φ/∂q, (p, 6, n)

    def second(self, X: Array, q: Array, qdot: Array) -> Array: ...  # J̇_φ q̇ = Σ ∂²φ/∂q_a∂q_b q̇_a q̇_b


@dataclass(frozen=True)
class LinearBasis:
    """``ξ = Φ_ξ(X) q + ξ*`` from stacked blocks."""

    blocks: tuple[BasisBlock, ...]
    xi_star: Array = field(default_factory=lambda: XI_STAR.copy())
    linear: bool = True

    @property
    def n(self) -> int:
        return sum(b.n for b in self.blocks)

    @property
    def labels(self) -> tuple[str, ...]:
        return tuple(lab for b in self.blocks for lab in b.labels)

    @property
    def breakpoints(self) -> tuple[float, ...]:
        return tuple(v for b in self.blocks for v in b.breakpoints)

    def basis(self, X: Array) -> Array:
        X = np.atleast_1d(np.asarray(X, dtype=float))
        return np.concatenate([b.evaluate(X) for b in self.blocks], axis=2)

    def xi(self, X: Array, q: Array) -> Array:
        return self.basis(X) @ q + self.xi_star

    def jac(self, X: Array, q: Array) -> Array:
        return self.basis(X)

    def second(self, X: Array, q: Array, qdot: Array) -> Array:
        return np.zeros((np.size(X), 6))

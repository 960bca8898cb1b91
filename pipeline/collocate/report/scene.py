"""What a robot looks like at q, for Fig. 8 and the animations: its body, tendons, base frame and tip.

A soft rod (``extras["rod"]``) is drawn as a tube around its backbone whose radius follows the taper of its
segments, with each tendon's path p(X) + R(X) d(X) on it (d the routing offset in the cross-section, the
same functions the model integrates); a rigid system with ``kinematics:`` as its chain of links with the
joints marked. Both get the base frame (x, y, z arrows at the origin) and the tip. :func:`body_at` only
computes arrays; :func:`draw_body` draws them on a 3-D axis, the depth cue being the tube's shading (lighter
where the surface faces away from the viewer) and thinner, lighter intermediate frames.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Sequence

import numpy as np

from collocate.core.system import System
from collocate.report.style import line_style

Array = np.ndarray


@dataclass(frozen=True)
class Body:
    """The drawable state of a robot at one q (positions in m, base frame).

    Attributes
    ----------
    backbone : (k, 3) array
        Centre line (soft) or chain of joints (rigid).
    frames : (k, 3, 3) array or None
        Rotation of the cross-section at each backbone point (columns: local x, y, z); None for rigid chains.
    radius : (k,) array or None
        Tube radius at each backbone point; None for rigid chains.
    tendons : tuple of (k_j, 3) arrays
        Each actuator's path on the body, in the order of the inputs (empty for rigid systems).
    tip : (3,) array or None
        End-effector position from ``tip_pose``.
    """

    backbone: Array
    frames: Array | None
    radius: Array | None
    tendons: tuple[Array, ...]
    tip: Array | None


def has_body(system: System) -> bool:
    """Whether the system can be drawn (a soft rod, or a backbone from ``kinematics:``)."""
    return "backbone" in (system.extras or {})


def _rod_radius(rod: Any, X: Array) -> Array:
    """R(X) of the rod's segments (linear taper per segment), (k,)."""
    R = np.empty_like(X)
    for seg in rod.segments:
        sel = (X >= seg.start - 1e-12) & (X <= seg.start + seg.length + 1e-12)
        R[sel] = seg.radius(X[sel])
    return R


def body_at(system: System, q: Array, points: int = 40) -> Body:
    """The :class:`Body` of ``system`` at ``q`` (``points`` abscissae along a soft rod)."""
    q = np.asarray(q, dtype=float)
    extras = system.extras or {}
    tip = None if system.tip_pose is None else np.asarray(system.tip_pose(q), dtype=float)[:3, 3]
    rod_fn = extras.get("rod")
    if rod_fn is None:
        return Body(np.asarray(extras["backbone"](q), dtype=float), None, None, (), tip)
    rod = rod_fn()
    X = np.linspace(0.0, rod.L, points)
    spans = [np.linspace(act.span[0], act.span[1], max(8, points // 2)) for act in rod.actuators]
    # one pose evaluation for the backbone and every tendon's span: the rod's kinematics at q once, not per curve
    g = rod.poses(q, np.concatenate([X, *spans]))
    ends = np.cumsum([X.size] + [Xs.size for Xs in spans])
    tendons = []
    for act, Xs, ga in zip(rod.actuators, spans, np.split(g, ends[:-1])[1:]):
        d = np.asarray(act.d(Xs), dtype=float)  # offset in the cross-section, local frame (m)
        tendons.append(ga[:, :3, 3] + np.einsum("kab,kb->ka", ga[:, :3, :3], d))
    g = g[:X.size]
    return Body(g[:, :3, 3], g[:, :3, :3], _rod_radius(rod, X), tuple(tendons), tip)


def tube_mesh(body: Body, around: int = 14) -> tuple[Array, Array, Array]:
    """Surface (X, Y, Z), each (k, around), of the tube of radius R(X) in the cross-sections' y–z planes."""
    assert body.frames is not None and body.radius is not None
    phi = np.linspace(0.0, 2.0 * np.pi, around)
    ring = np.stack([np.zeros_like(phi), np.cos(phi), np.sin(phi)])  # (3, around), local frame
    P = body.backbone[:, :, None] + body.radius[:, None, None] * np.einsum("kab,bj->kaj", body.frames, ring)
    return P[:, 0], P[:, 1], P[:, 2]


def draw_base_frame(ax: Any, size: float) -> None:
    """x (red-ish), y (green-ish), z (blue) arrows of length ``size`` at the origin, labelled."""
    for axis, (vec, color) in enumerate(zip(np.eye(3), ("#CC6677", "#117733", "#332288"))):
        ax.plot([0, vec[0] * size], [0, vec[1] * size], [0, vec[2] * size], color=color, lw=1.2)
        ax.text(*(vec * size * 1.15), "xyz"[axis], color=color, fontsize=8)


def draw_body(ax: Any, body: Body, color: str, highlight: bool = True, tendons: bool = True) -> None:
    """Draw ``body`` on a 3-D axis: tube (soft) or links and joints (rigid), tendons in the actuators' colours.

    ``highlight`` False draws a thin, light outline only (the intermediate frames of Fig. 8).
    """
    B = body.backbone
    if not highlight:
        ax.plot(B[:, 0], B[:, 1], B[:, 2], color=color, lw=0.6, alpha=0.45)
        return
    if body.radius is None:
        ax.plot(B[:, 0], B[:, 1], B[:, 2], color=color, lw=2.5, solid_capstyle="round")
        ax.scatter(B[:, 0], B[:, 1], B[:, 2], color="white", edgecolors=color, s=14, depthshade=False, zorder=3)
        return
    X, Y, Z = tube_mesh(body)
    ax.plot_surface(X, Y, Z, color=color, alpha=0.35, linewidth=0, shade=True, antialiased=False)
    ax.plot(B[:, 0], B[:, 1], B[:, 2], color=color, lw=0.8)
    if tendons:
        for j, path in enumerate(body.tendons):
            c, ls = line_style(j)
            ax.plot(path[:, 0], path[:, 1], path[:, 2], color=c, ls=ls, lw=0.9)


def scene_limits(bodies: Sequence[Body], extra: Sequence[Array] = ()) -> tuple[Array, float]:
    """Centre (3,) and half width of a cube holding every body (with its tube) and the ``extra`` points."""
    pts = [b.backbone for b in bodies] + [np.atleast_2d(p) for p in extra if p is not None]
    pts.append(np.zeros((1, 3)))  # the base frame
    P = np.vstack(pts)
    margin = max((float(np.max(b.radius)) for b in bodies if b.radius is not None), default=0.0)
    lo, hi = P.min(axis=0) - margin, P.max(axis=0) + margin
    return 0.5 * (lo + hi), 0.5 * float(np.max(hi - lo)) * 1.05 + 1e-9


def set_cube(ax: Any, centre: Array, half: float, planar: bool = False) -> None:
    """Equal-aspect cube of half width ``half`` around ``centre``; ``planar``: seen from +z (a chain in x–y)."""
    if planar:
        ax.view_init(elev=90, azim=-90)
    ax.set_xlim(centre[0] - half, centre[0] + half)
    ax.set_ylim(centre[1] - half, centre[1] + half)
    ax.set_zlim(centre[2] - half, centre[2] + half)
    ax.set_box_aspect((1, 1, 1))


def is_planar(bodies: Sequence[Body]) -> bool:
    """Whether every body lies in the plane z = 0 (a planar rigid chain: drawn from above)."""
    return all(b.radius is None and np.allclose(b.backbone[:, 2], 0.0) for b in bodies)

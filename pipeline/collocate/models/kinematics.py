"""Forward kinematics of analytic systems declared in their config (key ``kinematics:``).

A rigid system has no rod to draw, so its file names the points of its links as expressions of q (m)::

    kinematics:
      points:                      # in drawing order, base → tip; [x, y] (planar, z = 0) or [x, y, z]
        base: [0, 0]
        elbow: ["l1*cos(q1)", "l1*sin(q1)"]
        tip: ["l1*cos(q1) + l2*cos(q1 + q2)", "l1*sin(q1) + l2*sin(q1 + q2)"]
      chain: [base, elbow, tip]    # optional: the polyline drawn (default: every point, in order)
      tip: tip                     # optional: the end effector (default: the last point of the chain)

Each coordinate goes through the factory's whitelist parser (:mod:`collocate.core.expressions`), with the
coordinates and parameters as names. :func:`compile_kinematics` turns the spec into the two callables of
the :class:`collocate.core.system.System` contract that the soft models fill from their rod:
``extras["backbone"]`` (q -> (k, 3) chain points) and ``tip_pose`` (q -> (4, 4)), so Fig. 8, the tip
errors and the animations treat rigid and soft robots alike.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import Any, Callable, Mapping

import numpy as np

from collocate.core.deferred import deferred
from collocate.core.expressions import name_problem
from collocate.core.system import ModelError, SymbolicModel, System
from collocate.models.lagrangian import lambdify_q

sp = deferred("sympy")  # imported on first use: a soft (GVS) model never needs it (start-up)

Array = np.ndarray

#: Keys of a ``kinematics:`` section.
KINEMATICS_KEYS: frozenset[str] = frozenset({"points", "chain", "tip"})


@dataclass(frozen=True)
class KinematicsSpec:
    """Parsed ``kinematics:`` section.

    Attributes
    ----------
    names : tuple of str
        Point names, in declaration order.
    positions : sympy.Matrix (k, 3)
        Row i: the position (m) of point ``names[i]`` in the base frame, in q and the parameters.
    chain : tuple of int
        Indices of the points drawn as the backbone polyline, base to tip.
    tip : int
        Index of the end-effector point.
    """

    names: tuple[str, ...]
    positions: sp.Matrix
    chain: tuple[int, ...]
    tip: int


#: Parses one expression of q and the parameters: (text, where) -> sympy.Expr, raising ModelError (the model
#: factory's own, which also refuses infinite, complex or overflowing constants).
Parse = Callable[[Any, str], "sp.Expr"]


def _point(value: Any, parse: Parse, where: str) -> list[sp.Expr]:
    """[x, y] or [x, y, z] expressions → three sympy expressions (z = 0 for a planar point)."""
    if isinstance(value, str) or not isinstance(value, (list, tuple)) or len(value) not in (2, 3):
        raise ModelError(f"{where}: a point is [x, y] or [x, y, z] (expressions of q, m), got {value!r}")
    out = [parse(text, f"{where}.{axis}") for axis, text in zip("xyz", value)]
    return out + [sp.Integer(0)] * (3 - len(out))


def _index(name: Any, known: tuple[str, ...], where: str) -> int:
    if not isinstance(name, str) or name not in known:
        raise ModelError(f"{where}: {name!r} is not a declared point (points: {list(known)})")
    return known.index(name)


def parse_kinematics(spec: Any, parse: Parse, where: str) -> KinematicsSpec:
    """The ``kinematics:`` section of a system file → :class:`KinematicsSpec`.

    Parameters
    ----------
    spec : mapping
        ``{points: {name: [x, y(, z)]}, chain: [names], tip: name}`` (``chain`` and ``tip`` optional).
    parse : callable (text, where) -> sympy.Expr
        The factory's whitelist parser over the coordinates and parameters (no velocities).
    where : str
        File, for error messages (``: kinematics`` is appended).

    Raises
    ------
    ModelError
        Unknown keys, no points, a bad point name or expression, a chain or tip naming an undeclared point.
    """
    where = f"{where}: kinematics"
    if not isinstance(spec, Mapping):
        raise ModelError(f"{where}: must be a mapping with keys {sorted(KINEMATICS_KEYS)}")
    unknown = sorted(str(k) for k in spec if k not in KINEMATICS_KEYS)
    if unknown:
        raise ModelError(f"{where}: unknown key(s) {unknown}; allowed: {', '.join(sorted(KINEMATICS_KEYS))}")
    points = spec.get("points")
    if not isinstance(points, Mapping) or not points:
        raise ModelError(f"{where}.points: must map point names to [x, y] or [x, y, z]")
    for ident in points:
        problem = name_problem(ident)
        if problem is not None:
            raise ModelError(f"{where}.points: point name {problem}")
    point_names = tuple(str(k) for k in points)
    rows = [_point(points[p], parse, f"{where}.points.{p}") for p in point_names]
    chain_spec = spec.get("chain")
    if chain_spec is None:
        chain = tuple(range(len(point_names)))
    elif isinstance(chain_spec, (list, tuple)) and chain_spec:
        chain = tuple(_index(p, point_names, f"{where}.chain") for p in chain_spec)
    else:
        raise ModelError(f"{where}.chain: must be a non-empty list of point names")
    tip = chain[-1] if spec.get("tip") is None else _index(spec["tip"], point_names, f"{where}.tip")
    return KinematicsSpec(names=point_names, positions=sp.Matrix(rows), chain=chain, tip=tip)


def frame_from_direction(p: Array, direction: Array) -> Array:
    """Homogeneous pose (4, 4) at ``p`` whose x axis is along ``direction`` (z as close to world z as it can be).

    Used for a rigid end effector, whose orientation the point list does not give: x along the last link
    (the rod's convention, x along the body), z the world's z projected off x (the plane's normal for a
    planar chain), y = z × x. A zero direction gives the identity rotation.
    """
    T = np.eye(4)
    T[:3, 3] = p
    norm = float(np.linalg.norm(direction))
    if norm == 0.0 or not np.isfinite(norm):
        return T
    x = direction / norm
    up = np.array([0.0, 0.0, 1.0]) if abs(x[2]) < 0.9 else np.array([0.0, 1.0, 0.0])
    z = up - (up @ x) * x
    z /= np.linalg.norm(z)
    T[:3, 0], T[:3, 1], T[:3, 2] = x, np.cross(z, x), z
    return T


class _Backbone:
    """q -> (k, 3): the chain's points (m)."""

    def __init__(self, positions: Callable[[Array], Array], chain: tuple[int, ...]) -> None:
        self._positions, self._chain = positions, list(chain)

    def __call__(self, q: Array) -> Array:
        return self._positions(q)[self._chain]


class _TipPose:
    """q -> (4, 4): the tip point, x along the chain's last segment into the tip."""

    def __init__(self, positions: Callable[[Array], Array], chain: tuple[int, ...], tip: int) -> None:
        self._positions, self._tip = positions, tip
        before = [i for i in chain if i != tip]
        self._prev = before[-1] if before else None

    def __call__(self, q: Array) -> Array:
        P = self._positions(q)
        direction = np.zeros(3) if self._prev is None else P[self._tip] - P[self._prev]
        return frame_from_direction(P[self._tip], direction)


def compile_kinematics(spec: KinematicsSpec, model: SymbolicModel, reference: Array,
                       where: str) -> tuple[dict[str, Callable[..., Any]], Callable[[Array], Array]]:
    """Numeric ``extras`` (``backbone``, ``kinematic_points``) and ``tip_pose`` of a parsed spec.

    Returns
    -------
    extras : dict
        ``"backbone"``: q -> (len(chain), 3), the polyline drawn; ``"kinematic_points"``: q -> (k, 3), every
        declared point in declaration order (m).
    tip_pose : callable q -> (4, 4)
        Pose of the tip point (see :class:`_TipPose`).

    Raises
    ------
    ModelError
        A point that is not finite at the reference q* (e.g. a division by zero there).
    """
    positions = lambdify_q(spec.positions, model, (len(spec.names), 3))
    with np.errstate(all="ignore"):
        at_ref = positions(reference)
    if not np.all(np.isfinite(at_ref)):
        bad = [spec.names[i] for i in np.nonzero(~np.isfinite(at_ref).all(axis=1))[0]]
        raise ModelError(f"{where}: kinematics: point(s) {bad} not finite at the reference q* = {reference.tolist()}")
    return ({"backbone": _Backbone(positions, spec.chain), "kinematic_points": positions},
            _TipPose(positions, spec.chain, spec.tip))


def with_kinematics(system: System, spec: Any, parse: Parse, where: str) -> System:
    """``system`` with the backbone, points and tip pose of its ``kinematics:`` section (unchanged if None).

    Parameters
    ----------
    system : System
        An analytic system (``system.symbolic`` holds the parameter values the expressions use).
    spec : mapping or None
        The ``kinematics:`` section (see the module docstring).
    parse : callable (text, where) -> sympy.Expr
        The factory's whitelist parser over the coordinates and parameters.
    where : str
        File, for error messages.
    """
    if spec is None:
        return system
    if system.symbolic is None:
        raise ModelError(f"{where}: kinematics: needs an analytic model (closed forms of q)")
    extras, tip_pose = compile_kinematics(parse_kinematics(spec, parse, where), system.symbolic, system.reference, where)
    return replace(system, extras={**system.extras, **extras}, tip_pose=tip_pose)

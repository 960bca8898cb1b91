"""Python-defined analytic systems, for what YAML cannot express conveniently.

* ``cartesian_forces`` — Example 1: a planar three-link arm under m constant-direction forces applied at
  points of its links, A_i(q) = J_{p_i}ᵀ(q) d_i, with the arm's full rigid-body dynamics.
* ``pcc`` — Example 5: a piecewise-constant-curvature (PCC) continuum robot of ``bodies`` bodies driven by
  three tendons, A(q) of eq. (15) generalized body by body. Only A(q): the mass matrix and potential of
  the soft robot are left to the soft-robot engine (``dynamics`` is None).

Both are registered factories: a file of ``conf/system/`` selects them with ``factory: <name>``.
"""

from __future__ import annotations

from typing import Any, Mapping, Sequence

import numpy as np

from collocate.core.deferred import deferred
from collocate.core.expressions import ExpressionError, parse_expression, symbol
from collocate.models.lagrangian import check_mass_matrix, mass_matrix_from_kinetic_energy, system_from_model
from collocate.core.system import ModelError, SymbolicModel, System
from collocate.models.kinematics import with_kinematics
from collocate.models.registry import NOT_MODEL_KEYS, SystemOutline, register, register_outline
from collocate.models.yaml_system import check_actuation_at_reference, config_origin, model_expression, parse_bounds
from collocate.core.settings import to_plain

sp = deferred("sympy")  # imported on first use: a soft (GVS) model never needs it (start-up)


def _exact(text: Any, where: str) -> sp.Expr:
    """Exact sympy number of a config value (``"pi/2"`` stays π/2, so cos(π/2) = 0 exactly)."""
    try:
        value = parse_expression(text, {}, where)
    except ExpressionError as exc:
        raise ModelError(str(exc)) from None
    if value.free_symbols or not value.is_real:
        raise ModelError(f"{where}: expected a real number, got {text!r}")
    return value


def _check_keys(cfg: Mapping[str, Any], allowed: set[str], where: str) -> None:
    unknown = sorted(k for k in cfg if k not in allowed and not str(k).startswith("_"))
    if unknown:
        raise ModelError(f"{where}: unknown key(s) {unknown}; allowed: {', '.join(sorted(set(allowed) | NOT_MODEL_KEYS))}")


def _parameters(
    cfg: Mapping[str, Any], defaults: Mapping[str, float], where: str
) -> tuple[dict[str, sp.Symbol], dict[sp.Symbol, float]]:
    """Symbols and values of a builtin model's parameters (config values override ``defaults``)."""
    given = dict(cfg.get("parameters") or {})
    unknown = sorted(set(given) - set(defaults))
    if unknown:
        raise ModelError(f"{where}: unknown parameter(s) {unknown}; this model has {sorted(defaults)}")
    symbols = {p: symbol(p) for p in defaults}
    values = {}
    for p, default in defaults.items():
        value = float(_exact(given.get(p, default), f"{where}: parameters.{p}"))
        if not np.isfinite(value):
            raise ModelError(f"{where}: parameters.{p} must be finite")
        values[symbols[p]] = value
    return symbols, values


# --------------------------------------------------------------------------------------------------
# Example 1: Cartesian forces on a planar three-link arm
# --------------------------------------------------------------------------------------------------

#: Default parameters of ``cartesian_forces`` (SI): link lengths l_i (m), link masses m_i (kg) of uniform
#: rods (centre of mass at mid-link, inertia m_i l_i²/12 about it) and gravity g (m/s²) along −y of the
#: vertical plane of motion.
CARTESIAN_DEFAULTS: Mapping[str, float] = {
    "l1": 0.5, "l2": 0.4, "l3": 0.3, "m1": 2.0, "m2": 1.5, "m3": 1.0, "g": 9.81,
}
#: Default forces: f_1 horizontal at the tip of link 2, f_2 vertical at the tip of link 3 (the end effector).
CARTESIAN_FORCES: tuple[Mapping[str, Any], ...] = (
    {"link": 2, "at": 1.0, "direction": 0.0},
    {"link": 3, "at": 1.0, "direction": "pi/2"},
)


def planar_chain_points(
    q: Sequence[sp.Symbol], lengths: Sequence[sp.Expr]
) -> tuple[list[sp.Expr], list[sp.Matrix]]:
    """Absolute link angles φ_k = q_1 + … + q_k and joint positions of a planar serial chain.

    Returns
    -------
    phi : list of n sympy.Expr
        Absolute angle of link k (rad), counterclockwise from the x axis.
    joints : list of n + 1 sympy.Matrix (2, 1)
        Position (m) of the proximal joint of each link, then of the tip; the base is at the origin.
    """
    phi, joints = [], [sp.zeros(2, 1)]
    angle = sp.Integer(0)
    for qk, lk in zip(q, lengths):
        angle = angle + qk
        phi.append(angle)
        joints.append(joints[-1] + lk * sp.Matrix([sp.cos(angle), sp.sin(angle)]))
    return phi, joints


def _rod_energies(
    q: Sequence[sp.Symbol],
    qdot: Sequence[sp.Symbol],
    lengths: Sequence[sp.Expr],
    masses: Sequence[sp.Expr],
    g: sp.Expr,
    joints: Sequence[sp.Matrix],
) -> tuple[sp.Expr, sp.Expr]:
    """Kinetic and potential energy T, U (J) of three uniform rods, centres of mass at mid-link.

    The centre of link k moves with v_k = Σ_i a_i φ̇_i (−sin φ_i, cos φ_i), a_i = l_i (i < k) or l_k/2
    (i = k), so |v_k|² = Σ_ij a_i a_j cos(φ_i − φ_j) φ̇_i φ̇_j: written this way M comes out compact (no
    sin² + cos² left for a slow trigsimp). Each rod adds (m_k l_k²/12) φ̇_k²/2 about its centre and
    m_k g y_ck to U (gravity along −y).
    """
    phidot = [sum(qdot[: i + 1]) for i in range(3)]
    T = sp.Integer(0)
    U = sp.Integer(0)
    for k in range(3):
        arm = [lengths[i] for i in range(k)] + [lengths[k] / 2]
        v2 = sum(
            arm[i] * arm[j] * sp.cos(sum(q[min(i, j) + 1 : max(i, j) + 1])) * phidot[i] * phidot[j]
            for i in range(k + 1)
            for j in range(k + 1)
        )
        T += masses[k] * v2 / 2 + masses[k] * lengths[k] ** 2 / 24 * phidot[k] ** 2
        U += masses[k] * g * (joints[k][1] + joints[k + 1][1]) / 2
    return T, U


def _cartesian_force(
    force: Any,
    q: Sequence[sp.Symbol],
    phi: Sequence[sp.Expr],
    joints: Sequence[sp.Matrix],
    lengths: Sequence[sp.Expr],
    fw: str,
) -> tuple[sp.Matrix, sp.Expr]:
    """Column A_i = J_{p_i}ᵀ d_i (n, 1) and coordinate g_i = d_iᵀ p_i of one force ``{link, at, direction}``.

    Raises
    ------
    ModelError
        Not such a mapping, link not 1–3, ``at`` outside [0, 1], or a value that is not a real number;
        ``fw`` (file: forces[i]) names the force.
    """
    if not isinstance(force, Mapping) or set(force) - {"link", "at", "direction"}:
        raise ModelError(f"{fw}: expected a mapping with keys link, at, direction")
    link = force.get("link")
    if not isinstance(link, int) or isinstance(link, bool) or not 1 <= link <= 3:
        raise ModelError(f"{fw}.link must be 1, 2 or 3, got {link!r}")
    at = _exact(force.get("at", 1), f"{fw}.at")
    if not 0 <= at <= 1:
        raise ModelError(f"{fw}.at must lie in [0, 1] (fraction of the link length), got {at}")
    alpha = _exact(force.get("direction", 0), f"{fw}.direction")
    d = sp.Matrix([sp.cos(alpha), sp.sin(alpha)])
    point = joints[link - 1] + at * lengths[link - 1] * sp.Matrix([sp.cos(phi[link - 1]), sp.sin(phi[link - 1])])
    return point.jacobian(q).T * d, (d.T * point)[0, 0]


_CARTESIAN_KEYS = {"name", "description", "source", "factory", "parameters", "forces", "domain", "reference",
                   "kinematics"}


def _forces(cfg: Mapping[str, Any], where: str) -> list[Any]:
    """The ``forces`` of ``cartesian_forces`` (default :data:`CARTESIAN_FORCES`): a non-empty list."""
    forces = cfg.get("forces")
    forces = list(CARTESIAN_FORCES) if forces is None else forces
    if not isinstance(forces, (list, tuple)) or not forces:
        raise ModelError(f"{where}: forces must be a non-empty list of {{link, at, direction}} (m = 0 is not a system)")
    return list(forces)


def _cartesian_description(cfg: Mapping[str, Any], forces: int) -> str:
    return str(cfg.get("description") or f"planar 3-link arm, {forces} constant-direction Cartesian forces (Example 1)")


@register_outline("cartesian_forces")
def cartesian_forces_outline(system_cfg: Mapping[str, Any],
                             actuation_cfg: Mapping[str, Any] | None = None) -> SystemOutline:
    """n, m and description of Example 1: three joints, one input per force."""
    cfg = to_plain(system_cfg)
    where = config_origin(cfg)
    _check_keys(cfg, _CARTESIAN_KEYS, where)
    forces = len(_forces(cfg, where))
    return SystemOutline(3, forces, _cartesian_description(cfg, forces))


@register("cartesian_forces")
def cartesian_forces(system_cfg: Mapping[str, Any], actuation_cfg: Mapping[str, Any] | None = None) -> System:
    """Example 1: planar three-link arm (n = 3) under m constant-direction Cartesian forces.

    Force i has a fixed unit direction d_i = (cos α_i, sin α_i) in the world frame and magnitude u_i; it
    acts at the point p_i(q) a fraction ``at`` along link ``link``. Its generalized force is
    A_i(q) u_i = J_{p_i}ᵀ(q) d_i u_i, and g_i(q) = d_iᵀ p_i(q) (Example 1) is stored as the known
    actuation coordinate (the check stage verifies J_g = Aᵀ). Dynamics: uniform rods of mass m_k and length
    l_k, T = Σ ½ m_k |v_ck|² + ½ (m_k l_k²/12) φ̇_k², U = Σ m_k g y_ck, no dissipation.

    Config keys read: ``name``, ``description``, ``source``, ``parameters`` (subset of
    :data:`CARTESIAN_DEFAULTS`), ``forces`` (list of ``{link: 1..3, at: 0..1, direction: angle (rad)}``,
    default :data:`CARTESIAN_FORCES`), ``domain`` and ``reference`` (``{q1: [lo, hi], ...}``,
    ``{q1: value, ...}``), ``kinematics`` (points of the links, :mod:`collocate.models.kinematics`).
    """
    cfg = to_plain(system_cfg)
    where = config_origin(cfg)
    _check_keys(cfg, _CARTESIAN_KEYS, where)
    coordinates = ("q1", "q2", "q3")
    q = tuple(symbol(c) for c in coordinates)
    qdot = tuple(symbol(f"{c}_dot") for c in coordinates)
    p, values = _parameters(cfg, CARTESIAN_DEFAULTS, where)
    lengths = [p["l1"], p["l2"], p["l3"]]
    masses = [p["m1"], p["m2"], p["m3"]]
    phi, joints = planar_chain_points(q, lengths)
    T, U = _rod_energies(q, qdot, lengths, masses, p["g"], joints)
    M = mass_matrix_from_kinetic_energy(T, qdot, f"{where}: kinetic energy").applyfunc(sp.expand)
    forces = _forces(cfg, where)
    columns, y = zip(*(_cartesian_force(force, q, phi, joints, lengths, f"{where}: forces[{i}]")
                       for i, force in enumerate(forces)))
    A = sp.Matrix.hstack(*columns)

    domain, reference = parse_bounds(cfg.get("domain"), cfg.get("reference"), coordinates, where)
    model = SymbolicModel(q=q, qdot=qdot, parameters=values, A=A, M=M, U=U, F=None)
    system = system_from_model(
        model,
        name=str(cfg.get("name") or "cartesian_forces"),
        description=_cartesian_description(cfg, len(forces)),
        coordinates=coordinates,
        domain=domain,
        reference=reference,
        actuation_coordinates=sp.Matrix(list(y)),
        extras={"points": _points(q, joints, values)},
        where=where,
    )
    names = {**dict(zip(coordinates, q)), **p}
    system = with_kinematics(system, cfg.get("kinematics"), lambda text, at: model_expression(text, names, at), where)
    check_actuation_at_reference(system, where)
    check_mass_matrix(system, where)
    return system


def _points(q: Sequence[sp.Symbol], joints: Sequence[sp.Matrix], values: Mapping[sp.Symbol, float]):
    """q -> (4, 2) positions of base, joints and tip (for plotting)."""
    stacked = sp.Matrix.vstack(*[j.T for j in joints]).xreplace({k: sp.Float(v) for k, v in values.items()})
    fn = sp.lambdify(tuple(q), stacked, modules="numpy", cse=True)
    count = len(joints)
    return lambda qv: np.asarray(fn(*np.asarray(qv, dtype=float)), dtype=float).reshape(count, 2)


# --------------------------------------------------------------------------------------------------
# Example 5: PCC soft robot with three tendons
# --------------------------------------------------------------------------------------------------

#: Default parameters of ``pcc``: tendon distance d (m) from the backbone.
PCC_DEFAULTS: Mapping[str, float] = {"d": 0.01}
#: Coordinate kinds of one PCC body: curvature κ (1/m as printed in eq. (15)), bending direction φ (rad),
#: elongation δL (m).
PCC_KINDS: tuple[str, ...] = ("kappa", "phi", "delta_L")
#: Default reference of every body (bent, so eq. (15) has rank 3 there).
PCC_REFERENCE: Mapping[str, float] = {"kappa": 2.0, "phi": 0.5, "delta_L": 0.0}


def pcc_tendon_lengths(q: Sequence[sp.Symbol], bodies: int, d: sp.Expr) -> list[list[sp.Expr]]:
    """Length change of tendon j in body i, ℓ_ij = δL_i − d κ_i cos(φ_i − σ_j), σ_j = 2π(j−1)/3.

    This is the function whose gradient is column j of eq. (15) restricted to body i: ∂ℓ_ij/∂κ_i =
    −d cos(φ_i − σ_j), ∂ℓ_ij/∂φ_i = d κ_i sin(φ_i − σ_j), ∂ℓ_ij/∂δL_i = 1 (eq. (15) for i = 1, 2 with
    σ = 0, 2π/3, 4π/3; e.g. −d cos(φ − 2π/3) = d(½ cos φ − (√3/2) sin φ)).

    Returns
    -------
    list of ``bodies`` lists of 3 sympy.Expr
    """
    out = []
    for i in range(bodies):
        kappa, phi, dL = q[3 * i : 3 * i + 3]
        out.append([dL - d * kappa * sp.cos(phi - 2 * sp.pi * j / 3) for j in range(3)])
    return out


def pcc_actuation_matrix(q: Sequence[sp.Symbol], bodies: int, d: sp.Expr) -> sp.Matrix:
    """A(q) of eq. (15), written entry by entry as printed and repeated body by body: (3·bodies, 3)."""
    half, root = sp.Rational(1, 2), sp.sqrt(3) / 2
    rows = []
    for i in range(bodies):
        kappa, phi, _ = q[3 * i : 3 * i + 3]
        c, s = sp.cos(phi), sp.sin(phi)
        rows += [
            [-d * c, d * (half * c - root * s), d * (half * c + root * s)],
            [d * kappa * s, -d * kappa * (half * s + root * c), -d * kappa * (half * s - root * c)],
            [1, 1, 1],
        ]
    return sp.Matrix(rows)


def _per_body(value: Any, bodies: int, where: str) -> list[Any]:
    if isinstance(value, (list, tuple)):
        if len(value) != bodies:
            raise ModelError(f"{where}: has {len(value)} entries, expected one per body ({bodies}) or a single value")
        return list(value)
    return [value] * bodies


_PCC_KEYS = {"name", "description", "source", "factory", "parameters", "bodies", "domain", "reference"}


def _bodies(cfg: Mapping[str, Any], where: str) -> int:
    """``bodies`` of the PCC robot (int ≥ 1, default 2)."""
    bodies = cfg.get("bodies", 2)
    if not isinstance(bodies, int) or isinstance(bodies, bool) or bodies < 1:
        raise ModelError(f"{where}: bodies must be a positive integer, got {bodies!r}")
    return bodies


def _pcc_description(cfg: Mapping[str, Any], bodies: int) -> str:
    return str(cfg.get("description") or f"PCC soft robot, {bodies} bodies, 3 tendons, A(q) of eq. (15) only (Example 5)")


@register_outline("pcc")
def pcc_outline(system_cfg: Mapping[str, Any], actuation_cfg: Mapping[str, Any] | None = None) -> SystemOutline:
    """n, m and description of Example 5: three coordinates per body (κ, φ, δL), three tendons."""
    cfg = to_plain(system_cfg)
    where = config_origin(cfg)
    _check_keys(cfg, _PCC_KEYS, where)
    bodies = _bodies(cfg, where)
    return SystemOutline(len(PCC_KINDS) * bodies, 3, _pcc_description(cfg, bodies))


@register("pcc")
def pcc(system_cfg: Mapping[str, Any], actuation_cfg: Mapping[str, Any] | None = None) -> System:
    """Example 5: PCC continuum robot with three tendons, A(q) of eq. (15) body by body (A only).

    q = (κ_1, φ_1, δL_1, …, κ_B, φ_B, δL_B), n = 3B, m = 3. The model gives only A(q) (``dynamics``,
    ``potential`` and ``damping_matrix`` are None: the soft-robot engine provides M and U). Known by
    construction and stored for the check to verify: the tendon length changes
    y_j = Σ_i ℓ_ij (:func:`pcc_tendon_lengths`), and θ_u = (ℓ_1j, …, ℓ_{B−1, j})_j, the tendon length
    changes in the first B − 1 bodies (Ex. 5's choice for B = 2). eq. (15) loses rank only when all
    κ_i = 0 and the φ_i are equal modulo π (stretched arm): the default domain contains such points and the
    check reports them.

    Config keys read: ``name``, ``description``, ``source``, ``bodies`` (int ≥ 1, default 2),
    ``parameters`` ({d}), ``domain`` ({kappa|phi|delta_L: [lo, hi]}, the same for every body) and
    ``reference`` ({kappa|phi|delta_L: value or list of one value per body}; default
    :data:`PCC_REFERENCE`).
    """
    cfg = to_plain(system_cfg)
    where = config_origin(cfg)
    _check_keys(cfg, _PCC_KEYS, where)
    bodies = _bodies(cfg, where)
    coordinates = tuple(f"{kind}_{i + 1}" for i in range(bodies) for kind in PCC_KINDS)
    q = tuple(symbol(c) for c in coordinates)
    qdot = tuple(symbol(f"{c}_dot") for c in coordinates)
    p, values = _parameters(cfg, PCC_DEFAULTS, where)
    d = p["d"]
    if values[d] <= 0:
        raise ModelError(f"{where}: parameters.d (tendon distance from the backbone) must be positive")

    raw_domain = cfg.get("domain")
    if not isinstance(raw_domain, Mapping) or set(raw_domain) != set(PCC_KINDS):
        raise ModelError(f"{where}: domain must give [lower, upper] for each of {list(PCC_KINDS)} (shared by all bodies)")
    domain = {f"{kind}_{i + 1}": raw_domain[kind] for i in range(bodies) for kind in PCC_KINDS}
    # Without a reference, a bent configuration (the domain's centre is the stretched, rank-deficient one).
    raw_ref = cfg.get("reference")
    raw_ref = PCC_REFERENCE if raw_ref is None else raw_ref
    if not isinstance(raw_ref, Mapping) or set(raw_ref) != set(PCC_KINDS):
        raise ModelError(f"{where}: reference must give a value (or one per body) for each of {list(PCC_KINDS)}")
    per_kind = {kind: _per_body(raw_ref[kind], bodies, f"{where}: reference.{kind}") for kind in PCC_KINDS}
    reference = {f"{kind}_{i + 1}": per_kind[kind][i] for i in range(bodies) for kind in PCC_KINDS}
    domain_arr, reference_arr = parse_bounds(domain, reference, coordinates, where)

    A = pcc_actuation_matrix(q, bodies, d)
    ell = pcc_tendon_lengths(q, bodies, d)
    y = sp.Matrix([sum(ell[i][j] for i in range(bodies)) for j in range(3)])
    theta_u = sp.Matrix([ell[i][j] for i in range(bodies - 1) for j in range(3)]) if bodies > 1 else None
    model = SymbolicModel(q=q, qdot=qdot, parameters=values, A=A)
    system = system_from_model(
        model,
        name=str(cfg.get("name") or "pcc"),
        description=_pcc_description(cfg, bodies),
        coordinates=coordinates,
        domain=domain_arr,
        reference=reference_arr,
        actuation_coordinates=y,
        theta_u=theta_u,
        where=where,
    )
    check_actuation_at_reference(system, where)
    return system

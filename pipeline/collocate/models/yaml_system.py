"""Analytic systems written in YAML (factory ``yaml``): no Python needed to add a model.

A system file of the hydra group ``system/`` reads, for example::

    name: satellite
    description: planar satellite with normal and tangential thrust (Example 2)
    coordinates: [r, phi]
    parameters: {m: 100.0, mu: 3.986e14}
    kinetic_energy: "m/2*(r_dot**2 + r**2*phi_dot**2)"    # or mass_matrix: [[...], [...]]
    potential_energy: "-mu*m/r"
    dissipation: "0"                                       # Rayleigh function, or damping_matrix
    actuation_matrix: [["1", "0"], ["0", "r"]]            # n rows (coordinates) by m columns (inputs)
    domain: {r: [6.6e6, 5.0e7], phi: [-3.1416, 3.1416]}
    reference: {r: 4.2164e7, phi: 0.0}

Every expression goes through the whitelist parser (:mod:`collocate.core.expressions`); velocities are
``<coordinate>_dot`` and may appear only in ``kinetic_energy`` and ``dissipation``. Optional keys:
``theta_u`` (n − m expressions, the unactuated coordinates of Thm. 2), ``actuation_coordinates``
(m expressions of g(q) when known; the check stage still verifies J_g = Aᵀ), ``description``,
``source`` (the file, for error messages), ``input_bounds`` (m pairs ``[lower, upper]`` of physical input
limits, null for none; default unbounded), ``watch_domain`` (true, the default: ``domain`` is where the model
holds and a simulation that leaves it stops with status ``left_domain``; false: it is only where the checks
sample, e.g. revolute joints that may turn over), ``kinematics`` (named points of the links as expressions of
q, for Fig. 8, the tip errors and the animations; :mod:`collocate.models.kinematics`). Without ``kinetic_energy``/``mass_matrix`` the model has
only A(q) (``dynamics`` is None), which is all check and synthesis need.
"""

from __future__ import annotations

import dataclasses
import re

from typing import Any, Mapping, Sequence

import numpy as np

from collocate.core.deferred import deferred
from collocate.core.expressions import ExpressionError, name_problem, parse_expression, parse_number, symbol
from collocate.models.lagrangian import (
    LagrangianTerms,
    check_mass_matrix,
    derive_terms,
    mass_matrix_from_kinetic_energy,
    system_from_model,
    within_model_budget,
)
from collocate.core.settings import to_plain
from collocate.core.system import ModelError, SymbolicModel, System, parse_input_bounds, parse_periodic
from collocate.models.kinematics import with_kinematics
from collocate.models.registry import NOT_MODEL_KEYS, SystemOutline, register, register_outline

sp = deferred("sympy")  # imported on first use: a soft (GVS) model never needs it (start-up)

#: Keys a YAML system may have (others are rejected, to catch typos such as ``potential``).
YAML_KEYS: frozenset[str] = frozenset(
    {
        "name", "description", "source", "factory", "coordinates", "parameters", "kinetic_energy",
        "mass_matrix", "potential_energy", "dissipation", "damping_matrix", "actuation_matrix", "domain",
        "reference", "theta_u", "actuation_coordinates", "input_bounds", "watch_domain", "periodic", "kinematics",
    }
)


def config_origin(cfg: Mapping[str, Any]) -> str:
    """Label for error messages: the ``source`` file when given, else ``system <name>``."""
    source = cfg.get("source")
    return str(source) if source else f"system {cfg.get('name', '?')!r}"


def _brief(message: str) -> str:
    """A message with long digit runs cut (a 4000-digit literal is not echoed whole)."""
    return re.sub(r"\d{40,}", lambda m: f"{m.group()[:12]}…({len(m.group())} digits)", message)


def finite_real_expression(expr: sp.Expr, where: str) -> sp.Expr:
    """``expr`` unless one of its constants is infinite, undefined, complex or beyond double precision.

    sympy folds ``x1/0`` into zoo·x1, ``sqrt(-1)`` into I and keeps ``2**(pi*10**6)`` exact; numpy
    then fails far from the config (KeyError 'ComplexInfinity', "cannot write ImaginaryUnit",
    OverflowError). Each maximal constant subexpression is evaluated to 15 digits here instead.

    Raises
    ------
    ModelError
        One line naming ``where`` (file: field) and what is wrong.
    """
    if expr.has(sp.zoo, sp.oo, sp.nan) or expr.has(-sp.oo):
        raise ModelError(f"{where}: is infinite or undefined (a division by zero?)")
    stack: list[sp.Basic] = [expr]
    while stack:
        node = stack.pop()
        if node.is_number:
            try:
                value = complex(node.evalf(15))
            except (OverflowError, TypeError, ValueError):
                value = complex(float("inf"))
            if not (np.isfinite(value.real) and np.isfinite(value.imag)):
                raise ModelError(_brief(f"{where}: the constant {_clip(node)} is too large for double precision"))
            if value.imag != 0.0 or node.has(sp.I):
                raise ModelError(f"{where}: the constant {_clip(node)} is not real (square root of a negative number?)")
            continue
        stack.extend(node.args)
    return expr


def _clip(expr: sp.Basic, limit: int = 60) -> str:
    text = _brief(str(expr))
    return text if len(text) <= limit else f"{text[: limit - 10]}…"


def model_expression(text: Any, names: Mapping[str, sp.Symbol], where: str) -> sp.Expr:
    """One expression of a model file through the whitelist parser, its constants finite and real.

    Raises
    ------
    ModelError
        A refused token or a constant :func:`finite_real_expression` refuses; one line naming ``where``.
    """
    try:
        expr = parse_expression(text, names, where)
    except ExpressionError as exc:
        raise ModelError(_brief(str(exc))) from None
    return finite_real_expression(expr, where)


def _number(text: Any, where: str) -> float:
    try:
        value = parse_number(text, where)
    except ExpressionError as exc:
        raise ModelError(_brief(str(exc))) from None
    except OverflowError:
        raise ModelError(f"{where}: the number is too large for double precision") from None
    if not np.isfinite(value):
        raise ModelError(f"{where}: must be a finite number, got {value}")
    return value


def matrix_shape(rows: Any, shape: tuple[int | None, int | None], where: str) -> tuple[int, int]:
    """The (rows, columns) of a matrix given as a list of rows, checked against ``shape`` (``None``: any,
    at least 1) without reading its entries."""
    n_rows, n_cols = shape
    if not isinstance(rows, (list, tuple)) or any(not isinstance(r, (list, tuple)) for r in rows):
        raise ModelError(f"{where}: expected a list of rows (a list of lists of expressions)")
    if n_rows is not None and len(rows) != n_rows:
        raise ModelError(f"{where}: has {len(rows)} rows, expected {n_rows} (one per coordinate)")
    widths = {len(r) for r in rows}
    if len(widths) > 1:
        raise ModelError(f"{where}: ragged rows (lengths {[len(r) for r in rows]}); every row needs the same length")
    width = widths.pop() if widths else 0
    if n_cols is not None and width != n_cols:
        raise ModelError(f"{where}: rows have {width} entries, expected {n_cols}")
    if width == 0:
        raise ModelError(f"{where}: has no columns (m = 0); a system needs at least one input")
    return len(rows), width


def _matrix(rows: Any, shape: tuple[int | None, int | None], names: Mapping[str, sp.Symbol], where: str) -> sp.Matrix:
    """Matrix of expressions from a list of rows; ``None`` in ``shape`` means "any, at least 1"."""
    matrix_shape(rows, shape, where)
    return sp.Matrix(
        [[model_expression(entry, names, f"{where}[{i}][{j}]") for j, entry in enumerate(row)] for i, row in enumerate(rows)]
    )


def _names(coordinates: Sequence[str], parameters: Sequence[str], where: str) -> None:
    """Reject invalid, reserved or colliding names."""
    seen: dict[str, str] = {}
    for kind, items in (("coordinate", coordinates), ("parameter", parameters)):
        for ident in items:
            problem = name_problem(ident)
            if problem is not None:
                raise ModelError(f"{where}: {kind} name {problem}")
            if ident in seen:
                raise ModelError(f"{where}: {kind} name {ident!r} collides with the {seen[ident]} of the same name")
            seen[ident] = kind
    for c in coordinates:
        if f"{c}_dot" in seen:
            raise ModelError(f"{where}: {seen[f'{c}_dot']} name '{c}_dot' collides with the velocity of {c!r}")


def _same_coordinates(mapping: Mapping[str, Any], coordinates: Sequence[str], field: str, where: str) -> None:
    """``mapping`` must name exactly the coordinates (ModelError naming the unknown or missing ones)."""
    unknown = [k for k in mapping if k not in coordinates]
    if unknown:
        raise ModelError(f"{where}: {field} names unknown coordinate(s) {unknown} (coordinates: {list(coordinates)})")
    missing = [c for c in coordinates if c not in mapping]
    if missing:
        raise ModelError(f"{where}: {field} misses coordinate(s) {missing}")


def parse_bounds(
    domain: Any, reference: Any, coordinates: Sequence[str], where: str
) -> tuple[np.ndarray, np.ndarray]:
    """Domain (n, 2) and reference (n,) from ``{coordinate: [lo, hi]}`` and ``{coordinate: value}``.

    Values may be numbers or numeric expressions (``"pi/2"``). A missing ``reference`` defaults to the
    centre of the domain.

    Raises
    ------
    ModelError
        Unknown or missing coordinates, lower ≥ upper, non-finite bounds, reference outside the domain.
    """
    n = len(coordinates)
    if not isinstance(domain, Mapping):
        raise ModelError(f"{where}: domain must map each coordinate to [lower, upper]")
    _same_coordinates(domain, coordinates, "domain", where)
    bounds = np.empty((n, 2))
    for i, c in enumerate(coordinates):
        pair = domain[c]
        if not isinstance(pair, (list, tuple)) or len(pair) != 2:
            raise ModelError(f"{where}: domain.{c} must be [lower, upper], got {pair!r}")
        lo, hi = (_number(v, f"{where}: domain.{c}[{k}]") for k, v in enumerate(pair))
        if not lo < hi:
            raise ModelError(f"{where}: domain.{c} has lower bound {lo} ≥ upper bound {hi}")
        if not np.isfinite(hi - lo) or max(abs(lo), abs(hi)) > MAX_BOUND:
            # hi − lo overflows (±1e308) and every sample, width and step is inf/NaN downstream.
            raise ModelError(f"{where}: domain.{c} = [{lo:g}, {hi:g}] is beyond ±{MAX_BOUND:g}; "
                             "use units in which the coordinate is moderate")
        bounds[i] = lo, hi
    if reference is None:
        return bounds, bounds.mean(axis=1)
    if not isinstance(reference, Mapping):
        raise ModelError(f"{where}: reference must map each coordinate to a value")
    _same_coordinates(reference, coordinates, "reference", where)
    ref = np.array([_number(reference[c], f"{where}: reference.{c}") for c in coordinates])
    for i, c in enumerate(coordinates):
        if not bounds[i, 0] <= ref[i] <= bounds[i, 1]:
            raise ModelError(
                f"{where}: reference {c} = {ref[i]} is outside the domain [{bounds[i, 0]}, {bounds[i, 1]}]"
            )
    return bounds, ref


#: Largest |bound| of a domain: the samples, widths and finite-difference steps stay far from overflow.
MAX_BOUND = 1e150


def check_forces_at_reference(system: System, where: str) -> None:
    """Raise ModelError if ∂U/∂q or the damping matrix is not finite at q* (e.g. U = sqrt(x1), q* = 0).

    Like A and M: an infinite force at the reference makes every later stage meaningless.
    """
    with np.errstate(all="ignore"):
        grad = None if system.potential_gradient is None else system.potential_gradient(system.reference)
        D = None if system.damping_matrix is None else system.damping_matrix(system.reference)
    if grad is not None and not np.all(np.isfinite(grad)):
        raise ModelError(f"{where}: potential_energy: its gradient ∂U/∂q is not finite at the reference "
                         f"q* = {system.reference.tolist()} (move the reference or fix the expression)")
    if D is not None and not np.all(np.isfinite(D)):
        raise ModelError(f"{where}: dissipation/damping_matrix: the damping matrix is not finite at the reference "
                         f"q* = {system.reference.tolist()} (move the reference or fix the expression)")


def check_actuation_at_reference(system: System, where: str) -> None:
    """Raise ModelError if A(q*) is not finite (e.g. a division by zero at the reference)."""
    with np.errstate(all="ignore"):  # a division by zero is reported below, not as a warning
        A = system.actuation_matrix(system.reference)
    if not np.all(np.isfinite(A)):
        raise ModelError(f"{where}: actuation_matrix is not finite at the reference q* = {system.reference}")


@dataclasses.dataclass(frozen=True)
class _Symbols:
    """The symbols of a YAML system: q, q̇ and the parameters, with the names each field may use.

    Attributes
    ----------
    coordinates : list of str
        The n coordinate names, in order.
    q, qdot : tuple of sympy.Symbol
        Coordinates and velocities (``<coordinate>_dot``), length n each.
    values : mapping
        Parameter symbol → its value.
    names_q : mapping
        Name → symbol for expressions in q (A, M, U, D, y, θ_u): coordinates and parameters.
    names_qdot : mapping
        ``names_q`` plus the velocities, for ``kinetic_energy`` and ``dissipation``.
    """

    coordinates: list[str]
    q: tuple[sp.Symbol, ...]
    qdot: tuple[sp.Symbol, ...]
    values: Mapping[sp.Symbol, float]
    names_q: Mapping[str, sp.Symbol]
    names_qdot: Mapping[str, sp.Symbol]


def _checked_config(system_cfg: Mapping[str, Any]) -> tuple[Mapping[str, Any], str]:
    """Step 1: the plain config and its origin label, once keys, ``name`` and the required keys are there.

    Raises
    ------
    ModelError
        Not a mapping, unknown keys, no ``name``, or ``coordinates`` / ``actuation_matrix`` / ``domain``
        missing.
    """
    cfg = to_plain(system_cfg)
    if not isinstance(cfg, Mapping):
        raise ModelError(f"system config must be a mapping, got {type(cfg).__name__}")
    where = config_origin(cfg)
    unknown = sorted(k for k in cfg if k not in YAML_KEYS and not str(k).startswith("_"))
    if unknown:
        raise ModelError(f"{where}: unknown key(s) {unknown}; allowed: {', '.join(sorted(YAML_KEYS | NOT_MODEL_KEYS))}")
    name = cfg.get("name")
    if not name or not isinstance(name, str):
        raise ModelError(f"{where}: 'name' is required")
    for key in ("coordinates", "actuation_matrix", "domain"):
        if cfg.get(key) is None:
            raise ModelError(f"{where}: {key!r} is required")
    return cfg, where


def _coordinate_names(cfg: Mapping[str, Any], where: str) -> list[str]:
    """The ``coordinates`` list (ModelError unless a non-empty list)."""
    coordinates = cfg["coordinates"]
    if isinstance(coordinates, str) or not isinstance(coordinates, (list, tuple)) or not coordinates:
        raise ModelError(f"{where}: coordinates must be a non-empty list of names")
    return list(coordinates)


def _description(cfg: Mapping[str, Any]) -> str:
    return str(cfg.get("description") or "")


@register_outline("yaml")
def yaml_outline(system_cfg: Mapping[str, Any], actuation_cfg: Mapping[str, Any] | None = None) -> SystemOutline:
    """n, m and description of a YAML system: its coordinates and the columns of its ``actuation_matrix``
    (entries not parsed)."""
    cfg, where = _checked_config(system_cfg)
    n = len(_coordinate_names(cfg, where))
    m = matrix_shape(cfg["actuation_matrix"], (n, None), f"{where}: actuation_matrix")[1]
    return SystemOutline(n, m, _description(cfg))


def _symbols(cfg: Mapping[str, Any], where: str) -> _Symbols:
    """Step 2: names and parameters → the symbols of q, q̇ and the parameters with their values.

    Raises
    ------
    ModelError
        Coordinates not a non-empty list, parameters not a mapping, invalid / reserved / colliding
        names, a parameter value that is not a finite number.
    """
    coordinates = _coordinate_names(cfg, where)
    raw_params = cfg.get("parameters") or {}
    if not isinstance(raw_params, Mapping):
        raise ModelError(f"{where}: parameters must map names to numbers")
    _names(coordinates, list(raw_params), where)
    q = tuple(symbol(c) for c in coordinates)
    qdot = tuple(symbol(f"{c}_dot") for c in coordinates)
    params = {p: symbol(p) for p in raw_params}
    values = {params[p]: _number(v, f"{where}: parameters.{p}") for p, v in raw_params.items()}
    names_q = {**dict(zip(coordinates, q)), **params}
    names_qdot = {**names_q, **{s.name: s for s in qdot}}
    return _Symbols(coordinates, q, qdot, values, names_q, names_qdot)


def _inertia(cfg: Mapping[str, Any], sym: _Symbols, where: str) -> sp.Matrix | None:
    """Step 3b: M(q) (n, n) from ``kinetic_energy`` (eq. (1): T = ½ q̇ᵀ M q̇) or ``mass_matrix``; None if neither."""
    n = len(sym.q)
    if cfg.get("kinetic_energy") is not None and cfg.get("mass_matrix") is not None:
        raise ModelError(f"{where}: give either kinetic_energy or mass_matrix, not both")
    if cfg.get("kinetic_energy") is not None:
        T = model_expression(cfg["kinetic_energy"], sym.names_qdot, f"{where}: kinetic_energy")
        return within_model_budget(mass_matrix_from_kinetic_energy, (T, sym.qdot, f"{where}: kinetic_energy"),
                                   f"{where}: kinetic_energy")
    if cfg.get("mass_matrix") is not None:
        return _matrix(cfg["mass_matrix"], (n, n), sym.names_q, f"{where}: mass_matrix")
    return None


def _rayleigh(cfg: Mapping[str, Any], sym: _Symbols, where: str) -> sp.Expr | None:
    """Step 3d: the Rayleigh function F(q, q̇) from ``dissipation`` or ½ q̇ᵀ D q̇ from ``damping_matrix``; None if neither."""
    n = len(sym.q)
    if cfg.get("dissipation") is not None and cfg.get("damping_matrix") is not None:
        raise ModelError(f"{where}: give either dissipation or damping_matrix, not both")
    if cfg.get("dissipation") is not None:
        return model_expression(cfg["dissipation"], sym.names_qdot, f"{where}: dissipation")
    if cfg.get("damping_matrix") is not None:
        D = _matrix(cfg["damping_matrix"], (n, n), sym.names_q, f"{where}: damping_matrix")
        if not (D - D.T).is_zero_matrix:
            raise ModelError(f"{where}: damping_matrix must be symmetric")
        qd = sp.Matrix(sym.qdot)
        return (qd.T * D * qd)[0, 0] / 2  # not expanded: quadratic_form_matrix needs no expansion
    return None


def _symbolic_model(cfg: Mapping[str, Any], sym: _Symbols, where: str) -> SymbolicModel:
    """Step 3: A(q) (n, m), then M, U and F parsed, in this order (the first bad field is reported).

    Raises
    ------
    ModelError
        A malformed expression or shape, both of a pair given (kinetic_energy / mass_matrix,
        dissipation / damping_matrix), an asymmetric damping matrix, M beyond the model budget.
    """
    A = _matrix(cfg["actuation_matrix"], (len(sym.q), None), sym.names_q, f"{where}: actuation_matrix")
    M = _inertia(cfg, sym, where)
    U = None
    if cfg.get("potential_energy") is not None:
        U = model_expression(cfg["potential_energy"], sym.names_q, f"{where}: potential_energy")
    F = _rayleigh(cfg, sym, where)
    return SymbolicModel(q=sym.q, qdot=sym.qdot, parameters=sym.values, A=A, M=M, U=U, F=F)


def _known_coordinates(
    cfg: Mapping[str, Any], sym: _Symbols, m: int, where: str
) -> tuple[sp.Matrix | None, sp.Matrix | None]:
    """Step 4: the optional y = g(q) (m,) and θ_u (n − m,) of Thm. 2, as columns, or None each.

    Raises
    ------
    ModelError
        Wrong lengths, malformed expressions, or ``theta_u`` given for a fully actuated system (m ≥ n).
    """
    n = len(sym.q)
    y = None
    if cfg.get("actuation_coordinates") is not None:
        y = _column(cfg["actuation_coordinates"], m, sym.names_q, f"{where}: actuation_coordinates", "m (inputs)")
    theta_u = None
    if cfg.get("theta_u") is not None:
        if m >= n:
            raise ModelError(f"{where}: theta_u is only meaningful for underactuated systems (m < n); here m = {m}, n = {n}")
        theta_u = _column(cfg["theta_u"], n - m, sym.names_q, f"{where}: theta_u", "n − m")
    return y, theta_u


def _derived_terms(cfg: Mapping[str, Any], model: SymbolicModel, where: str) -> LagrangianTerms:
    """Step 6: Coriolis forces, ∂U/∂q and D — differentiations that can blow up — under the model budget.

    A timeout names the energy fields the file gives, so the message points at what to simplify.
    """
    fields = [f for f in ("kinetic_energy", "mass_matrix", "potential_energy", "dissipation", "damping_matrix")
              if cfg.get(f) is not None]
    return within_model_budget(derive_terms, (model, where), f"{where}: {' / '.join(fields) or 'model'}")


def _checked_at_reference(system: System, where: str) -> System:
    """Step 8: ``system`` once A, ∂U/∂q, D are finite and M is symmetric positive definite at q*."""
    check_actuation_at_reference(system, where)
    check_forces_at_reference(system, where)
    check_mass_matrix(system, where)
    return system


@register("yaml")
def yaml_system(system_cfg: Mapping[str, Any], actuation_cfg: Mapping[str, Any] | None = None) -> System:
    """Build the :class:`System` of a YAML-described analytic model (see the module docstring).

    A short pipeline of named steps, each raising on its own fields, in the order the fields are
    reported: config keys → names and parameters (symbols) → A, M, U, F parsed → y and θ_u → domain
    and reference → derived terms under the budget → System (with input bounds, kinematics) → checks at q*.

    Parameters
    ----------
    system_cfg : mapping (dict or omegaconf DictConfig)
        Keys read: ``name`` (required), ``description``, ``source``, ``coordinates`` (required),
        ``parameters``, ``kinetic_energy`` | ``mass_matrix``, ``potential_energy``, ``dissipation`` |
        ``damping_matrix``, ``actuation_matrix`` (required), ``domain`` (required), ``reference``,
        ``theta_u``, ``actuation_coordinates``, ``input_bounds``, ``periodic`` (angle coordinates: names, period
        2π, or name: period), ``kinematics``; ``factory`` is ignored.
    actuation_cfg : mapping or None
        Unused (analytic models carry their actuation in ``actuation_matrix``).

    Raises
    ------
    ModelError
        Unknown keys, malformed expressions, shapes, names, domain or reference, or a mass matrix that
        is not symmetric positive definite at the reference; messages name file and field.
    """
    cfg, where = _checked_config(system_cfg)
    sym = _symbols(cfg, where)
    model = _symbolic_model(cfg, sym, where)
    m = model.A.shape[1]
    y, theta_u = _known_coordinates(cfg, sym, m, where)
    domain, reference = parse_bounds(cfg["domain"], cfg.get("reference"), sym.coordinates, where)
    system = system_from_model(
        model,
        name=cfg["name"],
        description=_description(cfg),
        coordinates=sym.coordinates,
        domain=domain,
        reference=reference,
        actuation_coordinates=y,
        theta_u=theta_u,
        where=where,
        terms=_derived_terms(cfg, model, where),
    )
    if cfg.get("input_bounds") is not None:
        system = dataclasses.replace(system, input_bounds=parse_input_bounds(cfg["input_bounds"], m, where))
    watch = cfg.get("watch_domain", True)
    if not isinstance(watch, bool):
        raise ModelError(f"{where}: watch_domain must be true or false, got {watch!r}")
    system = dataclasses.replace(system, watch_domain=watch)
    if cfg.get("periodic") is not None:  # angle coordinates: h_inverse wraps them into the domain
        system = dataclasses.replace(system, periodic=parse_periodic(cfg["periodic"], sym.coordinates, where))
    system = with_kinematics(system, cfg.get("kinematics"),
                             lambda text, at: model_expression(text, sym.names_q, at), where)
    return _checked_at_reference(system, where)


def _column(items: Any, length: int, names: Mapping[str, sp.Symbol], where: str, what: str) -> sp.Matrix:
    if isinstance(items, str) or not isinstance(items, (list, tuple)):
        raise ModelError(f"{where}: expected a list of {length} expressions")
    if len(items) != length:
        raise ModelError(f"{where}: has {len(items)} entries, expected {length} = {what}")
    return sp.Matrix([model_expression(e, names, f"{where}[{i}]") for i, e in enumerate(items)])

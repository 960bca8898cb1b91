"""Synthesis of the collocating change of coordinates (Thm. 1, Cor. 1, Thm. 2), a pipeline of named steps.

Given a collocated system (:func:`collocate.theory.integrability.check_system`):

1. :func:`partition`: which columns of A become y (all of them; for m > n the A_a columns of eq. (7)
   first, Cor. 1) and how many enter θ (n_a = min(n, m));
2. :func:`choose_theta_u`: none (Thm. 1, Cor. 1), the complementary coordinates q_u of eq. (11) or user
   expressions (Thm. 2);
3. :func:`integrate_y`: y = g(q) with J_g = Aᵀ (eq. (3)), g(q*) = 0, in closed form
   (:mod:`collocate.theory.symbolic_integration`, J_g = Aᵀ then proven by :func:`prove_y`), else the
   model's own y, else by quadrature;
4. :func:`collocate.theory.coordinate_maps.build_coordinates`: the numeric maps g, h and h⁻¹;
5. :func:`exact_theta`: in closed form, the power invariance J_hᵀ (I; 0) = A, det J_h and its zeros,
   A_o,θ = A_a⁻¹ A_o of eq. (8);
6. :func:`collocate.theory.verification.verify_numerically`: J_g = Aᵀ by finite differences,
   J_h^{-T} A = (I; 0) (resp. (I A_o,θ)), |det J_h| and cond J_h at samples, and the model's own y
   against g up to a constant.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import Mapping, Sequence

import numpy as np

from collocate.core.deferred import deferred
from collocate.core.parallel import TimedCall, call_within_budget
from collocate.core.system import System
from collocate.theory.coordinate_maps import Coordinates, as_expr, build_coordinates
from collocate.theory.integrability import CheckResult
from collocate.theory.symbolic_integration import exact_number, integrate_columns
from collocate.theory.verification import (
    DET_MAX_OPS,
    MODEL_Y_TOL,
    NumericVerification,
    determinant,
    model_y_deviation,
    prove_jacobian,
    prove_power_invariance,
    verify_numerically,
)

sp = deferred("sympy")  # imported on first use: a soft (GVS) model never needs it (start-up)

Array = np.ndarray

#: Largest A_o^θ entry (count_ops of A_a⁻¹ A_o) that is simplified; larger ones are stored as computed.
SIMPLIFY_MAX_OPS = 200
METHODS = ("auto", "symbolic", "numeric")


class NotCollocatedError(ValueError):
    """The system fails the integrability check (no actuation coordinates exist, Thm. 1/2); the message
    names the failing columns. Raised by :func:`synthesize` and by the ``synthesize`` stage (exit 3)."""


# --------------------------------------------------------------------------------------------------
# Result
# --------------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class Synthesis:
    """Outcome of :func:`synthesize`.

    Attributes
    ----------
    system : str
    method : {"symbolic", "quadrature", "model"}
        How g was obtained (see the module docstring).
    actuation : {"fully", "over", "under"}
    coordinates : tuple of str
        Names of q.
    y_columns : tuple of int
        Column of A integrated by each component of y (A_a columns first when overactuated).
    theta_columns : tuple of int
        The y components in θ (y_columns[:min(n, m)]).
    actuated_rows, unactuated_rows : tuple of int
        Partition of eq. (9) from the check (unactuated rows give the complementary θ_u).
    theta_u_source : {"none", "complementary", "user"}
    q_symbols : tuple of sympy.Symbol or None
        Symbols of q in the expressions.
    parameters : mapping of sympy.Symbol to float
        Parameter values (expressions keep parameters symbolic).
    y_expressions : tuple of sympy.Expr or None
        g(q) in closed form (None for "quadrature"/"model").
    theta_expressions : tuple of sympy.Expr or None
        h(q) in closed form (None when g has none).
    theta_u_expressions : tuple of sympy.Expr or None
        θ_u(q) (also available when g has no closed form, if θ_u does); None for the complementary θ_u = q_u of
        a model without closed forms, which has no symbols (its coordinates' names say it: ``unactuated_rows``).
    det_J_h : sympy.Expr or None
        det J_h(q), simplified within the budget (None without closed form).
    det_J_h_zeros : tuple of sympy.Eq or None
        Solutions of det J_h = 0, factor by factor, for one coordinate each (None when not solved
        within budget or no closed form).
    A_o_theta : sympy.Matrix or None
        A_a⁻¹ A_o as a function of q, eq. (8) (overactuated, closed form only).
    jacobian_exact : bool or None
        J_g − Aᵀ simplified to zero exactly (None when not symbolic).
    power_invariance_exact : bool or None
        J_hᵀ (I; 0) − A (resp. J_hᵀ − A_a) simplified to zero exactly.
    verification : NumericVerification
        The checks at sampled configurations (:func:`~collocate.theory.verification.verify_numerically`):
        the samples, the finite-difference J_g = Aᵀ residual and ratio (≤ 1 passes), J_h^{-T} A = (I; 0)
        (or (I A_{o,θ})), min |det J_h| and the domain-scaled condition number of J_h.
    g_at_reference : (n_y,) array
        g(q*) (0 unless the model gives its own y).
    verified : bool
        All numeric verifications passed (and the exact ones, where attempted).
    notes : tuple of str
        Fallbacks taken and findings.
    seconds : float
    timings : tuple of (str, float)
    coords : Coordinates
        The one coordinates object: y(q), h(q), their Jacobians and h⁻¹(θ).
    """

    system: str
    method: str
    actuation: str
    coordinates: tuple[str, ...]
    y_columns: tuple[int, ...]
    theta_columns: tuple[int, ...]
    actuated_rows: tuple[int, ...]
    unactuated_rows: tuple[int, ...]
    theta_u_source: str
    q_symbols: tuple[sp.Symbol, ...] | None
    parameters: Mapping[sp.Symbol, float]
    y_expressions: tuple[sp.Expr, ...] | None
    theta_expressions: tuple[sp.Expr, ...] | None
    theta_u_expressions: tuple[sp.Expr, ...] | None
    det_J_h: sp.Expr | None
    det_J_h_zeros: tuple[sp.Eq, ...] | None
    A_o_theta: sp.Matrix | None
    jacobian_exact: bool | None
    power_invariance_exact: bool | None
    verification: NumericVerification
    g_at_reference: Array
    verified: bool
    notes: tuple[str, ...]
    seconds: float
    timings: tuple[tuple[str, float], ...]
    coords: Coordinates = field(repr=False)


# --------------------------------------------------------------------------------------------------
# Steps
# --------------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class Partition:
    """Which columns of A become y and which enter θ (Cor. 1), and the rows of eq. (9) (Thm. 2).

    Attributes
    ----------
    y_columns : tuple of int
        Column of A integrated by each component of y (A_a columns first when overactuated).
    theta_columns : tuple of int
        The y components in θ, ``y_columns[:n_a]``.
    n_a : int
        min(n, m).
    actuated_rows, unactuated_rows : tuple of int
        From the check; the unactuated rows give the complementary θ_u of eq. (11).
    """

    y_columns: tuple[int, ...]
    theta_columns: tuple[int, ...]
    n_a: int
    actuated_rows: tuple[int, ...]
    unactuated_rows: tuple[int, ...]


@dataclass(frozen=True)
class ThetaU:
    """θ_u of Thm. 2: ``source`` "none" (n_a = n), "complementary" (q_u, eq. (11)) or "user"."""

    source: str
    expressions: tuple[sp.Expr, ...] | None


@dataclass(frozen=True)
class ExactTheta:
    """The closed-form θ-level results (None where not computed; see :class:`Synthesis`)."""

    theta_expressions: tuple[sp.Expr, ...] | None = None
    power_invariance_exact: bool | None = None
    det_J_h: sp.Expr | None = None
    det_J_h_zeros: tuple[sp.Eq, ...] | None = None
    A_o_theta: sp.Matrix | None = None


def require_collocated(system: System, check: CheckResult, method: str) -> None:
    """Refuse a bad method, a check of another system, a system that is not collocated (NotCollocatedError)."""
    if method not in METHODS:
        raise ValueError(f"method must be 'auto', 'symbolic' or 'numeric', got {method!r}")
    if check.system != system.name or check.n != system.n or check.m != system.m:
        raise ValueError(f"check result is for {check.system!r} (n={check.n}, m={check.m}), not {system.name!r}")
    if not check.collocated:
        raise NotCollocatedError(
            f"{system.name} is not collocated: columns {[c + 1 for c in check.failing_columns]} of A violate eq. (4)"
            if check.failing_columns
            else f"{system.name} is not collocated: {'; '.join(check.reasons)}"
        )
    if method == "symbolic" and system.symbolic is None:
        raise ValueError(f"system {system.name!r} has no symbolic model; use method='auto' or 'numeric'")


def partition(system: System, check: CheckResult) -> Partition:
    """y from every column (m ≤ n), or from the integrable columns with A_a first (m > n, Cor. 1)."""
    if system.m > system.n:
        selected = tuple(check.selected_columns)
        y_cols = selected + tuple(c for c in check.integrable_columns if c not in selected)
        n_a = system.n
    else:
        y_cols, n_a = tuple(range(system.m)), system.m
    return Partition(y_cols, y_cols[:n_a], n_a, tuple(check.actuated_rows), tuple(check.unactuated_rows))


def choose_theta_u(system: System, actuation: str, part: Partition, theta_u: Sequence[sp.Expr] | None,
                   q: Sequence[sp.Symbol] | None, parameters: Mapping[sp.Symbol, float]) -> ThetaU:
    """θ_u: none when θ = g (Thm. 1, Cor. 1), else the user's n − m expressions or q_u (eq. (11))."""
    n_u = system.n - part.n_a
    if n_u == 0:
        if theta_u is not None and len(theta_u) > 0:
            raise ValueError(f"{system.name} is {actuation}actuated: θ = g has no θ_u part")
        return ThetaU("none", None)
    if theta_u is None:  # q_u (eq. (11)); as expressions only when q has symbols (a closed-form model)
        return ThetaU("complementary", None if q is None else tuple(q[k] for k in part.unactuated_rows))
    if q is None:
        raise ValueError("θ_u expressions need the symbols of q")
    if len(theta_u) != n_u:
        raise ValueError(f"θ_u needs {n_u} expressions, got {len(theta_u)}")
    allowed = set(q) | set(parameters)
    for e in theta_u:
        extra = as_expr(e).free_symbols - allowed
        if extra:
            raise ValueError(f"θ_u expression {e} uses unknown symbols {sorted(map(str, extra))}")
    return ThetaU("user", tuple(as_expr(e) for e in theta_u))


def integrate_y(system: System, part: Partition, method: str, timeout: float) -> tuple[str, tuple[sp.Expr, ...] | None, list[str]]:
    """Where g comes from (eq. (3)): the closed form by staircase integration, else the model's y, else quadrature.

    Returns
    -------
    method : {"symbolic", "quadrature", "model"}
    y_expressions : tuple of sympy.Expr or None
    notes : list of str
    """
    sym = system.symbolic
    if method == "auto" and system.actuation_coordinates is not None and sym is None:
        return "model", None, []
    if method == "numeric" or sym is None:
        return "quadrature", None, []
    q_star = [exact_number(x) for x in system.reference]
    call = call_within_budget(integrate_columns, (sym.A, part.y_columns, sym.q, q_star), timeout,
                              "symbolic integration of A (synthesize.symbolic_timeout)")
    if call.status == "ok":
        return "symbolic", tuple(call.value), []
    # No seconds here: notes are stored, and must not depend on the machine's speed.
    why = "not attempted (budget 0 s)" if call.status == "timeout" else f"failed ({call.value})"
    return "quadrature", None, [f"symbolic integration {why}; using Gauss-Legendre quadrature"]


def prove_y(system: System, part: Partition, y_expressions: Sequence[sp.Expr] | None, timeout: float,
            seed: int) -> tuple[bool | None, tuple[sp.Expr, ...] | None, list[str]]:
    """J_g = Aᵀ proven exactly for a closed-form g (eq. (3)), and g tidied; (None, None, []) without one.

    Returns
    -------
    jacobian_exact : bool or None
    y_expressions : tuple of sympy.Expr or None
        g with common factors pulled out.
    notes : list of str
    """
    if y_expressions is None:
        return None, None, []
    sym = system.symbolic
    assert sym is not None
    proven, note = prove_jacobian(sym, y_expressions, part.y_columns, system.domain, timeout, seed)
    # Tidy the (expanded) closed form by pulling out common factors: cheap, unlike simplify, which
    # costs ~0.6 s on Ex. 5 for a cosmetic gain. The proof above is of the untidied form.
    return proven, tuple(sp.factor_terms(e) for e in y_expressions), [note] if note else []


def _simplify_list(exprs: Sequence[sp.Expr]) -> list[sp.Expr]:
    return [sp.simplify(e) for e in exprs]


def a_o_theta(system: System, check: CheckResult, timeout: float) -> sp.Matrix:
    """A_o,θ = A_a⁻¹ A_o as a function of q, eq. (8); simplified when small (SIMPLIFY_MAX_OPS)."""
    sym = system.symbolic
    assert sym is not None
    raw = sym.A[:, list(check.selected_columns)].LUsolve(sym.A[:, list(check.other_columns)])
    if max(sp.count_ops(e) for e in raw) <= SIMPLIFY_MAX_OPS:
        ao = call_within_budget(_simplify_list, (list(raw),), timeout, "simplifying A_o^θ (synthesize.symbolic_timeout)")
    else:
        ao = TimedCall("not attempted", None, 0.0)
    return sp.Matrix(raw.rows, raw.cols, ao.value) if ao.status == "ok" else raw


def exact_theta(system: System, check: CheckResult, part: Partition, theta_u: ThetaU, y_expressions: Sequence[sp.Expr],
                timeout: float, seed: int, det_max_ops: int | None) -> tuple[ExactTheta, list[str]]:
    """Closed-form θ = h(q): J_hᵀ (I; 0) = A proven, det J_h (eq. (12) by blocks for q_u), A_o,θ (eq. (8))."""
    sym = system.symbolic
    assert sym is not None
    theta = tuple(y_expressions[: part.n_a]) + (theta_u.expressions or ())
    J_h = sp.Matrix(theta).jacobian(sym.q)
    power = prove_power_invariance(sym, J_h, part.theta_columns, system.domain, timeout, seed + 1)
    block = (part.actuated_rows, part.unactuated_rows, part.theta_columns) if theta_u.source == "complementary" else None
    det, zeros, notes = determinant(sym, J_h, block, timeout, det_max_ops)
    A_o = a_o_theta(system, check, timeout) if system.m > system.n and check.other_columns else None
    return ExactTheta(theta, power, det, zeros, A_o), notes


def _findings(method: str, nv: NumericVerification, g_ref: Array, deviation: float | None) -> list[str]:
    """Notes on the numeric verification: the model's y against g, a singular J_h, non-finite maps, g(q*) ≠ 0."""
    notes = []
    if deviation is not None:
        agree = "agrees with" if deviation <= MODEL_Y_TOL else "DISAGREES with"
        notes.append(f"the model's own y {agree} g up to a constant (max deviation {deviation:.2e})")
    if not np.isfinite(nv.max_condition) or nv.min_abs_det == 0.0:
        notes.append("J_h is singular at some verification sample")
    if nv.nonfinite:
        notes.append("g, θ_u or their Jacobians are not finite at some verification sample")
    if method != "model" and np.max(np.abs(g_ref), initial=0.0) > 1e-12 * max(1.0, float(np.max(np.abs(g_ref)))):
        notes.append(f"g(q*) = {g_ref.tolist()} is not 0")
    return notes


# --------------------------------------------------------------------------------------------------
# The synthesis
# --------------------------------------------------------------------------------------------------


Timings = list[tuple[str, float]]


@dataclass(frozen=True)
class GForm:
    """g's closed form (tidied; None without one) and whether J_g = Aᵀ was proven exactly (None: not tried)."""

    y_expressions: tuple[sp.Expr, ...] | None
    jacobian_exact: bool | None


def closed_form(system: System, check: CheckResult, part: Partition, tu: ThetaU, method: str, q: tuple[sp.Symbol, ...] | None,
                params: Mapping[sp.Symbol, float], quadrature_nodes: int, timeout: float, seed: int,
                det_max_ops: int | None, timings: Timings) -> tuple[str, GForm, Coordinates, ExactTheta, list[str]]:
    """g by staircase integration (eq. (3)) or its fallbacks, J_g = Aᵀ proven, the one coordinates object,
    and the exact θ-level results (J_h^{-T}A = (I; 0), det J_h, A_o,θ); appends each step's seconds to ``timings``.

    Returns the method used, g's closed form and proof, the coordinates, the exact results and the notes.
    """
    t0 = time.perf_counter()
    chosen, y_exprs, notes = integrate_y(system, part, method, timeout)
    timings.append(("integrate", time.perf_counter() - t0))
    t0 = time.perf_counter()
    jacobian_exact, y_exprs, why = prove_y(system, part, y_exprs, timeout, seed)
    notes += why
    coords = build_coordinates(
        system, chosen, part.y_columns, part.n_a, q=q or (), parameters=params, y_expressions=y_exprs,
        quadrature_nodes=quadrature_nodes,
        complementary_rows=part.unactuated_rows if tu.source == "complementary" else None,
        theta_u_expressions=tu.expressions if tu.source == "user" else None,
    )
    timings.append(("verify_exact", time.perf_counter() - t0))
    t0 = time.perf_counter()
    exact = ExactTheta()
    if y_exprs is not None:
        exact, det_notes = exact_theta(system, check, part, tu, y_exprs, timeout, seed, det_max_ops)
        notes += det_notes
    timings.append(("exact_theta", time.perf_counter() - t0))
    return chosen, GForm(y_exprs, jacobian_exact), coords, exact, notes


def numeric_checks(system: System, coords: Coordinates, part: Partition, method: str, samples: int, seed: int,
                   timings: Timings) -> tuple[NumericVerification, Array, float | None, list[str]]:
    """The checks at sampled configurations (eq. (30)), g(q*), the model's own y against g, and the findings."""
    t0 = time.perf_counter()
    nv = verify_numerically(system, coords, part.y_columns, part.theta_columns, samples, seed)
    g_ref = np.asarray(coords.y_fn(system.reference), dtype=float)
    deviation = model_y_deviation(system, coords.y_fn, part.y_columns, nv.samples) if method != "model" else None
    timings.append(("verify_numeric", time.perf_counter() - t0))
    return nv, g_ref, deviation, _findings(method, nv, g_ref, deviation)


def synthesize(
    system: System,
    check: CheckResult,
    method: str = "auto",
    theta_u: Sequence[sp.Expr] | None = None,
    quadrature_nodes: int = 24,
    samples: int = 16,
    seed: int = 1,
    symbolic_timeout: float = 10.0,
    det_max_ops: int | None = DET_MAX_OPS,
) -> Synthesis:
    """Actuation coordinates g and change of coordinates θ = h(q) (Thm. 1, Cor. 1, Thm. 2).

    Steps: :func:`partition` (Cor. 1, eq. (9)) → :func:`choose_theta_u` (eq. (11)) → :func:`closed_form`
    (g, the coordinates, the exact checks) → :func:`numeric_checks`. The methods are described in the
    module docstring and the README ("Config groups": ``synthesize.*``).

    Parameters
    ----------
    system : System
    check : CheckResult
        :func:`collocate.theory.integrability.check_system` of the same system (verdict, partitions).
    method : {"auto", "symbolic", "numeric"}
    theta_u : sequence of sympy.Expr, optional
        n − m expressions in q for θ_u (default the complementary q_k of eq. (11)).
    quadrature_nodes, samples, seed : int
        Gauss–Legendre nodes; verification samples (Latin hypercube) and their seed.
    symbolic_timeout : float
        Budget (s) of each sympy step (running out raises :class:`collocate.core.parallel.BudgetExceeded`;
        0 skips the closed form, deterministically).
    det_max_ops : int or None
        det J_h is attempted only when J_h's entries have at most this many operations (None: always).

    Raises
    ------
    NotCollocatedError
        If ``check`` says the system is not collocated.
    """
    require_collocated(system, check, method)
    t_start = time.perf_counter()
    sym = system.symbolic
    # Symbols of q: a closed-form model's own; a numeric model's only when θ_u is given as expressions (its
    # default θ_u = q_u of eq. (11) needs none, so that a soft model never imports sympy: start-up).
    if sym is not None:
        q: tuple[sp.Symbol, ...] | None = tuple(sym.q)
    else:
        q = tuple(sp.Symbol(c) for c in system.coordinates) if theta_u is not None else None
    params: Mapping[sp.Symbol, float] = dict(sym.parameters) if sym is not None else {}
    part = partition(system, check)
    tu = choose_theta_u(system, check.actuation, part, theta_u, q, params)
    timings: Timings = []
    chosen, g, coords, exact, notes = closed_form(
        system, check, part, tu, method, q, params, quadrature_nodes, symbolic_timeout, seed, det_max_ops, timings)
    nv, g_ref, deviation, findings = numeric_checks(system, coords, part, chosen, samples, seed, timings)
    verified = (nv.passed and g.jacobian_exact is not False and exact.power_invariance_exact is not False
                and (deviation is None or deviation <= MODEL_Y_TOL))
    return Synthesis(
        system=system.name, method=chosen, actuation=check.actuation, coordinates=tuple(system.coordinates),
        y_columns=part.y_columns, theta_columns=part.theta_columns, actuated_rows=part.actuated_rows,
        unactuated_rows=part.unactuated_rows, theta_u_source=tu.source, q_symbols=q, parameters=params,
        y_expressions=g.y_expressions, theta_expressions=exact.theta_expressions,
        theta_u_expressions=tu.expressions, det_J_h=exact.det_J_h, det_J_h_zeros=exact.det_J_h_zeros,
        A_o_theta=exact.A_o_theta, jacobian_exact=g.jacobian_exact, power_invariance_exact=exact.power_invariance_exact,
        verification=nv, g_at_reference=g_ref, verified=bool(verified), notes=tuple(notes + findings),
        seconds=time.perf_counter() - t_start, timings=tuple(timings), coords=coords,
    )


__all__ = [
    "NotCollocatedError",
    "Partition",
    "Synthesis",
    "ThetaU",
    "choose_theta_u",
    "closed_form",
    "exact_theta",
    "integrate_y",
    "numeric_checks",
    "partition",
    "prove_y",
    "require_collocated",
    "synthesize",
]

"""Lagrangian derivation of the model terms of eq. (1) and their numeric (lambdified) callables.

From closed forms of the kinetic energy T (or the mass matrix M), the potential U, the Rayleigh
dissipation F and the actuation matrix A, this module derives

    M(q) = ∂²T/∂q̇²,   c(q, q̇) = C(q, q̇) q̇ with Christoffel symbols of the first kind,
    ∂U/∂q,   D(q) = ∂²F/∂q̇²  (so ∂F/∂q̇ = D q̇),

and builds the shared :class:`~collocate.core.system.System` whose callables evaluate them with numpy
(``sympy.lambdify(..., cse=True)``: one call per state evaluates M, the bias and A together, sharing
common subexpressions).
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import Any, Callable, Mapping, Sequence

import numpy as np

from collocate.core.deferred import deferred
from collocate.core.parallel import call_with_timeout
from collocate.core.system import Array, Dynamics, ModelError, SymbolicModel, System

sp = deferred("sympy")  # imported on first use: a soft (GVS) model never needs it (start-up)

#: Wall-clock budget (s) of each symbolic derivation of the model stage (M from T, c, ∂U/∂q, D), run in
#: a forked worker: a short expression can take minutes ((x1 + x2 + 2)**100 expanded). Running out is a
#: configuration error naming the field (exit 2), never a stored outcome.
MODEL_BUDGET = 10.0



def quadratic_form_matrix(form: sp.Expr, qdot: Sequence[sp.Symbol], what: str, where: str) -> sp.Matrix:
    """Matrix of a quadratic form in the velocities: ``form = ½ q̇ᵀ K q̇`` -> K = ∂²form/∂q̇².

    Parameters
    ----------
    form : sympy.Expr
        Kinetic energy T (J) or Rayleigh dissipation function F (W).
    qdot : sequence of n sympy.Symbol
        Velocities.
    what, where : str
        Name of the form and context, for error messages.

    Returns
    -------
    sympy.Matrix (n, n)
        The Hessian in q̇, symmetric by construction.

    Raises
    ------
    ModelError
        ``form`` is not a homogeneous quadratic polynomial in q̇ (checked exactly on its structure,
        without expanding: polynomial in q̇, Hessian free of q̇, value and gradient zero at q̇ = 0).
    """
    qdot = tuple(qdot)
    n = len(qdot)
    # Decided on the structure, without expanding: sp.expand((x1 + x2 + 2)**100 * x1_dot**2) alone
    # takes minutes, so a short hostile expression would hang the model stage. A polynomial of degree ≤ 2 in q̇ equals its second-order Taylor
    # polynomial at q̇ = 0, so form is ½ q̇ᵀ K q̇ iff it is polynomial in q̇, its Hessian K is free of q̇
    # and its value and gradient at q̇ = 0 vanish.
    if form == 0:
        return sp.zeros(n, n)
    if not form.is_polynomial(*qdot):
        raise ModelError(f"{where}: {what} must be a quadratic form in the velocities, got {_short(form)}")
    K = sp.hessian(form, qdot)
    at_rest = {v: sp.Integer(0) for v in qdot}
    wrong: list[str] = []
    if K.free_symbols & set(qdot):
        wrong.append("above 2")
    if form.xreplace(at_rest) != 0:
        wrong.append("0")
    if any(form.diff(v).xreplace(at_rest) != 0 for v in qdot):
        wrong.append("1")
    if wrong:
        raise ModelError(
            f"{where}: {what} must be a homogeneous quadratic form in the velocities "
            f"(½ q̇ᵀ K(q) q̇); it has terms of degree {', '.join(sorted(wrong))} in {', '.join(map(str, qdot))}"
        )
    return K


def _short(expr: Any, limit: int = 120) -> str:
    """An expression for a message, cut to ``limit`` characters (a 4000-digit literal is not echoed)."""
    text = str(expr)
    return text if len(text) <= limit else f"{text[: limit - 20]}… ({len(text)} characters)"


def within_model_budget(fn: Callable[..., Any], args: tuple[Any, ...], field: str, budget: float = MODEL_BUDGET) -> Any:
    """``fn(*args)`` in a forked worker under ``budget`` seconds; failures become one-line ModelErrors.

    Parameters
    ----------
    fn, args
        The derivation and its arguments (sympy objects; the result must be picklable).
    field : str
        "file: field" of the expression, for the message.
    budget : float
        Seconds.

    Raises
    ------
    ModelError
        The derivation raised (its message, which names the field when it is a ModelError) or did not
        finish within the budget.
    """
    call = call_with_timeout(fn, args, budget)
    if call.status == "ok":
        return call.value
    if call.status == "timeout":
        raise ModelError(f"{field}: too complex: deriving the model from it did not finish within {budget:g} s; "
                         "write it in a simpler (e.g. factored, not expanded) form")
    text = str(call.value)
    if text.startswith("ModelError: "):
        raise ModelError(text[len("ModelError: "):])
    raise ModelError(f"{field}: cannot derive the model from it ({_short(text)})")


def mass_matrix_from_kinetic_energy(T: sp.Expr, qdot: Sequence[sp.Symbol], where: str) -> sp.Matrix:
    """M(q) = ∂²T/∂q̇² of a kinetic energy T = ½ q̇ᵀ M(q) q̇ (exactly quadratic, else ModelError)."""
    return quadratic_form_matrix(T, qdot, "kinetic_energy", where)


def damping_matrix_from_rayleigh(F: sp.Expr, qdot: Sequence[sp.Symbol], where: str) -> sp.Matrix:
    """D(q) = ∂²F/∂q̇² of a Rayleigh dissipation function F = ½ q̇ᵀ D(q) q̇.

    Raises
    ------
    ModelError
        F is not quadratic in q̇: only linear Rayleigh damping (∂F/∂q̇ = D(q) q̇) is supported.
    """
    try:
        return quadratic_form_matrix(F, qdot, "dissipation", where)
    except ModelError as exc:
        raise ModelError(f"{exc} — only linear Rayleigh damping F = ½ q̇ᵀ D(q) q̇ is supported") from None


def christoffel_symbols(M: sp.Matrix, q: Sequence[sp.Symbol]) -> list[list[list[sp.Expr]]]:
    """Christoffel symbols of the first kind Γ[i][j][k] = ½ (∂M_ij/∂q_k + ∂M_ik/∂q_j − ∂M_jk/∂q_i)."""
    q = tuple(q)
    n = len(q)
    dM = [M.diff(qk) for qk in q]  # dM[k][i, j] = ∂M_ij/∂q_k
    return [
        [[(dM[k][i, j] + dM[j][i, k] - dM[i][j, k]) / 2 for k in range(n)] for j in range(n)] for i in range(n)
    ]


def coriolis_matrix(M: sp.Matrix, q: Sequence[sp.Symbol], qdot: Sequence[sp.Symbol]) -> sp.Matrix:
    """C(q, q̇) with C_ij = Σ_k Γ_ijk q̇_k, the factorization for which Ṁ − 2C is skew-symmetric.

    Returns
    -------
    sympy.Matrix (n, n)
        c(q, q̇) = C(q, q̇) q̇ are the Coriolis/centrifugal forces of eq. (1).
    """
    gamma = christoffel_symbols(M, q)
    n = len(q)
    return sp.Matrix(n, n, lambda i, j: sum(gamma[i][j][k] * qdot[k] for k in range(n)))


def coriolis_vector(M: sp.Matrix, q: Sequence[sp.Symbol], qdot: Sequence[sp.Symbol]) -> sp.Matrix:
    """c(q, q̇) = Σ_jk Γ_ijk q̇_j q̇_k as an (n, 1) Matrix."""
    gamma = christoffel_symbols(M, q)
    n = len(q)
    return sp.Matrix(
        [sum(gamma[i][j][k] * qdot[j] * qdot[k] for j in range(n) for k in range(n)) for i in range(n)]
    )


@dataclass(frozen=True)
class LagrangianTerms:
    """Closed forms of the terms of eq. (1), parameters still symbolic.

    Attributes
    ----------
    M : sympy.Matrix (n, n) or None
        Mass matrix (None for models that give only A).
    c : sympy.Matrix (n, 1) or None
        Coriolis/centrifugal forces C(q, q̇) q̇.
    dU : sympy.Matrix (n, 1)
        ∂U/∂q (zeros when U is not given).
    D : sympy.Matrix (n, n)
        Damping matrix, ∂F/∂q̇ = D q̇ (zeros when F is not given).
    A : sympy.Matrix (n, m)
        Actuation matrix.
    """

    M: sp.Matrix | None
    c: sp.Matrix | None
    dU: sp.Matrix
    D: sp.Matrix
    A: sp.Matrix


def derive_terms(model: SymbolicModel, where: str) -> LagrangianTerms:
    """Derive c, ∂U/∂q and D of eq. (1) from a :class:`SymbolicModel`.

    Raises
    ------
    ModelError
        The dissipation is not a quadratic form in q̇, or M/A depend on the velocities.
    """
    q, qdot = tuple(model.q), tuple(model.qdot)
    n = len(q)
    velocities = set(qdot)
    if model.A.free_symbols & velocities:
        raise ModelError(f"{where}: actuation_matrix must not depend on the velocities")
    M = model.M
    c = None
    if M is not None:
        if M.shape != (n, n):
            raise ModelError(f"{where}: mass matrix is {M.shape[0]}×{M.shape[1]}, expected {n}×{n}")
        if M.free_symbols & velocities:
            raise ModelError(f"{where}: mass matrix must not depend on the velocities")
        c = coriolis_vector(M, q, qdot)
    U = sp.Integer(0) if model.U is None else model.U
    if U.free_symbols & velocities:
        raise ModelError(f"{where}: potential_energy must not depend on the velocities")
    dU = sp.Matrix([U.diff(qi) for qi in q])
    D = sp.zeros(n, n) if model.F is None else damping_matrix_from_rayleigh(model.F, qdot, where)
    return LagrangianTerms(M=M, c=c, dU=dU, D=D, A=model.A)


def _values(model: SymbolicModel) -> dict[sp.Symbol, sp.Float]:
    return {p: sp.Float(float(v)) for p, v in model.parameters.items()}


def _numeric(expr: Any, model: SymbolicModel) -> Any:
    """Substitute the parameter values (floats) into an expression or matrix."""
    return expr.xreplace(_values(model))


class _Vector:
    """q -> (k,) float array from a lambdified function of the n coordinates."""

    def __init__(self, fn: Callable[..., Any], shape: tuple[int, ...]) -> None:
        self._fn, self._shape = fn, shape

    def __call__(self, q: Array) -> Array:
        return np.asarray(self._fn(*np.asarray(q, dtype=float)), dtype=float).reshape(self._shape)


class _Scalar:
    """q -> float from a lambdified function of the n coordinates."""

    def __init__(self, fn: Callable[..., Any]) -> None:
        self._fn = fn

    def __call__(self, q: Array) -> float:
        return float(self._fn(*np.asarray(q, dtype=float)))


class _DynamicsFn:
    """(q, q̇) -> Dynamics: M, bias = c + ∂U/∂q + D q̇, A (one lambdified call) and y when known."""

    def __init__(self, fn: Callable[..., Any], n: int, m: int, y: Callable[[Array], Array] | None) -> None:
        self._fn, self._n, self._m, self._y = fn, n, m, y

    def __call__(self, q: Array, qdot: Array) -> Dynamics:
        q = np.asarray(q, dtype=float)
        qdot = np.asarray(qdot, dtype=float)
        M, bias, A = self._fn(*q, *qdot)
        n, m = self._n, self._m
        return Dynamics(
            M=np.asarray(M, dtype=float).reshape(n, n),
            bias=np.asarray(bias, dtype=float).reshape(n),
            A=np.asarray(A, dtype=float).reshape(n, m),
            y=None if self._y is None else self._y(q),
        )


def lambdify_q(expr: Any, model: SymbolicModel, shape: tuple[int, ...]) -> Callable[[Array], Array]:
    """Numeric q -> array of shape ``shape`` of a sympy expression/matrix in q (parameters substituted)."""
    fn = sp.lambdify(tuple(model.q), _numeric(expr, model), modules="numpy", cse=True)
    return _Vector(fn, shape)


def _with_known_coordinates(
    model: SymbolicModel, actuation_coordinates: sp.Matrix | None, theta_u: sp.Matrix | None
) -> SymbolicModel:
    """``model`` with y = g(q) as an (m, 1) and θ_u (Thm. 2) as an (n − m, 1) column when given."""
    n, m = model.A.shape
    if actuation_coordinates is not None:
        model = replace(model, y=sp.Matrix(actuation_coordinates).reshape(m, 1))
    if theta_u is not None:
        model = replace(model, theta_u=sp.Matrix(theta_u).reshape(n - m, 1))
    return model


def _dynamics_function(
    model: SymbolicModel, terms: LagrangianTerms, y_fn: Callable[[Array], Array] | None
) -> _DynamicsFn | None:
    """(q, q̇) -> M, bias = c + ∂U/∂q + D q̇ and A of eq. (1), one lambdified call; None without M."""
    if terms.M is None:
        return None
    n, m = model.A.shape
    q, qdot = tuple(model.q), tuple(model.qdot)
    bias = terms.c + terms.dU + terms.D * sp.Matrix(qdot)
    fn = sp.lambdify(q + qdot, [_numeric(e, model) for e in (terms.M, bias, terms.A)], modules="numpy", cse=True)
    return _DynamicsFn(fn, n, m, y_fn)


def _energy_functions(
    model: SymbolicModel, terms: LagrangianTerms
) -> tuple[_Scalar | None, Callable[[Array], Array] | None, Callable[[Array], Array] | None]:
    """U(q), ∂U/∂q (n,) and D(q) (n, n) as numeric functions.

    A model with M (one that can be simulated) has all three, zero when U or F is not given; a model
    of A only has those it gives.
    """
    n = len(model.q)
    potential = potential_gradient = damping = None
    if model.U is not None or terms.M is not None:
        U = sp.Integer(0) if model.U is None else model.U
        potential = _Scalar(sp.lambdify(tuple(model.q), _numeric(U, model), modules="numpy", cse=True))
        potential_gradient = lambdify_q(terms.dU, model, (n,))
    if model.F is not None or terms.M is not None:
        damping = lambdify_q(terms.D, model, (n, n))
    return potential, potential_gradient, damping


def system_from_model(
    model: SymbolicModel,
    *,
    name: str,
    description: str,
    coordinates: Sequence[str],
    domain: Array,
    reference: Array,
    actuation_coordinates: sp.Matrix | None = None,
    theta_u: sp.Matrix | None = None,
    extras: Mapping[str, Callable[..., Any]] | None = None,
    where: str,
    terms: LagrangianTerms | None = None,
) -> System:
    """Build the numeric :class:`System` of a symbolic model (eq. (1)).

    Parameters
    ----------
    model : SymbolicModel
        Closed forms; ``M`` None gives a model with ``dynamics`` None (A only). ``U``/``F`` None mean
        zero potential/dissipation.
    name, description : str
        Registry name and one line of description.
    coordinates : sequence of n str
        Names of q's components.
    domain : (n, 2) array
        Bounds of each coordinate.
    reference : (n,) array
        q*.
    actuation_coordinates : sympy.Matrix (m, 1) or None
        g(q) when known by construction (J_g = Aᵀ is *not* assumed: the synthesis verifies it);
        stored as ``model.y`` and lambdified as ``System.actuation_coordinates``.
    theta_u : sympy.Matrix (n - m, 1) or None
        The model's own choice of unactuated coordinates (Thm. 2), stored as ``model.theta_u``.
    extras : mapping or None
        Further model-specific callables.
    where : str
        Context for error messages.
    terms : LagrangianTerms or None
        The derived terms when already computed (e.g. by :func:`derive_terms` under
        :func:`within_model_budget`); derived here otherwise.

    Returns
    -------
    System
        With ``symbolic`` set to ``model`` (its ``y`` and ``theta_u`` filled in when given).
    """
    if terms is None:
        terms = derive_terms(model, where)
    n, m = model.A.shape
    model = _with_known_coordinates(model, actuation_coordinates, theta_u)
    y_fn = None if actuation_coordinates is None else lambdify_q(model.y, model, (m,))
    potential, potential_gradient, damping = _energy_functions(model, terms)
    return System(
        name=name,
        description=description,
        coordinates=tuple(coordinates),
        n_inputs=m,
        domain=np.asarray(domain, dtype=float).reshape(n, 2),
        reference=np.asarray(reference, dtype=float).reshape(n),
        actuation_matrix=lambdify_q(model.A, model, (n, m)),
        dynamics=_dynamics_function(model, terms, y_fn),
        potential=potential,
        potential_gradient=potential_gradient,
        damping_matrix=damping,
        actuation_coordinates=y_fn,
        symbolic=model,
        extras=dict(extras or {}),
    )


def check_mass_matrix(system: System, where: str, at: Array | None = None) -> None:
    """Raise ModelError if M at ``at`` (default q*) is not finite, symmetric and positive definite.

    Symmetry is tested to 1e-10 relative to max |M_ij|; definiteness on the Jacobi-scaled matrix
    (smallest eigenvalue of diag(M)^-½ M diag(M)^-½ above 1e-12), which does not depend on units.
    """
    if system.dynamics is None:
        return
    q = system.reference if at is None else np.asarray(at, dtype=float)
    M = system.dynamics(q, np.zeros(system.n)).M
    label = f"at q = {np.array2string(q, precision=6)}"
    if not np.all(np.isfinite(M)):
        raise ModelError(f"{where}: mass matrix is not finite {label}")
    scale = max(float(np.max(np.abs(M))), np.finfo(float).tiny)
    if np.max(np.abs(M - M.T)) > 1e-10 * scale:
        raise ModelError(f"{where}: mass matrix is not symmetric {label}:\n{M}")
    # Positive definiteness judged on the Jacobi-scaled matrix S M S, S = diag(M_ii^-1/2), so that badly
    # scaled units (r ~ 4e7 m next to an angle) do not read as singular.
    diag = np.diag(M)
    if np.any(diag <= 0.0):
        raise ModelError(
            f"{where}: mass matrix is singular or indefinite {label} (diagonal {diag}); it must be positive definite"
        )
    scaled = M / np.sqrt(np.outer(diag, diag))
    eig = np.linalg.eigvalsh((scaled + scaled.T) / 2)
    if eig[0] <= 1e-12:
        raise ModelError(
            f"{where}: mass matrix is singular or indefinite {label} (eigenvalues of the Jacobi-scaled "
            f"matrix {eig}); it must be positive definite"
        )

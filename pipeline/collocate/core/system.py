"""The one `System` contract shared by rigid, symbolic (YAML) and GVS soft-robot models.

Every stage, controller and the simulator talk to a model only through this object, so none of them
branches on the kind of model. A model is a Lagrangian system (eq. (1) of Pustina et al. 2024)

    M(q) q̈ + c(q, q̇) + ∂U/∂q + ∂F/∂q̇ = A(q) u,

with mass matrix M, Coriolis/centrifugal forces c, potential U (gravity + elasticity), Rayleigh
dissipation F and actuation matrix A. Units are SI; q is in the model's own generalized units.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any, Callable, Mapping, NamedTuple, Sequence

import numpy as np

if TYPE_CHECKING:  # annotations only: importing the System contract must not import sympy (start-up)
    import sympy as sp

Array = np.ndarray


class Dynamics(NamedTuple):
    """What the simulator needs at one state (q, q̇), from one call.

    Attributes
    ----------
    M : (n, n) array
        Mass matrix, symmetric positive definite.
    bias : (n,) array
        c(q, q̇) + ∂U/∂q + ∂F/∂q̇, so that M q̈ + bias = A u.
    A : (n, m) array
        Actuation matrix, eq. (1).
    y : (m,) array or None
        Actuation coordinates g(q) when the model knows them by construction (actuator lengths of
        thread-like actuators, eq. (20)); None otherwise.
    """

    M: Array
    bias: Array
    A: Array
    y: Array | None


@dataclass(frozen=True)
class SymbolicModel:
    """Closed-form expressions of a model, when it has them (analytic systems).

    Attributes
    ----------
    q : tuple of sympy.Symbol, length n
        Generalized coordinates.
    qdot : tuple of sympy.Symbol, length n
        Generalized velocities (named ``<coordinate>_dot``).
    parameters : mapping of sympy.Symbol to float
        Numerical values substituted before lambdifying.
    A : sympy.Matrix (n, m)
        Actuation matrix with parameters still symbolic.
    M, U, F : sympy.Matrix (n, n), sympy.Expr, sympy.Expr or None
        Mass matrix, potential energy and Rayleigh dissipation function; None when the model gives
        only A (check and synthesis need nothing else).
    y : sympy.Matrix (m, 1) or None
        Actuation coordinates the model knows by construction (e.g. tendon lengths); the synthesis
        still derives g from A and compares (they may differ by a constant).
    theta_u : sympy.Matrix (n - m, 1) or None
        The model's own choice of unactuated coordinates of Thm. 2 (default: eq. (11)).
    """

    q: tuple[sp.Symbol, ...]
    qdot: tuple[sp.Symbol, ...]
    parameters: Mapping[sp.Symbol, float]
    A: sp.Matrix
    M: sp.Matrix | None = None
    U: sp.Expr | None = None
    F: sp.Expr | None = None
    y: sp.Matrix | None = None
    theta_u: sp.Matrix | None = None


@dataclass(frozen=True)
class System:
    """A Lagrangian system with actuation matrix A(q): the contract every model fulfils.

    Attributes
    ----------
    name, description : str
        Registry name and one line for ``collocate systems``.
    coordinates : tuple of str, length n
        Names of q's components.
    n_inputs : int
        m, the number of inputs (columns of A).
    domain : (n, 2) array
        Lower and upper bound of each coordinate where numeric checks sample; where the model holds when
        ``watch_domain`` is true: a simulation whose q leaves it stops with status ``"left_domain"``.
    reference : (n,) array
        q*, the reference configuration: integration constant of g (g(q*) = 0 unless the model says
        otherwise) and default guess for inverses.
    actuation_matrix : callable q -> (n, m) array
        A(q).
    actuation_matrices : callable Q -> (k, n, m) array, or None
        A at a stack of configurations Q (k, n) in one call, equal bit for bit to ``actuation_matrix`` at each
        row (a GVS rod: its actuation points evaluated together), for the finite-difference check of eq. (4);
        None: ``actuation_matrix`` is called row by row.
    dynamics : callable (q, q̇) -> Dynamics, or None
        All terms of the equations of motion in one call; None for models that define only A(q)
        (enough for check and synthesize, not for simulation).
    potential : callable q -> float, or None
        U(q) in J.
    potential_gradient : callable q -> (n,) array, or None
        ∂U/∂q.
    potential_hessian : callable q -> (n, n) array, or None
        ∇²U(q), symmetric, when the model has it analytically (e.g. a GVS rod: K + gravity's Hessian from the
        recursive kinematics); None: :func:`collocate.theory.potential.potential_hessian` uses central
        differences of ∂U/∂q.
    potential_derivatives : callable q -> ((n,) array, (n, n) array), or None
        (∇U(q), ∇²U(q)) from one evaluation, when the model computes both in the same pass (a GVS rod: the
        gravity force is on the way of its Hessian's recursion), for the certificate's samples; None:
        ``potential_gradient`` and ``potential_hessian`` are called separately.
    input_stiffness : callable (q, u) -> (n, n) array, or None
        ∂(A(q) u)/∂q at fixed u (= Σ_i u_i ∇²y_i when A = ∇y), when known analytically; None: central
        differences of A(q) u (:func:`collocate.theory.potential.input_stiffness`).
    actuation_derivatives : callable q -> ((n, m) array, (m, n, n) array), or None
        (A(q), ∂a_i/∂q for each column a_i) from one evaluation, when known analytically (a GVS rod's actuation
        points: ∂a_i/∂q = ∇²y_i, symmetric); the certificate builds J_h and its curvature from it. None: A and
        ``input_stiffness`` are called separately.
    bias_velocity_jacobian : callable (q, q̇) -> (n, n) array, or None
        ∂bias/∂q̇ (= ∂c/∂q̇ + D for linear damping) when known analytically (e.g. the compiled GVS kernel), for the
        implicit solver's Jacobian; None: forward differences of ``dynamics`` in q̇.
    inverse_dynamics_jacobian : callable (q, q̇, q̈) -> (n, n) array, or None
        ∂(M(q) q̈ + bias(q, q̇))/∂q at fixed q̇, q̈ (the position Jacobian of the inverse dynamics) when known
        analytically (e.g. the compiled GVS kernel), for the implicit solver's Jacobian; None: the solver differences
        the right-hand side in q.
    actuation_jacobian : callable q -> (n, m, n) array, or None
        ∂A/∂q, entry [k, i, j] = ∂A_ki/∂q_j, when known analytically; with ``inverse_dynamics_jacobian`` it gives the
        solver's q columns (∂(A u)/∂q at fixed u and the controller's dependence on A(q) and θ̇_a = Aᵀq̇).
    damping_matrix : callable q -> (n, n) array, or None
        D(q) with dissipation F = ½ q̇ᵀ D(q) q̇ (linear Rayleigh damping).
    actuation_coordinates : callable q -> (m,) array, or None
        g(q) with J_g = Aᵀ when known by construction (e.g. actuator lengths); None when it has to be
        synthesized.
    symbolic : SymbolicModel or None
        Closed forms, for the symbolic paths of check and synthesis.
    extras : mapping of str to callable
        Optional model-specific outputs (e.g. ``"backbone"``: q -> (k, 3), ``"rod"``) used by plotting and
        tests; never needed by controllers, the simulator or the metrics.
    input_bounds : (m, 2) array or None
        Physical limits [u_min, u_max] of each input (units of u, ±inf for no limit), e.g. [0, inf) for
        a tendon, which can only pull; None: every input unbounded. Controllers intersect them with their
        own ``u_min``/``u_max`` (see :func:`collocate.control.laws.shared.input_limits`).
    tip_pose : callable q -> (4, 4) array, or None
        Pose of the end effector (homogeneous transform, m) at q, e.g. the tip of a soft rod; read for the
        simulated tip trajectory, the tip errors and Fig. 8. None: the model has no tip.
    poses_and_potentials : callable Q -> ((k, 4, 4) array, (k,) array), or None
        ``tip_pose`` and ``potential`` of every configuration of a stack Q (k, n) in one call, equal to them row by
        row: the tip and the energy the simulator records along a stored run (a soft rod: one chain of node poses
        of the whole stack serves both). None: ``tip_pose`` and ``potential`` per row.
    valid_state : callable q -> bool, or None
        False where q leaves the model's validity (e.g. a strain map's singular set): the simulator refuses
        such a q0 and stops a run that reaches one (status ``"invalid"``). None: every q is valid.
    watch_domain : bool
        True (default): ``domain`` is where the model holds (a rigid system's declared domain, e.g. a
        pendulum's angle range) and the simulator watches it. False: ``domain`` is only a sampling box (a
        soft rod's, sized by a bending angle) and ``valid_state`` alone says where the model holds.
    periodic : tuple of (int, float) pairs
        Angle coordinates (index, period; 2π unless the model says otherwise): q and q + period e_k are the
        same configuration. ``h_inverse`` wraps them into the domain. Empty: no coordinate is an angle.
    """

    name: str
    description: str
    coordinates: tuple[str, ...]
    n_inputs: int
    domain: Array
    reference: Array
    actuation_matrix: Callable[[Array], Array]
    actuation_matrices: Callable[[Array], Array] | None = None
    dynamics: Callable[[Array, Array], Dynamics] | None = None
    potential: Callable[[Array], float] | None = None
    potential_gradient: Callable[[Array], Array] | None = None
    potential_hessian: Callable[[Array], Array] | None = None
    potential_derivatives: Callable[[Array], tuple[Array, Array]] | None = None
    input_stiffness: Callable[[Array, Array], Array] | None = None
    actuation_derivatives: Callable[[Array], tuple[Array, Array]] | None = None
    bias_velocity_jacobian: Callable[[Array, Array], Array] | None = None
    inverse_dynamics_jacobian: Callable[[Array, Array, Array], Array] | None = None
    actuation_jacobian: Callable[[Array], Array] | None = None
    damping_matrix: Callable[[Array], Array] | None = None
    actuation_coordinates: Callable[[Array], Array] | None = None
    symbolic: SymbolicModel | None = None
    extras: Mapping[str, Callable[..., Any]] = field(default_factory=dict)
    input_bounds: Array | None = None
    tip_pose: Callable[[Array], Array] | None = None
    valid_state: Callable[[Array], bool] | None = None
    watch_domain: bool = True
    periodic: tuple[tuple[int, float], ...] = ()
    poses_and_potentials: Callable[[Array], tuple[Array, Array]] | None = None

    @property
    def n(self) -> int:
        """Number of generalized coordinates."""
        return len(self.coordinates)

    @property
    def m(self) -> int:
        """Number of inputs."""
        return self.n_inputs


class ModelError(ValueError):
    """A model description is inconsistent (shapes, domain, mass matrix...). Message says where."""


def parse_periodic(spec: Any, coordinates: Sequence[str], where: str) -> tuple[tuple[int, float], ...]:
    """The angle coordinates of a config's ``periodic`` key: a list of coordinate names (period 2π) or a
    mapping name → period (a positive number), as (index, period) pairs in coordinate order.

    Raises
    ------
    ModelError
        Not a list or mapping, an unknown or repeated name, a period that is not a positive finite number.
    """
    if spec is None:
        return ()
    if isinstance(spec, Mapping):
        items = list(spec.items())
    elif isinstance(spec, (list, tuple)):
        items = [(name, 2.0 * np.pi) for name in spec]
    else:
        raise ModelError(f"{where}: periodic must be a list of coordinate names or a mapping name: period")
    out: dict[int, float] = {}
    for name, period in items:
        if name not in coordinates or list(coordinates).index(name) in out:
            raise ModelError(f"{where}: periodic: {name!r} is not a coordinate ({', '.join(coordinates)}) "
                             "or is listed twice")
        try:
            value = float(period)
        except (TypeError, ValueError):
            value = np.nan
        if not (np.isfinite(value) and value > 0):
            raise ModelError(f"{where}: periodic.{name}: the period must be a positive number, got {period!r}")
        out[list(coordinates).index(name)] = value
    return tuple(sorted(out.items()))


def parse_input_bounds(spec: Any, m: int, where: str) -> Array:
    """Input bounds (m, 2) from a config list of m pairs ``[lower, upper]`` (null: no limit on that side).

    Parameters
    ----------
    spec : list of m pairs
        E.g. ``[[0, null], [null, null]]`` (first input ≥ 0, second free).
    m : int
        Number of inputs.
    where : str
        File / field for error messages.

    Returns
    -------
    (m, 2) array
        Lower and upper bounds, −inf / +inf where null.

    Raises
    ------
    ModelError
        Wrong length, a pair that is not two numbers or nulls, NaN, or lower > upper.
    """
    if isinstance(spec, str) or not isinstance(spec, (list, tuple)) or len(spec) != m:
        raise ModelError(f"{where}: input_bounds must be a list of {m} pairs [lower, upper] (null: no limit)")
    out = np.empty((m, 2))
    for j, pair in enumerate(spec):
        if isinstance(pair, str) or not isinstance(pair, (list, tuple)) or len(pair) != 2:
            raise ModelError(f"{where}: input_bounds[{j}] must be [lower, upper], got {pair!r}")
        for k, (v, inf) in enumerate(zip(pair, (-np.inf, np.inf))):
            try:
                out[j, k] = inf if v is None else float(v)
            except (TypeError, ValueError):
                raise ModelError(f"{where}: input_bounds[{j}][{k}] must be a number or null, got {v!r}") from None
        if np.isnan(out[j]).any() or out[j, 0] > out[j, 1]:
            raise ModelError(f"{where}: input_bounds[{j}] = {pair!r} needs lower ≤ upper")
    out.setflags(write=False)
    return out

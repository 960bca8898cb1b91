"""Contract between targets, gains, controllers and the simulator (Sec. VII, Cor. 2).

A controller is a small callable built by a registered factory; it sees only a :class:`Measurement`
(which the simulator assembles from one `System.dynamics` call) and its own integral state z, so it
never depends on whether the model is rigid, symbolic or a soft rod.
"""

from __future__ import annotations

import bisect

from dataclasses import dataclass, field
from typing import NamedTuple, Protocol, Sequence

import numpy as np

from collocate.core.stored import STACK, stored

Array = np.ndarray


@dataclass(frozen=True)
class Target:
    """One set point of a step schedule.

    Attributes
    ----------
    t_start : float
        Time (s) from which this target is active.
    theta_ad : (m,) array
        Desired actuation coordinates θ_ad (units of y, e.g. m of tendon length).
    theta_ud : (n - m,) array
        θ_ud solving ∂U_θ(θ_ad, θ_u)/∂θ_u = 0 (empty when m ≥ n).
    q_d : (n,) array
        The equilibrium configuration h⁻¹(θ_ad, θ_ud).
    u_ff : (m,) array
        Feedforward ∂U_θ/∂θ_a at (θ_ad, θ_ud), eq. (23): the input holding the equilibrium.
    kind : {"theta_a", "q_d", "u"}
        How the step was given (:func:`collocate.control.targets.make_target`).
    q_requested : (n,) array or None
        The configuration requested by a ``q_d`` step (the reference of the q-space PD+ (25)); None otherwise.
    u_requested : (m,) array or None
        The inputs requested by a ``u`` step; None otherwise.
    equilibrium_residual : float or None
        :func:`collocate.theory.equilibria.range_residual` at the requested configuration (``q_d`` steps) or
        at q_d (others): the relative part of ∇U outside range A, 0 for an exact equilibrium; None when not
        computed (the certificate computes it then).
    """

    t_start: float = stored("(T,) time from which each target is active", "s")
    theta_ad: Array = stored("(T, m) desired actuation coordinates θ_ad", "units of y")
    theta_ud: Array = stored("(T, n − m) θ_ud of the equilibrium (empty when m ≥ n)", "units of θ_u")
    q_d: Array = stored("(T, n) the equilibrium h⁻¹(θ_ad, θ_ud)", "model units")
    u_ff: Array = stored("(T, m) the holding input ∂U_θ/∂θ_a there, eq. (23)", "input units")
    kind: str = stored("(T,) how each step was given: theta_a, q_d or u", default="theta_a")
    q_requested: Array | None = stored("(T, n) the q_d of a q_d step (NaN rows for other steps)", "model units",
                                       default=None, like="q_d")
    u_requested: Array | None = stored("(T, m) the u of a u step (NaN rows for other steps)", "input units",
                                       default=None, like="u_ff")
    equilibrium_residual: float | None = stored("(T,) relative part of ∇U outside range A at the requested q_d",
                                                default=None)


def active_index(starts: Sequence[float] | Array, t: float | Array) -> int | Array:
    """Index of the step active at time(s) t of a schedule with sorted start times ``starts``.

    The step i with starts[i] ≤ t < starts[i + 1] (a step is active from its own start on); 0 before the
    first start. A scalar t gives an int, an array of times an int array of the same shape.
    """
    if isinstance(t, float) or np.ndim(t) == 0:  # the controllers' right-hand side path: bisect, no array
        return max(0, bisect.bisect_right(starts, float(t)) - 1)
    return np.maximum(0, np.searchsorted(np.asarray(starts, dtype=float), t, side="right") - 1)


@dataclass(frozen=True)
class Schedule:
    """Step targets, sorted by start time; the first starts at t = 0."""

    targets: tuple[Target, ...] = field(metadata={STACK: True})

    @property
    def starts(self) -> tuple[float, ...]:
        """Start time (s) of each target."""
        return tuple(float(tg.t_start) for tg in self.targets)

    def index(self, t: float) -> int:
        """Index of the target active at time t."""
        return int(active_index(self.starts, t))

    def active(self, t: float) -> Target:
        """The target active at time t."""
        return self.targets[self.index(t)]


@dataclass(frozen=True)
class Gains:
    """Controller gains (SI units of the actuation coordinates).

    Attributes
    ----------
    K_P, K_D, K_I : (m, m) arrays
        Proportional, derivative and integral gains of (23)-(24) (N/m, N s/m, N/(m s) for tendons).
    gamma : float
        γ of the saturated integral of (24).
    k_P, k_D : float
        Scalar gains of the q-space PD+ (25).
    """

    K_P: Array = stored("(m, m) proportional gain of (23)-(24)", "input units per unit of y")
    K_D: Array = stored("(m, m) derivative gain of (23)-(24)", "input units per unit of y/s")
    K_I: Array = stored("(m, m) integral gain of (24)", "input units per unit of y s")
    gamma: float = stored("γ of the saturated integral of (24)")
    k_P: float = stored("scalar proportional gain of the q-space PD+ (25)")
    k_D: float = stored("scalar derivative gain of the q-space PD+ (25)")


class Measurement(NamedTuple):
    """What a controller may read at time t (all from one dynamics evaluation).

    Attributes
    ----------
    t : float
    q, qdot : (n,) arrays
    theta_a : (m,) array
        Actuation coordinates θ_a = g(q) (closed form, quadrature or online integral of ẏ = Aᵀq̇); empty in
        the open-loop front end (:func:`collocate.sim.open_loop.integrate`), whose inputs read none.
    theta_a_dot : (m,) array
        θ̇_a = Aᵀ(q) q̇.
    A : (n, m) array
        A(q).
    """

    t: float
    q: Array
    qdot: Array
    theta_a: Array
    theta_a_dot: Array
    A: Array


class ControllerDerivatives(NamedTuple):
    """∂u and ∂ż of a controller at one measurement with respect to q̇ (directly, at fixed A), θ_a, θ̇_a and z,
    and optionally q and A themselves.

    The simulator's analytic Jacobian (:meth:`collocate.sim.closed_loop.ClosedLoop.jacobian_analytic`) chains
    them with θ̇_a = Aᵀq̇. Shapes: ``du_*`` (m, ·), ``dzd_*`` (n_z, ·) with · = n (q̇, q), m (θ_a, θ̇_a), n_z (z);
    ``du_dA`` (m, n, m) and ``dzd_dA`` (n_z, n, m), entry [i, k, l] = ∂u_i/∂A_kl. The q and A parts are the direct
    dependence, at fixed θ_a and θ̇_a (e.g. (25)'s k_P(q_d − q) and Aᵀ(q)); None (a law that does not give them):
    the simulator differences the right-hand side in q instead, which needs no knowledge of the law.
    """

    du_dqdot: Array
    du_dtheta: Array
    du_dtheta_dot: Array
    du_dz: Array
    dzd_dqdot: Array
    dzd_dtheta: Array
    dzd_dtheta_dot: Array
    dzd_dz: Array
    du_dq: Array | None = None
    du_dA: Array | None = None
    dzd_dq: Array | None = None
    dzd_dA: Array | None = None


class Controller(Protocol):
    """u = controller(meas, z) with integral state z of dimension ``n_z`` and ż returned alongside.

    A law may also have ``derivatives(meas, z) -> ControllerDerivatives | None`` (exact derivatives for the
    implicit solver's Jacobian; None or absent: the simulator differences the law itself).

    A law with a Lyapunov function also has ``lyapunov(meas, z, energy) -> float | None``: V at the state the
    measurement was taken in, given the system's energy H = ½ q̇ᵀMq̇ + U there (J); the simulator reports
    it along the run (``SimResult.lyapunov``) for any law that has one (e.g. the PD+ (23),
    :class:`collocate.control.laws.pd_plus.PDPlus`), without knowing which law it is.
    """

    name: str
    n_z: int

    def __call__(self, meas: Measurement, z: Array) -> tuple[Array, Array]:
        """Input u (m,) and ż (n_z,)."""
        ...

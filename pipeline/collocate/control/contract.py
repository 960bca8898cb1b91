"""Contract between targets, gains, controllers and the simulator (Sec. VII, Cor. 2).

A controller is a small callable built by a registered factory; it sees only a :class:`Measurement`
(which the simulator assembles from one `System.dynamics` call) and its own integral state z, so it
never depends on whether the model is rigid, symbolic or a soft rod.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import NamedTuple, Protocol

import numpy as np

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
    """

    t_start: float
    theta_ad: Array
    theta_ud: Array
    q_d: Array
    u_ff: Array


@dataclass(frozen=True)
class Schedule:
    """Step targets, sorted by start time; the first starts at t = 0."""

    targets: tuple[Target, ...]

    def index(self, t: float) -> int:
        """Index of the target active at time t."""
        starts = [tg.t_start for tg in self.targets]
        return max(0, int(np.searchsorted(starts, t, side="right")) - 1)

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

    K_P: Array
    K_D: Array
    K_I: Array
    gamma: float
    k_P: float
    k_D: float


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


class Controller(Protocol):
    """u = controller(meas, z) with integral state z of dimension ``n_z`` and ż returned alongside.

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

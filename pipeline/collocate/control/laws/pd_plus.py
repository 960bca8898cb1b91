"""PD+ with feedforward in actuation coordinates, eq. (23), and its Lyapunov function (Cor. 2)."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from collocate.control.contract import ControllerDerivatives, Gains, Measurement, Schedule
from collocate.control.laws.shared import (EMPTY, InputLimits, LimitSettings, Scheduled, derivatives, frozen,
                                           register_controller, stacked)
from collocate.core.system import System

Array = np.ndarray


@dataclass(frozen=True)
class PDPlus(Scheduled):
    """PD+ with feedforward in actuation coordinates, eq. (23): u = u_ff + K_P(θ_ad − θ_a) − K_D θ̇_a.

    Attributes
    ----------
    theta_ad, u_ff : (T, m) arrays
        Per target.
    K_P, K_D : (m, m) arrays
    limits : InputLimits
    """

    theta_ad: Array = field(repr=False)
    u_ff: Array = field(repr=False)
    K_P: Array = field(repr=False)
    K_D: Array = field(repr=False)
    limits: InputLimits
    name: str = "pd_plus"
    n_z: int = 0
    z0: Array = field(repr=False, default_factory=lambda: EMPTY)

    def __call__(self, meas: Measurement, z: Array) -> tuple[Array, Array]:
        i = self.index(meas.t)
        u = self.u_ff[i] + self.K_P @ (self.theta_ad[i] - meas.theta_a) - self.K_D @ meas.theta_a_dot
        return self.limits.apply(u), EMPTY

    def derivatives(self, meas: Measurement, z: Array) -> ControllerDerivatives:
        """Exact ∂u of (23): ∂u/∂θ_a = −S K_P, ∂u/∂θ̇_a = −S K_D with S = diag(clip slope)."""
        i = self.index(meas.t)
        S = self.limits.slope(self.u_ff[i] + self.K_P @ (self.theta_ad[i] - meas.theta_a)
                              - self.K_D @ meas.theta_a_dot)[:, None]
        return derivatives(S.size, meas.qdot.size, 0, du_dtheta=-S * self.K_P, du_dtheta_dot=-S * self.K_D)

    def lyapunov(self, meas: Measurement, z: Array, energy: float) -> float:
        """V = H − u_ffᵀ(θ_a − θ_ad) + ½ θ̃_aᵀK_P θ̃_a (J), θ̃_a = θ_ad − θ_a, with the active target's θ_ad
        and u_ff: V̇ = −q̇ᵀDq̇ − θ̇_aᵀK_Dθ̇_a ≤ 0 between target steps (Cor. 2; the potential part is
        :func:`collocate.control.lyapunov.shaped_potential`); it jumps at target steps."""
        i = self.index(meas.t)
        e = self.theta_ad[i] - meas.theta_a
        return float(energy + self.u_ff[i] @ e + 0.5 * e @ self.K_P @ e)


@register_controller("pd_plus")
def pd_plus(settings: LimitSettings, system: System, schedule: Schedule, gains: Gains) -> PDPlus:
    """PD+ with feedforward (23); needs the schedule's u_ff (from the model, computed once per target)."""
    return PDPlus(
        starts=schedule.starts, theta_ad=frozen(stacked(schedule, "theta_ad")),
        u_ff=frozen(stacked(schedule, "u_ff")), K_P=frozen(gains.K_P), K_D=frozen(gains.K_D),
        limits=settings.limits(system),
    )


__all__ = ["PDPlus", "pd_plus"]

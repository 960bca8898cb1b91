"""PD+ in configuration space, eq. (25) (the paper's baseline).

Config key besides the common ones (:mod:`collocate.control.laws.shared`):

``reference`` (``pd_plus_q``)
    ``"requested"`` (default): the configuration a ``q_d`` schedule step asked for
    (:attr:`collocate.control.contract.Target.q_requested`, as in the paper's Sec. VII), the equilibrium
    q_d of the target otherwise; ``"equilibrium"``: always the target's q_d.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Mapping

import numpy as np

from collocate.control.contract import ControllerDerivatives, Gains, Measurement, Schedule
from collocate.control.laws.shared import (EMPTY, InputLimits, LimitSettings, Scheduled, derivatives, frozen,
                                           register_controller)
from collocate.core.settings import ConfigError, to_plain
from collocate.core.system import System
from collocate.theory.potential import actuation_matrix, potential_gradient

Array = np.ndarray

#: The choices of ``reference``: the configuration a q_d step asked for, or the target's equilibrium.
REFERENCES: tuple[str, ...] = ("requested", "equilibrium")


@dataclass(frozen=True)
class PDPlusQ(Scheduled):
    """PD+ in configuration space, eq. (25):

        u = −A⁺(q_d) (∂L_q(q_d, 0)/∂q)ᵀ + Aᵀ(q)[k_P(q_d − q) − k_D q̇]
          =  A⁺(q_d) ∇U(q_d)           + Aᵀ(q)[k_P(q_d − q) − k_D q̇]

    (L = T − U, so ∂L/∂q = −∂U/∂q at rest). A(q) is the measured one; A⁺(q_d)∇U(q_d) is precomputed.

    Attributes
    ----------
    q_d : (T, n) array
    u_ff : (T, m) array
        A⁺(q_d)∇U(q_d) per target.
    k_P, k_D : float
    """

    q_d: Array = field(repr=False)
    u_ff: Array = field(repr=False)
    k_P: float
    k_D: float
    limits: InputLimits
    name: str = "pd_plus_q"
    n_z: int = 0
    z0: Array = field(repr=False, default_factory=lambda: EMPTY)

    def __call__(self, meas: Measurement, z: Array) -> tuple[Array, Array]:
        i = self.index(meas.t)
        u = self.u_ff[i] + meas.A.T @ (self.k_P * (self.q_d[i] - meas.q) - self.k_D * meas.qdot)
        return self.limits.apply(u), EMPTY

    def derivatives(self, meas: Measurement, z: Array) -> ControllerDerivatives:
        """Exact ∂u of (25) with S = diag(clip slope) and w = k_P(q_d − q) − k_D q̇: in q̇ and q at fixed A,
        −k_D S Aᵀ and −k_P S Aᵀ; in A, ∂u_i/∂A_kl = S_i δ_il w_k."""
        i = self.index(meas.t)
        w = self.k_P * (self.q_d[i] - meas.q) - self.k_D * meas.qdot
        S = self.limits.slope(self.u_ff[i] + meas.A.T @ w)
        SA = S[:, None] * meas.A.T
        du_dA = np.zeros((S.size, w.size, S.size))
        du_dA[np.arange(S.size), :, np.arange(S.size)] = S[:, None] * w
        return derivatives(S.size, meas.qdot.size, 0, du_dqdot=-self.k_D * SA, du_dq=-self.k_P * SA, du_dA=du_dA)


@dataclass(frozen=True)
class PDPlusQSettings:
    """The ``pd_plus_q`` config section, typed: its limits and ``reference`` ("requested" or "equilibrium")."""

    limits: LimitSettings
    reference: str = "requested"

    @classmethod
    def parse(cls, cfg: Mapping[str, Any], where: str = "controller") -> PDPlusQSettings:
        """The settings of a ``pd_plus_q`` section; a bad ``reference`` is a ConfigError."""
        cfg = to_plain(cfg)
        ref = str(cfg.get("reference", "requested"))
        if ref not in REFERENCES:
            raise ConfigError(f"pd_plus_q: reference must be 'requested' or 'equilibrium', got {ref!r}")
        return cls(LimitSettings.parse(cfg, where), ref)


@register_controller("pd_plus_q", settings=PDPlusQSettings.parse)
def pd_plus_q(settings: PDPlusQSettings, system: System, schedule: Schedule, gains: Gains) -> PDPlusQ:
    """q-space PD+ (25); A⁺(q_d)∇U(q_d) once per target."""
    qs = []
    for tg in schedule.targets:
        q_req = tg.q_requested
        requested = settings.reference == "requested" and q_req is not None
        qs.append(np.asarray(q_req if requested else tg.q_d, dtype=float))
    u_ff = [np.linalg.pinv(actuation_matrix(system, q)) @ potential_gradient(system, q) for q in qs]
    return PDPlusQ(
        starts=schedule.starts, q_d=frozen(np.stack(qs)), u_ff=frozen(np.stack(u_ff)),
        k_P=float(gains.k_P), k_D=float(gains.k_D), limits=settings.limits.limits(system),
    )


__all__ = ["PDPlusQ", "PDPlusQSettings", "REFERENCES", "pd_plus_q"]

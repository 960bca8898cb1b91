"""P-satI-D, eq. (24), with optional conditional integration (anti-windup).

Config keys besides the common ones (:mod:`collocate.control.laws.shared`):

``anti_windup``, ``anti_windup_band`` (``p_sati_d``)
    ``none`` (default, the paper's law: the integral keeps integrating tanh(θ̃_a) while saturated) or
    ``clamp`` (conditional integration, see :class:`PSatID`); the band (units of u, null: 1e-3 max(1, |limit|))
    over which the integration is switched off.
``z0`` (``p_sati_d``)
    Initial integral state: omitted/null → 0; a scalar or list of m numbers; ``"feedforward"`` →
    z0 = γ K_I⁻¹ u_ff of the first target (the integral starts at the holding input).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Mapping

import numpy as np

from collocate.control.contract import ControllerDerivatives, Gains, Measurement, Schedule
from collocate.control.laws.shared import (EMPTY, InputLimits, Scheduled, derivatives, frozen, limits_from_config,
                                           register_controller, stacked)
from collocate.core.settings import ConfigError, config_vector, to_plain
from collocate.core.system import System

Array = np.ndarray


#: Anti-windup modes of the P-satI-D (24) (``controller.anti_windup``).
ANTI_WINDUP: tuple[str, ...] = ("none", "clamp")


@dataclass(frozen=True)
class PSatID(Scheduled):
    """P-satI-D, eq. (24), in the paper's form

        u = K_P θ̃_a − K_D θ̇_a + (K_I/γ) z,   ż = tanh(θ̃_a),   θ̃_a = θ_ad − θ_a,

    i.e. z = ∫₀ᵗ tanh(θ̃_a) (n_z = m). No model term: at steady state (K_I/γ) z equals the holding input.

    Attributes
    ----------
    theta_ad : (T, m) array
    K_P, K_D : (m, m) arrays
    K_I_over_gamma : (m, m) array
        K_I / γ.
    z0 : (m,) array
        Initial integral state.
    anti_windup : {"none", "clamp"}
        "none": the paper's law, z integrates tanh(θ̃_a) whatever the limits do. "clamp": conditional
        integration, ż_j = 0 while input j is saturated (its unclipped value beyond a limit by more than
        the band) and the integral term's rate ((K_I/γ) tanh(θ̃_a))_j pushes it further out; across the
        band ż_j is scaled linearly from 1 to 0. A hard switch would make the right-hand side
        discontinuous and chatter where the unclipped input sits on the limit (BDF then fails with
        "Required step size is less than spacing between numbers", measured on the 1-DOF test system);
        the band makes it Lipschitz. Component j of z is paired with input j, exact for a diagonal K_I
        (the shipped gains). Learned from Åström & Hägglund, "Advanced PID Control" (2006), Sec. 3.5
        (conditional integration); no code copied.
    band_lower, band_upper : (m,) arrays
        Width of the band beyond each limit (units of u): ``anti_windup_band`` or 1e-3 max(1, |limit|).
    """

    theta_ad: Array = field(repr=False)
    K_P: Array = field(repr=False)
    K_D: Array = field(repr=False)
    K_I_over_gamma: Array = field(repr=False)
    limits: InputLimits
    name: str = "p_sati_d"
    n_z: int = 0
    z0: Array = field(repr=False, default_factory=lambda: EMPTY)
    anti_windup: str = "none"
    band_lower: Array = field(repr=False, default_factory=lambda: EMPTY)
    band_upper: Array = field(repr=False, default_factory=lambda: EMPTY)

    def __call__(self, meas: Measurement, z: Array) -> tuple[Array, Array]:
        e = self.theta_ad[self.index(meas.t)] - meas.theta_a
        u_raw = self.K_P @ e - self.K_D @ meas.theta_a_dot + self.K_I_over_gamma @ z
        u = self.limits.apply(u_raw)
        zd = np.tanh(e)
        if self.anti_windup == "clamp" and not (self.limits.lower is None and self.limits.upper is None):
            lo, hi = self.limits.bounds(u.size)
            push = self.K_I_over_gamma @ zd  # rate of the integral term of each input
            # gate ρ ∈ [0, 1]: 1 inside the limits, falling linearly to 0 over the band beyond a limit the
            # integral pushes against (continuous, so the stiff solver needs no switching logic)
            up = np.clip((hi + self.band_upper - u_raw) / self.band_upper, 0.0, 1.0)
            down = np.clip((u_raw - (lo - self.band_lower)) / self.band_lower, 0.0, 1.0)
            zd = zd * np.where(push > 0, up, np.where(push < 0, down, 1.0))
        return u, zd

    def derivatives(self, meas: Measurement, z: Array) -> ControllerDerivatives | None:
        """Exact ∂(u, ż) of (24): S = diag(clip slope), ∂u/∂θ_a = −S K_P, ∂u/∂θ̇_a = −S K_D, ∂u/∂z = S K_I/γ,
        ∂ż/∂θ_a = −diag(1 − tanh² θ̃_a); None with ``clamp`` anti-windup (its gate: the simulator differences)."""
        if self.anti_windup == "clamp" and not (self.limits.lower is None and self.limits.upper is None):
            return None
        e = self.theta_ad[self.index(meas.t)] - meas.theta_a
        u_raw = self.K_P @ e - self.K_D @ meas.theta_a_dot + self.K_I_over_gamma @ z
        S = self.limits.slope(u_raw)[:, None]
        m, n = e.size, meas.qdot.size
        return derivatives(m, n, self.n_z, du_dtheta=-S * self.K_P, du_dtheta_dot=-S * self.K_D,
                           du_dz=S * self.K_I_over_gamma, dzd_dtheta=-np.diag(1.0 - np.tanh(e) ** 2))


@register_controller("p_sati_d")
def p_sati_d(cfg: Mapping[str, Any], system: System, schedule: Schedule, gains: Gains) -> PSatID:
    """P-satI-D (24) (model-free law; the schedule supplies θ_ad only, u_ff only for ``z0: feedforward``)."""
    cfg = to_plain(cfg)
    m = system.m
    z0_cfg = cfg.get("z0")
    if z0_cfg is None:
        z0 = np.zeros(m)
    elif isinstance(z0_cfg, str) and z0_cfg == "feedforward":
        z0 = gains.gamma * np.linalg.solve(gains.K_I, np.asarray(schedule.targets[0].u_ff, dtype=float))
    else:
        z0 = np.full(m, float(z0_cfg)) if np.ndim(z0_cfg) == 0 else config_vector(z0_cfg, m, "z0")
    anti_windup = str(cfg.get("anti_windup") or "none")
    if anti_windup not in ANTI_WINDUP:
        raise ConfigError(f"controller.anti_windup must be one of {', '.join(ANTI_WINDUP)}, got {anti_windup!r}")
    limits = limits_from_config(cfg, system)
    lo, hi = limits.bounds(m)
    band_cfg = cfg.get("anti_windup_band")
    if band_cfg is not None and not float(band_cfg) > 0:
        raise ConfigError(f"controller.anti_windup_band must be > 0 (units of u), got {band_cfg!r}")

    def band(limit: Array) -> Array:
        if band_cfg is not None:
            return np.full(m, float(band_cfg))
        return 1e-3 * np.maximum(1.0, np.where(np.isfinite(limit), np.abs(limit), 1.0))

    return PSatID(
        starts=schedule.starts, theta_ad=frozen(stacked(schedule, "theta_ad")), K_P=frozen(gains.K_P),
        K_D=frozen(gains.K_D), K_I_over_gamma=frozen(np.asarray(gains.K_I, dtype=float) / gains.gamma),
        limits=limits, n_z=m, z0=frozen(z0), anti_windup=anti_windup, band_lower=frozen(band(lo)),
        band_upper=frozen(band(hi)),
    )


__all__ = ["ANTI_WINDUP", "PSatID", "p_sati_d"]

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
from collocate.control.laws.shared import (EMPTY, InputLimits, LimitSettings, Scheduled, derivatives, frozen,
                                           register_controller, stacked)
from collocate.core.settings import ConfigError, config_numbers, sized, to_plain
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


@dataclass(frozen=True)
class PSatIDSettings:
    """The ``p_sati_d`` config section, typed (gains are :mod:`collocate.control.gain_spec`'s).

    Attributes
    ----------
    limits : LimitSettings
    z0 : None, "feedforward", float or tuple of float
        Initial integral state: 0, γ K_I⁻¹ u_ff of the first target, or a scalar / m numbers.
    anti_windup : {"none", "clamp"}
    anti_windup_band : float or None
        Band beyond a limit over which ``clamp`` fades the integration out (units of u; None: 1e-3 max(1, |limit|)).
    """

    limits: LimitSettings
    z0: str | float | tuple[float, ...] | None = None
    anti_windup: str = "none"
    anti_windup_band: float | None = None

    @classmethod
    def parse(cls, cfg: Mapping[str, Any], where: str = "controller") -> PSatIDSettings:
        """The settings of a ``p_sati_d`` section; a bad value is a ConfigError naming ``where.key``."""
        cfg = to_plain(cfg)
        z0 = cfg.get("z0")
        if z0 is not None and z0 != "feedforward":
            z0 = config_numbers(z0, f"{where}.z0")
        anti_windup = str(cfg.get("anti_windup") or "none")
        if anti_windup not in ANTI_WINDUP:
            raise ConfigError(f"{where}.anti_windup must be one of {', '.join(ANTI_WINDUP)}, got {anti_windup!r}")
        band = cfg.get("anti_windup_band")
        if band is not None:
            band = config_numbers(band, f"{where}.anti_windup_band")
            if not isinstance(band, float) or not band > 0:
                raise ConfigError(f"{where}.anti_windup_band must be > 0 (units of u), got {cfg['anti_windup_band']!r}")
        return cls(LimitSettings.parse(cfg, where), z0, anti_windup, band)


def _z0(settings: PSatIDSettings, m: int, schedule: Schedule, gains: Gains) -> Array:
    """The initial integral state: 0, the first target's holding input (γ K_I⁻¹ u_ff) or the configured values."""
    if settings.z0 is None:
        return np.zeros(m)
    if settings.z0 == "feedforward":
        return gains.gamma * np.linalg.solve(gains.K_I, np.asarray(schedule.targets[0].u_ff, dtype=float))
    return sized(settings.z0, m, "z0")  # type: ignore[arg-type]


@register_controller("p_sati_d", settings=PSatIDSettings.parse)
def p_sati_d(settings: PSatIDSettings, system: System, schedule: Schedule, gains: Gains) -> PSatID:
    """P-satI-D (24) (model-free law; the schedule supplies θ_ad only, u_ff only for ``z0: feedforward``)."""
    m = system.m
    limits = settings.limits.limits(system)
    lo, hi = limits.bounds(m)

    def band(limit: Array) -> Array:
        if settings.anti_windup_band is not None:
            return np.full(m, settings.anti_windup_band)
        return 1e-3 * np.maximum(1.0, np.where(np.isfinite(limit), np.abs(limit), 1.0))

    return PSatID(
        starts=schedule.starts, theta_ad=frozen(stacked(schedule, "theta_ad")), K_P=frozen(gains.K_P),
        K_D=frozen(gains.K_D), K_I_over_gamma=frozen(np.asarray(gains.K_I, dtype=float) / gains.gamma),
        limits=limits, n_z=m, z0=frozen(_z0(settings, m, schedule, gains)), anti_windup=settings.anti_windup,
        band_lower=frozen(band(lo)), band_upper=frozen(band(hi)),
    )


__all__ = ["ANTI_WINDUP", "PSatID", "PSatIDSettings", "p_sati_d"]

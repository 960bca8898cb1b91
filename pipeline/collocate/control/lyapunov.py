"""The closed-loop potential of the PD+ (23), whose sum with the kinetic energy is its Lyapunov function."""

from __future__ import annotations

import numpy as np

from collocate.control.contract import Target
from collocate.core.settings import ConfigError
from collocate.core.system import System
from collocate.theory.potential import CoordinatesLike

Array = np.ndarray


def shaped_potential(system: System, coords: CoordinatesLike, target: Target, K_P: Array, q: Array) -> float:
    """U_cl(q) = U(q) − u_ffᵀ(θ_a − θ_ad) + ½ θ̃_aᵀ K_P θ̃_a, θ_a = g(q) (J).

    V = ½ q̇ᵀM q̇ + U_cl satisfies V̇ = −q̇ᵀDq̇ − θ̇_aᵀK_Dθ̇_a under the PD+ (23) (power balance, with
    q̇ᵀ(½Ṁq̇ − c) = 0).
    """
    if system.potential is None:
        raise ConfigError(f"system {system.name!r} has no potential U(q)")
    theta_a = np.asarray(coords.y(q), dtype=float)[: system.m]
    e = target.theta_ad - theta_a
    return float(system.potential(np.asarray(q, dtype=float))) + float(target.u_ff @ e) + 0.5 * float(e @ K_P @ e)

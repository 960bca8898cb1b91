"""The gains of the controllers as configured (eqs. (23)–(25)): parsing and the ``auto`` rule of K_P (Cor. 2)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Mapping

import numpy as np

from collocate.control.contract import Gains
from collocate.core.numeric import lambda_min
from collocate.core.settings import ConfigError, to_plain

Array = np.ndarray


#: Keys of the gains config read by :func:`parse_gains` (others are ignored: the config may be the whole
#: controller group).
GAIN_KEYS: tuple[str, ...] = ("k_p", "k_d", "k_i", "gamma", "k_p_q", "k_d_q", "auto_margin")


def _matrix_gain(value: Any, m: int, name: str) -> Array:
    """Scalar → value·I_m, list of m → diag, m×m nested list → matrix."""
    arr = np.asarray(value, dtype=float)
    if arr.ndim == 0:
        return float(arr) * np.eye(m)
    if arr.shape == (m,):
        return np.diag(arr)
    if arr.shape == (m, m):
        return arr.copy()
    raise ConfigError(f"gain {name}: expected a scalar, {m} diagonal entries or an {m}x{m} matrix, got shape {arr.shape}")


@dataclass(frozen=True)
class GainSpec:
    """Parsed gains config (before ``auto`` is resolved).

    Attributes
    ----------
    K_P : (m, m) array or None
        None for ``k_p: auto``.
    K_D, K_I : (m, m) arrays
    gamma : float
    k_P_q, k_D_q : float or None
        Scalar gains of (25); None means "derive" (k_P_q = λ_min(K_P), k_D_q = λ_min(K_D)).
    auto_margin : float
        Relative margin of the auto rule (see :func:`auto_kp`).
    """

    K_P: Array | None
    K_D: Array
    K_I: Array
    gamma: float
    k_P_q: float | None
    k_D_q: float | None
    auto_margin: float

    def gains(self, K_P: Array) -> Gains:
        """The :class:`~collocate.control.contract.Gains` with K_P resolved (given, or from :func:`auto_kp`);
        k_P, k_D of (25) default to λ_min(K_P), λ_min(K_D)."""
        k_P = lambda_min(K_P) if self.k_P_q is None else self.k_P_q
        k_D = lambda_min(self.K_D) if self.k_D_q is None else self.k_D_q
        return Gains(K_P=K_P, K_D=self.K_D, K_I=self.K_I, gamma=self.gamma, k_P=float(k_P), k_D=float(k_D))


def parse_gains(gains_cfg: Mapping[str, Any], m: int) -> GainSpec:
    """Read the gains config.

    Keys (scalars mean multiples of I_m; a list of m numbers a diagonal; an m×m list a full matrix):

    ``k_p``
        K_P of (23)-(24) (N/m for tendons), or ``"auto"`` (default): (α + margin)·I, :func:`auto_kp`.
    ``k_d``
        K_D (N s/m), required.
    ``k_i``
        K_I of (24) (N/(m s)), default 0 (then no P-satI-D certificate is computed).
    ``gamma``
        γ of (24), default 1 (as in the paper).
    ``k_p_q``, ``k_d_q``
        Scalars k_P, k_D of the q-space PD+ (25); default λ_min(K_P), λ_min(K_D).
    ``auto_margin``
        Relative margin of ``k_p: auto``, default 0.5.

    Other keys are ignored (the config may be the whole controller group). OmegaConf containers are
    accepted (converted to plain Python first).
    """
    gains_cfg = to_plain(gains_cfg)
    if "k_d" not in gains_cfg or gains_cfg["k_d"] is None:
        raise ConfigError("gains: k_d is required (a scalar, a list of m or an m x m matrix)")
    kp = gains_cfg.get("k_p", "auto")
    K_P = None if (isinstance(kp, str) and kp == "auto") else _matrix_gain(kp, m, "k_p")
    K_D = _matrix_gain(gains_cfg["k_d"], m, "k_d")
    ki = gains_cfg.get("k_i")
    K_I = np.zeros((m, m)) if ki is None else _matrix_gain(ki, m, "k_i")
    gamma = float(gains_cfg.get("gamma", 1.0))
    if not gamma > 0:
        raise ConfigError(f"gains: gamma must be > 0, got {gamma}")
    kpq, kdq = gains_cfg.get("k_p_q"), gains_cfg.get("k_d_q")
    margin = float(gains_cfg.get("auto_margin", 0.5))
    if not margin > 0:
        raise ConfigError(f"gains: auto_margin must be > 0, got {margin}")
    return GainSpec(K_P, K_D, K_I, gamma, None if kpq is None else float(kpq), None if kdq is None else float(kdq),
                    margin)


def auto_kp(alpha: float, stiffness_scale: float, margin: float) -> float:
    """The ``auto`` rule: k_P = max(α, 0) + margin · max(|α|, s), K_P = k_P I.

    s is the typical effective stiffness at the actuation coordinates, the median over the samples of
    ‖U_au U_uu⁻¹ U_ua − U_aa‖₂ (units of K_P), so the margin stays meaningful when α ≈ 0 or α < 0 (an
    open-loop stable potential still gets a positive K_P).
    With margin = 0.5 and α > s this is K_P = 1.5 α I.
    """
    return max(alpha, 0.0) + margin * max(abs(alpha), stiffness_scale)

"""The gains of the controllers as configured (eqs. (23)–(25)): where each gain comes from, parsing, and the
``auto`` rule of K_P (Cor. 2; the ``auto`` rules of K_D and K_I are in :mod:`collocate.control.auto_gains`).

A gain of the controller group is ``auto`` by default (``conf/controller/*.yaml``): it is then taken from the
selected system's own ``experiment.gains.<controller name>`` when the system declares it, else derived for
that system by the certificate. Any other value set in the controller group (the command line, an
experiment file, ``--params``) wins. :func:`resolve_gains_config` records the origin of each gain
(:data:`ORIGINS`), which the gains stage stores and prints.
"""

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
GAIN_KEYS: tuple[str, ...] = ("k_p", "k_d", "k_i", "gamma", "k_p_q", "k_d_q", "auto_margin", "auto_damping_ratio",
                              "auto_rate_fraction")

#: The gains that may be ``auto`` and may come from a system's ``experiment.gains``.
AUTO_KEYS: tuple[str, ...] = ("k_p", "k_d", "k_i")

#: Where a resolved gain came from: derived for the system, the system's ``experiment.gains``, or set in the
#: controller config (command line, experiment file, ``--params``).
ORIGINS: tuple[str, ...] = ("auto", "experiment", "override")


def _is_auto(value: Any) -> bool:
    return isinstance(value, str) and value == "auto"


def resolve_gains_config(controller_cfg: Mapping[str, Any],
                         experiment_gains: Mapping[str, Any] | None) -> tuple[dict[str, Any], dict[str, str]]:
    """The controller's gains config with ``auto`` entries replaced by the system's experiment gains, and the
    origin of each of ``k_p``, ``k_d``, ``k_i``.

    Parameters
    ----------
    controller_cfg : mapping
        A controller group (``name`` selects its entry of ``experiment_gains``).
    experiment_gains : mapping or None
        The system's ``experiment.gains``: ``{controller name: {k_p, k_d, k_i}}`` (values as in the
        controller group).

    Returns
    -------
    (config, origins)
        The config to :func:`parse_gains` (still ``auto`` where neither gives a value) and
        ``{key: "override" | "experiment" | "auto"}`` for the keys of :data:`AUTO_KEYS` (a missing ``k_i``,
        i.e. no integral action, is not listed).
    """
    cfg = dict(to_plain(controller_cfg) or {})
    table = to_plain(experiment_gains) or {}
    if not isinstance(table, Mapping):
        raise ConfigError("system.experiment.gains: expected {controller name: {k_p, k_d, k_i}}")
    own = table.get(str(cfg.get("name", ""))) or {}
    if not isinstance(own, Mapping) or set(own) - set(AUTO_KEYS):
        bad = sorted(set(own) - set(AUTO_KEYS)) if isinstance(own, Mapping) else own
        raise ConfigError(f"system.experiment.gains.{cfg.get('name')}: takes {', '.join(AUTO_KEYS)}, got {bad!r}")
    origins: dict[str, str] = {}
    for key in AUTO_KEYS:
        if key not in cfg and key not in own:
            continue
        value = cfg.get(key, "auto")
        if not _is_auto(value) and value is not None:
            origins[key] = "override"
        elif own.get(key) is not None:
            cfg[key], origins[key] = own[key], "experiment"
        elif value is not None:
            cfg[key], origins[key] = "auto", "auto"
    return cfg, origins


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
    K_D, K_I : (m, m) arrays or None
        None for ``auto`` (:mod:`collocate.control.auto_gains`, once K_P is known).
    gamma : float
    k_P_q, k_D_q : float or None
        Scalar gains of (25); None means "derive" (k_P_q = λ_min(K_P), k_D_q = λ_min(K_D)).
    auto_margin : float
        Relative margin of the auto rule (see :func:`auto_kp`).
    auto_damping_ratio : float
        Damping ratio ζ of the actuated loop that ``k_d: auto`` aims at (default 1).
    auto_rate_fraction : float
        ``k_i: auto`` puts the rate bound k_I/(γ k_P) at this fraction of the actuated loop's natural frequency
        (default 0.1).
    origins : tuple of (key, origin) pairs
        Where ``k_p``, ``k_d``, ``k_i`` came from (:data:`ORIGINS`), as :func:`resolve_gains_config` found.
    """

    K_P: Array | None
    K_D: Array | None
    K_I: Array | None
    gamma: float
    k_P_q: float | None
    k_D_q: float | None
    auto_margin: float
    auto_damping_ratio: float = 1.0
    auto_rate_fraction: float = 0.1
    origins: tuple[tuple[str, str], ...] = ()

    def gains(self, K_P: Array, K_D: Array | None = None, K_I: Array | None = None) -> Gains:
        """The :class:`~collocate.control.contract.Gains` with K_P (and ``auto`` K_D, K_I) resolved;
        k_P, k_D of (25) default to λ_min(K_P), λ_min(K_D)."""
        K_D = self.K_D if K_D is None else K_D
        K_I = self.K_I if K_I is None else K_I
        if K_D is None or K_I is None:
            raise ValueError("GainSpec.gains: K_D and K_I are auto; resolve them first (collocate.control.auto_gains)")
        k_P = lambda_min(K_P) if self.k_P_q is None else self.k_P_q
        k_D = lambda_min(K_D) if self.k_D_q is None else self.k_D_q
        return Gains(K_P=K_P, K_D=K_D, K_I=K_I, gamma=self.gamma, k_P=float(k_P), k_D=float(k_D))


def parse_gains(gains_cfg: Mapping[str, Any], m: int, origins: Mapping[str, str] | None = None) -> GainSpec:
    """Read the gains config.

    Keys (scalars mean multiples of I_m; a list of m numbers a diagonal; an m×m list a full matrix):

    ``k_p``
        K_P of (23)-(24) (N/m for tendons), or ``"auto"`` (default): (α + margin)·I, :func:`auto_kp`.
    ``k_d``
        K_D (N s/m), required; ``"auto"``: a damping ratio ``auto_damping_ratio`` of the actuated loop.
    ``k_i``
        K_I of (24) (N/(m s)), default 0 (then no P-satI-D certificate is computed); ``"auto"``: the rate bound
        k_I/(γ k_P) at ``auto_rate_fraction`` of the actuated loop's natural frequency.
    ``gamma``
        γ of (24), default 1 (as in the paper).
    ``k_p_q``, ``k_d_q``
        Scalars k_P, k_D of the q-space PD+ (25); default λ_min(K_P), λ_min(K_D).
    ``auto_margin``
        Relative margin of ``k_p: auto``, default 0.5.

    Other keys are ignored (the config may be the whole controller group). OmegaConf containers are
    accepted (converted to plain Python first). ``origins`` (from :func:`resolve_gains_config`) is kept in the
    spec; without it every given gain counts as ``override``, every ``auto`` one as ``auto``.
    """
    gains_cfg = to_plain(gains_cfg)
    if "k_d" not in gains_cfg or gains_cfg["k_d"] is None:
        raise ConfigError("gains: k_d is required (a scalar, a list of m or an m x m matrix)")
    kp = gains_cfg.get("k_p", "auto")
    K_P = None if _is_auto(kp) else _matrix_gain(kp, m, "k_p")
    K_D = None if _is_auto(gains_cfg["k_d"]) else _matrix_gain(gains_cfg["k_d"], m, "k_d")
    ki = gains_cfg.get("k_i")
    K_I = np.zeros((m, m)) if ki is None else None if _is_auto(ki) else _matrix_gain(ki, m, "k_i")
    gamma = float(gains_cfg.get("gamma", 1.0))
    if not gamma > 0:
        raise ConfigError(f"gains: gamma must be > 0, got {gamma}")
    kpq, kdq = gains_cfg.get("k_p_q"), gains_cfg.get("k_d_q")
    margin = float(gains_cfg.get("auto_margin", 0.5))
    if not margin > 0:
        raise ConfigError(f"gains: auto_margin must be > 0, got {margin}")
    zeta = float(gains_cfg.get("auto_damping_ratio", 1.0))
    fraction = float(gains_cfg.get("auto_rate_fraction", 0.1))
    if not (zeta > 0 and fraction > 0):
        raise ConfigError(f"gains: auto_damping_ratio and auto_rate_fraction must be > 0, got {zeta}, {fraction}")
    if origins is None:
        origins = {k: ("auto" if _is_auto(gains_cfg.get(k, "auto")) else "override")
                   for k in AUTO_KEYS if gains_cfg.get(k, "auto" if k == "k_p" else None) is not None}
    return GainSpec(K_P, K_D, K_I, gamma, None if kpq is None else float(kpq), None if kdq is None else float(kdq),
                    margin, zeta, fraction, tuple(sorted(origins.items())))


def auto_kp(alpha: float, stiffness_scale: float, margin: float) -> float:
    """The ``auto`` rule: k_P = max(α, 0) + margin · max(|α|, s), K_P = k_P I.

    s is the typical effective stiffness at the actuation coordinates, the median over the samples of
    ‖U_au U_uu⁻¹ U_ua − U_aa‖₂ (units of K_P), so the margin stays meaningful when α ≈ 0 or α < 0 (an
    open-loop stable potential still gets a positive K_P).
    With margin = 0.5 and α > s this is K_P = 1.5 α I.
    """
    return max(alpha, 0.0) + margin * max(abs(alpha), stiffness_scale)

"""The outcome of the gain selection of Cor. 2 (:func:`collocate.control.certificate.select_gains`), as storable
arrays: the gains stage writes :meth:`GainReport.as_dict` into ``gains.h5``."""

from __future__ import annotations

from dataclasses import dataclass, field, fields
from typing import Any

import numpy as np

from collocate.control.contract import Gains, Schedule

Array = np.ndarray


@dataclass(frozen=True)
class GainReport:
    """Outcome of :func:`select_gains` (all arrays, floats and strings: storable as HDF5 datasets/attrs).

    Attributes
    ----------
    schedule : Schedule
        Targets (:class:`~collocate.control.contract.Target`), T of them.
    gains : Gains
    kp_auto : bool
        K_P was chosen by the ``auto`` rule (:func:`auto_kp`).
    alpha : float
        Estimate of α = sup λ_max(U_au U_uu⁻¹ U_ua − U_aa) (units of K_P).
    alpha_argmax : (n,) array
        q where it was attained.
    alpha_source : {"sample", "target", "refined"}
    kp_margin : float
        λ_min(K_P) − α (> 0 is the gain condition of Cor. 2).
    stiffness_scale : float
        Median over samples of ‖U_au U_uu⁻¹ U_ua − U_aa‖₂ (units of K_P; used by the auto rule).
    cond22_min_eig, cond22_argmin : float, (n,) array
        min over samples (and targets) of λ_min(U_uu) and where (inf, q* when fully actuated).
    cond22_targets : (T,) array
        λ_min(U_uu) at each target.
    cond21_min_eig, cond21_argmin : float, (n,) array
        min over samples of λ_min(D(q)) (nan if the model has no damping matrix).
    samples : (N, n) array
        The domain samples (Latin hypercube, ``seed``).
    target_theta_hessian : (T, n, n) array
        ∇²_θU_θ at each q_d.
    equilibrium_residual : (T,) array
        Target.equilibrium_residual per target (:func:`~collocate.theory.equilibria.range_residual`).
    pd_plus_abscissa : (T,) array
        Spectral abscissa of (23) linearized at each target.
    pd_plus_q_abscissa : (T,) array
        Spectral abscissa of (25) linearized at each target (with its k_P, k_D).
    sati_abscissa : (T,) array
        Spectral abscissa of (24) linearized at each target for the configured γ (nan if K_I = 0).
    gamma_bar : (T,) array
        Smallest stabilizing γ per target (:func:`gamma_bar`; nan if K_I = 0).
    gamma_range : (2,) array
        Scanned range of γ.
    tip_distance : (T,) array
        ‖p_tip(q_requested) − p_tip(q_d)‖ (m): how far the requested configuration is, at the tip, from the
        equilibrium with the same θ_ad (NaN without a requested q_d or a tip).
    input_names, input_kinds : (m,) tuples of str
        Inputs (:func:`input_kinds`); ``tendon`` inputs are tensions and only pull.
    negative_holding : (T, m) bool array
        Tendon inputs whose holding input u_ff is negative (the target cannot be held by pulling).
    tendon_stiffness : (T, m) array
        κ_i, eigenvalues of (Aᵀ K_U⁻¹ A)⁻¹ at each target (units of K_P; :func:`integral_rates`).
    integral_rates : (T, m) array
        Quasi-static decay rates λ_i of the integral modes of (24) (1/s, ascending; NaN if K_I = 0).
    rate_bound : float
        λ_max(K_P⁻¹K_I)/γ = k_I/(γ k_P) (1/s): no λ_i exceeds it when every κ_i ≥ 0 (nan if K_I = 0).
    settle_tolerance : float
        Requested |θ̃_a| (units of θ_a) for ``settle_time``.
    initial_error : (T,) array
        ‖θ_ad,i − θ_ad,i−1‖₂ (for the first target from θ_a(q0)): the error each step starts from.
    settle_time : (T,) array
        ln(initial_error / settle_tolerance) / λ_min (s), the quasi-static time to the tolerance.
    window : (T,) array
        How long each target is held in the schedule (s; the last until the horizon, inf without one).
    certificate : str
        Statement that these are numerical (sampled, local) certificates.
    violations : tuple of str
        Human-readable warnings (violated (21), (22), K_P ≤ α, γ ≤ γ̄, unstable linearizations...).
    notes : tuple of str
    gain_origin : str
        JSON ``{"k_p": origin, "k_d": ..., "k_i": ...}``, each ``auto`` (derived for the system), ``experiment``
        (the system's ``experiment.gains``) or ``override`` (set in the controller config).
    """

    schedule: Schedule
    gains: Gains
    kp_auto: bool
    alpha: float
    alpha_argmax: Array
    alpha_source: str
    kp_margin: float
    stiffness_scale: float
    cond22_min_eig: float
    cond22_argmin: Array
    cond22_targets: Array
    cond21_min_eig: float
    cond21_argmin: Array
    samples: Array = field(repr=False)
    target_theta_hessian: Array = field(repr=False)
    equilibrium_residual: Array
    pd_plus_abscissa: Array
    pd_plus_q_abscissa: Array
    sati_abscissa: Array
    gamma_bar: Array
    gamma_range: Array
    tip_distance: Array
    input_names: tuple[str, ...]
    input_kinds: tuple[str, ...]
    negative_holding: Array
    tendon_stiffness: Array
    integral_rates: Array
    rate_bound: float
    settle_tolerance: float
    initial_error: Array
    settle_time: Array
    window: Array
    certificate: str
    violations: tuple[str, ...]
    notes: tuple[str, ...]
    gain_origin: str = "{}"

    def as_dict(self) -> dict[str, Any]:
        """Flat mapping name → numpy array, float, bool or str (for HDF5 datasets and attributes).

        Targets are stacked along a leading axis T: ``t_start`` (T,), ``theta_ad`` (T, m), ``theta_ud``
        (T, n − n_a), ``q_d`` (T, n), ``u_ff`` (T, m), ``q_requested`` (T, n) and ``u_requested`` (T, m) with
        NaN rows where not given, ``kind`` (T,) str; gains ``K_P``, ``K_D``, ``K_I`` (m, m), ``gamma``,
        ``k_P``, ``k_D``; ``violations`` and ``notes`` joined by newlines; every other field by its name.
        """
        tg = self.schedule.targets
        n, m = tg[0].q_d.size, tg[0].u_ff.size

        def opt(attr: str, size: int) -> Array:
            rows = [getattr(t, attr) for t in tg]
            return np.stack([np.full(size, np.nan) if r is None else np.asarray(r, dtype=float) for r in rows])

        out: dict[str, Any] = {
            "t_start": np.array([t.t_start for t in tg]),
            "theta_ad": np.stack([t.theta_ad for t in tg]),
            "theta_ud": np.stack([t.theta_ud for t in tg]),
            "q_d": np.stack([t.q_d for t in tg]),
            "u_ff": np.stack([t.u_ff for t in tg]),
            "q_requested": opt("q_requested", n),
            "u_requested": opt("u_requested", m),
            "kind": np.array([t.kind for t in tg], dtype=str),
            "K_P": self.gains.K_P, "K_D": self.gains.K_D, "K_I": self.gains.K_I,
            "gamma": float(self.gains.gamma), "k_P": float(self.gains.k_P), "k_D": float(self.gains.k_D),
            "violations": "\n".join(self.violations), "notes": "\n".join(self.notes),
        }
        for f in fields(self):
            if f.name not in ("schedule", "gains", "violations", "notes"):
                value = getattr(self, f.name)
                out[f.name] = np.array(value, dtype=str) if isinstance(value, tuple) else value
        return out

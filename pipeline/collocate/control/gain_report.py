"""The outcome of the gain selection of Cor. 2 (:func:`collocate.control.certificate.select_gains`), as storable
arrays: the gains stage writes it into ``gains.h5`` field by field (:mod:`collocate.artifacts.codec`), the
schedule's targets stacked along a leading axis T and the gains beside them."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from collocate.control.contract import Gains, Schedule
from collocate.core.stored import FLATTEN, stored

Array = np.ndarray


@dataclass(frozen=True)
class Findings:
    """Violated conditions and notes of one step of :func:`select_gains`, in the order they were found."""

    violations: tuple[str, ...] = ()
    notes: tuple[str, ...] = ()

    def __add__(self, other: Findings) -> Findings:
        return Findings(self.violations + other.violations, self.notes + other.notes)


@dataclass(frozen=True)
class GainReport:
    """Outcome of :func:`select_gains` (all arrays, floats and strings: storable as HDF5 datasets/attrs).

    Attributes
    ----------
    schedule : Schedule
        Targets (:class:`~collocate.control.contract.Target`), T of them, each with its equilibrium residual.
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

    schedule: Schedule = field(metadata={FLATTEN: True})
    gains: Gains = field(metadata={FLATTEN: True})
    kp_auto: bool = stored("K_P was chosen by the auto rule (α + margin) I")
    alpha: float = stored("estimate of α = sup λ_max(U_au U_uu⁻¹ U_ua − U_aa) (Cor. 2)", "units of K_P")
    alpha_argmax: Array = stored("(n,) q where α was attained", "model units")
    alpha_source: str = stored("sample, target or refined: where α was found")
    kp_margin: float = stored("λ_min(K_P) − α; > 0 is the gain condition of Cor. 2", "units of K_P")
    stiffness_scale: float = stored("median ‖U_au U_uu⁻¹ U_ua − U_aa‖₂ over the samples", "units of K_P")
    cond22_min_eig: float = stored("min λ_min(U_uu) over samples and targets, condition (22)")
    cond22_argmin: Array = stored("(n,) where it was attained", "model units")
    cond22_targets: Array = stored("(T,) λ_min(U_uu) at each target")
    cond21_min_eig: float = stored("min λ_min(D(q)) over the samples, condition (21) (NaN: no D)")
    cond21_argmin: Array = stored("(n,) where it was attained", "model units")
    samples: Array = stored("(N, n) Latin-hypercube samples of the domain", "model units")
    target_theta_hessian: Array = stored("(T, n, n) ∇²_θ U_θ at each q_d")
    pd_plus_abscissa: Array = stored("(T,) spectral abscissa of (23) linearized at each target", "1/s")
    pd_plus_q_abscissa: Array = stored("(T,) spectral abscissa of (25) linearized at each target", "1/s")
    sati_abscissa: Array = stored("(T,) spectral abscissa of (24) linearized at each target (NaN: K_I = 0)", "1/s")
    gamma_bar: Array = stored("(T,) smallest stabilizing γ per target (NaN: K_I = 0)")
    gamma_range: Array = stored("(2,) the scanned range of γ")
    tip_distance: Array = stored("(T,) ‖p_tip(q_requested) − p_tip(q_d)‖ (NaN: no requested q_d or tip)", "m")
    input_names: tuple[str, ...] = stored("(m,) names of the inputs")
    input_kinds: tuple[str, ...] = stored("(m,) kind of each input (tendon, chamber, force)")
    negative_holding: Array = stored("(T, m) tendon inputs whose holding input is negative")
    tendon_stiffness: Array = stored("(T, m) κ_i, eigenvalues of (Aᵀ K_U⁻¹ A)⁻¹ per target", "units of K_P")
    integral_rates: Array = stored("(T, m) quasi-static decay rates λ_i of the integral of (24), ascending", "1/s")
    rate_bound: float = stored("k_I/(γ k_P): no λ_i exceeds it when every κ_i ≥ 0", "1/s")
    settle_tolerance: float = stored("|θ̃_a| whose quasi-static settling time is reported", "units of y")
    initial_error: Array = stored("(T,) ‖θ_ad,i − θ_ad,i−1‖ (the first from θ_a(q0))", "units of y")
    settle_time: Array = stored("(T,) ln(initial_error / settle_tolerance) / λ_min", "s")
    window: Array = stored("(T,) how long each target is held (the last to the horizon)", "s")
    certificate: str = stored("what kind of certificate this is (numerical: sampled, local)")
    violations: tuple[str, ...] = stored("violated conditions of Cor. 2 and warnings (absent: none)")
    notes: tuple[str, ...] = stored("findings (absent: none)")
    gain_origin: str = stored('JSON {"k_p": origin, "k_d": ..., "k_i": ...}: auto, experiment or override', default="{}")

    @property
    def equilibrium_residual(self) -> Array:
        """(T,) :attr:`Target.equilibrium_residual` of each target (the relative part of ∇U outside range A)."""
        return np.array([np.nan if t.equilibrium_residual is None else t.equilibrium_residual
                         for t in self.schedule.targets], dtype=float)

"""The numerical certificate of Corollary 2 and the gain selection (Sec. VII, eqs. (21)–(25)).

Corollary 2 asks for (21) D(q) ≻ 0, (22) U_uu ≻ 0 and K_P ≻ αI. With the closed-loop potential of the
PD+ (23), U_cl = U_θ(θ) − u_ffᵀ(θ_a − θ_ad) + ½ θ̃_aᵀ K_P θ̃_a, ∇²U_cl = ∇²U_θ + blkdiag(K_P, 0), and by the
Schur complement (U_uu ≻ 0) ∇²U_cl ≻ 0 iff K_P ≻ U_au U_uu⁻¹ U_ua − U_aa, hence

    α = sup_q λ_max(U_au U_uu⁻¹ U_ua − U_aa).

We estimate the sup over seeded Latin-hypercube samples of ``System.domain`` and the targets, then refine
it locally (bounded Nelder–Mead from the best point; :mod:`collocate.control.potential_survey`, with (21) and
(22)); it is a lower estimate of the true sup. The P-satI-D
(24) has no closed-form γ̄ in the paper: we linearize the closed loop at each target and report the spectral
abscissa and the smallest γ making it negative, a numerical, local certificate
(:mod:`collocate.control.linearization`).

:func:`select_gains` reads like Cor. 2: the schedule with the targets' equilibria → α, (22) and (21) over
samples and targets (:func:`~collocate.control.potential_survey.potential_conditions`, the θ-Hessian of
:mod:`collocate.theory.potential`) → K_P
(``auto`` = (α + margin) I; ``auto`` K_D, K_I from the actuated loop at the first target,
:mod:`collocate.control.auto_gains`) → the linearized (23)–(25) and γ̄ → holding inputs → the quasi-static
integral rates of (24) → :class:`GainReport`. It takes typed values built at the edge (``StepSpec`` s and a
``GainSpec``), never a config mapping.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, replace
from typing import Any, Sequence

import numpy as np

from collocate.control.auto_gains import ActuatedLoop, actuated_loop, auto_kd, auto_ki
from collocate.control.contract import Gains, Schedule
from collocate.control.gain_report import Findings, GainReport
from collocate.control.gain_spec import GainSpec, auto_kp
from collocate.control.linearization import (
    GAMMA_SCAN_DECADES,
    Linearization,
    closed_loop_matrix,
    gamma_bar,
    integral_rates,
    linearize,
    q_pd_matrix,
    rate_bound,
    settle_time,
    spectral_abscissa,
)
from collocate.control.potential_survey import (
    HESSIAN_RTOL,
    PotentialSurvey,
    check_alpha_and_22,
    check_damping,
    potential_conditions,
    refine_alpha,
    survey_potential,
)
from collocate.control.targets import StepSpec, build_schedule, input_kinds, tip_distance
from collocate.core.progress import progress_bar
from collocate.core.numeric import lambda_max, lambda_min, sample_box
from collocate.core.system import System
from collocate.theory.equilibria import range_residual
from collocate.theory.potential import CoordinatesLike

Array = np.ndarray

CERTIFICATE_TEXT = (
    "numerical certificate: alpha is the largest Schur-complement eigenvalue over seeded domain samples "
    "and targets, refined locally (a lower estimate of the sup of Cor. 2); gamma_bar is the smallest gamma "
    "for which the closed loop of (24) linearized at each target has negative spectral abscissa (local "
    "stability only; the paper gives no closed form)"
)


def choose_gains(spec: GainSpec, survey: PotentialSurvey, m: int,
                 loop: ActuatedLoop | None = None) -> tuple[Gains, float, Findings]:
    """K_P (given, or ``auto`` = (α + margin) I, :func:`auto_kp`), ``auto`` K_D and K_I
    (:mod:`collocate.control.auto_gains`, from the actuated loop at the first target), K_P, K_D, K_I ≻ 0 and
    K_P ≻ αI (Cor. 2).

    Returns the gains, the margin λ_min(K_P) − α and the findings (a note names each gain and its origin)."""
    alpha, notes, violations = survey.alpha, [], []
    K_P, K_D, K_I = spec.K_P, spec.K_D, spec.K_I
    if (K_P is None or K_D is None or K_I is None) and loop is None:
        raise ValueError("choose_gains: auto gains need the actuated loop at the first target")
    if K_P is None:
        assert loop is not None
        scale = max(survey.stiffness_scale, loop.stiffness)
        K_P = auto_kp(alpha, scale, spec.auto_margin) * np.eye(m)
        notes.append(f"K_P auto: k_P = max(alpha, 0) + {spec.auto_margin} * max(|alpha|, stiffness scale "
                     f"{scale:.4g}) = {K_P[0, 0]:.6g} (scale: max of the Schur median {survey.stiffness_scale:.4g} "
                     f"and m_a w0^2 = {loop.stiffness:.4g})")
    k_P = lambda_min(K_P)
    if K_D is None:
        assert loop is not None
        K_D = auto_kd(k_P, loop, spec.auto_damping_ratio) * np.eye(m)
    if K_I is None:
        assert loop is not None
        K_I = auto_ki(k_P, loop, spec.gamma, spec.auto_rate_fraction) * np.eye(m)
    origins = dict(spec.origins)
    notes.append("gains: " + ", ".join(f"{name} = {_gain_text(K)} ({origins.get(key, 'override')})"
                                       for key, name, K in (("k_p", "K_P", K_P), ("k_d", "K_D", K_D),
                                                            ("k_i", "K_I", K_I)) if key in origins)
                 + (f" (m_a = {loop.inertia:.4g}, w0^2 = {loop.omega_sq:.4g} 1/s^2)" if loop is not None and
                    "auto" in origins.values() else ""))
    for name, K in (("K_P", K_P), ("K_D", K_D)):
        if not np.allclose(K, K.T) or lambda_min(K) <= 0:
            violations.append(f"{name} is not symmetric positive definite (Cor. 2 requires {name} > 0)")
    kp_margin = k_P - alpha
    if kp_margin <= 0:
        violations.append(f"K_P > alpha I violated: lambda_min(K_P) = {k_P:.6g} <= alpha = {alpha:.6g} "
                          f"(attained at q = {np.round(survey.alpha_argmax, 6).tolist()}); the shaped potential is "
                          "not convex and the closed loop may have other equilibria")
    if _has_integral(K_I) and (not np.allclose(K_I, K_I.T) or lambda_min(K_I) <= 0):
        violations.append("K_I is not symmetric positive definite (Cor. 2 requires K_I > 0)")
    return spec.gains(K_P, K_D, K_I), float(kp_margin), Findings(tuple(violations), tuple(notes))


def _gain_text(K: Array) -> str:
    """A gain matrix in one short word: its value when it is a multiple of I, else its eigenvalue range."""
    d = float(K[0, 0])
    if np.allclose(K, d * np.eye(K.shape[0]), rtol=0, atol=1e-12 * max(1.0, abs(d))):
        return f"{d:.4g}"
    return f"[{lambda_min(K):.4g}, {lambda_max(K):.4g}]"


def _has_integral(K_I: Array) -> bool:
    """Whether (24) has an integral action (K_I ≠ 0); without it there is no P-satI-D certificate."""
    return bool(np.any(K_I != 0))


@dataclass(frozen=True)
class Stability:
    """Spectral abscissae of (23), (25) and (24) linearized at each target, and γ̄ of (24) (T,) each."""

    pd_plus: Array
    pd_plus_q: Array
    sati: Array
    gamma_bar: Array


def linearized_stability(lins: Sequence[Linearization], gains: Gains, resid: Array,
                         schedule: Schedule) -> tuple[Stability, Findings]:
    """The closed loops (23), (25) and, with K_I ≠ 0, (24) linearized at each target, and γ̄ of (24)
    (:func:`~collocate.control.linearization.gamma_bar`); a requested q_d that is not an equilibrium is noted."""
    T, has_i = len(lins), _has_integral(gains.K_I)
    pd_sa, pdq_sa, sat_sa, gbar = np.empty(T), np.empty(T), np.full(T, np.nan), np.full(T, np.nan)
    violations: list[str] = []
    notes: list[str] = []
    for i, (lin, tg) in enumerate(zip(lins, schedule.targets)):
        pd_sa[i] = spectral_abscissa(closed_loop_matrix(lin, gains.K_P, gains.K_D))
        pdq_sa[i] = spectral_abscissa(q_pd_matrix(lin, gains.k_P, gains.k_D))
        if pd_sa[i] >= 0:
            violations.append(f"target {i + 1}: PD+ (23) linearization unstable (spectral abscissa {pd_sa[i]:.4g})")
        if has_i:
            sat_sa[i] = spectral_abscissa(closed_loop_matrix(lin, gains.K_P, gains.K_D, gains.K_I, gains.gamma))
            gbar[i], _ = gamma_bar(lin, gains.K_P, gains.K_D, gains.K_I, gains.gamma)
            if not sat_sa[i] < 0:
                violations.append(f"target {i + 1}: P-satI-D (24) linearization unstable for gamma = "
                                  f"{gains.gamma:.4g} (spectral abscissa {sat_sa[i]:.4g}; gamma_bar = {gbar[i]:.4g})")
        if tg.q_requested is not None and resid[i] > 1e-6:
            notes.append(f"target {i + 1}: requested q_d is not an equilibrium (relative residual of grad U outside "
                         f"range A: {resid[i]:.3g}); (23)-(24) regulate to the equilibrium with the same theta_ad")
    return Stability(pd_sa, pdq_sa, sat_sa, gbar), Findings(tuple(violations), tuple(notes))


@dataclass(frozen=True)
class Holding:
    """Inputs (names, kinds), tip distance of each requested q_d to its equilibrium (T,), negative tendon
    holding inputs (T, m)."""

    input_names: tuple[str, ...]
    input_kinds: tuple[str, ...]
    tip_distance: Array
    negative_holding: Array


def holding_inputs(system: System, schedule: Schedule) -> tuple[Holding, Findings]:
    """How far each requested q_d is, at the tip, from the equilibrium with its θ_ad, and which holding
    inputs u_ff would need a tendon to push (tendons only pull)."""
    names, kinds = input_kinds(system)
    tipd = np.array([tip_distance(system, tg.q_requested, tg.q_d) for tg in schedule.targets])
    tendon = np.array([k == "tendon" for k in kinds])
    neg = np.stack([tendon & (tg.u_ff < 0) for tg in schedule.targets])
    notes: list[str] = []
    for i, tg in enumerate(schedule.targets):
        if np.isfinite(tipd[i]):
            notes.append(f"target {i + 1}: the tip of the requested q_d is {tipd[i]:.3g} m from the tip of the "
                         "equilibrium with the same theta_ad")
        if np.any(neg[i]):
            bad = ", ".join(f"{names[j]} = {tg.u_ff[j]:.3g}" for j in np.nonzero(neg[i])[0])
            notes.append(f"target {i + 1}: negative holding tension(s) {bad}: tendons only pull, so this equilibrium "
                         "cannot be held by tendon tensions")
    return Holding(names, kinds, tipd, neg), Findings(notes=tuple(notes))


@dataclass(frozen=True)
class IntegralRates:
    """Quasi-static integral rates of (24) per target and the time to the tolerance (see :class:`GainReport`)."""

    tendon_stiffness: Array
    integral_rates: Array
    rate_bound: float
    initial_error: Array
    settle_time: Array
    window: Array


def integral_rate_report(lins: Sequence[Linearization], gains: Gains, schedule: Schedule, theta_a0: Array,
                         settle_tolerance: float, horizon: float | None) -> tuple[IntegralRates, Findings]:
    """λ_i = eig(C (I + K_P C)⁻¹ K_I/γ) per target (≤ k_I/(γ k_P) when K_t ⪰ 0,
    :func:`~collocate.control.linearization.integral_rates`), the step each target starts from (the first
    from θ_a0 = θ_a(q0)), t = ln(|e0|/tol)/λ_min and the schedule's windows."""
    T, m, has_i = len(lins), gains.K_P.shape[0], _has_integral(gains.K_I)
    kap, rates = np.full((T, m), np.nan), np.full((T, m), np.nan)
    bound = rate_bound(gains.K_P, gains.K_I, gains.gamma) if has_i else float("nan")
    starts = np.array(schedule.starts)
    window = np.append(starts[1:], np.inf if horizon is None else float(horizon)) - starts
    prev = theta_a0
    e0, t_settle = np.empty(T), np.full(T, np.nan)
    notes: list[str] = []
    for i, tg in enumerate(schedule.targets):
        e0[i] = float(np.linalg.norm(tg.theta_ad - prev))
        prev = tg.theta_ad
        if not has_i:
            continue
        rates[i], kap[i] = integral_rates(lins[i], gains.K_P, gains.K_I, gains.gamma)
        t_settle[i] = settle_time(e0[i], settle_tolerance, float(rates[i][0]))
        if np.min(kap[i]) < 0:
            notes.append(f"target {i + 1}: tendon-space stiffness kappa_min = {np.min(kap[i]):.4g} < 0 (open loop "
                         "unstable there): the integral rates may exceed k_I/(gamma k_P)")
        if t_settle[i] > window[i]:
            notes.append(f"target {i + 1}: its window ({window[i]:.3g} s) is shorter than the quasi-static time "
                         f"{t_settle[i]:.3g} s for |theta_a error| to fall from {e0[i]:.3g} to {settle_tolerance:.3g} "
                         f"(slowest integral rate {rates[i][0]:.4g} 1/s, bound k_I/(gamma k_P) = {bound:.4g} 1/s)")
    if not has_i:
        notes.append("k_i not given: no P-satI-D (24) certificate")
    return IntegralRates(kap, rates, bound, e0, t_settle, window), Findings(notes=tuple(notes))


OVERACTUATED_NOTE = (
    "overactuated: theta = g_a (first n actuation coordinates); alpha and (22) refer to them, "
    "u_ff is the minimum-norm holding input; the linearization of (24) has m - n zero "
    "eigenvalues (integral directions in ker A(q_d) K_I, which do not move q), so its "
    "spectral abscissa is 0 at best"
)


def with_residuals(system: System, schedule: Schedule) -> Schedule:
    """The schedule with every target's equilibrium residual (:func:`range_residual` at q_d where the
    schedule did not compute it at the requested configuration)."""
    return Schedule(tuple(tg if tg.equilibrium_residual is not None
                          else replace(tg, equilibrium_residual=range_residual(system, tg.q_d))
                          for tg in schedule.targets))


def _next_step(bar: Any, desc: str, done: int = 1) -> None:
    """Count ``done`` finished steps on the progress bar and name the next one."""
    bar.update(done)
    bar.set_description(desc)


def _potential_and_loops(system: System, coords: CoordinatesLike, box: Array, Q: Array, schedule: Schedule,
                         spec: GainSpec, refine: int | None, bar: Any
                         ) -> tuple[PotentialSurvey, float, Array, list[Linearization], Gains, float, Stability, Findings]:
    """The potential's conditions (α, (22), (21): :func:`potential_conditions`), the gains (:func:`choose_gains`)
    and the loops linearized at the targets with γ̄ (:func:`linearized_stability`), steps of :func:`select_gains`.

    Returns the survey, min λ_min(D) and where, the linearizations, the gains, λ_min(K_P) − α, the stability and
    the findings (potential, gains, stability, in this order)."""
    lins = [linearize(system, tg.q_d, tg.u_ff) for tg in schedule.targets]
    resid = np.array([tg.equilibrium_residual for tg in schedule.targets], dtype=float)
    auto = spec.K_P is None or spec.K_D is None or spec.K_I is None
    survey, c21, c21_q, f_potential = potential_conditions(system, coords, box, Q, schedule, refine, bar.update)
    _next_step(bar, "gains: K_P, linearized loops, γ̄", done=0)
    gains, kp_margin, f_gains = choose_gains(spec, survey, system.m, actuated_loop(lins[0]) if auto else None)
    stability, f_stab = linearized_stability(lins, gains, resid, schedule)
    return survey, c21, c21_q, lins, gains, kp_margin, stability, f_potential + f_gains + f_stab


def select_gains(
    system: System,
    coords: CoordinatesLike,
    steps: Sequence[StepSpec] | Schedule,
    spec: GainSpec,
    *,
    samples: int = 256,
    seed: int = 0,
    refine: int | None = None,
    domain: Array | None = None,
    settle_tolerance: float = 1e-4,
    horizon: float | None = None,
    q0: Array | None = None,
    progress: bool | None = None,
) -> GainReport:
    """Targets, gains and the certificates of Corollary 2, in the steps of the module docstring.

    Parameters
    ----------
    system : System (with dynamics: M, D, ∇U)
    coords : Coordinates or SynthesisView
    steps : sequence of StepSpec or Schedule
        Parsed steps (:func:`~collocate.control.targets.parse_steps`, at the edge) or a ready Schedule.
    spec : GainSpec
        Parsed gains (:func:`~collocate.control.gain_spec.parse_gains`); ``K_P`` None is ``auto``.
    samples, seed : int
        Latin-hypercube samples of ``domain`` for (21), (22) and α, and their seed.
    refine : int or None
        Evaluations of the local refinement of α (default min(40·n, 200); 0: none).
    domain : (n, 2) array, optional
        Box sampled (default ``system.domain``; smaller where J_h is singular).
    settle_tolerance : float
        |θ̃_a| (units of θ_a) whose quasi-static settling time is reported per target.
    horizon : float or None
        End time (s) of the last target's window; None: open-ended.
    q0 : (n,) array or None
        Initial configuration (default q*): the first step's error is θ_ad,1 − θ_a(q0).
    progress : bool or None
        tqdm bar over the samples and the later steps (None: only on a terminal, False: never).

    Returns
    -------
    GainReport
    """
    if not isinstance(spec, GainSpec):  # config text is parsed at the edge (parse_gains), never here
        raise TypeError(f"select_gains: expected a GainSpec (see parse_gains), got {type(spec).__name__}")
    schedule = with_residuals(system, steps if isinstance(steps, Schedule) else build_schedule(system, coords, steps))
    box = np.asarray(system.domain if domain is None else domain, dtype=float)
    Q = sample_box(box, samples, seed=seed, method="lhs")
    # one tick per sample of the survey (the bulk of the time), then one per later step
    bar = progress_bar(progress, len(Q) + 2, "gains: survey of α, (22), (21)", unit="step")
    with bar:
        survey, c21, c21_q, lins, gains, kp_margin, stability, f_loops = _potential_and_loops(
            system, coords, box, Q, schedule, spec, refine, bar)
        _next_step(bar, "gains: holding inputs, integral rates")
        holding, f_hold = holding_inputs(system, schedule)
        theta_a0 = np.asarray(coords.y(np.asarray(system.reference if q0 is None else q0, dtype=float)), dtype=float)
        rates, f_rates = integral_rate_report(lins, gains, schedule, theta_a0[: system.m], settle_tolerance, horizon)
        bar.update()
    found = Findings(notes=(OVERACTUATED_NOTE,) if system.m > system.n else ()) + f_loops + f_hold + f_rates
    return GainReport(
        schedule=schedule, gains=gains, kp_auto=spec.K_P is None, alpha=float(survey.alpha),
        alpha_argmax=survey.alpha_argmax, alpha_source=survey.alpha_source, kp_margin=kp_margin,
        stiffness_scale=survey.stiffness_scale, cond22_min_eig=survey.cond22_min_eig,
        cond22_argmin=survey.cond22_argmin, cond22_targets=survey.cond22_targets, cond21_min_eig=c21,
        cond21_argmin=c21_q, samples=Q, target_theta_hessian=survey.target_theta_hessian,
        pd_plus_abscissa=stability.pd_plus, pd_plus_q_abscissa=stability.pd_plus_q, sati_abscissa=stability.sati,
        gamma_bar=stability.gamma_bar,
        gamma_range=gains.gamma * 10.0 ** np.array([-GAMMA_SCAN_DECADES, GAMMA_SCAN_DECADES], dtype=float), tip_distance=holding.tip_distance,
        input_names=holding.input_names, input_kinds=holding.input_kinds, negative_holding=holding.negative_holding,
        tendon_stiffness=rates.tendon_stiffness, integral_rates=rates.integral_rates, rate_bound=rates.rate_bound,
        settle_tolerance=float(settle_tolerance), initial_error=rates.initial_error, settle_time=rates.settle_time,
        window=rates.window, certificate=CERTIFICATE_TEXT, violations=found.violations, notes=found.notes,
        gain_origin=json.dumps(dict(spec.origins), sort_keys=True),
    )


__all__ = [
    "CERTIFICATE_TEXT", "HESSIAN_RTOL", "Findings", "Holding", "IntegralRates", "PotentialSurvey",
    "Stability", "check_alpha_and_22", "check_damping", "choose_gains", "holding_inputs", "integral_rate_report",
    "linearized_stability", "potential_conditions", "refine_alpha", "select_gains", "survey_potential",
    "with_residuals",
]

"""The numerical certificate of Corollary 2 and the gain selection (Sec. VII, eqs. (21)–(25)).

Corollary 2 asks for (21) D(q) ≻ 0, (22) U_uu ≻ 0 and K_P ≻ αI. With the closed-loop potential of the
PD+ (23), U_cl = U_θ(θ) − u_ffᵀ(θ_a − θ_ad) + ½ θ̃_aᵀ K_P θ̃_a, ∇²U_cl = ∇²U_θ + blkdiag(K_P, 0), and by the
Schur complement (U_uu ≻ 0) ∇²U_cl ≻ 0 iff K_P ≻ U_au U_uu⁻¹ U_ua − U_aa, hence

    α = sup_q λ_max(U_au U_uu⁻¹ U_ua − U_aa).

We estimate the sup over seeded Latin-hypercube samples of ``System.domain`` and the targets, then refine
it locally (bounded Nelder–Mead from the best point); it is a lower estimate of the true sup. The P-satI-D
(24) has no closed-form γ̄ in the paper: we linearize the closed loop at each target and report the spectral
abscissa and the smallest γ making it negative, a numerical, local certificate
(:mod:`collocate.control.linearization`).

:func:`select_gains` reads like Cor. 2: schedule and the targets' equilibria (:mod:`collocate.control.targets`)
→ α and (22) over samples and targets (the θ-Hessian of :mod:`collocate.theory.potential`) → its local
refinement → (21) → K_P (``auto`` = (α + margin) I, :mod:`collocate.control.gain_spec`) → the linearized
(23)–(25) and γ̄ → holding inputs → the quasi-static integral rates of (24) → :class:`GainReport`. It takes
typed values built at the edge (the ``gains`` stage): :class:`~collocate.control.targets.StepSpec` s from
:func:`~collocate.control.targets.parse_steps` and a :class:`~collocate.control.gain_spec.GainSpec` from
:func:`~collocate.control.gain_spec.parse_gains`, never a config mapping.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, replace
from typing import Any, Callable, Sequence

import numpy as np
import scipy.optimize

from collocate.control.auto_gains import ActuatedLoop, actuated_loop, auto_kd, auto_ki
from collocate.control.contract import Gains, Schedule
from collocate.control.gain_report import GainReport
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
from collocate.control.targets import StepSpec, build_schedule, input_kinds, tip_distance
from collocate.core.progress import progress_bar
from collocate.core.numeric import domain_scale, lambda_max, lambda_min, sample_box
from collocate.core.system import System
from collocate.theory.equilibria import range_residual
from collocate.theory.potential import CoordinatesLike, n_actuated, schur_matrix, theta_hessian

Array = np.ndarray

#: Largest relative FD error estimate of ∇²_θU_θ accepted at a refined argmax of α.
HESSIAN_RTOL: float = 1e-5

CERTIFICATE_TEXT = (
    "numerical certificate: alpha is the largest Schur-complement eigenvalue over seeded domain samples "
    "and targets, refined locally (a lower estimate of the sup of Cor. 2); gamma_bar is the smallest gamma "
    "for which the closed loop of (24) linearized at each target has negative spectral abscissa (local "
    "stability only; the paper gives no closed form)"
)


@dataclass(frozen=True)
class Findings:
    """Violated conditions and notes of one step of :func:`select_gains`, in the order they were found."""

    violations: tuple[str, ...] = ()
    notes: tuple[str, ...] = ()

    def __add__(self, other: Findings) -> Findings:
        return Findings(self.violations + other.violations, self.notes + other.notes)


@dataclass(frozen=True)
class PotentialSurvey:
    """α and condition (22) over the samples and the targets (see :func:`survey_potential`)."""

    alpha: float
    alpha_argmax: Array
    alpha_source: str
    cond22_min_eig: float
    cond22_argmin: Array
    cond22_targets: Array
    target_theta_hessian: Array
    stiffness_scale: float


def survey_potential(system: System, coords: CoordinatesLike, Q: Array, schedule: Schedule,
                     tick: Callable[[], Any] | None = None) -> tuple[PotentialSurvey, Findings]:
    """α = max λ_max(U_au U_uu⁻¹ U_ua − U_aa) and min λ_min(U_uu) (condition (22)) over the samples Q and the
    targets' q_d, from the θ-Hessian ∇²_θU_θ (Cor. 2); the stiffness scale is the median of ‖Schur‖₂ over Q.
    ``tick`` (a progress bar's update) is called once per sample."""
    n_a = n_actuated(system)
    ref = np.asarray(system.reference, float)
    alpha, alpha_q, source, c22, c22_q = -np.inf, ref.copy(), "sample", np.inf, ref.copy()
    norms: list[float] = []
    notes: list[str] = []
    for q in Q:
        if tick is not None:
            tick()
        try:
            H = theta_hessian(system, coords, q)
        except np.linalg.LinAlgError:
            notes.append(f"J_h singular at sample q = {q.tolist()}; skipped")
            continue
        lu = lambda_min(H[n_a:, n_a:])
        if lu < c22:
            c22, c22_q = lu, q.copy()
        try:
            Sq = schur_matrix(H, n_a)
            a = lambda_max(Sq)
            norms.append(float(np.linalg.norm(Sq, 2)))
        except np.linalg.LinAlgError:
            a = np.inf
        if a > alpha:
            alpha, alpha_q = a, q.copy()
    target_H = np.stack([theta_hessian(system, coords, tg.q_d) for tg in schedule.targets])
    c22_t = np.array([lambda_min(H[n_a:, n_a:]) for H in target_H])
    for tg, H, lu in zip(schedule.targets, target_H, c22_t):
        if lu < c22:
            c22, c22_q = float(lu), tg.q_d.copy()
        a = lambda_max(schur_matrix(H, n_a))
        if a > alpha:
            alpha, alpha_q, source = a, tg.q_d.copy(), "target"
    stiff = float(np.median(norms)) if norms else 1.0
    survey = PotentialSurvey(alpha, alpha_q, source, float(c22), c22_q, c22_t, target_H, stiff)
    return survey, Findings(notes=tuple(notes))


def refine_alpha(system: System, coords: CoordinatesLike, box: Array, survey: PotentialSurvey,
                 refine: int | None) -> tuple[PotentialSurvey, Findings]:
    """Local refinement of the sup of α from its sampled argmax (:func:`_local_max_alpha`), kept only where the
    FD θ-Hessian is reliable (relative error ≤ :data:`HESSIAN_RTOL`); else a violation (α may be unbounded)."""
    max_evals = min(40 * system.n, 200) if refine is None else int(refine)
    if max_evals <= 0 or not np.isfinite(survey.alpha):
        return survey, Findings()
    a_ref, q_ref = _local_max_alpha(system, coords, box, survey.alpha_argmax, n_actuated(system), max_evals)
    if not a_ref > survey.alpha:
        return survey, Findings()
    H_ref, H_err = theta_hessian(system, coords, q_ref, with_error=True)
    rel = float(np.max(H_err) / max(float(np.max(np.abs(H_ref))), np.finfo(float).tiny))
    if rel <= HESSIAN_RTOL:
        return replace(survey, alpha=a_ref, alpha_argmax=q_ref, alpha_source="refined"), Findings()
    return survey, Findings(violations=(
        f"local refinement of alpha reached q = {np.round(q_ref, 6).tolist()} where the FD "
        f"theta-Hessian is unreliable (relative error {rel:.2g}; near a singularity of J_h?) "
        f"with alpha = {a_ref:.4g}: alpha may be unbounded on this domain; kept the sampled "
        f"{survey.alpha:.6g}; sample a smaller domain",))


def check_alpha_and_22(system: System, coords: CoordinatesLike, survey: PotentialSurvey) -> Findings:
    """α must be attained where J_h is well conditioned (else ∇²_θU_θ is unbounded); condition (22) U_uu ≻ 0
    over the samples and at every target."""
    violations: list[str] = []
    alpha, alpha_q = survey.alpha, survey.alpha_argmax
    cond_arg = float(np.linalg.cond(np.asarray(coords.h_jacobian(alpha_q), dtype=float)))
    if not np.isfinite(alpha) or cond_arg > 1e6:
        violations.append(f"alpha = {alpha:.4g} attained where J_h is (nearly) singular (cond {cond_arg:.3g} at q = "
                          f"{np.round(alpha_q, 6).tolist()}): the theta-Hessian is unbounded on this domain; "
                          "sample a smaller domain")
    if n_actuated(system) < system.n:
        if survey.cond22_min_eig <= 0:
            violations.append(f"condition (22) violated: lambda_min(U_uu) = {survey.cond22_min_eig:.4g} <= 0 at q = "
                              f"{np.round(survey.cond22_argmin, 6).tolist()} (alpha is then not a valid bound)")
        bad_t = [i for i, v in enumerate(survey.cond22_targets) if v <= 0]
        if bad_t:
            violations.append(f"condition (22) violated at target(s) {bad_t}")
    return Findings(violations=tuple(violations))


def check_damping(system: System, Q: Array) -> tuple[float, Array, Findings]:
    """Condition (21) D(q) ≻ 0: min over the samples of λ_min(D(q)) and where (NaN without a damping matrix)."""
    c21, c21_q = np.nan, np.asarray(system.reference, float).copy()
    if system.damping_matrix is None:
        return float(c21), c21_q, Findings(notes=("no damping_matrix: condition (21) not checked",))
    c21 = np.inf
    for q in Q:
        d = lambda_min(np.asarray(system.damping_matrix(q), dtype=float))
        if d < c21:
            c21, c21_q = d, q.copy()
    if c21 <= 0:
        return float(c21), c21_q, Findings(violations=(
            f"condition (21) violated: lambda_min(D) = {c21:.4g} <= 0 at q = {np.round(c21_q, 6).tolist()}",))
    return float(c21), c21_q, Findings()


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


def _local_max_alpha(system: System, coords: CoordinatesLike, box: Array, q0: Array, n_a: int,
                  max_evals: int) -> tuple[float, Array]:
    """Local maximization of λ_max(Schur) by bounded Nelder–Mead from q0 (derivative free: the
    objective comes from FD Hessians, whose noise would spoil FD gradients)."""
    bounds = [tuple(b) for b in box]

    def neg(q: Array) -> float:
        try:
            H = theta_hessian(system, coords, q)
            return -lambda_max(schur_matrix(H, n_a))
        except (np.linalg.LinAlgError, ValueError, RuntimeError):
            return np.inf

    width = domain_scale(box)
    res = scipy.optimize.minimize(neg, q0, method="Nelder-Mead", bounds=bounds,
                                  options={"maxfev": max_evals, "xatol": 1e-7 * float(np.min(width)),
                                           "fatol": 1e-12, "initial_simplex": np.vstack([q0, q0 + np.diag(0.02 * width)])})
    return -float(res.fun), np.asarray(res.x, dtype=float)


def with_residuals(system: System, schedule: Schedule) -> Schedule:
    """The schedule with every target's equilibrium residual (:func:`range_residual` at q_d where the
    schedule did not compute it at the requested configuration)."""
    return Schedule(tuple(tg if tg.equilibrium_residual is not None
                          else replace(tg, equilibrium_residual=range_residual(system, tg.q_d))
                          for tg in schedule.targets))


def potential_conditions(system: System, coords: CoordinatesLike, box: Array, Q: Array, schedule: Schedule,
                         refine: int | None, tick: Callable[[], Any] | None = None
                         ) -> tuple[PotentialSurvey, float, Array, Findings]:
    """α and (22) over the samples and targets, refined locally, and (21): the potential's side of Cor. 2.

    Returns the survey, min λ_min(D) over the samples and where, and the findings; ``tick`` is called once
    per sample (a progress bar's update).
    """
    survey, f_survey = survey_potential(system, coords, Q, schedule, tick=tick)
    survey, f_refine = refine_alpha(system, coords, box, survey, refine)
    f_22 = check_alpha_and_22(system, coords, survey)
    c21, c21_q, f_21 = check_damping(system, Q)
    return survey, c21, c21_q, f_survey + f_refine + f_22 + f_21


def _next_step(bar: Any, desc: str, done: int = 1) -> None:
    """Count ``done`` finished steps on the progress bar and name the next one."""
    bar.update(done)
    bar.set_description(desc)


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
    """Targets, gains and the certificates of Corollary 2 (README: "Gains, simulation, figures, sweeps").

    Steps: the schedule with its equilibria → :func:`potential_conditions` (α, (22), (21)) → K_P ≻ αI
    (``auto``: (α + margin) I, and K_D, K_I from the actuated loop at the first target: :func:`choose_gains`,
    :mod:`collocate.control.auto_gains`) → the linearized (23)–(25) and γ̄ → holding inputs → the integral
    rates of (24).

    Parameters
    ----------
    system : System
        With dynamics (M, D, ∇U).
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
        survey, c21, c21_q, f_potential = potential_conditions(system, coords, box, Q, schedule, refine, bar.update)
        _next_step(bar, "gains: K_P, linearized loops, γ̄", done=0)
        lins = [linearize(system, tg.q_d, tg.u_ff) for tg in schedule.targets]
        auto = spec.K_P is None or spec.K_D is None or spec.K_I is None
        gains, kp_margin, f_gains = choose_gains(spec, survey, system.m, actuated_loop(lins[0]) if auto else None)
        resid = np.array([tg.equilibrium_residual for tg in schedule.targets], dtype=float)
        stability, f_stab = linearized_stability(lins, gains, resid, schedule)
        _next_step(bar, "gains: holding inputs, integral rates")
        holding, f_hold = holding_inputs(system, schedule)
        theta_a0 = np.asarray(coords.y(np.asarray(system.reference if q0 is None else q0, dtype=float)), dtype=float)
        rates, f_rates = integral_rate_report(lins, gains, schedule, theta_a0[: system.m], settle_tolerance, horizon)
        bar.update()
    found = (Findings(notes=(OVERACTUATED_NOTE,) if system.m > system.n else ()) + f_potential + f_gains + f_stab
             + f_hold + f_rates)
    gr = np.array([gains.gamma * 10.0 ** (-GAMMA_SCAN_DECADES), gains.gamma * 10.0 ** GAMMA_SCAN_DECADES])
    return GainReport(
        schedule=schedule, gains=gains, kp_auto=spec.K_P is None, alpha=float(survey.alpha),
        alpha_argmax=survey.alpha_argmax, alpha_source=survey.alpha_source, kp_margin=kp_margin,
        stiffness_scale=survey.stiffness_scale, cond22_min_eig=survey.cond22_min_eig,
        cond22_argmin=survey.cond22_argmin, cond22_targets=survey.cond22_targets, cond21_min_eig=c21,
        cond21_argmin=c21_q, samples=Q, target_theta_hessian=survey.target_theta_hessian,
        pd_plus_abscissa=stability.pd_plus, pd_plus_q_abscissa=stability.pd_plus_q, sati_abscissa=stability.sati,
        gamma_bar=stability.gamma_bar, gamma_range=gr, tip_distance=holding.tip_distance,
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

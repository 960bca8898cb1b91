"""The potential's side of Corollary 2: α and condition (22) over samples and targets, the local refinement of α,
and condition (21) (:func:`potential_conditions`, the first step of :func:`collocate.control.certificate.select_gains`).

With the θ-Hessian ∇²_θU_θ (:mod:`collocate.theory.potential`) partitioned as (U_aa, U_au; U_ua, U_uu),

    α = sup_q λ_max(U_au U_uu⁻¹ U_ua − U_aa),   (22) U_uu ≻ 0,   (21) D(q) ≻ 0,

estimated over seeded Latin-hypercube samples of the domain (stacked: one LAPACK call per quantity for all
samples) and the targets, then refined locally (bounded Nelder–Mead from the best point): a lower estimate of
the true sup.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import Any, Callable

import numpy as np
import scipy.optimize

from collocate.control.contract import Schedule
from collocate.control.gain_report import Findings
from collocate.core.numeric import domain_scale, lambda_max, lambda_min
from collocate.core.system import System
from collocate.theory.potential import CoordinatesLike, n_actuated, schur_matrix, theta_hessian, theta_hessians

Array = np.ndarray

#: Largest relative FD error estimate of ∇²_θU_θ accepted at a refined argmax of α.
HESSIAN_RTOL: float = 1e-5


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


def sample_spectra(Hs: Array, n_a: int) -> tuple[Array, Array, Array, Array]:
    """For a stack of θ-Hessians (N, n, n): λ_min(U_uu), λ_max(S) and ‖S‖₂ of the Schur complement
    S = U_au U_uu⁻¹ U_ua − U_aa (:func:`~collocate.theory.potential.schur_matrix`), and where S was formed.

    Batched (one LAPACK call per quantity for all samples; each matrix is its own call inside it, as
    one at a time). ‖S‖₂ = max |λ(S)| (S symmetric). Where U_uu is singular λ_max(S) = inf and ‖S‖₂ = NaN
    (``solved`` False), as the per-sample survey had it.

    Returns
    -------
    lu, a, norm : (N,) arrays
    solved : (N,) bool array
    """
    N, n = Hs.shape[0], Hs.shape[1]
    solved = np.ones(N, dtype=bool)
    Haa, Hau, Huu = Hs[:, :n_a, :n_a], Hs[:, :n_a, n_a:], Hs[:, n_a:, n_a:]
    if n_a == n:
        lu, S = np.full(N, np.inf), -Haa
    else:
        lu = np.linalg.eigvalsh(0.5 * (Huu + np.swapaxes(Huu, 1, 2)))[:, 0]
        try:
            S = Hau @ np.linalg.solve(Huu, np.swapaxes(Hau, 1, 2)) - Haa
        except np.linalg.LinAlgError:  # some U_uu singular: sample by sample, flagging those
            S = np.zeros((N, n_a, n_a))
            for i, H in enumerate(Hs):
                try:
                    S[i] = schur_matrix(H, n_a)
                except np.linalg.LinAlgError:
                    solved[i] = False
    S = 0.5 * (S + np.swapaxes(S, 1, 2))
    ev = np.linalg.eigvalsh(S)
    a = np.where(solved, ev[:, -1], np.inf)
    norm = np.where(solved, np.maximum(np.abs(ev[:, 0]), np.abs(ev[:, -1])), np.nan)
    return lu, a, norm, solved


def survey_potential(system: System, coords: CoordinatesLike, Q: Array, schedule: Schedule,
                     tick: Callable[[], Any] | None = None) -> tuple[PotentialSurvey, Findings]:
    """α = max λ_max(U_au U_uu⁻¹ U_ua − U_aa) and min λ_min(U_uu) (condition (22)) over the samples Q and the
    targets' q_d, from the θ-Hessian ∇²_θU_θ (Cor. 2); the stiffness scale is the median of ‖Schur‖₂ over Q.
    ``tick`` (a progress bar's update) is called once per sample.

    The samples are stacked (:func:`~collocate.theory.potential.theta_hessians`, :func:`sample_spectra`); the
    first strict extremum is kept, NaN never counts, as a loop over the samples would find them."""
    n_a = n_actuated(system)
    ref = np.asarray(system.reference, float)
    alpha, alpha_q, source, c22, c22_q = -np.inf, ref.copy(), "sample", np.inf, ref.copy()
    Hs, ok = theta_hessians(system, coords, Q)  # stacked over the samples (one solve per step, not per q)
    notes = tuple(f"J_h singular at sample q = {q.tolist()}; skipped" for q in Q[~ok])
    idx = np.flatnonzero(ok)
    lu, a, norm, solved = sample_spectra(Hs[idx], n_a)
    if idx.size:
        k = int(np.argmin(np.where(np.isnan(lu), np.inf, lu)))
        if lu[k] < c22:
            c22, c22_q = float(lu[k]), Q[idx[k]].copy()
        k = int(np.argmax(np.where(np.isnan(a), -np.inf, a)))
        if a[k] > alpha:
            alpha, alpha_q = float(a[k]), Q[idx[k]].copy()
    if tick is not None:
        for _ in range(len(Q)):
            tick()
    norms = norm[solved]
    target_H = np.stack([theta_hessian(system, coords, tg.q_d) for tg in schedule.targets])
    c22_t = np.array([lambda_min(H[n_a:, n_a:]) for H in target_H])
    for tg, H, lu_t in zip(schedule.targets, target_H, c22_t):
        if lu_t < c22:
            c22, c22_q = float(lu_t), tg.q_d.copy()
        a_t = lambda_max(schur_matrix(H, n_a))
        if a_t > alpha:
            alpha, alpha_q, source = a_t, tg.q_d.copy(), "target"
    stiff = float(np.median(norms)) if norms.size else 1.0
    survey = PotentialSurvey(alpha, alpha_q, source, float(c22), c22_q, c22_t, target_H, stiff)
    return survey, Findings(notes=notes)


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
    """Condition (21) D(q) ≻ 0: min over the samples of λ_min(D(q)) and where (NaN without a damping matrix);
    the eigenvalues of the samples' symmetric parts in one stacked call."""
    c21, c21_q = np.nan, np.asarray(system.reference, float).copy()
    if system.damping_matrix is None:
        return float(c21), c21_q, Findings(notes=("no damping_matrix: condition (21) not checked",))
    c21 = np.inf
    if len(Q):
        D = np.stack([np.asarray(system.damping_matrix(q), dtype=float) for q in Q])
        d = np.linalg.eigvalsh(0.5 * (D + np.swapaxes(D, 1, 2)))[:, 0]
        k = int(np.argmin(np.where(np.isnan(d), np.inf, d)))
        if d[k] < c21:
            c21, c21_q = float(d[k]), Q[k].copy()
    if c21 <= 0:
        return float(c21), c21_q, Findings(violations=(
            f"condition (21) violated: lambda_min(D) = {c21:.4g} <= 0 at q = {np.round(c21_q, 6).tolist()}",))
    return float(c21), c21_q, Findings()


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


__all__ = [
    "HESSIAN_RTOL", "PotentialSurvey", "check_alpha_and_22", "check_damping", "potential_conditions", "refine_alpha",
    "sample_spectra", "survey_potential",
]

"""Per-target-window performance metrics of a closed-loop run, for ``metrics.json`` (dvc metrics).

Windows: target i is active on [t_i, t_{i+1}) (the last one on [t_T, t_end], t_end the last sample). On
each window, with e(t) = θ_ad − θ_a(t) and the step d = θ_ad − θ_a(t_i) (θ_a at the window's first sample):

``theta_error_ss``
    Steady-state error: mean of ‖e(t)‖₂ over the samples of the last 10 % of the window,
    t ≥ t_end_w − 0.1 (t_end_w − t_i) (units of θ_a, e.g. m of tendon).
``tip_error_ss`` / ``tip_error_ss_requested``
    The same mean of ‖p_tip(t) − p_tip(q_d)‖₂ (m), q_d the target's equilibrium, resp. the configuration
    requested by a ``q_d`` step (:attr:`collocate.control.contract.Target.q_requested`; NaN for other steps).
    The paper's "average norm of the steady-state Cartesian error" is the mean of these over the windows
    (``summary``).
``settling_time``
    2 % band around the set point: the time from t_i after which ‖e(t)‖₂ ≤ 0.02 ‖d‖₂ until the window's end;
    the last exit from the band is located by linear interpolation of ‖e‖ between the two samples around it
    (0 if it never leaves the band, NaN if it is outside at the window's last sample or ‖d‖ = 0).
``overshoot``
    Largest advance past the set point along the step direction, as a fraction of the step:
    max(0, max_t s(t) − 1) with s(t) = (θ_a(t) − θ_a(t_i))·d / ‖d‖² (for scalar θ_a the classic overshoot
    (peak − target) / (target − start); NaN for ‖d‖ = 0).
``u_peak``, ``u_rms``
    max over the window's samples of maxⱼ |uⱼ(t)|, and √(mean over samples and components of uⱼ²) (N for
    tendons).

``saturation`` (per run, one entry ``u<j>`` per input, 1-based)
    ``time``: how long input j was saturated (its unclipped value outside the controller's limits), from the
    output samples as a zero-order hold: Σ_k s_k (t_{k+1} − t_k) over all samples but the last (s_k = 1 when
    saturated at t_k), exact for saturation that starts and ends on grid points, within one output step per
    switch otherwise; ``first`` / ``last``: the first and last saturated sample times (None if never);
    ``intervals``: the number of separate saturated stretches.

``crossing`` (on the selected controller's entry, per baseline; :func:`crossing_times`)
    Per window and per tip reference (``equilibrium``: the tip of the target's equilibrium q_d, i.e. the one
    with θ_ad; ``requested``: the tip of the q_d a step asked for), the time from the window's start after
    which this run's tip error ‖p_tip − p_ref‖ stays at or below the baseline's until the window's end (last
    crossing, linearly interpolated between samples as ``settling_time``); 0 when it is never above, NaN
    when it is above at the window's last sample.

Everything is computed from the samples alone (no interpolation except the band crossing), so metrics of
synthetic signals are hand-checkable. NaN becomes ``None`` in :func:`json_safe` (JSON has no NaN).
"""

from __future__ import annotations

import math
from typing import Any, Mapping

import numpy as np

from collocate.control.contract import Schedule
from collocate.core.system import System

Array = np.ndarray

#: Fraction of each window over which steady-state errors are averaged.
STEADY_FRACTION: float = 0.1
#: Settling band, relative to the step size.
SETTLING_BAND: float = 0.02
#: Keys of each window's entry (stable order).
WINDOW_KEYS: tuple[str, ...] = ("t_start", "t_end", "theta_error_ss", "tip_error_ss", "tip_error_ss_requested",
                                "settling_time", "overshoot", "u_peak", "u_rms")


def settling_time(t: Array, err: Array, band: float) -> float:
    """Time from t[0] after which err(t) ≤ band for all later samples (linear interpolation of the exit).

    Parameters
    ----------
    t : (k,) array
    err : (k,) array
        Error norm, ≥ 0 (any signal works: "inside" means err ≤ band).
    band : float

    Returns
    -------
    float
        0 if err ≤ band everywhere, NaN if err[-1] > band.
    """
    outside = np.nonzero(err > band)[0]
    if outside.size == 0:
        return 0.0
    j = int(outside[-1])
    if j == err.size - 1:
        return math.nan
    e0, e1 = float(err[j]), float(err[j + 1])
    frac = (e0 - band) / (e0 - e1)  # e0 > band ≥ e1
    return float(t[j] + frac * (t[j + 1] - t[j]) - t[0])


def window_metrics(
    t: Array,
    theta_a: Array,
    theta_ad: Array,
    u: Array,
    tip: Array | None = None,
    tip_target: Array | None = None,
    tip_requested: Array | None = None,
) -> dict[str, float]:
    """Metrics of one window (see the module docstring), from its samples.

    Parameters
    ----------
    t : (k,) array
        Sample times of the window, increasing.
    theta_a : (k, m) or (k,) array
    theta_ad : (m,) array or float
    u : (k, m) or (k,) array
    tip : (k, 3) array or None
    tip_target, tip_requested : (3,) arrays or None

    Returns
    -------
    dict with the keys of :data:`WINDOW_KEYS` (floats, NaN where undefined).
    """
    t = np.asarray(t, dtype=float)
    th = np.asarray(theta_a, dtype=float).reshape(t.size, -1)
    thd = np.asarray(theta_ad, dtype=float).reshape(-1)
    uu = np.asarray(u, dtype=float).reshape(t.size, -1)
    t0, t1 = float(t[0]), float(t[-1])
    ss = t >= t1 - STEADY_FRACTION * (t1 - t0) - 1e-12 * max(1.0, abs(t1))
    e = thd[None, :] - th
    en = np.linalg.norm(e, axis=1)
    d = thd - th[0]
    dn = float(np.linalg.norm(d))
    out = {"t_start": t0, "t_end": t1, "theta_error_ss": float(np.mean(en[ss]))}

    def tip_err(ref: Array | None) -> float:
        if tip is None or ref is None or not np.all(np.isfinite(ref)):
            return math.nan
        return float(np.mean(np.linalg.norm(np.asarray(tip, dtype=float)[ss] - np.asarray(ref, dtype=float), axis=1)))

    out["tip_error_ss"] = tip_err(tip_target)
    out["tip_error_ss_requested"] = tip_err(tip_requested)
    if dn > 0:
        out["settling_time"] = settling_time(t, en, SETTLING_BAND * dn)
        s = (th - th[0]) @ d / dn**2
        out["overshoot"] = float(max(0.0, np.max(s) - 1.0))
    else:
        out["settling_time"] = out["overshoot"] = math.nan
    out["u_peak"] = float(np.max(np.abs(uu)))
    out["u_rms"] = float(np.sqrt(np.mean(uu**2)))
    return {k: out[k] for k in WINDOW_KEYS}


def saturation_metrics(t: Array, saturated: Array) -> dict[str, dict[str, float | int]]:
    """Per input: saturated ``time`` (s), ``first`` / ``last`` saturated sample (s, NaN if never) and the
    number of saturated ``intervals`` (module docstring).

    Parameters
    ----------
    t : (k,) array
        Sample times, increasing.
    saturated : (k, m) array of 0/1

    Returns
    -------
    dict
        ``{"u1": {"time", "first", "last", "intervals"}, ...}``.
    """
    t = np.asarray(t, dtype=float)
    S = np.asarray(saturated, dtype=bool).reshape(t.size, -1)
    dt = np.diff(t)
    out: dict[str, dict[str, float | int]] = {}
    for j in range(S.shape[1]):
        s = S[:, j]
        on = np.nonzero(s)[0]
        starts = int(np.count_nonzero(s[1:] & ~s[:-1]) + (1 if s.size and s[0] else 0))
        out[f"u{j + 1}"] = {
            "time": float(np.sum(dt[s[:-1]])),
            "first": float(t[on[0]]) if on.size else math.nan,
            "last": float(t[on[-1]]) if on.size else math.nan,
            "intervals": starts,
        }
    return out


#: Tip references of :func:`tip_errors`: the target's equilibrium (with θ_ad) and the requested q_d.
TIP_REFERENCES: tuple[str, ...] = ("equilibrium", "requested")


def target_tips(schedule: Schedule, system: System | None) -> dict[str, Array] | None:
    """Tip positions (T, 3) (m) of each target's equilibrium q_d and requested q_d (NaN rows where a step
    requested no configuration); None without ``system.tip_pose``."""
    tip_pose = None if system is None else system.tip_pose
    if tip_pose is None or not schedule.targets:
        return None
    tip = lambda q: np.asarray(tip_pose(np.asarray(q, dtype=float)), dtype=float)[:3, 3]  # noqa: E731
    eq = np.stack([tip(tg.q_d) for tg in schedule.targets])
    req = np.stack([tip(tg.q_requested) if tg.q_requested is not None else np.full(3, np.nan)
                    for tg in schedule.targets])
    return {"equilibrium": eq, "requested": req}


def tip_errors(result: Any, schedule: Schedule, system: System | None) -> dict[str, Array] | None:
    """‖p_tip(t) − p_ref(target active at t)‖₂ (k,) (m) for each reference of :data:`TIP_REFERENCES`
    (NaN where the reference is undefined); None when the run or the model has no tip, or there are no targets."""
    tips = target_tips(schedule, system)
    if tips is None or getattr(result, "tip", None) is None:
        return None
    idx = np.asarray(result.target_index, dtype=int)
    P = np.asarray(result.tip, dtype=float)
    return {ref: np.linalg.norm(P - tips[ref][idx], axis=1) for ref in TIP_REFERENCES}


def crossing_times(result: Any, baseline: Any, schedule: Schedule, system: System | None) -> dict[str, Any] | None:
    """Per window, per reference: when ``result``'s tip error falls below ``baseline``'s for good (module
    docstring); NaN where undefined. Only the samples both runs share (same times) are compared.

    Returns
    -------
    dict or None
        ``{"window_<i>": {"equilibrium": s, "requested": s}}`` (s from the window's start); None without tips.
    """
    ea, eb = tip_errors(result, schedule, system), tip_errors(baseline, schedule, system)
    if ea is None or eb is None:
        return None
    k = min(np.size(result.t), np.size(baseline.t))
    same = k > 0 and np.array_equal(np.asarray(result.t)[:k], np.asarray(baseline.t)[:k])
    out: dict[str, Any] = {}
    for i in range(len(schedule.targets)):
        sel = np.nonzero(np.asarray(result.target_index)[:k] == i)[0] if same else np.zeros(0, dtype=int)
        win: dict[str, float] = {}
        for ref in TIP_REFERENCES:
            d = ea[ref][sel] - eb[ref][sel]
            ok = sel.size >= 2 and bool(np.all(np.isfinite(d)))
            # d > 0 "outside the band 0": settling_time locates its last exit
            win[ref] = settling_time(np.asarray(result.t)[sel], d, 0.0) if ok else math.nan
        out[f"window_{i}"] = win
    return out


def compute_metrics(result: Any, schedule: Schedule, system: System | None = None) -> dict[str, Any]:
    """Metrics of a :class:`~collocate.sim.simulation.SimResult`, one entry per target window.

    Parameters
    ----------
    result : SimResult
    schedule : Schedule
        The one simulated (targets' q_d, q_requested for the tip references).
    system : System or None
        For ``tip_pose`` at the targets (tip errors NaN without it).

    Returns
    -------
    dict
        JSON-ready (Python floats/ints/str; undefined values, NaN in :func:`window_metrics`, are None):
        ``{"controller", "status", "theta_a_mode", "window_0": {...}, ..., "summary": {...}, "solver": {...}}``;
        window entries have the keys of :data:`WINDOW_KEYS`; ``summary`` has ``theta_error_ss_mean``,
        ``tip_error_ss_mean``, ``tip_error_ss_requested_mean`` (means over the windows), ``u_peak`` (over the
        windows; over the whole run when the schedule has no targets, which gives no windows) and ``t_reached``; ``solver`` has ``wall_time``, ``steps``, ``nfev``, ``njev``, ``nlu``, ``jac_fev``,
        ``restarts``, ``fallback_times`` (segments redone by the fallback solver); ``saturation``
        (:func:`saturation_metrics`, when the run records it). Windows the run
        never reached are left out (a partial run has fewer).
    """
    tip_pose = None if system is None else system.tip_pose
    out: dict[str, Any] = {"controller": result.controller, "status": result.status, "theta_a_mode": result.theta_a_mode}
    wins: list[dict[str, float]] = []
    for i, tg in enumerate(schedule.targets):
        sel = np.nonzero(result.target_index == i)[0]
        if sel.size < 2:
            continue
        ref = req = None
        if tip_pose is not None and result.tip is not None:
            ref = np.asarray(tip_pose(np.asarray(tg.q_d, dtype=float)), dtype=float)[:3, 3]
            q_req = tg.q_requested
            if q_req is not None:
                req = np.asarray(tip_pose(np.asarray(q_req, dtype=float)), dtype=float)[:3, 3]
        w = window_metrics(result.t[sel], result.theta_a[sel], tg.theta_ad, result.u[sel],
                           None if result.tip is None else result.tip[sel], ref, req)
        out[f"window_{i}"] = w
        wins.append(w)

    def mean(key: str) -> float:
        vals = [w[key] for w in wins]
        return float(np.mean(vals)) if vals else math.nan  # NaN if any window's value is undefined

    out["summary"] = {
        "theta_error_ss_mean": mean("theta_error_ss"),
        "tip_error_ss_mean": mean("tip_error_ss"),
        "tip_error_ss_requested_mean": mean("tip_error_ss_requested"),
        # without targets (an open loop on its own inputs) there are no windows: the peak of the whole run
        "u_peak": float(max((w["u_peak"] for w in wins), default=math.nan if schedule.targets else _peak(result.u))),
        "t_reached": float(result.t_reached),
    }
    sat = getattr(result, "saturated", None)
    if sat is not None:
        out["saturation"] = saturation_metrics(result.t, sat)
    out["solver"] = {k: (float(getattr(result, k)) if k == "wall_time" else int(getattr(result, k)))
                     for k in ("wall_time", "steps", "nfev", "njev", "nlu", "jac_fev", "restarts")}
    fb = getattr(result, "fallback_times", None)
    out["solver"]["fallback_times"] = [] if fb is None else [float(v) for v in np.atleast_1d(fb)]
    return json_safe(out)


def _peak(u: Array) -> float:
    """max |u| over a run (NaN when it has no finite sample)."""
    finite = np.abs(np.asarray(u, dtype=float))[np.isfinite(u)]
    return float(finite.max()) if finite.size else math.nan


def json_safe(obj: Any) -> Any:
    """Copy of nested dicts/lists with NaN/inf floats as None and numpy scalars as Python numbers."""
    if isinstance(obj, Mapping):
        return {str(k): json_safe(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [json_safe(v) for v in obj]
    if isinstance(obj, (np.integer,)):
        return int(obj)
    if isinstance(obj, (float, np.floating)):
        f = float(obj)
        return f if math.isfinite(f) else None
    if isinstance(obj, np.ndarray):
        return json_safe(obj.tolist())
    return obj


def flatten(metrics: Mapping[str, Any], sep: str = ".") -> dict[str, Any]:
    """``{"window_0": {"u_peak": 1}}`` → ``{"window_0.u_peak": 1}`` (for sweep tables)."""
    flat: dict[str, Any] = {}
    for k, v in metrics.items():
        if isinstance(v, Mapping):
            for kk, vv in flatten(v, sep).items():
                flat[f"{k}{sep}{kk}"] = vv
        else:
            flat[k] = v
    return flat


__all__ = ["SETTLING_BAND", "STEADY_FRACTION", "TIP_REFERENCES", "WINDOW_KEYS", "compute_metrics", "crossing_times",
           "flatten",
           "saturation_metrics", "target_tips", "tip_errors", "json_safe",
           "settling_time", "window_metrics"]


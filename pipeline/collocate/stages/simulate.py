"""Stage ``simulate``: the closed loops of Sec. VII on the model, from the certified gains.

Simulates the selected ``controller`` and, when ``simulation.compare`` is true, every controller of the
``baselines`` group (by default the q-space PD+ (25)), all on the same target schedule, with
:func:`collocate.sim.simulation.simulate`. The artifact holds one group per run under ``runs/<label>``
(t, q, q̇, θ_a, θ_a targets, u, integral state, tip, energy, Lyapunov function, solver statistics, status)
and their metrics, the selected controller's with the time its tip error falls below each baseline's
(``crossing``, :func:`collocate.sim.metrics.crossing_times`); ``metrics.json`` (all of them) and
``metrics_summary.json`` (a few flat numbers per run, dvc's metrics) are exported beside it.
Wall-clock times are printed, never stored (reruns give byte-identical files).
"""

from __future__ import annotations

import json
import os
from dataclasses import fields
from typing import Any, Mapping

import numpy as np

from collocate.control.contract import Gains
from collocate.control.laws import controllers
from collocate.control.gain_spec import parse_gains, resolve_gains_config
from collocate.sim.metrics import compute_metrics, crossing_times, json_safe
from collocate.artifacts.schema import Artifact, dump_config
from collocate.core.settings import ConfigError, choice, setting
from collocate.sim.simulation import SimResult, simulate
from collocate.stages.gains import experiment_gains, schedule_and_gains
from collocate.stages.model import without_dynamics
from collocate.stages.synthesize import require_verified
from collocate.stages.views import SynthesisView

NEEDS: tuple[str, ...] = ("model", "check", "synthesize", "gains")
SECTIONS: tuple[str, ...] = ("simulation", "baselines")
THETA_A = ("auto", "closed_form", "quadrature", "model", "online")
_NOT_STORED = {"wall_time", "postprocess_time"}  # machine-dependent: printed, not written
PROGRESS_ENV = "COLLOCATE_PROGRESS"  # "0": no progress bar (set by the CLI under multirun)



def inapplicable(config: Mapping[str, Any], inputs: Mapping[str, Artifact]) -> str | None:
    """The closed loop needs dynamics (M, ∇U, D) from the ``model`` input; its targets are the gains'."""
    return without_dynamics(inputs["model"])


def _baseline_gains(cfg: Mapping[str, Any], m: int, primary: Gains,
                    own: Any) -> tuple[Gains, dict[str, str]]:
    """Gains of a baseline controller from its own config, else the system's ``experiment.gains`` for it
    (``own``); an ``auto`` gain takes the selected controller's (certified) one. Returns the gains and the
    origin of each."""
    resolved, origins = resolve_gains_config(cfg, own)
    spec = parse_gains(resolved, m, origins)
    gains = spec.gains(primary.K_P if spec.K_P is None else spec.K_P,
                       primary.K_D if spec.K_D is None else None, primary.K_I if spec.K_I is None else None)
    return gains, origins


def _runs(config: Mapping[str, Any], m: int, primary: Gains,
          primary_origin: str) -> list[tuple[str, Mapping[str, Any], Gains, str]]:
    """(label, controller config, gains, origin of the gains as JSON) of the selected controller and the baselines."""
    ctrl = config.get("controller") or {}
    runs = [(str(ctrl.get("name", "controller")), ctrl, primary, primary_origin)]
    if setting(config, "simulation.compare", bool, True):
        for label, cfg in sorted((config.get("baselines") or {}).items()):
            if cfg and str(label) != runs[0][0]:
                g, origin = _baseline_gains(cfg, m, primary, experiment_gains(config))
                runs.append((str(label), cfg, g, json.dumps(origin, sort_keys=True)))
    return runs


def _gains_record(g: Gains) -> dict[str, Any]:
    """The gains a run used (``runs/<label>/gains``): K_P, K_D, K_I (m, m), γ, and k_P, k_D of (25)."""
    return {"K_P": np.asarray(g.K_P, float), "K_D": np.asarray(g.K_D, float), "K_I": np.asarray(g.K_I, float),
            "gamma": float(g.gamma), "k_P": float(g.k_P), "k_D": float(g.k_D)}


def _encode(res: SimResult) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for f in fields(res):
        if f.name in _NOT_STORED:
            continue
        value = getattr(res, f.name)
        out[f.name] = value
    return out


def _theta_a_mode(config: Mapping[str, Any], method: str) -> str:
    mode = choice(config, "simulation.theta_a", THETA_A, "auto")
    if mode == "auto":
        return {"symbolic": "closed_form", "quadrature": "quadrature", "model": "model"}[method]
    return mode


def run(config: Mapping[str, Any], inputs: Mapping[str, Artifact]) -> Artifact:
    """Simulate the controller(s) on the model; return the ``simulate`` artifact (writes nothing)."""
    require_verified(inputs["synthesize"], "simulate")
    view = SynthesisView.from_artifact(inputs["synthesize"])
    system = view.system
    schedule, gains = schedule_and_gains(inputs["gains"])
    experiment = (config.get("system") or {}).get("experiment") or {}
    t_end = setting(config, "simulation.t_end", float, None)
    if t_end is None:  # (0 is not None: simulate() refuses it rather than running the experiment's horizon)
        t_end = experiment.get("t_end")
    if t_end is None:
        raise ConfigError("simulation.t_end: not set and the system's experiment has no t_end")
    vec = lambda key, default: setting(config, key, lambda v: np.asarray(v, dtype=float).reshape(system.n), default)  # noqa: E731
    q0 = vec("simulation.q0", np.asarray(system.reference, dtype=float))
    qdot0 = vec("simulation.qdot0", np.zeros(system.n))
    mode = _theta_a_mode(config, inputs["synthesize"].data["method"])
    progress = False if os.environ.get(PROGRESS_ENV) == "0" else None
    registry = controllers()
    data: dict[str, Any] = {"labels": [], "runs": {}, "t_end": float(t_end), "theta_a_mode": mode}
    results: dict[str, SimResult] = {}
    metrics: dict[str, dict[str, Any]] = {}
    origin: dict[str, str] = {}
    used: dict[str, Gains] = {}
    for label, cfg, g, gain_origin in _runs(config, system.m, gains, str(inputs["gains"].data.get("gain_origin", "{}"))):
        name = str(cfg.get("name", label))
        if name not in registry:
            raise ConfigError(f"controller {name!r} is not registered (known: {', '.join(sorted(registry))})")
        controller = registry[name](cfg, system, schedule, g)
        res = simulate(system, controller, schedule, mode, view.y, q0, qdot0, float(t_end),
                       setting(config, "simulation.solver", dict, {}), progress=progress)
        met = compute_metrics(res, schedule, system)
        met.get("solver", {}).pop("wall_time", None)
        data["labels"].append(label)
        results[label], metrics[label], origin[label], used[label] = res, met, gain_origin, g
    # when the selected controller's tip error falls below each baseline's (per window and reference)
    primary = data["labels"][0]
    crossing = {b: crossing_times(results[primary], results[b], schedule, system) for b in data["labels"][1:]}
    if any(c is not None for c in crossing.values()):
        metrics[primary]["crossing"] = json_safe({b: c for b, c in crossing.items() if c is not None})
    for label in data["labels"]:
        data["runs"][label] = {**_encode(results[label]),
                               "metrics_json": json.dumps(json_safe(metrics[label]), sort_keys=True),
                               "gains": _gains_record(used[label]), "gain_origin": origin[label]}
    return Artifact(stage="simulate", system=system.name, config=dump_config(config), data=data)


def exports(artifact: Artifact) -> dict[str, bytes]:
    """``metrics.json`` for dvc: ``{label: metrics}`` of every run (stable keys, sorted), and
    ``artifact: {file: "simulate.h5", digest}``, the payload digest of the artifact it was derived from
    (the metrics are stored inside ``simulate.h5``; this file is only ever a copy, and a copy that
    disagrees with the artifact is rewritten by the runner and reported by ``inspect``)."""
    runs = artifact.data["runs"]
    doc: dict[str, Any] = {label: json.loads(runs[label]["metrics_json"]) for label in artifact.data["labels"]}
    doc["artifact"] = {"file": "simulate.h5", "digest": artifact.digest}
    return {"metrics.json": (json.dumps(doc, indent=2, sort_keys=True) + "\n").encode(),
            "metrics_summary.json": (json.dumps(summary_metrics(artifact), indent=2, sort_keys=True) + "\n").encode()}


#: The numbers of ``metrics_summary.json`` per run (from its metrics' ``summary``), besides ``success``.
SUMMARY_KEYS: tuple[str, ...] = ("tip_error_ss_mean", "tip_error_ss_requested_mean", "theta_error_ss_mean", "u_peak",
                                 "t_reached")


def summary_metrics(artifact: Artifact) -> dict[str, float]:
    """A flat ``{"<label>.<name>": number}`` of a few named numbers per run (dvc's metrics): the mean
    steady-state tip errors against eq(θ_ad) and q_d (m), |θ̃_a| (units of θ_a), the peak input, the time
    reached (s) and ``success`` (1 or 0). Numbers a run does not have (no tip) are left out."""
    out: dict[str, float] = {}
    runs = artifact.data["runs"]
    for label in artifact.data["labels"]:
        summary = json.loads(runs[label]["metrics_json"]).get("summary") or {}
        out[f"{label}.success"] = float(runs[label]["status"] == "success")
        for key in SUMMARY_KEYS:
            value = summary.get(key)
            if isinstance(value, (int, float)) and np.isfinite(value):
                out[f"{label}.{key}"] = float(value)
    return out

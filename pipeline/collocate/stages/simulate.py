"""Stage ``simulate``: the closed loops of Sec. VII on the model, from the certified gains.

Simulates the selected ``controller`` and, when ``simulation.compare`` is true, every controller of the
``baselines`` group (by default the q-space PD+ (25)), all on the same target schedule, with
:func:`collocate.sim.simulation.simulate`. The artifact holds one group per run under ``runs/<label>``
(t, q, q̇, θ_a, θ_a targets, u, integral state, tip, energy, Lyapunov function, solver statistics, status)
and their metrics, the selected controller's with the time its tip error falls below each baseline's
(``crossing``, :func:`collocate.sim.metrics.crossing_times`); ``metrics.json`` (dvc metrics) is exported beside it.
Wall-clock times are printed, never stored (reruns give byte-identical files).
"""

from __future__ import annotations

import json
from dataclasses import fields
from typing import Any, Mapping

import numpy as np

from collocate.control.contract import Gains
from collocate.control.laws import controllers
from collocate.control.gain_spec import parse_gains
from collocate.sim.metrics import compute_metrics, crossing_times, json_safe
from collocate.artifacts.schema import Artifact, dump_config
from collocate.core.progress import progress_option
from collocate.core.settings import ConfigError, choice, setting
from collocate.sim.simulation import SimResult, simulate
from collocate.stages.gains import schedule_and_gains
from collocate.stages.model import without_dynamics
from collocate.stages.synthesize import require_verified
from collocate.stages.views import SynthesisView

NEEDS: tuple[str, ...] = ("model", "check", "synthesize", "gains")
SECTIONS: tuple[str, ...] = ("simulation", "baselines")
THETA_A = ("auto", "closed_form", "quadrature", "model", "online")
_NOT_STORED = {"wall_time", "postprocess_time"}  # machine-dependent: printed, not written



def inapplicable(config: Mapping[str, Any], inputs: Mapping[str, Artifact]) -> str | None:
    """The closed loop needs dynamics (M, ∇U, D) from the ``model`` input; its targets are the gains'."""
    return without_dynamics(inputs["model"])


def _baseline_gains(cfg: Mapping[str, Any], m: int, primary: Gains) -> Gains:
    """Gains of a baseline controller from its own config (``k_p: auto`` takes the primary's K_P)."""
    spec = parse_gains(cfg, m)
    return spec.gains(primary.K_P if spec.K_P is None else spec.K_P)


def _runs(config: Mapping[str, Any], m: int, primary: Gains) -> list[tuple[str, Mapping[str, Any], Gains]]:
    ctrl = config.get("controller") or {}
    runs = [(str(ctrl.get("name", "controller")), ctrl, primary)]
    if setting(config, "simulation.compare", bool, True):
        for label, cfg in sorted((config.get("baselines") or {}).items()):
            if cfg and str(label) != runs[0][0]:
                runs.append((str(label), cfg, _baseline_gains(cfg, m, primary)))
    return runs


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
    progress = progress_option()
    registry = controllers()
    data: dict[str, Any] = {"labels": [], "runs": {}, "t_end": float(t_end), "theta_a_mode": mode}
    results: dict[str, SimResult] = {}
    metrics: dict[str, dict[str, Any]] = {}
    for label, cfg, g in _runs(config, system.m, gains):
        name = str(cfg.get("name", label))
        if name not in registry:
            raise ConfigError(f"controller {name!r} is not registered (known: {', '.join(sorted(registry))})")
        controller = registry[name](cfg, system, schedule, g)
        res = simulate(system, controller, schedule, mode, view.y, q0, qdot0, float(t_end),
                       setting(config, "simulation.solver", dict, {}), progress=progress, label=f"simulate {label}")
        met = compute_metrics(res, schedule, system)
        met.get("solver", {}).pop("wall_time", None)
        data["labels"].append(label)
        results[label], metrics[label] = res, met
    # when the selected controller's tip error falls below each baseline's (per window and reference)
    primary = data["labels"][0]
    crossing = {b: crossing_times(results[primary], results[b], schedule, system) for b in data["labels"][1:]}
    if any(c is not None for c in crossing.values()):
        metrics[primary]["crossing"] = json_safe({b: c for b, c in crossing.items() if c is not None})
    for label in data["labels"]:
        data["runs"][label] = {**_encode(results[label]),
                               "metrics_json": json.dumps(json_safe(metrics[label]), sort_keys=True)}
    return Artifact(stage="simulate", system=system.name, config=dump_config(config), data=data)


def exports(artifact: Artifact) -> dict[str, bytes]:
    """``metrics.json`` for dvc: ``{label: metrics}`` of every run (stable keys, sorted), and
    ``artifact: {file: "simulate.h5", digest}``, the payload digest of the artifact it was derived from
    (the metrics are stored inside ``simulate.h5``; this file is only ever a copy, and a copy that
    disagrees with the artifact is rewritten by the runner and reported by ``inspect``)."""
    runs = artifact.data["runs"]
    doc: dict[str, Any] = {label: json.loads(runs[label]["metrics_json"]) for label in artifact.data["labels"]}
    doc["artifact"] = {"file": "simulate.h5", "digest": artifact.digest}
    return {"metrics.json": (json.dumps(doc, indent=2, sort_keys=True) + "\n").encode()}

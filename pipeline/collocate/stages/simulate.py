"""Stage ``simulate``: the closed loops of Sec. VII on the model, from the certified gains.

Simulates the selected ``controller`` and, when ``simulation.compare`` is true, every controller of the
``baselines`` group (by default the q-space PD+ (25)), all on the same target schedule, with
:func:`collocate.sim.simulation.simulate`. The artifact holds one group per run under ``runs/<label>``
(t, q, q̇, θ_a, θ_a targets, u, integral state, tip, energy, Lyapunov function, solver statistics, status)
and their metrics, the selected controller's with the time its tip error falls below each baseline's
(``crossing``, :func:`collocate.sim.metrics.crossing_times`); ``metrics.json`` (all of them) and
``metrics_summary.json`` (a few flat numbers per run, dvc's metrics) are exported beside it. Each run records
the gains it used and their origin (``auto``, ``experiment``, ``override``).

An open loop on its own inputs (``controller=open_loop`` with ``u`` or ``steps``) reads no targets and no gains:
:func:`needs` leaves the ``gains`` stage out (it is not run), the run has an empty schedule, and the baselines,
which regulate to targets, are not simulated (a note says so).

Per run, one line on stderr gives the integration's wall time and step counts; wall-clock times are printed,
never stored (reruns give byte-identical files).
"""

from __future__ import annotations

import json
import sys
from dataclasses import dataclass, field
from typing import Any, Callable, Mapping

import numpy as np

from collocate.artifacts.cache import PartCache
from collocate.artifacts.codec import from_payload, payload_artifact, to_payload
from collocate.control.contract import Gains, Schedule
from collocate.control.targets import input_kinds
from collocate.core.stored import FLATTEN, stored
from collocate.core.system import System
from collocate.control.laws import controllers
from collocate.control.laws.open_loop import has_own_inputs
from collocate.control.gain_spec import parse_gains, resolve_gains_config
from collocate.sim.metrics import compute_metrics, crossing_times, json_safe
from collocate.artifacts.schema import Artifact, dump_config, tree_digest
from collocate.core.parallel import AUTO, parse_workers, resolve_workers, run_tasks
from collocate.core.progress import progress_option
from collocate.core.settings import ConfigError, choice, setting
from collocate.sim.simulation import SimResult, prepare, simulate
from collocate.stages.gains import experiment_gains, schedule_and_gains
from collocate.stages.model import without_dynamics
from collocate.stages.synthesize import require_verified
from collocate.stages.views import SynthesisView

NEEDS: tuple[str, ...] = ("model", "check", "synthesize", "gains")
SECTIONS: tuple[str, ...] = ("simulation", "baselines")
#: The runner gives :func:`run` a :class:`PartCache` for its runs (:func:`cached_run`).
CACHED_PARTS = True
#: Keys of those sections that say how the stage computes, never what: not stored, so they key neither the
#: artifact's config (its bytes, its currency) nor the cache (``simulation.workers``: any count, same runs).
UNSTORED: tuple[str, ...] = ("simulation.workers",)
THETA_A = ("auto", "closed_form", "quadrature", "model", "online")
#: Most backbone frames stored per run (equally spaced output samples; the rod's curve at each).
BACKBONE_FRAMES = 200
#: Points along the backbone of each stored frame.
BACKBONE_POINTS = 60
Array = np.ndarray



def needs_gains(config: Mapping[str, Any]) -> bool:
    """Whether the selected controller reads targets and certified gains: every law but an open loop on its own
    inputs (``controller=open_loop`` with ``u`` or ``steps``)."""
    ctrl = config.get("controller") or {}
    return not (str(ctrl.get("name")) == "open_loop" and has_own_inputs(ctrl))


def needs(config: Mapping[str, Any]) -> tuple[str, ...]:
    """``NEEDS``, without ``gains`` when the controller needs no certificate (:func:`needs_gains`)."""
    return NEEDS if needs_gains(config) else tuple(name for name in NEEDS if name != "gains")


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


@dataclass(frozen=True)
class RunSpec:
    """One run to simulate: its label, the law's name, its config section and typed settings."""

    label: str
    law: str
    cfg: Mapping[str, Any]
    settings: Any


def run_specs(config: Mapping[str, Any]) -> list[RunSpec]:
    """The selected controller and (``simulation.compare``) every baseline, each law's settings parsed
    here, at the edge, before any model is built (a bad value is a ConfigError naming its key)."""
    registry = controllers()
    ctrl = config.get("controller") or {}
    sections = [(str(ctrl.get("name", "controller")), "controller", ctrl)]
    # baselines regulate to targets: none for an open loop on its own inputs (no targets, no gains)
    if needs_gains(config) and setting(config, "simulation.compare", bool, True):
        for label, cfg in sorted((config.get("baselines") or {}).items()):
            if cfg and str(label) != sections[0][0]:
                sections.append((str(label), f"baselines.{label}", cfg))
    specs = []
    for label, where, cfg in sections:
        name = str(cfg.get("name", label))
        if name not in registry:
            raise ConfigError(f"controller {name!r} is not registered (known: {', '.join(sorted(registry))})")
        specs.append(RunSpec(label, name, cfg, registry[name].settings(cfg, where)))
    return specs


@dataclass(frozen=True)
class Backbone:
    """``runs/<label>/backbone/``: the soft rod's shape at a subsample of the output times."""

    index: Array = stored(f"(b,) output samples (0-based) of the frames: at most {BACKBONE_FRAMES}, equally spaced, "
                          "first and last included")
    points: Array = stored(f"(b, {BACKBONE_POINTS}, 3) backbone p(X) at equally spaced abscissae, base to tip", "m")


@dataclass(frozen=True)
class RunRecord:
    """``runs/<label>/``: one closed-loop run, its metrics (JSON text, as ``metrics.json``) and backbone."""

    result: SimResult = field(metadata={FLATTEN: True})
    metrics_json: str = stored("the run's metrics as JSON (indices 0-based, windows in target order)")
    gains: Gains | None = stored("the gains the run used (absent: an open loop without a certificate)", default=None)
    gain_origin: str = stored('JSON {"k_p": origin, ...}: auto, experiment or override', default="{}")
    backbone: Backbone | None = stored("backbone shapes (soft models only)", default=None)


@dataclass(frozen=True)
class SimulatePayload:
    """``simulate.h5``: every run of the selected controller and its baselines on one schedule."""

    labels: tuple[str, ...] = stored("run labels, the selected controller first")
    runs: Mapping[str, RunRecord] = stored("one group per run, by label")
    t_end: float = stored("simulated horizon", "s")
    theta_a_mode: str = stored("simulation.theta_a: how the controllers read θ_a")
    coordinate_names: tuple[str, ...] = stored("(n,) names of q (columns of runs/<label>/q)")
    input_names: tuple[str, ...] = stored("(m,) names of the inputs (columns of runs/<label>/u)")
    notes: tuple[str, ...] = stored("what was not simulated and why (absent: none)", default=())


def backbone_frames(system: System, q: Array) -> Backbone | None:
    """The backbone at up to BACKBONE_FRAMES equally spaced output samples (None: the model has none, or is
    not a soft rod: a rigid system's ``kinematics:`` chain is redrawn from q, never stored). The frames go
    to the rod's backbone as one stack (:meth:`collocate.soft.rod.Rod.poses`: its basis evaluated once)."""
    extras = system.extras or {}
    shape = extras.get("backbone")
    if shape is None or "rod" not in extras or not len(q):
        return None
    index = np.unique(np.linspace(0, len(q) - 1, min(BACKBONE_FRAMES, len(q))).round().astype(np.int64))
    points = np.asarray(shape(np.asarray(q, dtype=float)[index], BACKBONE_POINTS), dtype=float)
    return Backbone(index, points.reshape(index.size, BACKBONE_POINTS, 3))


def sim_results(artifact: Artifact) -> list[tuple[str, SimResult]]:
    """The runs of a ``simulate`` artifact as (label, SimResult) (wall times, not stored, are 0)."""
    payload = from_payload(SimulatePayload, artifact.data)
    return [(label, payload.runs[label].result) for label in payload.labels]


def _theta_a_mode(config: Mapping[str, Any], method: str) -> str:
    mode = choice(config, "simulation.theta_a", THETA_A, "auto")
    if mode == "auto":
        return {"symbolic": "closed_form", "quadrature": "quadrature", "model": "model"}[method]
    return mode


def run(config: Mapping[str, Any], inputs: Mapping[str, Artifact], parts: PartCache | None = None) -> Artifact:
    """Simulate the controller(s) on the model; return the ``simulate`` artifact (writes nothing). With
    ``parts``, each run is looked up in (and stored to) the artifact cache (:func:`cached_run`)."""
    require_verified(inputs["synthesize"], "simulate")
    specs = run_specs(config)
    view = SynthesisView.from_artifact(inputs["synthesize"])
    system = view.system
    # an open loop on its own inputs runs without the gains stage: no targets, no gains
    schedule, gains = schedule_and_gains(inputs["gains"]) if "gains" in inputs else (Schedule(()), None)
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
    registry = controllers()
    origin: dict[str, str] = {}
    used: dict[str, Gains | None] = {}
    primary_origin = str(inputs["gains"].data.get("gain_origin", "{}")) if "gains" in inputs else "{}"
    for i, spec in enumerate(specs):
        if i == 0:
            used[spec.label], origin[spec.label] = gains, primary_origin
        else:
            assert gains is not None  # baselines run only with a certified schedule (run_specs)
            used[spec.label], origins = _baseline_gains(spec.cfg, system.m, gains, experiment_gains(config))
            origin[spec.label] = json.dumps(origins, sort_keys=True)
    # the runs are independent: one worker process each (core.parallel; results in this order, so the
    # artifact is the same with any number of workers), progress bars only when they run here one by one
    workers = resolve_workers(setting(config, "simulation.workers", parse_workers, AUTO), len(specs))
    progress = progress_option() if workers == 1 else False
    solver_cfg = setting(config, "simulation.solver", dict, {})
    run_settings = (mode, q0, qdot0, float(t_end), solver_cfg)

    def one_run(spec: RunSpec) -> Callable[[], tuple[RunPart, bool, dict[str, Any]]]:
        def compute() -> RunPart:
            controller = registry[spec.law].build(spec.settings, system, schedule, used[spec.label])
            return RunPart.of(system, simulate(system, controller, schedule, mode, view.y, q0, qdot0, float(t_end),
                                               solver_cfg, progress=progress, label=f"simulate {spec.label}"))

        def task() -> tuple[RunPart, bool, dict[str, Any]]:
            part, hit = cached_run(parts, inputs, spec, used[spec.label], schedule, run_settings, compute)
            met = compute_metrics(part.result, schedule, system)
            met.get("solver", {}).pop("wall_time", None)
            return part, hit, met
        return task

    if workers > 1:  # the solver's module and the model's kernels loaded once, not in every worker
        prepare(system, solver_cfg, q0, qdot0)
    outcomes = dict(zip((spec.label for spec in specs), run_tasks([one_run(spec) for spec in specs], workers)))
    results = {label: out[0].result for label, out in outcomes.items()}
    metrics = {label: out[2] for label, out in outcomes.items()}
    for label, (part, hit, _) in outcomes.items():  # here, not in the workers: in run order, to this process's stderr
        _print_timing(label, part.result, hit)
    notes: tuple[str, ...] = ()
    if gains is None and setting(config, "simulation.compare", bool, True) and config.get("baselines"):
        notes = (f"baselines not simulated ({', '.join(sorted(map(str, config['baselines'])))}): the open "
                 "loop runs on its own inputs, without targets or certified gains, which they regulate to",)
    # when the selected controller's tip error falls below each baseline's (per window and reference)
    labels = list(results)
    crossing = {b: crossing_times(results[labels[0]], results[b], schedule, system) for b in labels[1:]}
    if any(c is not None for c in crossing.values()):
        metrics[labels[0]]["crossing"] = json_safe({b: c for b, c in crossing.items() if c is not None})
    runs = {label: RunRecord(results[label], json.dumps(json_safe(metrics[label]), sort_keys=True),
                             used[label], origin[label], outcomes[label][0].backbone)
            for label in labels}
    payload = SimulatePayload(tuple(labels), runs, float(t_end), mode, tuple(system.coordinates),
                              input_kinds(system)[0], notes)
    return payload_artifact("simulate", system.name, dump_config(config), payload)


@dataclass(frozen=True)
class RunPart:
    """One run as the artifact cache stores it: its result and its backbone frames (a function of the run)."""

    result: SimResult = field(metadata={FLATTEN: True})
    backbone: Backbone | None = stored("backbone shapes (soft models only)", default=None)

    @classmethod
    def of(cls, system: System, result: SimResult) -> RunPart:
        return cls(result, backbone_frames(system, result.q))


def cached_run(parts: PartCache | None, inputs: Mapping[str, Artifact], spec: RunSpec, gains: Gains | None,
               schedule: Schedule, settings: tuple[str, Array, Array, float, Mapping[str, Any]],
               compute: Callable[[], RunPart]) -> tuple[RunPart, bool]:
    """One run: ``compute()``, or (with ``parts``) its artifact-cache entry; and whether it was a hit.

    The key is everything the run's result depends on: the law and its config section, the gains it
    uses and the schedule (their stored payloads, by digest), ``settings`` = (θ_a mode, q0, q̇0, t_end,
    solver settings), the synthesis (whose hash covers the model, the check and the system's config) and
    the code version: the baseline a sweep's jobs simulate alike is simulated once. A hit is the run read
    back from its stored payload (with its backbone frames, which cost as much as a tenth of the run), which
    gives this stage's payload the same bytes as the run computed (only the wall time, never stored, is 0).
    """
    if parts is None:
        part, hit = compute(), False
    else:
        mode, q0, qdot0, t_end, solver = settings
        material = {
            "law": spec.law, "controller": dict(spec.cfg), "theta_a": mode, "q0": q0.tolist(), "qdot0": qdot0.tolist(),
            "t_end": t_end, "solver": dict(solver), "schedule": tree_digest(to_payload(schedule)),
            "gains": None if gains is None else tree_digest(to_payload(gains)),
        }
        hashes = {name: inputs[name].sha256 for name in ("model", "synthesize")}
        part, hit = parts.fetch("simulate", inputs["synthesize"].system, material, hashes, RunPart, compute)
    return part, hit


def _print_timing(label: str, res: SimResult, cached: bool = False) -> None:
    """One line on stderr: the integration's wall time (printed, never stored) and its step counts."""
    how = "from the artifact cache" if cached else f"in {res.wall_time:.2f} s wall"
    print(f"simulate {label}: {res.t_reached:g} s simulated {how}, {res.steps} steps, "
          f"{res.nfev} f-evals, {res.njev} Jacobians, {res.nlu} LU decompositions ({res.status})",
          file=sys.stderr, flush=True)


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

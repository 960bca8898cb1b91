"""Benchmark of the gains stage on Section VII against the simulate stage (run: ``python benchmarks/bench_gains.py
[--repeats N] [--quick]``; issue 12: gains ≤ 10 % of simulate).

The default ``collocate run`` config (soft arm, P-satI-D (24) with PD+ (25) in q as baseline, 6 s) is composed
with hydra, model → check → synthesize are written to a temporary folder, and then, side by side and
interleaved, medians of ``--repeats`` (default 5) warm runs, wall and CPU time (``time.process_time``, the
figure to read on a shared machine):

1. the gains stage's compute, ``stages.gains.run`` on those artifacts (rebuilding the model and coordinates
   from them, as ``stages/runner._produce`` times it), and the simulate stage's, ``stages.simulate.run``
   (both closed loops, the default solver), and their ratio;
2. ``select_gains`` itself with the model's one-pass derivatives (``System.potential_derivatives``: ∇U with
   ∇²U; ``System.actuation_derivatives``: A with every ∂a_i/∂q, so J_h and its curvature come from one
   evaluation), with the same closed forms called separately (∇U from a dynamics call, J_h from A, the
   curvature from ``input_stiffness``), and with the nested finite differences they replace; the
   certificate's numbers of each (they agree to the FD error);
3. the CPU time of each step of one gains run (the certificate's steps, γ̄, and the stage's I/O as
   ``collocate run`` does it: reading the upstream artifacts, rebuilding model and coordinates, encoding and
   writing ``gains.h5``) and the model calls per sample of the survey;
4. with ``--baseline DIR`` (another checkout, e.g. ``git archive 4cf9219 | tar -x -C /tmp/base`` then
   ``--baseline /tmp/base``): ``gains.run`` of that code (with its own config) and of this tree, each in its
   own process (``--stage-only``),
   interleaved for ``--rounds`` rounds, medians of wall and CPU: the before/after figures and the ratio
   against the simulate stage.

Before (main 679c2a6, measured in the same session on the same loaded 2-core machine, ``gains.run`` warm on
the same artifacts, medians of 7, three interleaved rounds against this branch): 457–461 ms CPU; this
branch: 166–169 ms (0.36×). The lead's idle-machine figures at 679c2a6: gains 0.52 s, simulate 2.52 s.
Session 5 (``--baseline`` = main 4cf9219, 5 rounds of 5, machine at a load of 13–17): ``gains.run`` 185 → 164
ms CPU (0.89×); wall on that machine is not meaningful. On idle cores the same comparison gave 154 → 153 ms with
a helper thread running γ̄ during the survey and 147 ms without it (0.95×), so the thread was removed.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import resource
import statistics
import subprocess
import sys
import tempfile
import time
import warnings
from collections import Counter
from pathlib import Path
from typing import Any, Callable

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
import bench_soft as BS  # noqa: E402
from bench_pipeline import compose  # noqa: E402

import collocate.control.certificate as CERT  # noqa: E402
import collocate.control.potential_survey as PS  # noqa: E402
from collocate.artifacts.schema import dump_config, encode_artifact, read_artifact  # noqa: E402
from collocate.control.gain_spec import parse_gains, resolve_gains_config  # noqa: E402
from collocate.control.targets import parse_steps  # noqa: E402
from collocate.core.numeric import sample_box  # noqa: E402
from collocate.stages import gains as GAINS  # noqa: E402
from collocate.stages import runner  # noqa: E402
from collocate.stages import simulate as SIM  # noqa: E402
from collocate.stages.views import SynthesisView  # noqa: E402
from collocate.theory.potential import theta_hessians  # noqa: E402

UPSTREAM = ("model", "check", "synthesize")


def _cpu() -> float:
    """CPU seconds of this process and of its ended children (the simulate stage forks its runs:
    ``simulation.workers``), user + system."""
    own, kids = resource.getrusage(resource.RUSAGE_SELF), resource.getrusage(resource.RUSAGE_CHILDREN)
    return own.ru_utime + own.ru_stime + kids.ru_utime + kids.ru_stime


def _timed(fn: Callable[[], Any]) -> tuple[float, float, Any]:
    t, c = time.perf_counter(), _cpu()
    out = fn()
    return time.perf_counter() - t, _cpu() - c, out


def _med(xs: list[float]) -> str:
    return f"{statistics.median(xs) * 1e3:.1f}"


def setup(folder: Path) -> tuple[dict, dict]:
    config = compose("soft_arm", [])
    runner.execute(config, "synthesize", folder, force=True)
    return config, {s: read_artifact(folder / f"{s}.h5") for s in UPSTREAM}


def variants(view: SynthesisView) -> dict[str, tuple]:
    """(system, coordinates) of each way of computing the θ-Hessians."""
    system = view.system
    separate = dataclasses.replace(system, potential_derivatives=None, actuation_derivatives=None)
    fd = dataclasses.replace(separate, potential_hessian=None, input_stiffness=None)
    return {
        "one pass": (system, view),
        "separate calls": (separate, dataclasses.replace(view, y_derivatives_fn=None)),
        "nested FD": (fd, dataclasses.replace(view, y_derivatives_fn=None, y_curvature_fn=None)),
    }


def bench_stages(repeats: int, config: dict, inputs: dict) -> tuple[float, float, float, float]:
    """gains.run and simulate.run (its runs forked as ``simulation.workers: auto`` says), interleaved; returns
    the (wall, CPU) medians (s) of gains, then of simulate."""
    gains = GAINS.run(config, inputs)  # warm: numba's cache, imports
    full = {**inputs, "gains": gains}
    SIM.run(config, full)
    times: dict[str, tuple[list[float], list[float]]] = {"gains": ([], []), "simulate": ([], [])}
    for _ in range(repeats):
        for name, fn in (("gains", lambda: GAINS.run(config, inputs)), ("simulate", lambda: SIM.run(config, full))):
            w, c, _ = _timed(fn)
            times[name][0].append(w)
            times[name][1].append(c)
    BS._table("Section VII stages (warm, in process)", ["stage", "wall ms (median)", "CPU ms (median)"],
              [[k, _med(w), _med(c)] for k, (w, c) in times.items()])
    return tuple(statistics.median(times[k][i]) for k in ("gains", "simulate") for i in (0, 1))


def bench_select_gains(repeats: int, config: dict, view: SynthesisView) -> None:
    """select_gains with the one-pass derivatives, the same called separately, and nested FD."""
    system = view.system
    steps = parse_steps(GAINS.targets_config(config), system.n, system.m)
    gains_cfg, origins = resolve_gains_config(config.get("controller") or {}, GAINS.experiment_gains(config))
    spec = parse_gains(gains_cfg, system.m, origins)
    horizon = float(config["system"]["experiment"]["t_end"])
    cases = variants(view)
    cpu: dict[str, list[float]] = {k: [] for k in cases}
    reports = {}
    for label, (sy, co) in cases.items():  # warm each path once
        reports[label] = CERT.select_gains(sy, co, steps, spec, samples=256, horizon=horizon, progress=False)
    for _ in range(repeats):
        for label, (sy, co) in cases.items():
            _, c, reports[label] = _timed(lambda: CERT.select_gains(sy, co, steps, spec, samples=256, horizon=horizon,
                                                                    progress=False))
            cpu[label].append(c)
    ref = reports["one pass"]
    BS._table("select_gains (256 samples, default refinement), Section VII", [
        "θ-Hessians", "CPU ms (median)", "× one pass", "alpha", "min λ(U_uu)", "γ̄ target 1", "slowest rate 1/s"], [
        [k, _med(cpu[k]), f"{statistics.median(cpu[k]) / statistics.median(cpu['one pass']):.2f}",
         f"{r.alpha:.8g}", f"{r.cond22_min_eig:.6g}", f"{r.gamma_bar[0]:.6g}", f"{np.nanmin(r.integral_rates):.6g}"]
        for k, r in reports.items()])
    print(f"  relative alpha difference to nested FD: {abs(ref.alpha - reports['nested FD'].alpha) / abs(ref.alpha):.1e}")


def bench_steps(config: dict, inputs: dict, view: SynthesisView) -> None:
    """CPU time per step of one gains.run and the model calls per survey sample."""
    spent: Counter[str] = Counter()
    calls: Counter[str] = Counter()
    patched: list[tuple[Any, str, Any]] = []

    def wrap(mod: Any, name: str) -> None:
        fn = getattr(mod, name)

        def timed(*a: Any, **k: Any) -> Any:
            c = time.process_time()
            try:
                return fn(*a, **k)
            finally:
                spent[name] += time.process_time() - c
        patched.append((mod, name, fn))
        setattr(mod, name, timed)

    for name in ("survey_potential", "refine_alpha", "check_damping"):
        wrap(PS, name)
    wrap(CERT, "gamma_bar")
    for name in ("potential_conditions", "linearize", "linearized_stability", "holding_inputs", "integral_rate_report",
                 "build_schedule", "with_residuals"):
        wrap(CERT, name)
    try:
        _, c, _ = _timed(lambda: GAINS.run(config, inputs))
    finally:
        for mod, name, fn in reversed(patched):
            setattr(mod, name, fn)
    rows = [[k, f"{v * 1e3:.1f}"] for k, v in spent.most_common()]
    BS._table(f"one gains.run: {c * 1e3:.1f} ms CPU, by step (nested: potential_conditions holds the "
              "first three, linearized_stability gamma_bar)", ["step", "CPU ms"], rows)
    bench_io(config, inputs)

    system = view.system

    def counting(name: str, fn: Callable[..., Any]) -> Callable[..., Any]:
        def f(*a: Any, **k: Any) -> Any:
            calls[name] += 1
            return fn(*a, **k)
        return f

    counted = dataclasses.replace(system, **{k: counting(k, getattr(system, k)) for k in (
        "dynamics", "potential_derivatives", "potential_hessian", "input_stiffness", "actuation_matrix")})
    coords = dataclasses.replace(view, **{k: counting(k, getattr(view, k)) for k in (
        "y_derivatives_fn", "y_jac_fn", "y_curvature_fn")})
    Q = sample_box(np.asarray(system.domain, float), 256, seed=0, method="lhs")
    theta_hessians(counted, coords, Q)
    print("  model calls per survey sample: " + ", ".join(f"{k} {v / len(Q):.3g}" for k, v in sorted(calls.items())))


def bench_io(config: dict, inputs: dict, repeats: int = 5) -> None:
    """CPU medians of the gains stage's I/O around ``gains.run`` (as ``stages/runner._produce`` and the reads
    before it do them): the upstream artifacts read, model and coordinates rebuilt, the config dumped, gains.h5
    encoded (built in memory, digest, read back) and written."""
    folder = Path(inputs["model"].path).parent
    art = GAINS.run(config, inputs)
    out = folder / "bench_gains.h5"
    steps: dict[str, Callable[[], Any]] = {
        "read model.h5 + check.h5 + synthesize.h5": lambda: [read_artifact(folder / f"{s}.h5") for s in UPSTREAM],
        "SynthesisView.from_artifact (model rebuilt)": lambda: SynthesisView.from_artifact(inputs["synthesize"]),
        "dump_config (gains.run's own)": lambda: dump_config(config),
        "encode gains.h5 (runner)": lambda: encode_artifact(art),
        "encode + write gains.h5": lambda: out.write_bytes(encode_artifact(art)[0]),
    }
    rows = []
    for label, fn in steps.items():
        fn()
        rows.append([label, _med([_timed(fn)[1] for _ in range(repeats)])])
    BS._table("the gains stage's I/O (CPU ms, medians)", ["step", "CPU ms"], rows)


def stage_only(repeats: int) -> None:
    """Print one JSON line: medians of ``gains.run`` wall and CPU (s), warm, on the Sec. VII artifacts (the
    ``--baseline`` comparison runs this in a process per code version)."""
    with tempfile.TemporaryDirectory() as tmp:
        config, inputs = setup(Path(tmp))
        GAINS.run(config, inputs)
        walls, cpus = [], []
        for _ in range(repeats):
            w, c, _ = _timed(lambda: GAINS.run(config, inputs))
            walls.append(w)
            cpus.append(c)
    print(json.dumps({"wall": statistics.median(walls), "cpu": statistics.median(cpus)}))


def overlay(checkout: Path, folder: Path) -> str:
    """A ``collocate`` package in ``folder`` made of symlinks to the checkout's ``pipeline/collocate`` entries and
    its top-level ``conf/`` and ``cli/`` (mapped into the package by ``package-dir``, as the install does), so that
    ``PYTHONPATH=folder`` imports that code with its own config; returns ``folder``."""
    pkg = folder / "collocate"
    pkg.mkdir()
    for entry in (checkout / "pipeline" / "collocate").iterdir():
        (pkg / entry.name).symlink_to(entry)
    for name in ("conf", "cli"):
        if not (pkg / name).exists():
            (pkg / name).symlink_to(checkout / name)
    return str(folder)


def compare(baseline: str, rounds: int, repeats: int, sim_wall: float | None) -> None:
    """``gains.run`` of the ``baseline`` checkout and of this tree, each in its own process, interleaved."""
    with tempfile.TemporaryDirectory() as tmp:
        _compare(overlay(Path(baseline).resolve(), Path(tmp)), rounds, repeats, sim_wall)


def _compare(baseline_path: str, rounds: int, repeats: int, sim_wall: float | None) -> None:
    trees = {"baseline": (baseline_path, []), "this tree": (None, [])}
    got: dict[str, list[dict]] = {k: [] for k in trees}
    for _ in range(rounds):
        for label, (path, extra) in trees.items():
            env = {**os.environ, "COLLOCATE_PROGRESS": "0", **({"PYTHONPATH": path} if path else {})}
            run = subprocess.run([sys.executable, __file__, "--stage-only", "--repeats", str(repeats), *extra],
                                 env=env, capture_output=True, text=True, check=True)
            got[label].append(json.loads(run.stdout.strip().splitlines()[-1]))
    med = {k: {f: statistics.median(r[f] for r in v) for f in ("wall", "cpu")} for k, v in got.items()}
    rows = [[k, f"{m['wall'] * 1e3:.1f}", f"{m['cpu'] * 1e3:.1f}",
             "" if sim_wall is None else f"{m['wall'] / sim_wall:.1%}"] for k, m in med.items()]
    BS._table(f"gains.run before/after ({rounds} interleaved rounds of {repeats}, one process each; medians)",
              ["code", "wall ms", "CPU ms", "wall / simulate wall"], rows)
    print(f"  this tree / baseline: wall {med['this tree']['wall'] / med['baseline']['wall']:.2f}x, "
          f"CPU {med['this tree']['cpu'] / med['baseline']['cpu']:.2f}x")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--quick", action="store_true", help="one repeat")
    ap.add_argument("--baseline", metavar="DIR", help="a checkout of the code to compare with (before/after)")
    ap.add_argument("--rounds", type=int, default=5, help="interleaved rounds of the --baseline comparison")
    ap.add_argument("--stage-only", action="store_true", help=argparse.SUPPRESS)
    args = ap.parse_args()
    repeats = 1 if args.quick else max(args.repeats, 1)
    os.environ["COLLOCATE_PROGRESS"] = "0"
    warnings.simplefilter("ignore")  # the printed q_d lie outside the sampling box (DomainWarning): known, README
    if args.stage_only:
        stage_only(repeats)
        return
    with tempfile.TemporaryDirectory() as tmp:
        config, inputs = setup(Path(tmp))
        view = SynthesisView.from_artifact(inputs["synthesize"])
        gains_wall, gains_cpu, sim_wall, sim_cpu = bench_stages(repeats, config, inputs)
        bench_select_gains(repeats, config, view)
        bench_steps(config, inputs, view)
    if args.baseline:
        compare(args.baseline, 1 if args.quick else max(args.rounds, 1), repeats, sim_wall)
    print(f"\ngains / simulate (wall, medians) = {gains_wall * 1e3:.1f} / {sim_wall * 1e3:.1f} ms = {gains_wall / sim_wall:.1%}")
    print(f"gains / simulate (CPU of the stage and its workers, medians) = {gains_cpu * 1e3:.1f} / {sim_cpu * 1e3:.1f} ms = {gains_cpu / sim_cpu:.1%} "
          "(target ≤ 10 %); before (main 679c2a6, same machine, same session): gains.run 457–461 ms CPU")


if __name__ == "__main__":
    main()

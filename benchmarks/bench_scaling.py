"""Benchmark: how the cost grows with the size of the model (issue 12 item 5).

Four sweeps, each printed as a table with the growth exponent p of time ∝ size^p fitted by least
squares on log-log axes (medians of ``--repeat`` runs per point):

1. **n** — a 4-segment rod (0.4 m, 5 Gauss points per segment, 2 straight tendons) with Legendre order
   k = 0…3 on torsion, both bendings and stretch, per segment: n = 4 · 4 · (k + 1) = 16, 32, 48, 64 (the
   soft factory takes segments, so n grows by segments × modes × order, not by adding modes). Time per
   ``dynamics(q, q̇)`` call (the numba kernel when installed) and per simulated second of an open-loop run
   from rest under constant tensions (BDF, rtol 1e-6, atol 1e-8, FD Jacobian; ``--t-sim`` s simulated).
2. **Gauss points** — one segment, Legendre order 2 on four modes (n = 12), 3…24 Gauss points: per call.
3. **tendons** — the 2-segment, order-1 rod of bench_soft.py (n = 16), 2…16 straight tendons: per call.
4. **symbolic side** — ``pcc`` (Ex. 5, A(q) of eq. (15)) with 2…8 bodies (n = 3 · bodies): model + check +
   synthesize through the runner, in process, each stage timed.

Times are CPU seconds of this process and its finished children (sympy's workers), not wall time: the
machine's two cores are shared, and a descheduled process does not advance its CPU clock (on an idle
core the two agree within a few per cent).

``--quick`` (a smoke run for tests: fewer and smaller points, one repeat, 0.05 s simulated) keeps the
tables and fits but not their accuracy.

Usage: python benchmarks/bench_scaling.py [--quick] [--repeat 3] [--t-sim 0.5]
"""

from __future__ import annotations

import argparse
import resource
import statistics
import tempfile
from pathlib import Path
from typing import Callable, Sequence

import numpy as np

from collocate.models.registry import build_system
from collocate.sim.open_loop import integrate
from collocate.stages import runner, stage_module


def cpu_clock() -> float:
    """CPU seconds (user + system) of this process and of its children that have been waited for."""
    own = resource.getrusage(resource.RUSAGE_SELF)
    children = resource.getrusage(resource.RUSAGE_CHILDREN)
    return own.ru_utime + own.ru_stime + children.ru_utime + children.ru_stime


def growth_exponent(sizes: Sequence[float], times: Sequence[float]) -> float:
    """p of t ≈ c · sizeᵖ: the slope of the least-squares line through (log size, log t)."""
    return float(np.polyfit(np.log(np.asarray(sizes, float)), np.log(np.asarray(times, float)), 1)[0])


def table(title: str, header: list[str], rows: list[list[str]], fits: list[str]) -> None:
    widths = [max(len(h), *(len(r[i]) for r in rows)) for i, h in enumerate(header)]
    print(f"\n{title}")
    print("  ".join(h.rjust(w) for h, w in zip(header, widths)))
    for r in rows:
        print("  ".join(c.rjust(w) for c, w in zip(r, widths)))
    for fit in fits:
        print(f"  fitted growth: {fit}")


def rod(order: int, gauss: int, segments: int, tendons: int) -> dict:
    """A uniform rod config (the material of bench_soft.py), tendons straight, spread over the section."""
    return {
        "factory": "gvs",
        "name": f"rod_s{segments}_p{order}_g{gauss}_t{tendons}",
        "material": {"density": 680.0, "young": 8.88e5, "poisson": 0.5, "viscosity": 1.0e4},
        "segments": [{"length": 0.4 / segments, "radius": 0.015, "gauss_points": gauss} for _ in range(segments)],
        "gravity": [0.0, 0.0, -9.81],
        "strain": [{"kind": "legendre", "orders": {m: order for m in ("torsion", "bend_y", "bend_z", "stretch")}}],
        "actuators": [
            {"name": f"t{i + 1}", "routing": {"kind": "straight", "distance": 0.01, "angle_deg": 360.0 * i / tendons}}
            for i in range(tendons)
        ],
    }


def per_call(system, repeat: int, inner: int) -> float:
    """Median seconds of one ``dynamics(q, q̇)`` at a fixed bent, moving state."""
    q, qd = np.full(system.n, 0.1), np.full(system.n, 0.2)
    system.dynamics(q, qd)  # compile / load the kernel outside the timing
    runs = []
    for _ in range(repeat):
        t0 = cpu_clock()
        for _ in range(inner):
            system.dynamics(q, qd)
        runs.append((cpu_clock() - t0) / inner)
    return statistics.median(runs)


def per_simulated_second(system, t_sim: float, repeat: int) -> float:
    """Median wall seconds per simulated second of the open-loop run from rest (tensions 1 N, 0.5 N, ...)."""
    u = np.array([1.0 / (1 + i) for i in range(system.m)])
    runs = []
    for _ in range(repeat):
        t0 = cpu_clock()
        integrate(system, lambda t, q, qd: u, np.zeros(system.n), np.zeros(system.n), (0.0, t_sim),
                  method="BDF", rtol=1e-6, atol=1e-8)
        runs.append(cpu_clock() - t0)
    return statistics.median(runs) / t_sim


def bench_n(orders: Sequence[int], t_sim: float, repeat: int, inner: int) -> None:
    rows, ns, calls, sims = [], [], [], []
    for order in orders:
        s = build_system(rod(order, 5, 4, 2))
        call, sim = per_call(s, repeat, inner), per_simulated_second(s, t_sim, repeat)
        ns.append(s.n), calls.append(call), sims.append(sim)
        rows.append([str(s.n), str(order), f"{call * 1e6:.0f}", f"{sim:.2f}"])
    table(f"n: 4-segment rod, Legendre order k on 4 modes, 5 Gauss points/segment, 2 tendons ({t_sim:g} s simulated)",
          ["n", "k", "µs / dynamics", "CPU s / simulated s"], rows,
          [f"per call ∝ n^{growth_exponent(ns, calls):.2f}", f"per simulated second ∝ n^{growth_exponent(ns, sims):.2f}"])


def bench_gauss(points: Sequence[int], repeat: int, inner: int) -> None:
    rows, times = [], []
    for g in points:
        s = build_system(rod(2, g, 1, 2))
        times.append(per_call(s, repeat, inner))
        rows.append([str(g), str(s.n), f"{times[-1] * 1e6:.0f}"])
    table("Gauss points: one segment, Legendre order 2 on 4 modes, 2 tendons", ["Gauss pts", "n", "µs / dynamics"],
          rows, [f"per call ∝ (Gauss points)^{growth_exponent(points, times):.2f}"])


def bench_tendons(counts: Sequence[int], repeat: int, inner: int) -> None:
    rows, times = [], []
    for m in counts:
        s = build_system(rod(1, 5, 2, m))
        times.append(per_call(s, repeat, inner))
        rows.append([str(m), str(s.n), f"{times[-1] * 1e6:.0f}"])
    table("tendons: 2-segment rod, Legendre order 1 on 4 modes, 5 Gauss points/segment", ["tendons", "n", "µs / dynamics"],
          rows, [f"per call ∝ tendons^{growth_exponent(counts, times):.2f}"])


def _compose(overrides: list[str]) -> dict:
    from hydra import compose, initialize_config_module
    from omegaconf import OmegaConf

    with initialize_config_module("collocate.conf", version_base="1.3"):
        cfg = compose("config", overrides=overrides)
    return OmegaConf.to_container(cfg, resolve=True)  # type: ignore[return-value]


def _timed_stages(config: dict, repeat: int) -> dict[str, float]:
    """Median seconds of each of model, check, synthesize (runner, in process, recomputed each time)."""
    per_stage: dict[str, list[float]] = {}
    for _ in range(repeat):
        with tempfile.TemporaryDirectory(prefix="bench-scaling-") as tmp:
            originals: dict[str, Callable] = {}
            for name in ("model", "check", "synthesize"):
                module = stage_module(name)
                originals[name] = module.run

                def timed(cfg, inputs, _name=name, _run=module.run):
                    t0 = cpu_clock()
                    try:
                        return _run(cfg, inputs)
                    finally:
                        per_stage.setdefault(_name, []).append(cpu_clock() - t0)

                module.run = timed
            try:
                runner.execute(config, "synthesize", Path(tmp), force=True)
            finally:
                for name, fn in originals.items():
                    stage_module(name).run = fn
    return {name: statistics.median(v) for name, v in per_stage.items()}


def bench_symbolic(bodies: Sequence[int], repeat: int) -> None:
    rows, ns, totals = [], [], []
    _timed_stages(_compose(["system=pcc", f"system.bodies={bodies[0]}"]), 1)  # warm-up: imports, first workers
    for b in bodies:
        t = _timed_stages(_compose(["system=pcc", f"system.bodies={b}"]), repeat)
        total = sum(t.values())
        ns.append(3 * b), totals.append(total)
        rows.append([str(b), str(3 * b), *(f"{t[s]:.2f}" for s in ("model", "check", "synthesize")), f"{total:.2f}"])
    fits = [f"model + check + synthesize ∝ n^{growth_exponent(ns, totals):.2f}"]
    table("symbolic side: pcc (Ex. 5), model + check + synthesize in process (CPU s)",
          ["bodies", "n", "model", "check", "synthesize", "total"], rows, fits)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="smoke run: few small points, one repeat")
    parser.add_argument("--repeat", type=int, default=3)
    parser.add_argument("--t-sim", type=float, default=0.5, help="simulated seconds per open-loop run")
    args = parser.parse_args()
    if args.quick:
        repeat, inner, t_sim = 1, 20, 0.05
        bench_n([0, 1], t_sim, repeat, inner)
        bench_gauss([3, 6], repeat, inner)
        bench_tendons([2, 4], repeat, inner)
        bench_symbolic([2, 3], repeat)
        return
    repeat, inner = args.repeat, 200
    bench_n([0, 1, 2, 3], args.t_sim, repeat, inner)
    bench_gauss([3, 6, 12, 24], repeat, inner)
    bench_tendons([2, 4, 8, 16], repeat, inner)
    bench_symbolic([2, 3, 4, 6, 8], repeat)


if __name__ == "__main__":
    main()

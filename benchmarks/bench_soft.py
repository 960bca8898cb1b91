"""Benchmarks of the GVS soft-rod engine (run: ``python benchmarks/bench_soft.py [--quick]``).

1. One evaluation of ``dynamics(q, q̇)`` (M, bias, A, y) of the Section VII robot (soft_arm: n = 15, m = 8):
   median over repeats; targets ≤ 1 ms, stretch 0.2 ms.
2. Cost growth with n (Legendre order on four modes) and with Gauss points per element.
3. A 3-s open-loop simulation from rest under constant tensions of a two-segment rod with 16 strain
   coordinates (Legendre order 1 on torsion, both bendings and stretch, per segment) and two straight
   tendons, with an implicit solver; targets ≤ 3 s wall, stretch 0.7 s. Prints the solver statistics and
   the top of a cProfile of one run (what dominates).
"""

from __future__ import annotations

import argparse
import cProfile
import io
import pstats
import statistics
import time
from pathlib import Path

import numpy as np
import yaml

from collocate.sim.open_loop import integrate
from collocate.soft import kernel
from collocate.models.registry import build_system

CONF = Path(__file__).resolve().parents[1] / "conf"


def _median_eval(system, q, qd, repeats: int, inner: int) -> float:
    system.dynamics(q, qd)  # warm-up (and JIT, if any)
    runs = []
    for _ in range(repeats):
        t = time.perf_counter()
        for _ in range(inner):
            system.dynamics(q, qd)
        runs.append((time.perf_counter() - t) / inner)
    return statistics.median(runs)


def _table(title: str, header: list[str], rows: list[list[str]]) -> None:
    widths = [max(len(h), *(len(r[i]) for r in rows)) for i, h in enumerate(header)]
    print(f"\n{title}")
    print("  ".join(h.rjust(w) for h, w in zip(header, widths)))
    for r in rows:
        print("  ".join(c.rjust(w) for c, w in zip(r, widths)))


def _rod_cfg(order: int, gauss: int, segments: int = 1, tendons: int = 2, backend: str = "auto") -> dict:
    return {
        "backend": backend,
        "factory": "gvs",
        "name": f"rod_p{order}_g{gauss}",
        "material": {"density": 680.0, "young": 8.88e5, "poisson": 0.5, "viscosity": 1.0e4},
        "segments": [{"length": 0.4 / segments, "radius": 0.015, "gauss_points": gauss} for _ in range(segments)],
        "gravity": [0.0, 0.0, -9.81],
        "strain": [{"kind": "legendre", "orders": {"torsion": order, "bend_y": order, "bend_z": order, "stretch": order}}],
        "actuators": [
            {"name": f"t{i + 1}", "routing": {"kind": "straight", "distance": 0.01, "angle_deg": 90.0 * i}}
            for i in range(tendons)
        ],
    }


def bench_dynamics(repeats: int, inner: int, backend: str) -> None:
    cfg = yaml.safe_load((CONF / "system" / "soft_arm.yaml").read_text())
    arm = build_system({**cfg, "backend": backend})
    rng = np.random.default_rng(0)
    q = rng.uniform(arm.domain[:, 0], arm.domain[:, 1]) * 0.3
    qd = rng.normal(size=arm.n)
    rod = arm.extras["rod"]()
    t_dyn = _median_eval(arm, q, qd, repeats, inner)
    parts = []
    for label, fn in [
        ("kinematics(q, q̇)", lambda: rod.kinematics(q, qd)),
        ("kinematics(q)", lambda: rod.kinematics(q)),
        ("actuation (A, y)", lambda: rod.actuation(q)),
    ]:
        fn()
        runs = []
        for _ in range(repeats):
            t = time.perf_counter()
            for _ in range(inner):
                fn()
            runs.append((time.perf_counter() - t) / inner)
        parts.append([label, f"{statistics.median(runs) * 1e6:.0f}"])
    _table(
        f"[{rod.backend}] soft_arm (n = {arm.n}, m = {arm.m}, {rod.X_gauss.size} Gauss points, {rod.h.size} Magnus steps)",
        ["call", "µs (median)"],
        [["dynamics(q, q̇)", f"{t_dyn * 1e6:.0f}"], *parts],
    )
    print(f"target ≤ 1000 µs: {'met' if t_dyn <= 1e-3 else 'MISSED'}; stretch ≤ 200 µs: {'met' if t_dyn <= 2e-4 else 'missed'}")

    rows = []
    for order in (0, 1, 2, 3, 5):
        s = build_system(_rod_cfg(order, 6, backend=backend))
        rows.append([str(s.n), "6", f"{_median_eval(s, np.full(s.n, 0.1), np.full(s.n, 0.2), repeats, inner) * 1e6:.0f}"])
    for gauss in (3, 6, 12, 24):
        s = build_system(_rod_cfg(2, gauss, backend=backend))
        rows.append([str(s.n), str(gauss), f"{_median_eval(s, np.full(s.n, 0.1), np.full(s.n, 0.2), repeats, inner) * 1e6:.0f}"])
    _table(f"[{rod.backend}] cost growth (uniform rod, Legendre on 4 modes, 2 tendons)", ["n", "Gauss pts", "µs / dynamics"], rows)


def bench_simulation(methods: list[str], rtol: float, atol: float, backend: str, repeats: int) -> None:
    s = build_system(_rod_cfg(1, 5, segments=2, backend=backend))
    s.dynamics(np.zeros(s.n), np.zeros(s.n))  # compile/load the kernel outside the timing
    assert s.n == 16
    u = np.array([1.0, 0.5])
    rows, last = [], None
    for method in methods:
        runs = [
            integrate(s, lambda t, q, qd: u, np.zeros(s.n), np.zeros(s.n), (0.0, 3.0), method=method, rtol=rtol, atol=atol)
            for _ in range(repeats)
        ]
        tr = runs[0]
        wall = statistics.median(r.wall_time for r in runs)
        rows.append(
            [method, tr.status, f"{wall:.2f}", str(tr.steps), str(tr.nfev), str(tr.njev), str(tr.nlu), str(tr.jac_fev)]
        )
        last = tr if last is None else last
    _table(
        f"[{s.extras['rod']().backend}] 3-s open-loop simulation from rest, two-segment rod n = {s.n}, "
        f"2 straight tendons (u = {u.tolist()} N), rtol {rtol:g}, atol {atol:g}",
        ["solver", "status", f"wall s (median of {repeats})", "steps", "nfev", "njev", "nlu", "jac dyn evals"],
        rows,
    )
    best = min(float(r[2]) for r in rows)
    print(f"target ≤ 3 s: {'met' if best <= 3 else 'MISSED'}; stretch ≤ 0.7 s: {'met' if best <= 0.7 else 'missed'}")
    print(f"tip at t = 3 s: {np.round(s.tip_pose(last.q[-1])[:3, 3], 5).tolist()} m")
    prof = cProfile.Profile()
    prof.enable()
    integrate(s, lambda t, q, qd: u, np.zeros(s.n), np.zeros(s.n), (0.0, 3.0), method=methods[0], rtol=rtol, atol=atol)
    prof.disable()
    out = io.StringIO()
    pstats.Stats(prof, stream=out).sort_stats("tottime").print_stats(8)
    print(f"\nprofile of the {methods[0]} run (top 8 by own time):")
    print("\n".join(line for line in out.getvalue().splitlines() if line.strip()))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="fewer repeats")
    args = ap.parse_args()
    repeats, inner = (3, 50) if args.quick else (7, 200)
    backends = ["numba", "numpy"] if kernel.available() else ["numpy"]
    for backend in backends:
        bench_dynamics(repeats, inner, backend)
    for backend in backends:
        bench_simulation(["BDF", "Radau"], rtol=1e-6, atol=1e-8, backend=backend, repeats=1 if args.quick else 3)


if __name__ == "__main__":
    main()

"""Benchmark of the Section VII closed loop (run: ``python benchmarks/bench_closed_loop.py [--quick]``).

The soft arm of conf/system/soft_arm.yaml (n = 15, m = 8 tendons), coordinates from check_system +
synthesize (the model's own y: actuator lengths), three q_d targets of eq. (26) 2 s apart, gains
k_P = 2.5e3 N/m, k_D = 10 N s/m, k_I = 2e3 N/(m s), γ = 1; P-satI-D (24) in y and PD+ (25) in q, 6 s from
the straight configuration at rest. Targets: ≤ 30 s wall per controller, stretch ≤ 6 s.

Prints, per controller and solver setting (BDF and Radau with the hand FD Jacobian at rtol 1e-6, BDF at
rtol 1e-4): median wall time over repeats, steps, nfev, njev, nlu, FD-Jacobian evaluations; hand FD vs scipy's
num_jac over the first 0.2 s (scipy's does not finish the 6-s run in 150 s); the steady-state tip error per window next to the paper's figures (5.8e-5 m for the P-satI-D,
1.2e-2 m for the PD+ in q); the P-satI-D holding the first target for 30 s (its slow integral mode); and the
top of a cProfile of one run.

``--breakdown`` prints where one controller's run goes (CPU µs per right-hand side: dynamics kernel, controller,
solve with M, the rest; per analytic Jacobian: its parts; the counts of a run; the post-processing by function).
``--against REV`` times issue 12's per-controller figure of this tree and of git revision REV (``git archive``) in
alternating worker processes, and prints before -> now with the ratios (``--rounds`` pairs, ``--repeats`` runs each).

Why the hand forward differences (``jacobian: fd``, :class:`collocate.sim.closed_loop.ClosedLoop`; the
default is now ``analytic``, its structured refinement, measured against ``fd`` in ``bench_jacobian.py``) rather
than scipy's ``num_jac`` (``jacobian: scipy``,
≈ N evaluations plus retries when it refines steps): both scipy solvers reuse a Jacobian across steps and
recompute it only when Newton's iteration converges slowly, so ``njev`` ≪ ``steps``. Measured on the
Section VII soft arm (N = 38): over the first 0.2 s the hand FD needs 14 Jacobians (546 evaluations) and
374 steps, scipy's num_jac 116 Jacobians and 665 steps (4× the wall time), and with num_jac the 6-s run did
not finish in 150 s (Newton failures make it recompute ever more often), against 1.5 s with the hand FD
(70 Jacobians, 2476 steps). The hand FD's Jacobian evaluations are ~30 % of all dynamics calls there.
"""

from __future__ import annotations

import argparse
import cProfile
import io
import json
import os
import pstats
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any, Callable

import numpy as np
from omegaconf import OmegaConf

from collocate.control.laws import controllers
from collocate.theory.coordinates import synthesize
from collocate.control.certificate import select_gains
from collocate.control.gain_spec import parse_gains
from collocate.control.targets import StepSpec
from collocate.theory.integrability import check_system
from collocate.sim.metrics import compute_metrics  # noqa: E402
from collocate.sim.simulation import simulate
from collocate.models.registry import build_system

CONF = Path(__file__).resolve().parents[1] / "conf"

#: Eq. (26) of the paper: the three desired configurations, as shipped in the soft arm's experiment.
Q_D = tuple(tuple(float(v) for v in step["q_d"]) for step in OmegaConf.load(CONF / "system/soft_arm.yaml").experiment.targets)
GAINS = {"k_p": 2.5e3, "k_d": 10.0, "k_i": 2.0e3, "gamma": 1.0}
PAPER_TIP_ERROR = {"p_sati_d": 5.8e-5, "pd_plus_q": 1.2e-2}
T_END = 6.0


def setup() -> tuple:
    system = build_system(OmegaConf.to_container(OmegaConf.load(CONF / "system" / "soft_arm.yaml"), resolve=True))
    syn = synthesize(system, check_system(system))
    steps = [StepSpec(t=2.0 * i, kind="q_d", value=np.array(q)) for i, q in enumerate(Q_D)]
    report = select_gains(system, syn.coords, steps, parse_gains(GAINS, system.m), samples=16, refine=0)
    return system, syn, report


def run(system, syn, report, name: str, solver: dict, mode: str = "model"):
    ctrl = controllers()[name]({}, system, report.schedule, report.gains)
    return simulate(system, ctrl, report.schedule, mode, syn.coords.y, system.reference, np.zeros(system.n), T_END, solver,
                    progress=False)


#: The default solver of ``collocate run`` (conf/config.yaml): CVODE, rtol 1e-6, atol 1e-8, analytic Jacobian.
DEFAULT_SOLVER = {"method": "CVODE", "rtol": 1e-6, "atol": 1e-8, "jacobian": "analytic"}
#: Issue 12's figure before this work (lead, idle machine, main 679c2a6): the simulate stage's 2.52 s for the two
#: closed loops, ≈ 1.25 s per controller with its outputs, metrics and backbone frames; the target is 0.1 × 6 s.
BEFORE_PER_CONTROLLER = 1.25
TARGET_RATIO = 0.1


def stage_run(system, syn, report, name: str) -> tuple[float, float, float, float]:
    """One run as the simulate stage makes it (simulate, metrics, backbone frames): (wall s, CPU s, integration
    wall s, outputs wall s)."""
    from collocate.stages.simulate import backbone_frames

    w0, c0 = time.perf_counter(), time.process_time()
    r = run(system, syn, report, name, DEFAULT_SOLVER)
    compute_metrics(r, report.schedule, system)
    backbone_frames(system, r.q)
    return time.perf_counter() - w0, time.process_time() - c0, r.wall_time, r.postprocess_time


def per_controller(system, syn, report, repeats: int) -> None:
    """Issue 12's closed-loop target: each controller's run (as the simulate stage makes it) against 0.1 × 6 s,
    interleaved repeats (the machine may be shared), medians; then both runs one after the other and in two
    forked workers (``simulation.workers``), as the stage runs them."""
    from collocate.core.parallel import run_tasks, usable_cores
    from collocate.sim.simulation import prepare

    names = ("p_sati_d", "pd_plus_q")
    for name in names:  # warm-up: kernels loaded, scikit-sundae imported
        stage_run(system, syn, report, name)
    samples: dict[str, list] = {name: [] for name in names}
    for _ in range(repeats):
        for name in names:
            samples[name].append(stage_run(system, syn, report, name))
    print(f"\nSec. VII closed loop per controller, default solver, as the simulate stage runs it (median of {repeats}, "
          f"interleaved): before {BEFORE_PER_CONTROLLER:.2f} s (issue 12, main 679c2a6), target "
          f"{TARGET_RATIO * T_END:.2f} s = {TARGET_RATIO:g} x {T_END:g} s simulated")
    for name in names:
        wall, cpu, integ, post = (statistics.median(x[i] for x in samples[name]) for i in range(4))
        print(f"  {name:10s} wall {wall:.3f} s (integration {integ:.3f}, outputs {post:.3f}), CPU {cpu:.3f} s; "
              f"wall/simulated {wall / T_END:.3f} (target {TARGET_RATIO:g}); before/now {BEFORE_PER_CONTROLLER / wall:.2f}x")
    prepare(system, DEFAULT_SOLVER, system.reference, np.zeros(system.n))
    tasks = [lambda name=name: stage_run(system, syn, report, name) for name in names]
    both: dict[int, list[float]] = {1: [], 2: []}
    for _ in range(repeats):
        for workers in (1, 2):
            t0 = time.perf_counter()
            run_tasks(tasks, workers)
            both[workers].append(time.perf_counter() - t0)
    one, two = statistics.median(both[1]), statistics.median(both[2])
    print(f"  both runs: {one:.3f} s one after the other, {two:.3f} s in 2 forked workers ({one / two:.2f}x; "
          f"{usable_cores()} usable cores, shared with whatever else runs); per controller {two / 2:.3f} s "
          f"= {two / 2 / T_END:.3f} x simulated")


def _per_call_us(f: Callable[[], Any], k: int = 300) -> float:
    """CPU µs of one call of f (best of 5 × k: the machine may be shared; CPU time, not wall)."""
    f()
    best = np.inf
    for _ in range(5):
        c0 = time.process_time()
        for _ in range(k):
            f()
        best = min(best, (time.process_time() - c0) / k)
    return best * 1e6


def breakdown(system, syn, report) -> None:
    """Where one controller's run goes (issue 12, closed-loop item): the right-hand side per call (dynamics kernel,
    controller, linear solve, the rest: Python glue, copies, checks), the Jacobian per call (its model and law parts),
    the counts of one run, and the post-processing split by function (cProfile of one run as the stage makes it:
    its absolute figures carry the profiler's overhead, the shares are what to read)."""
    from collocate.sim.closed_loop import ClosedLoop, PositionDerivatives, ThetaA

    for name in ("p_sati_d", "pd_plus_q"):
        r = run(system, syn, report, name, DEFAULT_SOLVER)
        ctrl = controllers()[name]({}, system, report.schedule, report.gains)
        loop = ClosedLoop(system.dynamics, ctrl, system.n, system.m, ThetaA(system.m, "dynamics"),
                          system.bias_velocity_jacobian, PositionDerivatives.of(system))
        i = r.t.size // 2 + 50  # a state of the second window, away from the steps
        x = np.concatenate([r.q[i], r.qdot[i], r.z[i]])
        t, n = float(r.t[i]), system.n
        q, qd, z = x[:n], x[n:2 * n], x[loop.i_z:loop.i_o]
        ev = loop.evaluate(t, x, T_END)
        qdd = ev.xdot[n:2 * n]
        rhs, dyn = _per_call_us(lambda: loop.rhs(t, x, T_END)), _per_call_us(lambda: system.dynamics(q, qd))
        law = _per_call_us(lambda: ctrl(ev.meas, z), 3000)
        solve = _per_call_us(lambda: np.linalg.solve(ev.M, qdd), 3000)
        jac = _per_call_us(lambda: loop.jacobian_analytic(t, x, T_END), 50)
        parts = {"dbias/dqdot": _per_call_us(lambda: system.bias_velocity_jacobian(q, qd), 50),
                 "d(M qdd + bias)/dq": _per_call_us(lambda: system.inverse_dynamics_jacobian(q, qd, qdd), 50),
                 "dA/dq": _per_call_us(lambda: system.actuation_jacobian(q), 50),
                 "law derivatives": _per_call_us(lambda: ctrl.derivatives(ev.meas, z), 300)}
        print(f"\n{name}: one right-hand side {rhs:.1f} µs CPU = dynamics {dyn:.1f} + controller {law:.1f} + solve with M "
              f"{solve:.1f} + the rest {rhs - dyn - law - solve:.1f} (glue, copies, checks); one analytic Jacobian "
              f"{jac:.0f} µs = " + " + ".join(f"{k} {v:.0f}" for k, v in parts.items())
              + f" + one right-hand side + the rest {jac - sum(parts.values()) - rhs:.0f}")
        print(f"  one run: {r.nfev} right-hand sides ({r.nfev * rhs * 1e-6:.3f} s at that rate), {r.njev} Jacobians "
              f"({r.njev * jac * 1e-6:.3f} s), {r.dynamics_calls} dynamics calls; integration {r.wall_time:.3f} s wall, "
              f"outputs {r.postprocess_time:.3f} s wall")
        prof = cProfile.Profile()
        prof.enable()
        stage_run(system, syn, report, name)
        prof.disable()
        stats = pstats.Stats(prof).stats  # type: ignore[attr-defined]
        total = sum(v[2] for v in stats.values())
        keep = ("closed_loop.py:rhs", "closed_loop.py:jacobian_analytic", "simulation.py:_result",
                "simulation.py:_resample", "simulation.py:_saturation", "simulation.py:_energies",
                "simulation.py:_lyapunov", "simulation.py:_tips_and_potentials", "rod.py:tip_pose", "rod.py:potential",
                "rod.py:tips_and_potentials", "metrics.py:compute_metrics", "simulate.py:backbone_frames")
        cum: dict[str, float] = {}
        for (path, _, fn), v in stats.items():
            key = f"{Path(path).name}:{fn}"
            if key in keep:
                cum[key] = cum.get(key, 0.0) + v[3]
        print("  cProfile of one stage run (cumulative s, " + f"{total:.3f} s in all): "
              + ", ".join(f"{k.split(':')[1]} {cum[k]:.3f}" for k in keep if k in cum))


def _worker(repeats: int) -> None:
    """--worker: the per-controller samples of this tree as JSON (for --against, run in a subprocess)."""
    system, syn, report = setup()
    names = ("p_sati_d", "pd_plus_q")
    for name in names:
        stage_run(system, syn, report, name)
    out: dict[str, list] = {name: [] for name in names}
    for _ in range(repeats):
        for name in names:
            out[name].append(stage_run(system, syn, report, name))
    print("JSON " + json.dumps(out))


def against(rev: str, rounds: int, repeats: int) -> None:
    """Issue 12's per-controller figure of this tree and of git revision ``rev`` side by side: ``rounds`` pairs of
    worker processes (this tree, then ``rev`` exported by ``git archive``; the order alternates), each timing
    ``repeats`` interleaved runs per controller after a warm-up; medians over all samples, wall and CPU."""
    root = Path(__file__).resolve().parents[1]
    with tempfile.TemporaryDirectory(prefix="bench-against-") as tmp:
        archive = subprocess.run(["git", "-C", str(root), "archive", rev], check=True, capture_output=True).stdout
        subprocess.run(["tar", "-x", "-C", tmp], input=archive, check=True)
        trees = {"now": None, rev: str(Path(tmp) / "pipeline")}
        samples: dict[str, dict[str, list]] = {k: {} for k in trees}
        for i in range(rounds):
            for label in (list(trees) if i % 2 == 0 else list(trees)[::-1]):
                env = dict(os.environ, COLLOCATE_PROGRESS="0")
                if trees[label] is not None:  # the old tree first on the path: before the editable install's finder
                    env["PYTHONPATH"] = trees[label] + os.pathsep + env.get("PYTHONPATH", "")
                res = subprocess.run([sys.executable, __file__, "--worker", "--repeats", str(repeats)], env=env,
                                     check=True, capture_output=True, text=True)
                line = next(ln for ln in res.stdout.splitlines() if ln.startswith("JSON "))
                for name, xs in json.loads(line[5:]).items():
                    samples[label].setdefault(name, []).extend(xs)
    print(f"\nper controller, this tree against {rev} ({rounds} alternating pairs of processes x {repeats} runs each; "
          f"medians; target {TARGET_RATIO * T_END:.2f} s)")
    for name in samples["now"]:
        med = {k: [statistics.median(x[j] for x in samples[k][name]) for j in range(4)] for k in trees}
        (w1, c1, i1, p1), (w0, c0, i0, p0) = med["now"], med[rev]
        print(f"  {name:10s} wall {w0:.3f} -> {w1:.3f} s ({w1 / w0:.2f}x; integration {i0:.3f} -> {i1:.3f}, outputs "
              f"{p0:.3f} -> {p1:.3f}), CPU {c0:.3f} -> {c1:.3f} s ({c1 / c0:.2f}x); now {w1 / T_END:.3f} x simulated "
              f"(target {TARGET_RATIO:g})")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="one repeat, default settings only")
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--per-controller-only", action="store_true",
                    help="only issue 12's per-controller timing of the default solver (5 repeats at least)")
    ap.add_argument("--breakdown", action="store_true",
                    help="where one controller's run goes: right-hand side, Jacobian and post-processing parts")
    ap.add_argument("--against", metavar="REV",
                    help="also time git revision REV (git archive) side by side: before/after per controller")
    ap.add_argument("--rounds", type=int, default=3, help="with --against: pairs of worker processes")
    ap.add_argument("--worker", action="store_true", help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.worker:
        _worker(args.repeats)
        return
    repeats = 1 if args.quick else args.repeats
    system, syn, report = setup()
    if args.breakdown:
        breakdown(system, syn, report)
    if args.against:
        against(args.against, args.rounds, max(2, args.repeats))
    if args.breakdown or args.against:
        return
    per_controller(system, syn, report, max(5, args.repeats))
    if args.per_controller_only:
        return
    print(f"soft_arm: n = {system.n}, m = {system.m}, coordinates from {syn.method!r}; gains {GAINS}")
    for i, tg in enumerate(report.schedule.targets):
        print(f"  target {i} at t = {tg.t_start:.1f} s: equilibrium residual of the requested q_d "
              f"{tg.equilibrium_residual:.3g}, |q_eq - q_req| = {np.linalg.norm(tg.q_d - tg.q_requested):.3g}, "
              f"tip(q_eq) - tip(q_req) = {np.linalg.norm(system.tip_pose(tg.q_d)[:3, 3] - system.tip_pose(tg.q_requested)[:3, 3]):.3g} m")
    settings = [("BDF fd rtol1e-6", {"method": "BDF", "rtol": 1e-6, "atol": 1e-8, "jacobian": "fd"})]
    if not args.quick:
        settings += [
            ("Radau fd rtol1e-6", {"method": "Radau", "rtol": 1e-6, "atol": 1e-8, "jacobian": "fd"}),
            ("BDF fd rtol1e-4", {"method": "BDF", "rtol": 1e-4, "atol": 1e-7, "jacobian": "fd"}),
        ]
    header = ["controller", "solver", "status", f"wall s (med of {repeats})", "steps", "nfev", "njev", "nlu",
              "jac fev", "dyn calls"]
    rows, results = [], {}
    for name in ("p_sati_d", "pd_plus_q"):
        for label, solver in settings:
            runs = [run(system, syn, report, name, solver) for _ in range(repeats)]
            r = runs[0]
            results[(name, label)] = r
            rows.append([name, label, r.status, f"{statistics.median(x.wall_time for x in runs):.2f}", str(r.steps),
                         str(r.nfev), str(r.njev), str(r.nlu), str(r.jac_fev), str(r.dynamics_calls)])
    widths = [max(len(h), *(len(row[i]) for row in rows)) for i, h in enumerate(header)]
    print("\n6-s closed loop, Section VII")
    print("  ".join(h.rjust(w) for h, w in zip(header, widths)))
    for row in rows:
        print("  ".join(c.rjust(w) for c, w in zip(row, widths)))

    print("\nsteady-state tip error (mean over the last 10 % of each window), m")
    for name in ("p_sati_d", "pd_plus_q"):
        r = results[(name, settings[0][0])]
        met = compute_metrics(r, report.schedule, system)
        w = [met[f"window_{i}"] for i in range(len(report.schedule.targets))]
        def fmt(key: str) -> str:
            return "[" + ", ".join("n/a" if x[key] is None else f"{x[key]:.3g}" for x in w) + "]"

        print(f"  {name:10s} vs equilibrium q_d: {fmt('tip_error_ss')} mean {met['summary']['tip_error_ss_mean']:.3g};"
              f"  vs requested q_d: {fmt('tip_error_ss_requested')} mean "
              f"{met['summary']['tip_error_ss_requested_mean']:.3g};  theta error {fmt('theta_error_ss')} m;"
              f"  paper {PAPER_TIP_ERROR[name]:.2g}")

    # scipy's own FD Jacobian (jac=None): fine at first, then Newton keeps failing and it recomputes the Jacobian
    # ever more often (measured: > 150 s for the 6-s run, not finished); compare the first 0.2 s only.
    print("\nJacobian by hand FD (exact q̇ block) vs scipy's num_jac, P-satI-D, first 0.2 s:")
    for jac in ("fd", "scipy"):
        ctrl = controllers()["p_sati_d"]({}, system, report.schedule, report.gains)
        r = simulate(system, ctrl, report.schedule, "model", syn.coords.y, system.reference, np.zeros(system.n), 0.2,
                     {**settings[0][1], "jacobian": jac}, progress=False)
        print(f"  {jac:6s} wall {r.wall_time:.2f} s, steps {r.steps}, nfev {r.nfev}, njev {r.njev}, nlu {r.nlu}, "
              f"FD-Jacobian evaluations {r.jac_fev}")

    # Why the P-satI-D has not settled within 2 s: hold the first target for 30 s (z0 = 0 as in the paper,
    # and z0 = the holding input), and the slowest eigenvalue of (24) linearized there.
    from collocate.control.contract import Schedule

    tg0 = report.schedule.targets[0]
    sched = Schedule((tg0,))
    tip_d = system.tip_pose(tg0.q_d)[:3, 3]
    print("\nP-satI-D holding target 1 for 30 s: ‖θ_a − θ_ad‖ (m) / tip error (m) at t = 1, 2, 5, 10, 30 s;"
          f" spectral abscissa of the linearized (24) there: {report.sati_abscissa[0]:.3g} 1/s")
    for cfg in ({}, {"z0": "feedforward"}):
        ctrl = controllers()["p_sati_d"](cfg, system, sched, report.gains)
        r = simulate(system, ctrl, sched, "model", syn.coords.y, system.reference, np.zeros(system.n), 30.0,
                     {**settings[0][1], "output_dt": 0.05}, progress=False)
        e = np.linalg.norm(r.theta_a - r.theta_a_target, axis=1)
        et = np.linalg.norm(r.tip - tip_d, axis=1)
        at = [int(np.searchsorted(r.t, x)) for x in (1.0, 2.0, 5.0, 10.0, 30.0)]
        print(f"  z0 = {cfg.get('z0', 0)!s:12s} " + "  ".join(f"{e[i]:.2e}/{et[i]:.2e}" for i in at)
              + f"  (wall {r.wall_time:.2f} s)")

    # The slow mode is the integral's, quasi-statically ż ≈ tanh(θ̃), θ̃ ≈ −Aᵀ K⁻¹ A (K_I/γ) z with
    # K = K_U + A K_P Aᵀ: rate k_I λ_min(Aᵀ K⁻¹ A) ≈ k_I / (k_P + k_t), k_t the stiffest tendon-space direction.
    from collocate.control.linearization import linearize

    print("\nquasi-static integral rates k_I·eig(Aᵀ K⁻¹ A) (1/s), stiffest open-loop tendon-space stiffness (N/m), "
          "slowest tendon direction:")
    g = report.gains
    for i, tg in enumerate(report.schedule.targets):
        lin = linearize(system, tg.q_d, tg.u_ff)
        S = lin.A.T @ np.linalg.solve(lin.K_U + lin.A @ g.K_P @ lin.A.T, lin.A)
        w, V = np.linalg.eigh(0.5 * (S + S.T))
        Kt = np.linalg.inv(lin.A.T @ np.linalg.solve(lin.K_U, lin.A))
        print(f"  target {i + 1}: rates {np.round(np.sort(w)[:3] * g.K_I[0, 0] / g.gamma, 4).tolist()}, "
              f"k_t {np.max(np.linalg.eigvalsh(0.5 * (Kt + Kt.T))):.3g}, direction {np.round(V[:, 0], 2).tolist()}")

    prof = cProfile.Profile()
    prof.enable()
    run(system, syn, report, "p_sati_d", settings[0][1])
    prof.disable()
    out = io.StringIO()
    pstats.Stats(prof, stream=out).sort_stats("tottime").print_stats(12)
    print("\nprofile of one P-satI-D run (top 12 by own time):")
    print("\n".join(line for line in out.getvalue().splitlines() if line.strip()))


if __name__ == "__main__":
    main()

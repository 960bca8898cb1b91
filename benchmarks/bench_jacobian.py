"""Benchmark of the implicit solver's Jacobians and of the certificate (run: ``python benchmarks/bench_jacobian.py
[--repeats N] [--quick]``; issue 12 items 1–3).

Side by side in one run, medians of ``--repeats`` (default 5) runs each. ``analytic`` is the closed-form Jacobian
(q columns from ``System.inverse_dynamics_jacobian`` and ``actuation_jacobian``, one dynamics call), ``analytic,
q by fd`` the same with the q columns by forward differences (the model's position derivatives removed: the path
before them, n + 1 dynamics calls), ``fd`` forward differences of the whole right-hand side (N + 1 calls):

0. one Jacobian at states along the Section VII closed loop (CPU time per call; the issue's per-Jacobian ratio);
1. the 16-coordinate 3-s open loop of ``bench_soft.py`` (two-segment rod, two straight tendons, constant
   tensions) with ``jacobian: analytic`` and ``jacobian: fd``: wall time, ratio (target ≤ 0.6), solver counts
   and the largest difference of the trajectories (same accuracy: both at rtol 1e-6, atol 1e-8);
2. the Section VII closed loop of ``bench_closed_loop.py`` (soft arm, P-satI-D (24) in y and PD+ (25) in q,
   6 s, BDF, rtol 1e-6, atol 1e-8): the same columns per controller;
3. the certificate: ``select_gains`` on the Section VII targets (256 samples, default refinement, as the
   ``gains`` stage) with the analytic θ-Hessians and with the nested finite differences they replace, against
   the simulate stage (both closed loops; target: gains ≤ 10 % of simulate);
4. whole runs, the open loop of 1. and both loops of 2., with ``jacobian: analytic`` against ``fd`` under SUNDIALS
   CVODE (the optional ``scikit-sundae``; not installed: the table says so) and scipy's BDF, interleaved: median
   integration CPU (``time.process_time`` inside the solver driver: outputs and set-up not counted; the machine may
   be shared) and wall, counts, the state at the end against a tight reference (CVODE, rtol 1e-8), the ratio
   analytic / fd (target ≤ 0.6) and the bound a free Jacobian would leave: the analytic run's own right-hand-side
   calls at the fd run's cost per call (its Jacobians' calls and the solver's work included);
5. the CVODE driver: each segment one ``solve`` call (now) against stepping to the 600 output times from Python
   (before), integration CPU and whether states and counts agree.

Each Jacobian runs at its own best settings, which are CVODE's defaults. Measured on the Sec. VII P-satI-D loop
(counts from CVODE's own statistics, read once through its C interface for this diagnosis: scikit-sundae reports
only nfev and njev): analytic 3065 internal steps, 3844 Newton iterations (1.25 per step), 3 convergence failures,
156 error-test failures, 56 Jacobians, 492 Newton-matrix rebuilds; fd 3286 steps, 4173 iterations, 60 Jacobians.
scikit-sundae's options change nothing for the better (max_order 4: 3874 steps, 3: 7430; max_nonlin_iters 5: the
same steps; lapackdense: 3142), and neither do CVODE's Jacobian and Newton-matrix ages, which scikit-sundae does not
expose (at most 10 steps per Jacobian: 2876 steps and 3492 right-hand sides but 177 Jacobians, ≈ 0.14 s more
Jacobian work for ≈ 0.04 s fewer right-hand sides; every step: 410 Jacobians; Newton matrix every 5 steps: 4010
right-hand sides). So the exact Jacobian's gain is bounded by the right-hand sides the solver needs anyway.
"""

from __future__ import annotations

import argparse
import dataclasses
import statistics
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
import bench_closed_loop as BCL  # noqa: E402
import bench_soft as BS  # noqa: E402

from collocate.control.certificate import select_gains  # noqa: E402
from collocate.control.gain_spec import parse_gains  # noqa: E402
from collocate.control.laws import controllers  # noqa: E402
from collocate.control.targets import StepSpec  # noqa: E402
from collocate.models.registry import build_system  # noqa: E402
from collocate.sim import cvode  # noqa: E402
from collocate.sim import segments as SG  # noqa: E402
from collocate.sim.closed_loop import ClosedLoop, PositionDerivatives, ThetaA  # noqa: E402
from collocate.sim.open_loop import integrate  # noqa: E402

TOL = {"rtol": 1e-6, "atol": 1e-8}


def _row(label: str, runs: list, ref_q: np.ndarray | None) -> list[str]:
    r = runs[0]
    diff = "" if ref_q is None else f"{np.max(np.abs(r.q - ref_q)):.1e}"
    return [label, r.status, f"{statistics.median(x.wall_time for x in runs):.3f}", str(r.steps), str(r.nfev),
            str(r.njev), str(r.jac_fev), diff]


HEADER = ["run", "status", "wall s (median)", "steps", "nfev", "njev", "jac fev", "max |Δq| vs fd"]


JACOBIANS = ("fd", "analytic, q by fd", "analytic")


def _without_q_derivatives(system):  # noqa: ANN001, ANN202 - the path before the closed-form q columns
    return dataclasses.replace(system, inverse_dynamics_jacobian=None, actuation_jacobian=None)


def _variant(label: str) -> dict:
    return {"jacobian": "fd" if label == "fd" else "analytic"}


def bench_one_jacobian(repeats: int, system, syn, report) -> dict[str, float]:  # noqa: ANN001
    """CPU time of one Jacobian at 20 states of the P-satI-D and PD+ in q runs (a BDF run's samples)."""
    rows, med = [], {}
    for name in ("p_sati_d", "pd_plus_q"):
        res = BCL.run(system, syn, report, name, {"method": "BDF", **TOL, "jacobian": "analytic"})
        ctrl = controllers()[name]({}, system, report.schedule, report.gains)
        theta = ThetaA(system.m, "dynamics", syn.coords.y, True)
        loops = {lab: ClosedLoop(system.dynamics, ctrl, system.n, system.m, theta, system.bias_velocity_jacobian,
                                 None if lab != "analytic" else PositionDerivatives.of(system)) for lab in JACOBIANS}
        idx = np.linspace(0, res.t.size - 1, 20).astype(int)
        xs = [np.concatenate([res.q[i], res.qdot[i], res.z[i]]) for i in idx]
        times: dict[str, list[float]] = {lab: [] for lab in JACOBIANS}
        for _ in range(repeats):  # interleaved
            for lab, loop in loops.items():
                f = loop.jacobian if lab == "fd" else loop.jacobian_analytic
                t0 = time.process_time()
                for i, x in zip(idx, xs):
                    f(float(res.t[i]), x)
                times[lab].append((time.process_time() - t0) / len(xs))
        d = system.dynamics
        t0 = time.process_time()
        for x in xs:
            d(x[:system.n], x[system.n:2 * system.n])
        t_dyn = (time.process_time() - t0) / len(xs)
        J = {lab: loops[lab].jacobian(0.1, xs[10]) if lab == "fd" else loops[lab].jacobian_analytic(0.1, xs[10])
             for lab in JACOBIANS}
        for lab in JACOBIANS:
            m = statistics.median(times[lab])
            med[f"{name} {lab}"] = m
            rows.append([f"{name}, {lab}", f"{1e3 * m:.2f}", f"{m / t_dyn:.1f}",
                         f"{np.max(np.abs(J[lab] - J['analytic'])) / np.max(np.abs(J['analytic'])):.1e}"])
    BS._table("one Jacobian, Section VII closed loop (CPU ms per call, median; N = 38 states, n = 15)",
              ["jacobian", "ms", "dynamics calls' worth", "max |ΔJ| / max |J| vs analytic"], rows)
    return med


def bench_open_loop(repeats: int) -> dict[str, float]:
    s = build_system(BS._rod_cfg(1, 5, segments=2))
    assert s.n == 16
    s.dynamics(np.zeros(s.n), np.zeros(s.n))
    s.bias_velocity_jacobian(np.zeros(s.n), np.zeros(s.n))  # compile/load the kernels outside the timing
    s.inverse_dynamics_jacobian(np.zeros(s.n), np.zeros(s.n), np.zeros(s.n))
    u = np.array([1.0, 0.5])
    runs: dict[str, list] = {jac: [] for jac in JACOBIANS}
    for _ in range(repeats):  # interleaved: the load of a shared machine drifts
        for jac in runs:  # "q by fd": the inputs may be feedback, so the solver differences them (and q) in q
            runs[jac].append(integrate(s, lambda t, q, qd: u, np.zeros(s.n), np.zeros(s.n), (0.0, 3.0),
                                       time_only=jac == "analytic", **_variant(jac), **TOL))
    rows = [_row(f"open loop n=16, {jac}", runs[jac], None if jac == "fd" else runs["fd"][0].q) for jac in runs]
    BS._table("3-s open loop, 16 coordinates, BDF", HEADER, rows)
    return {jac: statistics.median(x.wall_time for x in runs[jac]) for jac in runs}


def bench_closed_loop(repeats: int, system, syn, report) -> dict[str, dict[str, float]]:  # noqa: ANN001
    out: dict[str, dict[str, float]] = {}
    rows = []
    for name in ("p_sati_d", "pd_plus_q"):
        runs: dict[str, list] = {jac: [] for jac in JACOBIANS}
        for _ in range(repeats):  # interleaved
            for jac in runs:
                sy = _without_q_derivatives(system) if jac == "analytic, q by fd" else system
                runs[jac].append(BCL.run(sy, syn, report, name, {"method": "BDF", **TOL, **_variant(jac)}))
        rows += [_row(f"{name}, {jac}", runs[jac], None if jac == "fd" else runs["fd"][0].q) for jac in runs]
        out[name] = {jac: statistics.median(x.wall_time for x in runs[jac]) for jac in runs}
    BS._table("6-s closed loop, Section VII, BDF", HEADER, rows)
    return out


def bench_certificate(repeats: int, system, syn, report) -> dict[str, float]:  # noqa: ANN001
    steps = [StepSpec(t=2.0 * i, kind="q_d", value=np.array(q)) for i, q in enumerate(BCL.Q_D)]
    spec = parse_gains(BCL.GAINS, system.m)
    fd_system = dataclasses.replace(system, potential_hessian=None, input_stiffness=None)
    fd_coords = dataclasses.replace(syn.coords, y_curvature_fn=None)
    times: dict[str, list[float]] = {"analytic": [], "fd": []}
    reports = {}
    for _ in range(repeats):
        for label, (sy, co) in {"analytic": (system, syn.coords), "fd": (fd_system, fd_coords)}.items():
            t = time.perf_counter()
            reports[label] = select_gains(sy, co, steps, spec, samples=256, horizon=BCL.T_END)
            times[label].append(time.perf_counter() - t)
    a, f = reports["analytic"], reports["fd"]
    med = {k: statistics.median(v) for k, v in times.items()}
    BS._table("certificate (select_gains, 256 samples, default refinement), Section VII", [
        "θ-Hessian", "wall s (median)", "alpha", "min λ(U_uu)", "slowest rate 1/s"], [
        [k, f"{med[k]:.3f}", f"{r.alpha:.6g}", f"{r.cond22_min_eig:.6g}", f"{np.nanmin(r.integral_rates):.6g}"]
        for k, r in (("analytic", a), ("fd", f))])
    return med


class _IntegrationCPU:
    """CPU seconds spent integrating (inside ``collocate.sim.segments.run_segment``, every solver), so that a run's
    outputs, metrics and set-up are not counted: ``with _IntegrationCPU() as cpu: ...; cpu.seconds``."""

    def __enter__(self) -> "_IntegrationCPU":
        self.seconds, self._orig = 0.0, SG.run_segment

        def timed(*args, **kwargs):  # noqa: ANN002, ANN003, ANN202
            t0 = time.process_time()
            try:
                return self._orig(*args, **kwargs)
            finally:
                self.seconds += time.process_time() - t0

        SG.run_segment = timed
        return self

    def __exit__(self, *exc) -> None:  # noqa: ANN002
        SG.run_segment = self._orig


#: The tight reference of the accuracy columns: CVODE at rtol 1e-8, atol 1e-10 (rtol 1e-9 needs ≈ 50 000 steps on
#: the Sec. VII loop: the clipped inputs u ≥ 0 and tanh make the right-hand side only piecewise smooth).
REFERENCE = {"method": "CVODE", "rtol": 1e-8, "atol": 1e-10, "jacobian": "analytic"}


def _cases(system, syn, report):  # noqa: ANN001, ANN202
    """(label, run(solver dict) -> result with .q, .qdot, .nfev, .njev, .jac_fev) of the whole-run comparisons."""
    rod = build_system(BS._rod_cfg(1, 5, segments=2))
    rod.dynamics(np.zeros(rod.n), np.zeros(rod.n))  # compile/load the kernels outside the timing
    rod.inverse_dynamics_jacobian(np.zeros(rod.n), np.zeros(rod.n), np.zeros(rod.n))
    u = np.array([1.0, 0.5])

    def open_loop(solver: dict):  # noqa: ANN202
        return integrate(rod, lambda t, q, qd: u, np.zeros(rod.n), np.zeros(rod.n), (0.0, 3.0), time_only=True,
                         **solver)

    return [("open loop n=16, 3 s", open_loop)] + [
        (f"Sec. VII {name}, 6 s", lambda solver, name=name: BCL.run(system, syn, report, name, solver))
        for name in ("p_sati_d", "pd_plus_q")]


def _end_error(r, ref) -> str:  # noqa: ANN001
    """max |x(t_end) − x_ref(t_end)| / max |x_ref(t_end)| over q and over q̇ (the state at the end)."""
    eq = np.max(np.abs(r.q[-1] - ref.q[-1])) / np.max(np.abs(ref.q[-1]))
    ev = np.max(np.abs(r.qdot[-1] - ref.qdot[-1])) / max(np.max(np.abs(ref.qdot[-1])), 1e-300)
    return f"{eq:.1e} / {ev:.1e}"


def bench_cvode(repeats: int, system, syn, report) -> dict[str, dict[str, float]]:  # noqa: ANN001
    """Whole runs with ``jacobian: analytic`` against ``fd``, CVODE and scipy's BDF, each at its default options (the
    best of scikit-sundae's: see the docstring of :func:`main`), side by side: median integration CPU and wall,
    counts, the state at the end against a tight reference, and the bound a free Jacobian would leave (the
    solver's own right-hand-side calls at the FD run's cost per call). Then the CVODE driver before/after: one
    ``solve`` call per segment against stepping stop by stop (:mod:`collocate.sim.cvode`)."""
    if not cvode.available():
        print("\nCVODE (scikit-sundae): not installed here, not compared (pip install scikit-sundae)")
        return {}
    rows, ratios = [], {}
    for label, run in _cases(system, syn, report):
        ref = run(REFERENCE)
        for method in ("CVODE", "BDF"):
            cpu: dict[str, list[float]] = {"analytic": [], "fd": []}
            res: dict[str, list] = {"analytic": [], "fd": []}
            for _ in range(repeats):  # interleaved: the load of a shared machine drifts
                for jac in cpu:
                    with _IntegrationCPU() as c:
                        res[jac].append(run({"method": method, **TOL, "jacobian": jac}))
                    cpu[jac].append(c.seconds)
            med = {jac: statistics.median(v) for jac, v in cpu.items()}
            fd = res["fd"][0]
            per_call = med["fd"] / (fd.nfev + fd.jac_fev)  # RHS calls: the solver's and the FD Jacobians'
            for jac in ("analytic", "fd"):
                r = res[jac][0]
                rows.append([label, f"{method} {jac}", r.status, f"{med[jac]:.3f}",
                             f"{statistics.median(x.wall_time for x in res[jac]):.3f}", str(r.nfev), str(r.njev),
                             str(r.jac_fev), _end_error(r, ref)])
            a = res["analytic"][0]
            ratios[f"{label}, {method}"] = {"ratio": med["analytic"] / med["fd"],
                                             "bound": a.nfev * per_call / med["fd"]}
    BS._table(f"whole runs, analytic vs fd Jacobian, rtol 1e-6, atol 1e-8 (medians of {repeats}, interleaved; "
              f"error of the state at the end vs CVODE rtol 1e-8)",
              ["run", "solver, jacobian", "status", "CPU s", "wall s", "nfev", "njev", "jac fev",
               "end error q / q̇"], rows)
    _cvode_driver(repeats, system, syn, report)
    return ratios


def _cvode_driver(repeats: int, system, syn, report) -> None:  # noqa: ANN001
    """Integration CPU of the Sec. VII loops, CVODE analytic: each segment one ``solve`` call (now) against the
    600-stop Python loop (before: forced by making the whole-segment try decline), and whether the states agree."""
    rows = []
    for name in ("p_sati_d", "pd_plus_q"):
        cpu: dict[str, list[float]] = {"stop by stop (before)": [], "one solve per segment (now)": []}
        out = {}
        for _ in range(repeats):
            for how in cpu:
                orig = cvode._whole_segment
                if how.startswith("stop"):
                    cvode._whole_segment = lambda *a, **k: False  # noqa: E731
                try:
                    with _IntegrationCPU() as c:
                        out[how] = BCL.run(system, syn, report, name, {"method": "CVODE", **TOL, "jacobian": "analytic"})
                finally:
                    cvode._whole_segment = orig
                cpu[how].append(c.seconds)
        before, now = (statistics.median(v) for v in cpu.values())
        a, b = out.values()
        rows.append([name, f"{before:.3f}", f"{now:.3f}", f"{now / before:.2f}", str(a.steps),
                     "yes" if np.array_equal(a.q, b.q) and np.array_equal(a.z, b.z) and a.nfev == b.nfev else "NO"])
    BS._table("CVODE driver, Sec. VII, analytic Jacobian: integration CPU s (median, interleaved)",
              ["controller", "stop by stop (before)", "one solve per segment (now)", "now/before", "output stops",
               "same states and counts"], rows)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--quick", action="store_true", help="one repeat")
    args = ap.parse_args()
    repeats = 1 if args.quick else max(args.repeats, 1)
    system, syn, report = BCL.setup()
    one = bench_one_jacobian(repeats, system, syn, report)
    ol = bench_open_loop(repeats)
    cl = bench_closed_loop(repeats, system, syn, report)
    cert = bench_certificate(repeats, system, syn, report)
    whole = bench_cvode(repeats, system, syn, report)
    print("\nratios to fd (target ≤ 0.6), analytic (before: q by fd):")
    for name in ("p_sati_d", "pd_plus_q"):
        print(f"  one Jacobian, {name}: {one[f'{name} analytic'] / one[f'{name} fd']:.2f} "
              f"(before {one[f'{name} analytic, q by fd'] / one[f'{name} fd']:.2f})")
    print(f"  open loop n=16: {ol['analytic'] / ol['fd']:.2f} (before {ol['analytic, q by fd'] / ol['fd']:.2f})")
    for name, v in cl.items():
        print(f"  closed loop {name}: {v['analytic'] / v['fd']:.2f} (before {v['analytic, q by fd'] / v['fd']:.2f})")
    if whole:
        print("whole runs by integration CPU, analytic / fd (target ≤ 0.6; in brackets the bound with a free Jacobian "
              "and no work of the solver's own: its right-hand-side calls at the fd run's cost per call):")
        for label, v in whole.items():
            print(f"  {label}: {v['ratio']:.2f} (bound {v['bound']:.2f})")
    # the gains/simulate target is bench_gains.py's (against the simulate stage as it runs: CVODE, forked runs);
    # the closed loops above use scipy's BDF, so a ratio against them would flatter the certificate
    print(f"certificate: analytic {cert['analytic']:.3f} s vs nested FD {cert['fd']:.3f} s "
          f"({cert['analytic'] / cert['fd']:.2f}×)")


if __name__ == "__main__":
    main()

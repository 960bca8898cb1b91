"""Closed-loop simulator and metrics: power balance, Lyapunov decrease, exact linear closed loop across target
steps, online θ_a vs the closed form g(q), P-satI-D regulation, partial runs on failure, hand-computed metrics."""

from __future__ import annotations

import dataclasses
import json
import math
from typing import Any

import numpy as np
import pytest
from scipy.integrate import simpson
from scipy.linalg import expm
from scipy.optimize import brentq

from collocate.control.contract import Measurement
from collocate.sim.metrics import compute_metrics, json_safe, settling_time, window_metrics
from collocate.sim.simulation import SimResult, simulate, solver_settings
from collocate.core.system import System
from closed_loops import setup

Array = np.ndarray
TIGHT = {"method": "BDF", "rtol": 1e-10, "atol": 1e-12, "output_dt": 1e-3}


SPRING = dict(name="spring_mechanism", gains_cfg={"k_p": 200.0, "k_d": 10.0, "k_i": 200.0, "gamma": 1.0},
              domain=np.array([[0.5, 1.3], [-0.9, -0.1]]))


def run(system: System, syn: Any, report: Any, ctrl: Any, t_end: float, mode: str = "closed_form",
        solver: dict | None = None) -> SimResult:
    return simulate(system, ctrl, report.schedule, mode, syn.y, system.reference, np.zeros(system.n), t_end,
                    solver or TIGHT, progress=False)


def window_integral(r: SimResult, f: Array, i: int) -> tuple[float, float, float]:
    """(Simpson integral of f over the samples of window i, first and last sample time of the window)."""
    sel = np.nonzero(r.target_index == i)[0]
    return float(simpson(f[sel], x=r.t[sel])), float(r.t[sel[0]]), float(r.t[sel[-1]])


# --------------------------------------------------------------------------------------------------
# Invariants along simulated trajectories
# --------------------------------------------------------------------------------------------------


def test_power_balance_along_the_closed_loop() -> None:
    """Ḣ = q̇ᵀA u − q̇ᵀD q̇ (Property 1 with Rayleigh damping): ΔH equals the integrated net power."""
    system, syn, report, ctrl = setup(SPRING["name"], [{"t": 0.0, "q_d": [0.9, -0.5]}], SPRING["gains_cfg"],
                                      "p_sati_d", SPRING["domain"])
    r = run(system, syn, report, ctrl, 2.0, solver={**TIGHT, "output_dt": 5e-4})
    assert r.status == "success" and r.t[-1] == 2.0 and r.t.size == 4001
    net = r.input_power - r.dissipated_power
    scale = simpson(np.abs(r.input_power), x=r.t) + simpson(np.abs(r.dissipated_power), x=r.t)
    for k in (500, 2000, 4000):  # t = 0.25, 1, 2 s
        # Simpson on the grid and on every other sample, Richardson-extrapolated (the h⁴ term cancels;
        # without it the quadrature error, 1.4e-8 J here, would hide the solver's)
        s_h, s_2h = simpson(net[: k + 1], x=r.t[: k + 1]), simpson(net[: k + 1: 2], x=r.t[: k + 1: 2])
        work = s_h + (s_h - s_2h) / 15.0
        dH = r.energy[k] - r.energy[0]
        assert abs(dH) > 0.1 * scale * k / 4000  # a real energy change, not 0 = 0
        assert abs(dH - work) <= 1e-9 * scale, (k, dH, work, scale)  # solver rtol 1e-10


def test_pd_plus_lyapunov_function_never_increases_and_matches_its_dissipation() -> None:
    """Under (23) V̇ = −q̇ᵀDq̇ − θ̇_aᵀK_Dθ̇_a ≤ 0 between target steps (double well: nonconvex U, K_P > α = 4)."""
    steps = [{"t": 0.0, "theta_a": [0.3]}, {"t": 1.5, "theta_a": [-0.35]}]
    system, syn, report, ctrl = setup("double_well", steps, {"k_p": 20.0, "k_d": 4.0}, "pd_plus")
    r = run(system, syn, report, ctrl, 3.0)
    assert r.status == "success" and r.lyapunov is not None
    V = r.lyapunov
    A = np.stack([system.actuation_matrix(q) for q in r.q])
    thd = np.einsum("kij,ki->kj", A, r.qdot)
    K_D = report.gains.K_D
    diss = r.dissipated_power + np.einsum("ki,ij,kj->k", thd, K_D, thd)
    for i in range(2):
        sel = np.nonzero(r.target_index == i)[0]
        dV = np.diff(V[sel])
        assert np.max(dV) <= 1e-10 * np.max(np.abs(V[sel])), np.max(dV)
        assert V[sel[-1]] < V[sel[0]] - 1e-3  # strictly dissipating, not constant
        integral, _, _ = window_integral(r, diss, i)
        assert abs((V[sel[-1]] - V[sel[0]]) + integral) <= 1e-7 * integral
    # V is the shaped potential of gains.shaped_potential plus the kinetic energy
    from collocate.control.lyapunov import shaped_potential

    k = len(r.t) // 3
    tg = report.schedule.targets[r.target_index[k]]
    kin = 0.5 * r.qdot[k] @ system.dynamics(r.q[k], r.qdot[k]).M @ r.qdot[k]
    assert V[k] == pytest.approx(kin + shaped_potential(system, syn, tg, report.gains.K_P, r.q[k]), rel=1e-12)


def test_online_theta_a_agrees_with_the_closed_form() -> None:
    """ẏ = Aᵀq̇ integrated as extra states stays on g(q) (J_g = Aᵀ), to solver tolerance."""
    system, syn, report, ctrl = setup(SPRING["name"], [{"t": 0.0, "q_d": [0.9, -0.5]}, {"t": 1.0, "q_d": [1.1, -0.3]}],
                                      SPRING["gains_cfg"], "p_sati_d", SPRING["domain"])
    r_on = run(system, syn, report, ctrl, 2.0, "online")
    r_cf = run(system, syn, report, ctrl, 2.0, "closed_form")
    assert r_on.status == r_cf.status == "success"
    g = syn.y(r_on.q)
    travel = np.max(np.abs(g - g[0]))
    assert travel > 0.05  # θ_a moved by centimetres
    assert np.max(np.abs(r_on.theta_a - g)) <= 1e-8 * travel
    assert np.max(np.abs(r_on.q - r_cf.q)) <= 1e-7
    assert r_on.dynamics_calls > 0 and r_on.restarts == 1
    assert (r_on.theta_a_source, r_cf.theta_a_source) == ("online", "y_fn")


def test_p_sati_d_reaches_the_target_with_the_holding_input_in_its_integral() -> None:
    """(24) has no model term: at steady state θ_a = θ_ad and (K_I/γ) z equals the feedforward u_ff of (23)."""
    system, syn, report, ctrl = setup(SPRING["name"], [{"t": 0.0, "q_d": [0.9, -0.5]}], SPRING["gains_cfg"],
                                      "p_sati_d", SPRING["domain"])
    r = run(system, syn, report, ctrl, 15.0, solver={"rtol": 1e-9, "atol": 1e-11, "output_dt": 0.01})
    tg = report.schedule.targets[0]
    e = np.linalg.norm(r.theta_a - tg.theta_ad, axis=1)
    assert e[0] > 0.1 and e[-1] < 1e-7
    np.testing.assert_allclose(r.q[-1], tg.q_d, atol=1e-6)
    u_I = (report.gains.K_I / report.gains.gamma) @ r.z[-1]
    np.testing.assert_allclose(u_I, tg.u_ff, rtol=1e-6)
    np.testing.assert_allclose(r.u[-1], tg.u_ff, rtol=1e-6)
    met = compute_metrics(r, report.schedule, system)
    w = met["window_0"]
    assert w["theta_error_ss"] < 1e-7 and 0 < w["settling_time"] < 15.0
    # the mechanism declares its links (kinematics:), so its tip error is measured; a model without a
    # tip_pose has none
    assert w["tip_error_ss"] < 1e-6
    no_tip = compute_metrics(r, report.schedule, dataclasses.replace(system, tip_pose=None))
    assert no_tip["window_0"]["tip_error_ss"] is None and no_tip["summary"]["tip_error_ss_mean"] is None
    assert json_safe(met) == met and json.loads(json.dumps(met, allow_nan=False)) == met


def test_closed_loop_of_a_linear_system_is_exact_across_target_steps() -> None:
    """spring_mass_2dof under (23) is a linear closed loop with piecewise-constant forcing: compare with the
    matrix-exponential solution; the step at an off-grid time is a solver restart, not stepped over."""
    steps = [{"t": 0.0, "theta_a": [0.2]}, {"t": 0.7531, "theta_a": [-0.1]}]
    system, syn, report, ctrl = setup("spring_mass_2dof", steps, {"k_p": 25.0, "k_d": 3.0}, "pd_plus")
    r = run(system, syn, report, ctrl, 2.0, solver={"rtol": 1e-10, "atol": 1e-12, "output_dt": 0.01})
    assert r.status == "success" and r.restarts == 1
    np.testing.assert_array_equal(r.segment_times, [0.0, 0.7531])
    first_new = int(np.argmax(r.t >= 0.7531))
    assert r.target_index[first_new - 1] == 0 and r.target_index[first_new] == 1
    np.testing.assert_array_equal(r.theta_a_target[first_new], report.schedule.targets[1].theta_ad)
    # exact solution
    q0 = np.zeros(2)
    M = system.dynamics(q0, q0).M
    D = system.damping_matrix(q0)
    a = system.actuation_matrix(q0)[:, 0]
    f = system.potential_gradient(q0)  # ∇U(0): constant part of the affine gradient
    K = np.array([[system.potential_gradient(e)[i] - f[i] for e in np.eye(2)] for i in range(2)])
    kp, kd = report.gains.K_P[0, 0], report.gains.K_D[0, 0]
    Minv = np.linalg.inv(M)
    F = np.block([[np.zeros((2, 2)), np.eye(2)], [-Minv @ (K + kp * np.outer(a, a)), -Minv @ (D + kd * np.outer(a, a))]])

    def flow(x: Array, tg: Any, dt: float) -> Array:
        b = np.concatenate([np.zeros(2), Minv @ (a * (tg.u_ff[0] + kp * tg.theta_ad[0]) - f)])
        E = expm(np.block([[F, b[:, None]], [np.zeros((1, 5))]]) * dt)
        return E[:4, :4] @ x + E[:4, 4]

    t1 = 0.7531
    x1 = flow(np.zeros(4), report.schedule.targets[0], t1)
    exact = np.array([flow(np.zeros(4), report.schedule.targets[0], t) if t < t1 else
                      flow(x1, report.schedule.targets[1], t - t1) for t in r.t])
    scale = np.max(np.abs(exact[:, :2]))
    assert np.max(np.abs(r.q - exact[:, :2])) <= 1e-8 * scale
    assert np.max(np.abs(r.qdot - exact[:, 2:])) <= 1e-7 * np.max(np.abs(exact[:, 2:]))
    # u is right-continuous at the step: recomputed with the new target at t ≥ t1
    tg1 = report.schedule.targets[1]
    k = first_new
    th = syn.y(r.q[k])[0]
    u_expect = tg1.u_ff[0] + kp * (tg1.theta_ad[0] - th) - kd * (a @ r.qdot[k])
    assert r.u[k, 0] == pytest.approx(u_expect, rel=1e-12, abs=1e-12)


# --------------------------------------------------------------------------------------------------
# Failures keep the partial trajectory
# --------------------------------------------------------------------------------------------------


@dataclasses.dataclass(frozen=True)
class NaNAfter:
    """Wraps a controller; returns NaN inputs for t > t_bad."""

    inner: Any
    t_bad: float
    name: str = "nan_after"

    @property
    def n_z(self) -> int:
        return self.inner.n_z

    @property
    def z0(self) -> Array:
        return self.inner.z0

    @property
    def starts(self) -> tuple[float, ...]:
        return self.inner.starts

    def __call__(self, meas: Measurement, z: Array) -> tuple[Array, Array]:
        u, zd = self.inner(meas, z)
        return (np.full_like(u, np.nan) if meas.t > self.t_bad else u), zd

    def derivatives(self, meas: Measurement, z: Array) -> Any:
        """The wrapped law's (the solver's Jacobian then matches the unwrapped run until t_bad)."""
        return self.inner.derivatives(meas, z)


def test_nan_input_stops_with_the_partial_trajectory() -> None:
    system, syn, report, ctrl = setup(SPRING["name"], [{"t": 0.0, "q_d": [0.9, -0.5]}], SPRING["gains_cfg"],
                                      "p_sati_d", SPRING["domain"])
    solver = {"rtol": 1e-8, "atol": 1e-10, "output_dt": 0.01}
    full = run(system, syn, report, ctrl, 1.0, solver=solver)
    bad = run(system, syn, report, NaNAfter(ctrl, 0.5), 1.0, solver=solver)
    assert full.status == "success"
    assert bad.status == "nan" and "non-finite" in bad.message
    assert 0.45 < bad.t_reached <= 0.5 and bad.t[-1] <= bad.t_reached
    k = bad.t.size
    assert k >= 45 and k < full.t.size
    # the partial run is the prefix of the full one (same steps until the failure)
    np.testing.assert_array_equal(bad.t, full.t[:k])
    np.testing.assert_array_equal(bad.q, full.q[:k])
    np.testing.assert_array_equal(bad.z, full.z[:k])
    assert np.all(np.isfinite(bad.u))


def test_leaving_the_models_validity_stops_the_run() -> None:
    system, syn, report, ctrl = setup(SPRING["name"], [{"t": 0.0, "q_d": [0.9, -0.5]}], SPRING["gains_cfg"],
                                      "p_sati_d", SPRING["domain"])
    limit = 0.85  # q1 rises from π/4 ≈ 0.785 to 0.9
    guarded = dataclasses.replace(system, valid_state=lambda q: bool(q[0] < limit))
    r = simulate(guarded, ctrl, report.schedule, "closed_form", syn.y, system.reference, np.zeros(2), 2.0,
                 {"rtol": 1e-8, "atol": 1e-10}, progress=False)
    assert r.status == "invalid" and "validity" in r.message
    assert np.all(r.q[:, 0] < limit) and r.t[-1] < 2.0 and r.t.size > 1
    with pytest.raises(ValueError):
        simulate(system, ctrl, report.schedule, "nonsense", syn.y, system.reference, np.zeros(2), 1.0, None)


def test_solver_settings_parse_and_reject() -> None:
    s = solver_settings({"method": "Radau", "rtol": 1e-5, "max_step": None, "jacobian": "scipy"})
    assert s.method == "Radau" and s.rtol == 1e-5 and s.max_step == np.inf and s.jacobian == "scipy"
    for bad in ({"method": "RK45"}, {"jacobian": "exact"}, {"rtol": 0}):
        with pytest.raises(ValueError):
            solver_settings(bad)


def test_scipy_jacobian_and_radau_give_the_same_trajectory() -> None:
    """Hand FD Jacobian vs scipy's num_jac, BDF vs Radau: the same solution to tolerance."""
    system, syn, report, ctrl = setup(SPRING["name"], [{"t": 0.0, "q_d": [0.9, -0.5]}], SPRING["gains_cfg"],
                                      "p_sati_d", SPRING["domain"])
    base = {"rtol": 1e-9, "atol": 1e-11, "output_dt": 0.05}
    ref = run(system, syn, report, ctrl, 1.0, solver={**base, "jacobian": "fd"})
    for extra in ({"jacobian": "scipy"}, {"method": "Radau"}):
        other = run(system, syn, report, ctrl, 1.0, solver={**base, **extra})
        assert np.max(np.abs(other.q - ref.q)) <= 1e-7
    # A forward-difference Jacobian costs one evaluation per state column plus at most one at the base point
    # (a bound, not the count: reusing the solver's f(t, x) would be a fair saving; 2N would be a regression).
    N = 2 * system.n + ctrl.n_z
    assert ref.njev >= 1 and ref.njev * N <= ref.jac_fev <= ref.njev * (N + 1)


# --------------------------------------------------------------------------------------------------
# Metrics on synthetic signals with known answers
# --------------------------------------------------------------------------------------------------


def test_metrics_of_a_first_order_step_response() -> None:
    tau, dt = 0.4, 1e-3
    t = np.arange(0.0, 4.0 + dt / 2, dt)
    y = 1.0 - np.exp(-t / tau)
    u = np.tile([3.0, -4.0], (t.size, 1))
    w = window_metrics(t, y[:, None], [1.0], u)
    assert w["settling_time"] == pytest.approx(tau * math.log(50.0), abs=1e-6)  # e^{-t/τ} = 0.02
    assert w["overshoot"] == 0.0
    ss = t >= 3.6 - 1e-12
    assert w["theta_error_ss"] == pytest.approx(np.mean(np.exp(-t[ss] / tau)), rel=1e-12)
    assert w["u_peak"] == 4.0 and w["u_rms"] == pytest.approx(math.sqrt(12.5), rel=1e-15)
    assert w["t_start"] == 0.0 and w["t_end"] == pytest.approx(4.0)


def test_metrics_of_an_underdamped_step_response() -> None:
    """y = 1 − e^{−ζωt}(cos ω_d t + ζ/√(1−ζ²) sin ω_d t): overshoot exp(−πζ/√(1−ζ²)); settling at the last
    crossing of |y − 1| = 0.02 (found by root bracketing on the exact response)."""
    zeta, w0 = 0.3, 2 * math.pi
    wd = w0 * math.sqrt(1 - zeta**2)

    def y(t: Array | float) -> Array | float:
        return 1 - np.exp(-zeta * w0 * t) * (np.cos(wd * t) + zeta / math.sqrt(1 - zeta**2) * np.sin(wd * t))

    dt = 1e-4
    t = np.arange(0.0, 5.0 + dt / 2, dt)
    yt = np.asarray(y(t))
    # second-order signal offset from a nonzero start, in 2-D (θ along a fixed direction)
    start, target = np.array([0.5, -1.0]), np.array([1.5, 1.0])
    theta = start + np.outer(yt, target - start)
    w = window_metrics(t + 2.0, theta, target, np.zeros((t.size, 2)))
    assert w["overshoot"] == pytest.approx(math.exp(-math.pi * zeta / math.sqrt(1 - zeta**2)), rel=1e-6)
    band = np.abs(yt - 1) > 0.02
    j = int(np.nonzero(band)[0][-1])
    t_s = brentq(lambda s: abs(y(s) - 1) - 0.02, t[j], t[j + 1])
    assert w["settling_time"] == pytest.approx(t_s, abs=1e-8)
    assert w["t_start"] == 2.0


def test_settling_time_edge_cases() -> None:
    t = np.linspace(0, 1, 11)
    assert settling_time(t, np.zeros(11), 0.1) == 0.0
    assert math.isnan(settling_time(t, np.linspace(1, 0.5, 11), 0.1))
    assert settling_time(t, np.array([1.0, 0.0] + [0.0] * 9), 0.5) == pytest.approx(0.05)


def test_one_dynamics_call_per_right_hand_side_and_model_y_reused() -> None:
    """Every right-hand side makes exactly one System.dynamics call; in the "model" mode θ_a is the
    Dynamics.y of that call (y_fn only checked once at q0), giving the same trajectory as the closed form."""
    system, syn, report, ctrl = setup(SPRING["name"], [{"t": 0.0, "q_d": [0.9, -0.5]}], SPRING["gains_cfg"],
                                      "p_sati_d", SPRING["domain"])
    calls = {"dyn": 0, "y": 0}

    def dynamics(q: Array, qd: Array) -> Any:
        calls["dyn"] += 1
        return system.dynamics(q, qd)._replace(y=syn.y(q))

    def y_fn(q: Array) -> Array:
        calls["y"] += 1
        return syn.y(q)

    counted = dataclasses.replace(system, dynamics=dynamics)
    solver = {"rtol": 1e-8, "atol": 1e-10, "output_dt": 0.01}
    r = simulate(counted, ctrl, report.schedule, "model", y_fn, system.reference, np.zeros(2), 1.0, solver,
                 progress=False)
    assert r.status == "success"
    # the design invariant, exact: the initial check, every solver evaluation and every FD-Jacobian column
    assert r.dynamics_calls == 1 + r.nfev + r.jac_fev
    # post-processing (energy, inputs on the output grid): at most the start-up call and one per output sample
    assert r.dynamics_calls < calls["dyn"] <= r.dynamics_calls + 1 + r.t.size
    assert calls["y"] == 1 and r.theta_a_source == "dynamics"
    ref = run(system, syn, report, ctrl, 1.0, solver=solver)
    np.testing.assert_array_equal(r.q, ref.q)


def test_outputs_along_a_soft_run_from_the_stacked_model_calls_equal_the_per_sample_ones() -> None:
    """A soft rod gives the tip and the potential of the whole stored trajectory in one call
    (``System.poses_and_potentials``); the run's tip and energy have the bits they have when the simulator calls
    ``tip_pose`` and ``potential`` sample by sample (a model without the stack version)."""
    system, _, report, ctrl = setup("uniform_rod", [{"t": 0.0, "u": [0.5, 0.2, 0.1]}],
                                    {"k_p": 50.0, "k_d": 1.0, "k_i": 20.0, "gamma": 1.0}, "p_sati_d")
    assert system.poses_and_potentials is not None
    plain = dataclasses.replace(system, poses_and_potentials=None)
    solver = {"rtol": 1e-8, "atol": 1e-10, "output_dt": 0.05}
    a, b = (simulate(s, ctrl, report.schedule, "model", None, s.reference, np.zeros(s.n), 0.3, solver, progress=False)
            for s in (system, plain))
    assert a.status == b.status == "success" and a.t.size == 7
    assert a.tip is not None and a.tip.shape == (7, 3) and a.tip.flags.c_contiguous
    assert a.tip.tobytes() == b.tip.tobytes() and a.energy.tobytes() == b.energy.tobytes()
    assert np.ptp(a.tip[:, 2]) > 0 and np.all(np.isfinite(a.energy))  # it moved; U defined


@pytest.mark.parametrize("where", ["M", "bias", "A", "zd", "none"])
@pytest.mark.parametrize("bad", [np.nan, np.inf, -np.inf, 1e308])
def test_evaluate_stops_on_exactly_the_non_finite_dynamics_inputs_and_integral_rates(where: str, bad: float) -> None:
    """The right-hand side's finiteness checks stop on any non-finite entry of M, A u − bias or ż (status "nan"),
    and never on large finite ones."""
    from collocate.core.system import Dynamics
    from collocate.sim.closed_loop import ClosedLoop, Stop, ThetaA

    n, m = 3, 2
    M, bias, A = np.diag([2.0, 3.0, 4.0]), np.array([0.1, -0.2, 0.3]), np.ones((n, m))
    if where == "M":
        M[1, 2] = M[2, 1] = bad
    elif where == "bias":
        bias[2] = bad
    elif where == "A":
        A[0, 1] = bad
    zd = np.array([0.5, bad if where == "zd" else 0.0])

    def law(meas: Measurement, z: Array) -> tuple[Array, Array]:
        return np.array([1.0, 0.5]), zd

    law.n_z = 2  # type: ignore[attr-defined]
    loop = ClosedLoop(lambda q, qd: Dynamics(M, bias, A, None), law, n, m, ThetaA(m, "none"))
    x = np.zeros(2 * n + 2)
    if where == "none" or bad == 1e308:  # large but finite: no stop
        assert np.all(np.isfinite(loop.rhs(0.0, x)))
    else:
        with pytest.raises(Stop) as info:
            loop.rhs(0.0, x)
        assert info.value.status == "nan"

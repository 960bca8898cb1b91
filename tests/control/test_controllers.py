"""Controllers (23)-(25) and open loop: formulas, linearization vs the nonlinear closed loop, Lyapunov
decrease, wrong equilibria below α, and the model-free integral of the P-satI-D."""

from __future__ import annotations

import dataclasses
from typing import Any, Callable

import numpy as np
import pytest
from scipy.integrate import solve_ivp

import collocate.control.linearization as L
import collocate.control.lyapunov as LY
import collocate.theory.potential as POT
from collocate.control.contract import Gains, Measurement, Schedule
from collocate.control.laws import controllers
from collocate.core.numeric import fd_jacobian
from collocate.core.system import System
import closed_loops as CL
from shipped_systems import synthesized

Array = np.ndarray


def gains(m: int, kp: float, kd: float, ki: float = 0.0, gamma: float = 1.0, kpq: float | None = None,
          kdq: float | None = None) -> Gains:
    return Gains(K_P=kp * np.eye(m), K_D=kd * np.eye(m), K_I=ki * np.eye(m), gamma=gamma,
                 k_P=kp if kpq is None else kpq, k_D=kd if kdq is None else kdq)


def build(name: str, cfg: dict[str, Any], system: System, schedule: Schedule, g: Gains) -> Any:
    return controllers()[name](cfg, system, schedule, g)


def measure(system: System, coords: Any, t: float, q: Array, qdot: Array) -> Measurement:
    A = POT.actuation_matrix(system, q)
    return Measurement(t, q, qdot, np.asarray(coords.y(q), float)[: system.m], A.T @ qdot, A)


def closed_loop(system: System, coords: Any, ctrl: Any, dissipation: Gains | None = None) -> Callable[[float, Array], Array]:
    """ẋ = f(t, x), x = (q, q̇, z[, W]); with ``dissipation`` also Ẇ = q̇ᵀDq̇ + θ̇_aᵀK_Dθ̇_a."""
    n, nz = system.n, ctrl.n_z

    def f(t: float, x: Array) -> Array:
        q, qd, z = x[:n], x[n:2 * n], x[2 * n:2 * n + nz]
        dyn = system.dynamics(q, qd)
        meas = Measurement(t, q, qd, np.asarray(coords.y(q), float)[: system.m], dyn.A.T @ qd, dyn.A)
        u, zd = ctrl(meas, z)
        qdd = np.linalg.solve(dyn.M, dyn.A @ u - dyn.bias)
        out = [qd, qdd, zd]
        if dissipation is not None:
            thd = meas.theta_a_dot
            out.append([qd @ system.damping_matrix(q) @ qd + thd @ dissipation.K_D @ thd])
        return np.concatenate(out)

    return f


# --------------------------------------------------------------------------------------------------
# Linearization of the full nonlinear closed loop
# --------------------------------------------------------------------------------------------------

CASES = [
    ("spring_mechanism", {"t": 0.0, "q_d": [0.9, -0.5]}, None),  # fully actuated, A(q), M(q), gravity
    ("cartesian_forces", {"t": 0.0, "u": [2.0, 15.0]}, [0.5, 0.9, 0.6]),  # underactuated, A(q), gravity
    ("double_well", {"t": 0.0, "theta_a": [0.3]}, None),  # underactuated, nonconvex U
    ("spring_mass_2dof", {"t": 0.0, "theta_a": [0.2]}, None),
    ("pcc_soft", {"t": 0.0, "u": [0.6, 0.35, 0.1]}, None),  # GVS soft rod, tendons, model y (no branching)
]


@pytest.mark.parametrize("name,step,guess", CASES, ids=[c[0] for c in CASES])
def test_linearization_matches_fd_of_nonlinear_closed_loop(name: str, step: dict, guess: list | None) -> None:
    system, syn = synthesized(name)
    n, m = system.n, system.m
    tg = CL.target(system, syn.coords, step, None if guess is None else np.array(guess))
    sched = Schedule((tg,))
    lin = L.linearize(system, tg.q_d, tg.u_ff)
    scale = np.concatenate([np.ptp(system.domain, axis=1), np.ones(n), np.ones(m)])
    g = gains(m, kp=20.0, kd=1.5, ki=6.0, gamma=2.0, kpq=12.0, kdq=0.8)
    for ctrl_name, F_ref in (
        ("p_sati_d", L.closed_loop_matrix(lin, g.K_P, g.K_D, g.K_I, g.gamma)),
        ("pd_plus", L.closed_loop_matrix(lin, g.K_P, g.K_D)),
        ("pd_plus_q", L.q_pd_matrix(lin, g.k_P, g.k_D)),
    ):
        ctrl = build(ctrl_name, {"reference": "equilibrium"}, system, sched, g)
        f = closed_loop(system, syn.coords, ctrl)
        z_star = g.gamma * np.linalg.solve(g.K_I, tg.u_ff) if ctrl.n_z else np.zeros(0)
        x_star = np.concatenate([tg.q_d, np.zeros(n), z_star])
        # the target is an equilibrium of the closed loop; with (K_I/γ) z* = u_ff for (24)
        rhs0 = f(0.0, x_star)
        assert np.max(np.abs(rhs0)) <= 1e-7 * max(1.0, float(np.max(np.abs(tg.u_ff)))), (ctrl_name, rhs0)
        F_fd = fd_jacobian(lambda x: f(0.0, x), x_star, scale=scale[: x_star.size])
        assert F_fd.shape == F_ref.shape
        np.testing.assert_allclose(F_fd, F_ref, atol=2e-6 * np.max(np.abs(F_ref)), err_msg=ctrl_name)


# --------------------------------------------------------------------------------------------------
# double_well: K_P below α converges to the wrong equilibrium, above α to the target
# --------------------------------------------------------------------------------------------------


def test_double_well_low_gain_converges_to_wrong_equilibrium() -> None:
    system, syn = synthesized("double_well")
    sched_cfg = [{"t": 0.0, "theta_a": [0.5]}]
    results = {}
    for kp in (0.5, 8.0):
        rep = CL.certify(system, syn.coords, sched_cfg, {"k_p": kp, "k_d": 1.0}, samples=32)
        assert any("K_P > alpha I violated" in v for v in rep.violations) == (kp < 4.0)
        ctrl = build("pd_plus", {}, system, rep.schedule, rep.gains)
        x0 = np.array([-0.5, -0.5, 0.0, 0.0])  # at rest in the other well
        sol = solve_ivp(closed_loop(system, syn.coords, ctrl), (0.0, 80.0), x0, method="LSODA", rtol=1e-9, atol=1e-11)
        assert sol.success
        results[kp] = sol.y[:, -1]
    # K_P = 0.5: U_cl restricted to x1 = x2 has f'(x) = 16x³ − 3.5x − 0.25 = (x − 0.5)(16x² + 8x + 0.5): the
    # local minimum x = (−8 − √32)/32 = −0.4268 m traps the closed loop
    x_wrong = (-8.0 - np.sqrt(32.0)) / 32.0
    np.testing.assert_allclose(results[0.5][:2], [x_wrong, x_wrong], atol=1e-5)
    np.testing.assert_allclose(results[0.5][2:], 0.0, atol=1e-5)
    np.testing.assert_allclose(results[8.0][:2], [0.5, 0.5], atol=1e-5)
    np.testing.assert_allclose(results[8.0][2:], 0.0, atol=1e-5)


# --------------------------------------------------------------------------------------------------
# Lyapunov function of the PD+ (23)
# --------------------------------------------------------------------------------------------------


@pytest.mark.parametrize("name,step,q0,kp", [
    ("spring_mechanism", {"t": 0.0, "q_d": [0.9, -0.5]}, [0.5, -0.1], 30.0),
    ("double_well", {"t": 0.0, "theta_a": [0.3]}, [-0.6, -0.2], 8.0),
], ids=["spring_mechanism", "double_well"])
def test_pd_plus_lyapunov_never_increases(name: str, step: dict, q0: list, kp: float) -> None:
    """V = ½q̇ᵀMq̇ + U_cl never increases and V(t) + ∫(q̇ᵀDq̇ + θ̇ᵀK_Dθ̇) = V(0) (power balance).

    Tolerance: with rtol = 1e-10, atol = 1e-12 (DOP853) the balance holds to ~3e-10 (measured); asserted
    to 1e-8 |V(0) − V(T)|, and successive V may rise by at most that much.
    """
    system, syn = synthesized(name)
    n = system.n
    tg = CL.target(system, syn.coords, step)
    g = gains(system.m, kp=kp, kd=0.5)
    ctrl = build("pd_plus", {}, system, Schedule((tg,)), g)
    x0 = np.concatenate([q0, np.zeros(n), [0.0]])
    sol = solve_ivp(closed_loop(system, syn.coords, ctrl, dissipation=g), (0.0, 10.0), x0, method="DOP853",
                    rtol=1e-10, atol=1e-12, dense_output=True)
    assert sol.success
    ts = np.linspace(0.0, 10.0, 801)
    X = sol.sol(ts)

    def V(x: Array) -> float:
        q, qd = x[:n], x[n:2 * n]
        M = system.dynamics(q, qd).M
        return 0.5 * qd @ M @ qd + LY.shaped_potential(system, syn.coords, tg, g.K_P, q)

    Vs = np.array([V(X[:, k]) for k in range(ts.size)])
    W = X[-1]
    tol = 1e-8 * abs(Vs[0] - Vs[-1])
    assert Vs[0] - Vs[-1] > 0.1 * abs(Vs[0])  # the test moves: a real decrease
    assert np.max(np.diff(Vs)) <= tol
    np.testing.assert_allclose(Vs + W, Vs[0], atol=tol)


# --------------------------------------------------------------------------------------------------
# P-satI-D: the integral finds the feedforward without the model
# --------------------------------------------------------------------------------------------------


@pytest.mark.parametrize("name,step,q0,g", [
    ("double_well", {"t": 0.0, "theta_a": [0.3]}, [0.5, 0.5], gains(1, kp=8.0, kd=2.0, ki=8.0, gamma=1.0)),
    ("spring_mechanism", {"t": 0.0, "q_d": [0.9, -0.5]}, [0.8, -0.4], gains(2, kp=500.0, kd=20.0, ki=2000.0, gamma=1.0)),
    ("spring_mass_2dof", {"t": 0.0, "theta_a": [0.2]}, [0.0, 0.0], gains(1, kp=5.0, kd=2.0, ki=3.0, gamma=1.0)),
], ids=["double_well", "spring_mechanism", "spring_mass_2dof"])
def test_p_sati_d_integral_converges_to_feedforward(name: str, step: dict, q0: list, g: Gains) -> None:
    system, syn = synthesized(name)
    n, m = system.n, system.m
    tg = CL.target(system, syn.coords, step)
    assert np.max(np.abs(tg.u_ff)) > 0.1  # a potential to compensate
    lin = L.linearize(system, tg.q_d, tg.u_ff)
    assert L.spectral_abscissa(L.closed_loop_matrix(lin, g.K_P, g.K_D, g.K_I, g.gamma)) < 0
    # no model in the law: the controller must not read u_ff, q_d or θ_ud (replace them by NaN)
    blind = dataclasses.replace(tg, u_ff=np.full(m, np.nan), q_d=np.full(n, np.nan), theta_ud=np.full(n - min(n, m), np.nan))
    ctrl = build("p_sati_d", {}, system, Schedule((blind,)), g)
    np.testing.assert_array_equal(ctrl.z0, np.zeros(m))
    x0 = np.concatenate([q0, np.zeros(n), ctrl.z0])
    sol = solve_ivp(closed_loop(system, syn.coords, ctrl), (0.0, 120.0), x0, method="LSODA", rtol=1e-10, atol=1e-12)
    assert sol.success
    q, z = sol.y[:n, -1], sol.y[2 * n:, -1]
    np.testing.assert_allclose(g.K_I @ z / g.gamma, tg.u_ff, atol=1e-6 * max(1.0, np.max(np.abs(tg.u_ff))))
    np.testing.assert_allclose(syn.coords.y(q)[:m], tg.theta_ad, atol=1e-7)
    np.testing.assert_allclose(q, tg.q_d, atol=1e-6)


# --------------------------------------------------------------------------------------------------
# The laws at random states, limits, schedules, config
# --------------------------------------------------------------------------------------------------


def _two_targets() -> tuple[System, Any, Schedule]:
    system, syn = synthesized("cartesian_forces")
    sched = CL.schedule(system, syn.coords, [
        {"t": 0.0, "u": [2.0, 15.0], "q_guess": [0.5, 0.9, 0.6]},
        {"t": 1.5, "q_d": [0.6, 0.8, 0.5]},
    ])
    return system, syn, sched


def test_controller_formulas_at_random_states() -> None:
    system, syn, sched = _two_targets()
    g = Gains(K_P=np.array([[3.0, 0.5], [0.5, 2.0]]), K_D=np.diag([0.4, 0.7]), K_I=np.diag([2.0, 5.0]), gamma=2.5,
              k_P=11.0, k_D=0.3)
    pd = build("pd_plus", {}, system, sched, g)
    psid = build("p_sati_d", {}, system, sched, g)
    pdq = build("pd_plus_q", {}, system, sched, g)
    assert (pd.n_z, psid.n_z, pdq.n_z) == (0, 2, 0)
    rng = np.random.default_rng(7)
    for t in (0.0, 1.0, 1.5, 4.0):
        tg = sched.active(t)
        q, qd, z = rng.uniform(-1, 1, 3), rng.normal(size=3), rng.normal(size=2)
        meas = measure(system, syn.coords, t, q, qd)
        e = tg.theta_ad - meas.theta_a
        u, zd = pd(meas, z)
        np.testing.assert_allclose(u, tg.u_ff + g.K_P @ e - g.K_D @ meas.theta_a_dot, rtol=1e-13)
        assert zd.shape == (0,)
        u, zd = psid(meas, z)
        np.testing.assert_allclose(u, g.K_P @ e - g.K_D @ meas.theta_a_dot + g.K_I @ z / g.gamma, rtol=1e-13)
        np.testing.assert_allclose(zd, np.tanh(e), rtol=1e-15)
        q_ref = tg.q_requested if tg.q_requested is not None else tg.q_d
        ff = np.linalg.pinv(POT.actuation_matrix(system, q_ref)) @ POT.potential_gradient(system, q_ref)
        u, _ = pdq(meas, z)
        np.testing.assert_allclose(u, ff + meas.A.T @ (g.k_P * (q_ref - q) - g.k_D * qd), rtol=1e-12)
    # (25) at rest at the (equilibrium) q_d: u = A⁺(q_d)∇U(q_d), which holds it: A u = ∇U
    tg0 = sched.targets[0]
    u, _ = pdq(measure(system, syn.coords, 0.0, tg0.q_d, np.zeros(3)), np.zeros(0))
    gradU = POT.potential_gradient(system, tg0.q_d)
    np.testing.assert_allclose(POT.actuation_matrix(system, tg0.q_d) @ u, gradU, atol=1e-9 * np.max(np.abs(gradU)))
    np.testing.assert_allclose(u, tg0.u_ff, rtol=1e-8)  # = [J_h^{-T}∇U]_a at an equilibrium
    # ... and the sign: ∂L/∂q = −∇U at rest, so the feedforward is +A⁺∇U (gravity: nonzero)
    assert np.max(np.abs(u)) > 1.0
    # target 1 was requested off-equilibrium: "requested" uses that q, "equilibrium" the solved one
    tg1 = sched.targets[1]
    assert tg1.equilibrium_residual > 1e-3
    pdq_eq = build("pd_plus_q", {"reference": "equilibrium"}, system, sched, g)
    np.testing.assert_array_equal(pdq.q_d[1], tg1.q_requested)
    np.testing.assert_array_equal(pdq_eq.q_d[1], tg1.q_d)
    with pytest.raises(ValueError, match="reference"):
        build("pd_plus_q", {"reference": "other"}, system, sched, g)


def test_input_limits_clip_every_controller() -> None:
    system, syn, sched = _two_targets()
    g = gains(2, kp=50.0, kd=1.0, ki=10.0)
    cfg = {"u_min": [0.0, -1.0], "u_max": 3.0, "u": [5.0, -4.0]}
    rng = np.random.default_rng(8)
    for name in ("pd_plus", "p_sati_d", "pd_plus_q", "open_loop"):
        free = build(name, {k: v for k, v in cfg.items() if k == "u"}, system, sched, g)
        lim = build(name, cfg, system, sched, g)
        clipped_any = False
        for _ in range(20):
            meas = measure(system, syn.coords, rng.uniform(0, 3), rng.uniform(-1.5, 1.5, 3), rng.normal(size=3))
            z = rng.normal(size=free.n_z)
            u_free, zd_free = free(meas, z)
            u_lim, zd_lim = lim(meas, z)
            np.testing.assert_array_equal(u_lim, np.clip(u_free, [0.0, -1.0], [3.0, 3.0]))
            np.testing.assert_array_equal(zd_lim, zd_free)  # the integral is not altered
            clipped_any |= bool(np.any(u_lim != u_free))
        assert clipped_any
    with pytest.raises(ValueError, match="exceeds"):
        build("pd_plus", {"u_min": 2.0, "u_max": 1.0}, system, sched, g)


def test_open_loop_and_initial_integral_config() -> None:
    system, syn, sched = _two_targets()
    g = gains(2, kp=5.0, kd=1.0, ki=4.0, gamma=2.0)
    meas = lambda t: measure(system, syn.coords, t, np.zeros(3), np.zeros(3))  # noqa: E731
    const = build("open_loop", {"u": [1.0, 2.0]}, system, sched, g)
    np.testing.assert_array_equal(const(meas(7.0), np.zeros(0))[0], [1.0, 2.0])
    stepped = build("open_loop", {"steps": [{"t": 1.0, "u": [3.0, 4.0]}, {"t": 0.0, "u": [1.0, 2.0]}]}, system, sched, g)
    np.testing.assert_array_equal(stepped(meas(0.99), np.zeros(0))[0], [1.0, 2.0])
    np.testing.assert_array_equal(stepped(meas(1.0), np.zeros(0))[0], [3.0, 4.0])
    ff = build("open_loop", {}, system, sched, g)
    np.testing.assert_array_equal(ff(meas(0.0), np.zeros(0))[0], sched.targets[0].u_ff)
    np.testing.assert_array_equal(ff(meas(2.0), np.zeros(0))[0], sched.targets[1].u_ff)
    with pytest.raises(ValueError, match="either u or steps"):
        build("open_loop", {"u": [1.0, 2.0], "steps": [{"t": 0.0, "u": [1.0, 2.0]}]}, system, sched, g)
    # z0: "feedforward" starts the integral at the first holding input: (K_I/γ) z0 = u_ff
    c = build("p_sati_d", {"z0": "feedforward"}, system, sched, g)
    np.testing.assert_allclose(g.K_I @ c.z0 / g.gamma, sched.targets[0].u_ff, rtol=1e-14)
    np.testing.assert_array_equal(build("p_sati_d", {"z0": [0.5, -0.5]}, system, sched, g).z0, [0.5, -0.5])
    # controllers are immutable
    with pytest.raises(dataclasses.FrozenInstanceError):
        c.z0 = np.zeros(2)  # type: ignore[misc]
    with pytest.raises(ValueError):
        c.theta_ad[0, 0] = 1.0


def test_registry_lists_the_shipped_controllers() -> None:
    assert {"pd_plus", "p_sati_d", "pd_plus_q", "open_loop"} <= set(controllers())


def test_omegaconf_configs_are_accepted() -> None:
    """The lead passes hydra (OmegaConf) groups: schedule, gains and controller configs as DictConfig."""
    from omegaconf import OmegaConf

    system, syn = synthesized("spring_mass_2dof")
    cfg = OmegaConf.create({
        "schedule": [{"t": 0.0, "theta_a": [0.2]}, {"t": 1.0, "q_d": [0.1, "1/4"]}],
        "controller": {"name": "p_sati_d", "k_p": 5.0, "k_d": 1.0, "k_i": [2.0], "gamma": 1.0,
                       "u_min": [-10.0], "u_max": 10.0, "z0": [0.5]},
    })
    rep = CL.certify(system, syn.coords, cfg.schedule, cfg.controller, samples=8, refine=0)
    np.testing.assert_array_equal(rep.schedule.targets[1].q_requested, [0.1, 0.25])
    ctrl = build("p_sati_d", cfg.controller, system, rep.schedule, rep.gains)
    np.testing.assert_array_equal(ctrl.z0, [0.5])
    u, _ = ctrl(measure(system, syn.coords, 0.0, np.array([5.0, 0.0]), np.zeros(2)), ctrl.z0)
    assert u[0] == -10.0  # clipped: K_P θ̃ + (K_I/γ) z = 5 (0.2 − 5) + 2 · 0.5 = −23 < −10


def test_p_sati_d_integral_error_decays_at_the_quasi_static_rate() -> None:
    """Issue 8, item 4: on a linear system without gravity (u_ff = κ θ_ad small, so the error stays small and
    tanh linear), once the mechanical transient is over θ̃_a(t) ∝ exp(−λ t) with λ = k_I/(γ(k_P + κ))."""
    system, syn = synthesized("spring_mass_2dof", {"k1": 2.0, "c1": 3.0, "c2": 2.0, "gs": 0.0})
    g = gains(1, kp=5.0, kd=2.0, ki=0.03, gamma=1.0)
    tg = CL.target(system, syn.coords, {"t": 0.0, "theta_a": [0.01]})
    assert 0 < tg.u_ff[0] < 0.01
    lam = L.integral_rates(L.linearize(system, tg.q_d, tg.u_ff), g.K_P, g.K_I, g.gamma)[0][0]
    ctrl = build("p_sati_d", {}, system, Schedule((tg,)), g)
    t_eval = np.linspace(50.0, 400.0, 8)
    sol = solve_ivp(closed_loop(system, syn.coords, ctrl), (0.0, 400.0), np.zeros(2 * system.n + 1), method="LSODA",
                    rtol=1e-10, atol=1e-14, t_eval=t_eval)
    assert sol.success
    err = np.array([tg.theta_ad[0] - syn.coords.y(q)[0] for q in sol.y[:system.n].T])
    assert np.all(err > 0)  # one slow mode left, no sign change
    slope = -np.polyfit(t_eval, np.log(err), 1)[0]
    assert slope == pytest.approx(lam, rel=0.01)
    # the decay is not the bound's: κ > 0 makes it slower than k_I/(γ k_P)
    assert lam < 0.9 * L.rate_bound(g.K_P, g.K_I, g.gamma)

"""The implicit solver's Jacobian (issue 12 item 2): the model's ∂bias/∂q̇ and the structured closed-loop Jacobian
(``jacobian: analytic``) against forward differences of the whole right-hand side (``fd``, the oracle)."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from collocate.control.laws import controllers
from collocate.sim.closed_loop import ClosedLoop, PositionDerivatives, ThetaA
from collocate.sim.open_loop import integrate
from collocate.sim.simulation import simulate
from closed_loops import setup
from shipped_systems import load

RTOL = 1e-6


def _rel(a: np.ndarray, b: np.ndarray) -> float:
    return float(np.max(np.abs(a - b)) / np.max(np.abs(b)))


@pytest.mark.parametrize("name", ["soft_arm", "uniform_rod", "fluidic_rod"])
def test_bias_velocity_jacobian_matches_central_differences(name: str) -> None:
    """bias is quadratic in q̇ plus D q̇, so central differences are exact up to round-off: a sharp oracle."""
    system = load(name)
    rng = np.random.default_rng(7)
    lo, hi = system.domain[:, 0], system.domain[:, 1]
    for _ in range(3):
        q = lo + (hi - lo) * rng.uniform(0.2, 0.8, system.n)
        qd = rng.normal(size=system.n) * 0.3 * (hi - lo)
        Jv = system.bias_velocity_jacobian(q, qd)
        f = lambda v: system.dynamics(q, v).bias  # noqa: E731
        h = 1e-3 * np.max(np.abs(qd))
        Jc = np.stack([(f(qd + h * e) - f(qd - h * e)) / (2 * h) for e in np.eye(system.n)], axis=1)
        assert _rel(Jv, Jc) <= 1e-9
    assert load("pcc_soft").bias_velocity_jacobian is None  # nonlinear strain map: forward differences


def _central(loop: ClosedLoop, t: float, x: np.ndarray) -> np.ndarray:
    """Central differences of the whole right-hand side: the oracle (forward differences, ``jacobian: fd``, are
    themselves off by ~1e-6 relative in the q̇ columns here). Step 1e-4: the columns compared (q̇, z, y_o) enter
    quadratically (bias), linearly or through tanh, so the truncation error ~h² stays below the round-off
    ε|ẋ|/h that a step of 1e-6 would leave (measured 1e-6 relative)."""
    cols = []
    for j in range(x.size):
        h = 1e-4 * max(abs(x[j]), 1.0)
        xp, xm = x.copy(), x.copy()
        xp[j] += h
        xm[j] -= h
        cols.append((loop.rhs(t, xp) - loop.rhs(t, xm)) / (2 * h))
    return np.stack(cols, axis=1)


def _loops(name: str, controller: str, source: str, position: bool = False):  # noqa: ANN202
    steps = [{"t": 0.0, "u": [0.5, 0.2, 0.1]}, {"t": 0.5, "u": [0.1, 0.3, 0.2]}]
    if name == "soft_arm":  # eight tendons
        steps = [{"t": 0.0, "u": [2.0, 1.0, 0.5, 1.5, 0.2, 1.0, 0.3, 0.4]},
                 {"t": 0.5, "u": [0.5, 2.0, 1.0, 0.2, 1.5, 0.4, 0.6, 0.1]}]
    gains = {"k_p": 50.0, "k_d": 1.0, "k_i": 20.0, "gamma": 1.0}
    system, syn, report, ctrl = setup(name, steps, gains, controller)
    theta = ThetaA(system.m, source, syn.y, model_y=source == "online")
    analytic = ClosedLoop(system.dynamics, ctrl, system.n, system.m, theta, system.bias_velocity_jacobian,
                          PositionDerivatives.of(system) if position else None)
    plain = ClosedLoop(system.dynamics, ctrl, system.n, system.m, theta)  # ∂bias/∂q̇ by differences too
    return system, analytic, plain


@pytest.mark.parametrize("controller,source", [("p_sati_d", "dynamics"), ("p_sati_d", "online"),
                                               ("pd_plus", "y_fn"), ("pd_plus_q", "dynamics")])
def test_structured_jacobian_matches_forward_differences(controller: str, source: str) -> None:
    system, loop, plain = _loops("uniform_rod", controller, source)
    rng = np.random.default_rng(11)
    lo, hi = system.domain[:, 0], system.domain[:, 1]
    for t in (0.1, 0.7):
        q = lo + (hi - lo) * rng.uniform(0.3, 0.7, system.n)
        qd = rng.normal(size=system.n) * 0.05 * (hi - lo)
        z = rng.normal(size=loop.n_z) * 1e-3
        online = loop.theta_a.of_q(q) + 1e-4 * rng.normal(size=system.m) if loop.online else np.zeros(0)
        x = np.concatenate([q, qd, z, online])
        calls = loop.calls
        J = loop.jacobian_analytic(t, x)
        assert loop.calls - calls == system.n + 1  # the q columns and the base point; no q̇/z/y_o evaluations
        n = system.n
        np.testing.assert_array_equal(J[:, :n], loop.jacobian(t, x)[:, :n])  # the q columns: the same differences
        oracle = _central(loop, t, x)
        assert _rel(J[:, n:], oracle[:, n:]) <= RTOL
        # without the model's ∂bias/∂q̇: forward differences of the dynamics in q̇, accurate to ~√ε·|bias| only
        assert _rel(plain.jacobian_analytic(t, x)[:, n:], oracle[:, n:]) <= 1e-5


def test_structured_jacobian_of_a_rigid_system_uses_differences_of_the_dynamics_in_qdot() -> None:
    system, syn, report, ctrl = setup("spring_mechanism", [{"t": 0.0, "q_d": [0.9, -0.5]}],
                                      {"k_p": 200.0, "k_d": 10.0, "k_i": 200.0, "gamma": 1.0}, "p_sati_d",
                                      np.array([[0.2, 1.4], [-1.2, 0.0]]))
    assert system.bias_velocity_jacobian is None
    loop = ClosedLoop(system.dynamics, ctrl, system.n, system.m, ThetaA(system.m, "y_fn", syn.y))
    x = np.array([0.5, -0.3, 0.2, -0.1, 0.01, -0.02])
    calls = loop.calls
    J = loop.jacobian_analytic(0.2, x)
    assert loop.calls - calls == 2 * system.n + 1  # never more than fd's N + 1
    assert _rel(J[:, 2:], _central(loop, 0.2, x)[:, 2:]) <= 1e-5  # forward differences in q̇ (see above)


def test_analytic_and_fd_jacobians_give_the_same_closed_loop_run() -> None:
    """The Jacobian changes the Newton iterations only: the trajectories agree at the solver tolerance, and the
    analytic one spends fewer dynamics calls on Jacobians."""
    system, _, report, ctrl = setup("uniform_rod", [{"t": 0.0, "u": [0.5, 0.2, 0.1]}],
                                    {"k_p": 50.0, "k_d": 1.0, "k_i": 20.0, "gamma": 1.0}, "p_sati_d")
    base = {"rtol": 1e-8, "atol": 1e-10, "output_dt": 0.05}
    runs = {jac: simulate(system, ctrl, report.schedule, "model", None, system.reference, np.zeros(system.n), 0.5,
                          {**base, "jacobian": jac}, progress=False) for jac in ("analytic", "fd")}
    a, f = runs["analytic"], runs["fd"]
    assert a.status == f.status == "success"
    scale = np.max(np.abs(f.q)) + 1e-12
    assert np.max(np.abs(a.q - f.q)) <= 1e-5 * scale
    assert a.jac_fev < f.jac_fev and a.dynamics_calls == 1 + a.nfev + a.jac_fev


@pytest.mark.parametrize("controller,cfg", [("p_sati_d", {}), ("p_sati_d", {"anti_windup": "clamp"}),
                                            ("pd_plus", {}), ("pd_plus_q", {}), ("open_loop", {"u": [0.3, 0.2, 0.1]})])
def test_controller_derivatives_match_central_differences_of_the_law(controller: str, cfg: dict) -> None:
    """Each shipped law's ``derivatives`` (exact, clip slopes included) against the simulator's fallback, the
    central differences of the law alone; the clamp anti-windup has none (its gate is differenced)."""
    steps = [{"t": 0.0, "u": [0.5, 0.2, 0.1]}]
    system, syn, report, _ = setup("uniform_rod", steps, {"k_p": 50.0, "k_d": 1.0, "k_i": 20.0, "gamma": 1.0},
                                   controller)
    ctrl = controllers()[controller](cfg, system, report.schedule, report.gains)
    theta = ThetaA(system.m, "online", syn.y)
    exact = ClosedLoop(system.dynamics, ctrl, system.n, system.m, theta)
    # the same law without ``derivatives``: the closed loop falls back to differencing it
    plain = ClosedLoop(system.dynamics, lambda meas, z: ctrl(meas, z), system.n, system.m, theta)
    plain.n_z = exact.n_z
    plain.i_o, plain.size = exact.i_o, exact.size
    rng = np.random.default_rng(2)
    q = system.reference + 0.02 * rng.normal(size=system.n)
    x = np.concatenate([q, 0.1 * rng.normal(size=system.n), 0.01 * rng.normal(size=exact.n_z),
                        theta.of_q(q) + 0.002 * rng.normal(size=system.m)])
    ev = exact.evaluate(0.1, x)
    got = exact._controller_columns(ev, x, exact._law_derivatives(ev, x))
    want = plain._controller_columns(ev, x, plain._law_derivatives(ev, x))
    has = getattr(ctrl, "derivatives", None)
    if cfg.get("anti_windup") == "clamp":
        assert has(ev.meas, x[exact.i_z:exact.i_o]) is None
    else:
        assert has(ev.meas, x[exact.i_z:exact.i_o]) is not None
    for g, w in zip(got, want):
        np.testing.assert_allclose(g, w, rtol=1e-6, atol=1e-6 * max(1.0, float(np.max(np.abs(w), initial=0.0))))


def _cvode_or_bdf(method: str, monkeypatch: pytest.MonkeyPatch | None = None):  # noqa: ANN202
    system, syn, report, ctrl = setup("uniform_rod", [{"t": 0.0, "u": [0.5, 0.2, 0.1]}, {"t": 0.3, "u": [0.1, 0.3, 0.2]}],
                                      {"k_p": 50.0, "k_d": 1.0, "k_i": 20.0, "gamma": 1.0}, "p_sati_d")
    return simulate(system, ctrl, report.schedule, "model", None, system.reference, np.zeros(system.n), 0.6,
                    {"method": method, "rtol": 1e-8, "atol": 1e-10, "output_dt": 0.05}, progress=False)


def test_cvode_agrees_with_scipy_bdf() -> None:
    pytest.importorskip("sksundae")
    a, b = _cvode_or_bdf("CVODE"), _cvode_or_bdf("BDF")
    assert a.status == b.status == "success" and a.message == "reached t_end"
    np.testing.assert_array_equal(a.t, b.t)
    assert np.max(np.abs(a.q - b.q)) <= 1e-5 * np.max(np.abs(b.q))
    assert a.dynamics_calls == 1 + a.nfev + a.jac_fev and a.njev >= 1


def test_cvode_without_scikit_sundae_falls_back_to_bdf_and_says_so(monkeypatch: pytest.MonkeyPatch) -> None:
    import collocate.sim.cvode as CV

    monkeypatch.setattr(CV, "available", lambda: False)
    r, b = _cvode_or_bdf("CVODE"), _cvode_or_bdf("BDF")
    assert r.status == "success" and "scikit-sundae is not installed" in r.message and "used BDF" in r.message
    np.testing.assert_array_equal(r.q, b.q)


@pytest.mark.parametrize("name", ["uniform_rod", "soft_arm"])
@pytest.mark.parametrize("controller,source", [("pd_plus", "dynamics"), ("p_sati_d", "dynamics"),
                                               ("p_sati_d", "online"), ("pd_plus_q", "dynamics"),
                                               ("open_loop", "dynamics")])
def test_closed_form_q_columns_match_differences_of_the_whole_right_hand_side(name: str, controller: str,
                                                                              source: str) -> None:
    """With the model's ∂(M q̈ + bias)/∂q and ∂A/∂q (``PositionDerivatives``) and the law's q and A parts, every
    column of the analytic Jacobian is closed form (one dynamics call), for (23), (24) (θ_a from the model's y or
    online), (25) and the open loop. Oracles of the q columns: for the q̈ rows, differences of
    A(q)u(q) − bias(q, q̇) − M(q) q̈₀ at the base point's q̈₀, whose q-derivative is M ∂q̈/∂q (no solve with M: the
    soft arm's M is ill-conditioned enough that differences of q̈ itself carry ~1e-6 of round-off); for the z and
    y_o rows, differences of ẋ. The other columns are those of the difference path (same formulas, one solve)."""
    system, loop, _ = _loops(name, controller, source, position=True)
    assert loop.position is not None
    differenced = ClosedLoop(loop.dynamics, loop.controller, loop.n, loop.m, loop.theta_a, loop.bias_velocity_jacobian)
    n = system.n
    rng = np.random.default_rng(13)
    lo, hi = system.domain[:, 0], system.domain[:, 1]
    for t in (0.1, 0.7):
        q = lo + (hi - lo) * rng.uniform(0.3, 0.7, n)
        qd = rng.normal(size=n) * 0.05 * (hi - lo)
        z = rng.normal(size=loop.n_z) * 1e-3
        online = loop.theta_a.of_q(q) + 1e-4 * rng.normal(size=system.m) if loop.online else np.zeros(0)
        x = np.concatenate([q, qd, z, online])
        calls = loop.calls
        J = loop.jacobian_analytic(t, x)
        assert loop.calls - calls == 1  # the base point only
        ev = loop.evaluate(t, x)
        qdd0 = ev.xdot[n:2 * n]

        def residual(xp: np.ndarray) -> np.ndarray:
            e = loop.evaluate(t, xp)
            return np.concatenate([e.A @ e.u - e.bias - e.M @ qdd0, e.xdot[2 * n:]])

        cols = []
        for j in range(n):
            e = np.zeros(x.size)
            e[j] = 1e-4 * max(abs(x[j]), 1.0)  # small: no input limit (clip kink) within the stencil
            f = [residual(x + k * e) for k in (2, 1, -1, -2)]
            cols.append((-f[0] + 8 * f[1] - 8 * f[2] + f[3]) / (12 * e[j]))
        oracle = np.stack(cols, axis=1)
        assert _rel(ev.M @ J[n:2 * n, :n], oracle[:n]) <= RTOL
        if J.shape[0] > 2 * n:
            assert _rel(J[2 * n:, :n], oracle[n:]) <= RTOL
        np.testing.assert_allclose(J[:, n:], differenced.jacobian_analytic(t, x)[:, n:], rtol=0,
                                   atol=1e-10 * np.max(np.abs(J[:, n:])))


def test_q_columns_fall_back_to_differences_without_the_law_s_or_the_model_s_q_derivatives() -> None:
    """A law without q/A parts (clamp anti-windup: no derivatives at all), a θ_a read through y_fn, or a model
    without ``inverse_dynamics_jacobian`` keep the forward differences in q (n + 1 dynamics calls)."""
    system, syn, report, _ = setup("uniform_rod", [{"t": 0.0, "u": [0.5, 0.2, 0.1]}],
                                   {"k_p": 50.0, "k_d": 1.0, "k_i": 20.0, "gamma": 1.0}, "p_sati_d")
    clamp = controllers()["p_sati_d"]({"anti_windup": "clamp"}, system, report.schedule, report.gains)
    plain = controllers()["p_sati_d"]({}, system, report.schedule, report.gains)
    pos = PositionDerivatives.of(system)
    x = np.concatenate([system.reference + 0.01, 0.1 * np.ones(system.n), 0.01 * np.ones(system.m)])
    for ctrl, source, p in ((clamp, "dynamics", pos), (plain, "y_fn", pos), (plain, "dynamics", None)):
        loop = ClosedLoop(system.dynamics, ctrl, system.n, system.m, ThetaA(system.m, source, syn.y),
                          system.bias_velocity_jacobian, p)
        calls = loop.calls
        J = loop.jacobian_analytic(0.1, x)
        assert loop.calls - calls == system.n + 1
        np.testing.assert_array_equal(J[:, :system.n], loop.jacobian(0.1, x)[:, :system.n])
    assert PositionDerivatives.of(load("spring_mechanism")) is None


def test_open_loop_inputs_of_time_only_get_closed_form_q_columns() -> None:
    """``integrate(time_only=True)``: u(t) has zero derivatives, so every Jacobian costs one dynamics call; the
    trajectory is the one of the differenced Jacobian to the solver's tolerance."""
    system = load("uniform_rod")
    u = np.array([0.5, 0.2, 0.1])
    runs = {flag: integrate(system, lambda t, q, qd: u, system.reference, np.zeros(system.n), (0.0, 0.3),
                            rtol=1e-8, atol=1e-10, time_only=flag) for flag in (False, True)}
    closed, differenced = runs[True], runs[False]
    assert closed.status == differenced.status == "success"
    assert closed.jac_fev == closed.njev and differenced.jac_fev == (system.n + 1) * differenced.njev
    assert np.max(np.abs(closed.q - differenced.q)) <= 1e-5 * np.max(np.abs(differenced.q))

"""Physical input bounds (tendons only pull), their intersection with the controllers' own limits, the
P-satI-D's conditional-integration anti-windup and the saturation report of a run."""

from __future__ import annotations

from functools import lru_cache
from typing import Any

import numpy as np
import pytest

from collocate.control.laws import controllers
from collocate.theory.coordinates import synthesize
from collocate.theory.integrability import check_system
from collocate.sim.metrics import compute_metrics, saturation_metrics
from collocate.sim.simulation import simulate
from collocate.core.system import ModelError, System
from collocate.models.registry import build_system
from closed_loops import ONE_DOF, certify
from shipped_systems import load

Array = np.ndarray



@lru_cache(maxsize=None)
def one_dof(bounds: tuple | None = None) -> tuple[System, Any]:
    cfg = dict(ONE_DOF) if bounds is None else {**ONE_DOF, "input_bounds": [list(bounds)]}
    system = build_system(cfg)
    return system, synthesize(system, check_system(system)).coords


def run(system: System, syn: Any, steps: list[dict], ctrl_name: str, ctrl_cfg: dict, gains_cfg: dict,
        t_end: float) -> Any:
    report = certify(system, syn, steps, gains_cfg, samples=8)
    ctrl = controllers()[ctrl_name](ctrl_cfg, system, report.schedule, report.gains)
    res = simulate(system, ctrl, report.schedule, "closed_form", syn.y, system.reference, np.zeros(system.n),
                   t_end, {"rtol": 1e-9, "atol": 1e-11, "output_dt": 0.01}, progress=False)
    assert res.status == "success", res.message
    return res, report


def test_soft_models_carry_the_actuators_physical_bounds() -> None:
    arm = load("soft_arm")
    assert arm.input_bounds.shape == (8, 2)
    np.testing.assert_array_equal(arm.input_bounds, [[0.0, np.inf]] * 8)  # tendons only pull
    rod = load("fluidic_rod")
    np.testing.assert_array_equal(rod.input_bounds, [[-np.inf, np.inf]] * rod.m)  # chambers: unbounded
    custom = build_system({**ONE_DOF, "input_bounds": [[None, 2.5]]})
    np.testing.assert_array_equal(custom.input_bounds, [[-np.inf, 2.5]])
    assert build_system(ONE_DOF).input_bounds is None
    with pytest.raises(ModelError, match=r"input_bounds\[0\].*lower ≤ upper"):
        build_system({**ONE_DOF, "input_bounds": [[3.0, 1.0]]})
    with pytest.raises(ModelError, match="list of 1 pairs"):
        build_system({**ONE_DOF, "input_bounds": [[0, 1], [0, 1]]})


def test_a_chamber_can_be_given_limits_and_a_tendon_keeps_pulling() -> None:
    from collocate.soft.routing import build_actuator

    tendon = build_actuator({"type": "tendon", "routing": {"kind": "straight", "offset": [0.0, 0.01]}}, 1.0, 0)
    chamber = build_actuator({"type": "chamber", "area": 1e-5, "u_min": -1e4, "u_max": 2e5,
                              "routing": {"kind": "straight", "offset": [0.0, 0.01]}}, 1.0, 1)
    assert tendon.bounds == (0.0, np.inf) and chamber.bounds == (-1e4, 2e5)


@pytest.mark.parametrize("name", ["p_sati_d", "pd_plus", "pd_plus_q", "open_loop"])
def test_every_controller_intersects_its_limits_with_the_models(name: str) -> None:
    """Step down to θ_ad = −1 (holding force −1 N) on a model with u ≥ 0: the input is clipped at 0 by
    every controller; with respect_actuator_limits=false it goes negative; u_max still applies."""
    system, syn = one_dof((0.0, None))
    steps = [{"t": 0.0, "theta_a": [-1.0]}]
    g = {"k_p": 20.0, "k_d": 5.0, "k_i": 10.0}
    base = {"u": [-1.0]} if name == "open_loop" else {}
    bounded, _ = run(system, syn, steps, name, {**base}, g, 1.0)
    assert np.min(bounded.u) == 0.0 and np.all(bounded.saturated[1:, 0] == 1)
    np.testing.assert_array_equal(bounded.u_lower, [0.0])
    free, _ = run(system, syn, steps, name, {**base, "respect_actuator_limits": False}, g, 1.0)
    assert np.min(free.u) < -0.5 and free.saturated is not None and not free.saturated.any()
    assert np.all(np.isneginf(free.u_lower))
    both, _ = run(system, syn, [{"t": 0.0, "theta_a": [1.0]}], name,
                  {"u": [3.0]} if name == "open_loop" else {"u_max": 0.5}, g, 1.0)
    assert np.max(both.u) <= (0.5 if name != "open_loop" else np.inf) and np.min(both.u) >= 0.0
    with pytest.raises(ValueError, match="respect_actuator_limits=false"):
        controllers()[name]({**base, "u_max": -1.0}, system, _.schedule, _.gains)


def test_clamp_anti_windup_bounds_the_integral_and_reduces_the_overshoot() -> None:
    """P-satI-D on the mass-spring with u ≤ 1.2 N and a step to θ_ad = 1 (holding force 1 N): while u is at
    its limit, the paper's law (none) keeps integrating tanh(θ̃_a), its integral term (K_I/γ) z winds up past
    the limit (measured 1.67 N) and θ_a overshoots by 0.29; conditional integration (clamp) keeps the
    integral term below the limit (1.0 N) and overshoots by 0.05; both settle at the target."""
    system, syn = one_dof(None)
    steps = [{"t": 0.0, "theta_a": [1.0]}]
    g = {"k_p": 5.0, "k_d": 1.0, "k_i": 2.0, "gamma": 1.0}
    out = {}
    for mode in ("none", "clamp"):
        r, rep = run(system, syn, steps, "p_sati_d", {"u_max": 1.2, "anti_windup": mode}, g, 60.0)
        out[mode] = r
        assert np.max(r.u) <= 1.2 and r.saturated.any()
        assert abs(r.theta_a[-1, 0] - 1.0) < 1e-4  # both reach the set point
        np.testing.assert_allclose(2.0 * r.z[-1, 0], 1.0, rtol=1e-4)  # the integral holds u_ff = k θ_ad = 1 N
    ov = {k: float(np.max(r.theta_a[:, 0]) - 1.0) for k, r in out.items()}
    u_int = {k: 2.0 * float(np.max(r.z[:, 0])) for k, r in out.items()}  # peak (K_I/γ) z
    assert ov["none"] > 0.2 and ov["clamp"] < 0.25 * ov["none"], ov
    assert u_int["none"] > 1.5 and u_int["clamp"] <= 1.2, u_int
    assert np.sum(out["clamp"].saturated) < np.sum(out["none"].saturated)
    # anti-windup is off by default: the paper's law
    r_default, _ = run(system, syn, steps, "p_sati_d", {"u_max": 1.2}, g, 60.0)
    np.testing.assert_array_equal(r_default.z, out["none"].z)
    with pytest.raises(ValueError, match="anti_windup"):
        controllers()["p_sati_d"]({"anti_windup": "back"}, system, rep.schedule, rep.gains)


def test_saturation_durations_match_a_hand_computation() -> None:
    """Open loop u = −1 on [0, 0.5), +2 on [0.5, 1.2), −0.5 on [1.2, 2] with u ≥ 0: saturated on [0, 0.5) and
    [1.2, 2]: 0.5 + 0.8 = 1.3 s in 2 stretches, first at 0, last at 2 (the final sample)."""
    system, syn = one_dof((0.0, None))
    steps = [{"t": 0.0, "u": [-1.0]}, {"t": 0.5, "u": [2.0]}, {"t": 1.2, "u": [-0.5]}]
    r, rep = run(system, syn, [{"t": 0.0, "theta_a": [0.0]}], "open_loop", {"steps": steps}, {"k_p": 1.0, "k_d": 1.0}, 2.0)
    met = compute_metrics(r, rep.schedule, system)["saturation"]["u1"]
    assert met["intervals"] == 2 and met["first"] == 0.0 and met["last"] == 2.0
    assert met["time"] == pytest.approx(1.3, abs=1e-12)
    np.testing.assert_array_equal(r.u[r.saturated[:, 0] == 1], 0.0)
    # synthetic, uneven samples: held from 0 (0.1 s), 0.3 (0.3 s) and 0.6 (0.4 s); input 2 never saturated
    t = np.array([0.0, 0.1, 0.3, 0.6, 1.0])
    s = np.array([[1, 0], [0, 0], [1, 0], [1, 0], [0, 0]])
    sm = saturation_metrics(t, s)
    assert sm["u1"] == {"time": pytest.approx(0.1 + 0.3 + 0.4), "first": 0.0, "last": 0.6, "intervals": 2}
    assert sm["u2"]["time"] == 0.0 and sm["u2"]["intervals"] == 0 and np.isnan(sm["u2"]["first"])


def test_apply_gives_np_clip_values_bit_for_bit() -> None:
    """InputLimits.apply is np.maximum / np.minimum (cheaper inside the right-hand side): the values of np.clip,
    signed zeros at ties and NaN included, for lower only, upper only and both."""
    from collocate.control.laws.shared import InputLimits

    u = np.array([-0.0, 0.0, np.nan, -3.0, 2.0, 0.5, -0.0, 1.0])
    lo = np.array([0.0, -0.0, 0.0, -1.0, -1.0, 0.0, 0.0, 1.0])
    hi = np.array([np.inf, 0.0, 1.0, 1.0, 1.0, -0.0 + 1.0, -0.0, 1.0])
    for lower, upper in ((lo, None), (None, hi), (lo, hi)):
        got, want = InputLimits(lower, upper).apply(u), np.clip(u, lower, upper)
        assert np.array_equal(got, want, equal_nan=True)
        assert np.array_equal(np.signbit(got), np.signbit(want))
    assert InputLimits(None, None).apply(u) is u

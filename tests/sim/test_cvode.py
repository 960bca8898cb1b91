"""The CVODE driver (:mod:`collocate.sim.cvode`): a segment as one ``solve`` call (no progress bar) and stepped stop by
stop (a bar to move) give the same run, bit for bit, also when the run stops on the model's validity."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from collocate.sim import cvode as CV
from collocate.sim.simulation import simulate
from closed_loops import setup

pytest.importorskip("sksundae")

FIELDS = ("t", "q", "qdot", "z", "u", "theta_a")
COUNTS = ("status", "message", "t_reached", "steps", "nfev", "njev", "nlu", "jac_fev", "dynamics_calls", "restarts")


def _run(system, report, ctrl, progress: bool, jacobian: str = "analytic"):  # noqa: ANN001, ANN202
    return simulate(system, ctrl, report.schedule, "model", None, system.reference, np.zeros(system.n), 0.6,
                    {"method": "CVODE", "rtol": 1e-8, "atol": 1e-10, "output_dt": 0.05, "jacobian": jacobian},
                    progress=progress)


@pytest.fixture(scope="module")
def rod():  # noqa: ANN201
    system, _, report, ctrl = setup("uniform_rod", [{"t": 0.0, "u": [0.5, 0.2, 0.1]}, {"t": 0.3, "u": [0.1, 0.3, 0.2]}],
                                    {"k_p": 50.0, "k_d": 1.0, "k_i": 20.0, "gamma": 1.0}, "p_sati_d")
    return system, report, ctrl


def _same(a, b) -> None:  # noqa: ANN001
    for f in FIELDS:
        np.testing.assert_array_equal(getattr(a, f), getattr(b, f), err_msg=f)
    for f in COUNTS:
        assert getattr(a, f) == getattr(b, f), f


def _counting(monkeypatch: pytest.MonkeyPatch) -> dict[str, int]:
    calls = {"whole": 0, "stops": 0}
    for name, key in (("_whole_segment", "whole"), ("_stop_by_stop", "stops")):
        f = getattr(CV, name)

        def counted(*a, _f=f, _k=key, **k):  # noqa: ANN002, ANN003, ANN202
            calls[_k] += 1
            return _f(*a, **k)

        monkeypatch.setattr(CV, name, counted)
    return calls


@pytest.mark.parametrize("jacobian", ["analytic", "fd"])
def test_one_solve_per_segment_equals_stepping_stop_by_stop(rod, monkeypatch: pytest.MonkeyPatch,
                                                            jacobian: str) -> None:
    system, report, ctrl = rod
    calls = _counting(monkeypatch)
    fast = _run(system, report, ctrl, progress=False, jacobian=jacobian)
    assert calls == {"whole": 2, "stops": 0}  # both segments (0–0.3, 0.3–0.6 s) in one call each
    stepped = _run(system, report, ctrl, progress=True, jacobian=jacobian)  # a bar to move: stop by stop
    assert calls == {"whole": 2, "stops": 2}
    assert fast.status == "success" and fast.t.size == 13 and fast.steps == 12
    _same(fast, stepped)


@pytest.mark.parametrize("how", ["valid_state", "nan_dynamics"])
def test_a_segment_that_stops_is_redone_stop_by_stop(rod, monkeypatch: pytest.MonkeyPatch, how: str) -> None:
    """A state outside the model's validity (found after the whole-segment try) or a non-finite right-hand side
    (:class:`Stop` inside the try) discards the try, its evaluations uncounted; the stop-by-stop pass stores the
    samples before the stop and says where, as it always did."""
    system, report, ctrl = rod
    ref = _run(system, report, ctrl, progress=False)
    k0 = int(np.argmax(ref.t >= 0.4))  # the second segment (0.3–0.6 s)
    # a coordinate and a bound that the run first passes at a sample k in the second segment
    j, sign, k = next((j, sign, k0 + int(np.argmax(sign * ref.q[k0:, j] > np.max(sign * ref.q[:k0, j]))))
                      for j in range(system.n) for sign in (1.0, -1.0)
                      if np.any(sign * ref.q[k0:, j] > np.max(sign * ref.q[:k0, j])))
    bound = 0.5 * (np.max(sign * ref.q[:k, j]) + sign * ref.q[k, j])
    if how == "valid_state":
        watched = dataclasses.replace(system, valid_state=lambda q: bool(sign * q[j] < bound))
    else:
        def dynamics(q, qd, _d=system.dynamics):  # noqa: ANN001, ANN202
            d = _d(q, qd)
            return d if sign * q[j] < bound else d._replace(bias=np.full_like(d.bias, np.nan))
        watched = dataclasses.replace(system, dynamics=dynamics)
    calls = _counting(monkeypatch)
    fast = _run(watched, report, ctrl, progress=False)
    assert calls == {"whole": 2, "stops": 1}
    stepped = _run(watched, report, ctrl, progress=True)
    if how == "valid_state":
        assert fast.status == "invalid" and f"at t = {ref.t[k]:.6g} s" in fast.message
        np.testing.assert_array_equal(fast.t, ref.t[:k])
        np.testing.assert_array_equal(fast.q, ref.q[:k])
    else:  # stopped between the samples k - 1 and k
        assert fast.status == "nan" and fast.t.size == k and fast.t_reached == ref.t[k - 1]
        np.testing.assert_array_equal(fast.q, ref.q[:k])
    _same(fast, stepped)

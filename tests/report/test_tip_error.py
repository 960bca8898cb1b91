"""Tip errors against both references, the crossing time of two runs, and the tip-error figure, on
hand-made runs whose answers are known."""

from __future__ import annotations

import math
from types import SimpleNamespace
from typing import Any

import numpy as np
import pytest

from collocate.control.contract import Schedule
from collocate.sim.metrics import crossing_times, tip_errors
from collocate.report.plots import figure_tip_error


def pose(q: np.ndarray) -> np.ndarray:
    """Tip pose with the tip at q[:3] (a stand-in for a soft model's forward kinematics)."""
    T = np.eye(4)
    T[:3, 3] = np.asarray(q, dtype=float)[:3]
    return T


SYSTEM = SimpleNamespace(name="toy", extras={}, tip_pose=pose)
# window 0: equilibrium tip at 0, requested at (10, 0, 0); window 1 the same
SCHEDULE = Schedule((SimpleNamespace(t_start=0.0, q_d=np.zeros(3), q_requested=np.array([10.0, 0, 0])),
                     SimpleNamespace(t_start=1.0, q_d=np.zeros(3), q_requested=np.array([10.0, 0, 0]))))
T = np.round(np.arange(21) * 0.1, 12)
IDX = (T >= 1.0).astype(int)


def run(x: np.ndarray) -> Any:
    return SimpleNamespace(t=T, target_index=IDX, tip=np.stack([x, 0 * x, 0 * x], 1), target_times=np.array([0.0, 1.0]))


# run A: x = 1 − 0.5 τ in window 0 (τ = t − t_i), 0.1 in window 1; run B: 0.75, then 0.2
A = run(np.where(IDX == 0, 1.0 - 0.5 * T, 0.1))
B = run(np.where(IDX == 0, 0.75, 0.2))


def test_tip_errors_against_both_references() -> None:
    e = tip_errors(A, SCHEDULE, SYSTEM)
    np.testing.assert_allclose(e["equilibrium"], np.abs(A.tip[:, 0]))
    np.testing.assert_allclose(e["requested"], 10.0 - A.tip[:, 0])
    assert tip_errors(A, SCHEDULE, SimpleNamespace(name="x", extras={}, tip_pose=None)) is None


def test_crossing_time_is_the_last_time_the_error_falls_below_the_baselines() -> None:
    """Window 0, against the equilibrium: |1 − 0.5τ| < 0.75 from τ = 0.5 on; against the requested tip
    9 + 0.5τ > 9.25 from τ = 0.5 to the window's end: never below at the end (NaN). Window 1: 0.1 < 0.2
    throughout (0), 9.9 > 9.8 throughout (NaN)."""
    c = crossing_times(A, B, SCHEDULE, SYSTEM)
    assert c["window_0"]["equilibrium"] == pytest.approx(0.5, abs=1e-12)
    assert math.isnan(c["window_0"]["requested"])
    assert c["window_1"]["equilibrium"] == 0.0 and math.isnan(c["window_1"]["requested"])
    # swapped roles: B falls below A for good nowhere against the equilibrium, from the start against q_d
    s = crossing_times(B, A, SCHEDULE, SYSTEM)
    assert math.isnan(s["window_0"]["equilibrium"]) and s["window_1"]["requested"] == 0.0
    # runs on different grids are not compared
    other = SimpleNamespace(**{**vars(B), "t": T + 0.05})
    assert all(math.isnan(v) for w in crossing_times(A, other, SCHEDULE, SYSTEM).values() for v in w.values())


def test_tip_error_figure_has_both_references_of_every_run_on_a_log_axis() -> None:
    fig = figure_tip_error([("a", A), ("b", B)], SCHEDULE, SYSTEM)
    ax = fig.axes[0]
    assert ax.get_yscale() == "log"
    lines = [ln for ln in ax.get_lines() if ln.get_label() and not ln.get_label().startswith("_")]
    assert sorted(ln.get_label() for ln in lines) == sorted(
        [f"{r} vs {n}" for r in "ab" for n in (r"eq($\theta_{ad}$)", "$q_d$")])
    assert {ln.get_linestyle() for ln in lines} == {"-", "--"}
    steps = [ln for ln in ax.get_lines() if ln.get_linestyle() == ":"]
    assert [float(ln.get_xdata()[0]) for ln in steps] == [1.0]  # the target step is marked
    assert figure_tip_error([("a", A)], SCHEDULE, SimpleNamespace(name="x", extras={}, tip_pose=None)) is None

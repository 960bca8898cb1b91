"""Adversarial settings must never turn an indecisive test into a "yes" (issue 7).

Item 1: a finite-difference step that cannot resolve the coordinates (1e-8 on r ≈ 4e7, 0, NaN, inf)
made every difference zero and the symmetry test of eq. (4) passed, so Example 2 (satellite, not
collocated) was reported COLLOCATED.
"""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path
from typing import Callable

import numpy as np
import pytest

from collocate.theory.fd_symmetry import symmetry_test
from collocate.theory.integrability import check_system
from collocate.core.numeric import EPS, fd_jacobian_with_error, fd_step_floor
from collocate.core.settings import ConfigError
from collocate.stages.check import check_from_config
from collocate.core.system import System
from cli_runner import EXE, collocate



def numeric_system(A: Callable[[np.ndarray], np.ndarray], domain: list[list[float]], m: int) -> System:
    """A system known only numerically (as a soft model is): the finite differences decide eq. (4)."""
    n = len(domain)
    dom = np.asarray(domain, float)
    return System(
        name="adversarial", description="adversarial", coordinates=tuple(f"q{i + 1}" for i in range(n)),
        n_inputs=m, domain=dom, reference=dom.mean(axis=1), actuation_matrix=A,
    )


def satellite_like() -> System:
    """Example 2's A(q) = [[1, 0], [0, r]] on r ∈ [6.6e6, 5e7]: column 2 fails eq. (4) with residual −1."""
    return numeric_system(lambda q: np.array([[1.0, 0.0], [0.0, q[0]]]), [[6.6e6, 5.0e7], [-3.1416, 3.1416]], 2)


def test_cli_tiny_fd_step_does_not_make_the_satellite_collocated(tmp_path):
    res = collocate("check", "system=satellite", "check.method=numeric", "check.fd_step=1e-8", cwd=tmp_path)
    assert res.returncode == 3, (res.stdout, res.stderr)
    assert ": COLLOCATED" not in res.stdout and ("NOT COLLOCATED" in res.stdout or "UNDECIDED" in res.stdout)


def test_cli_zero_fd_step_is_a_configuration_error(tmp_path):
    res = collocate("check", "system=satellite", "check.method=numeric", "check.fd_step=0", cwd=tmp_path)
    assert res.returncode == 2, (res.stdout, res.stderr)
    assert "check.fd_step" in res.stderr and len(res.stderr.strip().splitlines()) <= 2


@pytest.mark.parametrize("step", [0.0, -1e-3, float("nan"), float("inf"), [1e-3, 0.0]])
def test_non_positive_or_non_finite_fd_step_is_rejected(config, step):
    cfg = config("system=satellite", "check.method=numeric")
    cfg["check"]["fd_step"] = step
    with pytest.raises(ConfigError, match=r"check\.fd_step: .*positive and finite"):
        check_from_config(cfg, satellite_like())


@pytest.mark.parametrize("step", [1e-8, 1e-12, 1e-300, 5e-324])
def test_tiny_step_never_yields_collocated(step):
    res = check_system(satellite_like(), method="numeric", samples=16, fd_step=step)
    assert not res.collocated
    assert not res.columns[1].integrable
    assert res.columns[0].integrable  # the constant column stays decided


def test_step_is_raised_to_the_floor_that_resolves_the_coordinate():
    x = np.array([4.2e7])
    J, err = fd_jacobian_with_error(lambda v: np.array([v[0] ** 2 / 4.2e7]), x, 1e-12)
    assert J[0, 0] == pytest.approx(2.0, rel=1e-3)  # the step 1e-12 alone gives exactly 0 (x + h == x)
    assert fd_step_floor(x, 0.0)[0] == pytest.approx(1e3 * EPS * 4.2e7)


def test_nan_differences_are_undecided_never_symmetric():
    J = np.zeros((3, 2, 2))
    J[1, 0, 1] = np.nan
    t = symmetry_test(J, np.zeros_like(J), np.zeros((3, 2)), np.ones(2))
    assert not t.decisive and not t.symmetric and "not finite" in t.undecided_reason


def test_all_zero_differences_of_a_varying_column_are_undecided():
    J = np.zeros((3, 2, 2))
    values = np.array([[0.0, 1.0], [0.0, 2.0], [0.0, 3.0]])  # the column changes between samples
    t = symmetry_test(J, np.zeros_like(J), np.zeros((3, 2)), np.ones(2), values=values)
    assert not t.decisive and not t.symmetric
    constant = symmetry_test(J, np.zeros_like(J), np.zeros((3, 2)), np.ones(2), values=np.ones((3, 2)))
    assert constant.decisive and constant.symmetric  # a constant column is a gradient: zero J is exact


def test_tolerance_larger_than_the_derivatives_is_undecided():
    # An asymmetry of 1 hidden under an error estimate of 10: the test could not see it.
    J = np.tile(np.array([[0.0, 0.0], [1.0, 0.0]]), (4, 1, 1))
    t = symmetry_test(J, np.full_like(J, 10.0), np.zeros((4, 2)), np.ones(2))
    assert t.worst_ratio <= 1.0 and not t.decisive and not t.symmetric


def test_nan_differences_give_an_undecided_column_not_collocated():
    # A column that is NaN outside the domain [0, 1]² (outside the model's validity), probed there by
    # a large step: never "integrable".
    def A(q: np.ndarray) -> np.ndarray:
        return np.array([[1.0], [np.nan if q[0] > 1.0 else 0.0]])

    res = check_system(numeric_system(A, [[0.0, 1.0], [0.0, 1.0]], 1), method="auto", samples=16, fd_step=0.5)
    assert not res.collocated
    assert res.undecided_columns == (0,) and res.columns[0].decided_by == "undecided"
    assert any("could not be decided" in r for r in res.reasons)


def test_default_step_still_decides_the_satellite_and_a_gradient():
    assert not check_system(satellite_like(), method="numeric", samples=16).collocated
    grad = numeric_system(lambda q: np.array([[np.cos(q[0]) * q[1]], [np.sin(q[0])]]), [[0.0, 1.0], [0.0, 2.0]], 1)
    res = check_system(grad, method="numeric", samples=16)
    assert res.collocated and res.columns[0].decided_by == "numeric"


def test_non_finite_actuation_matrix_in_the_domain_is_a_model_error():
    from collocate.core.system import ModelError

    def A(q: np.ndarray) -> np.ndarray:
        return np.array([[1.0], [np.nan if q[0] > 0.5 else 0.0]])

    with pytest.raises(ModelError, match="not finite at q"):
        check_system(numeric_system(A, [[0.0, 1.0], [0.0, 1.0]], 1), samples=16)


# ------------------------------------------------------------------------------ item 8: reproducible bytes


def _synthesize_bytes(tmp: Path, tag: str, hash_seed: str) -> dict[str, bytes]:
    cwd = tmp / tag  # same relative output folder in each run: the resolved config is the same
    cwd.mkdir()
    out = cwd / "outputs" / "spring_mechanism" / "default"
    env = {**os.environ, "MPLBACKEND": "Agg", "PYTHONHASHSEED": hash_seed}
    res = subprocess.run([*EXE, "synthesize", "system=spring_mechanism"], cwd=cwd,
                         capture_output=True, text=True, env=env, timeout=600)
    assert res.returncode == 0, res.stderr
    return {name: (out / name).read_bytes() for name in ("model.h5", "check.h5", "synthesize.h5")}


@pytest.mark.slow  # three CLI runs, one of them beside two CPU hogs: ≈ 20 s
def test_synthesize_is_byte_identical_across_hash_seeds_and_cpu_load(tmp_path):
    # det J_h = 0 used to be solved within 0.25 s or not, depending on load, and the outcome (and
    # "after 1.34 s" notes) were stored. Now what is attempted is decided by size, never by time.
    first = _synthesize_bytes(tmp_path, "a", "0")
    hogs = [subprocess.Popen([sys.executable, "-c", "while True: pass"]) for _ in range(2)]
    try:
        loaded = _synthesize_bytes(tmp_path, "b", "4242")
    finally:
        for hog in hogs:
            hog.kill()
            hog.wait()
    again = _synthesize_bytes(tmp_path, "c", "17")
    for name in first:
        assert first[name] == loaded[name] == again[name], name
    # ...and the report item that used to depend on load is there every time (decided by structure).
    from collocate.artifacts.schema import read_artifact

    zeros = read_artifact(tmp_path / "b" / "outputs" / "spring_mechanism" / "default" / "synthesize.h5").data["det_J_h_zeros"]
    assert "q1 = 0" in zeros and "q1 = pi" in zeros


def test_no_wall_time_in_stored_notes(config, tmp_path):
    import re

    from collocate.stages import runner

    # The fallback note of the symbolic integration used to carry the seconds it took.
    results = runner.execute(config("system=no_closed_form"), "synthesize", tmp_path, force=True, every=False)
    notes = results[-1].artifact.data["notes"]
    assert any("quadrature" in note for note in notes)
    assert not any(re.search(r"\d\s*s\b", note) for note in notes), notes


def test_budget_that_runs_out_is_an_error_not_a_stored_outcome():
    import time as _time

    from collocate.core.parallel import BudgetExceeded, call_within_budget

    with pytest.raises(BudgetExceeded, match="slow step"):
        call_within_budget(_time.sleep, (5.0,), 0.2, "slow step")
    skipped = call_within_budget(_time.sleep, (5.0,), 0.0, "slow step")  # 0 s: deterministic "not attempted"
    assert skipped.status == "timeout"


# ------------------------------------------------------------------------------ item 10: vacuous results


@pytest.mark.parametrize(
    "stage, overrides, message",
    [
        ("check", ["system=spring_mechanism", "check.samples=0"], "check.samples: needs at least 1"),
        ("synthesize", ["system=spring_mechanism", "synthesize.samples=0"], "synthesize.samples: needs at least 1"),
        ("gains", ["system=double_well", "gains.samples=0", "gains.strict=true"], "gains.samples: the certificate needs"),
        ("simulate", ["system=double_well", "simulation.t_end=0"], "simulation.t_end: must be a positive"),
        ("simulate", ["system=double_well", "simulation.t_end=-1"], "simulation.t_end: must be a positive"),
    ],
)
def test_zero_samples_or_horizon_is_a_configuration_error(config, tmp_path, stage, overrides, message):
    from collocate.stages import runner

    with pytest.raises(ConfigError, match=message):
        runner.execute(config(*overrides), stage, tmp_path)


def test_synthesis_without_samples_is_never_verified():
    from collocate.theory.coordinates import synthesize

    sat = numeric_system(lambda q: np.eye(2), [[0.0, 1.0], [0.0, 1.0]], 2)
    syn = synthesize(sat, check_system(sat, samples=8), samples=0)
    assert not syn.verified


def test_cli_zero_horizon_exits_2(tmp_path):
    res = collocate("simulate", "system=double_well", "simulation.t_end=0", cwd=tmp_path)
    assert res.returncode == 2, (res.stdout, res.stderr)
    assert "simulation.t_end" in res.stderr and len(res.stderr.strip().splitlines()) <= 2


# ------------------------------------------------------------------------------ item 9: unverified synthesis


def test_unverified_synthesis_exits_5_and_gains_refuses_it(tmp_path):
    # θ_u = 2 x1 repeats the actuated coordinate: det J_h ≡ 0.
    syn = collocate("synthesize", "system=double_well", "synthesize.theta_u=[2*x1]", cwd=tmp_path)
    assert syn.returncode == 5, (syn.stdout, syn.stderr)
    assert "verified: NO" in syn.stdout
    gains = collocate("gains", "system=double_well", "synthesize.theta_u=[2*x1]", cwd=tmp_path)
    assert gains.returncode == 5, (gains.stdout, gains.stderr)
    assert "not verified" in gains.stderr and "LinAlgError" not in gains.stderr
    assert len(gains.stderr.strip().splitlines()) <= 2


def test_simulate_refuses_unverified_coordinates(config, tmp_path):
    from collocate.stages import runner
    from collocate.stages.synthesize import NotVerified

    from collocate.stages import simulate

    cfg = config("system=double_well", "synthesize.theta_u=[2*x1]")
    unverified = runner.execute(cfg, "synthesize", tmp_path)[-1].artifact
    assert not unverified.data["verified"]
    with pytest.raises(NotVerified, match="simulate: .* not verified"):
        simulate.run(cfg, {"synthesize": unverified, "gains": None})  # type: ignore[dict-item]


def test_nan_at_verification_samples_is_not_verified(config, tmp_path):
    # θ_u = sqrt(x2 − 1/2) is NaN on half the domain: max(0, nan) used to keep the residuals at 0 (or
    # the determinant raised "SVD did not converge"); a NaN must fail the verification.
    from collocate.stages import runner

    art = runner.execute(config("system=double_well", "synthesize.theta_u=['sqrt(x2-0.5)']"), "synthesize", tmp_path)[-1].artifact
    assert not art.data["verified"]
    assert any("not finite" in note for note in art.data["notes"])

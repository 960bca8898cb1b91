"""Unknown config keys fail fast: a typo in a stage or controller section is one line naming the allowed keys,
refused right after composition, before any model is built (the default system is the 15-DOF soft arm,
whose model alone takes tens of seconds: these tests take about a second)."""

from __future__ import annotations

from importlib.resources import files
from pathlib import Path

import pytest

from collocate.core.settings import ConfigError
from collocate.stages import runner
from collocate.stages.config_keys import SECTION_KEYS, SOLVER_KEYS, check_config, controller_keys, override_problem

CONF = Path(str(files("collocate.conf")))


def _options(group: str) -> list[str]:
    return sorted(p.stem for p in (CONF / group).glob("*.yaml"))


@pytest.mark.parametrize(
    "overrides",
    [()] + [(f"+experiment={e}",) for e in _options("experiment")] + [(f"+sensitivity={s}",) for s in _options("sensitivity")]
    + [(f"controller={c}",) for c in _options("controller")],
    ids=lambda o: o[0] if o else "default",
)
def test_every_shipped_composition_passes(config, overrides) -> None:
    check_config(config(*overrides))


def test_solver_keys_are_the_simulators_settings() -> None:
    from dataclasses import fields

    from collocate.sim.simulation import SolverSettings

    assert set(SOLVER_KEYS) == {f.name for f in fields(SolverSettings)}


def test_the_command_line_does_not_load_the_simulator_to_check_keys() -> None:
    """Checking keys is part of every command's start-up: it must not import the simulator (scipy's integrators)."""
    import subprocess
    import sys

    code = "import sys, collocate.stages.config_keys; print('collocate.sim.simulation' in sys.modules)"
    assert subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120).stdout.strip() == "False"


def test_every_key_of_the_root_config_is_described(config) -> None:
    """conf/config.yaml's stage sections hold exactly the described keys (a new setting must be described)."""
    cfg = config()
    for section, spec in SECTION_KEYS.items():
        assert set(cfg[section]) <= set(spec), section
    assert set(cfg["simulation"]["solver"]) <= set(SECTION_KEYS["simulation"]["solver"].keys or {})
    assert set(cfg["controller"]) == controller_keys()["p_sati_d"]


@pytest.mark.parametrize(
    "override, message",
    [
        ("+check.sampels=8", "check.sampels: unknown key (did you mean 'samples'?); check takes fd_step, method, samples, seed, symbolic_timeout"),
        ("+simulation.solver.rtl=1e-3", "simulation.solver.rtl: unknown key (did you mean 'rtol'?); simulation.solver takes atol,"),
        ("+controller.k_pp=1", "controller.k_pp: unknown key (did you mean 'k_p'?); controller takes anti_windup,"),
        ("+baselines.pd_plus_q.gamma=1", "baselines.pd_plus_q.gamma: unknown key; baselines.pd_plus_q takes k_d, k_d_q, k_p,"),
        ("+plot.unit={}", "plot.unit: unknown key (did you mean 'units'?); plot takes animation, units, window_length, workers"),
        ("check.samples=abc", "check.samples: expected int, got 'abc'"),
        ("check.method=magic", "check.method: 'magic' is not one of auto, symbolic, numeric"),
        ("simulation=3", "simulation: expected a mapping of"),
    ],
)
def test_an_unknown_key_or_a_wrong_kind_is_one_line(config, override, message) -> None:
    with pytest.raises(ConfigError) as info:
        check_config(config(override))
    assert message in str(info.value) and "\n" not in str(info.value), str(info.value)


def test_the_runner_refuses_before_building_any_model(config, tmp_path) -> None:
    out = tmp_path / "out"
    with pytest.raises(ConfigError, match="check.sampels: unknown key"):
        runner.execute(config("+check.sampels=8"), "check", out)  # the soft arm: no model is built
    assert not out.exists()


@pytest.mark.parametrize(
    "key, expected",
    [
        ("check.sampels", "check.sampels: unknown key"),
        ("simulation.solver.rtl", "simulation.solver.rtl: unknown key"),
        ("controller.k_pp", "controller.k_pp: unknown key"),
        ("baselines.pd_plus_q.k_pp", "baselines.pd_plus_q.k_pp: unknown key"),
        ("check.samples", None), ("simulation.solver.rtol", None), ("controller.k_i", None),
        ("plot.units.theta", None), ("system.bodies", None), ("output_dir", None), ("simulation.q0", None),
    ],
)
def test_command_line_keys(key, expected) -> None:
    problem = override_problem(key)
    assert (problem is None) if expected is None else (problem is not None and problem.startswith(expected)), problem

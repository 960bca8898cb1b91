"""An open loop on its own inputs (``controller=open_loop`` with ``u`` or ``steps``) runs without targets
and without the certificate: the gains stage is not run, the baselines (which regulate to targets) are
not simulated, and the simulate stage prints its wall time and step counts, which are never stored."""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pytest

from cli_runner import collocate
from collocate.artifacts.schema import read_artifact
from collocate.control.contract import Schedule
from collocate.control.laws import controllers
from collocate.core.settings import ConfigError
from collocate.stages import ORDER, required_stages, runner
from shipped_systems import load

TIMING = re.compile(r"simulate open_loop: [0-9.e+-]+ s simulated in [0-9.]+ s wall, (\d+) steps, \d+ f-evals")


def test_only_an_open_loop_on_its_own_inputs_leaves_the_gains_stage_out(config) -> None:
    own = config("system=double_well", "controller=open_loop", "controller.u=[0.5]")
    stepped = config("system=double_well", "controller=open_loop", "controller.steps=[{t: 0.0, u: [0.5]}]")
    assert required_stages(own, "plot") == required_stages(stepped, "plot") == \
        ("model", "check", "synthesize", "simulate", "plot")
    # the feedforward open loop and every regulator read the certified targets
    for cfg in (config("system=double_well", "controller=open_loop"), config("system=double_well")):
        assert required_stages(cfg, "plot") == ORDER
    assert required_stages(own, "gains") == ("model", "check", "synthesize", "gains")  # asked for: it runs


def test_open_loop_on_a_soft_rod_runs_without_targets_or_gains_stage(tmp_path: Path) -> None:
    res = collocate("run", "system=uniform_rod", "controller=open_loop", "controller.u=[1.0,0.0,0.0]",
                    "simulation.t_end=0.5", cwd=tmp_path, timeout=300)
    assert res.returncode == 0, res.stderr
    folders = sorted(p.parent for p in (tmp_path / "outputs" / "uniform_rod").glob("*/model.h5"))
    assert len(folders) == 1, folders  # one run, one results folder (outputs/<system>/<key>/)
    out = folders[0]
    assert not (out / "gains.h5").exists() and "[gains]" not in res.stdout
    assert "K_D" not in res.stdout + res.stderr and "P-satI-D" not in res.stdout + res.stderr
    sim = read_artifact(out / "simulate.h5", stage="simulate", system="uniform_rod")
    assert sim.data["labels"] == ["open_loop"] and "gains" not in sim.inputs
    run = sim.data["runs"]["open_loop"]
    assert run["status"] == "success" and np.allclose(np.asarray(run["u"]), [1.0, 0.0, 0.0])
    assert np.all(np.asarray(run["target_index"]) == -1) and np.all(np.isnan(run["theta_a_target"]))
    assert "baselines not simulated" in res.stdout
    steps = TIMING.search(res.stderr)
    assert steps and int(steps.group(1)) == int(run["steps"]) > 0  # the printed line has the step counts
    assert read_artifact(out / "plot.h5", stage="plot", system="uniform_rod").data["names"]


def test_open_loop_artifacts_are_byte_identical_on_rerun(config, tmp_path: Path) -> None:
    cfg = config("system=double_well", "controller=open_loop", "controller.steps=[{t: 0.0, u: [0.5]}, {t: 1.0, u: [-0.5]}]",
                 "simulation.t_end=2.0")
    for folder in ("a", "b"):
        results = runner.execute(cfg, "plot", tmp_path / folder, force=True)
        assert [r.stage for r in results] == ["model", "check", "synthesize", "simulate", "plot"]
    for stage in ("simulate", "plot"):
        assert (tmp_path / "a" / f"{stage}.h5").read_bytes() == (tmp_path / "b" / f"{stage}.h5").read_bytes()
    again = runner.execute(cfg, "simulate", tmp_path / "a")  # the upstream is reused without a gains input
    assert [r.recomputed for r in again] == [False, False, False, True]


def test_an_open_loop_without_inputs_or_targets_says_what_it_needs() -> None:
    system = load("double_well")
    with pytest.raises(ConfigError, match="give u or steps"):
        controllers()["open_loop"]({"name": "open_loop"}, system, Schedule(()), None)

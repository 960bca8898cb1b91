"""The factories' outlines (`collocate systems`): n, m and description read from a config equal those of
the system it builds, for every shipped and example system and with an actuation config."""

from __future__ import annotations

from importlib.resources import files
from pathlib import Path

import pytest
import yaml

from collocate.core.system import ModelError
from collocate.models.registry import SystemOutline, build_system, system_outline

ROOT = Path(__file__).resolve().parents[2]
SYSTEM_FILES = sorted([*(p for p in files("collocate.conf").joinpath("system").iterdir() if p.name.endswith(".yaml")),
                       *(ROOT / "examples" / "system").glob("*.yaml")], key=lambda p: p.name)


@pytest.mark.parametrize("path", SYSTEM_FILES, ids=lambda p: p.name)
def test_outline_is_what_the_built_system_says(path):
    cfg = yaml.safe_load(path.read_text())
    system = build_system(cfg)
    assert system_outline(cfg) == SystemOutline(system.n, system.m, system.description)


@pytest.mark.parametrize("actuation", ["helical_pair", "straight_triple"])
def test_outline_of_a_rod_with_another_actuation(actuation):
    cfg = yaml.safe_load(files("collocate.conf").joinpath("system", "soft_arm.yaml").read_text())
    act = yaml.safe_load(files("collocate.conf").joinpath("actuation", f"{actuation}.yaml").read_text())
    system = build_system(cfg, act)
    outline = system_outline(cfg, act)
    assert outline == SystemOutline(system.n, system.m, system.description)
    assert outline.n == 15 and actuation in outline.description


def test_outline_defaults_and_refusals():
    pcc = {"name": "p", "factory": "pcc", "bodies": 4,
           "domain": {"kappa": [-10.0, 10.0], "phi": ["-pi", "pi"], "delta_L": [-0.02, 0.02]}}
    assert system_outline(pcc) == SystemOutline(12, 3, build_system(pcc).description)
    with pytest.raises(ModelError, match="bodies must be a positive integer"):
        system_outline({**pcc, "bodies": 0})
    bad = {"name": "y", "coordinates": ["x", "z"], "actuation_matrix": [["1"], ["1", "2"]], "domain": {}}
    with pytest.raises(ModelError, match="ragged rows"):
        system_outline(bad)
    with pytest.raises(ModelError, match="'name'"):
        system_outline({"name": "../up", "coordinates": ["x"], "actuation_matrix": [["1"]], "domain": {}})

"""The Sec. VII sensitivity study (issue 8, deliverable 7): every named variant of ``conf/sensitivity/``
composes onto the default, builds, and changes exactly the factor it names."""

from __future__ import annotations

from importlib.resources import files
from pathlib import Path

import numpy as np
import pytest

from collocate.artifacts.schema import dump_config
from collocate.control.laws import LimitSettings, input_limits, physical_bounds
from collocate.models.registry import build_system

VARIANTS = sorted(p.stem for p in (Path(str(files("collocate.conf"))) / "sensitivity").glob("*.yaml"))
EXPECTED = {"baseline", "oblique_start_printed", "oblique_constant_offset", "helical_pitch_per_turn",
            "phi_u_bending_first", "hanging", "gamma_0p1", "gamma_0p05", "z0_feedforward", "tendons_pull",
            "inputs_unconstrained", "windows_30s"}


def _diff(a: object, b: object, path: str = "") -> set[str]:
    """Dotted top-level-and-below keys where two plain configs differ (lists compared whole)."""
    if isinstance(a, dict) and isinstance(b, dict):
        out: set[str] = set()
        for k in set(a) | set(b):
            out |= _diff(a.get(k), b.get(k), f"{path}.{k}" if path else str(k))
        return out
    return set() if a == b else {path}


def test_every_named_variant_is_shipped() -> None:
    assert set(VARIANTS) == EXPECTED


@pytest.mark.parametrize("name", VARIANTS)
def test_variant_composes_builds_and_changes_only_its_factor(name: str, config) -> None:
    default, cfg = config(), config(f"+sensitivity={name}")
    system = build_system(cfg["system"], cfg.get("actuation"))
    assert (system.n, system.m) == (15, 8)
    changed = _diff(default, cfg)
    acts = cfg["system"]["actuators"]
    expected = {
        "baseline": set(),
        "oblique_start_printed": {"system.actuators"},
        "oblique_constant_offset": {"system.actuators"},
        "helical_pitch_per_turn": {"system.actuators"},
        "phi_u_bending_first": {"system.name", "system.description", "system.strain"},
        "hanging": {"system.base.rpy_deg"},
        "gamma_0p1": {"controller.gamma"},
        "gamma_0p05": {"controller.gamma"},
        "z0_feedforward": {"controller.z0"},
        "windows_30s": {"system.experiment.t_end", "system.experiment.targets"},
    }
    if name in ("tendons_pull", "inputs_unconstrained"):  # explicit either way, whatever the default is
        pull = name == "tendons_pull"
        for ctrl in (cfg["controller"], cfg["baselines"]["pd_plus_q"]):
            assert ctrl["u_min"] == (0.0 if pull else None) and ctrl["respect_actuator_limits"] is pull
            # the limits the controller applies: u ≥ 0 on all eight tendons, or none at all
            settings = LimitSettings.parse(ctrl)
            limits = input_limits(settings, system.m, physical_bounds(settings, system))
            if pull:
                np.testing.assert_array_equal(limits.lower, np.zeros(8))
            else:
                assert limits.lower is None and limits.upper is None
        keys = {f"{c}.{k}" for c in ("controller", "baselines.pd_plus_q")
                for k in ("u_min", "u_max", "respect_actuator_limits")}
        assert changed <= keys and (pull or {"controller.respect_actuator_limits"} <= changed)
        return
    assert changed == expected[name]
    if name == "oblique_start_printed":
        assert {a["routing"].get("distance_start") for a in acts[:6]} == {0.0016}
        ratio = {round(a["routing"]["distance_end"] / a["routing"]["distance_start"], 12) for a in acts[:6]}
        assert ratio == {0.7, 0.4}  # parallel to the taper: R(L/2)/R(0) = 0.7, R(L)/R(0) = 0.4
    if name == "oblique_constant_offset":
        assert {(a["routing"]["distance_start"], a["routing"]["distance_end"]) for a in acts[:6]} == {(0.0016, 0.0016)}
    if name == "helical_pitch_per_turn":
        np.testing.assert_allclose([a["routing"]["pitch"] for a in acts[6:]], 0.4 / (2 * np.pi), rtol=1e-15)
    if name == "phi_u_bending_first":
        assert system.coordinates[8] == "s0_bend_y_P0"
    if name == "hanging":
        np.testing.assert_allclose(system.tip_pose(system.reference)[:3, 3], [0.0, 0.0, -0.4], atol=1e-12)
    if name == "windows_30s":
        assert [t["t"] for t in cfg["system"]["experiment"]["targets"]] == [0.0, 30.0, 60.0]
        assert [t["q_d"] for t in cfg["system"]["experiment"]["targets"]] == [
            t["q_d"] for t in default["system"]["experiment"]["targets"]]
    if name != "baseline":  # a different config: the runner does not reuse the default's artifacts for it
        assert dump_config(cfg) != dump_config(default)

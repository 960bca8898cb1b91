"""Each law's typed settings: parsed from its config section before any model exists, refused with the key."""

from __future__ import annotations

import pytest

from collocate.control.laws import (LimitSettings, OpenLoopSettings, PDPlusQSettings, PSatIDSettings, controllers)
from collocate.control.laws.open_loop import InputStep
from collocate.core.settings import ConfigError
from collocate.stages.config_keys import check_config


def test_every_shipped_law_registers_a_settings_parser() -> None:
    laws = controllers()
    expected = {"p_sati_d": PSatIDSettings, "pd_plus": LimitSettings, "pd_plus_q": PDPlusQSettings,
                "open_loop": OpenLoopSettings}
    for name, kind in expected.items():
        assert isinstance(laws[name].settings({}, "controller"), kind), name


def test_settings_are_typed_and_immutable() -> None:
    s = PSatIDSettings.parse({"z0": [1, "pi/2"], "u_min": 0, "anti_windup": "clamp", "anti_windup_band": 0.5})
    assert s.z0 == (1.0, pytest.approx(1.5707963267948966)) and s.limits.u_min == 0.0
    assert (s.anti_windup, s.anti_windup_band, s.limits.respect_actuator_limits) == ("clamp", 0.5, True)
    assert PSatIDSettings.parse({"z0": "feedforward"}).z0 == "feedforward"
    steps = OpenLoopSettings.parse({"steps": [{"t": 1.0, "u": [2.0]}, {"t": 0.0, "u": 1}]}).steps
    assert steps == (InputStep(0.0, 1.0), InputStep(1.0, (2.0,)))
    with pytest.raises(AttributeError):
        s.z0 = None  # type: ignore[misc]


@pytest.mark.parametrize(
    "cfg, message",
    [
        ({"name": "p_sati_d", "anti_windup": "back"}, "controller.anti_windup must be one of none, clamp"),
        ({"name": "p_sati_d", "z0": [1, "q1"]}, "z0"),
        ({"name": "p_sati_d", "anti_windup_band": -1}, "anti_windup_band must be > 0"),
        ({"name": "pd_plus_q", "reference": "desired"}, "reference must be 'requested' or 'equilibrium'"),
        ({"name": "pd_plus", "u_max": [1, "x"]}, "u_max"),
        ({"name": "pd_plus", "respect_actuator_limits": "yes"}, "respect_actuator_limits must be true or false"),
        ({"name": "open_loop", "u": [1], "steps": [{"t": 0, "u": [1]}]}, "either u or steps"),
        ({"name": "open_loop", "steps": [{"t": 1, "u": [1]}]}, "first step must start at t = 0"),
    ],
)
def test_a_bad_value_fails_at_the_config_check_before_any_model(cfg, message) -> None:
    """check_config runs right after composition; the section reaches only the law's settings parser."""
    with pytest.raises(ValueError, match=message):
        check_config({"controller": cfg})


def test_a_baseline_section_is_checked_under_its_own_path() -> None:
    with pytest.raises(ConfigError, match="baselines.q.respect_actuator_limits"):
        check_config({"controller": {"name": "pd_plus"},
                      "baselines": {"q": {"name": "pd_plus_q", "respect_actuator_limits": 1}}})

"""Units per coordinate (``experiment.units`` / ``plot.units``): one string per group, a list per coordinate,
q by name; the figures label one axis with a common unit and each line when the units are mixed."""

from __future__ import annotations

from pathlib import Path

import pytest

import collocate.report.plots as P
from collocate.core.settings import ConfigError
from collocate.report.units import DEFAULT_UNITS, config_units, resolve_units, unit_text
from test_plots import runs


def test_a_single_string_a_list_and_a_mapping_by_coordinate_name() -> None:
    one = resolve_units({"theta": "m", "q": "rad", "u": "N"}, ["x", "theta"], 1)
    assert (one.theta, one.q, one.u) == (("m",), ("rad", "rad"), ("N",))
    listed = resolve_units({"q": ["m", "rad"], "u": ["N"]}, ["x", "theta"], 1)
    assert listed.q == ("m", "rad") and listed.theta == (DEFAULT_UNITS["theta"],)
    named = resolve_units({"q": {"theta": "rad"}}, ["x", "theta"], 1)
    assert named.q == (DEFAULT_UNITS["q"], "rad")
    assert unit_text(listed.q) == "m, rad" and unit_text(one.q) == "rad"


@pytest.mark.parametrize(("spec", "message"), [
    ({"q": ["m"]}, "expected 2 unit strings"),
    ({"q": {"y": "m"}}, "unknown coordinate(s) ['y']"),
    ({"u": {"u1": "N"}}, "only for q"),
    ({"theta": 3}, "expected a unit string"),
    ({"angle": "rad"}, "unknown group(s) ['angle']"),
])
def test_malformed_units_are_refused_with_the_reason(spec: dict, message: str) -> None:
    with pytest.raises(ConfigError, match=message.replace("(", r"\(").replace(")", r"\)").replace("[", r"\[")):
        resolve_units(spec, ["x", "theta"], 1)


def test_plot_units_override_the_experiment_group_by_group() -> None:
    config = {"system": {"experiment": {"units": {"theta": "m", "q": ["m", "rad"]}}}, "plot": {"units": {"theta": "mm"}}}
    units = config_units(config, ["x", "theta"], 1)
    assert units.theta == ("mm",) and units.q == ("m", "rad")


def test_mixed_units_label_each_line_and_a_common_one_keeps_the_axis_label(tmp_path: Path) -> None:
    system, _, report, rs = runs()
    r = rs[0][1]
    mixed = P.figure_coordinates(r, report.schedule, "PD+", q_unit=["m", "rad"], q_names=["x", "theta"])
    q_axis = mixed.axes[len(mixed.axes) // 2]
    assert "see legend" in q_axis.get_ylabel()
    assert [t.get_text() for t in q_axis.get_legend().get_texts()] == ["x (m)", "theta (rad)"]
    # one unit given as a list draws the very same figure as the string (artifacts stay byte-identical)
    same = P.save_figure(P.figure_coordinates(r, report.schedule, "PD+", q_unit=["m", "m"]), tmp_path / "a")
    string = P.save_figure(P.figure_coordinates(r, report.schedule, "PD+", q_unit="m"), tmp_path / "b")
    assert [p.read_bytes() for p in same] == [p.read_bytes() for p in string]
    inputs = P.figure_inputs(rs, u_unit=["N m"])
    assert inputs.axes[0].get_ylabel() == "$u$ (N m)"

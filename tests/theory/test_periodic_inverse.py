"""h⁻¹ with angle coordinates (issue 10 item 13): a system's ``periodic:`` coordinates are wrapped into the
domain when h takes the same value there, and an answer outside the domain warns (DomainWarning)."""

from __future__ import annotations

import warnings

import numpy as np
import pytest

import collocate
from collocate.core.system import ModelError, parse_periodic
from collocate.stages import runner
from collocate.theory.coordinate_maps import Coordinates, DomainWarning


def _coords(y, dy, lo: float, hi: float, periodic=((0, 2 * np.pi),)) -> Coordinates:
    return Coordinates(n=1, n_y=1, n_a=1, reference=np.array([0.0]), scale=np.array([hi - lo]),
                       y_fn=lambda q: np.array([y(q[0])]), y_jac_fn=lambda q: np.array([[dy(q[0])]]),
                       domain=np.array([[lo, hi]]), periodic=periodic, names=("phi",))


def test_a_periodic_map_is_wrapped_into_the_domain_without_a_warning():
    c = _coords(np.sin, np.cos, -np.pi, np.pi)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        q = c.h_inverse(np.array([0.5]), np.array([100.0]))
    assert -np.pi <= q[0] < np.pi and np.sin(q[0]) == pytest.approx(0.5, abs=1e-10)


def test_a_wrapped_answer_still_outside_the_domain_warns():
    c = _coords(np.sin, np.cos, -np.pi / 2, np.pi / 2)  # the branch near 100 rad wraps to (π/2, 3π/2)
    with pytest.warns(DomainWarning, match=r"outside the model's domain .*: phi = 2\.6\d* \(domain \[-1\.5708, 1\.5708\]\)"):
        q = c.h_inverse(np.array([0.5]), np.array([32 * np.pi + 2.2]))
    assert np.sin(q[0]) == pytest.approx(0.5, abs=1e-10)


def test_no_wrap_where_h_is_not_periodic_and_a_warning_instead():
    c = _coords(lambda x: x, lambda x: 1.0, -np.pi, np.pi)  # θ = φ itself: 10 rad is 10 rad
    with pytest.warns(DomainWarning, match="phi = 10"):
        assert c.h_inverse(np.array([10.0]))[0] == pytest.approx(10.0)


def test_parse_periodic_names_or_periods():
    names = ("r", "phi", "psi")
    assert parse_periodic(["psi", "phi"], names, "w") == ((1, 2 * np.pi), (2, 2 * np.pi))
    assert parse_periodic({"phi": 3.0}, names, "w") == ((1, 3.0),)
    for bad, message in ((["x"], "'x' is not a coordinate"), (["phi", "phi"], "listed twice"),
                         ({"phi": -1}, "positive number"), ("phi", "a list of coordinate names")):
        with pytest.raises(ModelError, match=message):
            parse_periodic(bad, names, "w")


def test_spring_mechanism_declared_periodic_inverts_into_its_domain(tmp_path, config):
    """The issue's case: from a far guess Newton lands at angles ~100 rad, correct modulo 2π."""
    res = runner.execute(config("system=spring_mechanism", "+system.periodic=[q1,q2]"), "synthesize", tmp_path)
    view = collocate.open_artifact(res[-1].path)
    q = view.system.reference + np.array([0.2, -0.1])
    far = q + 2 * np.pi * np.array([17.0, -137.0]) + 0.05
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        back = view.h_inverse(view.h(q), far)
    np.testing.assert_allclose(back, q, atol=1e-9)
    plain = collocate.open_artifact(runner.execute(config("system=spring_mechanism"), "synthesize",
                                                   tmp_path / "plain")[-1].path)
    with pytest.warns(DomainWarning, match=r"outside the model's domain .*: q1 = "):
        plain.h_inverse(plain.h(q), far)


def test_the_cli_prints_collocates_warnings_as_one_line():
    from collocate.cli.output import formatwarning

    assert formatwarning(DomainWarning("q = h⁻¹(θ) lies outside\nx"), DomainWarning, "f.py", 3) == \
        "warning: q = h⁻¹(θ) lies outside\\nx\n"
    assert "f.py:3: UserWarning: other" in formatwarning(UserWarning("other"), UserWarning, "f.py", 3)

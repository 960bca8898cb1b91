"""The default Section VII run (soft arm, P-satI-D (24) against the q-space PD+ (25)), on a short horizon that
still visits all three targets: tendons only pull, the saturation report, both tip-error references."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from collocate import runner

T_END = 4.4  # s: all three targets of eq. (26) (steps at 2 and 4 s), the last one briefly


@pytest.fixture(scope="module")
def sec7(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Any]:
    from conftest import compose

    out = tmp_path_factory.mktemp("sec7")
    cfg = compose("gains.samples=16", f"simulation.t_end={T_END}")
    res = runner.execute(cfg, "plot", out)
    sim = next(r.artifact for r in res if r.artifact.stage == "simulate")
    return {"dir": Path(out), "simulate": sim, "metrics": json.loads((out / "metrics.json").read_text())}


@pytest.mark.slow
def test_no_tendon_input_is_ever_negative_by_default(sec7: dict[str, Any]) -> None:
    runs = sec7["simulate"].data["runs"]
    assert sorted(runs) == ["p_sati_d", "pd_plus_q"]
    for label, r in runs.items():
        assert r["status"] == "success", r["message"]
        assert np.min(r["u"]) >= 0.0, label
        np.testing.assert_array_equal(r["u_lower"], np.zeros(8))
        sat = np.asarray(r["saturated"], dtype=bool)
        assert sat.shape == r["u"].shape and sat.any(), label  # without the bound some tendon would push
        np.testing.assert_array_equal(r["u"][sat], 0.0)  # saturated at the lower bound: exactly zero tension
        met = sec7["metrics"][label]["saturation"]
        for j in range(8):
            dt = np.diff(r["t"])
            assert met[f"u{j + 1}"]["time"] == pytest.approx(float(np.sum(dt[sat[:-1, j]])), abs=1e-12)

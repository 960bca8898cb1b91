"""The default Section VII run (soft arm, P-satI-D (24) against the q-space PD+ (25)), on a short horizon that
still visits all three targets: tendons only pull, the saturation report, both tip-error references."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from collocate.stages import runner

T_END = 4.4  # s: all three targets of eq. (26) (steps at 2 and 4 s), the last one briefly


@pytest.fixture(scope="module")
def sec7(tmp_path_factory: pytest.TempPathFactory, config) -> dict[str, Any]:
    out = tmp_path_factory.mktemp("sec7")
    cfg = config("gains.samples=16", f"simulation.t_end={T_END}")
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


@pytest.mark.slow
def test_both_tip_references_crossing_and_the_tip_error_figure(sec7: dict[str, Any]) -> None:
    import collocate.report.text as report

    for ext in ("png", "pdf"):
        assert (sec7["dir"] / "figures" / f"tip_error.{ext}").stat().st_size > 1000
    met = sec7["metrics"]
    for label in ("p_sati_d", "pd_plus_q"):
        for i in range(3):
            w = met[label][f"window_{i}"]
            assert w["tip_error_ss"] > 0 and w["tip_error_ss_requested"] > 0
        assert met[label]["summary"]["tip_error_ss_requested_mean"] > 0
    cross = met["p_sati_d"]["crossing"]["pd_plus_q"]
    assert sorted(cross) == ["window_0", "window_1", "window_2"]
    for w in cross.values():
        assert set(w) == {"equilibrium", "requested"}
        assert all(v is None or 0.0 <= v <= 2.0 for v in w.values())
    text = report.summary(sec7["simulate"], sec7["dir"] / "simulate.h5")
    assert "tip vs eq(θ_ad) per window" in text and "tip vs q_d per window" in text
    row = next(ln for ln in text.splitlines() if ln.strip().startswith("p_sati_d "))
    assert row.rstrip().endswith("5.8e-05") or row.rstrip().endswith("5.80e-05")
    assert "p_sati_d tip error below pd_plus_q's from" in text and "saturated inputs" in text


def test_the_long_experiment_holds_the_same_three_targets_30_s_each(config) -> None:
    from collocate.stages.gains import targets_config

    short, long = targets_config(config()), targets_config(config("+experiment=soft_arm_long"))
    assert [s["t"] for s in long] == [0.0, 30.0, 60.0] and config("+experiment=soft_arm_long")["simulation"]["t_end"] == 90.0
    assert [s["q_d"] for s in long] == [s["q_d"] for s in short]  # read from the system, never copied
    assert config("+experiment=soft_arm_long")["system"]["experiment"]["t_end"] == 90.0  # the gains stage's horizon


@pytest.mark.slow
def test_the_long_experiment_runs_in_the_default_solver_and_shows_the_crossing(tmp_path: Path, config) -> None:
    """90 s of both controllers with BDF (no Radau retry needed); P-satI-D's tip error ends below PD+ in q's
    against the equilibrium with θ_ad in every 30-s window (measured 1.3e-3, 1.7e-4, 7.6e-4 m against
    2.3e-3, 2.5e-3, 5.8e-3 m)."""
    runner.execute(config("+experiment=soft_arm_long", "gains.samples=16"), "simulate", tmp_path)
    met = json.loads((tmp_path / "metrics.json").read_text())
    for label in ("p_sati_d", "pd_plus_q"):
        assert met[label]["status"] == "success" and met[label]["summary"]["t_reached"] == 90.0
        assert met[label]["solver"]["fallback_times"] == [] and met[label]["solver"]["restarts"] == 2
    cross = met["p_sati_d"]["crossing"]["pd_plus_q"]
    assert all(cross[f"window_{i}"]["equilibrium"] is not None for i in range(3))
    from collocate.artifacts.schema import read_artifact

    windows = read_artifact(tmp_path / "gains.h5", stage="gains").data["window"]
    np.testing.assert_array_equal(windows, [30.0, 30.0, 30.0])  # the certificate's windows: the last one too
    for i in range(3):
        assert met["p_sati_d"][f"window_{i}"]["tip_error_ss"] < met["pd_plus_q"][f"window_{i}"]["tip_error_ss"]


@pytest.mark.slow
def test_sweep_report_gives_both_tip_errors_the_slowest_mode_and_the_crossing(sec7: dict[str, Any], tmp_path: Path) -> None:
    """The sensitivity study's table (``collocate sweep-report``): per job both tip errors, the slowest
    quasi-static integral rate from gains.h5 and the crossing times, on the selected controller's row."""
    import shutil

    from collocate.artifacts.schema import read_artifact
    from collocate.report import sweep

    for variant in ("a", "b"):
        job = tmp_path / f"+sensitivity={variant}"
        job.mkdir()
        for name in ("gains.h5", "simulate.h5"):
            shutil.copy(sec7["dir"] / name, job / name)
    rows, keys = sweep.collect(tmp_path)
    assert keys == ["+sensitivity"] and [r["run"] for r in rows] == ["p_sati_d", "pd_plus_q"] * 2
    rates = read_artifact(sec7["dir"] / "gains.h5", stage="gains").data["integral_rates"]
    cross = sec7["metrics"]["p_sati_d"]["crossing"]["pd_plus_q"]
    expect = {ref: "/".join("—" if cross[f"window_{i}"][ref] is None else f"{cross[f'window_{i}'][ref]:.3g}"
                            for i in range(3)) for ref in ("equilibrium", "requested")}
    for primary, baseline in (rows[0:2], rows[2:4]):
        assert primary["slowest_rate"] == pytest.approx(float(np.min(rates)), rel=1e-15) and 0 < primary["slowest_rate"] < 0.8
        assert (primary["crossing_eq"], primary["crossing_req"]) == (expect["equilibrium"], expect["requested"])
        assert all(baseline.get(k) is None for k in sweep.JOB_KEYS)
        for r in (primary, baseline):
            assert r["tip_error_ss_mean"] > 0 and r["tip_error_ss_requested_mean"] > 0
    header = sweep.to_table(rows, keys).splitlines()[0].split()
    assert {"tip_error_ss_mean", "tip_error_ss_requested_mean", *sweep.JOB_KEYS} <= set(header)
    assert sweep.to_csv(rows, keys).splitlines()[0].endswith("slowest_rate,crossing_eq,crossing_req")

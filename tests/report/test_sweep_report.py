"""The sweep report's per-job columns (the Sec. VII sensitivity table): crossing times per window and the
slowest integral rate, without a gains artifact or a crossing."""

from __future__ import annotations

from pathlib import Path

from collocate.report import sweep


def test_crossing_per_window_against_the_first_baseline_with_never_as_a_dash() -> None:
    met = {"crossing": {"pd_plus_q": {"window_1": {"equilibrium": None, "requested": 0.5},
                                      "window_0": {"equilibrium": 1.23456, "requested": float("nan")}},
                        "zz_other": {"window_0": {"equilibrium": 9.0, "requested": 9.0}}}}
    assert sweep._crossing(met, "equilibrium") == "1.23/—"
    assert sweep._crossing(met, "requested") == "—/0.5"
    assert sweep._crossing({}, "equilibrium") is None and sweep._crossing({"crossing": {}}, "requested") is None


def test_no_gains_artifact_no_slowest_rate(tmp_path: Path) -> None:
    assert sweep._slowest_rate(tmp_path) is None


# --- issue 10 item 4: metric per system kind, unknown axes, baselines as their own series, one sweep a folder --

import pytest  # noqa: E402


def _row(run: str, k_p: float, tip: float | None, theta: float, baseline: bool, controller: str = "pd_plus") -> dict:
    return {"job": f"controller={controller},controller.k_p={k_p}", "run": run, "controller": controller,
            "controller.k_p": k_p, "tip_error_ss_mean": tip, "theta_error_ss_mean": theta, "u_peak": 3.0,
            "baseline": baseline, "units": {"theta": "rad", "q": "rad", "u": "N m"}}


def test_default_metric_is_the_tip_error_only_where_there_is_a_tip() -> None:
    rigid = [_row("pd_plus", 1.0, float("nan"), 0.1, False), _row("pd_plus_q", 1.0, None, 0.2, True)]
    soft = [_row("pd_plus", 1.0, 1e-3, 0.1, False)]
    assert sweep.default_metric(rigid) == "theta_error_ss_mean" and sweep.default_metric(soft) == "tip_error_ss_mean"
    assert sweep.plot_axes(rigid, ["controller.k_p"], None, None) == ("controller.k_p", "theta_error_ss_mean")
    assert sweep.metric_unit(rigid, "theta_error_ss_mean") == "rad" and sweep.metric_unit(rigid, "u_peak") == "N m"
    assert sweep.metric_unit(rigid, "tip_error_ss_mean") == "m"


@pytest.mark.parametrize("x, y, message", [
    ("bogus", None, "--x bogus: not a numeric swept key of this sweep; choose one of controller.k_p"),
    ("controller", None, "--x controller: not a numeric swept key"),
    (None, "foo", "--y foo: unknown metric; choose one of tip_error_ss_mean,"),
    (None, "tip_error_ss_mean", "--y tip_error_ss_mean: no run of this sweep has a value of it; choose one of "
                                "theta_error_ss_mean, u_peak"),
])
def test_unknown_axes_are_refused_with_the_valid_ones(x, y, message) -> None:
    rows = [_row("pd_plus", 1.0, None, 0.1, False), _row("pd_plus", 2.0, None, 0.05, False, "p_sati_d")]
    with pytest.raises(sweep.SweepError, match=message.replace("(", r"\(")):
        sweep.plot_axes(rows, ["controller", "controller.k_p"], x, y)


def test_baselines_are_their_own_series_not_tagged_with_the_controllers_settings() -> None:
    keys = ["controller", "controller.k_p"]
    rows = [_row(c, k, None, 0.1 * k, False, c) for c in ("pd_plus", "p_sati_d") for k in (1.0, 2.0)]
    rows += [_row("pd_plus_q", k, None, 0.7, True, c) for c in ("pd_plus", "p_sati_d") for k in (1.0, 2.0)]
    series: dict[str, list] = {}
    for r in sweep.plot_rows(rows, keys, "controller.k_p", "theta_error_ss_mean"):
        series.setdefault(r["series"], []).append(r["controller.k_p"])
    assert series == {"pd_plus, controller=pd_plus": [1.0, 2.0], "p_sati_d, controller=p_sati_d": [1.0, 2.0],
                      "pd_plus_q (baseline)": [1.0, 2.0]}  # one point per x: no zig-zag between controllers


def test_a_folder_with_two_sweeps_is_refused(tmp_path: Path) -> None:
    for job in ("controller.k_p=6", "controller.k_p=12", "system=satellite"):
        (tmp_path / job).mkdir()
        (tmp_path / job / "simulate.h5").write_bytes(b"")
    with pytest.raises(sweep.SweepError, match=r"holds 2 sweeps: 2 job\(s\) overriding controller.k_p .*"
                                               r"1 job\(s\) overriding system \(e.g. system=satellite\)"):
        sweep.collect(tmp_path)


def test_the_table_has_a_units_row_and_a_job_column() -> None:
    rows = [_row("pd_plus", 1.0, None, 0.1, False)]
    lines = sweep.to_table(rows, ["controller.k_p"]).splitlines()
    assert lines[0].split()[:2] == ["run", "controller.k_p"] and lines[0].split()[-1] == "job"
    assert lines[1].split() == ["(units)", "m", "m", "rad", "N", "m", "1/s", "s", "s"]
    assert lines[2].split()[-1] == "controller=pd_plus,controller.k_p=1.0"

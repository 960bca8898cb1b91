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

"""Issue 10, item 2: results are never clobbered. Runs with other settings land in other folders
(``outputs/<system>/<key>/``), the same settings replace their own results, the plot stage owns its figures,
each sweep gets its own folder, and ``collocate runs`` lists what exists."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from cli_runner import collocate

from collocate.artifacts.schema import read_artifact
from collocate.stages.folders import KEY_MAX, command_line_overrides, list_runs, output_folder, run_key, sweep_key

FAST = ("system=double_well", "gains.samples=16", "simulation.t_end=2")


def test_run_key_is_readable_sorted_sanitised_and_bounded(tmp_path: Path) -> None:
    assert run_key([]) == run_key(["system=pcc", "output_dir=x", "hydra.job.chdir=true", "actuation=wavy"]) == "default"
    assert run_key(["controller=pd_plus_q"]) == "controller=pd_plus_q"
    # videos beside the same figures (`make run`) and the cache's location do not make another folder
    assert run_key(["plot.animation.enabled=true", "plot.animation.fps=10", "cache=false"]) == "default"
    assert run_key(["plot.workers=1"]) == "default"  # how fast the figures are rendered, not what they hold
    assert run_key(["plot.window_length=2"]) == "plot.window_length=2"  # a sibling key of plot still does
    assert run_key(["controller.k_p=2500", "+experiment=soft_arm_long"]) == "controller.k_p=2500,experiment=soft_arm_long"
    assert run_key(["b=1", "a=2"]) == run_key(["a=2", "b=1"]) == "a=2,b=1"
    assert run_key(["targets=[{t: 0, theta_a: [0.5]}]"]) == "targets=_t_0,_theta_a_0.5_"
    assert run_key(["x=../../etc"]) != "x=../../etc" and "/" not in run_key(["x=../../etc"])
    long = run_key([f"controller.k_p={'1' * 200}"])
    assert len(long) <= KEY_MAX and long != run_key([f"controller.k_p={'1' * 199}"])
    assert run_key(["~controller.k_i"]) == "del-controller.k_i"
    cfg = {"system": {"name": "double_well"}}
    assert output_folder(cfg, tmp_path, "controller=pd_plus") == tmp_path / "double_well" / "controller=pd_plus"
    args = ("-m", "--config-dir", "conf", "system=a,b", "check.samples=8,16", "hydra/launcher=joblib")
    assert command_line_overrides(args) == ["system=a,b", "check.samples=8,16", "hydra/launcher=joblib"]
    assert sweep_key(args) == "check.samples=8,16,system=a,b"


def test_two_controllers_leave_both_results_and_a_rerun_replaces_its_own(tmp_path: Path) -> None:
    first = collocate("simulate", *FAST, "controller=pd_plus", cwd=tmp_path)
    assert first.returncode == 0, first.stdout + first.stderr
    second = collocate("simulate", *FAST, cwd=tmp_path)  # the default controller, p_sati_d
    assert second.returncode == 0, second.stdout + second.stderr
    a = tmp_path / "outputs/double_well/controller=pd_plus,gains.samples=16,simulation.t_end=2"
    b = tmp_path / "outputs/double_well/gains.samples=16,simulation.t_end=2"
    assert read_artifact(a / "simulate.h5").data["labels"][0] == "pd_plus"
    assert read_artifact(b / "simulate.h5").data["labels"][0] == "p_sati_d"
    before = (b / "simulate.h5").stat().st_ino, (b / "simulate.h5").read_bytes()
    again = collocate("simulate", *FAST, cwd=tmp_path)
    assert again.returncode == 0, again.stderr
    # the same settings: the same folder, its simulate.h5 replaced (a new file, byte-identical)
    assert (b / "simulate.h5").stat().st_ino != before[0] and (b / "simulate.h5").read_bytes() == before[1]
    assert read_artifact(a / "simulate.h5").data["labels"][0] == "pd_plus"  # untouched
    listing = collocate("runs", cwd=tmp_path)
    assert listing.returncode == 0
    rows = [line.split() for line in listing.stdout.splitlines()[1:]]
    assert ["double_well", "controller=pd_plus,gains.samples=16,simulation.t_end=2", "model", "check", "synthesize",
            "gains", "simulate", "ok"] in rows
    assert {e.key for e in list_runs(tmp_path / "outputs")} == {a.name, b.name}


def test_plot_owns_its_figures(tmp_path: Path) -> None:
    out = tmp_path / "shared"
    for controller in ("pd_plus", "p_sati_d"):
        res = collocate("run", *FAST, f"controller={controller}", f"output_dir={out}", cwd=tmp_path)
        assert res.returncode == 0, res.stdout + res.stderr
    names = {p.name for p in (out / "figures").iterdir()}
    assert names == {f"{n}" for n in read_artifact(out / "plot.h5").data["names"]}
    # the plot data as CSV tables (dvc's plots:), one column per controller, and the compact metrics
    for table in ("tip_error.csv", "theta_a.csv", "inputs.csv"):
        assert (out / "plots" / table).read_text().startswith("t,p_sati_d,pd_plus_q\n0,"), table
    summary = json.loads((out / "metrics_summary.json").read_text())
    assert summary["p_sati_d.success"] == 1.0 and summary["pd_plus_q.t_reached"] == 2.0
    assert all(isinstance(v, float) for v in summary.values()) and "p_sati_d.u_peak" in summary
    # the first run's figures of its own controller are gone, the second's are there
    assert any(n.startswith("fig7_coordinates_p_sati_d.") for n in names)
    assert not any(n.startswith("fig7_coordinates_pd_plus.") for n in names)


@pytest.mark.slow
def test_each_sweep_gets_its_own_folder(tmp_path: Path) -> None:
    for samples in ("8,16", "4,8"):
        res = collocate("check", "-m", "system=satellite", f"check.samples={samples}", cwd=tmp_path)
        assert res.returncode == 0, res.stderr
    sweeps = sorted(p.name for p in (tmp_path / "outputs/multirun").iterdir())
    assert sweeps == ["check.samples=4,8,system=satellite", "check.samples=8,16,system=satellite"]
    for sweep, jobs in zip(sweeps, (("4", "8"), ("8", "16"))):
        folder = tmp_path / "outputs/multirun" / sweep
        assert f"check.samples={jobs[0]},{jobs[1]}" in (folder / "multirun.yaml").read_text()
        assert sorted(p.name for p in folder.iterdir() if p.is_dir()) == sorted(
            f"check.samples={j},system=satellite" for j in jobs)

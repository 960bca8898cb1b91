"""``collocate sweep-report`` on a real sweep of a rigid system (issue 10 item 4): the default metric is
‖θ̃_a‖ (no tip), unknown axes exit 2 naming the valid ones, baselines are a series of their own."""

from __future__ import annotations

import csv

from cli_runner import collocate

FAST = ("system=double_well", "controller=pd_plus", "controller.k_d=1.0", "gains.samples=16", "simulation.t_end=4")


def test_sweep_report_of_a_rigid_sweep(tmp_path):
    res = collocate("simulate", "-m", *FAST, "controller.k_p=6,12", cwd=tmp_path)
    assert res.returncode == 0, res.stdout + res.stderr
    # each sweep its own folder, outputs/multirun/<sweep key>/
    (folder,) = (tmp_path / "outputs/multirun").iterdir()
    sweep = str(folder.relative_to(tmp_path))
    for args, message in ((("--x", "bogus"), "--x bogus: not a numeric swept key of this sweep; choose one of "
                                             "controller.k_p"),
                          (("--y", "foo"), "--y foo: unknown metric; choose one of"),
                          (("--y", "tip_error_ss_mean"), "no run of this sweep has a value of it")):
        bad = collocate("sweep-report", sweep, *args, cwd=tmp_path, timeout=120)
        assert bad.returncode == 2 and message in bad.stderr, (args, bad.stderr)
        assert not (tmp_path / sweep / "sweep_report.png").exists()
    rep = collocate("sweep-report", sweep, cwd=tmp_path, timeout=120)
    assert rep.returncode == 0, rep.stderr
    assert "theta_error_ss_mean against controller.k_p" in rep.stdout
    lines = rep.stdout.splitlines()
    assert lines[1].startswith("(units)") and lines[0].split()[-1] == "job"
    assert (tmp_path / sweep / "sweep_report.png").stat().st_size > 0
    with open(tmp_path / sweep / "sweep_report.csv", newline="") as fh:
        runs = [row["run"] for row in csv.DictReader(fh)]
    assert runs == ["pd_plus", "pd_plus_q"] * 2
    # a second sweep in the same folder, over another key: refused, not mixed in
    other = collocate("check", "-m", "system=satellite,tendon_finger", f"hydra.sweep.dir='{sweep}'",
                      cwd=tmp_path)
    assert other.returncode == 0, other.stderr
    (tmp_path / sweep / "system=satellite/simulate.h5").write_bytes(b"")  # as if simulated
    mixed = collocate("sweep-report", sweep, cwd=tmp_path, timeout=120)
    assert mixed.returncode == 2 and "holds 2 sweeps" in mixed.stderr, mixed.stderr

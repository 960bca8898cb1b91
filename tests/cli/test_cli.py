"""The command line end to end, in subprocesses (hydra owns sys.argv and the process)."""

from __future__ import annotations

import json

import pytest
from cli_runner import collocate

from collocate.stages.folders import run_key, sweep_key


def test_check_exit_codes(tmp_path):
    ok = collocate("check", "system=spring_mechanism", cwd=tmp_path)
    assert ok.returncode == 0, ok.stderr
    assert "COLLOCATED" in ok.stdout and (tmp_path / "outputs/spring_mechanism/default/check.h5").is_file()
    bad = collocate("check", "system=satellite", cwd=tmp_path)
    assert bad.returncode == 3, bad.stderr
    assert "NOT COLLOCATED" in bad.stdout and "(r, phi): -1" in bad.stdout
    syn = collocate("synthesize", "system=satellite", cwd=tmp_path)
    assert syn.returncode == 3 and "column(s) 2" in syn.stderr


@pytest.mark.parametrize(
    "args, message",
    [
        (["check", "system=no_such_system"], "Could not find 'system/no_such_system'"),
        (["check", "system=double_well", "check.samples=abc"], "check.samples: expected int"),
        (["check", "system=double_well", "check.method=magic"], "check.method: 'magic' is not one of"),
        (["check", "system=satellite", 'system.actuation_matrix=[["1","0"],["0","r.__class__"]]'],
         "pkg://collocate.conf/system/satellite.yaml: actuation_matrix[1][1]: attribute access"),
    ],
)
def test_usage_errors_exit_2_in_one_or_two_lines(tmp_path, args, message):
    res = collocate(*args, cwd=tmp_path)
    assert res.returncode == 2, (res.stdout, res.stderr)
    assert message in res.stderr
    if "Could not find" not in message:  # hydra's own message lists the options; ours are one line
        assert len(res.stderr.strip().splitlines()) <= 2 and "Traceback" not in res.stderr


def test_debug_flag_shows_traceback(tmp_path):
    res = collocate("--debug", "check", "system=double_well", "check.method=magic", cwd=tmp_path)
    assert res.returncode != 0 and "Traceback" in res.stderr


@pytest.mark.parametrize(
    "args, allowed",
    [
        (["check", "check.sampels=8"], "check takes fd_step, method, samples, seed, symbolic_timeout"),
        (["simulate", "simulation.solver.rtl=1e-3"], "simulation.solver takes atol, fallback, first_step, jacobian,"),
        (["gains", "controller.k_pp=1"], "controller takes anti_windup, anti_windup_band, auto_damping_ratio, auto_margin, auto_rate_fraction,"),
        (["check", "+check.sampels=8"], "check takes fd_step, method, samples, seed, symbolic_timeout"),  # after composition
        (["run", "-m", "check.sampels=8,16"], "check takes fd_step, method, samples, seed, symbolic_timeout"),
    ],
    ids=["key", "nested", "controller", "added", "sweep"],
)
def test_a_typo_in_a_stage_setting_fails_at_once_in_one_line(tmp_path, args, allowed):
    """The default system is the 15-DOF soft arm: the typo is refused before its model is built."""
    res = collocate(*args, cwd=tmp_path)
    assert res.returncode == 2, (res.stdout, res.stderr)
    lines = res.stderr.strip().splitlines()
    assert len(lines) == 1 and "unknown key" in lines[0] and allowed in lines[0], res.stderr
    assert not (tmp_path / "outputs").exists()


def test_a_typo_in_a_params_file_fails_before_the_model(tmp_path, config):
    import yaml

    cfg = config()
    cfg.pop("hydra", None)
    cfg["check"]["sampels"] = 8
    (tmp_path / "params.yaml").write_text(yaml.safe_dump(cfg, sort_keys=False))
    res = collocate("check", "--params", "params.yaml", cwd=tmp_path)
    assert res.returncode == 2 and res.stderr.strip() == (
        "error: check.sampels: unknown key (did you mean 'samples'?); check takes fd_step, method, samples, seed, "
        "symbolic_timeout"), res.stderr
    assert not (tmp_path / "outputs").exists()


def test_user_config_dir_and_malicious_expression(tmp_path):
    conf = tmp_path / "my_conf" / "system"
    conf.mkdir(parents=True)
    marker = tmp_path / "pwned"
    (conf / "evil.yaml").write_text(
        "name: evil\ncoordinates: [x]\nparameters: {}\n"
        f"actuation_matrix: [[\"__import__('os').system('touch {marker}')\"]]\n"
        "domain: {x: [0, 1]}\nreference: {x: 0.5}\n"
    )
    (conf / "mine.yaml").write_text(
        "name: mine\ndescription: a user system\ncoordinates: [x, z]\nparameters: {k: 2.0}\n"
        'actuation_matrix: [["k*z"], ["k*x"]]\ndomain: {x: [-1, 1], z: [-1, 1]}\nreference: {x: 0.0, z: 0.0}\n'
    )
    res = collocate("check", "--config-dir", str(tmp_path / "my_conf"), "system=evil", cwd=tmp_path)
    assert res.returncode == 2 and "evil.yaml" in res.stderr and "__import__" in res.stderr
    assert not marker.exists()
    res = collocate("synthesize", "--config-dir", str(tmp_path / "my_conf"), "system=mine", cwd=tmp_path)
    assert res.returncode == 0, res.stderr
    assert "y1 = k*x*z" in res.stdout  # g = k x z is the potential of (k z, k x)
    listing = collocate("systems", "--config-dir", str(tmp_path / "my_conf"), cwd=tmp_path)
    assert listing.returncode == 0
    assert any(line.split()[:3] == ["mine", "2", "1"] for line in listing.stdout.splitlines())


def test_systems_lists_every_shipped_system(tmp_path):
    res = collocate("systems", cwd=tmp_path)
    assert res.returncode == 0
    rows = {line.split()[0]: line.split()[1:3] for line in res.stdout.splitlines()[1:]}
    assert rows["satellite"] == ["2", "2"] and rows["tendon_finger"] == ["1", "2"] and rows["pcc"] == ["6", "3"]
    assert "cannot be built" not in res.stdout


def test_multirun_sweep_of_three_systems(tmp_path):
    res = collocate("check", "-m", "system=satellite,spring_mechanism,tendon_finger", cwd=tmp_path)
    assert res.returncode == 0, res.stderr  # a non-collocated job is a verdict, not a failure
    for name in ("satellite", "spring_mechanism", "tendon_finger"):
        assert (tmp_path / f"outputs/multirun/system=satellite,spring_mechanism,tendon_finger/system={name}/check.h5").is_file()
    assert res.stdout.count("NOT COLLOCATED") == 1


def test_cfg_job_prints_resolved_config(tmp_path):
    res = collocate("run", "system=pcc", "--cfg", "job", cwd=tmp_path)
    assert res.returncode == 0 and "factory: pcc" in res.stdout
    assert not (tmp_path / "outputs").exists()


def test_inspect_json_is_stable(tmp_path):
    assert collocate("run", "system=tendon_finger", cwd=tmp_path).returncode == 0
    res = collocate("inspect", "outputs/tendon_finger/default/synthesize.h5", "--json", cwd=tmp_path)
    assert res.returncode == 0
    doc = json.loads(res.stdout)
    assert set(doc) == {"format", "stage", "system", "verdict", "provenance", "data"}
    assert (doc["format"], doc["stage"], doc["system"], doc["verdict"]) == (1, "synthesize", "tendon_finger", True)
    assert set(doc["provenance"]) == {"schema", "schema_version", "package_version", "git_revision", "inputs"}
    assert set(doc["provenance"]["inputs"]) == {"model", "check"}
    assert doc["data"]["actuation"] == "over" and doc["data"]["method"] == "symbolic"
    text = collocate("inspect", "outputs/tendon_finger/default/check.h5", cwd=tmp_path)
    assert text.returncode == 0 and "overactuated" in text.stdout


def test_gains_strict_exit_4_on_violated_certificate(tmp_path):
    """double_well: α = k2 = 4 N/m (Cor. 2); K_P = 1 < α is flagged, and --strict makes it an error."""
    args = ("gains", "system=double_well", "controller=pd_plus", "controller.k_p=1.0", "controller.k_d=1.0")
    lax = collocate(*args, cwd=tmp_path)
    assert lax.returncode == 0, lax.stderr
    assert "WARNING: K_P > alpha I violated" in lax.stdout
    strict = collocate(*args, "--strict", cwd=tmp_path)
    assert strict.returncode == 4
    ok = collocate("gains", "system=double_well", "controller=pd_plus", "controller.k_p=8.0", "controller.k_d=1.0",
                   "--strict", cwd=tmp_path)
    assert ok.returncode == 0, ok.stdout + ok.stderr
    assert "α = 4 " in ok.stdout


def test_run_stops_before_stages_that_do_not_apply(tmp_path):
    res = collocate("run", "system=pcc", cwd=tmp_path)  # A(q) only: no gains
    assert res.returncode == 0, res.stderr
    assert (tmp_path / "outputs/pcc/default/synthesize.h5").is_file() and not (tmp_path / "outputs/pcc/default/gains.h5").exists()
    res = collocate("gains", "system=pcc", cwd=tmp_path)
    assert res.returncode == 2 and "does not apply" in res.stderr


FAST = ("system=double_well", "controller=pd_plus", "controller.k_d=1.0", "gains.samples=16", "simulation.t_end=4")


def test_every_stage_end_to_end_on_a_small_system(tmp_path):
    res = collocate("run", *FAST, cwd=tmp_path)
    assert res.returncode == 0, res.stdout + res.stderr
    out = tmp_path / "outputs/double_well" / run_key(FAST)
    for stage in ("model", "check", "synthesize", "gains", "simulate", "plot"):
        assert f"[{stage}] double_well" in res.stdout and (out / f"{stage}.h5").is_file()
    metrics = json.loads((out / "metrics.json").read_text())
    assert set(metrics) == {"pd_plus", "pd_plus_q", "artifact"} and metrics["pd_plus"]["status"] == "success"
    assert (out / "figures/fig6_inputs.png").stat().st_size > 0 and (out / "figures/energy.pdf").is_file()
    doc = json.loads(collocate("inspect", str(out / "simulate.h5"), "--json", cwd=tmp_path).stdout)
    assert set(doc["provenance"]["inputs"]) == {"model", "check", "synthesize", "gains"}


def test_two_job_sweep_and_sweep_report(tmp_path):
    args = ("-m", *FAST, "controller.k_p=6,12", "simulation.compare=false")
    res = collocate("simulate", *args, cwd=tmp_path)
    assert res.returncode == 0, res.stdout + res.stderr
    sweep = f"outputs/multirun/{sweep_key(args)}"  # each sweep its own folder
    rep = collocate("sweep-report", sweep, "--y", "theta_error_ss_mean", cwd=tmp_path)
    assert rep.returncode == 0, rep.stderr
    lines = rep.stdout.splitlines()
    assert lines[0].split()[:2] == ["run", "controller.k_p"] and len([ln for ln in lines if ln.startswith("pd_plus")]) == 2
    import csv

    with open(tmp_path / sweep / "sweep_report.csv", newline="") as fh:
        csv_rows = list(csv.DictReader(fh))
    assert len(csv_rows) == 2 and (tmp_path / sweep / "sweep_report.png").is_file()
    # A stiffer K_P leaves a smaller steady-state error of the PD+ (23) on this system.
    errors = {row["controller.k_p"]: float(row["theta_error_ss_mean"]) for row in csv_rows}
    assert errors["12"] < errors["6"]

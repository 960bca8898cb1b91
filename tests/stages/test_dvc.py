"""The dvc pipeline of the default experiment, from a fresh clone: `dvc repro` reproduces every stage, a
second `dvc repro` does nothing, `dvc exp run -S` reaches the program through hydra composition, and
`dvc metrics show` reads metrics.json."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest
import yaml

from collocate.artifacts.schema import dump_config

ROOT = Path(__file__).resolve().parents[2]
BIN = Path(sys.executable).parent


def _dvc() -> dict:
    return yaml.safe_load((ROOT / "dvc.yaml").read_text())


def _entries() -> dict:
    return next(v["runs"] for v in _dvc()["vars"] if "runs" in v)


def test_params_yaml_is_the_composition_of_conf(config):
    """params.yaml (read by the dvc stages) must not drift from conf/ (dvc recomposes it on exp run)."""
    committed = yaml.safe_load((ROOT / "params.yaml").read_text())
    assert committed == config()
    # Key order too: it carries meaning (a Legendre block's orders fix the column order of the basis).
    assert dump_config(committed) == dump_config(config())


def test_every_entrys_params_file_is_conf_composed_with_its_overrides(config):
    """Each entry of the parametrised pipeline reads a file composed from conf/ with its overrides."""
    entries = _entries()
    assert entries["soft_arm"]["params"] == "params.yaml" and {"double_well", "spring_mechanism"} <= set(entries)
    for name, entry in entries.items():
        committed = (ROOT / entry["params"]).read_text()
        assert committed == dump_config(config(*entry["overrides"].split())), name


def test_every_stage_depends_on_the_whole_package():
    """No hand-kept module lists (they went out of date): each stage depends on the package, cli and conf,
    and dvc ignores bytecode caches inside them."""
    stages = _dvc()["stages"]
    for name, stage in stages.items():
        code = [d for d in stage["do"]["deps"] if not d.startswith("outputs/dvc/${key}/")]
        assert sorted(code) == ["cli", "conf", "pipeline/collocate"], name
    ignored = (ROOT / ".dvcignore").read_text().split()
    assert "__pycache__/" in ignored and "*.pyc" in ignored


def _run(args: list[str], cwd: Path) -> subprocess.CompletedProcess[str]:
    env = {**os.environ, "PATH": f"{BIN}{os.pathsep}{os.environ['PATH']}", "DVC_NO_ANALYTICS": "1"}
    return subprocess.run(args, cwd=cwd, env=env, capture_output=True, text=True, timeout=1200)


@pytest.mark.slow
def test_dvc_repro_exp_run_and_metrics_from_a_fresh_clone(tmp_path):
    clone = tmp_path / "clone"
    subprocess.run(["git", "clone", "-q", str(ROOT), str(clone)], check=True)
    # While developing, the working tree may be ahead of HEAD: test what is checked in plus local edits.
    for rel in ("dvc.yaml", "params.yaml", ".dvc/config", ".gitignore", "conf", "pipeline", "cli"):
        src, dst = ROOT / rel, clone / rel
        if src.is_dir():
            shutil.copytree(src, dst, dirs_exist_ok=True, ignore=shutil.ignore_patterns("__pycache__"))
        else:
            shutil.copy2(src, dst)
    for args in (["git", "add", "-A"], ["git", "-c", "user.name=t", "-c", "user.email=t@t", "commit", "-qm", "wip",
                                        "--allow-empty"]):
        subprocess.run(args, cwd=clone, check=True, capture_output=True)
    (clone / ".venv").symlink_to(BIN.parent)  # the stages call the venv's collocate (.venv/bin/collocate)
    first = _run([str(BIN / "dvc"), "repro", "plot@soft_arm"], clone)  # the Sec. VII entry (the others: dag test)
    assert first.returncode == 0, first.stdout + first.stderr
    out = clone / "outputs/dvc/soft_arm"
    for stage in ("model", "check", "synthesize", "gains", "simulate", "plot"):
        assert f"Running stage '{stage}@soft_arm'" in first.stdout
        assert (out / f"{stage}.h5").is_file()
    assert (out / "metrics.json").is_file() and (out / "figures/fig6_inputs.pdf").is_file()
    assert (out / "plots/tip_error.csv").read_text().startswith("t,p_sati_d,pd_plus_q\n")
    second = _run([str(BIN / "dvc"), "repro", "plot@soft_arm"], clone)
    assert second.returncode == 0 and "Running stage" not in second.stdout
    metrics = _run([str(BIN / "dvc"), "metrics", "show"], clone)
    assert metrics.returncode == 0 and "p_sati_d.tip_error_ss_mean" in metrics.stdout
    for args in (["git", "add", "-A"], ["git", "-c", "user.name=t", "-c", "user.email=t@t", "commit", "-qm", "lock"]):
        subprocess.run(args, cwd=clone, check=True, capture_output=True)
    exp = _run([str(BIN / "dvc"), "exp", "run", "-S", "controller.k_i=1000", "plot@soft_arm"], clone)
    assert exp.returncode == 0, exp.stdout + exp.stderr
    # The override reached the program: gains and what follows reran, the model did not.
    assert "Running stage 'gains@soft_arm'" in exp.stdout and "Running stage 'model@soft_arm'" not in exp.stdout
    stored = yaml.safe_load(subprocess.run([str(BIN / "python"), "-c",
                                            "import collocate, sys; print(collocate.open_artifact(sys.argv[1]).config)",
                                            str(out / "gains.h5")], capture_output=True, text=True, check=True).stdout)
    assert stored["controller"]["k_i"] == 1000


def test_the_pipeline_is_parametrised_with_plots_and_compact_metrics():
    """foreach over systems/experiments, each entry in its own folder, the venv's collocate, a metrics file
    of flat numbers per controller and dvc plots of the CSV tables the plot stage writes."""
    from collocate.report.plot_data import TABLES

    doc = _dvc()
    assert next(v["collocate"] for v in doc["vars"] if "collocate" in v) == ".venv/bin/collocate"
    for name, stage in doc["stages"].items():
        assert stage["foreach"] == "${runs}", name
        assert stage["do"]["cmd"] == f"${{collocate}} {name} --params ${{item.params}} output_dir=outputs/dvc/${{key}}"
        assert list(stage["do"]["params"][0]) == ["${item.params}"], name
    assert doc["stages"]["simulate"]["do"]["metrics"] == [{"outputs/dvc/${key}/metrics_summary.json": {"cache": False}}]
    assert "outputs/dvc/${key}/plots" in doc["stages"]["plot"]["do"]["outs"]
    entries = _entries()
    files = set()
    for plot in doc["plots"]:
        (title, spec), = plot.items()
        assert spec["x"] == "t", title
        for path, columns in spec["y"].items():
            entry, table = path.split("/")[2], path.split("/")[-1]
            assert path == f"outputs/dvc/{entry}/plots/{table}" and table in TABLES, path
            assert columns == entries[entry]["controllers"], path
            files.add(table)
    assert files == set(TABLES)


def test_dvc_dag_and_dry_run_of_every_entry(tmp_path):
    if shutil.which("dvc", path=str(BIN)) is None:
        pytest.skip("dvc is not installed (optional extra)")
    dag = _run([str(BIN / "dvc"), "dag"], ROOT)
    assert dag.returncode == 0, dag.stdout + dag.stderr
    for entry in _entries():
        assert f"plot@{entry}" in dag.stdout
        # a dry run of each entry's first stage (later ones need its output to hash their deps)
        dry = _run([str(BIN / "dvc"), "repro", "--dry", "--single-item", f"model@{entry}"], ROOT)
        assert dry.returncode == 0 and f"output_dir=outputs/dvc/{entry}" in dry.stdout, dry.stdout + dry.stderr

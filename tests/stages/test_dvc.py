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


def test_params_yaml_is_the_composition_of_conf(config):
    """params.yaml (read by the dvc stages) must not drift from conf/ (dvc recomposes it on exp run)."""
    committed = yaml.safe_load((ROOT / "params.yaml").read_text())
    assert committed == config()
    # Key order too: it carries meaning (a Legendre block's orders fix the column order of the basis).
    assert dump_config(committed) == dump_config(config())


def test_every_stage_depends_on_the_whole_package():
    """No hand-kept module lists (they went out of date): each stage depends on the package, cli and conf,
    and dvc ignores bytecode caches inside them."""
    stages = yaml.safe_load((ROOT / "dvc.yaml").read_text())["stages"]
    for name, stage in stages.items():
        code = [d for d in stage["deps"] if not d.startswith("${out}")]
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
    first = _run([str(BIN / "dvc"), "repro"], clone)
    assert first.returncode == 0, first.stdout + first.stderr
    out = clone / "outputs/soft_arm"
    for stage in ("model", "check", "synthesize", "gains", "simulate", "plot"):
        assert f"Running stage '{stage}'" in first.stdout
        assert (out / f"{stage}.h5").is_file()
    assert (out / "metrics.json").is_file() and (out / "figures/fig6_inputs.pdf").is_file()
    second = _run([str(BIN / "dvc"), "repro"], clone)
    assert second.returncode == 0 and "Running stage" not in second.stdout
    metrics = _run([str(BIN / "dvc"), "metrics", "show"], clone)
    assert metrics.returncode == 0 and "p_sati_d.summary.tip_error_ss_mean" in metrics.stdout
    for args in (["git", "add", "-A"], ["git", "-c", "user.name=t", "-c", "user.email=t@t", "commit", "-qm", "lock"]):
        subprocess.run(args, cwd=clone, check=True, capture_output=True)
    exp = _run([str(BIN / "dvc"), "exp", "run", "-S", "controller.k_i=1000"], clone)
    assert exp.returncode == 0, exp.stdout + exp.stderr
    # The override reached the program: gains and what follows reran, the model did not.
    assert "Running stage 'gains'" in exp.stdout and "Running stage 'model'" not in exp.stdout
    stored = yaml.safe_load(subprocess.run([str(BIN / "python"), "-c",
                                            "import collocate, sys; print(collocate.open_artifact(sys.argv[1]).config)",
                                            str(out / "gains.h5")], capture_output=True, text=True, check=True).stdout)
    assert stored["controller"]["k_i"] == 1000

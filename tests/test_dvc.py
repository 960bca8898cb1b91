"""`dvc repro` from a fresh clone reproduces the default pipeline; a second `dvc repro` does nothing."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
BIN = Path(sys.executable).parent


@pytest.mark.slow
def test_dvc_repro_from_a_fresh_clone(tmp_path):
    clone = tmp_path / "clone"
    subprocess.run(["git", "clone", "-q", str(ROOT), str(clone)], check=True)
    # The working tree may be ahead of HEAD while developing: test what is checked in plus local edits.
    for rel in ("dvc.yaml", "conf", "pipeline", "cli"):
        src, dst = ROOT / rel, clone / rel
        if src.is_dir():
            shutil.copytree(src, dst, dirs_exist_ok=True, ignore=shutil.ignore_patterns("__pycache__"))
        else:
            shutil.copy2(src, dst)
    env = {**os.environ, "PATH": f"{BIN}{os.pathsep}{os.environ['PATH']}", "DVC_NO_ANALYTICS": "1"}
    first = subprocess.run([str(BIN / "dvc"), "repro"], cwd=clone, env=env, capture_output=True, text=True)
    assert first.returncode == 0, first.stdout + first.stderr
    for stage in ("model", "check", "synthesize"):
        assert (clone / "outputs/spring_mechanism" / f"{stage}.h5").is_file()
        assert f"Running stage '{stage}'" in first.stdout
    second = subprocess.run([str(BIN / "dvc"), "repro"], cwd=clone, env=env, capture_output=True, text=True)
    assert second.returncode == 0, second.stdout + second.stderr
    assert "Running stage" not in second.stdout
    assert "up to date" in second.stdout.lower() or "didn't change" in second.stdout.lower()

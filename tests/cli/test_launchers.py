"""Sweeps through hydra's launchers: joblib (local, jobs = cores) and submitit's local executor (the
same code path as the SLURM preset `hydra/launcher=slurm`, without a cluster)."""

from __future__ import annotations

import pytest
from cli_runner import collocate


@pytest.mark.slow
@pytest.mark.parametrize("launcher", ["joblib", "submitit_local"])
def test_sweep_through_launcher(tmp_path, launcher):
    res = collocate("check", "-m", f"hydra/launcher={launcher}", "system=satellite,tendon_finger", cwd=tmp_path)
    assert res.returncode == 0, res.stdout + res.stderr
    for name in ("satellite", "tendon_finger"):
        assert (tmp_path / f"outputs/multirun/system=satellite,tendon_finger/system={name}/check.h5").is_file()


def test_slurm_preset_composes(tmp_path):
    # The preset's launcher class comes from the optional extra `launchers` (hydra-submitit-launcher).
    pytest.importorskip("hydra_plugins.hydra_submitit_launcher", reason="needs the extra: pip install -e '.[launchers]'")
    res = collocate("check", "hydra/launcher=slurm", "--cfg", "hydra", cwd=tmp_path)
    assert res.returncode == 0, res.stderr
    assert "SlurmLauncher" in res.stdout and "timeout_min: 120" in res.stdout

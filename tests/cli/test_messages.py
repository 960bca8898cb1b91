"""The message fixes of issue 10 item 10, on small systems: the check table under `run` of a system that is
not collocated, (22) on a fully actuated system, the FD column explained, |det J_h| beside a scaled measure,
rank at q = 0 worded for any system, a wrong-system refusal naming the stage to rerun."""

from __future__ import annotations

from pathlib import Path

import pytest
from cli_runner import collocate

from collocate.artifacts.schema import Artifact, ArtifactError, read_artifact, write_artifact


def test_run_of_a_system_that_is_not_collocated_shows_the_check_table(tmp_path: Path) -> None:
    res = collocate("run", "system=satellite", cwd=tmp_path, timeout=120)
    assert res.returncode == 3, res.stderr
    assert "[check] satellite" in res.stdout and "NOT COLLOCATED" in res.stdout and "(r, phi): -1" in res.stdout
    assert "FD asym./tol: max over samples and pairs (j, k)" in res.stdout  # the column is explained
    assert "is not collocated" in res.stderr


def test_fully_actuated_system_messages(tmp_path: Path) -> None:
    res = collocate("gains", "system=spring_mechanism", "gains.samples=16", cwd=tmp_path, timeout=300)
    assert res.returncode == 0, res.stderr
    out = res.stdout
    assert "(22) min eig U_uu = n/a (no unactuated coordinates)" in out and "U_uu = inf" not in out
    assert "rank at q = 0 (in the domain, never hit by random samples)" in out and "soft rod" not in out
    assert "min |det J_h| is not scaled" in out and "J_h nonsingular at every sample" in out


def test_wrong_system_refusal_names_the_stage_to_rerun(tmp_path: Path) -> None:
    path = write_artifact(Artifact(stage="model", system="a", config="", data={"n": 1}), tmp_path / "model.h5")
    with pytest.raises(ArtifactError, match=r"describes system 'a', but the config selects 'b'; rerun `collocate "
                                            r"model` with this config \(or `collocate run`"):
        read_artifact(path, stage="model", system="b")
    with pytest.raises(ArtifactError, match=r"expected 'check'; rerun `collocate check`"):
        read_artifact(path, stage="check")

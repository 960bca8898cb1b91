"""``simulation.workers``: the simulate stage's runs (controller + baselines) in parallel processes give the
same simulate.h5 bytes as one after the other, and the setting keys nothing (not the results folder, not
the stored config, not the cache, not whether an artifact is current). A sweep job's single worker:
tests/cli/test_sweep_workers.py."""

from __future__ import annotations

from pathlib import Path

import pytest
import yaml

from collocate.core.parallel import can_fork
from collocate.stages import runner
from collocate.stages.folders import run_key

FAST = ("system=double_well", "gains.samples=16", "simulation.t_end=2")


@pytest.mark.skipif(not can_fork(), reason="no fork: the runs are simulated in-process whatever the setting")
def test_simulate_bytes_equal_with_one_and_two_workers_and_workers_keys_nothing(config, tmp_path: Path) -> None:
    blobs = []
    for workers in (1, 2):
        cfg = config(*FAST, f"simulation.workers={workers}")
        results = runner.execute(cfg, "simulate", tmp_path / f"w{workers}")
        art = next(r.artifact for r in results if r.stage == "simulate")
        assert len(art.data["labels"]) == 2  # p_sati_d and its pd_plus_q baseline: two runs to share out
        assert "workers" not in (yaml.safe_load(art.config)["simulation"] or {})
        blobs.append((tmp_path / f"w{workers}" / "simulate.h5").read_bytes())
    assert blobs[0] == blobs[1]
    # what the runner stores, compares for currency and hashes into the cache key: the same for any count
    assert run_key(["simulation.workers=2", "simulation.t_end=2"]) == "simulation.t_end=2"
    assert runner.config_sections(config(*FAST, "simulation.workers=2"), "simulate") == \
        runner.config_sections(config(*FAST), "simulate")


def test_a_bad_workers_value_is_refused_before_any_model(config) -> None:
    from collocate.core.settings import ConfigError
    from collocate.stages.config_keys import check_config

    with pytest.raises(ConfigError, match="simulation.workers: expected 'auto' or a positive integer"):
        check_config(config(*FAST, "simulation.workers=0"))

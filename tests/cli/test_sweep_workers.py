"""Inside a multirun job ``simulation.workers: auto`` means one worker (the jobs already share the cores);
a value the user set is kept."""

from __future__ import annotations

from collocate.cli.stage_commands import one_worker_per_job


def test_a_sweep_job_uses_one_worker_unless_set(config) -> None:
    auto = config("system=double_well")
    assert auto["simulation"]["workers"] == "auto"
    one_worker_per_job(auto)
    assert auto["simulation"]["workers"] == 1
    chosen = config("system=double_well", "simulation.workers=2")
    one_worker_per_job(chosen)
    assert chosen["simulation"]["workers"] == 2

"""The artifact cache through the runner: hits skip the stage, other settings miss, concurrent jobs share
one valid entry, a corrupted entry is refused and recomputed, and a hit is byte-identical."""

from __future__ import annotations

import multiprocessing
from collections import Counter
from pathlib import Path

import pytest

from collocate.artifacts import schema
from collocate.artifacts.cache import ArtifactCache
from collocate.stages import stage_module
from collocate.stages import runner

UPSTREAM = ("model", "check", "synthesize")


@pytest.fixture
def calls(monkeypatch) -> Counter:
    """How often each stage's ``run`` was called (the runner looks ``run`` up on the module)."""
    counter: Counter = Counter()
    for name in (*UPSTREAM, "gains"):
        module = stage_module(name)
        original = module.run

        def counted(config, inputs, _name=name, _run=original):
            counter[_name] += 1
            return _run(config, inputs)

        monkeypatch.setattr(module, "run", counted)
    return counter


def _gains_config(config, *extra: str) -> dict:
    return config("system=double_well", "controller=pd_plus", "controller.k_d=1.0", "gains.samples=16", *extra)


def test_a_second_run_with_the_same_upstream_is_a_hit(tmp_path, config, calls):
    cache = ArtifactCache(tmp_path / "cache")
    cfg = _gains_config(config)
    first = runner.execute(cfg, "gains", tmp_path / "a", cache=cache)
    assert not any(r.cached for r in first)
    assert all(1 <= calls[s] <= 1 for s in UPSTREAM)
    # another job of a sweep: another folder, another controller gain; the upstream is shared
    second = runner.execute(_gains_config(config, "controller.k_p=7"), "gains", tmp_path / "b", cache=cache)
    assert [r.cached for r in second] == [True, True, True, False]  # the target is always computed
    assert all(calls[s] <= 1 for s in UPSTREAM) and calls["gains"] == 2
    for stage in UPSTREAM:
        assert (tmp_path / "a" / f"{stage}.h5").read_bytes() == (tmp_path / "b" / f"{stage}.h5").read_bytes()
    # a hit is what the stage computes there: the same bytes as a run without any cache
    runner.execute(cfg, "gains", tmp_path / "plain")
    for stage in UPSTREAM:
        assert (tmp_path / "plain" / f"{stage}.h5").read_bytes() == (tmp_path / "a" / f"{stage}.h5").read_bytes()


def test_changing_check_samples_misses_for_check_and_downstream(tmp_path, config, calls):
    cache = ArtifactCache(tmp_path / "cache")
    runner.execute(_gains_config(config), "gains", tmp_path / "a", cache=cache)
    before = Counter(calls)
    res = runner.execute(_gains_config(config, "check.samples=8"), "gains", tmp_path / "b", cache=cache)
    assert [r.cached for r in res] == [True, False, False, False]
    assert calls["model"] == before["model"]
    assert calls["check"] > before["check"] and calls["synthesize"] > before["synthesize"]
    assert [u.entries for u in cache.usage()] == [1, 2, 2, 2]


def test_cache_false_and_no_cache_write_nothing(tmp_path, config):
    cfg = config("system=double_well", "cache=false")
    assert runner.cache_from_config(cfg, tmp_path) is None
    on = runner.cache_from_config(config("system=double_well"), tmp_path)
    assert on is not None and on.root == tmp_path / ".cache"
    elsewhere = runner.cache_from_config(config("system=double_well", f"cache_dir={tmp_path / 'c'}"), tmp_path)
    assert elsewhere is not None and elsewhere.root == tmp_path / "c"
    with pytest.raises(runner.ConfigError, match="cache"):
        runner.cache_from_config({"cache": "no"}, tmp_path)


def test_a_corrupted_entry_is_refused_and_recomputed(tmp_path, config, calls):
    messages: list[str] = []
    cache = ArtifactCache(tmp_path / "cache", notify=messages.append)
    cfg = config("system=double_well")
    runner.execute(cfg, "check", tmp_path / "a", cache=cache)
    (entry,) = (tmp_path / "cache" / "model").glob("*.h5")
    blob = entry.read_bytes()
    entry.write_bytes(blob[: len(blob) // 2])  # truncated
    res = runner.execute(cfg, "check", tmp_path / "b", cache=cache)
    assert not res[0].cached and calls["model"] == 2
    assert len(messages) == 1 and "cache entry refused" in messages[0] and entry.name in messages[0]
    assert entry.read_bytes() == blob  # stored again, whole
    assert (tmp_path / "b" / "model.h5").read_bytes() == blob
    # an entry edited in place (digest intact but filed under another key) is refused too
    other = entry.with_name("0" * 64 + ".h5")
    other.write_bytes(blob)
    assert cache.get("model", "0" * 64) is None and not other.exists()


def _job(args: tuple[dict, str, str]) -> None:
    cfg, folder, root = args
    runner.execute(cfg, "check", Path(folder), cache=ArtifactCache(Path(root), notify=lambda m: None))


def test_two_concurrent_jobs_leave_one_valid_entry_per_key(tmp_path, config):
    """Two processes need the same model (one computes it, the other waits and hits) and both compute
    the same check (the target) and store it under one key: one valid entry each, no temporary left."""
    cfg = config("system=double_well")
    root = tmp_path / "cache"
    ctx = multiprocessing.get_context("fork")
    # plain processes, not a Pool: the check forks sympy workers, which daemonic pool workers may not
    jobs = [ctx.Process(target=_job, args=((cfg, str(tmp_path / d), str(root)),)) for d in "ab"]
    for job in jobs:
        job.start()
    for job in jobs:
        job.join(300)
        assert job.exitcode == 0
    cache = ArtifactCache(root)
    for stage in ("model", "check"):
        entries = list((root / stage).glob("*.h5"))
        assert len(entries) == 1, entries
        assert not list((root / stage).glob(".*.tmp-*"))
        key = entries[0].stem
        with cache.locked(stage, key):
            blob = cache.get(stage, key)
        assert blob is not None and blob == (tmp_path / "a" / f"{stage}.h5").read_bytes()
        assert blob == (tmp_path / "b" / f"{stage}.h5").read_bytes()
        schema.read_artifact(entries[0], stage=stage)


def _sim_config(config, *extra: str) -> dict:
    return _gains_config(config, "simulation.t_end=1.0", *extra)


def test_simulate_runs_are_cached_one_by_one_and_give_the_same_bytes(tmp_path, config, capfd):
    """A sweep's jobs share the baseline run (same law, gains, schedule, solver, system): the second job,
    with another setting of the selected controller, simulates only that controller; its simulate.h5 has
    the bytes of a run without any cache, and so does a job whose runs are all hits."""
    cache = ArtifactCache(tmp_path / "cache", notify=lambda m: None)
    runner.execute(_sim_config(config), "simulate", tmp_path / "a", cache=cache)
    assert capfd.readouterr().err.count("from the artifact cache") == 0
    # another job of the sweep: the selected controller's run misses, the baseline's is a hit
    runner.execute(_sim_config(config, "controller.u_max=50.0"), "simulate", tmp_path / "b", cache=cache)
    err = capfd.readouterr().err
    assert "simulate pd_plus_q: 1 s simulated from the artifact cache" in err
    assert "simulate pd_plus: 1 s simulated in" in err
    # the same job again: the stage (the target) is computed, from two hits
    runner.execute(_sim_config(config, "controller.u_max=50.0"), "simulate", tmp_path / "c", cache=cache)
    assert capfd.readouterr().err.count("from the artifact cache") == 2
    runner.execute(_sim_config(config, "controller.u_max=50.0"), "simulate", tmp_path / "plain")
    plain = (tmp_path / "plain" / "simulate.h5").read_bytes()
    assert (tmp_path / "b" / "simulate.h5").read_bytes() == plain
    assert (tmp_path / "c" / "simulate.h5").read_bytes() == plain
    assert (tmp_path / "c" / "metrics.json").read_bytes() == (tmp_path / "plain" / "metrics.json").read_bytes()
    # `collocate run` (force) recomputes every run: nothing is looked up
    runner.execute(_sim_config(config, "controller.u_max=50.0"), "simulate", tmp_path / "d", force=True, cache=cache)
    assert "from the artifact cache" not in capfd.readouterr().err
    assert (tmp_path / "d" / "simulate.h5").read_bytes() == plain


@pytest.mark.parametrize("other", ["simulation.solver.rtol=1e-7", "controller.k_d=2.0", "simulation.q0=[0.1,0.0]"])
def test_a_run_entry_misses_when_what_the_run_depends_on_changes(tmp_path, config, capfd, other):
    """Solver settings, initial state, and the gains (the baseline's k_D follows the selected controller's
    certified K_D): each a new run for both controllers."""
    cache = ArtifactCache(tmp_path / "cache", notify=lambda m: None)
    runner.execute(_sim_config(config), "simulate", tmp_path / "a", cache=cache)
    capfd.readouterr()
    runner.execute(_sim_config(config, other), "simulate", tmp_path / "b", cache=cache)
    assert "from the artifact cache" not in capfd.readouterr().err


def test_a_soft_run_from_the_cache_keeps_its_backbone_and_bytes(tmp_path, config, capfd):
    """The Sec. VII arm (short horizon): a run entry holds the backbone frames too; all-hit job = uncached bytes."""
    cfg = config("system=soft_arm", "simulation.t_end=0.05", "gains.samples=8")
    cache = ArtifactCache(tmp_path / "cache", notify=lambda m: None)
    runner.execute(cfg, "simulate", tmp_path / "a", cache=cache)
    runner.execute(cfg, "simulate", tmp_path / "b", cache=cache)
    assert capfd.readouterr().err.count("from the artifact cache") == 2
    runner.execute(cfg, "simulate", tmp_path / "plain")
    art = schema.read_artifact(tmp_path / "b" / "simulate.h5")
    assert all("backbone" in art.data["runs"][label] for label in art.data["labels"])
    assert (tmp_path / "b" / "simulate.h5").read_bytes() == (tmp_path / "plain" / "simulate.h5").read_bytes()


def test_plot_workers_is_neither_stored_nor_part_of_the_cache_key(config) -> None:
    from collocate.artifacts.cache import cache_key
    from collocate.core.settings import ConfigError
    from collocate.stages.config_keys import check_config

    texts = {w: schema.dump_config(runner.config_sections(config("system=double_well", f"plot.workers={w}"), "plot"))
             for w in ("1", "2", "auto")}
    assert len(set(texts.values())) == 1 and "workers" not in texts["2"] and "window_length" in texts["2"]
    assert len({cache_key("plot", t, {}, "code", "git") for t in texts.values()}) == 1
    assert "workers" not in schema.dump_config(runner.config_sections(config("system=double_well"), "plot"))
    for bad in ("0", "abc", "1.5"):
        with pytest.raises(ConfigError, match="plot.workers"):
            check_config(config("system=double_well", f"plot.workers={bad}"))


def test_a_hit_takes_no_lock_and_a_miss_waits_for_it(tmp_path, config):
    """A stored entry is copied without its lock (entries are replaced only whole), so a job never queues
    for a hit behind the job holding it; a miss still takes the lock (here held elsewhere: busy)."""
    root = tmp_path / "cache"
    cfg = config("system=double_well")
    runner.execute(cfg, "check", tmp_path / "a", cache=ArtifactCache(root))
    (entry,) = (root / "model").glob("*.h5")
    key = entry.name.removesuffix(".h5")
    impatient = ArtifactCache(root, lock_timeout=0.0, notify=lambda m: None)
    with ArtifactCache(root).locked("model", key):  # another job holds the model entry's lock
        res = runner.execute(cfg, "check", tmp_path / "b", cache=impatient)
        assert res[0].cached and (tmp_path / "b" / "model.h5").read_bytes() == entry.read_bytes()
        entry.unlink()  # a miss now: it must wait for the holder
        with pytest.raises(schema.StorageError, match="busy"):
            runner.execute(cfg, "check", tmp_path / "c", cache=impatient)

"""A sweep's shared upstream (cli/upstream.py, runner.shared_stages / prepare): which stages every job
shares, computed once in a fork of the launching process into the artifact cache, with job artifacts
byte-identical to a sweep without the cache; and the sweep's processes exit without the last collection."""

from __future__ import annotations

import pickle
import subprocess
import sys

import pytest
from cli_runner import collocate
from hydra import initialize_config_module
from hydra.core.global_hydra import GlobalHydra
from hydra.types import RunMode

from collocate.artifacts.cache import ArtifactCache
from collocate.cli.upstream import SharedUpstream, callback_override, swept_keys
from collocate.stages import runner

UPSTREAM = ("model", "check", "synthesize")


def test_the_shared_stages_are_those_no_swept_key_reaches(config):
    cfg = config("system=double_well", "controller=pd_plus")
    shared = runner.shared_stages
    assert shared(cfg, "simulate", ["controller", "controller.k_p"]) == UPSTREAM
    assert shared(cfg, "simulate", ["simulation.t_end"]) == (*UPSTREAM, "gains")
    assert shared(cfg, "simulate", ["check.samples"]) == ("model",)
    assert shared(cfg, "simulate", ["system"]) == ()
    assert shared(cfg, "simulate", ["+experiment"]) == ()  # a group whose files may set anything
    assert shared(cfg, "simulate", ["plot.window_length"]) == (*UPSTREAM, "gains")  # never the target
    assert shared(cfg, "check", ["controller.k_p"]) == ("model",)
    assert shared(cfg, "gains", []) == UPSTREAM


def test_swept_keys_are_the_sweep_overrides_only():
    task = ["controller=p_sati_d,pd_plus_q", "controller.k_p=1000,2500", "check.samples=8", "+x=range(2)"]
    assert swept_keys(task) == ["controller", "controller.k_p", "x"]


def test_prepare_fills_the_cache_and_jobs_hit_it_with_the_bytes_they_would_compute(tmp_path, config):
    cache = ArtifactCache(tmp_path / "cache")
    base = ("system=double_well", "controller=pd_plus", "controller.k_d=1.0", "gains.samples=16")
    assert runner.prepare(config(*base), UPSTREAM, cache) == list(UPSTREAM)
    assert [u.entries for u in cache.usage()] == [1, 1, 1]
    assert sorted(p.name for p in cache.root.iterdir()) == sorted(UPSTREAM)  # the scratch folder is gone
    job = config(*base, "controller.k_p=7")
    res = runner.execute(job, "gains", tmp_path / "job", cache=cache)
    assert [r.cached for r in res] == [True, True, True, False]
    plain = runner.execute(job, "gains", tmp_path / "plain")
    for a, b in zip(res, plain):
        assert a.path.read_bytes() == b.path.read_bytes(), a.stage


def test_the_callback_forks_the_shared_stages_into_the_cache(tmp_path):
    overrides = ["system=double_well", "controller=pd_plus", "controller.k_d=1.0", "gains.samples=16",
                 f"cache_dir={tmp_path / 'cache'}", "controller.k_p=5,7", "hydra/launcher=basic"]
    cfg = _master(overrides)
    callback = SharedUpstream("gains")
    callback.on_multirun_start(cfg)
    assert callback._process is not None
    callback.on_multirun_end(cfg)
    assert callback._process is None
    assert [u.entries for u in ArtifactCache(tmp_path / "cache").usage()] == [1, 1, 1]
    # hydra pickles its callbacks for the launcher's workers: the fork stays behind
    assert pickle.loads(pickle.dumps(callback)).stage == "gains"


def test_no_fork_for_a_remote_launcher_or_a_sweep_of_the_system(tmp_path):
    base = ["controller=pd_plus", f"cache_dir={tmp_path / 'cache'}"]
    remote = _master([*base, "system=double_well", "hydra/launcher=slurm"]) if _has_submitit() else None
    systems = _master([*base, "system=double_well,spring_mass_2dof"])
    for cfg in filter(None, (remote, systems)):
        callback = SharedUpstream("gains")
        callback.on_multirun_start(cfg)
        assert callback._process is None
    assert not (tmp_path / "cache").exists()


def _master(overrides: list[str]):
    """The sweep's own config as hydra composes it in the launching process (sweep values not applied)."""
    with initialize_config_module(config_module="collocate.conf", version_base="1.3"):
        return GlobalHydra.instance().config_loader().load_configuration("config", overrides, RunMode.MULTIRUN)


def _has_submitit() -> bool:
    try:
        import hydra_plugins.hydra_submitit_launcher  # noqa: F401
    except ImportError:
        return False
    return True


@pytest.mark.slow
def test_a_joblib_sweep_writes_the_bytes_of_a_sweep_without_cache(tmp_path):
    """Step 3 of the assignment: every job artifact of a sweep with the shared upstream (forked, cached)
    equals, byte for byte, that of the same sweep without the cache (each job computing everything)."""
    sweep = ["gains", "-m", "system=double_well", "controller=pd_plus", "controller.k_d=1.0", "gains.samples=16",
             "controller.k_p=5,7", "hydra/launcher=joblib", "hydra.launcher.n_jobs=2"]
    (tmp_path / "on").mkdir()
    (tmp_path / "off").mkdir()
    on = collocate(*sweep, cwd=tmp_path / "on")
    off = collocate(*sweep, "cache=false", cwd=tmp_path / "off")
    assert on.returncode == 0 and off.returncode == 0, on.stderr + off.stderr
    jobs_on = sorted((tmp_path / "on" / "outputs" / "multirun").glob("*/*/*.h5"))  # sweep folder / job / stage
    jobs_off = sorted((tmp_path / "off" / "outputs" / "multirun").glob("*/*/*.h5"))
    # the folders differ by the key cache=false; the jobs sort alike (k_p=5 first), four stages each
    assert len(jobs_on) == 8 and [p.name for p in jobs_on] == [p.name for p in jobs_off]
    for a, b in zip(jobs_on, jobs_off):
        assert a.read_bytes() == b.read_bytes(), a
    cache = ArtifactCache(tmp_path / "on" / "outputs" / ".cache")
    assert [u.entries for u in cache.usage()] == [1, 1, 1, 2]  # each upstream stage once, each job's gains
    assert not any(p.name.startswith(".prepare-") for p in cache.root.iterdir())


def test_callback_override_names_the_stage():
    assert callback_override("simulate").endswith("stage:simulate}")


def test_a_process_that_asked_for_it_exits_without_the_last_collection(tmp_path):
    """gc.freeze as the last atexit hook: an object in a reference cycle is not finalised at exit (the
    collection that costs ≈ 1 s after a pipeline), while atexit hooks registered later still run."""
    marker = tmp_path / "log"
    program = f"""
import atexit, gc, os, sys
from collocate.cli.stage_commands import skip_final_collection
class Cycle:
    def __del__(self):
        os.write(fd, b"finalised ")
fd = os.open({str(marker)!r}, os.O_WRONLY | os.O_CREAT | os.O_APPEND)
gc.disable()
a = Cycle(); a.self = a; del a
if sys.argv[1] == "skip":
    skip_final_collection()
    skip_final_collection()  # registered once
atexit.register(lambda: os.write(fd, b"atexit "))
"""
    for mode in ("plain", "skip"):
        marker.write_bytes(b"")
        subprocess.run([sys.executable, "-c", program, mode], check=True, timeout=60)
        text = marker.read_text()
        assert "atexit" in text
        assert ("finalised" in text) == (mode == "plain"), (mode, text)

"""A joblib sweep's jobs share their upstream through the artifact cache (hits copied without the entry's lock)
with job artifacts byte-identical to a sweep without the cache; and a sweep's processes exit without the
interpreter's last full garbage collection."""

from __future__ import annotations

import subprocess
import sys

import pytest
from cli_runner import collocate

from collocate.artifacts.cache import ArtifactCache

@pytest.mark.slow
def test_a_joblib_sweep_writes_the_bytes_of_a_sweep_without_cache(tmp_path):
    """Every job artifact of a sweep whose jobs share their upstream through the cache (lock-free hits)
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

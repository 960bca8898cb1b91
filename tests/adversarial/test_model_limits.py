"""Limits of the model stage and of the sympy workers (issue 7, items 3, 7, 15)."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import pytest

# ------------------------------------------------------------------------------ item 7: orphaned workers

_STAGE = textwrap.dedent(
    """
    import sys, time
    from collocate import numeric
    if sys.argv[2] == "pipe-only":  # the portable fallback alone: no PR_SET_PDEATHSIG
        numeric._die_with_parent = lambda: None
    def spin(path):
        import os
        with open(path, "w") as f:
            f.write(str(os.getpid()))
        while True:  # a sympy step that never ends
            pass
    numeric.call_with_timeout(spin, (sys.argv[1],), 120.0)
    """
)


def _alive(pid: int) -> bool:
    """Running (a zombie waiting for a reaper counts as gone: it uses no CPU)."""
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except (FileNotFoundError, ProcessLookupError, IndexError):
        return False
    return state not in ("Z", "X")


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="reads /proc")
@pytest.mark.parametrize("how", ["pdeathsig", "pipe-only"])
@pytest.mark.parametrize("sig", [signal.SIGKILL, signal.SIGTERM])
def test_worker_dies_with_its_stage(tmp_path, how, sig):
    pidfile = tmp_path / "worker.pid"
    stage = subprocess.Popen([sys.executable, "-c", _STAGE, str(pidfile), how])
    try:
        deadline = time.monotonic() + 30.0
        while not (pidfile.exists() and pidfile.read_text()) and time.monotonic() < deadline:
            time.sleep(0.05)
        worker = int(pidfile.read_text())
        assert _alive(worker)
        os.kill(stage.pid, sig)
        stage.wait(timeout=10)
        deadline = time.monotonic() + 5.0
        while _alive(worker) and time.monotonic() < deadline:
            time.sleep(0.05)
        assert not _alive(worker), f"worker {worker} outlived its stage ({how}, {sig.name})"
    finally:
        if stage.poll() is None:
            stage.kill()
            stage.wait()
        if pidfile.exists() and pidfile.read_text() and _alive(int(pidfile.read_text())):
            os.kill(int(pidfile.read_text()), signal.SIGKILL)


def test_worker_has_its_own_cpu_limit():
    import resource

    from collocate.numeric import WORKER_CPU_MARGIN, call_with_timeout

    call = call_with_timeout(resource.getrlimit, (resource.RLIMIT_CPU,), 3.0)
    assert call.status == "ok"
    soft, _hard = call.value
    assert 0 < soft <= 3.0 + WORKER_CPU_MARGIN + 1

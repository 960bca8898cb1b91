"""The command line in a subprocess (hydra owns sys.argv and the process): the one runner of every CLI test."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path
from typing import Callable

EXE = [sys.executable, "-m", "collocate"]


def collocate(*args: str, cwd: Path, timeout: float = 600,
              preexec_fn: Callable[[], None] | None = None) -> subprocess.CompletedProcess[str]:
    """``collocate ARGS`` in ``cwd``: no display (Agg), no progress bar, no inherited --debug; ``timeout`` (s)
    guards against a hang, ``preexec_fn`` sets resource limits in the child (``ulimit -f`` tests)."""
    env = {**os.environ, "MPLBACKEND": "Agg", "COLLOCATE_PROGRESS": "0"}
    for name in ("HYDRA_FULL_ERROR", "COLLOCATE_DEBUG"):
        env.pop(name, None)
    return subprocess.run([*EXE, *args], cwd=cwd, capture_output=True, text=True, env=env, timeout=timeout,
                          preexec_fn=preexec_fn)

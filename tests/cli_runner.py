"""The command line in a subprocess (hydra owns sys.argv and the process): shared by the CLI and launcher
tests (moved here from test_cli.py so that tests do not import each other)."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

EXE = [sys.executable, "-m", "collocate"]


def collocate(*args: str, cwd: Path) -> subprocess.CompletedProcess[str]:
    env = {**os.environ, "MPLBACKEND": "Agg"}
    return subprocess.run([*EXE, *args], cwd=cwd, capture_output=True, text=True, env=env, timeout=600)

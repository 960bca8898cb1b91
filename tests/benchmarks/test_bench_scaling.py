"""benchmarks/bench_scaling.py --quick runs, prints its four tables with fitted growth exponents, and
costs under 30 s of CPU (CPU, not wall: the test machine is shared)."""

from __future__ import annotations

import os
import re
import resource
import subprocess
import sys
from pathlib import Path

import pytest

SCRIPT = Path(__file__).resolve().parents[2] / "benchmarks" / "bench_scaling.py"


@pytest.mark.slow
def test_bench_scaling_quick_smoke(tmp_path):
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    res = subprocess.run([sys.executable, str(SCRIPT), "--quick"], cwd=tmp_path, capture_output=True, text=True,
                         timeout=600, env={**os.environ, "MPLBACKEND": "Agg", "COLLOCATE_PROGRESS": "0"})
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    assert res.returncode == 0, res.stderr[-2000:]
    for title in ("n: 4-segment rod", "Gauss points:", "tendons:", "symbolic side: pcc"):
        assert title in res.stdout
    fits = re.findall(r"fitted growth: .*\^(-?\d+\.\d\d)", res.stdout)
    assert len(fits) == 5, res.stdout
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    assert cpu < 30.0, cpu

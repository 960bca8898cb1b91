"""Start-up: `--help`, `inspect` and `cache info` import only what they need (issue 12: well under a second).

Which heavy packages a command imported is read from ``sys.modules`` in a fresh interpreter (timing
belongs to benchmarks/bench_startup.py, not to tests)."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

from collocate.cli.main import EXPORTING
from collocate.stages import ORDER, stage_module
from cli_runner import collocate

HEAVY = ("sympy", "scipy", "hydra", "omegaconf", "matplotlib", "numba", "h5py")

PROBE = """
import json, sys
from collocate.cli.main import cli
try:
    cli(sys.argv[1:], prog_name="collocate")
except SystemExit:
    pass
print(json.dumps(sorted({m.split(".")[0] for m in sys.modules} & set(%r))), file=sys.stderr)
""" % (HEAVY,)


def _heavy_imports(args: list[str], cwd: Path) -> list[str]:
    res = subprocess.run([sys.executable, "-c", PROBE, *args], cwd=cwd, capture_output=True, text=True, timeout=120)
    return json.loads(res.stderr.strip().splitlines()[-1])


def test_help_and_cache_info_import_nothing_heavy(tmp_path):
    assert _heavy_imports(["--help"], tmp_path) == []
    assert _heavy_imports(["check", "--help"], tmp_path) != []  # hydra's help: the stage path loads hydra
    assert set(_heavy_imports(["cache", "info"], tmp_path)) <= {"h5py"}


def test_inspect_of_a_check_imports_neither_sympy_scipy_nor_hydra(tmp_path):
    assert collocate("check", "system=double_well", cwd=tmp_path, timeout=120).returncode == 0
    assert _heavy_imports(["inspect", "outputs/double_well/default/check.h5"], tmp_path) == ["h5py"]


@pytest.mark.parametrize("stage", ORDER)
def test_exporting_names_the_stages_with_exports(stage):
    assert (stage in EXPORTING) == hasattr(stage_module(stage), "exports")


def test_systems_builds_no_model_and_loads_no_compiled_kernel(tmp_path):
    """`collocate systems` reads n, m and the description from the files (the factories' outlines): no
    numba kernel, no scipy, no hydra, no matplotlib (sympy and omegaconf remain: the config parsers import
    them; h5py comes with the report module's artifact summaries)."""
    assert set(_heavy_imports(["systems"], tmp_path)) <= {"sympy", "omegaconf", "h5py"}

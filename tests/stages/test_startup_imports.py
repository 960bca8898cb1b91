"""Start-up (issue 12): the stages of a soft (GVS) model without expressions in its config (the Sec. VII arm)
never import sympy; a closed-form model's still do."""

from __future__ import annotations

import os
import subprocess
import sys

import pytest

#: Runs a stage command in this interpreter, then says whether sympy was imported.
_PROBE = (
    "import sys\n"
    "from collocate.cli.main import cli\n"
    "try:\n"
    "    cli(sys.argv[1:], prog_name='collocate')\n"
    "except SystemExit as exc:\n"
    "    code = exc.code\n"
    "print('SYMPY', 'sympy' in sys.modules, 'EXIT', code)\n"
)


def _sympy_imported(tmp_path, *args: str) -> bool:
    res = subprocess.run([sys.executable, "-c", _PROBE, *args, "cache=false", f"output_dir={tmp_path}"],
                         capture_output=True, text=True, timeout=600, cwd=tmp_path, check=False,
                         env={**os.environ, "COLLOCATE_PROGRESS": "0"})
    last = res.stdout.strip().splitlines()[-1]
    assert last.endswith("EXIT 0"), res.stdout[-2000:] + res.stderr[-2000:]
    return last.startswith("SYMPY True")


def test_the_sec7_arm_through_the_gains_stage_never_imports_sympy(tmp_path):
    assert not _sympy_imported(tmp_path, "gains", "system=soft_arm")


@pytest.mark.parametrize("system", ["spring_mechanism"])
def test_a_closed_form_model_still_uses_sympy(tmp_path, system):
    assert _sympy_imported(tmp_path, "synthesize", f"system={system}")

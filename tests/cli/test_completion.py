"""Shell completion through the click group (issue 10 item 12), driven by click's own variables
(_COLLOCATE_COMPLETE=bash_complete with COMP_WORDS/COMP_CWORD, as the sourced bash script calls it)."""

from __future__ import annotations

import os
import subprocess

import pytest
from cli_runner import EXE, collocate


def _complete(words: str, shell: str = "bash") -> list[str]:
    cword = len(words.split()) - (0 if words.endswith(" ") else 1)
    env = {**os.environ, "_COLLOCATE_COMPLETE": f"{shell}_complete", "COMP_WORDS": words, "COMP_CWORD": str(cword)}
    res = subprocess.run(EXE, capture_output=True, text=True, env=env, timeout=60)
    assert res.returncode == 0, res.stderr
    return [line.split(",", 1)[1] for line in res.stdout.splitlines() if "," in line]


@pytest.mark.parametrize("words, expected", [
    ("collocate ch", ["check"]),
    ("collocate check system=sa", ["system=satellite"]),
    ("collocate check system = sa", ["satellite"]),  # bash splits at '=' (COMP_WORDBREAKS)
    ("collocate check check.s", ["check.samples=", "check.seed=", "check.symbolic_timeout="]),
    ("collocate run +sensitivity=gamma", ["+sensitivity=gamma_0p05", "+sensitivity=gamma_0p1"]),
])
def test_bash_completion_of_commands_groups_and_settings(words, expected):
    assert _complete(words) == expected


def test_the_bash_script_is_clicks_and_hydras_completion_is_refused(tmp_path):
    env = {**os.environ, "_COLLOCATE_COMPLETE": "bash_source"}
    script = subprocess.run(EXE, capture_output=True, text=True, env=env, timeout=60)
    assert script.returncode == 0 and "_collocate_completion()" in script.stdout
    res = collocate("check", "-sc", "install=bash", cwd=tmp_path, timeout=60)
    assert res.returncode == 2 and "_COLLOCATE_COMPLETE=bash_source collocate" in res.stderr

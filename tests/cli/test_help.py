"""Per-stage help (issue 10 item 3): what the stage does, reads and writes, its settings with defaults, the
flags and exit codes, one example; hydra's help behind --hydra-help; --strict and --debug handled alike
before and after the subcommand."""

from __future__ import annotations

import pytest
from cli_runner import collocate

from collocate.cli.help import STAGE_DOCS, config_block, stage_help
from collocate.stages import ORDER, stage_module


def test_check_help_describes_check_not_hydra(tmp_path):
    res = collocate("check", "--help", cwd=tmp_path, timeout=60)
    assert res.returncode == 0, res.stderr
    out = res.stdout
    assert "powered by Hydra" not in out and "gradient (eq. (4))" in out
    assert "Reads:  model.h5" in out and "Writes: check.h5" in out
    assert "samples: 64" in out and "# auto | symbolic | numeric" in out  # defaults with their comments
    for flag in ("--params", "--debug", "--config-dir", "--hydra-help"):
        assert flag in out
    assert "--strict" not in out  # check does not take it
    assert "3 not collocated" in out and "Example:\n  collocate check system=satellite" in out
    assert not (tmp_path / "outputs").exists()
    short = collocate("check", "system=satellite", "-h", cwd=tmp_path, timeout=60)
    assert short.returncode == 0 and short.stdout == out


def test_hydra_help_behind_its_own_flag(tmp_path):
    res = collocate("check", "--hydra-help", cwd=tmp_path, timeout=60)
    assert res.returncode == 0 and "Hydra" in res.stdout and "== Flags ==" in res.stdout


@pytest.mark.parametrize("stage", [*ORDER, "run"])
def test_every_stage_help_lists_its_own_sections(stage):
    text = stage_help(stage)
    sections = [s for name in (ORDER if stage == "run" else (stage,)) for s in stage_module(name).SECTIONS]
    for section in sections:
        assert f"\n  {section}:" in text, section
    assert STAGE_DOCS[stage].example in text and "Exit codes: 0 success" in text
    assert ("--strict" in text) == (stage in ("gains", "simulate", "plot", "run"))


def test_config_block_keeps_the_comments_above_and_stops_at_the_next_key():
    text = "a: 1\n# about b\nb:\n  x: 1   # the x\n  y: 2\nc: 3\n"
    assert config_block(text, "b") == "# about b\nb:\n  x: 1   # the x\n  y: 2"
    assert config_block(text, "zz") == ""


def test_group_help_lines_are_not_cut_inside_an_equation_number(tmp_path):
    res = collocate("--help", cwd=tmp_path, timeout=60)
    assert res.returncode == 0
    listing = " ".join(res.stdout.split("Commands:")[1].split())
    assert "Collocation test (eq. 4) and rank of A(q)" in listing and "the certificate of Cor. 2" in listing
    assert "_COLLOCATE_COMPLETE=bash_source collocate" in res.stdout


def test_strict_is_refused_where_no_gains_stage_runs(tmp_path):
    res = collocate("check", "system=satellite", "--strict", cwd=tmp_path, timeout=60)
    assert res.returncode == 2 and "--strict applies to the gains stage" in res.stderr
    assert not (tmp_path / "outputs").exists()


@pytest.mark.parametrize("args", [("check", "system=double_well", "check.method=magic"),
                                  ("check", "system=no_such_system"),
                                  ("check", "system=double_well", "check.samples=0")],
                         ids=["setting", "hydra", "in-stage"])
def test_debug_before_or_after_the_command_keeps_the_exit_code(tmp_path, args):
    plain = collocate(*args, cwd=tmp_path, timeout=120)
    before = collocate("--debug", *args, cwd=tmp_path, timeout=120)
    after = collocate(*args, "--debug", cwd=tmp_path, timeout=120)
    assert plain.returncode == before.returncode == after.returncode == 2, (plain.stderr, after.stderr)
    assert "Traceback" not in plain.stderr and "Traceback" in before.stderr and "Traceback" in after.stderr

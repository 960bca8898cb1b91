"""Hostile system files and settings: Unicode look-alikes, injection payloads (with a canary file),
YAML bombs, path names, control characters, malformed files and oversize settings.

Every case must end in a clear error (or a safe result), never in code running, a silently changed
model, a hang, a file outside the output root, a forged output line or a traceback.
"""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path
from typing import Any

import pytest

from collocate.core.system import ModelError
from collocate.models.registry import build_system
from cli_runner import collocate

CANARY = "CANARY_collocate"


def _system(**changes: Any) -> dict[str, Any]:
    """A small valid YAML system (one coordinate, one input) with ``changes`` applied."""
    cfg: dict[str, Any] = {
        "name": "tiny",
        "coordinates": ["x1", "x2"],
        "parameters": {"k": 100.0},
        "kinetic_energy": "x1_dot**2/2 + x2_dot**2/2",
        "potential_energy": "k*x1**2/2 + x2**2/2",
        "actuation_matrix": [["1"], ["0"]],
        "domain": {"x1": [-1, 1], "x2": [-1, 1]},
    }
    cfg.update(changes)
    return cfg


# --- Unicode look-alikes (issue 7, item 2) -----------------------------------------------------------

@pytest.mark.parametrize(
    "changes, message",
    [
        # U written with a full-width k: Python's parser folds it onto k = 100, the declared 4.0 is lost.
        (dict(parameters={"k": 100.0, "ｋ": 4.0}, potential_energy="ｋ*x1**2/2"), "non-ASCII"),
        # only the full-width k declared, U uses it: still refused (the name would be folded in the text).
        (dict(parameters={"ｋ": 4.0}, potential_energy="k*x1**2/2"), "non-ASCII"),
        # a coordinate ｐｉ read back as the constant π.
        (dict(coordinates=["ｐｉ", "x2"], kinetic_energy="ｐｉ_dot**2/2 + x2_dot**2/2", potential_energy="ｐｉ**2",
              actuation_matrix=[["1"], ["0"]], domain={"ｐｉ": [-1, 1], "x2": [-1, 1]}), "non-ASCII"),
        # two coordinates that fold to the same name (crashed with a KeyError).
        (dict(coordinates=["x1", "ｘ1"], domain={"x1": [-1, 1], "ｘ1": [-1, 1]}), "non-ASCII"),
        # a look-alike only in an expression (a declared k, an expression with ｋ)
        (dict(potential_energy="ｋ*x1**2/2"), "non-ASCII character 'ｋ'"),
        # zero-width space glued to a name
        (dict(potential_energy="k*\u200bx1**2"), "non-ASCII"),
        # reserved names
        (dict(coordinates=["I", "x2"], domain={"I": [-1, 1], "x2": [-1, 1]}), "reserved"),
        (dict(coordinates=["pi", "x2"], domain={"pi": [-1, 1], "x2": [-1, 1]}), "reserved"),
        (dict(parameters={"E": 1.0}), "reserved"),
        (dict(parameters={"lambda": 1.0}), "reserved"),
        (dict(parameters={"numpy": 1.0}), "reserved"),
        (dict(parameters={"oo": 1.0}), "reserved"),
    ],
    ids=["k-fullwidth-collision", "k-fullwidth-only", "pi-coordinate", "x1-fold-collision", "k-in-text",
         "zero-width", "I", "pi", "E", "lambda", "numpy", "oo"],
)
def test_lookalike_and_reserved_names_are_refused(changes: dict[str, Any], message: str) -> None:
    with pytest.raises(ModelError, match=message):
        build_system(_system(**changes))


def test_ascii_system_still_builds() -> None:
    system = build_system(_system())
    assert (system.n, system.m) == (2, 1)


# --- helpers for the command line ----------------------------------------------------------------------

GOOD = """\
name: good
description: two carts, one force
coordinates: [x1, x2]
parameters: {k: 100.0}
kinetic_energy: "x1_dot**2/2 + x2_dot**2/2"
potential_energy: "k*x1**2/2 + x2**2/2"
actuation_matrix: [["1"], ["0"]]
domain: {x1: [-1, 1], x2: [-1, 1]}
"""


def conf_dir(root: Path, files: dict[str, str | bytes]) -> Path:
    """A ``--config-dir`` with ``system/<name>.yaml`` files."""
    (root / "conf" / "system").mkdir(parents=True, exist_ok=True)
    for name, text in files.items():
        path = root / "conf" / "system" / f"{name}.yaml"
        path.write_bytes(text if isinstance(text, bytes) else text.encode())
    return root / "conf"


def bomb(depth: int, kind: str = "list") -> str:
    """A billion-laughs file: ``depth`` anchors, each aliasing the previous one nine times."""
    lines = ["name: bomb", "coordinates: [x1]", 'a0: &a0 ["lol", "lol", "lol", "lol", "lol", "lol", "lol", "lol", "lol"]']
    for i in range(1, depth + 1):
        if kind == "list":
            lines.append(f"a{i}: &a{i} [{', '.join([f'*a{i - 1}'] * 9)}]")
        else:  # mapping merge keys
            lines.append(f"a{i}: &a{i} {{{', '.join(f'k{j}: *a{i - 1}' for j in range(9))}}}")
    return "\n".join(lines) + "\n"


# --- YAML bombs (item 4), malformed YAML (item 15), interpolations (item 14): file checks -------------------

from collocate.core.config_files import ConfigFileError, check_yaml_text  # noqa: E402


@pytest.mark.parametrize("depth", [5, 7, 9])
@pytest.mark.parametrize("kind", ["list", "mapping"])
def test_alias_bombs_are_refused_without_expanding(depth: int, kind: str) -> None:
    with pytest.raises(ConfigFileError, match=r"bomb.yaml:3:\d+: YAML anchor &a0 is not allowed"):
        check_yaml_text(bomb(depth, kind), "bomb.yaml", data=True)


@pytest.mark.parametrize(
    "text, message",
    [
        ("name: x\nb: *a\n", r"f.yaml:2:4: .*alias"),  # an alias of an undefined anchor
        ("name: x\nbase: &b {k: 1}\nother: {<<: *b}\n", r"f.yaml:2:7: YAML anchor &b"),
        ("name: a\x00b\n", r"f.yaml:1:8: character U\+0000"),
        ("name: !!python/object/apply:os.system ['touch CANARY']\n", r"f.yaml:1:7: YAML tag .*python/object"),
        ("name: !!python/name:os.system\n", r"f.yaml:1:7: YAML tag"),
        ("name: x\nname: y\n", r"f.yaml:2:1: duplicate key 'name'"),
        ("name: x\ncoordinates: [x1\n", r"f.yaml:3:1: "),
        ("- name: x\n", r"f.yaml:1:1: the file is a list"),
        ("", r"f.yaml: the file is empty"),
        ("# only a comment\n", r"f.yaml: the file is empty"),
        ("just text\n", r"f.yaml:1:1: the file is a single value"),
        ("name: x\ndescription: ${oc.env:HOME}\n", r"f.yaml:2:14: interpolation '\$\{oc.env:HOME\}'"),
        ("name: x\ndescription: made ${now:%Y}\n", r"f.yaml:2:14: interpolation"),
        ("name: x\nparameters: {k: '${name}'}\n", r"f.yaml:2:17: interpolation"),
        ("name: x\n${oc.env:HOME}: 1\n", r"f.yaml:2:1: interpolation"),
    ],
    ids=["undefined-alias", "merge-key", "nul-byte", "python-tag", "python-name-tag", "duplicate-key", "syntax",
         "list-root", "empty", "comment-only", "scalar-root", "oc.env", "now", "plain-reference", "key"],
)
def test_malformed_or_unsafe_system_files_are_one_line_errors(text: str, message: str) -> None:
    with pytest.raises(ConfigFileError, match=message) as info:
        check_yaml_text(text, "f.yaml", data=True)
    assert "\n" not in str(info.value)


def test_plain_files_still_load() -> None:
    assert check_yaml_text(GOOD, "good.yaml", data=True)["coordinates"] == ["x1", "x2"]


def test_systems_lists_good_files_and_one_line_per_bad_file_fast(tmp_path: Path) -> None:
    conf = conf_dir(tmp_path, {"good": GOOD, "bomb": bomb(9), "env": GOOD.replace("two carts", "${oc.env:HOME}"),
                               "ctl": GOOD.replace("name: good", 'name: "x\\nFAKE: COLLOCATED \\e[31m"')})
    res = collocate("systems", "--config-dir", str(conf), cwd=tmp_path, timeout=30)  # the bomb took > 120 s
    assert res.returncode == 0, res.stderr
    lines = res.stdout.splitlines()
    assert any(line.startswith("good ") and "two carts, one force" in line for line in lines)
    assert any(line.startswith("bomb ") and "bomb.yaml:3:5: YAML anchor" in line for line in lines)
    assert any(line.startswith("env ") and "env.yaml:2:14: interpolation" in line for line in lines)
    assert any(line.startswith("ctl ") and "not allowed" in line for line in lines)
    assert not any(line.startswith("FAKE") for line in lines) and "\x1b" not in res.stdout
    assert os.environ.get("HOME", "/nonexistent") not in res.stdout


@pytest.mark.parametrize(
    "bad, message",
    [
        (bomb(9), r"bomb.yaml:3:5: YAML anchor"),
        (b"name: a\x00b\n", r"bomb.yaml:1:8: character U\+0000"),
        ("name: !!python/object/apply:os.system ['touch CANARY_collocate']\n", r"bomb.yaml:1:7: YAML tag"),
        ("name: x\nname: y\n", r"bomb.yaml:2:1: duplicate key"),
        ("- 1\n", r"bomb.yaml:1:1: the file is a list"),
        ("", r"bomb.yaml: the file is empty"),
        (GOOD.replace("two carts", "${oc.env:HOME}"), r"bomb.yaml:2:14: interpolation"),
    ],
    ids=["alias-bomb", "nul", "python-tag", "duplicate", "list", "empty", "oc.env"],
)
def test_stage_refuses_a_bad_file_before_hydra_reads_it(tmp_path: Path, bad: str | bytes, message: str) -> None:
    import re

    conf = conf_dir(tmp_path, {"good": GOOD, "bomb": bad})
    res = collocate("model", "--config-dir", str(conf), "system=bomb", cwd=tmp_path, timeout=30)
    assert res.returncode == 2, res.stdout + res.stderr
    assert re.search(message, res.stderr) and len(res.stderr.strip().splitlines()) <= 2, res.stderr
    assert "Traceback" not in res.stderr and not (tmp_path / CANARY).exists()
    assert not (tmp_path / "outputs").exists()


def test_interpolation_from_an_override_is_refused(tmp_path: Path) -> None:
    conf = conf_dir(tmp_path, {"good": GOOD})
    res = collocate("model", "--config-dir", str(conf), "system=good", "system.description=${oc.env:HOME}", cwd=tmp_path, timeout=60)
    assert res.returncode == 2 and "system.description: interpolation" in res.stderr, res.stderr
    assert not (tmp_path / "outputs").exists()


# --- names that decide where files go, control characters (item 5) --------------------------------------

from collocate.stages.runner import default_folder, output_folder  # noqa: E402
from collocate.core.settings import ConfigError  # noqa: E402

BAD_NAMES = ["/an/absolute/dir", "../../../x", ".", "..", "a/../../b", "a/b", "x\nFAKE: COLLOCATED",
             "\x1b[31mred", "", ".hidden", "a..b", "tab\tname", "x" * 101, "ｇｏｏｄ"]


@pytest.mark.parametrize("name", BAD_NAMES)
def test_system_names_that_could_leave_outputs_are_refused(name: str, tmp_path: Path) -> None:
    with pytest.raises(ModelError, match="'name'"):
        build_system(_system(name=name))
    with pytest.raises(ConfigError, match="system.name"):
        output_folder({"system": {"name": name}}, tmp_path / "outputs")
    with pytest.raises(ConfigError, match="actuation.name"):
        default_folder({"system": {"name": "ok"}, "actuation": {"name": name or "/"}})


@pytest.mark.parametrize("name", ["good", "soft_arm", "pcc-2.v1", "a+b", "X_1"])
def test_ordinary_names_stay_allowed(name: str, tmp_path: Path) -> None:
    assert build_system(_system(name=name)).name == name
    assert output_folder({"system": {"name": name}}, tmp_path) == tmp_path / name


def test_symlinked_output_folder_cannot_leave_the_root(tmp_path: Path) -> None:
    (tmp_path / "outputs").mkdir()
    (tmp_path / "elsewhere").mkdir()
    (tmp_path / "outputs" / "good").symlink_to(tmp_path / "elsewhere")
    with pytest.raises(ConfigError, match="outside"):
        output_folder({"system": {"name": "good"}}, tmp_path / "outputs")


@pytest.mark.parametrize("name", ["/abs/dir", "../../../x", "."])
def test_cli_writes_nothing_outside_outputs(tmp_path: Path, name: str) -> None:
    work = tmp_path / "a" / "b" / "c"
    work.mkdir(parents=True)
    conf = conf_dir(work, {"good": GOOD.replace("name: good", f'name: "{name}"')})
    before = sorted(p for p in tmp_path.rglob("*"))
    res = collocate("model", "--config-dir", str(conf), "system=good", cwd=work, timeout=60)
    assert res.returncode == 2 and "name" in res.stderr and "Traceback" not in res.stderr, res.stderr
    assert sorted(p for p in tmp_path.rglob("*") if "__pycache__" not in p.parts) == before


def test_explicit_output_dir_is_honoured(tmp_path: Path) -> None:
    conf = conf_dir(tmp_path, {"good": GOOD})
    res = collocate("model", "--config-dir", str(conf), "system=good", f"output_dir={tmp_path / 'mine'}", cwd=tmp_path, timeout=60)
    assert res.returncode == 0, res.stderr
    assert (tmp_path / "mine" / "model.h5").is_file()


from collocate.report.text import inspect_text, printable, summary  # noqa: E402
from collocate.artifacts.schema import Artifact, read_artifact, write_artifact  # noqa: E402

FORGED = ["x\nFAKE: COLLOCATED", "x\rFAKE: COLLOCATED", "\x1b[2K\x1b[1AFAKE", "x\u2028FAKE", "\u202eDETALLOCOC",
          "nul\x00byte", "bell\x07", "x\x85FAKE"]


@pytest.mark.parametrize("text", FORGED)
def test_printable_escapes_control_and_invisible_characters(text: str) -> None:
    out = printable(text)
    assert out.isprintable() and "\n" not in out and "\x1b" not in out
    assert printable("plain text, ünïcödé, θ_u = (y, q)") == "plain text, ünïcödé, θ_u = (y, q)"


@pytest.mark.parametrize("text", [t for t in FORGED if "\x00" not in t])  # HDF5 strings cannot hold NUL
def test_tampered_artifact_strings_cannot_forge_lines(tmp_path: Path, text: str) -> None:
    art = Artifact(stage="model", system=text, config="",
                   data={"n": 1, "m": 1, "has_closed_form": True, "has_dynamics": False, "coordinates": [text]})
    path = write_artifact(art, tmp_path / "model.h5")
    back = read_artifact(path)
    for out in (summary(back, path), inspect_text(back)):
        for line in out.splitlines():
            assert not line.lstrip("\u202e").startswith(("FAKE", "DETALL")) and line.isprintable(), out


def test_inspect_escapes_a_forged_system_name(tmp_path: Path) -> None:
    art = Artifact(stage="model", system="x\nFAKE: COLLOCATED\x1b[0m", config="",
                   data={"n": 1, "m": 1, "has_closed_form": True, "has_dynamics": False, "coordinates": ["q"]})
    path = write_artifact(art, tmp_path / "model.h5")
    res = collocate("inspect", str(path), cwd=tmp_path, timeout=60)
    assert res.returncode == 0, res.stderr
    assert not any(line.startswith("FAKE") for line in res.stdout.splitlines()) and "\x1b" not in res.stdout
    assert "x\\nFAKE: COLLOCATED\\x1b[0m" in res.stdout


# --- the configuration-error contract (item 15) -------------------------------------------------------------

@pytest.mark.parametrize(
    "args, message",
    [
        (("simulate", "system=double_well", "simulation.t_end=-1"), "simulation.t_end: must be a positive, finite horizon"),
        (("simulate", "system=double_well", "simulation.t_end=inf"), "simulation.t_end: must be a positive, finite horizon"),
        (("simulate", "system=double_well", "simulation.solver.output_dt=1e-9"), "choose a larger output_dt"),
        (("simulate", "system=double_well", "simulation.solver.rtol=-1"), "rtol, atol, max_step and output_dt"),
        (("check", "system=double_well", "check.samples=1000000000"), "check.samples: 1000000000 is larger"),
        (("synthesize", "system=double_well", "synthesize.quadrature_nodes=1000000"), "quadrature_nodes: 1000000"),
        (("synthesize", "system=double_well", "synthesize.samples=1e9"), "synthesize.samples"),
        (("gains", "system=double_well", "gains.samples=1e9"), "gains.samples"),
        (("model", "system=double_well", "system.name=null"), "name is required"),
        (("model", "system=double_well", "system.name=../x"), "is not allowed"),
    ],
    ids=["t_end<0", "t_end=inf", "output_dt", "rtol", "check.samples", "nodes", "syn.samples", "gains.samples",
         "no-name", "dotdot-name"],
)
def test_configuration_errors_exit_2_in_one_line(tmp_path: Path, args: tuple[str, ...], message: str) -> None:
    res = collocate(*args, cwd=tmp_path, timeout=120)
    assert res.returncode == 2, res.stdout + res.stderr
    assert message in res.stderr and "Traceback" not in res.stderr, res.stderr
    assert len(res.stderr.strip().splitlines()) <= 2, res.stderr


def test_a_failed_sweep_job_is_a_clean_error_and_the_others_run(tmp_path: Path) -> None:
    conf = conf_dir(tmp_path, {"good": GOOD, "nocoords": GOOD.replace("coordinates: [x1, x2]\n", "")})
    res = collocate("model", "--config-dir", str(conf), "-m", "system=nocoords,good", cwd=tmp_path, timeout=60)
    assert res.returncode != 0 and "Traceback" not in res.stderr, res.stderr
    assert "'coordinates' is required" in res.stderr and "a sweep job failed" in res.stderr
    assert (tmp_path / "outputs/multirun/system=nocoords,good/system=good/model.h5").is_file()


def test_closed_pipe_keeps_the_exit_status_without_traceback(tmp_path: Path) -> None:
    # `true` exits at once: the pipe is closed long before collocate (≈ 1 s of start-up) writes its first line
    cmd = f"{sys.executable} -m collocate check system=satellite | true; exit ${{PIPESTATUS[0]}}"
    res = subprocess.run(["bash", "-c", cmd], cwd=tmp_path, capture_output=True, text=True, timeout=60,
                         env={**os.environ, "COLLOCATE_PROGRESS": "0"})
    assert res.returncode == 3 and "Traceback" not in res.stderr and "Broken pipe" not in res.stderr, res.stderr


def test_inspect_and_sweep_report_on_malformed_files_are_clean_errors(tmp_path: Path) -> None:
    (tmp_path / "junk.h5").write_bytes(b"not hdf5 at all")
    (tmp_path / "sweep" / "job=1").mkdir(parents=True)
    (tmp_path / "sweep" / "job=1" / "simulate.h5").write_bytes(b"\x89HDF\r\n\x1a\n truncated")
    art = Artifact(stage="simulate", system="good", config="[1, 2]", data={"labels": ["pd"]})  # a layout we do not know
    write_artifact(art, tmp_path / "sweep2" / "job=1" / "simulate.h5")
    for args in (("inspect", "junk.h5"), ("inspect", "sweep2/job=1/simulate.h5"), ("sweep-report", "sweep"),
                 ("sweep-report", "sweep2")):
        res = collocate(*args, cwd=tmp_path, timeout=60)
        assert res.returncode == 2 and "Traceback" not in res.stderr, (args, res.stderr)
        assert len(res.stderr.strip().splitlines()) == 1 and res.stderr.startswith("error: "), (args, res.stderr)


# --- artifacts do not depend on where the system file lies (item 16) ----------------------------------------

def test_two_copies_of_a_system_file_give_identical_artifacts(tmp_path: Path) -> None:
    digests = []
    for folder in ("first/place", "second"):
        conf = conf_dir(tmp_path / folder, {"good": GOOD})
        res = collocate("check", "--config-dir", str(conf), "system=good", cwd=tmp_path / folder, timeout=60)
        assert res.returncode == 0, res.stderr
        digests.append([(tmp_path / folder / "outputs/good/default" / f"{s}.h5").read_bytes() for s in ("model", "check")])
        assert str(tmp_path).encode() not in digests[-1][0] + digests[-1][1]
    assert digests[0] == digests[1]


def test_source_stays_in_error_messages(tmp_path: Path) -> None:
    conf = conf_dir(tmp_path, {"good": GOOD.replace('"k*x1**2/2 + x2**2/2"', '"k*x1**2/2 + zz"')})
    res = collocate("model", "--config-dir", str(conf), "system=good", cwd=tmp_path, timeout=60)
    assert res.returncode == 2 and "good.yaml: potential_energy" in res.stderr, res.stderr


@pytest.mark.parametrize(
    "text, message",
    [
        (bomb(9).replace("name: bomb", "system: {name: bomb}"), "params.yaml:3:5: YAML anchor"),
        ("system: {name: x, description: '${oc.env:HOME}'}\n", "system.description: interpolation"),
        ("system: {name: x}\nsystem: {name: y}\n", "params.yaml:2:1: duplicate key"),
    ],
    ids=["bomb", "interpolation", "duplicate"],
)
def test_params_file_is_checked_like_a_config_file(tmp_path: Path, text: str, message: str) -> None:
    (tmp_path / "params.yaml").write_text(text)
    res = collocate("model", "--params", "params.yaml", cwd=tmp_path, timeout=30)
    assert res.returncode == 2 and message in res.stderr and "Traceback" not in res.stderr, res.stderr


def test_actuation_files_are_data_too(tmp_path: Path) -> None:
    conf = conf_dir(tmp_path, {"good": GOOD})
    (conf / "actuation").mkdir()
    (conf / "actuation" / "mine.yaml").write_text("name: mine\nactuators: ${oc.env:HOME}\n")
    res = collocate("model", "--config-dir", str(conf), "system=good", cwd=tmp_path, timeout=30)
    assert res.returncode == 2 and "mine.yaml:2:12: interpolation" in res.stderr, res.stderr

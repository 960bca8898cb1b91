"""Per-stage ``--help`` and shell completion of the command line: what the stage does, what it reads and writes, its settings with
their defaults (the stage's sections of ``conf/config.yaml``, comments included), the flags, exit codes and an
example.

A stage command hands its arguments to hydra untouched, and hydra's own ``--help`` prints the whole composed
config headed "main is powered by Hydra" whatever the stage; the stage commands answer ``--help`` / ``-h``
themselves with :func:`stage_help` and leave hydra's help behind ``--hydra-help``.

Shell completion is click's (``eval "$(_COLLOCATE_COMPLETE=bash_source collocate)"``): hydra's own
(``--shell-completion``) completes ``python script.py`` command lines, not a click group's subcommands;
:func:`complete_override` gives the stage commands' overrides (groups and their options, setting keys).
"""

from __future__ import annotations

import textwrap
from importlib.resources import files

import click

from collocate.stages import ORDER, stage_module
from collocate.stages.config_keys import SECTION_KEYS, controller_keys
from collocate.cli.stage_docs import STAGE_DOCS, STRICT_STAGES


def config_block(text: str, key: str) -> str:
    """The top-level block ``key:`` of a YAML text: the comment lines right above it, its line and every
    indented or comment line below it, verbatim (so the defaults come with their comments).

    Returns "" when ``text`` has no top-level ``key``.
    """
    lines = text.splitlines()
    start = next((i for i, ln in enumerate(lines) if ln.startswith(f"{key}:")), None)
    if start is None:
        return ""
    first = start
    while first > 0 and lines[first - 1].startswith("#"):
        first -= 1
    end = start + 1
    while end < len(lines) and lines[end].startswith((" ", "#")) and lines[end].strip():
        end += 1
    return "\n".join(lines[first:end])


def _controllers() -> list[str]:
    folder = files("collocate.conf").joinpath("controller")
    return sorted(p.name[:-5] for p in folder.iterdir() if p.name.endswith(".yaml"))


def _settings(stage: str) -> str:
    """The settings a stage reads: its sections of conf/config.yaml (and the default controller's file)."""
    conf = files("collocate.conf")
    root = conf.joinpath("config.yaml").read_text(encoding="utf-8")
    sections = [s for name in (ORDER if stage == "run" else (stage,)) for s in stage_module(name).SECTIONS]
    blocks: list[str] = []
    for section in sections:
        if section == "system":
            blocks.append("system: <name>   # group: conf/system/<name>.yaml (`collocate systems` lists them)")
        elif section == "actuation":
            blocks.append("actuation: null  # group: conf/actuation/<name>.yaml, a soft model's tendon routing")
        elif section == "controller":
            default = conf.joinpath("controller", "p_sati_d.yaml").read_text(encoding="utf-8").rstrip()
            blocks.append(f"controller: p_sati_d   # group, one of: {', '.join(_controllers())}; "
                          "its keys (conf/controller/p_sati_d.yaml):\n"
                          + "\n".join(f"  {ln}" for ln in default.splitlines()))
        elif section == "baselines":
            blocks.append("baselines: {pd_plus_q: ...}   # controllers simulated beside the selected one "
                          "(simulation.compare=false skips them)")
        else:
            blocks.append(config_block(root, section) or f"{section}: (see conf/config.yaml)")
    return "\n".join(blocks)


def _indent(text: str, by: str = "  ") -> str:
    return "\n".join(by + ln if ln else ln for ln in text.splitlines())


def stage_help(stage: str) -> str:
    """The text of ``collocate STAGE --help`` (plain text, printed as is)."""
    doc = STAGE_DOCS[stage]
    does = textwrap.fill(doc.does, width=100, initial_indent="  ", subsequent_indent="  ")
    codes = "" if doc.exit_codes == "—" else f"; {doc.exit_codes}"
    strict = ("  --strict           exit 4 when a condition of Cor. 2 is violated (the gains stage run or reused)\n"
              if stage in STRICT_STAGES else "")
    return f"""Usage: collocate [--debug] {stage} [OVERRIDES]... [FLAGS]

{does}

Reads:  {doc.reads}
Writes: {doc.writes}

Settings (key=value overrides; defaults from conf/config.yaml):
{_indent(_settings(stage))}

Flags:
{strict}  --params FILE      run on a config composed beforehand (dvc's params.yaml); no other overrides
  --debug            full tracebacks on errors (before or after the command; exit codes unchanged)
  --config-dir DIR   also read DIR/system/*.yaml (your own systems) and DIR's other groups
  -m, --multirun     a sweep: key=a,b runs one job per value (hydra/launcher=joblib for parallel jobs)
  --cfg job          print the resolved config and exit
  --hydra-help       hydra's own help (overrides grammar, launchers, --info, ...)
  -h, --help         this help

Exit codes: 0 success, 1 other failure, 2 usage or configuration error{codes}.

Example:
  {doc.example}
"""


_GROUPS = ("system", "actuation", "controller", "sensitivity", "experiment")


def _options(group: str) -> list[str]:
    folder = files("collocate.conf").joinpath(group)
    return sorted(p.name[:-5] for p in folder.iterdir() if p.name.endswith(".yaml")) if folder.is_dir() else []


def override_candidates(incomplete: str) -> list[str]:
    """Completions of one stage-command argument: ``group=option`` of the shipped config groups
    (``+sensitivity=``, ``+experiment=`` are appended groups), and ``section.key=`` of every stage setting
    and controller key.
    """
    if incomplete.startswith("-"):  # flags are hydra's and ours, parsed by hand: not completed
        return []
    plus = incomplete.startswith("+")
    key, eq, _ = incomplete.lstrip("+").partition("=")
    if eq:  # a value: the options of a config group
        group = key if key in _GROUPS else ""
        return [f"{'+' if plus else ''}{group}={o}" for o in _options(group)
                if group and f"{group}={o}".startswith(incomplete.lstrip("+"))]
    keys = [f"{g}=" if g in ("system", "actuation", "controller") else f"+{g}=" for g in _GROUPS]
    keys += [f"{section}.{k}=" for section, spec in SECTION_KEYS.items() for k in spec]
    keys += [f"controller.{k}=" for k in sorted(set().union(*controller_keys().values())) if k != "name"]
    keys += ["targets=", "output_dir="]
    return [k for k in keys if k.startswith(incomplete)]


def complete_override(ctx: click.Context, param: click.Parameter, incomplete: str) -> list[str]:
    """click's shell completion of a stage command's overrides (:func:`override_candidates`).

    bash splits a word at ``=`` (COMP_WORDBREAKS): ``system=sa`` arrives as ``system``, ``=``, ``sa``, and
    bash replaces only ``sa``; then the candidates are the values alone.
    """
    before = [str(a) for a in (ctx.params.get(param.name or "") or ())]
    if len(before) >= 2 and before[-1] == "=":
        return [c.split("=", 1)[1] for c in override_candidates(f"{before[-2]}={incomplete}")]
    if before and before[-1].endswith("="):  # `system=` then TAB: the word after the break is empty
        return [c.split("=", 1)[1] for c in override_candidates(f"{before[-1]}{incomplete}")]
    return override_candidates(incomplete)

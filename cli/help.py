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
from dataclasses import dataclass
from importlib.resources import files

import click

from collocate.stages import ORDER, stage_module
from collocate.stages.config_keys import SECTION_KEYS, controller_keys


@dataclass(frozen=True)
class StageDoc:
    """What ``collocate STAGE --help`` says about one stage.

    Attributes
    ----------
    short : str
        The one line of ``collocate --help``'s command list (no period inside: click would cut it there).
    does : str
        What the stage computes, with the paper's equation numbers.
    reads, writes : str
        The artifacts it reads from and writes to the output folder.
    exit_codes : str
        The stage's exit codes besides 0 (success), 1 (other failure) and 2 (usage or configuration error).
    example : str
        One command line.
    """

    short: str
    does: str
    reads: str
    writes: str
    exit_codes: str
    example: str


_OUT = "the output folder (outputs/<system>/ by default; `output_dir=DIR` sets it)"

STAGE_DOCS: dict[str, StageDoc] = {
    "model": StageDoc(
        "Build the model: M, bias forces, potential, damping and A(q)",
        "Builds the model of the selected system (M(q), c(q, q̇), ∂U/∂q, ∂F/∂q̇, A(q)) from its YAML file "
        "(conf/system/<name>.yaml or --config-dir DIR/system/<name>.yaml) and an `actuation=` routing.",
        "the system config only", f"model.h5 in {_OUT}", "—", "collocate model system=satellite"),
    "check": StageDoc(
        "Collocation test (eq. 4) and rank of A(q); exit 3 if not collocated",
        "Tests whether every needed column of A(q) is a gradient (eq. (4)), symbolically with sympy or by "
        "finite differences; surveys the rank of A over the domain; selects A_a (eq. (9)) or the columns of "
        "an overactuated system (Cor. 1).",
        "model.h5 (rebuilt when missing or stale)", f"check.h5 in {_OUT}",
        "3 not collocated, or a column undecided", "collocate check system=satellite"),
    "synthesize": StageDoc(
        "Actuation coordinates y = g(q) and theta = h(q) (Thm 1, Cor 1, Thm 2); exit 5 if not verified",
        "Builds y = g(q) with J_g = Aᵀ and θ = h(q) = (y, θ_u) that puts the input in the form (I; 0) u, in "
        "closed form or by Gauss–Legendre quadrature of the homotopy integral, and verifies both on samples.",
        "model.h5, check.h5", f"synthesize.h5 in {_OUT}",
        "3 not collocated (names the failing columns), 5 verification failed (the artifact is still written)",
        "collocate synthesize system=pcc system.bodies=4"),
    "gains": StageDoc(
        "Targets, gains and the certificate of Cor. 2; --strict: exit 4 if violated",
        "Turns the targets into θ_ad, selects the controller's gains and certifies them (Cor. 2: K_P > αI, "
        "conditions (21)-(22), γ > γ̄ for P-satI-D (24)); per target the equilibrium residual of q_d, the "
        "holding inputs and the quasi-static integral rates.",
        "model.h5, check.h5, synthesize.h5", f"gains.h5 in {_OUT}",
        "4 a condition of Cor. 2 violated and --strict (or gains.strict=true), 5 coordinates not verified",
        "collocate gains system=double_well controller=pd_plus controller.k_d=1 --strict"),
    "simulate": StageDoc(
        "Simulate the closed loop(s): PD+ (23), P-satI-D (24), PD+ in q (25)",
        "Simulates the selected controller and every baseline on the targets with an implicit stiff solver; "
        "prints |θ̃_a| and the tip error per window against eq(θ_ad) and q_d, saturation and crossing times.",
        "model.h5 … gains.h5", f"simulate.h5 and metrics.json in {_OUT}",
        "1 a run stopped (solver failure, NaN, invalid state; the partial trajectory is written), 5 coordinates "
        "not verified", "collocate simulate system=double_well controller=pd_plus controller.k_d=1"),
    "plot": StageDoc(
        "Figures 6-8, energy and Lyapunov plots, tip error (PNG and PDF)",
        "Draws the paper's Figs. 6–8 (inputs, coordinates per window, shapes), energy / Lyapunov functions and "
        "the tip error against both references.",
        "model.h5 … simulate.h5", f"plot.h5 and figures/*.png|pdf in {_OUT}", "—", "collocate plot"),
    "run": StageDoc(
        "Every stage that applies, in order (recomputes all)",
        "Runs model, check, synthesize, gains, simulate and plot in order, recomputing each; stops before the "
        "stages that do not apply (e.g. no gains for a system given by A(q) only).",
        "the system config", f"every stage's artifact in {_OUT}",
        "those of the stage that ends the run (3, 4 with --strict, 5; 1 when a simulation stopped)",
        "collocate run system=spring_mechanism"),
}

#: Flags every stage command understands besides hydra's own (``--strict`` only where the gains stage runs).
STRICT_STAGES: frozenset[str] = frozenset({"gains", "simulate", "plot", "run"})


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

"""The ``collocate`` command line: a thin click group over hydra-configured stages.

Stage commands (``model``, ``check``, ``synthesize``, ``run``) hand their arguments to hydra untouched,
so every hydra feature works: overrides (``system=satellite``), ``-m`` sweeps, launchers, ``--cfg job``,
``--config-dir DIR``. Exit codes: 0 success (for ``check``: collocated), 3 not collocated (or
undecided), 2 usage or configuration error, 1 any other failure, 4 (``gains --strict``) gain conditions
violated, 5 synthesis not verified (``synthesize``, and ``gains``/``simulate`` refusing its coordinates).

Start-up: this module imports click and nothing heavy. What a command needs is loaded when it runs,
through :data:`_MODULES` and :func:`_load` — the one place where collocate defers imports (issue 12:
`--help`, `systems` and `inspect` stay well under a second, without hydra, scipy, the simulator or
matplotlib; a stage command loads :mod:`collocate.cli.stage_commands`, which imports hydra and the runner
at its top). Every module named there lies below the cli, so no import cycle hides behind it.
"""

from __future__ import annotations

import importlib
import json
import os
import signal
import sys
import warnings
from pathlib import Path
from types import ModuleType
from typing import Any

import click

from collocate.cli.common import DEBUG_ENV, EXIT_USAGE, EXIT_FAILURE, echo as _echo
from collocate.cli.stage_docs import STAGE_DOCS, STRICT_STAGES

#: The modules the commands load when they run (see the module docstring), by short name.
_MODULES: dict[str, str] = {
    "stage_commands": "collocate.cli.stage_commands",  # hydra, the runner, the theory's errors
    "help": "collocate.cli.help",  # a stage's --help and completion: its settings (the config keys, the laws)
    "output": "collocate.cli.output",  # warnings' and joblib's presentation
    "runner": "collocate.stages.runner",  # export_status for `inspect` of simulate.h5 / plot.h5
    "schema": "collocate.artifacts.schema",  # h5py
    "cache": "collocate.artifacts.cache",
    "text": "collocate.report.text",  # systems (builds every model: sympy, the GVS engine), inspect
    "sweep": "collocate.report.sweep",
    "folders": "collocate.stages.folders",  # `runs`
    "plots": "collocate.report.plots",  # matplotlib (≈ 0.3 s)
    "run_report": "collocate.report.run_report",  # `collocate report` (matplotlib)
}

#: Stages whose modules define ``exports`` (files written beside the artifact); a test keeps it in step.
EXPORTING: frozenset[str] = frozenset({"simulate", "plot"})


def _load(name: str) -> ModuleType:
    """The module ``_MODULES[name]``, imported on first use."""
    return importlib.import_module(_MODULES[name])


_HYDRA_CMD = dict(
    context_settings=dict(ignore_unknown_options=True, allow_extra_args=True, help_option_names=[]),
    add_help_option=False,
)


def _complete_override(ctx: click.Context, param: click.Parameter, incomplete: str) -> list[str]:
    """Completion of a stage command's overrides (:func:`collocate.cli.help.complete_override`)."""
    return _load("help").complete_override(ctx, param, incomplete)


def _stage_command(stage: str) -> click.Command:
    doc = STAGE_DOCS[stage]

    @click.command(stage, help=doc.does, short_help=doc.short, **_HYDRA_CMD)  # type: ignore[arg-type]
    @click.argument("overrides", nargs=-1, type=click.UNPROCESSED, shell_complete=_complete_override)
    def command(overrides: tuple[str, ...]) -> None:
        if "--help" in overrides or "-h" in overrides:  # ours; hydra's own is behind --hydra-help
            _echo(_load("help").stage_help(stage))
            return
        if any(o in ("-sc", "--shell-completion") or o.startswith("--shell-completion=") for o in overrides):
            _echo(f"error: hydra's shell completion does not work through `collocate {stage}`; use click's: "
                  f'eval "$({_COMPLETE_ENV}=bash_source collocate)" (or zsh_source, fish_source)', err=True)
            raise SystemExit(EXIT_USAGE)
        if "--debug" in overrides:  # accepted after the subcommand too (`collocate check --debug ...`)
            _set_debug()
            overrides = tuple(o for o in overrides if o != "--debug")
        if "--strict" in overrides and stage not in STRICT_STAGES:
            _echo(f"error: --strict applies to the gains stage and the commands that run it "
                  f"({', '.join(sorted(STRICT_STAGES))}), not to `{stage}`", err=True)
            raise SystemExit(EXIT_USAGE)
        _load("stage_commands").run_stage(stage, overrides)

    return command


_COMPLETE_ENV = "_COLLOCATE_COMPLETE"  # click's completion variable for the `collocate` program


def _set_debug() -> None:
    """--debug: tracebacks from our handlers and from hydra's (the exit codes stay those without it)."""
    os.environ[DEBUG_ENV] = "1"
    os.environ["HYDRA_FULL_ERROR"] = "1"


class _Group(click.Group):
    """The command group; its help lists the stage commands in pipeline order (click sorts them)."""

    def list_commands(self, ctx: click.Context) -> list[str]:
        return [*(s for s in STAGE_DOCS if s in self.commands), *sorted(set(self.commands) - set(STAGE_DOCS))]


@click.group(cls=_Group, context_settings=dict(help_option_names=["-h", "--help"]))
@click.option("--debug", is_flag=True, help="Show full tracebacks on errors (exit codes unchanged).")
@click.version_option(package_name="collocate")
def cli(debug: bool) -> None:
    """collocate: input decoupling of Lagrangian systems (Pustina et al., IEEE T-RO 2024).

    \b
    Stage commands take hydra overrides, e.g.
      collocate check system=satellite
      collocate check -m system=satellite,spring_mechanism
      collocate run --cfg job
      collocate check --config-dir examples system=cartpole
    `collocate COMMAND --help` describes a command (settings, flags, exit codes);
    `collocate COMMAND --hydra-help` prints hydra's own help.
    Shell completion: eval "$(_COLLOCATE_COMPLETE=bash_source collocate)" (zsh_source, fish_source).
    """
    if debug:
        _set_debug()


for _stage in STAGE_DOCS:
    cli.add_command(_stage_command(_stage))


@cli.command("systems", short_help="List the systems: name, n, m, description")
@click.option("--config-dir", type=click.Path(exists=True, file_okay=False), default=None, help="Extra system configs.")
def systems_cmd(config_dir: str | None) -> None:
    """List the available systems: name, n, m and one line of description."""
    _echo(_load("text").system_table(Path(config_dir) if config_dir else None))


@cli.command("runs", short_help="List the results folders: system, key, stages, status")
@click.argument("root", type=click.Path(file_okay=False), default="outputs")
def runs_cmd(root: str) -> None:
    """List the results under ROOT (default outputs/): system, key (the settings), stages present, status."""
    printable = _load("text").printable
    entries = _load("folders").list_runs(Path(root))
    if not entries:
        _echo(f"no results under {printable(root)} (run e.g. `collocate run`)")
        return
    width = max(len(printable(e.key)) for e in entries)
    _echo(f"{'system':<16} {'key':<{width}}  {'stages':<42} status")
    for e in entries:
        _echo(f"{printable(e.system):<16} {printable(e.key):<{width}}  {' '.join(e.stages):<42} {printable(e.status)}")


@cli.command("inspect", short_help="Summary of an artifact (--json for scripts)")
@click.argument("path", type=click.Path(exists=True, dir_okay=False))
@click.option("--json", "as_json", is_flag=True, help="Machine-readable output (stable, documented in the README).")
@click.option("--include-binary", is_flag=True,
              help="The bytes of binary payloads (plot.h5's figures) instead of their size and sha256.")
def inspect_cmd(path: str, as_json: bool, include_binary: bool) -> None:
    """Summarize an artifact: stage, system, verdicts, expressions, residuals, provenance; for gains.h5 and
    simulate.h5 the controller, gains and targets that produced it."""
    schema, text_mod = _load("schema"), _load("text")
    printable = text_mod.printable
    try:
        art = schema.read_artifact(path)
        text = (json.dumps(text_mod.inspect_dict(art, include_binary), indent=2, sort_keys=True) if as_json
                else text_mod.inspect_text(art, include_binary))
    except schema.ArtifactError as exc:
        _echo(f"error: {printable(exc)}", err=True)
        sys.exit(EXIT_USAGE)
    except (AttributeError, KeyError, IndexError, TypeError, ValueError) as exc:  # a readable file of a layout we do not know
        _echo(f"error: {printable(path)}: not a collocate artifact of a known layout "
              f"({type(exc).__name__}: {printable(exc)}); rerun the stage that writes it", err=True)
        sys.exit(EXIT_USAGE)
    # only the stages that export files beside their artifact need the runner (and the stage module)
    status = _load("runner").export_status(art) if art.stage in EXPORTING else {}
    for name, state in status.items():
        if state != "current":  # e.g. a kill between the artifact's and metrics.json's replacement
            _echo(
                f"warning: {printable(Path(path).parent / name)} is {state}: it does not match {printable(path)}; "
                f"`collocate {art.stage}` (or any later stage) rewrites it",
                err=True,
            )
    _echo(text)


@cli.command("report", short_help="Rebuild report.md and report.html of a run from its artifacts")
@click.argument("path", type=click.Path(exists=True))
def report_cmd(path: str) -> None:
    """Rebuild report.md and report.html of a run from its artifacts (PATH: the folder or one of its .h5)."""
    schema, printable = _load("schema"), _load("text").printable
    folder = Path(path) if Path(path).is_dir() else Path(path).parent
    try:
        written = _load("run_report").write_report(folder)
    except schema.ArtifactError as exc:
        _echo(f"error: {printable(exc)}", err=True)
        sys.exit(EXIT_USAGE)
    except schema.StorageError as exc:
        _echo(f"error: {printable(exc)}", err=True)
        sys.exit(EXIT_FAILURE)
    _echo("wrote " + " and ".join(printable(p) for p in written))


@cli.group("cache", short_help="The shared artifact cache: info, clear")
def cache_group() -> None:
    """The shared artifact cache (default outputs/.cache): sweep jobs and later runs reuse model, check,
    synthesize (and any upstream stage) computed with the same settings and code."""


_CACHE_DIR_OPTION = click.option("--cache-dir", type=click.Path(file_okay=False), default=None,
                                 help="The cache folder (default: outputs/.cache, as the `cache_dir` setting).")


def _cache_at(cache_dir: str | None) -> Any:
    """The :class:`~collocate.artifacts.cache.ArtifactCache` at ``cache_dir`` (default ``outputs/.cache``)."""
    return _load("cache").ArtifactCache(Path(cache_dir) if cache_dir else Path("outputs") / ".cache")


@cache_group.command("info")
@_CACHE_DIR_OPTION
def cache_info_cmd(cache_dir: str | None) -> None:
    """Entries and size per stage."""
    cache = _cache_at(cache_dir)
    usage = cache.usage()
    printable = _load("text").printable
    lines = [f"cache {printable(cache.root)}", f"{'stage':<12} {'entries':>8} {'size':>12}"]
    lines += [f"{u.stage:<12} {u.entries:>8} {_size(u.size):>12}" for u in usage]
    lines.append(f"{'total':<12} {sum(u.entries for u in usage):>8} {_size(sum(u.size for u in usage)):>12}")
    _echo("\n".join(lines))


@cache_group.command("clear")
@_CACHE_DIR_OPTION
def cache_clear_cmd(cache_dir: str | None) -> None:
    """Remove every entry (an entry another run is computing right now is left to it)."""
    cache = _cache_at(cache_dir)
    removed, busy = cache.clear()
    _echo(f"removed {removed} entries from {_load('text').printable(cache.root)}" + (f"; {busy} busy, left" if busy else ""))


def _size(n: int) -> str:
    """Bytes in binary units (``12.3 MiB``)."""
    for unit in ("B", "KiB", "MiB", "GiB"):
        if n < 1024 or unit == "GiB":
            return f"{n} {unit}" if unit == "B" else f"{n:.1f} {unit}"
        n /= 1024  # type: ignore[assignment]
    return f"{n} B"


@cli.command("sweep-report", short_help="Metrics of every job of a sweep: table, CSV, plot")
@click.argument("sweep_dir", type=click.Path(exists=True, file_okay=False))
@click.option("--x", "x_key", default=None, help="Swept key on the x axis (default: the first numeric one).")
@click.option("--y", "y_key", default=None,
              help="Metric on the y axis (default: tip_error_ss_mean for soft models, theta_error_ss_mean for rigid ones).")
def sweep_report_cmd(sweep_dir: str, x_key: str | None, y_key: str | None) -> None:
    """Metrics of every job of one sweep: a table (stdout and DIR/sweep_report.csv) and a plot
    (DIR/sweep_report.png|pdf, the metric against a swept parameter, one series per controller and one per
    baseline). Exit 2: no job, a folder mixing sweeps, an unknown --x/--y (the valid ones are listed)."""
    sweep, plots = _load("sweep"), _load("plots")
    schema, printable = _load("schema"), _load("text").printable

    root = Path(sweep_dir)
    try:
        rows, keys = sweep.collect(root)
        if not rows:
            raise sweep.SweepError(f"{root}: no job folder with a simulate.h5 (run `collocate simulate -m ...` first)")
        x, y = sweep.plot_axes(rows, keys, x_key, y_key)
    except (schema.ArtifactError, sweep.SweepError) as exc:
        hint = " (delete or rerun that job)" if isinstance(exc, schema.ArtifactError) else ""
        _echo(f"error: {printable(exc)}{hint}", err=True)
        sys.exit(EXIT_USAGE)
    except (AttributeError, KeyError, IndexError, TypeError, ValueError) as exc:  # json/yaml of a job that is not ours
        _echo(f"error: {printable(root)}: a job's simulate.h5 has an unknown layout ({type(exc).__name__}: "
              f"{printable(exc)}); delete or rerun that job", err=True)
        sys.exit(EXIT_USAGE)
    _echo(sweep.to_table(rows, keys))
    try:
        schema.write_bytes_atomic(sweep.to_csv(rows, keys).encode(), root / "sweep_report.csv")
    except schema.StorageError as exc:
        _echo(f"error: {printable(exc)}", err=True)
        sys.exit(EXIT_FAILURE)
    if x is None:
        _echo("note: no numeric swept key: no sweep plot")
    else:
        label = f"{y} ({sweep.metric_unit(rows, y)})"
        plots.save_figure(plots.figure_sweep(sweep.plot_rows(rows, keys, x, y), x, y, group="series", ylabel=label,
                                             logx=True), root / "sweep_report")
    _echo(f"wrote {root / 'sweep_report.csv'}" + ("" if x is None else f" and {root / 'sweep_report'}.png|pdf "
                                                  f"({printable(y)} against {printable(x)})"))


def _formatwarning(*args: Any, **kwargs: Any) -> str:
    """:func:`collocate.cli.output.formatwarning`, loaded when a warning is first shown."""
    return _load("output").formatwarning(*args, **kwargs)


def main() -> None:
    """Console-script entry point."""
    if hasattr(signal, "SIGXFSZ"):  # past `ulimit -f` a write fails with EFBIG instead of killing us
        signal.signal(signal.SIGXFSZ, signal.SIG_IGN)
    warnings.formatwarning = _formatwarning  # the process's presentation, set once here
    cli(prog_name="collocate")


if __name__ == "__main__":
    main()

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
import signal
import sys
import os
from pathlib import Path
from types import ModuleType
from typing import Any

import click

from collocate.cli.common import DEBUG_ENV, EXIT_USAGE, EXIT_FAILURE, echo as _echo

#: The modules the commands load when they run (see the module docstring), by short name.
_MODULES: dict[str, str] = {
    "stage_commands": "collocate.cli.stage_commands",  # hydra, the runner, the theory's errors
    "runner": "collocate.stages.runner",  # export_status for `inspect` of simulate.h5 / plot.h5
    "schema": "collocate.artifacts.schema",  # h5py
    "cache": "collocate.artifacts.cache",
    "text": "collocate.report.text",  # systems (builds every model: sympy, the GVS engine), inspect
    "sweep": "collocate.report.sweep",
    "folders": "collocate.stages.folders",  # `runs`
    "plots": "collocate.report.plots",  # matplotlib (≈ 0.3 s)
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


def _stage_command(stage: str, help_text: str) -> click.Command:
    @click.command(stage, help=help_text, **_HYDRA_CMD)  # type: ignore[arg-type]
    @click.argument("overrides", nargs=-1, type=click.UNPROCESSED)
    def command(overrides: tuple[str, ...]) -> None:
        _load("stage_commands").run_stage(stage, overrides)

    return command


@click.group(context_settings=dict(help_option_names=["-h", "--help"]))
@click.option("--debug", is_flag=True, help="Show full tracebacks on errors.")
@click.version_option(package_name="collocate")
def cli(debug: bool) -> None:
    """collocate: input decoupling of Lagrangian systems (Pustina et al., IEEE T-RO 2024).

    Stage commands take hydra overrides, e.g. `collocate check system=satellite`,
    `collocate check -m system=satellite,spring_mechanism`, `collocate run --cfg job`,
    `collocate check --config-dir examples system=cartpole`. Use `collocate COMMAND --help` for hydra's help.
    """
    if debug:
        os.environ[DEBUG_ENV] = "1"
        os.environ["HYDRA_FULL_ERROR"] = "1"


for _stage, _help in (
    ("model", "Build the model: M, bias forces, potential, damping and A(q) from the system config."),
    ("check", "Check collocation (eq. (4)) and rank of A(q). Exit 0 collocated, 3 not."),
    ("synthesize", "Synthesize actuation coordinates y = g(q) and θ = h(q) (Thm 1, Cor 1, Thm 2). Exit 5 if not verified."),
    ("gains", "Targets and gains with the certificate of Cor. 2 (K_P > αI, γ > γ̄, (21)-(22)); --strict: exit 4 if violated."),
    ("simulate", "Simulate the closed loop(s) (PD+ (23), P-satI-D (24), q-space PD+ (25)); writes metrics.json."),
    ("plot", "Figures 6-8 and energy/Lyapunov plots (PNG + PDF) under <output>/figures/."),
    ("run", "Run every stage in order."),
):
    cli.add_command(_stage_command(_stage, _help))


@cli.command("systems")
@click.option("--config-dir", type=click.Path(exists=True, file_okay=False), default=None, help="Extra system configs.")
def systems_cmd(config_dir: str | None) -> None:
    """List the available systems: name, n, m and one line of description."""
    _echo(_load("text").system_table(Path(config_dir) if config_dir else None))


@cli.command("runs")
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


@cli.command("inspect")
@click.argument("path", type=click.Path(exists=True, dir_okay=False))
@click.option("--json", "as_json", is_flag=True, help="Machine-readable output (stable, documented in the README).")
def inspect_cmd(path: str, as_json: bool) -> None:
    """Summarize an artifact: stage, system, verdicts, expressions, residuals, provenance."""
    schema, text_mod = _load("schema"), _load("text")
    printable = text_mod.printable
    try:
        art = schema.read_artifact(path)
        text = json.dumps(text_mod.inspect_dict(art), indent=2, sort_keys=True) if as_json else text_mod.inspect_text(art)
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


@cli.group("cache")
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


@cli.command("sweep-report")
@click.argument("sweep_dir", type=click.Path(exists=True, file_okay=False))
@click.option("--x", "x_key", default=None, help="Swept key on the x axis (default: the first numeric one).")
@click.option("--y", "y_key", default="tip_error_ss_mean", show_default=True, help="Summary metric on the y axis.")
def sweep_report_cmd(sweep_dir: str, x_key: str | None, y_key: str) -> None:
    """Metrics of every job of a sweep: a table (stdout and DIR/sweep_report.csv) and a plot
    (DIR/sweep_report.png|pdf, the metric against a swept parameter, one line per controller)."""
    sweep, plots = _load("sweep"), _load("plots")
    schema, printable = _load("schema"), _load("text").printable

    root = Path(sweep_dir)
    try:
        rows, keys = sweep.collect(root)
    except schema.ArtifactError as exc:
        _echo(f"error: {printable(exc)} (delete or rerun that job)", err=True)
        sys.exit(EXIT_USAGE)
    except (AttributeError, KeyError, IndexError, TypeError, ValueError) as exc:  # json/yaml of a job that is not ours
        _echo(f"error: {printable(root)}: a job's simulate.h5 has an unknown layout ({type(exc).__name__}: "
              f"{printable(exc)}); delete or rerun that job", err=True)
        sys.exit(EXIT_USAGE)
    if not rows:
        _echo(f"error: {root}: no job folder with a simulate.h5 (run `collocate simulate -m ...` first)", err=True)
        sys.exit(EXIT_USAGE)
    _echo(sweep.to_table(rows, keys))
    try:
        schema.write_bytes_atomic(sweep.to_csv(rows, keys).encode(), root / "sweep_report.csv")
    except schema.StorageError as exc:
        _echo(f"error: {printable(exc)}", err=True)
        sys.exit(EXIT_FAILURE)
    x = x_key or sweep.numeric_key(rows, keys)
    if x is None:
        _echo("note: no numeric swept key: no sweep plot (choose one with --x)")
    else:
        plots.save_figure(plots.figure_sweep(rows, x, y_key, group="run", logx=True), root / "sweep_report")
    _echo(f"wrote {root / 'sweep_report.csv'}" + ("" if x is None else f" and {root / 'sweep_report'}.png|pdf"))


def main() -> None:
    """Console-script entry point."""
    if hasattr(signal, "SIGXFSZ"):  # past `ulimit -f` a write fails with EFBIG instead of killing us
        signal.signal(signal.SIGXFSZ, signal.SIG_IGN)
    cli(prog_name="collocate")


if __name__ == "__main__":
    main()

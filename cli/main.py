"""The ``collocate`` command line: a thin click group over hydra-configured stages.

Stage commands (``model``, ``check``, ``synthesize``, ``run``) hand their arguments to hydra untouched,
so every hydra feature works: overrides (``system=satellite``), ``-m`` sweeps, launchers, ``--cfg job``,
``--config-dir DIR``. Exit codes: 0 success (for ``check``: collocated), 3 not collocated (or
undecided), 2 usage or configuration error, 1 any other failure, 4 (``gains --strict``) gain conditions
violated, 5 synthesis not verified (``synthesize``, and ``gains``/``simulate`` refusing its coordinates).
"""

from __future__ import annotations

import json
import os
import signal
import sys
from pathlib import Path
from typing import Any, Callable

import click

import collocate.report.text as report
from collocate.artifacts.schema import ArtifactError, StorageError, read_artifact, write_bytes_atomic
from collocate.core.config_files import check_config_dir, load_config_file, reject_interpolations
from collocate.core.expressions import ExpressionError
from collocate.core.settings import ConfigError
from collocate.core.system import ModelError
from collocate.cli.errors import SweepJobFailed
from collocate.report.text import inspect_dict, inspect_text, printable, system_table
from collocate.stages import ORDER, runner
from collocate.stages.config_keys import override_problem
from collocate.stages.runner import export_status
from collocate.stages.synthesize import NotVerified
from collocate.theory.coordinates import NotCollocatedError

EXIT_OK, EXIT_FAILURE, EXIT_USAGE, EXIT_NOT_COLLOCATED, EXIT_NOT_CERTIFIED, EXIT_NOT_VERIFIED = 0, 1, 2, 3, 4, 5
#: Exit code of each verdict of :func:`collocate.report.text.outcome`.
EXIT_OF_OUTCOME = {
    "ok": EXIT_OK,
    "not_collocated": EXIT_NOT_COLLOCATED,
    "not_verified": EXIT_NOT_VERIFIED,
    "not_certified": EXIT_NOT_CERTIFIED,
    "failed": EXIT_FAILURE,
}
_DEBUG_ENV = "COLLOCATE_DEBUG"  # set by --debug; read by the task in this and in launcher processes
_STRICT_ENV = "COLLOCATE_STRICT"  # set by --strict (stage commands)


def _echo(message: str, err: bool = False) -> None:
    """``click.echo`` that survives a closed pipe (``collocate check ... | head -1``).

    The reader has gone: the rest of the output is dropped (stdout pointed at /dev/null, so neither
    this nor the interpreter's final flush raises again) and the command keeps its own exit status.
    """
    try:
        click.echo(message, err=err)
    except BrokenPipeError:
        stream = sys.stderr if err else sys.stdout
        devnull = os.open(os.devnull, os.O_WRONLY)
        try:
            os.dup2(devnull, stream.fileno())
        finally:
            os.close(devnull)


class StageExit(SystemExit):
    """Raised by a task to end a single run with a code; hydra lets SystemExit through untouched."""



def _user_errors() -> tuple[type[BaseException], ...]:
    from omegaconf.errors import OmegaConfBaseException

    return (ModelError, ArtifactError, ConfigError, OmegaConfBaseException, ExpressionError)


def _system_source(hydra_cfg: Any) -> str | None:
    """Which file the selected ``system`` option came from, for error messages.

    Package configs are named ``pkg://collocate.conf/system/<name>.yaml`` (location-independent, so
    artifacts stay byte-identical across clones); a user's ``--config-dir`` file by its path.
    """
    choice = hydra_cfg.runtime.choices.get("system")
    if not choice:
        return None
    for src in hydra_cfg.runtime.config_sources:
        if src.schema == "file":
            candidate = Path(str(src.path)) / "system" / f"{choice}.yaml"
            if candidate.is_file():
                return str(candidate)
        elif src.schema == "pkg" and src.path == "collocate.conf":
            from importlib.resources import files

            if files("collocate.conf").joinpath("system", f"{choice}.yaml").is_file():
                return f"pkg://collocate.conf/system/{choice}.yaml"
    return None


def _execute(stage: str, config: dict[str, Any], out: Path | None, multirun: bool) -> None:
    """Run the pipeline up to ``stage`` on a resolved config, print the summaries, end with the exit code."""
    try:
        if config.get("output_dir"):
            out = Path(str(config["output_dir"]))
        elif out is None:
            out = runner.output_folder(config, Path("outputs"))
        every = stage == "run"
        results = runner.execute(config, ORDER[-1] if every else stage, out, force=every, every=every)
    except StorageError as exc:  # a failed write or a busy folder: one line, nothing left behind
        if os.environ.get(_DEBUG_ENV):
            raise
        click.echo(f"error: {exc}", err=True)
        if multirun:
            raise
        raise StageExit(EXIT_FAILURE) from None
    except NotCollocatedError as exc:
        _echo(f"error: {printable(exc)}", err=True)
        if multirun:
            return
        raise StageExit(EXIT_NOT_COLLOCATED) from None
    except NotVerified as exc:
        click.echo(f"error: {exc}", err=True)
        if multirun:
            return
        raise StageExit(EXIT_NOT_VERIFIED) from None
    except _user_errors() as exc:
        if os.environ.get(_DEBUG_ENV):
            raise
        _echo(f"error: {printable(exc)}", err=True)
        if multirun:
            raise SweepJobFailed(EXIT_USAGE) from None
        raise StageExit(EXIT_USAGE) from None
    except Exception as exc:  # noqa: BLE001 - one clear line; traceback with --debug
        if os.environ.get(_DEBUG_ENV):
            raise
        _echo(f"error: {type(exc).__name__}: {printable(exc)} (rerun with --debug for the traceback)", err=True)
        if multirun:
            raise SweepJobFailed(EXIT_FAILURE) from None
        raise StageExit(EXIT_FAILURE) from None
    for res in results:
        if res.recomputed or stage in (res.stage, "run"):
            _echo(report.summary(res.artifact, res.path))
    code = EXIT_OF_OUTCOME[report.outcome(results[-1].artifact, strict=bool(os.environ.get(_STRICT_ENV)))]
    if code and not multirun:
        raise StageExit(code)


def _task(stage: str) -> Callable[[Any], None]:
    """The hydra task function running the pipeline up to ``stage``."""

    def task(cfg: Any) -> None:
        from hydra.core.hydra_config import HydraConfig
        from hydra.types import RunMode
        from omegaconf import DictConfig, OmegaConf

        hc = HydraConfig.get()
        multirun = hc.mode == RunMode.MULTIRUN
        if multirun:  # no progress bars interleaved from sweep jobs
            os.environ["COLLOCATE_PROGRESS"] = "0"

        try:
            # System configs are data: an interpolation (${oc.env:HOME}, ${now:...}) would put the
            # environment or the clock into artifacts, wherever it came from (file, override).
            for section in ("system", "actuation"):
                if isinstance(cfg.get(section), DictConfig):
                    reject_interpolations(OmegaConf.to_container(cfg[section], resolve=False), section)
            config = OmegaConf.to_container(cfg, resolve=True)
        except _user_errors() as exc:
            _echo(f"error: {printable(exc)}", err=True)
            if multirun:

                raise SweepJobFailed(EXIT_USAGE) from None
            raise StageExit(EXIT_USAGE) from None
        assert isinstance(config, dict)
        source = _system_source(hc)
        if source and isinstance(config.get("system"), dict):
            config["system"].setdefault("source", source)
        _execute(stage, config, Path(hc.runtime.output_dir) if multirun else None, multirun)

    task.__name__ = f"collocate_{stage}"
    task.__qualname__ = task.__name__
    return task


def _config_dirs(overrides: tuple[str, ...]) -> list[Path]:
    """The user config directories named by hydra's ``--config-dir DIR`` / ``-cd DIR`` (or ``=DIR``)."""
    dirs: list[Path] = []
    for i, arg in enumerate(overrides):
        for flag in ("--config-dir", "-cd"):
            if arg == flag and i + 1 < len(overrides):
                dirs.append(Path(overrides[i + 1]))
            elif arg.startswith(flag + "="):
                dirs.append(Path(arg[len(flag) + 1:]))
    return dirs


def _check_config_dirs(dirs: list[Path]) -> None:
    """Refuse (exit 2, one line) a user config directory with a malformed or unsafe YAML file, before
    hydra reads any of it (alias bombs, interpolations and tags in system files, YAML errors)."""

    for config_dir in dirs:
        if not config_dir.is_dir():
            continue  # hydra reports a missing directory itself
        try:
            check_config_dir(config_dir)
        except ConfigError as exc:
            _echo(f"error: {printable(exc)}", err=True)
            raise SystemExit(EXIT_USAGE) from None


def _check_override_keys(overrides: tuple[str, ...]) -> None:
    """Refuse (exit 2, one line naming the allowed keys) a command-line key that names no stage setting
    (``check.sampels=8``), before hydra, whose struct check would refuse it in six lines. Arguments hydra's
    override grammar does not parse (flags and their values) are left to hydra; keys added to the composed
    config otherwise (``+check.x=1``, files) are refused after composition by the runner."""
    from hydra.core.override_parser.overrides_parser import OverridesParser

    parser = OverridesParser.create()
    for arg in overrides:
        if arg.startswith("-"):
            continue
        try:
            override = parser.parse_override(arg)
        except Exception:  # noqa: BLE001 - not an override (a flag's value): hydra's to judge
            continue
        problem = None if override.package is not None else override_problem(override.key_or_group)
        if problem:
            _echo(f"error: {printable(problem)}", err=True)
            raise SystemExit(EXIT_USAGE)


def _hydra_main(stage: str, overrides: tuple[str, ...]) -> None:
    import hydra

    _check_config_dirs(_config_dirs(overrides))
    _check_override_keys(overrides)

    main = hydra.main(config_path="pkg://collocate.conf", config_name="config", version_base="1.3")(_task(stage))
    argv = sys.argv
    sys.argv = [f"collocate {stage}", *overrides]
    try:
        main()
    except StageExit:
        raise
    except SystemExit as exc:
        # hydra exits 1 on errors it reports itself before the task runs: bad override, unknown config.
        raise SystemExit(EXIT_USAGE if exc.code == 1 else exc.code) from None
    finally:
        sys.argv = argv


def _params_main(stage: str, args: tuple[str, ...]) -> None:
    """``collocate STAGE --params FILE``: run on a config composed beforehand, without hydra.

    dvc's hydra composition (``dvc exp run -S key=value``) composes ``conf/`` into ``params.yaml``;
    the dvc stages read it this way so that every ``-S`` override reaches the program.
    """
    i = args.index("--params")
    if i + 1 >= len(args) or len(args) != 2:
        _echo("error: --params takes one file and no other overrides (edit the file instead)", err=True)
        raise SystemExit(EXIT_USAGE)

    path = Path(args[i + 1])
    try:
        config = load_config_file(path, data=False)
        if not isinstance(config, dict) or "system" not in config:
            raise ConfigError(f"--params {path}: not a composed collocate config (no `system` section)")
        for section in ("system", "actuation"):
            reject_interpolations(config.get(section), f"--params {path}: {section}")
    except ConfigError as exc:
        _echo(f"error: {printable(exc)}", err=True)
        raise SystemExit(EXIT_USAGE) from None
    config.pop("hydra", None)
    _execute(stage, config, None, multirun=False)


_HYDRA_CMD = dict(
    context_settings=dict(ignore_unknown_options=True, allow_extra_args=True, help_option_names=[]),
    add_help_option=False,
)


def _stage_command(stage: str, help_text: str) -> click.Command:
    @click.command(stage, help=help_text, **_HYDRA_CMD)  # type: ignore[arg-type]
    @click.argument("overrides", nargs=-1, type=click.UNPROCESSED)
    def command(overrides: tuple[str, ...]) -> None:
        if "--strict" in overrides:  # ours, not hydra's: violated gain conditions exit 4
            os.environ[_STRICT_ENV] = "1"
            overrides = tuple(o for o in overrides if o != "--strict")
        if "--params" in overrides:  # ours: a config composed beforehand (dvc's params.yaml)
            _params_main(stage, overrides)
        else:
            _hydra_main(stage, overrides)

    return command


@click.group(context_settings=dict(help_option_names=["-h", "--help"]))
@click.option("--debug", is_flag=True, help="Show full tracebacks on errors.")
@click.version_option(package_name="collocate")
def cli(debug: bool) -> None:
    """collocate: input decoupling of Lagrangian systems (Pustina et al., IEEE T-RO 2024).

    Stage commands take hydra overrides, e.g. `collocate check system=satellite`,
    `collocate check -m system=satellite,spring_mechanism`, `collocate run --cfg job`,
    `collocate check --config-dir ./my_conf system=my_robot`. Use `collocate COMMAND --help` for hydra's help.
    """
    if debug:
        os.environ[_DEBUG_ENV] = "1"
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
    _echo(system_table(Path(config_dir) if config_dir else None))


@cli.command("inspect")
@click.argument("path", type=click.Path(exists=True, dir_okay=False))
@click.option("--json", "as_json", is_flag=True, help="Machine-readable output (stable, documented in the README).")
def inspect_cmd(path: str, as_json: bool) -> None:
    """Summarize an artifact: stage, system, verdicts, expressions, residuals, provenance."""
    try:
        art = read_artifact(path)
        text = json.dumps(inspect_dict(art), indent=2, sort_keys=True) if as_json else inspect_text(art)
    except ArtifactError as exc:
        _echo(f"error: {printable(exc)}", err=True)
        sys.exit(EXIT_USAGE)
    except (AttributeError, KeyError, IndexError, TypeError, ValueError) as exc:  # a readable file of a layout we do not know
        _echo(f"error: {printable(path)}: not a collocate artifact of a known layout "
              f"({type(exc).__name__}: {printable(exc)}); rerun the stage that writes it", err=True)
        sys.exit(EXIT_USAGE)
    for name, status in export_status(art).items():
        if status != "current":  # e.g. a kill between the artifact's and metrics.json's replacement
            _echo(
                f"warning: {printable(Path(path).parent / name)} is {status}: it does not match {printable(path)}; "
                f"`collocate {art.stage}` (or any later stage) rewrites it",
                err=True,
            )
    _echo(text)


@cli.command("report")
@click.argument("path", type=click.Path(exists=True))
def report_cmd(path: str) -> None:
    """Rebuild report.md and report.html of a run from its artifacts (PATH: the folder or one of its .h5)."""
    from collocate.report.run_report import write_report  # matplotlib, only for reports (start-up speed)

    folder = Path(path) if Path(path).is_dir() else Path(path).parent
    try:
        written = write_report(folder)
    except ArtifactError as exc:
        _echo(f"error: {printable(exc)}", err=True)
        sys.exit(EXIT_USAGE)
    except StorageError as exc:
        _echo(f"error: {printable(exc)}", err=True)
        sys.exit(EXIT_FAILURE)
    _echo("wrote " + " and ".join(printable(p) for p in written))


@cli.command("sweep-report")
@click.argument("sweep_dir", type=click.Path(exists=True, file_okay=False))
@click.option("--x", "x_key", default=None, help="Swept key on the x axis (default: the first numeric one).")
@click.option("--y", "y_key", default="tip_error_ss_mean", show_default=True, help="Summary metric on the y axis.")
def sweep_report_cmd(sweep_dir: str, x_key: str | None, y_key: str) -> None:
    """Metrics of every job of a sweep: a table (stdout and DIR/sweep_report.csv) and a plot
    (DIR/sweep_report.png|pdf, the metric against a swept parameter, one line per controller)."""
    # Local on purpose (start-up speed, not a cycle): the figures import matplotlib (≈ 0.3 s), which only
    # this command and the plot stage need.
    import collocate.report.sweep as sweep
    from collocate.report.plots import figure_sweep, save_figure


    root = Path(sweep_dir)
    try:
        rows, keys = sweep.collect(root)
    except ArtifactError as exc:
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
        write_bytes_atomic(sweep.to_csv(rows, keys).encode(), root / "sweep_report.csv")
    except StorageError as exc:
        _echo(f"error: {printable(exc)}", err=True)
        sys.exit(EXIT_FAILURE)
    x = x_key or sweep.numeric_key(rows, keys)
    if x is None:
        _echo("note: no numeric swept key: no sweep plot (choose one with --x)")
    else:
        save_figure(figure_sweep(rows, x, y_key, group="run", logx=True), root / "sweep_report")
    _echo(f"wrote {root / 'sweep_report.csv'}" + ("" if x is None else f" and {root / 'sweep_report'}.png|pdf"))


def main() -> None:
    """Console-script entry point."""
    if hasattr(signal, "SIGXFSZ"):  # past `ulimit -f` a write fails with EFBIG instead of killing us
        signal.signal(signal.SIGXFSZ, signal.SIG_IGN)
    cli(prog_name="collocate")


if __name__ == "__main__":
    main()

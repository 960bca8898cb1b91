"""The stage commands (``model`` ... ``run``): hydra composes the config, the runner runs the stages, the
exit code says the verdict. Imported by :mod:`collocate.cli.main` only when a stage command runs (it loads
hydra, the runner and the theory: start-up cost that `--help`, `systems` and `inspect` do not pay).
"""

from __future__ import annotations

import atexit
import gc
import hashlib
import os
import sys
import traceback
from pathlib import Path
from typing import Any, Callable

import click

import collocate.report.text as report
from collocate.artifacts.schema import ArtifactError, StorageError, dump_config, read_artifact, stored_config
from collocate.cli.common import (
    DEBUG_ENV, EXIT_FAILURE, EXIT_NOT_COLLOCATED, EXIT_OK, EXIT_NOT_VERIFIED, EXIT_OF_OUTCOME, EXIT_USAGE, STRICT_ENV,
    StageExit, echo as _echo,
)
from collocate.cli.errors import SweepJobFailed
from collocate.cli.output import shorten_joblib_line
from collocate.core.config_files import check_config_dir, load_config_file, reject_interpolations
from collocate.core.expressions import ExpressionError
from collocate.core.settings import ConfigError
from collocate.core.system import ModelError
from collocate.report.text import printable
from collocate.stages import ORDER, runner
from collocate.stages.config_keys import override_problem
from collocate.stages.folders import DEFAULT_KEY, SWEEP_KEY_ENV, run_key, sweep_key
from collocate.stages.synthesize import NotVerified
from collocate.theory.coordinates import NotCollocatedError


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


def _traceback_if_debug() -> None:
    """With --debug, the traceback of the exception being handled (the handler then exits with the same
    code as without --debug: one error, one exit code)."""
    if os.environ.get(DEBUG_ENV):
        traceback.print_exc()


def _execute(stage: str, config: dict[str, Any], out: Path | None, multirun: bool, key: str = DEFAULT_KEY) -> None:
    """Run the pipeline up to ``stage`` on a resolved config, print the summaries, end with the exit code.

    The results land in ``output_dir`` when set, else in ``out`` (a sweep job's folder), else in
    ``outputs/<system>/<key>/`` (:mod:`collocate.stages.folders`)."""
    try:
        if config.get("output_dir"):
            out = Path(str(config["output_dir"]))
        elif out is None:
            out = runner.output_folder(config, Path("outputs"), key)
        every = stage == "run"
        cache = runner.cache_from_config(config, Path("outputs"))
        results = runner.execute(config, ORDER[-1] if every else stage, out, force=every, every=every, cache=cache)
    except StorageError as exc:  # a failed write or a busy folder: one line, nothing left behind
        _traceback_if_debug()
        click.echo(f"error: {exc}", err=True)
        if multirun:
            raise
        raise StageExit(EXIT_FAILURE) from None
    except NotCollocatedError as exc:
        if stage == "run":  # the check that refused the synthesis is what the user needs to see
            _echo_written(out, ("model", "check"))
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
        _traceback_if_debug()
        _echo(f"error: {printable(exc)}", err=True)
        if multirun:
            raise SweepJobFailed(EXIT_USAGE) from None
        raise StageExit(EXIT_USAGE) from None
    except Exception as exc:  # noqa: BLE001 - one clear line; traceback with --debug
        _traceback_if_debug()
        _echo(f"error: {type(exc).__name__}: {printable(exc)} (rerun with --debug for the traceback)", err=True)
        if multirun:
            raise SweepJobFailed(EXIT_FAILURE) from None
        raise StageExit(EXIT_FAILURE) from None
    for res in results:
        if res.recomputed or stage in (res.stage, "run"):
            _echo(report.summary(res.artifact, res.path))
    # the first stage whose verdict is not "ok" decides (`run` ends with plot, but a stopped simulation or
    # an unverified synthesis before it still fails the command)
    strict = bool(os.environ.get(STRICT_ENV))
    code = next((c for c in (EXIT_OF_OUTCOME[report.outcome(r.artifact, strict=strict)] for r in results) if c),
                EXIT_OK)
    if code and not multirun:
        raise StageExit(code)


def _echo_written(out: Path | None, stages: tuple[str, ...]) -> None:
    """Print the summaries of the artifacts ``stages`` wrote to ``out`` before a later stage stopped the run."""
    for name in stages:
        path = runner.artifact_path(out, name) if out is not None else None
        if path is not None and path.is_file():
            try:
                _echo(report.summary(read_artifact(path, stage=name), path))
            except ArtifactError:
                continue  # the stage's own error says what went wrong


def one_worker_per_job(config: dict[str, Any]) -> None:
    """In a sweep job, ``simulation.workers: auto`` becomes 1: the jobs already share the cores (a joblib
    sweep runs one per core), so a job forking one process per run would only oversubscribe them. A value
    the user set (command line, experiment or params file) is kept. Changes ``config`` in place."""
    sim = config.get("simulation")
    if isinstance(sim, dict) and sim.get("workers", "auto") == "auto":
        sim["workers"] = 1


def skip_final_collection() -> None:
    """Let this process exit without the interpreter's last full garbage collection (``gc.freeze`` as the last
    atexit hook, registered once): a process that has run a pipeline holds ≈ 1 s of collectable heap (sympy,
    numba), which every stage command and, at the end of a sweep, the joblib launcher waiting for each worker's
    exit would otherwise spend. Every other atexit
    hook, and the flushing of stdout/stderr, still run; only objects in reference cycles are left to the OS."""
    atexit.unregister(gc.freeze)
    atexit.register(gc.freeze)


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
            skip_final_collection()  # in the launcher's worker process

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
        if multirun:
            one_worker_per_job(config)
        source = _system_source(hc)
        if source and isinstance(config.get("system"), dict):
            config["system"].setdefault("source", source)
        # one folder per setting: the key of the overrides (hydra's task overrides, without system/output_dir)
        key = run_key(list(hc.overrides.task))
        _execute(stage, config, Path(hc.runtime.output_dir) if multirun else None, multirun, key)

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

    shorten_joblib_line()
    _check_config_dirs(_config_dirs(overrides))
    _check_override_keys(overrides)

    skip_final_collection()  # ≈ 1 s of every stage command's exit (measured on `collocate run`)
    if "-m" in overrides or "--multirun" in overrides:  # each sweep its own folder (conf/config.yaml reads it)
        os.environ[SWEEP_KEY_ENV] = sweep_key(overrides)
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
    except Exception:  # noqa: BLE001 - only with --debug (HYDRA_FULL_ERROR): hydra re-raises what it would report
        if not os.environ.get(DEBUG_ENV):
            raise
        traceback.print_exc()
        raise SystemExit(EXIT_USAGE) from None  # the code hydra's own report maps to above
    finally:
        sys.argv = argv


def _params_main(stage: str, args: tuple[str, ...]) -> None:
    """``collocate STAGE --params FILE``: run on a config composed beforehand, without hydra.

    dvc's hydra composition (``dvc exp run -S key=value``) composes ``conf/`` into ``params.yaml``;
    the dvc stages read it this way so that every ``-S`` override reaches the program.
    """
    i = args.index("--params")
    rest = [a for j, a in enumerate(args) if j not in (i, i + 1)]
    if i + 1 >= len(args) or any(not a.startswith("output_dir=") for a in rest) or len(rest) > 1:
        _echo("error: --params takes one file and no other overrides but output_dir=DIR (edit the file instead)",
              err=True)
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
    if rest:
        config["output_dir"] = rest[0].split("=", 1)[1]
    # a composed file names no overrides: its folder is keyed by the settings it holds
    digest = hashlib.sha256(dump_config(stored_config(config)).encode()).hexdigest()[:12]
    _execute(stage, config, None, multirun=False, key=f"params-{digest}")



def run_stage(stage: str, overrides: tuple[str, ...]) -> None:
    """``collocate STAGE OVERRIDES...``: ``--strict`` and ``--params FILE`` are ours, the rest is hydra's."""
    if "--strict" in overrides:  # ours, not hydra's: violated gain conditions exit 4
        os.environ[STRICT_ENV] = "1"
        overrides = tuple(o for o in overrides if o != "--strict")
    if "--params" in overrides:  # ours: a config composed beforehand (dvc's params.yaml)
        _params_main(stage, overrides)
    else:
        _hydra_main(stage, overrides)

"""Runs stages like make: reuse an upstream artifact when it is current, recompute it when missing.

An upstream artifact is *current* when it is of this schema, describes the configured system, its own
recorded inputs still hash the same (fresh), the config sections it depends on equal the current
ones, and it was written by the same code (its ``code_version``: package version and a hash of the
package's source files, :func:`~collocate.artifacts.schema.code_version`). Missing or produced from other
settings: recomputed and rewritten. Of another schema, version or system, stale, tampered with (digest
mismatch) or corrupt: refused with :class:`~collocate.artifacts.schema.ArtifactError` (the user must decide).

A stage holds an exclusive lock on its output folder (``fcntl.flock`` on ``<folder>/.collocate.lock``)
from the first read to the last write, so concurrent runs in one folder take turns: a second run prints
"waiting for ..." once and waits up to ``LOCK_TIMEOUT`` seconds, then fails with "busy" (exit 1).
Under the lock, temporaries a killed run left behind are removed, and the files a stage exports beside
its artifact (``metrics.json``, figures) are rewritten from the artifact whenever they differ from it
(e.g. after a kill between the artifact's and the export's replacement).
"""

from __future__ import annotations

import contextlib
import fcntl
import os
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable, Iterator, Mapping

import yaml

from collocate.artifacts import schema
from collocate.core.config_files import folder_name_problem
from collocate.core.settings import ConfigError
from collocate.stages import ORDER, stage_module
from collocate.stages.config_keys import check_config


LOCK_NAME = ".collocate.lock"
LOCK_TIMEOUT = 600.0  # seconds a run waits for another one in the same folder before failing "busy"
_LOCK_POLL = 0.05  # seconds between attempts (flock has no timeout of its own)


@contextlib.contextmanager
def folder_lock(
    folder: Path, timeout: float = LOCK_TIMEOUT, notify: Callable[[str], None] | None = None
) -> Iterator[None]:
    """Hold an exclusive ``fcntl.flock`` on ``<folder>/.collocate.lock`` for the ``with`` block.

    The kernel releases the lock when the process dies (kill -9 included), so a stale lock file never
    blocks anyone. When another process holds it, ``notify`` (default: one line on stderr) is called
    once with "waiting for ...", and the lock is retried until ``timeout`` seconds have passed.

    Raises
    ------
    schema.StorageError
        Still busy after ``timeout`` seconds, or the lock file cannot be created.
    """
    lock_path = folder / LOCK_NAME
    try:
        folder.mkdir(parents=True, exist_ok=True)
        fd = os.open(lock_path, os.O_RDWR | os.O_CREAT | os.O_CLOEXEC | os.O_NOFOLLOW, 0o666)
    except OSError as exc:
        raise schema.StorageError(f"{lock_path}: cannot create the folder lock ({os.strerror(exc.errno or 0)})") from None
    try:
        deadline = time.monotonic() + timeout
        told = False
        while True:
            try:
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
                break
            except BlockingIOError:
                if not told:
                    message = f"waiting for {folder}: another collocate run holds {lock_path}"
                    (notify or (lambda m: print(m, file=sys.stderr, flush=True)))(message)
                    told = True
                if time.monotonic() >= deadline:
                    raise schema.StorageError(
                        f"{folder}: busy, another collocate run has held {lock_path} for {timeout:g} s; "
                        "try again when it has finished"
                    ) from None
                time.sleep(_LOCK_POLL)
        yield
    finally:
        os.close(fd)  # closing the descriptor releases the lock


def sync_exports(module: Any, art: schema.Artifact, output_dir: Path) -> list[str]:
    """Rewrite the files ``module.exports(art)`` derives from an artifact wherever they are missing or
    differ from it; return the names rewritten. Exports are a pure function of the artifact, so equal
    bytes mean consistent."""
    rewritten = []
    for name, blob in (module.exports(art) if hasattr(module, "exports") else {}).items():
        target = output_dir / name
        if not target.is_file() or target.read_bytes() != blob:
            schema.write_bytes_atomic(blob, target, tmp_dir=output_dir)
            rewritten.append(name)
    return rewritten


def export_status(art: schema.Artifact) -> dict[str, str]:
    """For an artifact read from a file: each exported file beside it, "current", "stale" or "missing"."""
    if art.path is None or art.stage not in ORDER:
        return {}
    module = stage_module(art.stage)
    status = {}
    for name, blob in (module.exports(art) if hasattr(module, "exports") else {}).items():
        target = art.path.parent / name
        status[name] = "missing" if not target.is_file() else ("current" if target.read_bytes() == blob else "stale")
    return status


@dataclass(frozen=True)
class StageResult:
    """One stage's outcome: its artifact, where it lies, and whether it was recomputed."""

    stage: str
    artifact: schema.Artifact
    path: Path
    recomputed: bool


def config_sections(config: Mapping[str, Any], stage: str) -> dict[str, Any]:
    """The parts of ``config`` a stage's result depends on (its own sections and its inputs'), as stored."""
    keys: list[str] = []
    for name in ORDER[: ORDER.index(stage) + 1]:
        keys.extend(stage_module(name).SECTIONS)
    config = schema.stored_config(config)
    return {k: config.get(k) for k in keys}


def default_folder(config: Mapping[str, Any]) -> str:
    """``<system>``, or ``<system>+<actuation>`` when an actuation routing is selected (so routings of
    the same rod do not overwrite each other's artifacts).

    Raises
    ------
    ConfigError
        A name that is missing or could leave the output root (``/abs``, ``..``, ``.``, control
        characters; see :func:`collocate.core.config_files.folder_name_problem`).
    """
    system = config.get("system")
    name = system.get("name") if isinstance(system, Mapping) else None
    problem = folder_name_problem(name)
    if problem:
        raise ConfigError(f"system.name {problem}")
    actuation = config.get("actuation")
    if isinstance(actuation, Mapping) and actuation.get("name"):
        problem = folder_name_problem(actuation["name"])
        if problem:
            raise ConfigError(f"actuation.name {problem}")
        name += f"+{actuation['name']}"
    return str(name)


def output_folder(config: Mapping[str, Any], root: Path) -> Path:
    """``root/<default_folder>``, checked to resolve inside ``root`` (a symlinked name cannot leave it).

    Raises
    ------
    ConfigError
        The folder would lie outside ``root``.
    """
    out = root / default_folder(config)
    base = root.resolve()
    if not out.resolve().is_relative_to(base):
        raise ConfigError(f"output folder {out} resolves outside {base}; pass output_dir=... to write elsewhere")
    return out


def artifact_path(output_dir: Path, stage: str) -> Path:
    """Deterministic artifact location: ``<output_dir>/<stage>.h5``."""
    return output_dir / f"{stage}.h5"


def _current(path: Path, stage: str, system: str, config: Mapping[str, Any], code: str) -> schema.Artifact | None:
    """The artifact at ``path`` if it is current, None if it must be recomputed; raise if refused.

    ``code`` is the running :func:`~collocate.artifacts.schema.code_version`: an artifact written by other
    code is recomputed (a changed algorithm may change the payload).
    """
    if not path.is_file():
        return None
    art = schema.read_artifact(path, stage=stage, system=system)
    upstream = {}
    for name in stage_module(stage).NEEDS:
        up = artifact_path(path.parent, name)
        if up.is_file():
            upstream[name] = schema.read_artifact(up, stage=name, system=system)
    schema.check_fresh(art, upstream)
    stored = yaml.safe_load(art.config) or {}
    # Compared as text, not as dicts: dict equality ignores key order, but the order of some mappings
    # carries meaning (a Legendre block's ``orders`` fixes the column order of the strain basis).
    if schema.dump_config(config_sections(stored, stage)) != schema.dump_config(config_sections(config, stage)):
        return None
    if art.code_version != code:
        return None
    return art


def execute(
    config: Mapping[str, Any], target: str, output_dir: Path, force: bool = False, every: bool = False,
    lock_timeout: float = LOCK_TIMEOUT,
) -> list[StageResult]:
    """Bring every stage up to ``target`` up to date in ``output_dir`` and return their results.

    Parameters
    ----------
    config : mapping
        Resolved configuration (plain dict).
    target : str
        Last stage to run; it is always recomputed (it is what the user asked for).
    output_dir : Path
        Folder of the artifacts.
    force : bool
        Recompute the upstream stages too.
    every : bool
        ``collocate run``: stop quietly before the first stage that does not apply to this system
        (e.g. gains for a model with A(q) only) instead of refusing.
    lock_timeout : float
        Seconds to wait for another run holding ``output_dir``'s lock (see :func:`folder_lock`).

    Raises
    ------
    ConfigError
        A stage or controller section holds a key no stage reads (checked first, before any model is built:
        :func:`~collocate.stages.config_keys.check_config`), or ``target`` (or a stage before it) does not
        apply to the system, and ``every`` is False.
    schema.ArtifactError
        An upstream artifact is refused (stale, tampered with, corrupt, unsafe).
    schema.StorageError
        A write failed, or the folder stayed busy for ``lock_timeout`` seconds.
    """
    check_config(config)
    with folder_lock(output_dir, lock_timeout):
        schema.remove_stale_temps(output_dir)
        return _execute_locked(config, target, output_dir, force, every)


def _execute_locked(
    config: Mapping[str, Any], target: str, output_dir: Path, force: bool, every: bool
) -> list[StageResult]:
    """:func:`execute`, with the folder lock held."""
    system = str(config["system"]["name"])
    code = schema.code_version()
    results: list[StageResult] = []
    inputs: dict[str, schema.Artifact] = {}
    for stage in ORDER[: ORDER.index(target) + 1]:
        module = stage_module(stage)
        # a stage judges only the inputs it declares (every earlier stage applied, so they exist)
        needed = {name: inputs[name] for name in module.NEEDS}
        why_not = module.inapplicable(config, needed) if hasattr(module, "inapplicable") else None
        if why_not:
            if every:
                break
            raise ConfigError(f"stage {stage!r} does not apply to system {system!r}: {why_not}")
        path = artifact_path(output_dir, stage)
        # An input recomputed in this run makes this stage out of date (not stale: we changed it).
        rerun = force or stage == target or any(r.recomputed for r in results if r.stage in module.NEEDS)
        art = None if rerun else _current(path, stage, system, config, code)
        recomputed = art is None
        if art is None:
            produced = module.run(config, needed)
            produced = schema.Artifact(
                stage=produced.stage,
                system=produced.system,
                config=produced.config,
                data=produced.data,
                # the hash of the bytes each input was parsed from (not a re-read of its path)
                inputs={name: a.sha256 for name, a in needed.items() if a.sha256},
                package_version=schema.package_version(),
                git_revision=schema.git_revision(),
                code_version=code,
            )
            schema.write_artifact(produced, path)
            art = schema.read_artifact(path, stage=stage, system=system)
        sync_exports(module, art, output_dir)
        if recomputed and hasattr(module, "beside"):  # files kept beside, not in, the artifact (videos, report)
            module.beside(config, needed, art, output_dir)
        inputs[stage] = art
        results.append(StageResult(stage, art, path, recomputed))
    return results

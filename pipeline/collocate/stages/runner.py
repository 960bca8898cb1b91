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

An artifact that must be produced is first looked up in the content-addressed artifact cache
(:mod:`collocate.artifacts.cache`, ``outputs/.cache``; settings ``cache`` and ``cache_dir``): a hit is
copied without the entry's lock (entries are replaced only whole), a miss is looked up again, computed and
stored holding that entry's lock: the jobs of a sweep and later runs with the same
upstream settings share model, check and synthesize. The target stage, and every stage under ``force``
(``collocate run``), are computed (and stored), never looked up. An artifact stores the config sections
it depends on (:func:`config_sections`), not the whole config, so that its bytes are a function of its
cache key.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any, Mapping

import yaml

from collocate.artifacts import schema
from collocate.artifacts.cache import ArtifactCache, PartCache, cache_key
from collocate.artifacts.locking import LOCK_NAME, LOCK_TIMEOUT, folder_lock
from collocate.core.settings import ConfigError, setting
from collocate.stages import ORDER, required_stages, stage_module, stage_needs
from collocate.stages.config_keys import check_config
from collocate.stages.folders import default_folder, output_folder  # noqa: F401 - where results land (re-exported)


def sync_exports(module: Any, art: schema.Artifact, output_dir: Path) -> list[str]:
    """Rewrite the files ``module.exports(art)`` derives from an artifact wherever they are missing or
    differ from it, and remove the files of the stage's ``OWNED_FOLDERS`` it does not export; return the
    names rewritten or removed. Exports are a pure function of the artifact, so equal bytes mean consistent."""
    rewritten = []
    blobs = module.exports(art) if hasattr(module, "exports") else {}
    for name, blob in blobs.items():
        target = output_dir / name
        if not target.is_file() or target.read_bytes() != blob:
            schema.write_bytes_atomic(blob, target, tmp_dir=output_dir)
            rewritten.append(name)
    # a stage owns its export folders: what an earlier run left there (another controller's figures) goes
    for owned in getattr(module, "OWNED_FOLDERS", ()):
        folder = output_dir / owned
        for path in sorted(folder.rglob("*")) if folder.is_dir() else []:
            if path.is_file() and path.relative_to(output_dir).as_posix() not in blobs:
                path.unlink()
                rewritten.append(path.relative_to(output_dir).as_posix())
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
    """One stage's outcome: its artifact, where it lies, whether it was (re)produced in this run
    (``recomputed``: computed, or copied from the artifact cache, ``cached``) rather than reused as it
    lay in the folder."""

    stage: str
    artifact: schema.Artifact
    path: Path
    recomputed: bool
    cached: bool = False


def config_sections(config: Mapping[str, Any], stage: str) -> dict[str, Any]:
    """The parts of ``config`` a stage's result depends on (its own sections and its inputs'), as stored:
    without the keys a stage declares ``UNSTORED`` (how it computes, never what: ``simulation.workers``), so
    that they change neither the artifact's bytes, nor whether it is current, nor its cache key."""
    keys: list[str] = []
    unstored: list[str] = []
    for name in ORDER[: ORDER.index(stage) + 1]:
        keys.extend(stage_module(name).SECTIONS)
        unstored.extend(getattr(stage_module(name), "UNSTORED", ()))
    config = schema.stored_config(config)
    return {k: _without(config.get(k), k, unstored) for k in keys}


def _without(section: Any, path: str, unstored: list[str]) -> Any:
    """``section`` (at dotted ``path``) without the keys listed in ``unstored``, nested sections copied."""
    if not isinstance(section, Mapping):
        return section
    return {key: _without(value, f"{path}.{key}", unstored) for key, value in section.items()
            if f"{path}.{key}" not in unstored}


def cache_from_config(config: Mapping[str, Any], root: Path) -> ArtifactCache | None:
    """The artifact cache the top-level settings select: ``cache`` (default true) and ``cache_dir``
    (default ``<root>/.cache``, ``root`` the output root, ``outputs/``); None when ``cache`` is false."""
    if not setting(config, "cache", _strict_bool, True):
        return None
    return ArtifactCache(Path(setting(config, "cache_dir", str, str(root / ".cache"))))


def _strict_bool(value: Any) -> bool:
    """A YAML boolean (``bool("false")`` would be True)."""
    if not isinstance(value, bool):
        raise TypeError(value)
    return value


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
    for name in stage_needs(stage, config):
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
    lock_timeout: float = LOCK_TIMEOUT, cache: ArtifactCache | None = None,
) -> list[StageResult]:
    """Bring ``target`` and every stage it needs under ``config`` (:func:`collocate.stages.required_stages`)
    up to date in ``output_dir`` and return their results, in pipeline order.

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
    cache : ArtifactCache or None
        Where a stage that must be produced is looked up before it is computed (not ``target``, nor
        anything with ``force``: those are computed, and stored) and stored after; None: no cache.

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
        return _execute_locked(config, target, output_dir, force, every, cache)


def _produce(
    stage: str, module: Any, config: Mapping[str, Any], needed: Mapping[str, schema.Artifact], path: Path,
    provenance: tuple[str, str], cache: ArtifactCache | None, lookup: bool, force: bool = False,
) -> tuple[schema.Artifact, bool]:
    """Write the artifact of ``module``'s stage to ``path``: from the cache when ``lookup`` and it holds
    the entry, else computed (and stored in the cache). Return it, as parsed from the bytes written
    (``path`` set), and whether it came from the cache.

    A stage with ``CACHED_PARTS`` (simulate: its runs) is given the cache for its parts too
    (:class:`~collocate.artifacts.cache.PartCache`), looked up unless ``force`` (``collocate run``), also
    when the stage itself is computed because it is the target.

    The stored config is the sections the stage depends on (:func:`config_sections`), so that the
    artifact is a function of its cache key and jobs that differ only downstream share it.
    """
    code, git = provenance
    text = schema.dump_config(config_sections(config, stage))
    # the hash of the bytes each input was parsed from (not a re-read of its path)
    hashes = {name: a.sha256 for name, a in needed.items() if a.sha256}

    parts = None if cache is None or not getattr(module, "CACHED_PARTS", False) else PartCache(cache, not force, code, git)

    def compute() -> tuple[bytes, schema.Artifact]:
        produced = module.run(config, needed) if parts is None else module.run(config, needed, parts=parts)
        return schema.encode_artifact(schema.Artifact(
            stage=produced.stage, system=produced.system, config=text, data=produced.data,
            attributes=produced.attributes, inputs=hashes,
            package_version=schema.package_version(), git_revision=git, code_version=code,
        ))

    if cache is None:
        blob, art = compute()
        schema.write_bytes_atomic(blob, path)
        return replace(art, path=path), False
    key = cache_key(stage, text, hashes, code, git)
    entry = cache.peek(stage, key) if lookup else None
    if entry is not None:  # a hit needs no lock: entries are replaced only whole (ArtifactCache.peek)
        schema.write_bytes_atomic(entry[0], path)
        return replace(entry[1], path=path), True
    with cache.locked(stage, key):
        entry = cache.get_entry(stage, key) if lookup else None
        hit = entry is not None
        blob, art = entry if entry is not None else compute()
        # the run's own file first: its write failing is the error the user must see
        schema.write_bytes_atomic(blob, path)
        if not hit:
            cache.put(stage, key, blob)
    return replace(art, path=path), hit


def _execute_locked(
    config: Mapping[str, Any], target: str, output_dir: Path, force: bool, every: bool,
    cache: ArtifactCache | None,
) -> list[StageResult]:
    """:func:`execute`, with the folder lock held."""
    system = str(config["system"]["name"])
    code, git = schema.code_version(), schema.git_revision()
    results: list[StageResult] = []
    inputs: dict[str, schema.Artifact] = {}
    # only what the target needs under this config (an open loop on its own inputs needs no gains stage)
    for stage in required_stages(config, target):
        module = stage_module(stage)
        # a stage judges only the inputs it declares (every earlier stage applied, so they exist)
        needed = {name: inputs[name] for name in stage_needs(stage, config)}
        why_not = module.inapplicable(config, needed) if hasattr(module, "inapplicable") else None
        if why_not:
            if every:
                break
            raise ConfigError(f"stage {stage!r} does not apply to system {system!r}: {why_not}")
        path = artifact_path(output_dir, stage)
        # An input recomputed in this run makes this stage out of date (not stale: we changed it).
        rerun = force or stage == target or any(r.recomputed for r in results if r.stage in needed)
        art = None if rerun else _current(path, stage, system, config, code)
        recomputed, cached = art is None, False
        if art is None:
            lookup = not (force or stage == target)  # what the user asked to recompute is computed
            # parsed once: the artifact as written (or as the cache entry was verified), not re-read
            art, cached = _produce(stage, module, config, needed, path, (code, git), cache, lookup, force)
            schema.expect_identity(art, path, stage, system)
        sync_exports(module, art, output_dir)
        if recomputed and hasattr(module, "beside"):  # files kept beside, not in, the artifact (videos, report)
            # every artifact of this run so far, not only the stage's inputs: the report covers the whole
            # folder, and what the runner holds is not read and checked again (model.h5, check.h5)
            module.beside(config, dict(inputs), art, output_dir)
        inputs[stage] = art
        results.append(StageResult(stage, art, path, recomputed, cached))
    return results

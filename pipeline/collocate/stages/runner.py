"""Runs stages like make: reuse an upstream artifact when it is current, recompute it when missing.

An upstream artifact is *current* when it is of this schema, describes the configured system, its own
recorded inputs still hash the same (fresh), the config sections it depends on equal the current
ones, and it was written by the same code (its ``code_version``: package version and a hash of the
package's source files, :func:`~collocate.artifacts.schema.code_version`). Missing or produced from other settings: recomputed and rewritten. Of another schema, version or
system, or stale: refused with :class:`~collocate.artifacts.schema.ArtifactError` (the user must decide).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any, Mapping

import yaml

from collocate.artifacts import schema
from collocate.core.settings import ConfigError
from collocate.stages import ORDER, stage_module


@dataclass(frozen=True)
class StageResult:
    """One stage's outcome: its artifact, where it lies, and whether it was recomputed."""

    stage: str
    artifact: schema.Artifact
    path: Path
    recomputed: bool


def config_sections(config: Mapping[str, Any], stage: str) -> dict[str, Any]:
    """The parts of ``config`` a stage's result depends on (its own sections and its inputs')."""
    keys: list[str] = []
    for name in ORDER[: ORDER.index(stage) + 1]:
        keys.extend(stage_module(name).SECTIONS)
    return {k: config.get(k) for k in keys}


def default_folder(config: Mapping[str, Any]) -> str:
    """``<system>``, or ``<system>+<actuation>`` when an actuation routing is selected (so routings of
    the same rod do not overwrite each other's artifacts)."""
    name = str(config["system"]["name"])
    actuation = config.get("actuation")
    if isinstance(actuation, Mapping) and actuation.get("name"):
        name += f"+{actuation['name']}"
    return name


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
    if config_sections(stored, stage) != config_sections(config, stage):
        return None
    if art.code_version != code:
        return None
    return art


def execute(
    config: Mapping[str, Any], target: str, output_dir: Path, force: bool = False, every: bool = False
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

    Raises
    ------
    ConfigError
        ``target`` (or a stage before it) does not apply to the system, and ``every`` is False.
    """
    system = str(config["system"]["name"])
    code = schema.code_version()
    results: list[StageResult] = []
    inputs: dict[str, schema.Artifact] = {}
    for stage in ORDER[: ORDER.index(target) + 1]:
        module = stage_module(stage)
        why_not = module.inapplicable(config, inputs) if hasattr(module, "inapplicable") else None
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
            needed = {name: inputs[name] for name in module.NEEDS}
            produced = module.run(config, needed)
            produced = schema.Artifact(
                stage=produced.stage,
                system=produced.system,
                config=produced.config,
                data=produced.data,
                inputs={name: schema.file_sha256(a.path) for name, a in needed.items() if a.path is not None},
                package_version=schema.package_version(),
                git_revision=schema.git_revision(),
                code_version=code,
            )
            schema.write_artifact(produced, path)
            art = schema.read_artifact(path, stage=stage, system=system)
            for name, blob in (module.exports(art) if hasattr(module, "exports") else {}).items():
                schema.write_bytes_atomic(blob, output_dir / name)
        inputs[stage] = art
        results.append(StageResult(stage, art, path, recomputed))
    return results

"""Runs stages like make: reuse an upstream artifact when it is current, recompute it when missing.

An upstream artifact is *current* when it is of this schema, describes the configured system, its own
recorded inputs still hash the same (fresh), and the config sections it depends on equal the current
ones. Missing or produced from other settings: recomputed and rewritten. Of another schema, version or
system, or stale: refused with :class:`~collocate.schema.ArtifactError` (the user must decide).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any, Mapping

import yaml

from collocate import schema
from collocate.config_files import folder_name_problem
from collocate.settings import ConfigError
from collocate.stages import ORDER, stage_module


@dataclass(frozen=True)
class StageResult:
    """One stage's outcome: its artifact, where it lies, and whether it was recomputed."""

    stage: str
    artifact: schema.Artifact
    path: Path
    recomputed: bool


def stored_config(config: Mapping[str, Any]) -> dict[str, Any]:
    """``config`` without ``system.source``: the file a system came from is for error messages only.

    Its path depends on where the file lies (a user's ``--config-dir``), so storing it would make two
    copies of one system file in different folders give different artifacts.
    """
    out = dict(config)
    system = out.get("system")
    if isinstance(system, Mapping) and "source" in system:
        out["system"] = {k: v for k, v in system.items() if k != "source"}
    return out


def config_sections(config: Mapping[str, Any], stage: str) -> dict[str, Any]:
    """The parts of ``config`` a stage's result depends on (its own sections and its inputs'), as stored."""
    keys: list[str] = []
    for name in ORDER[: ORDER.index(stage) + 1]:
        keys.extend(stage_module(name).SECTIONS)
    config = stored_config(config)
    return {k: config.get(k) for k in keys}


def default_folder(config: Mapping[str, Any]) -> str:
    """``<system>``, or ``<system>+<actuation>`` when an actuation routing is selected (so routings of
    the same rod do not overwrite each other's artifacts).

    Raises
    ------
    ConfigError
        A name that is missing or could leave the output root (``/abs``, ``..``, ``.``, control
        characters; see :func:`collocate.config_files.folder_name_problem`).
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


def _current(path: Path, stage: str, system: str, config: Mapping[str, Any]) -> schema.Artifact | None:
    """The artifact at ``path`` if it is current, None if it must be recomputed; raise if refused."""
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
        art = None if rerun else _current(path, stage, system, config)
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
            )
            schema.write_artifact(produced, path)
            art = schema.read_artifact(path, stage=stage, system=system)
            for name, blob in (module.exports(art) if hasattr(module, "exports") else {}).items():
                schema.write_bytes_atomic(blob, output_dir / name)
        inputs[stage] = art
        results.append(StageResult(stage, art, path, recomputed))
    return results


def dump_config(config: Mapping[str, Any]) -> str:
    """Deterministic YAML text of a resolved config (sorted keys, no ``system.source``), as stored in artifacts."""
    return yaml.safe_dump(stored_config(config), sort_keys=True, default_flow_style=False, allow_unicode=True)

"""The HDF5 artifact schema: the one module that reads and writes stage artifacts.

Every artifact is an HDF5 file with

- root attributes ``schema`` (= ``SCHEMA_NAME``), ``schema_version``, ``stage``, ``system``,
  ``package_version``, ``git_revision`` (empty string when the package is not in a git checkout) and
  ``code_version`` (:func:`code_version`: the package version and a SHA-256 of the package's source files;
  the runner recomputes an artifact written by other code);
- dataset ``config``: the resolved configuration as YAML text (a dataset, not an attribute: h5py caps
  attributes at ~64 KiB);
- group ``inputs``: one attribute per input stage, the SHA-256 of that input file's bytes;
- group ``data``: the stage's payload, a tree of groups (mappings), numeric datasets (arrays and
  scalars) and UTF-8 string datasets (text and lists of text). Keys are written in sorted order.

No timestamps are written (h5py's ``track_times`` is off), so equal inputs give byte-identical files.
Files are written atomically: a temporary file in the target folder, then ``os.replace``.
"""

from __future__ import annotations

import hashlib
import os
import subprocess
import tempfile
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Mapping

import h5py
import numpy as np
import yaml

from collocate.core.version import __version__

SCHEMA_NAME = "collocate-artifact"
SCHEMA_VERSION = 1
#: The pipeline's stages, in order: the kinds of artifact (collocate.stages re-exports it as ``ORDER``).
STAGES: tuple[str, ...] = ("model", "check", "synthesize", "gains", "simulate", "plot")

_STR = h5py.string_dtype(encoding="utf-8")


class ArtifactError(RuntimeError):
    """An artifact is missing, of another schema/version/system, or stale. The message says which."""


@dataclass(frozen=True)
class Artifact:
    """An immutable stage result, as written to and read from HDF5.

    Attributes
    ----------
    stage : str
        One of ``STAGES``.
    system : str
        Name of the system the artifact describes.
    config : str
        Resolved configuration (YAML text) that produced it.
    data : mapping
        Payload: nested mappings of numpy arrays, Python scalars, strings and lists of strings.
    inputs : mapping of str to str
        SHA-256 hex digest of each input artifact, by stage name.
    package_version, git_revision : str
        Provenance of the code that wrote it ("" when unknown).
    code_version : str
        :func:`code_version` of the code that wrote it ("" for artifacts written before it was recorded).
    schema_version : int
        Version of this schema the file follows.
    path : Path or None
        Where it was read from (None for an artifact not yet written).
    """

    stage: str
    system: str
    config: str
    data: Mapping[str, Any]
    inputs: Mapping[str, str] = field(default_factory=dict)
    package_version: str = ""
    git_revision: str = ""
    code_version: str = ""
    schema_version: int = SCHEMA_VERSION
    path: Path | None = None


def file_sha256(path: str | os.PathLike[str]) -> str:
    """SHA-256 hex digest of a file's bytes."""
    digest = hashlib.sha256()
    with open(path, "rb") as fh:
        for chunk in iter(lambda: fh.read(1 << 20), b""):
            digest.update(chunk)
    return digest.hexdigest()


def git_revision() -> str:
    """Commit of the source tree the package runs from, or "" when it is not a git checkout."""
    here = Path(__file__).resolve().parent
    try:
        out = subprocess.run(
            ["git", "-C", str(here), "rev-parse", "HEAD"], capture_output=True, text=True, timeout=5, check=False
        )
    except (OSError, subprocess.SubprocessError):
        return ""
    return out.stdout.strip() if out.returncode == 0 else ""


def package_version() -> str:
    """Installed version of collocate."""
    return __version__


#: Sub-folders of the package that hold no code an artifact depends on (in a wheel, cli/ and conf/ are
#: installed inside the package; in the source tree they live beside it): excluded so that both layouts
#: give the same code version. Configs reach artifacts through the config sections the runner compares.
_NOT_CODE: frozenset[str] = frozenset({"cli", "conf"})


def source_digest(root: str | os.PathLike[str]) -> str:
    """SHA-256 of the ``*.py`` files under ``root`` (a package folder), in sorted path order.

    Each file contributes its path relative to ``root`` (POSIX form), a NUL byte and the SHA-256 of its
    bytes, so renaming, adding or editing a module changes the digest; nothing else does (no timestamps,
    no ``__pycache__``, no dependence on where the tree is). Sub-folders in ``_NOT_CODE`` are skipped.
    """
    base = Path(root)
    digest = hashlib.sha256()
    files = sorted(p.relative_to(base).as_posix() for p in base.rglob("*.py")
                   if p.relative_to(base).parts[0] not in _NOT_CODE and "__pycache__" not in p.parts)
    for rel in files:
        digest.update(rel.encode() + b"\0" + hashlib.sha256((base / rel).read_bytes()).digest())
    return digest.hexdigest()


def code_version() -> str:
    """``<package version>+<source_digest of the installed collocate package>``.

    A hash of the sources rather than the git revision: deterministic, available outside a git checkout,
    and it sees uncommitted edits (the git revision does not) while ignoring commits that leave the code
    as it was.
    """
    return f"{package_version()}+{source_digest(Path(__file__).resolve().parents[1])}"


def _write_tree(group: h5py.Group, tree: Mapping[str, Any], where: str) -> None:
    for key in sorted(tree):
        value = tree[key]
        name = str(key)
        if "/" in name or not name:
            raise ValueError(f"artifact key {where}/{name!r} is not a valid HDF5 name")
        if value is None:
            continue  # absent means None when read back
        if isinstance(value, Mapping):
            _write_tree(group.create_group(name), value, f"{where}/{name}")
        elif isinstance(value, str):
            group.create_dataset(name, data=value, dtype=_STR)
        elif isinstance(value, (list, tuple)) and value and all(isinstance(v, str) for v in value):
            group.create_dataset(name, data=np.array(value, dtype=object), dtype=_STR)
            group[name].attrs["kind"] = "str-list"
        else:
            arr = np.asarray(value)
            if arr.dtype == object or arr.dtype.kind in "US":
                raise TypeError(f"artifact value {where}/{name} of type {type(value).__name__} cannot be stored")
            group.create_dataset(name, data=arr)


def _read_tree(group: h5py.Group) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for name, item in group.items():
        if isinstance(item, h5py.Group):
            out[name] = _read_tree(item)
        elif item.dtype.kind == "O" or h5py.check_string_dtype(item.dtype) is not None:
            if item.attrs.get("kind") == "str-list":
                out[name] = [str(s) for s in item.asstr()[()]]
            else:
                out[name] = str(item.asstr()[()])
        else:
            value = item[()]
            out[name] = value.item() if isinstance(value, np.generic) else value
    return out


def write_artifact(artifact: Artifact, path: str | os.PathLike[str]) -> Path:
    """Write ``artifact`` to ``path`` atomically and return the path.

    A temporary file in the same folder is written and closed, then moved over ``path`` with
    ``os.replace``; on any failure the temporary is removed and the previous file is left intact.
    """
    if artifact.stage not in STAGES:
        raise ValueError(f"unknown stage {artifact.stage!r}")
    target = Path(path)
    target.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{target.name}.", suffix=".tmp", dir=target.parent)
    os.close(fd)
    try:
        with h5py.File(tmp, "w", track_order=False) as fh:
            fh.attrs["schema"] = SCHEMA_NAME
            fh.attrs["schema_version"] = np.int64(artifact.schema_version)
            fh.attrs["stage"] = artifact.stage
            fh.attrs["system"] = artifact.system
            fh.attrs["package_version"] = artifact.package_version
            fh.attrs["git_revision"] = artifact.git_revision
            fh.attrs["code_version"] = artifact.code_version
            fh.create_dataset("config", data=artifact.config, dtype=_STR)
            inputs = fh.create_group("inputs")
            for stage in sorted(artifact.inputs):
                inputs.attrs[stage] = artifact.inputs[stage]
            _write_tree(fh.create_group("data"), artifact.data, "data")
        os.replace(tmp, target)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    return target


def write_bytes_atomic(data: bytes, path: str | os.PathLike[str]) -> Path:
    """Write ``data`` to ``path`` atomically (temporary file in the same folder, then ``os.replace``).

    Used for the files a stage exports beside its artifact (``metrics.json``, figures).
    """
    target = Path(path)
    target.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{target.name}.", suffix=".tmp", dir=target.parent)
    try:
        with os.fdopen(fd, "wb") as fh:
            fh.write(data)
        os.replace(tmp, target)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    return target


def read_artifact(path: str | os.PathLike[str], stage: str | None = None, system: str | None = None) -> Artifact:
    """Read an artifact, checking schema, version and (optionally) its stage and system.

    Raises
    ------
    ArtifactError
        Missing file, not an HDF5 file of this schema, another schema version, stage or system.
    """
    p = Path(path)
    if not p.is_file():
        raise ArtifactError(f"{p}: no such artifact (run the stage that writes it first)")
    try:
        fh = h5py.File(p, "r", locking=False)
    except OSError as exc:
        raise ArtifactError(f"{p}: not a readable HDF5 file ({exc})") from None
    with fh:
        attrs = fh.attrs
        if attrs.get("schema") != SCHEMA_NAME:
            raise ArtifactError(f"{p}: not a collocate artifact (schema {attrs.get('schema')!r})")
        version = int(attrs.get("schema_version", -1))
        if version != SCHEMA_VERSION:
            raise ArtifactError(
                f"{p}: schema version {version}, this collocate reads version {SCHEMA_VERSION}; rerun its stage"
            )
        art = Artifact(
            stage=str(attrs["stage"]),
            system=str(attrs["system"]),
            config=str(fh["config"].asstr()[()]),
            data=_read_tree(fh["data"]),
            inputs={k: str(v) for k, v in fh["inputs"].attrs.items()},
            package_version=str(attrs["package_version"]),
            git_revision=str(attrs["git_revision"]),
            code_version=str(attrs.get("code_version", "")),
            schema_version=version,
            path=p,
        )
    if stage is not None and art.stage != stage:
        raise ArtifactError(f"{p}: is a {art.stage!r} artifact, expected {stage!r}")
    if system is not None and art.system != system:
        raise ArtifactError(f"{p}: describes system {art.system!r}, but the config selects {system!r}")
    return art


def check_fresh(artifact: Artifact, upstream: Mapping[str, Artifact]) -> None:
    """Refuse an artifact whose recorded input hashes no longer match the upstream files.

    Parameters
    ----------
    artifact : Artifact
        A read artifact whose ``inputs`` record the hashes of the artifacts it was computed from.
    upstream : mapping of stage name to Artifact
        The upstream artifacts as they are on disk now (each with ``path``).
    """
    for stage, recorded in artifact.inputs.items():
        if stage not in upstream:
            continue
        up = upstream[stage]
        if up.path is None:
            continue
        if file_sha256(up.path) != recorded:
            raise ArtifactError(
                f"{artifact.path}: stale — its {stage!r} input {up.path} changed since it was written; "
                f"rerun the {artifact.stage!r} stage"
            )


def dump_config(config: Mapping[str, Any]) -> str:
    """Deterministic YAML text of a resolved config (sorted keys), as stored in artifacts."""
    return yaml.safe_dump(dict(config), sort_keys=True, default_flow_style=False, allow_unicode=True)

"""The HDF5 artifact schema: the one module that reads and writes stage artifacts.

Every artifact is an HDF5 file with

- root attributes ``schema`` (= ``SCHEMA_NAME``), ``schema_version``, ``stage``, ``system``,
  ``package_version``, ``git_revision`` (empty string when the package is not in a git checkout) and
  ``code_version`` (:func:`code_version`: the package version and a SHA-256 of the package's source files;
  the runner recomputes an artifact written by other code) and ``digest`` (SHA-256 of the payload, config
  and provenance, see :func:`payload_digest`);
- dataset ``config``: the resolved configuration as YAML text (a dataset, not an attribute: h5py caps
  attributes at ~64 KiB);
- group ``inputs``: one attribute per input stage, the SHA-256 of that input file's bytes;
- group ``data``: the stage's payload, a tree of groups (mappings), numeric datasets (arrays and
  scalars) and UTF-8 string datasets (text and lists of text). Keys are written in sorted order. A stage
  builds it from its payload dataclass with :mod:`collocate.artifacts.codec`, which also gives each
  dataset's ``units`` and ``description``: stored as that dataset's HDF5 attributes (``Artifact.attributes``,
  by path) and covered by the digest.

No timestamps are written (h5py's ``track_times`` is off), so equal inputs give byte-identical files.

Writing: the file is built in memory (h5py on an ``io.BytesIO``), then its bytes go to a temporary file
``.<name>.tmp-XXXXXXXX`` in the target folder (one ``os.write`` loop, ``fsync``), which is given the mode
``0666 & ~umask`` and moved over the target with ``os.replace``. A failed write (full disk, ``ulimit -f``)
is one :class:`StorageError` and leaves the previous file and no temporary behind.

Reading (:func:`read_artifact`, used by every stage, ``inspect`` and ``sweep-report``): the file is read
once into memory (bounded by ``MAX_ARTIFACT_BYTES``), its SHA-256 is taken of exactly those bytes and it
is parsed from them. Only hard links, plain (non-external, non-virtual) datasets of numbers or UTF-8
text with the built-in filters, and at most ``MAX_ARTIFACT_BYTES`` of decoded data are accepted, all
checked before any dataset is read (:mod:`collocate.artifacts.reader`, re-exported here:
``ArtifactError``, ``MAX_ARTIFACT_BYTES``); then the stored ``digest`` must match the payload read.

Schema version 3 (was 2): payloads written by the codec (``units``/``description`` attributes; the
synthesis' ``verification`` group holds every field of the numeric verification; simulate.h5 holds the
coordinate and input names and, for soft models, backbone shapes). Version 2 added the root attribute
``digest``. Files of another version are refused with a message naming the stage to rerun.
"""

from __future__ import annotations

import hashlib
import io
import os
import subprocess
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any, Mapping

import h5py
import numpy as np
import yaml

from collocate.artifacts.atomic import (  # noqa: F401  (re-exported: the runner and the CLI use them from here)
    TMP_MARK,
    StorageError,
    remove_stale_temps,
    write_bytes_atomic,
)
from collocate.artifacts.reader import (
    DESCRIBING,
    MAX_ARTIFACT_BYTES,
    ArtifactError,
    checked_items,
    open_hdf5,
    read_attributes,
    read_bounded,
    read_tree,
)
from collocate.core.version import __version__

SCHEMA_NAME = "collocate-artifact"
SCHEMA_VERSION = 3
#: The pipeline's stages, in order: the kinds of artifact (collocate.stages re-exports it as ``ORDER``).
STAGES: tuple[str, ...] = ("model", "check", "synthesize", "gains", "simulate", "plot")

_STR = h5py.string_dtype(encoding="utf-8")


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
    attributes : mapping of str to mapping
        ``{"units": ..., "description": ...}`` of payload members, by path under ``data``
        (``"runs/p_sati_d/t"``), written as their HDF5 attributes (:func:`collocate.artifacts.codec.encode`).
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
    digest : str
        The stored payload digest (:func:`payload_digest`), "" for an artifact not yet written.
    sha256 : str
        SHA-256 of the file bytes it was parsed from ("" when not read from a file): what downstream
        artifacts record in their ``inputs``.
    """

    stage: str
    system: str
    config: str
    data: Mapping[str, Any]
    inputs: Mapping[str, str] = field(default_factory=dict)
    attributes: Mapping[str, Mapping[str, str]] = field(default_factory=dict)
    package_version: str = ""
    git_revision: str = ""
    code_version: str = ""
    schema_version: int = SCHEMA_VERSION
    path: Path | None = None
    digest: str = ""
    sha256: str = ""


def file_sha256(path: str | os.PathLike[str]) -> str:
    """SHA-256 hex digest of a file's bytes."""
    digest = hashlib.sha256()
    with open(path, "rb") as fh:
        for chunk in iter(lambda: fh.read(1 << 20), b""):
            digest.update(chunk)
    return digest.hexdigest()


#: Seconds git may take to answer. Generous: on a loaded machine a short limit would turn a slow answer into
#: "no revision" or a clean tree, and the stored provenance would depend on the load.
GIT_TIMEOUT = 60.0


def _git(*args: str) -> str | None:
    """Output of ``git -C <package folder> ARGS``, None when git fails or is missing.

    Raises
    ------
    StorageError
        git did not answer within ``GIT_TIMEOUT`` seconds (no artifact is written with provenance that
        depends on how fast git answered).
    """
    here = Path(__file__).resolve().parent
    try:
        out = subprocess.run(["git", "-C", str(here), *args], capture_output=True, text=True,
                             timeout=GIT_TIMEOUT, check=False)
    except subprocess.TimeoutExpired as exc:
        raise StorageError(f"git {' '.join(args)} did not answer within {GIT_TIMEOUT:g} s, so the artifact's "
                           "git_revision is unknown; nothing was written") from exc
    except (OSError, subprocess.SubprocessError):
        return None
    return out.stdout if out.returncode == 0 else None


def git_revision() -> str:
    """Commit of the source tree the package runs from, ``"<rev>-dirty"`` when tracked files have
    uncommitted changes (``git status --porcelain --untracked-files=no`` non-empty), or "" when it is not a
    git checkout.

    Untracked files do not count: the artifacts a run writes (or a user's config folder) inside the tree
    must not turn a rerun's provenance dirty. Equal trees give equal strings, so reruns stay byte-identical.
    """
    rev = _git("rev-parse", "HEAD")
    if not rev:
        return ""
    status = _git("--no-optional-locks", "status", "--porcelain", "--untracked-files=no")
    return rev.strip() + ("-dirty" if status and status.strip() else "")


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


def _is_text_list(value: Any) -> bool:
    if isinstance(value, np.ndarray):
        return value.dtype.kind == "U" and value.ndim == 1 and value.size > 0
    return isinstance(value, (list, tuple)) and bool(value) and all(isinstance(v, str) for v in value)


def _write_tree(
    group: h5py.Group, tree: Mapping[str, Any], where: str, attributes: Mapping[str, Mapping[str, str]], prefix: str = ""
) -> None:
    """Write ``tree`` under ``group`` in sorted key order; ``attributes[path]`` (path relative to
    ``data``) gives a member its ``units`` and ``description``."""
    for key in sorted(tree):
        value = tree[key]
        name = str(key)
        if "/" in name or not name:
            raise ValueError(f"artifact key {where}/{name!r} is not a valid HDF5 name")
        if value is None:
            continue  # absent means None when read back
        if isinstance(value, Mapping):
            member = group.create_group(name)
            _write_tree(member, value, f"{where}/{name}", attributes, f"{prefix}{name}/")
        elif isinstance(value, str):
            member = group.create_dataset(name, data=value, dtype=_STR)
        elif _is_text_list(value):
            member = group.create_dataset(name, data=np.array([str(v) for v in value], dtype=object), dtype=_STR)
            member.attrs["kind"] = "str-list"
        else:
            arr = np.asarray(value)
            if arr.dtype == object or arr.dtype.kind in "US":
                raise TypeError(f"artifact value {where}/{name} of type {type(value).__name__} cannot be stored")
            member = group.create_dataset(name, data=arr)
        for attr in DESCRIBING:  # always in this order: equal payloads give equal bytes
            if prefix + name in attributes:
                member.attrs[attr] = str(attributes[prefix + name].get(attr, ""))


def _hash_tree(digest: Any, tree: Mapping[str, Any]) -> None:
    """Feed a canonical, unambiguous encoding of a read-back payload tree to ``digest``: every entry is
    its key, a type tag, and length-prefixed bytes (arrays: dtype, shape and C-order bytes)."""

    def put(tag: bytes, blob: bytes) -> None:
        digest.update(tag + len(blob).to_bytes(8, "little") + blob)

    for key in sorted(tree):
        value = tree[key]
        put(b"k", key.encode())
        if isinstance(value, Mapping):
            put(b"{", b"")
            _hash_tree(digest, value)
            put(b"}", b"")
        elif isinstance(value, str):
            put(b"s", value.encode())
        elif isinstance(value, list):
            put(b"l", len(value).to_bytes(8, "little"))
            for s in value:
                put(b"s", str(s).encode())
        else:
            arr = np.ascontiguousarray(value)
            put(b"a", f"{arr.dtype.str}{arr.shape}".encode())
            put(b"b", arr.tobytes())


def tree_digest(tree: Mapping[str, Any]) -> str:
    """SHA-256 (hex) of a payload tree in the canonical encoding of :func:`payload_digest` (equal trees,
    equal digests): how a cache key names arrays (a run's gains and schedule) in a few characters."""
    digest = hashlib.sha256()
    _hash_tree(digest, tree)
    return digest.hexdigest()


def payload_digest(
    stage: str, system: str, config: str, inputs: Mapping[str, str], data: Mapping[str, Any],
    package_version: str, git_revision: str, schema_version: int, code_version: str = "",
    attributes: Mapping[str, Mapping[str, str]] | None = None,
) -> str:
    """SHA-256 (hex) of everything an artifact states: header, config text, input hashes and the payload
    *as read back from HDF5* (so writer and reader hash the same values), with the payload's ``units`` and
    ``description`` attributes (``attributes``, by path). Deterministic: equal
    artifacts give equal digests. It detects edits of the file (e.g. ``collocated`` flipped to True with
    h5py), not a forger who also recomputes it."""
    digest = hashlib.sha256()
    header = {
        "schema": SCHEMA_NAME, "schema_version": str(schema_version), "stage": stage, "system": system,
        "package_version": package_version, "git_revision": git_revision, "code_version": code_version,
        "config": config,
        "inputs": dict(inputs),
    }
    _hash_tree(digest, header)
    _hash_tree(digest, {"data": data})
    _hash_tree(digest, {"attributes": {k: dict(v) for k, v in (attributes or {}).items()}})
    return digest.hexdigest()


def encode_artifact(artifact: Artifact) -> tuple[bytes, Artifact]:
    """The HDF5 file of ``artifact`` as bytes (built in memory; deterministic), with its digest, and the
    artifact as :func:`read_artifact` parses those bytes: payload and attributes read back from the HDF5
    file, ``digest`` and ``sha256`` set, ``path`` None.

    The writer already reads the payload back to take its digest; returning it spares the runner a
    second parse of every file it has just written (issue 12: each file parsed once).
    """
    if artifact.stage not in STAGES:
        raise ValueError(f"unknown stage {artifact.stage!r}")
    buf = io.BytesIO()
    with h5py.File(buf, "w", track_order=False) as fh:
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
        _write_tree(fh.create_group("data"), artifact.data, "data", artifact.attributes)
        # The digest is taken of the payload as HDF5 returns it, exactly what a reader will hash.
        data = read_tree(fh["data"], "data", [MAX_ARTIFACT_BYTES * 4])
        attributes = read_attributes(fh["data"], "", [MAX_ARTIFACT_BYTES * 4])
        digest = payload_digest(
            artifact.stage, artifact.system, artifact.config, artifact.inputs, data,
            artifact.package_version, artifact.git_revision, artifact.schema_version, artifact.code_version,
            attributes,
        )
        fh.attrs["digest"] = digest
    blob = buf.getvalue()
    return blob, replace(
        artifact, config=str(artifact.config), data=data, attributes=attributes,
        inputs={k: str(v) for k, v in artifact.inputs.items()}, path=None, digest=digest,
        sha256=hashlib.sha256(blob).hexdigest(),
    )


def artifact_bytes(artifact: Artifact) -> bytes:
    """The HDF5 file of ``artifact`` as bytes (built in memory; deterministic), with its digest."""
    return encode_artifact(artifact)[0]


def write_artifact(artifact: Artifact, path: str | os.PathLike[str]) -> Path:
    """Write ``artifact`` to ``path`` atomically (see :func:`write_bytes_atomic`) and return the path.

    The file is built completely in memory first, so a failing write can only happen in one place and
    nothing of HDF5 ever sees a failing disk.
    """
    return write_bytes_atomic(artifact_bytes(artifact), path)


def _rerun(stage: str | None) -> str:
    return f"rerun `collocate {stage}`" if stage in STAGES else "rerun the stage that wrote it"


def _checked_header(attrs: h5py.AttributeManager, p: Path, rerun: str) -> int:
    """The schema version of a file whose root attributes name this schema, this version and a digest."""
    if attrs.get("schema") != SCHEMA_NAME:
        raise ArtifactError(f"{p}: not a collocate artifact (schema {attrs.get('schema')!r})")
    version = int(attrs.get("schema_version", -1))
    if version != SCHEMA_VERSION:
        raise ArtifactError(f"{p}: schema version {version}, this collocate reads version {SCHEMA_VERSION}; {rerun}")
    if not isinstance(attrs.get("digest"), str):
        raise ArtifactError(f"{p}: no payload digest; {rerun}")
    return version


_Parts = tuple[dict[str, str], int, str, dict[str, str], dict[str, Any], dict[str, dict[str, str]]]


def _parts(fh: h5py.File, p: Path, rerun: str) -> _Parts:
    """Header attributes, schema version, config text, input hashes, payload and its attributes of an open file.

    Every member is checked (:func:`~collocate.artifacts.reader.checked_items`) before it is read, under
    one budget of :data:`MAX_ARTIFACT_BYTES` decoded bytes for the whole file.
    """
    attrs = fh.attrs
    version = _checked_header(attrs, p, rerun)
    budget = [MAX_ARTIFACT_BYTES]
    top = dict(checked_items(fh, "", budget))
    if not {"config", "inputs", "data"} <= set(top) or not isinstance(top["data"], h5py.Group):
        raise ArtifactError(f"{p}: incomplete artifact (no config, inputs or data); {rerun}")
    head = {k: str(attrs[k]) for k in ("stage", "system", "package_version", "git_revision", "digest")}
    head["code_version"] = str(attrs.get("code_version", ""))
    config = str(top["config"].asstr()[()])
    inputs = {k: str(v) for k, v in top["inputs"].attrs.items()}
    data = read_tree(top["data"], "/data", budget)
    return head, version, config, inputs, data, read_attributes(top["data"], "", [MAX_ARTIFACT_BYTES])


def _read_parts(blob: bytes, p: Path, rerun: str) -> _Parts:
    """:func:`_parts` of the HDF5 file in ``blob``; an unsafe or undecodable file is one ArtifactError."""
    fh = open_hdf5(blob, p, rerun)
    try:
        with fh:
            return _parts(fh, p, rerun)
    except ArtifactError:
        raise
    except (ValueError, TypeError, KeyError, OSError, RuntimeError) as exc:
        # Unsafe structure (ValueError from checked_items) or a file HDF5 cannot decode.
        raise ArtifactError(f"{p}: refused: {exc}; delete it or {rerun}") from None


def read_artifact(path: str | os.PathLike[str], stage: str | None = None, system: str | None = None) -> Artifact:
    """Read an artifact, checking that it is safe to read, of this schema and version, untampered
    (digest), and (optionally) of the expected stage and system.

    The file is read once; ``Artifact.sha256`` is the SHA-256 of exactly those bytes (what downstream
    artifacts record as their input), and the artifact is parsed from them. Steps: bounded bytes
    (:func:`~collocate.artifacts.reader.read_bounded`) → :func:`parse_artifact`.

    Raises
    ------
    ArtifactError
        Missing, larger than ``MAX_ARTIFACT_BYTES``, corrupt or not HDF5, with links or datasets that
        point outside the file or decode beyond the bound, not of this schema or version, digest
        mismatch, another stage or system. One line, naming the file and the stage to rerun.
    """
    p = Path(path)
    return parse_artifact(read_bounded(p, _rerun_of(p, stage)), p, stage, system)


def _rerun_of(p: Path, stage: str | None) -> str:
    return _rerun(stage if stage is not None else (p.stem if p.stem in STAGES else None))


def parse_artifact(blob: bytes, path: str | os.PathLike[str], stage: str | None = None,
                   system: str | None = None) -> Artifact:
    """The artifact in ``blob`` (the bytes of the file at ``path``), checked as by :func:`read_artifact`:
    header and checked members (:func:`_read_parts`) → digest recomputed (:func:`payload_digest`) →
    stage and system (:func:`expect_identity`). ``path`` names the file in messages and in ``Artifact.path``."""
    p = Path(path)
    rerun = _rerun_of(p, stage)
    sha = hashlib.sha256(blob).hexdigest()
    head, version, config, inputs, data, attributes = _read_parts(blob, p, rerun)
    recomputed = payload_digest(
        head["stage"], head["system"], config, inputs, data, head["package_version"], head["git_revision"], version,
        head["code_version"], attributes,
    )
    if recomputed != head["digest"]:
        raise ArtifactError(f"{p}: digest mismatch: the file was modified after collocate wrote it; {rerun}")
    art = Artifact(
        stage=head["stage"], system=head["system"], config=config, data=data, inputs=inputs, attributes=attributes,
        package_version=head["package_version"], git_revision=head["git_revision"],
        code_version=head["code_version"], schema_version=version,
        path=p, digest=head["digest"], sha256=sha,
    )
    expect_identity(art, p, stage, system)
    return art


def expect_identity(art: Artifact, path: Path, stage: str | None, system: str | None) -> None:
    """Refuse (:class:`ArtifactError`) an artifact of another stage or system than expected (None: any)."""
    rerun = _rerun_of(path, stage)
    if stage is not None and art.stage != stage:
        raise ArtifactError(f"{path}: is a {art.stage!r} artifact, expected {stage!r}; {rerun}")
    if system is not None and art.system != system:
        raise ArtifactError(f"{path}: describes system {art.system!r}, but the config selects {system!r}; {rerun} "
                            "with this config (or `collocate run`, which rewrites every stage), or set another output_dir")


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
        if not up.sha256:
            continue
        if up.sha256 != recorded:
            raise ArtifactError(
                f"{artifact.path}: stale — its {stage!r} input {up.path} changed since it was written; "
                f"rerun the {artifact.stage!r} stage"
            )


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


def dump_config(config: Mapping[str, Any]) -> str:
    """Deterministic YAML text of a resolved config (no ``system.source``), as stored in artifacts.

    Keys keep their order (hydra's composition order), never sorted: later stages rebuild the system
    from this text, and some mappings' order carries meaning (a Legendre block's ``orders`` fix the order
    of its columns). Equal configs still give equal text, so reruns stay byte-identical.
    """
    return yaml.safe_dump(stored_config(config), sort_keys=False, default_flow_style=False, allow_unicode=True)

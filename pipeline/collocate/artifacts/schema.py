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
  scalars) and UTF-8 string datasets (text and lists of text). Keys are written in sorted order.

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

Schema version 2 (was 1): adds the root attribute ``digest``.
"""

from __future__ import annotations

import errno
import hashlib
import io
import os
import signal
import subprocess
import tempfile
import threading
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Mapping

import h5py
import numpy as np
import yaml

from collocate.artifacts.reader import (
    MAX_ARTIFACT_BYTES,
    ArtifactError,
    checked_items,
    open_hdf5,
    read_bounded,
    read_tree,
)
from collocate.core.version import __version__

SCHEMA_NAME = "collocate-artifact"
SCHEMA_VERSION = 2
#: The pipeline's stages, in order: the kinds of artifact (collocate.stages re-exports it as ``ORDER``).
STAGES: tuple[str, ...] = ("model", "check", "synthesize", "gains", "simulate", "plot")
TMP_MARK = ".tmp-"  # temporary files are ".<name>.tmp-XXXXXXXX" (cleaned by remove_stale_temps)

_STR = h5py.string_dtype(encoding="utf-8")


class StorageError(RuntimeError):
    """A file could not be written (full disk, file-size limit, permissions) or the output folder is
    busy. The message names the file; the previous file is intact (exit 1)."""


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


def payload_digest(
    stage: str, system: str, config: str, inputs: Mapping[str, str], data: Mapping[str, Any],
    package_version: str, git_revision: str, schema_version: int, code_version: str = "",
) -> str:
    """SHA-256 (hex) of everything an artifact states: header, config text, input hashes and the payload
    *as read back from HDF5* (so writer and reader hash the same values). Deterministic: equal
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
    return digest.hexdigest()


def _ignore_sigxfsz() -> None:
    """Make a write past ``ulimit -f`` fail with EFBIG instead of killing the process with SIGXFSZ.

    Signal handlers can only be set from the main thread; in another thread the disposition the main
    thread set (the CLI sets it at start-up) applies.
    """
    if hasattr(signal, "SIGXFSZ") and threading.current_thread() is threading.main_thread():
        signal.signal(signal.SIGXFSZ, signal.SIG_IGN)


def _umask() -> int:
    """The process umask: from /proc/self/status (Linux ≥ 4.7) without changing it, else by setting
    and restoring it (``os.umask`` is the only portable way to read it)."""
    try:
        with open("/proc/self/status", encoding="ascii") as fh:
            for line in fh:
                if line.startswith("Umask:"):
                    return int(line.split()[1], 8)
    except (OSError, ValueError, IndexError):
        pass
    mask = os.umask(0o022)
    os.umask(mask)
    return mask


def _file_mode() -> int:
    """``0o666 & ~umask``: the mode ``open(..., "w")`` would give (mkstemp creates 0600)."""
    return 0o666 & ~_umask()


def write_bytes_atomic(data: bytes, path: str | os.PathLike[str], tmp_dir: str | os.PathLike[str] | None = None) -> Path:
    """Write ``data`` to ``path`` atomically and return the path.

    The bytes go to ``.<name>.tmp-XXXXXXXX`` in ``tmp_dir`` (default: the target's folder; it must be on
    the same file system) with one ``os.write`` loop and ``fsync``; the file gets ``0666 & ~umask`` and
    replaces ``path`` with ``os.replace``. Used for artifacts and the files exported beside them.

    Raises
    ------
    StorageError
        The write failed (EFBIG under ``ulimit -f``, ENOSPC, EACCES, ...): the temporary is removed and
        the previous file is intact.
    """
    target = Path(path)
    _ignore_sigxfsz()
    tmp: str | None = None
    try:
        target.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(prefix=f".{target.name}{TMP_MARK}", dir=tmp_dir or target.parent)
        try:
            view = memoryview(data)
            while view:
                view = view[os.write(fd, view):]
            os.fchmod(fd, _file_mode())
            os.fsync(fd)
        finally:
            os.close(fd)
        os.replace(tmp, target)
        tmp = None
    except OSError as exc:
        reason = os.strerror(exc.errno) if exc.errno else str(exc)
        hint = " (file-size limit, see `ulimit -f`)" if exc.errno == errno.EFBIG else ""
        raise StorageError(f"{target}: could not be written: {reason}{hint}; any previous file is unchanged") from None
    finally:
        if tmp is not None:
            Path(tmp).unlink(missing_ok=True)
    return target


def remove_stale_temps(folder: str | os.PathLike[str]) -> list[Path]:
    """Remove the temporary files (``.<name>.tmp-*``) a killed stage left in ``folder``; return them.

    Call it only while holding the folder's lock (:func:`collocate.stages.runner.folder_lock`), so that no
    live write's temporary is removed.
    """
    removed = []
    root = Path(folder)
    if root.is_dir():
        for p in sorted(root.glob(f".*{TMP_MARK}*")):
            if p.is_file() and not p.is_symlink():
                p.unlink(missing_ok=True)
                removed.append(p)
    return removed


def artifact_bytes(artifact: Artifact) -> bytes:
    """The HDF5 file of ``artifact`` as bytes (built in memory; deterministic), with its digest."""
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
        _write_tree(fh.create_group("data"), artifact.data, "data")
        # The digest is taken of the payload as HDF5 returns it, exactly what a reader will hash.
        fh.attrs["digest"] = payload_digest(
            artifact.stage, artifact.system, artifact.config, artifact.inputs,
            read_tree(fh["data"], "data", [MAX_ARTIFACT_BYTES * 4]),
            artifact.package_version, artifact.git_revision, artifact.schema_version, artifact.code_version,
        )
    return buf.getvalue()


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


def _parts(fh: h5py.File, p: Path, rerun: str) -> tuple[dict[str, str], int, str, dict[str, str], dict[str, Any]]:
    """Header attributes, schema version, config text, input hashes and payload of an open file.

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
    return head, version, config, inputs, read_tree(top["data"], "/data", budget)


def _read_parts(blob: bytes, p: Path, rerun: str) -> tuple[dict[str, str], int, str, dict[str, str], dict[str, Any]]:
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
    (:func:`~collocate.artifacts.reader.read_bounded`) → header and checked members (:func:`_read_parts`)
    → digest recomputed (:func:`payload_digest`) → stage and system.

    Raises
    ------
    ArtifactError
        Missing, larger than ``MAX_ARTIFACT_BYTES``, corrupt or not HDF5, with links or datasets that
        point outside the file or decode beyond the bound, not of this schema or version, digest
        mismatch, another stage or system. One line, naming the file and the stage to rerun.
    """
    p = Path(path)
    rerun = _rerun(stage if stage is not None else (p.stem if p.stem in STAGES else None))
    blob = read_bounded(p, rerun)
    sha = hashlib.sha256(blob).hexdigest()
    head, version, config, inputs, data = _read_parts(blob, p, rerun)
    recomputed = payload_digest(
        head["stage"], head["system"], config, inputs, data, head["package_version"], head["git_revision"], version,
        head["code_version"],
    )
    if recomputed != head["digest"]:
        raise ArtifactError(f"{p}: digest mismatch: the file was modified after collocate wrote it; {rerun}")
    art = Artifact(
        stage=head["stage"], system=head["system"], config=config, data=data, inputs=inputs,
        package_version=head["package_version"], git_revision=head["git_revision"],
        code_version=head["code_version"], schema_version=version,
        path=p, digest=head["digest"], sha256=sha,
    )
    if stage is not None and art.stage != stage:
        raise ArtifactError(f"{p}: is a {art.stage!r} artifact, expected {stage!r}; {rerun}")
    if system is not None and art.system != system:
        raise ArtifactError(f"{p}: describes system {art.system!r}, but the config selects {system!r}; {rerun} "
                            "with this config (or `collocate run`, which rewrites every stage), or set another output_dir")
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

"""A content-addressed store of stage artifacts, shared by the jobs of a sweep and by later runs.

An entry is the exact bytes of an artifact, filed under a key that names everything those bytes depend
on (:func:`cache_key`): the stage, the config sections it depends on as stored (the artifact's ``config``
dataset), the SHA-256 of each input artifact's bytes, the code version and the git revision (both are
root attributes of the file) and the schema version. Equal keys therefore mean equal bytes, and a hit
copied into a run folder is byte-identical to the artifact the stage would have computed there.

Layout: ``<root>/<stage>/<key>.h5``, beside each entry its lock file ``.<key>.lock``. The runner first
looks an entry up without its lock (:meth:`ArtifactCache.peek`: entries are replaced only whole, so a hit
needs none); on a miss it holds the entry's lock (:func:`~collocate.artifacts.locking.file_lock`) while it
looks the entry up again, computes it and stores it, so of two jobs that need the same model one computes it
and the other waits, then hits. Entries are written like artifacts (a temporary in the same folder, ``fsync``, ``os.replace``),
so a reader never sees half an entry, and a killed writer leaves at most a temporary, removed by the
next holder of that entry's lock. An entry is verified on every hit — the artifact reader's checks
(bounded, safe members, digest) and its key recomputed from the header and config stored in it — and
one that fails (truncated, edited, misfiled) is removed, with one line on stderr, and recomputed.

The store knows stage names only as strings (the runner computes the keys); it never runs a stage.

Parts of a stage's result can be cached one by one (:class:`PartCache`; the simulate stage's runs, so that
the baseline every job of a sweep simulates alike is simulated once): an entry of the stage's folder whose
config is the part's key material, whose inputs are the hashes the part depends on and whose payload is
the part, keyed, locked, stored and verified as any other entry.
"""

from __future__ import annotations

import contextlib
import hashlib
import json
import sys
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable, Iterator, Mapping, TypeVar

from collocate.artifacts import schema
from collocate.artifacts.codec import encode, from_payload
from collocate.artifacts.locking import LOCK_TIMEOUT, file_lock

ENTRY_SUFFIX = ".h5"
LOCK_SUFFIX = ".lock"
T = TypeVar("T")


def cache_key(stage: str, config_text: str, inputs: Mapping[str, str], code_version: str, git_revision: str) -> str:
    """The SHA-256 (hex) naming the artifact of ``stage`` computed from these ingredients.

    Parameters
    ----------
    stage : str
        Stage name.
    config_text : str
        The config sections the stage depends on, as stored in the artifact (``dump_config`` text).
    inputs : mapping of str to str
        SHA-256 of the bytes of each input artifact, by stage name.
    code_version, git_revision : str
        As written in the artifact's root attributes (:func:`~collocate.artifacts.schema.code_version`,
        :func:`~collocate.artifacts.schema.git_revision`).
    """
    # JSON of a list: unambiguous field boundaries (no concatenation of strings can collide).
    blob = json.dumps(
        [schema.SCHEMA_NAME, schema.SCHEMA_VERSION, stage, config_text, sorted(inputs.items()), code_version,
         git_revision],
        ensure_ascii=True, separators=(",", ":"),
    )
    return hashlib.sha256(blob.encode()).hexdigest()


def _entry_key(art: schema.Artifact) -> str:
    """The key an entry's own header and config say it belongs under."""
    return cache_key(art.stage, art.config, art.inputs, art.code_version, art.git_revision)


@dataclass(frozen=True)
class StageUsage:
    """What the cache holds for one stage: number of entries and their total size in bytes."""

    stage: str
    entries: int
    size: int


@dataclass(frozen=True)
class ArtifactCache:
    """The store under ``root`` (default ``outputs/.cache``); nothing is created until an entry is locked.

    Attributes
    ----------
    root : Path
        Folder of the store.
    lock_timeout : float
        Seconds to wait for another process computing the same entry before failing "busy".
    notify : callable or None
        Where the one-line messages go (waiting for an entry, an entry refused); default stderr.
    """

    root: Path
    lock_timeout: float = LOCK_TIMEOUT
    notify: Callable[[str], None] | None = None

    def _say(self, message: str) -> None:
        (self.notify or (lambda m: print(m, file=sys.stderr, flush=True)))(message)

    def entry_path(self, stage: str, key: str) -> Path:
        """``<root>/<stage>/<key>.h5``."""
        return self.root / stage / f"{key}{ENTRY_SUFFIX}"

    @contextlib.contextmanager
    def locked(self, stage: str, key: str) -> Iterator[None]:
        """Hold the entry's lock (see :func:`~collocate.artifacts.locking.file_lock`); under it, remove
        the temporaries a killed writer of this entry left.

        Raises
        ------
        schema.StorageError
            Another process held the entry for ``lock_timeout`` seconds, or the lock cannot be created.
        """
        entry = self.entry_path(stage, key)
        lock = entry.with_name(f".{key}{LOCK_SUFFIX}")
        with file_lock(
            lock, self.lock_timeout, self.notify, kind="cache entry",
            waiting=f"waiting for cache entry {entry}: another collocate run is computing it",
            busy=f"{entry}: busy, another collocate run has been computing it for {self.lock_timeout:g} s",
        ):
            for tmp in entry.parent.glob(f".{entry.name}{schema.TMP_MARK}*"):
                tmp.unlink(missing_ok=True)
            yield

    def peek(self, stage: str, key: str) -> tuple[bytes, schema.Artifact] | None:
        """A verified entry as :meth:`get_entry` gives it, looked up without the entry's lock, or None
        (missing, or failing verification: left for :meth:`get_entry` under the lock to refuse and remove).

        Safe without the lock because an entry is only ever replaced whole (``os.replace``) or unlinked: the
        bytes read are one complete entry, and they are verified as under the lock. So jobs that hit the
        same entry do not queue behind one another's verification (a hit of the Sec. VII check entry
        parses ≈ 400 HDF5 objects), and a hit never waits for the lock's holder."""
        try:
            return self._read_entry(stage, key)
        except (schema.ArtifactError, OSError):
            return None

    def _read_entry(self, stage: str, key: str) -> tuple[bytes, schema.Artifact] | None:
        """The entry's bytes and artifact, verified (reader checks, key recomputed), or None when there is none;
        raises ArtifactError or OSError when it fails verification or cannot be read."""
        entry = self.entry_path(stage, key)
        if not entry.is_file():
            return None
        blob = schema.read_bounded(entry, "it is recomputed")
        art = schema.parse_artifact(blob, entry, stage=stage)
        if _entry_key(art) != key:
            raise schema.ArtifactError(f"{entry}: its header and config belong under another key")
        return blob, art

    def get(self, stage: str, key: str) -> bytes | None:
        """The bytes of a verified entry, or None (missing, or refused and removed). Call it under
        :meth:`locked`."""
        entry = self.get_entry(stage, key)
        return None if entry is None else entry[0]

    def get_entry(self, stage: str, key: str) -> tuple[bytes, schema.Artifact] | None:
        """A verified entry as its bytes and the artifact parsed from them (read and parsed once), or None
        (missing, or refused and removed). Call it under :meth:`locked`."""
        try:
            return self._read_entry(stage, key)
        except (schema.ArtifactError, OSError) as exc:
            self._say(f"cache entry refused and recomputed: {exc}")
            self.entry_path(stage, key).unlink(missing_ok=True)
            return None

    def put(self, stage: str, key: str, blob: bytes) -> bool:
        """Store ``blob`` as the entry (atomically); call it under :meth:`locked`. Return whether it was
        stored: a failed write (full disk, read-only cache) is one warning line, not an error — the
        cache only saves time, and the run's own artifact is already written."""
        try:
            schema.write_bytes_atomic(blob, self.entry_path(stage, key))
        except schema.StorageError as exc:
            self._say(f"warning: not cached: {exc}")
            return False
        return True

    def _stage_dirs(self) -> list[Path]:
        if not self.root.is_dir():
            return []
        return sorted(p for p in self.root.iterdir() if p.is_dir() and not p.is_symlink() and p.name in schema.STAGES)

    def usage(self) -> list[StageUsage]:
        """Entries and bytes per stage (``collocate cache info``), in the order of the stages."""
        found = {d.name: sorted(d.glob(f"[!.]*{ENTRY_SUFFIX}")) for d in self._stage_dirs()}
        return [StageUsage(stage, len(found[stage]), sum(p.stat().st_size for p in found[stage]))
                for stage in schema.STAGES if stage in found]

    def clear(self) -> tuple[int, int]:
        """Remove every entry whose lock is free (with its lock file and temporaries); return (removed,
        busy). An entry being computed right now is left to its writer."""
        removed = busy = 0
        quiet = ArtifactCache(self.root, 0.0, lambda m: None)  # never wait: a held entry is busy
        for folder in self._stage_dirs():
            keys = {p.name.removesuffix(ENTRY_SUFFIX) for p in folder.glob(f"[!.]*{ENTRY_SUFFIX}")}
            keys |= {p.name[1:].removesuffix(LOCK_SUFFIX) for p in folder.glob(f".*{LOCK_SUFFIX}")}
            for key in sorted(keys):
                entry = self.entry_path(folder.name, key)
                try:
                    with quiet.locked(folder.name, key):
                        removed += entry.is_file()
                        entry.unlink(missing_ok=True)
                        # Unlinked while held: a process that opened it before waits on the old inode
                        # and may compute the entry once more; entries stay valid (atomic replace).
                        (folder / f".{key}{LOCK_SUFFIX}").unlink(missing_ok=True)
                except schema.StorageError:
                    busy += 1
        return removed, busy


@dataclass(frozen=True)
class PartCache:
    """Parts of one stage's result (stored dataclasses, :mod:`collocate.artifacts.codec`) cached one by one
    in ``cache``, for a stage that computes several independent ones (the simulate stage's runs).

    Attributes
    ----------
    cache : ArtifactCache
        The store; a part's entry lies in its stage's folder.
    lookup : bool
        Whether a part is looked up before it is computed (False under ``collocate run``, which
        recomputes everything: parts are computed and stored).
    code_version, git_revision : str
        As the runner writes them in artifacts: part of the key and of the entry's header.
    """

    cache: ArtifactCache
    lookup: bool
    code_version: str
    git_revision: str

    def fetch(self, stage: str, system: str, material: Mapping[str, Any], inputs: Mapping[str, str],
              cls: type[T], compute: Callable[[], T]) -> tuple[T, bool]:
        """The part of class ``cls`` that ``material`` and ``inputs`` determine: the verified entry's payload
        when ``lookup`` and it is stored, else ``compute()`` (then stored); and whether it was a hit.

        Parameters
        ----------
        stage, system : str
            The stage the part belongs to and the system (the entry's header).
        material : mapping
            Everything the part depends on besides ``inputs`` and the code, as plain YAML-able values (arrays
            named by :func:`~collocate.artifacts.schema.tree_digest`): stored as the entry's config text.
        inputs : mapping of str to str
            SHA-256 of the input artifacts the part depends on, by stage name.
        cls : type
            The part's stored dataclass (the entry's payload is read back as one).
        compute : callable
            Computes the part on a miss; it runs holding the entry's lock, so a concurrent job needing the
            same part waits for it and then hits.
        """
        text = schema.dump_config({"part": dict(material)})
        key = cache_key(stage, text, inputs, self.code_version, self.git_revision)
        entry = self.cache.peek(stage, key) if self.lookup else None
        if entry is not None:  # a hit needs no lock (see ArtifactCache.peek)
            return from_payload(cls, entry[1].data), True
        with self.cache.locked(stage, key):
            entry = self.cache.get_entry(stage, key) if self.lookup else None
            if entry is not None:
                return from_payload(cls, entry[1].data), True
            value = compute()
            data, attributes = encode(value)
            self.cache.put(stage, key, schema.artifact_bytes(schema.Artifact(
                stage=stage, system=system, config=text, data=data, attributes=attributes, inputs=dict(inputs),
                package_version=schema.package_version(), git_revision=self.git_revision,
                code_version=self.code_version,
            )))
        return value, False

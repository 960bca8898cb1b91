"""The safe reader of artifact files: bounded bytes, HDF5 parsed from them, every member checked first.

An artifact may come from anywhere (a shared folder, a download), so nothing in it is trusted before it
is checked: the file is read once into memory (at most :data:`MAX_ARTIFACT_BYTES`), parsed from those
bytes, and each member of a group is checked before it is touched — hard links only, plain
(non-external, non-virtual) datasets of numbers or UTF-8 text with the filters built into HDF5, at most
:data:`MAX_ARTIFACT_BYTES` of decoded data for the whole file, at most :data:`MAX_DEPTH` nested groups.

This module knows HDF5 and its hazards, not the artifact schema (header attributes, digest, stage
names): :func:`collocate.artifacts.schema.read_artifact` composes these steps with the schema's own
checks. Every refusal is one :class:`ArtifactError` line naming the file and what to rerun.
"""

from __future__ import annotations

import io
import os
from pathlib import Path
from typing import Any, Iterator

import h5py
import numpy as np

# Bound on an artifact's file size and on the decoded size of its datasets (shape × itemsize, summed):
# far above any artifact the pipeline writes (the Sec. VII plot.h5 is a few MB), far below a
# decompression bomb (600 M one-byte elements of zeros, gzip'ed to a few hundred KB).
MAX_ARTIFACT_BYTES = 512 * 2**20
MAX_DEPTH = 32  # nesting of groups in ``data`` (the pipeline writes ≤ 5); a hard-link cycle ends here
# HDF5's built-in filters; anything else would make HDF5 look for a plugin library to load.
_FILTERS_OK = frozenset({h5py.h5z.FILTER_DEFLATE, h5py.h5z.FILTER_SHUFFLE, h5py.h5z.FILTER_FLETCHER32})


class ArtifactError(RuntimeError):
    """An artifact is missing, of another schema/version/system, stale, tampered with, corrupt or
    unsafe to read. The message says which and what to do (exit 2)."""


def checked_items(group: h5py.Group, where: str, budget: list[int]) -> Iterator[tuple[str, Any]]:
    """The members of ``group``, each checked before it is touched: hard links only, no external or
    virtual storage, no plugin filters, numbers or UTF-8 text only, decoded size within ``budget``.

    ``budget`` is a one-element list holding the bytes still allowed (shared by the whole file).
    Raises ValueError (the caller turns it into an :class:`ArtifactError` naming the file).
    """
    for name in group:
        link = group.get(name, getlink=True)
        if not isinstance(link, h5py.HardLink):
            # Soft and external links can point anywhere (another file, /etc/passwd): never followed.
            raise ValueError(f"{where}/{name} is a {type(link).__name__}, not stored in the file")
        item = group[name]
        if isinstance(item, h5py.Dataset):
            _check_dataset(item, f"{where}/{name}", budget)
        elif not isinstance(item, h5py.Group):
            raise ValueError(f"{where}/{name} is a {type(item).__name__}, not a group or dataset")
        yield name, item


def _check_dataset(item: h5py.Dataset, where: str, budget: list[int]) -> None:
    """Raise ValueError unless ``item`` is stored in the file, unfiltered by plugins, of numbers or text,
    and its decoded size (elements × item size, bytes) still fits ``budget`` (which it then uses up)."""
    plist = item.id.get_create_plist()
    if plist.get_external_count() > 0 or item.is_virtual:
        raise ValueError(f"{where} keeps its data outside the file (external/virtual dataset)")
    for i in range(plist.get_nfilters()):
        if plist.get_filter(i)[0] not in _FILTERS_OK:
            raise ValueError(f"{where} uses a filter that is not built into HDF5")
    is_text = h5py.check_string_dtype(item.dtype) is not None
    if not is_text and item.dtype.kind not in "biufc":
        raise ValueError(f"{where} has dtype {item.dtype}, not numbers or text")
    size = int(item.size) * int(item.dtype.itemsize)
    budget[0] -= size
    if budget[0] < 0:
        raise ValueError(
            f"{where} would decode to {size} bytes: the artifact exceeds the bound of {MAX_ARTIFACT_BYTES} bytes"
        )


def read_tree(group: h5py.Group, where: str, budget: list[int], depth: int = 0) -> dict[str, Any]:
    """The payload tree under ``group``: groups as dicts, text as str, text lists as lists of str,
    numbers as numpy arrays (scalars as Python numbers); every member checked by :func:`checked_items`.

    Raises ValueError for an unsafe member or a nesting deeper than :data:`MAX_DEPTH`.
    """
    if depth > MAX_DEPTH:
        raise ValueError(f"{where} is nested deeper than {MAX_DEPTH} groups (a hard-link cycle?)")
    out: dict[str, Any] = {}
    for name, item in checked_items(group, where, budget):
        if isinstance(item, h5py.Group):
            out[name] = read_tree(item, f"{where}/{name}", budget, depth + 1)
        elif h5py.check_string_dtype(item.dtype) is not None:
            if item.attrs.get("kind") == "str-list":
                out[name] = [str(s) for s in item.asstr()[()]]
            else:
                out[name] = str(item.asstr()[()])
        else:
            value = item[()]
            out[name] = value.item() if isinstance(value, np.generic) else value
    return out


def read_bounded(p: Path, rerun: str) -> bytes:
    """The bytes of file ``p``, read once, refused above :data:`MAX_ARTIFACT_BYTES`.

    ``rerun`` ends the messages (what the user should do, e.g. "rerun `collocate check`").

    Raises
    ------
    ArtifactError
        Missing, unreadable, or larger than the bound (also when it grew while being read).
    """
    if not p.is_file():
        raise ArtifactError(f"{p}: no such artifact (run the stage that writes it first)")
    try:
        with open(p, "rb") as fh_raw:
            size = os.fstat(fh_raw.fileno()).st_size
            if size > MAX_ARTIFACT_BYTES:
                raise ArtifactError(f"{p}: {size} bytes, above the bound of {MAX_ARTIFACT_BYTES}; delete it or {rerun}")
            blob = fh_raw.read(MAX_ARTIFACT_BYTES + 1)
        if len(blob) > MAX_ARTIFACT_BYTES:  # it grew after fstat
            raise ArtifactError(f"{p}: above the bound of {MAX_ARTIFACT_BYTES} bytes; delete it or {rerun}")
    except OSError as exc:
        raise ArtifactError(f"{p}: cannot be read ({os.strerror(exc.errno) if exc.errno else exc})") from None
    return blob


def open_hdf5(blob: bytes, p: Path, rerun: str) -> h5py.File:
    """The HDF5 file parsed from ``blob`` (read-only, in memory), or ArtifactError naming ``p``."""
    try:
        return h5py.File(io.BytesIO(blob), "r")
    except OSError:
        raise ArtifactError(f"{p}: corrupt (truncated?), not a readable HDF5 file; delete it or {rerun}") from None


#: The attributes a payload member may carry besides ``kind`` (:mod:`collocate.artifacts.codec`).
DESCRIBING = ("units", "description")


def read_attributes(group: h5py.Group, prefix: str, budget: list[int], depth: int = 0) -> dict[str, dict[str, str]]:
    """``units`` and ``description`` of every member under ``group``, by path relative to the payload
    (``"runs/p_sati_d/t"``); members without them are left out. Text only: anything else is refused.

    Raises ValueError for an unsafe member, a non-text attribute or a nesting deeper than :data:`MAX_DEPTH`.
    """
    if depth > MAX_DEPTH:
        raise ValueError(f"/data/{prefix} is nested deeper than {MAX_DEPTH} groups (a hard-link cycle?)")
    out: dict[str, dict[str, str]] = {}
    for name, item in checked_items(group, f"/data/{prefix}", budget):
        present = {k: item.attrs[k] for k in DESCRIBING if k in item.attrs}
        if present:
            if not all(isinstance(v, str) for v in present.values()):
                raise ValueError(f"/data/{prefix}{name} has a units/description attribute that is not text")
            out[prefix + name] = {k: str(present.get(k, "")) for k in DESCRIBING}
        if isinstance(item, h5py.Group):
            out |= read_attributes(item, f"{prefix}{name}/", budget, depth + 1)
    return out

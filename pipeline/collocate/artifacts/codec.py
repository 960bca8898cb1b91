"""The one dataclass ↔ artifact-payload mapper, used by every stage to write its payload and to read it back.

A payload dataclass declares its stored form once, in its fields: the name is the HDF5 key, the type hint
says how the value is stored and read back, and the field's metadata (:mod:`collocate.core.stored`) adds
``units``/``description`` attributes, leaves a field out (``stored: False``), merges a nested dataclass
into its parent (``flatten``) or stacks a tuple of dataclasses along a leading axis (``stack``).

Type hint → stored value (→ read back):

- ``np.ndarray``: a numeric dataset (→ ``np.asarray``, dtype kept);
- ``float``, ``int``, ``bool``: a scalar dataset (→ the Python type);
- ``str``: a UTF-8 text dataset;
- ``tuple[str, ...]``: a list of text (absent when empty → ``()``); ``tuple[int, ...]`` / ``tuple[float,
  ...]``: a 1-D int64 / float64 dataset;
- a dataclass: a group (or its fields beside the parent's with ``flatten``);
- ``Mapping[str, X]``: a group whose keys are the mapping's, sorted;
- ``X | None``: absent when None (→ None);
- ``tuple[D, ...]`` of a dataclass ``D`` with ``stack``: each field of ``D`` stacked over the items
  (optional arrays: NaN rows when None, read back as None; optional floats: NaN).

:func:`to_payload` and :func:`from_payload` are inverse on every stored field; :func:`encode` also returns
the ``units``/``description`` of every stored dataset by its path (``"runs/p_sati_d/t"``), which the writer
stores as that dataset's HDF5 attributes (:mod:`collocate.artifacts.schema`, covered by the digest).
"""

from __future__ import annotations

import dataclasses
import types
import typing
from typing import Any, Mapping, TypeVar

import numpy as np

from collocate.artifacts.reader import ArtifactError
from collocate.artifacts.schema import Artifact
from collocate.core.stored import DESCRIPTION, FLATTEN, LIKE, STACK, STORED, UNITS

T = TypeVar("T")
Attributes = dict[str, dict[str, str]]


def _hints(cls: type) -> Mapping[str, Any]:
    """The resolved type hints of a dataclass (its annotations are strings under PEP 563)."""
    return typing.get_type_hints(cls)


def _unwrap(hint: Any) -> tuple[Any, bool]:
    """``(X, True)`` for ``X | None``, else ``(hint, False)``."""
    if typing.get_origin(hint) in (typing.Union, types.UnionType):
        args = [a for a in typing.get_args(hint) if a is not type(None)]
        if len(args) == 1 and len(typing.get_args(hint)) == 2:
            return args[0], True
    return hint, False


def _tuple_item(hint: Any) -> Any | None:
    """The item type of ``tuple[X, ...]`` (or of a fixed tuple of one type), else None."""
    if typing.get_origin(hint) is not tuple:
        return None
    args = [a for a in typing.get_args(hint) if a is not Ellipsis]
    return args[0] if args and all(a == args[0] for a in args) else None


def _is_mapping(hint: Any) -> bool:
    origin = typing.get_origin(hint)
    return origin is not None and isinstance(origin, type) and issubclass(origin, Mapping)


def _stored_fields(cls: type) -> list[dataclasses.Field[Any]]:
    return [f for f in dataclasses.fields(cls) if f.metadata.get(STORED, True)]


def _describe(meta: Mapping[str, Any]) -> dict[str, str] | None:
    if DESCRIPTION not in meta and UNITS not in meta:
        return None
    return {UNITS: str(meta.get(UNITS, "")), DESCRIPTION: str(meta.get(DESCRIPTION, ""))}


def _encode_value(value: Any, hint: Any, path: str, attrs: Attributes, meta: Mapping[str, Any]) -> Any:
    """The stored form of one value (None: not written); ``meta`` is its field's metadata."""
    hint, _ = _unwrap(hint)
    if value is None:
        return None
    if dataclasses.is_dataclass(hint):
        return _encode_into({}, value, path + "/", attrs)
    if _is_mapping(hint):
        item = typing.get_args(hint)[1]
        described = None if dataclasses.is_dataclass(_unwrap(item)[0]) else _describe(meta)
        out = {}
        for k in sorted(value, key=str):
            out[str(k)] = _encode_value(value[k], item, f"{path}/{k}", attrs, meta)
            if described is not None and out[str(k)] is not None:  # entries of a plain mapping: its field's
                attrs[f"{path}/{k}"] = described
        return out
    item = _tuple_item(hint)
    if item is str:
        return np.array([str(v) for v in value], dtype=str) if len(value) else None
    if item in (int, bool):
        return np.asarray(value, dtype=np.int64).reshape(-1)
    if item is float:
        return np.asarray(value, dtype=float).reshape(-1)
    if hint in (bool, int, float, str):
        return hint(value)
    if hint is np.ndarray:
        return np.asarray(value)
    return value


def _stack_into(out: dict[str, Any], items: tuple[Any, ...], cls: type, prefix: str, attrs: Attributes) -> None:
    """Each stored field of the dataclasses ``items`` stacked along a leading axis, into ``out``."""
    if not items:
        return
    hints = _hints(cls)
    for f in _stored_fields(cls):
        hint, optional = _unwrap(hints[f.name])
        rows = [getattr(it, f.name) for it in items]
        if hint is str:
            column: Any = np.array([str(r) for r in rows], dtype=str)
        elif hint is np.ndarray:
            like = [np.asarray(getattr(it, f.metadata.get(LIKE, f.name))) for it in items]
            shape = next((np.shape(r) for r, lk in zip(rows, like) if r is not None), like[0].shape)
            column = np.stack([np.full(shape, np.nan) if r is None else np.asarray(r, dtype=float) for r in rows])
        else:
            column = np.array([np.nan if r is None else r for r in rows], dtype=float if optional else None)
        _put(out, f.name, column, prefix, f.metadata, attrs)


def _put(out: dict[str, Any], name: str, value: Any, prefix: str, meta: Mapping[str, Any], attrs: Attributes) -> None:
    if value is None:
        return
    if name in out:
        raise ValueError(f"payload key {prefix}{name} is declared twice")
    out[name] = value
    described = _describe(meta)
    if described is not None:
        attrs[prefix + name] = described


def _encode_into(out: dict[str, Any], obj: Any, prefix: str, attrs: Attributes) -> dict[str, Any]:
    hints = _hints(type(obj))
    for f in _stored_fields(type(obj)):
        value, hint = getattr(obj, f.name), hints[f.name]
        if f.metadata.get(FLATTEN):
            _encode_into(out, value, prefix, attrs)
        elif f.metadata.get(STACK):
            _stack_into(out, value, _tuple_item(hint), prefix, attrs)
        else:
            encoded = _encode_value(value, hint, prefix + f.name, attrs, f.metadata)
            _put(out, f.name, encoded, prefix, f.metadata, attrs)
    return out


def encode(obj: Any) -> tuple[dict[str, Any], Attributes]:
    """The payload of the dataclass ``obj`` and the ``units``/``description`` of each stored key by path."""
    attrs: Attributes = {}
    return _encode_into({}, obj, "", attrs), attrs


def to_payload(obj: Any) -> dict[str, Any]:
    """The nested mapping (arrays, scalars, text, mappings) that stores the dataclass ``obj``."""
    return encode(obj)[0]


def _decode_value(value: Any, hint: Any) -> Any:
    hint, _ = _unwrap(hint)
    if dataclasses.is_dataclass(hint):
        return from_payload(hint, value)
    if _is_mapping(hint):
        item = typing.get_args(hint)[1]
        return {str(k): _decode_value(v, item) for k, v in value.items()}
    item = _tuple_item(hint)
    if item is str:
        return tuple(str(v) for v in value)
    if item in (int, bool, float):
        return tuple(item(v) for v in np.atleast_1d(np.asarray(value)))
    if hint in (bool, int, float, str):
        return hint(value)
    if hint is np.ndarray:
        return np.asarray(value)
    return value


def _unstack(payload: Mapping[str, Any], cls: type) -> tuple[Any, ...]:
    """Inverse of :func:`_stack_into`: the dataclasses whose fields were stacked in ``payload``."""
    hints = _hints(cls)
    stored = _stored_fields(cls)
    present = [f for f in stored if f.name in payload]
    if not present:
        return ()
    rows = len(payload[present[0].name])
    items = []
    for i in range(rows):
        kwargs: dict[str, Any] = {}
        for f in present:
            hint, optional = _unwrap(hints[f.name])
            cell = payload[f.name][i]
            if hint is np.ndarray:
                cell = np.asarray(cell)
                kwargs[f.name] = None if optional and cell.size and np.all(np.isnan(cell)) else cell
            elif optional and hint is float and np.isnan(cell):
                kwargs[f.name] = None
            else:
                kwargs[f.name] = hint(cell)
        items.append(cls(**kwargs))
    return tuple(items)


def from_payload(cls: type[T], payload: Mapping[str, Any]) -> T:
    """The dataclass ``cls`` read back from its payload (inverse of :func:`to_payload`).

    Fields not stored take their defaults; an absent optional field is None, an absent ``tuple[str,
    ...]`` is empty.

    Raises
    ------
    ArtifactError
        A required key is missing (an artifact of another layout: rerun the stage that wrote it).
    """
    hints = _hints(cls)
    kwargs: dict[str, Any] = {}
    for f in _stored_fields(cls):
        if not f.init:
            continue
        hint = hints[f.name]
        if f.metadata.get(FLATTEN):
            kwargs[f.name] = from_payload(_unwrap(hint)[0], payload)
        elif f.metadata.get(STACK):
            kwargs[f.name] = _unstack(payload, _tuple_item(hint))
        elif f.name in payload:
            kwargs[f.name] = _decode_value(payload[f.name], hint)
        elif _unwrap(hint)[1]:
            kwargs[f.name] = None
        elif _tuple_item(hint) is str:
            kwargs[f.name] = ()
        elif f.default is dataclasses.MISSING and f.default_factory is dataclasses.MISSING:
            raise ArtifactError(f"payload has no {f.name!r} (of {cls.__name__}); rerun the stage that wrote it")
    return cls(**kwargs)




def payload_artifact(stage: str, system: str, config: str, payload: Any) -> Artifact:
    """The (unwritten) artifact of a stage whose payload is the dataclass ``payload``."""
    data, attributes = encode(payload)
    return Artifact(stage=stage, system=system, config=config, data=data, attributes=attributes)


__all__ = ["encode", "from_payload", "payload_artifact", "to_payload"]

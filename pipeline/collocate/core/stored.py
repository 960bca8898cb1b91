"""How a result dataclass declares its stored form, field by field (read by :mod:`collocate.artifacts.codec`).

A field of a payload dataclass is stored under its own name; its ``dataclasses.field`` metadata may add

- ``units`` and ``description``: written as the HDF5 attributes of that dataset (:func:`stored`);
- ``stored: False``: never written (machine-dependent values such as wall times; the field needs a default,
  which it takes when read back) (:data:`NOT_STORED`);
- ``flatten: True``: a nested dataclass whose fields sit beside its parent's (no group of its own);
- ``stack: True``: a tuple of dataclasses stored field by field, each stacked along a leading axis (a
  ``None`` row of an optional array becomes NaN, shaped like the field named by ``like``).

The metadata is plain data, so the layers below the artifacts declare their layout without importing it.
"""

from __future__ import annotations

from dataclasses import MISSING, field
from types import MappingProxyType
from typing import Any, Mapping

UNITS = "units"
DESCRIPTION = "description"
STORED = "stored"
FLATTEN = "flatten"
STACK = "stack"
LIKE = "like"


def stored(description: str, units: str = "", *, default: Any = MISSING, **extra: Any) -> Any:
    """A dataclass field with the ``description`` and ``units`` its dataset carries in an artifact.

    Parameters
    ----------
    description : str
        One line: what the value is, with its shape and the paper's equation where there is one.
    units : str
        SI units ("" for dimensionless values, text and flags; "units of y" where they follow the model).
    default : optional
        The field's default value.
    **extra
        Further metadata (``flatten``, ``stack``, ``like``).
    """
    meta = {DESCRIPTION: description, UNITS: units, **extra}
    if default is MISSING:
        return field(metadata=meta)
    return field(default=default, metadata=meta)


#: Metadata of a field that is never written (printed only: wall-clock times); it needs a default.
NOT_STORED: Mapping[str, Any] = MappingProxyType({STORED: False})

"""collocate: input decoupling of Lagrangian systems via coordinate transformation.

Implements Pustina, Della Santina, Boyer, De Luca, Renda, "Input Decoupling of Lagrangian Systems via
Coordinate Transformation: General Characterization and its Application to Soft Robotics",
IEEE Transactions on Robotics, 2024 (DOI 10.1109/TRO.2024.3370089).

``collocate.open_artifact`` is resolved on first use (PEP 562 ``__getattr__``): importing the package, as
every ``collocate`` command does, must not import the stages and with them sympy and scipy (start-up cost,
issue 12); ``from collocate import open_artifact`` works as before.
"""

from __future__ import annotations

import importlib
from typing import Any

from collocate.core.version import __version__

__all__ = ["__version__", "open_artifact"]

#: Public names defined in a submodule, loaded when first asked for.
_LAZY: dict[str, str] = {"open_artifact": "collocate.stages.views"}


def __getattr__(name: str) -> Any:
    if name in _LAZY:
        return getattr(importlib.import_module(_LAZY[name]), name)
    raise AttributeError(f"module 'collocate' has no attribute {name!r}")

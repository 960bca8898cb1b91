"""Third-party modules loaded when first used, not when the module naming them is imported (start-up, issue 12).

sympy costs ≈ 0.25 s to import and a soft (GVS) model never uses it: its rod, check, synthesis and
simulation are numeric. The modules that need sympy for closed-form models name it through
:func:`deferred`, whose proxy imports the real module on the first attribute access (``sp.Symbol``), so a
GVS run never imports it while a symbolic model behaves exactly as before. :data:`DEFERRED` lists the
modules deferred this way and why; the command line's own registry of deferred *collocate* modules is
``collocate.cli.main._MODULES``. A collocate module is never deferred here (cycles are not dodged).
"""

from __future__ import annotations

import importlib
from dataclasses import dataclass
from types import MappingProxyType
from typing import Any, Mapping

#: Module name -> why it is deferred (the only modules :func:`deferred` accepts).
DEFERRED: Mapping[str, str] = MappingProxyType({
    "sympy": "closed-form models only (≈ 0.25 s to import; a GVS rod never needs it)",
    "sympy.printing.str": "the whitelist printer's base class (collocate.core.expressions), with sympy",
    "sympy.combinatorics": "the permutation signs of det J_h (collocate.theory.verification), with sympy",
})


@dataclass(frozen=True)
class DeferredModule:
    """A stand-in for the module ``name``: attribute access imports it (once; then from ``sys.modules``).

    Attributes
    ----------
    name : str
        Dotted module name, one of :data:`DEFERRED`.
    """

    name: str

    def __getattr__(self, attr: str) -> Any:
        if attr.startswith("__") and attr.endswith("__"):  # copy/pickle/inspect probing: not the module's
            raise AttributeError(attr)
        return getattr(importlib.import_module(self.name), attr)

    def loaded(self) -> Any:
        """The module itself (imported now if it was not yet)."""
        return importlib.import_module(self.name)


def deferred(name: str) -> Any:
    """The deferred stand-in of module ``name`` (see the module docstring); KeyError if it is not in
    :data:`DEFERRED`."""
    if name not in DEFERRED:
        raise KeyError(f"{name!r} is not a deferred module (known: {', '.join(sorted(DEFERRED))})")
    return DeferredModule(name)


__all__ = ["DEFERRED", "DeferredModule", "deferred"]

"""collocate.core.deferred: a deferred module is imported on first attribute access, only registered ones."""

from __future__ import annotations

import copy
import subprocess
import sys

import pytest

from collocate.core.deferred import DEFERRED, DeferredModule, deferred


def _run(code: str) -> str:
    res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120, check=False)
    assert res.returncode == 0, res.stderr
    return res.stdout.strip()


def test_the_module_is_imported_on_first_attribute_access():
    out = _run(
        "import sys\n"
        "from collocate.core.deferred import deferred\n"
        "sp = deferred('sympy')\n"
        "print('sympy' in sys.modules)\n"
        "x = sp.Symbol('x')\n"
        "print('sympy' in sys.modules, type(x).__name__, sp.loaded() is sys.modules['sympy'])\n"
    )
    assert out.splitlines() == ["False", "True Symbol True"]


def test_only_registered_modules_are_deferred():
    with pytest.raises(KeyError, match="not a deferred module"):
        deferred("numpy")
    assert set(DEFERRED) >= {"sympy"} and all(why for why in DEFERRED.values())


def test_probing_a_stand_in_imports_nothing():
    """copy, pickle and inspect ask for dunder attributes: answered by the stand-in, never forwarded."""
    stand_in = deferred("sympy")
    assert copy.copy(stand_in) == stand_in and isinstance(stand_in, DeferredModule)
    with pytest.raises(AttributeError):
        stand_in.__wrapped__  # noqa: B018

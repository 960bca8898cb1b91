"""Hostile system files and settings: Unicode look-alikes, injection payloads (with a canary file),
YAML bombs, path names, control characters, malformed files and oversize settings.

Every case must end in a clear error (or a safe result), never in code running, a silently changed
model, a hang, a file outside the output root, a forged output line or a traceback.
"""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path
from typing import Any

import pytest

from collocate.system import ModelError
from collocate.systems import build_system

CANARY = "CANARY_collocate"


def _system(**changes: Any) -> dict[str, Any]:
    """A small valid YAML system (one coordinate, one input) with ``changes`` applied."""
    cfg: dict[str, Any] = {
        "name": "tiny",
        "coordinates": ["x1", "x2"],
        "parameters": {"k": 100.0},
        "kinetic_energy": "x1_dot**2/2 + x2_dot**2/2",
        "potential_energy": "k*x1**2/2 + x2**2/2",
        "actuation_matrix": [["1"], ["0"]],
        "domain": {"x1": [-1, 1], "x2": [-1, 1]},
    }
    cfg.update(changes)
    return cfg


# --- Unicode look-alikes (issue 7, item 2) -----------------------------------------------------------

@pytest.mark.parametrize(
    "changes, message",
    [
        # U written with a full-width k: Python's parser folds it onto k = 100, the declared 4.0 is lost.
        (dict(parameters={"k": 100.0, "ｋ": 4.0}, potential_energy="ｋ*x1**2/2"), "non-ASCII"),
        # only the full-width k declared, U uses it: still refused (the name would be folded in the text).
        (dict(parameters={"ｋ": 4.0}, potential_energy="k*x1**2/2"), "non-ASCII"),
        # a coordinate ｐｉ read back as the constant π.
        (dict(coordinates=["ｐｉ", "x2"], kinetic_energy="ｐｉ_dot**2/2 + x2_dot**2/2", potential_energy="ｐｉ**2",
              actuation_matrix=[["1"], ["0"]], domain={"ｐｉ": [-1, 1], "x2": [-1, 1]}), "non-ASCII"),
        # two coordinates that fold to the same name (crashed with a KeyError).
        (dict(coordinates=["x1", "ｘ1"], domain={"x1": [-1, 1], "ｘ1": [-1, 1]}), "non-ASCII"),
        # a look-alike only in an expression (a declared k, an expression with ｋ)
        (dict(potential_energy="ｋ*x1**2/2"), "non-ASCII character 'ｋ'"),
        # zero-width space glued to a name
        (dict(potential_energy="k*\u200bx1**2"), "non-ASCII"),
        # reserved names
        (dict(coordinates=["I", "x2"], domain={"I": [-1, 1], "x2": [-1, 1]}), "reserved"),
        (dict(coordinates=["pi", "x2"], domain={"pi": [-1, 1], "x2": [-1, 1]}), "reserved"),
        (dict(parameters={"E": 1.0}), "reserved"),
        (dict(parameters={"lambda": 1.0}), "reserved"),
        (dict(parameters={"numpy": 1.0}), "reserved"),
        (dict(parameters={"oo": 1.0}), "reserved"),
    ],
    ids=["k-fullwidth-collision", "k-fullwidth-only", "pi-coordinate", "x1-fold-collision", "k-in-text",
         "zero-width", "I", "pi", "E", "lambda", "numpy", "oo"],
)
def test_lookalike_and_reserved_names_are_refused(changes: dict[str, Any], message: str) -> None:
    with pytest.raises(ModelError, match=message):
        build_system(_system(**changes))


def test_ascii_system_still_builds() -> None:
    system = build_system(_system())
    assert (system.n, system.m) == (2, 1)

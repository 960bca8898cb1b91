"""Shipped analytic systems with their synthesis, cached: shared by the certificate and control-law tests
(moved here from test_gains.py so that tests do not import each other)."""

from __future__ import annotations

from functools import lru_cache
from importlib.resources import files
from pathlib import Path
from typing import Any

from omegaconf import OmegaConf

from collocate.core.system import System
from collocate.models.registry import build_system
from collocate.theory.coordinates import synthesize
from collocate.theory.integrability import check_system

SYSTEM_DIR = Path(str(files("collocate.conf"))) / "system"


@lru_cache(maxsize=None)
def _load(name: str, overrides: tuple[tuple[str, float], ...] = ()) -> tuple[System, Any]:
    cfg = OmegaConf.load(SYSTEM_DIR / f"{name}.yaml")
    for key, value in overrides:
        cfg.parameters[key] = value
    system = build_system(cfg)
    return system, synthesize(system, check_system(system))


def load(name: str, **overrides: float) -> tuple[System, Any]:
    """(System, Synthesis) of a shipped analytic system, parameters overridden."""
    return _load(name, tuple(sorted(overrides.items())))


def par(system: System) -> dict[str, float]:
    return {str(k): float(v) for k, v in system.symbolic.parameters.items()}

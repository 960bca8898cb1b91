"""Shared builders for the GVS tests: small rods described by the same configs the factory reads."""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest

from collocate.soft.factory import build_rod
from collocate.models.registry import build_system
from shipped_systems import CONF, load
from shipped_systems import group_config as load_conf


def rod_cfg(
    orders: dict[str, int],
    gravity=(0.0, 0.0, 0.0),
    actuators=(),
    length: float = 0.4,
    radius: float | list = 0.01,
    gauss: int = 6,
    segments: int = 1,
    viscosity: float = 0.0,
    young: float = 1.0e6,
) -> dict[str, Any]:
    seg = {"length": length / segments, "radius": radius, "gauss_points": gauss}
    return {
        "factory": "gvs",
        "name": "test_rod",
        "material": {"density": 1000.0, "young": young, "poisson": 0.5, "viscosity": viscosity},
        "segments": [dict(seg) for _ in range(segments)],
        "gravity": list(gravity),
        "strain": [{"kind": "legendre", "orders": orders}],
        "actuators": list(actuators),
    }


def tendon(distance: float, angle: float, span=None, kind: str = "tendon", **extra) -> dict[str, Any]:
    spec = {"type": kind, "routing": {"kind": "straight", "distance": distance, "angle_deg": angle}, **extra}
    if span is not None:
        spec["span"] = list(span)
    return spec


@pytest.fixture(scope="session")
def soft_arm():
    return load("soft_arm")


@pytest.fixture(scope="session")
def pcc_soft():
    return load("pcc_soft")


def random_q(system, rng: np.random.Generator, frac: float = 0.5) -> np.ndarray:
    lo, hi = system.domain[:, 0], system.domain[:, 1]
    mid, half = (lo + hi) / 2, (hi - lo) / 2
    return mid + frac * half * rng.uniform(-1, 1, size=system.n)


__all__ = ["CONF", "load_conf", "rod_cfg", "tendon", "random_q", "build_rod", "build_system"]

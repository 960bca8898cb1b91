"""The shipped systems of conf/system/, as the tests build them: the one loader of the suite.

``load`` builds a `System` from its file (top-level keys and parameters overridden), ``synthesized`` adds its
check and synthesis (cached: several test modules certify and simulate the same few systems).
"""

from __future__ import annotations

from functools import lru_cache
from importlib.resources import files
from pathlib import Path
from typing import Any, Mapping

from omegaconf import OmegaConf

from collocate.core.system import System
from collocate.models.registry import build_system
from collocate.theory.coordinates import synthesize
from collocate.theory.integrability import check_system

#: The installed conf/ tree (the package's, wherever it lies) and its system group.
CONF = Path(str(files("collocate.conf")))
SYSTEM_DIR = CONF / "system"


def group_config(group: str, name: str) -> dict[str, Any]:
    """The plain content of ``conf/<group>/<name>.yaml``, read by omegaconf as hydra reads it (so
    ``1e-3`` is a number, as in a composed config)."""
    cfg = OmegaConf.to_container(OmegaConf.load(CONF / group / f"{name}.yaml"), resolve=True)
    assert isinstance(cfg, dict)
    return cfg


def system_config(name: str) -> dict[str, Any]:
    """:func:`group_config` of ``conf/system/<name>.yaml``."""
    return group_config("system", name)


def load(name: str, parameters: Mapping[str, float] | None = None, **keys: Any) -> System:
    """The shipped system ``name`` with top-level ``keys`` replaced (e.g. ``bodies=4``) and ``parameters``
    merged into its ``parameters`` mapping."""
    cfg = {**system_config(name), **keys}
    if parameters:
        cfg["parameters"] = {**cfg.get("parameters", {}), **parameters}
    return build_system(cfg)


@lru_cache(maxsize=None)
def _synthesized(name: str, parameters: tuple[tuple[str, float], ...], keys: tuple[tuple[str, Any], ...]) -> tuple[System, Any]:
    system = load(name, dict(parameters), **dict(keys))
    return system, synthesize(system, check_system(system))


def synthesized(name: str, parameters: Mapping[str, float] | None = None, **keys: Any) -> tuple[System, Any]:
    """(System, Synthesis) of :func:`load`'s system with the default check and synthesis (cached)."""
    return _synthesized(name, tuple(sorted((parameters or {}).items())), tuple(sorted(keys.items())))


def par(system: System) -> dict[str, float]:
    """The numeric parameters of a symbolic system, by name."""
    return {str(k): float(v) for k, v in system.symbolic.parameters.items()}

"""Registry of system factories: small callables ``factory(system_cfg, actuation_cfg) -> System``.

A system config (a file of the hydra group ``system/``) names its factory with ``factory: <name>``;
without one it is a YAML-described analytic system (factory ``yaml``). Factories are registered with
:func:`register` when their module is imported; :func:`build_system` imports the shipped ones.
"""

from __future__ import annotations

import importlib
from typing import Any, Callable, Mapping

from collocate.core.config_files import folder_name_problem
from collocate.core.registry import Registry
from collocate.core.system import ModelError, System

Factory = Callable[[Mapping[str, Any], Mapping[str, Any] | None], System]

# Modules whose import registers the shipped factories.
_SHIPPED = ("collocate.models.yaml_system", "collocate.models.builtin", "collocate.soft.factory")
_FACTORIES: Registry[Factory] = Registry("system factory")
NOT_MODEL_KEYS = frozenset({"experiment"})
#: Decorator registering a factory under a name (called at import of the defining module).
register = _FACTORIES.register


def factories() -> Mapping[str, Factory]:
    """Read-only view of the registered factories, shipped ones imported."""
    for module in _SHIPPED:
        try:
            importlib.import_module(module)
        except ModuleNotFoundError as exc:  # a shipped module not written yet must not hide the others
            if exc.name != module:
                raise
    return _FACTORIES.view()


def build_system(system_cfg: Mapping[str, Any], actuation_cfg: Mapping[str, Any] | None = None) -> System:
    """Build the `System` described by a resolved ``system`` config (and optional ``actuation``).

    Parameters
    ----------
    system_cfg : mapping
        The resolved ``system`` group; ``factory`` selects the registry entry (default ``yaml``).
    actuation_cfg : mapping or None
        The resolved ``actuation`` group, for models whose actuators are routed separately.

    Raises
    ------
    ModelError
        Unknown factory or an inconsistent description.
    """
    name = str(system_cfg.get("factory", "yaml"))
    # ``experiment`` (default targets and run settings of this system) is for the later stages,
    # not part of the model.
    from omegaconf import DictConfig, OmegaConf

    if isinstance(system_cfg, DictConfig):
        system_cfg = OmegaConf.to_container(system_cfg, resolve=True)  # type: ignore[assignment]
    system_cfg = {k: v for k, v in system_cfg.items() if k not in NOT_MODEL_KEYS}
    problem = folder_name_problem(system_cfg.get("name"))
    if problem:
        where = system_cfg.get("source") or "system"
        raise ModelError(f"{where}: 'name' {problem}")
    registry = factories()
    if name not in registry:
        known = ", ".join(sorted(registry))
        raise ModelError(f"system {system_cfg.get('name', '?')!r}: unknown factory {name!r} (known: {known})")
    return registry[name](system_cfg, actuation_cfg)

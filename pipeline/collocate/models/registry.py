"""Registry of system factories: small callables ``factory(system_cfg, actuation_cfg) -> System``.

A system config (a file of the hydra group ``system/``) names its factory with ``factory: <name>``;
without one it is a YAML-described analytic system (factory ``yaml``). Factories are registered with
:func:`register` when their module is imported; :func:`build_system` imports the shipped ones.

Beside each factory, its config format may register ``outline(system_cfg, actuation_cfg) ->``
:class:`SystemOutline` (:func:`register_outline`): n, m and the description of the system read from the
config alone, without building it (no sympy derivation, no rod discretization, no compiled kernel), for
listings such as ``collocate systems`` (issue 12: well under a second). :func:`system_outline` builds the
system only for a factory without one.
"""

from __future__ import annotations

import importlib
from typing import Any, Callable, Mapping, NamedTuple

from collocate.core.config_files import folder_name_problem
from collocate.core.registry import Registry
from collocate.core.system import ModelError, System

Factory = Callable[[Mapping[str, Any], Mapping[str, Any] | None], System]


class SystemOutline(NamedTuple):
    """What a listing shows of a system: n coordinates, m inputs, its one-line description."""

    n: int
    m: int
    description: str


Outline = Callable[[Mapping[str, Any], Mapping[str, Any] | None], SystemOutline]

# Modules whose import registers the shipped factories.
_SHIPPED = ("collocate.models.yaml_system", "collocate.models.builtin", "collocate.soft.factory")
# Modules whose import registers the shipped factories' outlines: light ones (the GVS layout, not the
# rod, its kernel or scipy), so that sizing every system costs the config parsers only.
_SHIPPED_OUTLINES = ("collocate.models.yaml_system", "collocate.models.builtin", "collocate.soft.layout")
_FACTORIES: Registry[Factory] = Registry("system factory")
_OUTLINES: Registry[Outline] = Registry("system outline")
NOT_MODEL_KEYS = frozenset({"experiment"})
#: Decorator registering a factory under a name (called at import of the defining module).
register = _FACTORIES.register
#: Decorator registering the ``outline`` of a factory's configs under the factory's name.
register_outline = _OUTLINES.register


def _import_all(modules: tuple[str, ...]) -> None:
    for module in modules:
        try:
            importlib.import_module(module)
        except ModuleNotFoundError as exc:  # a shipped module not written yet must not hide the others
            if exc.name != module:
                raise


def factories() -> Mapping[str, Factory]:
    """Read-only view of the registered factories, shipped ones imported."""
    _import_all(_SHIPPED)
    return _FACTORIES.view()


def _model_config(system_cfg: Mapping[str, Any]) -> dict[str, Any]:
    """The plain ``system`` config without the keys that are not the model's, its ``name`` checked."""
    from omegaconf import DictConfig, OmegaConf

    if isinstance(system_cfg, DictConfig):
        system_cfg = OmegaConf.to_container(system_cfg, resolve=True)  # type: ignore[assignment]
    cfg = {k: v for k, v in system_cfg.items() if k not in NOT_MODEL_KEYS}
    problem = folder_name_problem(cfg.get("name"))
    if problem:
        where = cfg.get("source") or "system"
        raise ModelError(f"{where}: 'name' {problem}")
    return cfg


def system_outline(system_cfg: Mapping[str, Any], actuation_cfg: Mapping[str, Any] | None = None) -> SystemOutline:
    """n, m and description of the system a resolved ``system`` config (and optional ``actuation``)
    describes: from its factory's registered ``outline`` (the config read, nothing built), else from the
    built system.

    Raises
    ------
    ModelError
        As :func:`build_system` for a bad name or unknown factory; a config whose size cannot be read.
    """
    cfg = _model_config(system_cfg)
    _import_all(_SHIPPED_OUTLINES)
    name = str(cfg.get("factory", "yaml"))
    if name in _OUTLINES:
        return _OUTLINES[name](cfg, actuation_cfg)
    system = build_system(cfg, actuation_cfg)
    return SystemOutline(system.n, system.m, system.description)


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
    system_cfg = _model_config(system_cfg)
    registry = factories()
    if name not in registry:
        known = ", ".join(sorted(registry))
        raise ModelError(f"system {system_cfg.get('name', '?')!r}: unknown factory {name!r} (known: {known})")
    return registry[name](system_cfg, actuation_cfg)

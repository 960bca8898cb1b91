"""Typed access to a stage's settings in the resolved config, with errors that name the key."""

from __future__ import annotations

from typing import Any, Callable, Mapping, TypeVar

import numpy as np

from collocate.core.expressions import parse_number

T = TypeVar("T")


class ConfigError(ValueError):
    """A setting has the wrong type or value; the message names ``section.key`` and what is expected."""


def setting(
    config: Mapping[str, Any], path: str, kind: Callable[[Any], T], default: T, maximum: float | None = None
) -> T:
    """``config[section][key]`` converted with ``kind`` (int, float, str...), or ``default`` when absent.

    Parameters
    ----------
    config : mapping
        The resolved config.
    path : str
        Dotted key, e.g. ``"check.samples"``.
    kind : callable
        Conversion applied to the value; a failure becomes a :class:`ConfigError`.
    default
        Returned when the key (or its section) is absent or null.
    maximum : float or None
        Largest allowed value (a bound on sample counts and the like, so that an oversize setting is a
        clear error instead of a MemoryError or an endless run).
    """
    node: Any = config
    for part in path.split("."):
        if not isinstance(node, Mapping) or node.get(part) is None:
            return default
        node = node[part]
    if kind is int and isinstance(node, float) and not node.is_integer():
        raise ConfigError(f"{path}: expected an integer, got {node!r}")
    if kind is int and isinstance(node, bool):
        raise ConfigError(f"{path}: expected an integer, got {node!r}")
    try:
        value = kind(node)
    except (TypeError, ValueError, OverflowError):
        name = getattr(kind, "__name__", str(kind))
        raise ConfigError(f"{path}: expected {name}, got {node!r} (fix it in conf/config.yaml or the override)") from None
    if maximum is not None and value > maximum:  # type: ignore[operator]
        raise ConfigError(f"{path}: {node!r} is larger than the limit {maximum:g} (choose a smaller value)")
    return value


def choice(config: Mapping[str, Any], path: str, options: tuple[str, ...], default: str) -> str:
    """A string setting restricted to ``options``."""
    value = setting(config, path, str, default)
    if value not in options:
        raise ConfigError(f"{path}: {value!r} is not one of {', '.join(options)}")
    return value


def to_plain(cfg: Any) -> Any:
    """Plain Python containers of a (possibly omegaconf) config, interpolations resolved."""
    try:
        from omegaconf import DictConfig, ListConfig, OmegaConf
    except ModuleNotFoundError:  # omegaconf is a dependency; keep plain dicts usable without it
        return cfg
    if isinstance(cfg, (DictConfig, ListConfig)):
        return OmegaConf.to_container(cfg, resolve=True)
    return cfg


def config_vector(value: Any, size: int, where: str) -> np.ndarray:
    """A list of ``size`` numbers (or numeric strings like "pi/4", whitelist parser) from a config; a
    scalar is accepted when size is 1."""
    value = to_plain(value)
    if isinstance(value, (int, float, str)) and size == 1:
        value = [value]
    if not isinstance(value, (list, tuple)) or len(value) != size:
        raise ConfigError(f"{where}: expected a list of {size} numbers, got {value!r}")
    return np.array([float(v) if not isinstance(v, str) else parse_number(v, where) for v in value], dtype=float)


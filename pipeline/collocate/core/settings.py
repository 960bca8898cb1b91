"""Typed access to a stage's settings in the resolved config, with errors that name the key."""

from __future__ import annotations

import difflib
from dataclasses import dataclass
from typing import Any, Callable, Iterable, Mapping, TypeVar

import numpy as np

# ConfigError lives with the config files (which need nothing else of this module, nor sympy); it is
# the settings' error as well, and is imported from here as before.
from collocate.core.config_files import ConfigError  # noqa: F401 (re-exported)
from collocate.core.expressions import parse_number

T = TypeVar("T")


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


@dataclass(frozen=True)
class Key:
    """One key a config section may hold, described as the stage that reads it converts it.

    Attributes
    ----------
    kind : callable or None
        The conversion the stage applies with :func:`setting` (int, float, bool, dict...); None when the
        stage parses the value itself (vectors of n numbers, expressions), so only the name is checked.
    options : tuple of str
        The allowed strings of a :func:`choice` (empty: not a choice).
    keys : mapping or None
        The keys of a nested section (``simulation.solver``).
    """

    kind: Callable[[Any], Any] | None = None
    options: tuple[str, ...] = ()
    keys: Mapping[str, "Key"] | None = None


def unknown_key(path: str, key: str, allowed: Iterable[str]) -> str:
    """One line refusing ``path.key``: the allowed keys of ``path``, and the nearest one when it is a typo."""
    names = sorted(map(str, allowed))
    near = difflib.get_close_matches(str(key), names, n=1)
    hint = f" (did you mean {near[0]!r}?)" if near else ""
    return f"{path}.{key}: unknown key{hint}; {path} takes {', '.join(names)}"


def key_problem(path: str, spec: Mapping[str, Key]) -> str | None:
    """Why the dotted ``path`` (``section.key[.key...]``) names no key of the section ``spec`` describes, or
    None when it does (or reaches into a value the stage parses itself, e.g. ``plot.units.theta``)."""
    where, _, rest = path.partition(".")
    current: Mapping[str, Key] | None = spec
    for part in rest.split(".") if rest else ():
        if current is None:
            return None
        if part not in current:
            return unknown_key(where, part, current)
        current, where = current[part].keys, f"{where}.{part}"
    return None


def check_keys(config: Mapping[str, Any], path: str, spec: Mapping[str, Key]) -> None:
    """Refuse a section of ``config`` (dotted ``path``) with a key ``spec`` does not describe, or with a value
    of the wrong kind, with the message the stage reading it would give (a typo fails before any model is
    built, not after minutes of work, and a key nobody reads is never silently ignored).

    Raises
    ------
    ConfigError
        One line: ``section.key: unknown key; section takes a, b, c`` or the conversion's message.
    """
    node: Any = config
    for part in path.split("."):
        if not isinstance(node, Mapping) or node.get(part) is None:
            return
        node = node[part]
    if not isinstance(node, Mapping):
        raise ConfigError(f"{path}: expected a mapping of {', '.join(sorted(spec))}, got {node!r}")
    for key in node:
        if key not in spec:
            raise ConfigError(unknown_key(path, key, spec))
    for key, described in spec.items():
        full = f"{path}.{key}"
        if described.keys is not None:
            check_keys(config, full, described.keys)
        elif described.options:
            choice(config, full, described.options, described.options[0])
        elif described.kind is not None:
            setting(config, full, described.kind, None)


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


def config_numbers(value: Any, where: str) -> float | tuple[float, ...]:
    """A number or a list of numbers from a config (numeric strings such as ``"pi/4"`` through the whitelist
    parser), kept as Python floats: typed settings parsed before the model is known; their length is
    checked against it later (:func:`sized`)."""
    value = to_plain(value)

    def one(v: Any, at: str) -> float:
        if isinstance(v, str):
            return parse_number(v, at)
        if isinstance(v, (int, float)) and not isinstance(v, bool):
            return float(v)
        raise ConfigError(f"{where}: expected a number or a list of numbers, got {value!r}")

    if isinstance(value, (list, tuple)):
        return tuple(one(v, f"{where}[{i}]") for i, v in enumerate(value))
    return one(value, where)


def sized(value: float | tuple[float, ...], size: int, where: str, broadcast: bool = True) -> np.ndarray:
    """``value`` of :func:`config_numbers` as ``size`` numbers: a list of exactly ``size``, or a scalar
    (repeated when ``broadcast``, else accepted only when ``size`` is 1)."""
    if isinstance(value, tuple):
        if len(value) != size:
            raise ConfigError(f"{where}: expected a list of {size} numbers, got {list(value)!r}")
        return np.array(value, dtype=float)
    if not broadcast and size != 1:
        raise ConfigError(f"{where}: expected a list of {size} numbers, got {value!r}")
    return np.full(size, float(value))


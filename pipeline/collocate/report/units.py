"""Units of the plotted and tabulated quantities, per coordinate: θ_a (m of them), q (n) and u (m).

A system's ``experiment.units`` (and ``plot.units``, which overrides it group by group) maps each group
``theta``, ``q``, ``u`` to

- one string, the unit of every coordinate of the group (``q: rad``);
- a list of one string per coordinate (``q: [m, rad]``, ``u: [N, N m]``);
- for ``q`` also a mapping coordinate name → unit (``q: {x: m, theta: rad}``; coordinates left out keep
  the group's default).

A group that is not given takes :data:`DEFAULT_UNITS`. The result is per coordinate, so a figure can
label an axis with its one unit, or each line with its own when the units are mixed (a cart-pole's
q = (x, θ) in m and rad).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Mapping, Sequence

from collocate.core.config_files import ConfigError

#: Units of a group that neither the experiment nor ``plot.units`` gives (tendon lengths and tensions).
DEFAULT_UNITS: Mapping[str, str] = {"theta": "m", "q": "model units", "u": "N"}
GROUPS: tuple[str, ...] = ("theta", "q", "u")


@dataclass(frozen=True)
class Units:
    """One unit string per coordinate of each group.

    Attributes
    ----------
    theta : tuple of str, length m
        Units of the actuation coordinates θ_a (and of θ̃_a).
    q : tuple of str, length n
        Units of the generalized coordinates.
    u : tuple of str, length m
        Units of the inputs.
    """

    theta: tuple[str, ...]
    q: tuple[str, ...]
    u: tuple[str, ...]


def _group(value: Any, names: Sequence[str], default: str, where: str, by_name: bool) -> tuple[str, ...]:
    """The units of one group (see the module docstring); ``names`` are the group's coordinates."""
    k = len(names)
    if value is None:
        return (default,) * k
    if isinstance(value, str):
        return (value,) * k
    if isinstance(value, Mapping):
        if not by_name:
            raise ConfigError(f"{where}: a mapping by coordinate name is only for q; give one unit or a list of {k}")
        unknown = sorted(str(key) for key in value if str(key) not in names)
        if unknown:
            raise ConfigError(f"{where}: unknown coordinate(s) {unknown}; the coordinates are {', '.join(names)}")
        return tuple(str(value.get(name, default)) for name in names)
    if isinstance(value, (list, tuple)):
        if len(value) != k or not all(isinstance(v, str) for v in value):
            raise ConfigError(f"{where}: expected {k} unit strings (one per coordinate), got {list(value)!r}")
        return tuple(value)
    raise ConfigError(f"{where}: expected a unit string, a list of {k} or a mapping, got {value!r}")


def resolve_units(spec: Mapping[str, Any], coordinates: Sequence[str], m: int, where: str = "units") -> Units:
    """Per-coordinate :class:`Units` from a ``units`` mapping (groups ``theta``, ``q``, ``u``).

    Parameters
    ----------
    spec : mapping
        The groups given (the experiment's merged with ``plot.units``); missing ones take
        :data:`DEFAULT_UNITS`.
    coordinates : sequence of str, length n
        The system's coordinate names (for ``q`` by name).
    m : int
        Number of inputs (= of actuation coordinates).

    Raises
    ------
    ConfigError
        An unknown group, a list of the wrong length, a non-string unit or an unknown coordinate.
    """
    unknown = sorted(str(g) for g in spec if g not in GROUPS)
    if unknown:
        raise ConfigError(f"{where}: unknown group(s) {unknown}; units takes {', '.join(GROUPS)}")
    theta_names = [f"theta_a{j + 1}" for j in range(m)]
    u_names = [f"u{j + 1}" for j in range(m)]
    return Units(
        theta=_group(spec.get("theta"), theta_names, DEFAULT_UNITS["theta"], f"{where}.theta", False),
        q=_group(spec.get("q"), list(coordinates), DEFAULT_UNITS["q"], f"{where}.q", True),
        u=_group(spec.get("u"), u_names, DEFAULT_UNITS["u"], f"{where}.u", False),
    )


_WHERE = "experiment.units / plot.units"


def _config_spec(config: Mapping[str, Any]) -> dict[str, Any]:
    """``system.experiment.units`` overridden group by group by ``plot.units``."""
    experiment = (config.get("system") or {}).get("experiment") or {}
    return {**(experiment.get("units") or {}), **((config.get("plot") or {}).get("units") or {})}


def config_units(config: Mapping[str, Any], coordinates: Sequence[str], m: int) -> Units:
    """The :class:`Units` of a resolved config (``system.experiment.units``, then ``plot.units``)."""
    return resolve_units(_config_spec(config), coordinates, m, _WHERE)


def config_input_units(config: Mapping[str, Any], m: int) -> tuple[tuple[str, ...], tuple[str, ...]]:
    """(θ_a units, u units) of a resolved config, for the tables, which know m but not the coordinates."""
    spec = _config_spec(config)
    return (_group(spec.get("theta"), [f"theta_a{j + 1}" for j in range(m)], DEFAULT_UNITS["theta"],
                   f"{_WHERE}.theta", False),
            _group(spec.get("u"), [f"u{j + 1}" for j in range(m)], DEFAULT_UNITS["u"], f"{_WHERE}.u", False))


def common_unit(units: Sequence[str]) -> str | None:
    """The one unit of a group, or None when its coordinates have mixed units."""
    distinct = set(units)
    return next(iter(distinct)) if len(distinct) == 1 else None


def unit_text(units: Sequence[str]) -> str:
    """``m`` for a group in one unit, ``m, rad`` (in coordinate order, repeats dropped) when mixed."""
    one = common_unit(units)
    return one if one is not None else ", ".join(dict.fromkeys(units))


__all__ = ["DEFAULT_UNITS", "GROUPS", "Units", "common_unit", "config_input_units", "config_units", "resolve_units",
           "unit_text"]

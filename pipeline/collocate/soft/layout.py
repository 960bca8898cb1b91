"""The layout of a GVS rod from its ``system`` config (+ optional ``actuation`` config): segments, strain
map and input actuators — everything of ``factory: gvs`` that is read from the config, before the rod is
discretized (:func:`collocate.soft.factory.build_rod`: quadrature, base pose, the compiled kernel).

It is what sizes the system: n = the strain map's columns, m = the input actuators
(:func:`gvs_outline`, registered for ``collocate systems``), at the cost of the config parsers only
(no numba, no scipy). Config keys: see :mod:`collocate.soft.factory`.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Mapping

from collocate.soft.bases import BasisContext, LinearBasis, StrainMap, build_blocks
from collocate.soft.geometry import Segment
from collocate.soft.pcc import PCCMap
from collocate.soft.routing import Actuator, build_actuator
from collocate.core.system import ModelError
from collocate.models.registry import SystemOutline, register_outline

_MATERIAL = ("density", "young", "poisson", "viscosity")


def plain_config(cfg: Any) -> Any:
    """Resolved plain containers from OmegaConf nodes (or the input unchanged)."""
    try:
        from omegaconf import DictConfig, ListConfig, OmegaConf
    except ImportError:  # pragma: no cover - omegaconf is a dependency
        return cfg
    if isinstance(cfg, (DictConfig, ListConfig)):
        return OmegaConf.to_container(cfg, resolve=True)
    return cfg


def build_segments(cfg: Mapping[str, Any]) -> tuple[Segment, ...]:
    """Segments in series from ``material`` defaults and the ``segments`` list."""
    mat = dict(cfg.get("material", {}))
    segs, x0 = [], 0.0
    for i, s in enumerate(cfg.get("segments", [])):
        spec = {**mat, **s}
        missing = [k for k in ("length", "radius", *_MATERIAL) if k not in spec]
        if missing:
            raise ModelError(f"segment {i}: missing {', '.join(missing)}")
        r = spec["radius"]
        r0, r1 = (float(r[0]), float(r[1])) if isinstance(r, (list, tuple)) else (float(r), float(r))
        segs.append(
            Segment(
                x0,
                float(spec["length"]),
                r0,
                r1,
                float(spec["density"]),
                float(spec["young"]),
                float(spec["poisson"]),
                float(spec["viscosity"]),
                int(spec.get("gauss_points", 8)),
            )
        )
        x0 += float(spec["length"])
    if not segs:
        raise ModelError("a gvs system needs at least one segment")
    return tuple(segs)


@dataclass(frozen=True)
class RodLayout:
    """What a GVS config says of its rod before discretization.

    Attributes
    ----------
    segments : tuple of Segment
        In series from the base; the rod's length L is the last one's end (m).
    strain : StrainMap
        ξ = φ(X, q) (eq. (18)): a linear basis of blocks (n its columns) or the PCC map.
    inputs : tuple of Actuator
        The input actuators (the ``actuation`` config's when given, else the system's own): m of them.
    """

    segments: tuple[Segment, ...]
    strain: StrainMap
    inputs: tuple[Actuator, ...]


def rod_layout(system_cfg: Mapping[str, Any], actuation_cfg: Mapping[str, Any] | None = None) -> RodLayout:
    """Segments, strain map and input actuators of the configs (see :mod:`collocate.soft.factory`).

    ``actuation_cfg`` replaces the input actuators only: the strain basis is built from the system's own
    ``basis_actuators`` (default its ``actuators``), so the rod is unchanged."""
    cfg = plain_config(system_cfg)
    act_cfg = plain_config(actuation_cfg) or {}
    segments = build_segments(cfg)
    L = segments[-1].end
    own = [build_actuator(a, L, i) for i, a in enumerate(cfg.get("actuators", []) or [])]
    basis_specs = cfg.get("basis_actuators")
    basis_acts = own if basis_specs is None else [build_actuator(a, L, i) for i, a in enumerate(basis_specs)]
    inputs = own
    if act_cfg.get("actuators") is not None:
        inputs = [build_actuator(a, L, i) for i, a in enumerate(act_cfg["actuators"])]
    strain = cfg.get("strain")
    smap: StrainMap
    if isinstance(strain, Mapping) and strain.get("map") == "pcc":
        smap = PCCMap(segments)
    elif isinstance(strain, list) and strain:
        smap = LinearBasis(build_blocks(strain, BasisContext(segments, L, tuple(basis_acts))))
    else:
        raise ModelError("strain must be a list of basis blocks or {map: pcc}")
    return RodLayout(segments, smap, tuple(inputs))


def gvs_description(system_cfg: Mapping[str, Any], actuation_cfg: Mapping[str, Any] | None) -> str:
    """The config's ``description`` (a default for a rod without one), naming the ``actuation`` config if any."""
    desc = str(plain_config(system_cfg).get("description", "GVS Cosserat rod with thread-like actuators"))
    act_name = (plain_config(actuation_cfg) or {}).get("name")
    return desc + (f" (actuation: {act_name})" if act_name else "")


@register_outline("gvs")
def gvs_outline(system_cfg: Mapping[str, Any], actuation_cfg: Mapping[str, Any] | None = None) -> SystemOutline:
    """n, m and description of a GVS rod: the columns of its strain map and its input actuators (nothing
    discretized)."""
    layout = rod_layout(system_cfg, actuation_cfg)
    return SystemOutline(int(layout.strain.n), len(layout.inputs), gvs_description(system_cfg, actuation_cfg))

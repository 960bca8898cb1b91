"""The pipeline's stages, in order. Each is one module with a pure ``run(config, inputs) -> Artifact``.

``config`` is the resolved configuration (a plain nested dict), ``inputs`` maps the names of the
upstream stages to their artifacts; ``run`` writes nothing (the runner does) and is deterministic.
Each module also declares ``NEEDS`` (upstream stages), ``SECTIONS`` (config sections its result depends
on, beyond those of its inputs) and, optionally, ``needs(config) -> tuple[str, ...]`` (the part of ``NEEDS``
this config reads, e.g. no ``gains`` for an open loop on its own inputs: a stage nothing needs is not run,
:func:`required_stages`), ``inapplicable(config, inputs) -> str | None`` (why the
stage does not apply to this system, e.g. no dynamics, judged from its own ``NEEDS`` only: the runner
passes it nothing else) and ``exports(artifact) -> {file name: bytes}`` (files
written beside the artifact, e.g. ``metrics.json``; a pure function of the artifact, so the runner can
rewrite an export that differs from it). A module with ``CACHED_PARTS = True`` (simulate) takes
``run(config, inputs, parts=...)``: a :class:`~collocate.artifacts.cache.PartCache` through which it
caches parts of its result one by one (its runs); the runner passes it whenever the artifact cache is on.
"""

from __future__ import annotations

import importlib
from types import ModuleType
from typing import Any, Mapping

from collocate.artifacts.schema import STAGES

#: The stages in order (the list is owned by the artifact schema, which names each artifact's stage).
ORDER: tuple[str, ...] = STAGES


def stage_module(name: str) -> ModuleType:
    """The module implementing stage ``name``."""
    if name not in ORDER:
        raise KeyError(f"unknown stage {name!r} (stages: {', '.join(ORDER)})")
    return importlib.import_module(f"collocate.stages.{name}")


def stage_needs(name: str, config: Mapping[str, Any]) -> tuple[str, ...]:
    """The upstream stages stage ``name`` reads under ``config``: its module's ``needs(config)`` when it has
    one, else its ``NEEDS``."""
    module = stage_module(name)
    return tuple(module.needs(config)) if hasattr(module, "needs") else tuple(module.NEEDS)


def required_stages(config: Mapping[str, Any], target: str) -> tuple[str, ...]:
    """``target`` and every stage it needs under ``config``, directly or through another, in pipeline order
    (e.g. model → check → synthesize → simulate → plot for an open loop on its own inputs: no gains)."""
    wanted, todo = {target}, [target]
    while todo:
        for name in stage_needs(todo.pop(), config):
            if name not in wanted:
                wanted.add(name)
                todo.append(name)
    return tuple(name for name in ORDER if name in wanted)

"""The pipeline's stages, in order. Each is one module with a pure ``run(config, inputs) -> Artifact``.

``config`` is the resolved configuration (a plain nested dict), ``inputs`` maps the names of the
upstream stages to their artifacts; ``run`` writes nothing (the runner does) and is deterministic.
Each module also declares ``NEEDS`` (upstream stages), ``SECTIONS`` (config sections its result depends
on, beyond those of its inputs) and, optionally, ``inapplicable(config, inputs) -> str | None`` (why the
stage does not apply to this system, e.g. no dynamics, judged from its own ``NEEDS`` only: the runner
passes it nothing else) and ``exports(artifact) -> {file name: bytes}`` (files
written beside the artifact, e.g. ``metrics.json``; a pure function of the artifact, so the runner can
rewrite an export that differs from it).
"""

from __future__ import annotations

import importlib
from types import ModuleType

from collocate.artifacts.schema import STAGES

#: The stages in order (the list is owned by the artifact schema, which names each artifact's stage).
ORDER: tuple[str, ...] = STAGES


def stage_module(name: str) -> ModuleType:
    """The module implementing stage ``name``."""
    if name not in ORDER:
        raise KeyError(f"unknown stage {name!r} (stages: {', '.join(ORDER)})")
    return importlib.import_module(f"collocate.stages.{name}")

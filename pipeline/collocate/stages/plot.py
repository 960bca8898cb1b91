"""Stage ``plot``: the paper's Figs. 6–8 and energy / Lyapunov plots of the simulated runs.

Renders every figure of :func:`collocate.report.plots.plot_runs` (PNG and PDF, timestamp-free) for all runs of
the simulate artifact and stores the files' bytes in ``plot.h5``; they are exported as
``figures/<name>.png|pdf`` beside it. Units of the axes: ``plot.units`` (default: the system's
``experiment.units``, else tendon units m / N).
"""

from __future__ import annotations

import tempfile
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Mapping

import numpy as np

from collocate.report.plots import plot_runs
from collocate.artifacts.codec import payload_artifact
from collocate.artifacts.schema import Artifact, dump_config
from collocate.core.stored import stored
from collocate.core.settings import setting
from collocate.stages.gains import schedule_and_gains
from collocate.stages.simulate import sim_results
from collocate.stages.views import system_of

NEEDS: tuple[str, ...] = ("synthesize", "gains", "simulate")
SECTIONS: tuple[str, ...] = ("plot",)
DEFAULT_UNITS = {"theta": "m", "q": "model units", "u": "N"}

Array = np.ndarray


@dataclass(frozen=True)
class PlotPayload:
    """``plot.h5``: the rendered figures' bytes (exported as ``figures/<name>``)."""

    figures: Mapping[str, Array] = stored("the bytes of one figure file (PNG or PDF), by file name")
    names: tuple[str, ...] = stored("the file names, sorted")
    notes: tuple[str, ...] = stored("figures skipped and why (absent: none)", default=())


def run(config: Mapping[str, Any], inputs: Mapping[str, Artifact]) -> Artifact:
    """Render the figures; return the ``plot`` artifact holding their bytes (writes nothing it keeps)."""
    system = system_of(inputs["synthesize"])
    schedule, _ = schedule_and_gains(inputs["gains"])
    experiment = (config.get("system") or {}).get("experiment") or {}
    units = {**DEFAULT_UNITS, **(experiment.get("units") or {}), **setting(config, "plot.units", dict, {})}
    with tempfile.TemporaryDirectory() as tmp:
        out = plot_runs(
            sim_results(inputs["simulate"]), schedule, system, tmp,
            window_length=setting(config, "plot.window_length", float, 1.0),
            theta_unit=str(units["theta"]), q_unit=str(units["q"]), u_unit=str(units["u"]),
        )
        figures = {Path(p).name: np.frombuffer(Path(p).read_bytes(), dtype=np.uint8) for p in out["files"]}
    payload = PlotPayload(figures, tuple(sorted(figures)), tuple(out["notes"]))
    return payload_artifact("plot", system.name, dump_config(config), payload)


def exports(artifact: Artifact) -> dict[str, bytes]:
    """``figures/<name>`` for every rendered figure."""
    return {f"figures/{name}": np.asarray(blob, dtype=np.uint8).tobytes() for name, blob in artifact.data["figures"].items()}

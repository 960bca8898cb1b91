"""Stage ``plot``: the paper's Figs. 6–8 and energy / Lyapunov plots of the simulated runs.

Renders every figure of :func:`collocate.report.plots.plot_runs` (PNG and PDF, timestamp-free) for all runs of
the simulate artifact and stores the files' bytes in ``plot.h5``; they are exported as
``figures/<name>.png|pdf`` beside it. Units of the axes: ``plot.units`` (default: the system's
``experiment.units``, else tendon units m / N).
"""

from __future__ import annotations

import tempfile
from dataclasses import fields
from pathlib import Path
from typing import Any, Mapping

import numpy as np

from collocate.report.plots import plot_runs
from collocate.artifacts.schema import Artifact
from collocate.artifacts.schema import dump_config
from collocate.core.progress import progress_option
from collocate.core.settings import setting
from collocate.sim.simulation import SimResult
from collocate.stages.gains import schedule_and_gains
from collocate.stages.views import system_of

NEEDS: tuple[str, ...] = ("synthesize", "gains", "simulate")
SECTIONS: tuple[str, ...] = ("plot",)
DEFAULT_UNITS = {"theta": "m", "q": "model units", "u": "N"}


def sim_results(artifact: Artifact) -> list[tuple[str, SimResult]]:
    """The runs of a ``simulate`` artifact as (label, SimResult), fields the artifact omits as None."""
    names = [f.name for f in fields(SimResult)]
    runs = artifact.data["runs"]
    return [(label, SimResult(**{k: runs[label].get(k) for k in names})) for label in artifact.data["labels"]]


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
            progress=progress_option(),
        )
        figures = {Path(p).name: np.frombuffer(Path(p).read_bytes(), dtype=np.uint8) for p in out["files"]}
    data = {"figures": figures, "names": sorted(figures), "notes": list(out["notes"]) or None}
    return Artifact(stage="plot", system=system.name, config=dump_config(config), data=data)


def exports(artifact: Artifact) -> dict[str, bytes]:
    """``figures/<name>`` for every rendered figure."""
    return {f"figures/{name}": np.asarray(blob, dtype=np.uint8).tobytes() for name, blob in artifact.data["figures"].items()}

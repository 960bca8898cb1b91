"""Stage ``plot``: the paper's Figs. 6–8 and energy / Lyapunov plots of the simulated runs.

Renders every figure of :func:`collocate.report.plots.plot_runs` (PNG and PDF, timestamp-free) for all runs of
the simulate artifact and stores the files' bytes in ``plot.h5``; they are exported as
``figures/<name>.png|pdf`` beside it. Units of the axes: ``plot.units`` (default: the system's
``experiment.units``, else tendon units m / N).

After the artifact is written, :func:`beside` (called by the runner) writes what is not kept in HDF5: the
animation ``figures/animation.mp4|gif`` when ``plot.animation.enabled`` and the system can be drawn
(:mod:`collocate.report.animation`; its encoding time is printed), then ``report.md|html`` of the folder
(:mod:`collocate.report.run_report`).
"""

from __future__ import annotations

import tempfile
from dataclasses import fields
from pathlib import Path
from typing import Any, Mapping

import numpy as np

from collocate.report.animation import AnimationSettings, animate
from collocate.report.plots import plot_runs
from collocate.report.run_report import write_report
from collocate.report.scene import has_body
from collocate.artifacts.schema import Artifact
from collocate.artifacts.schema import dump_config, write_bytes_atomic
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
        )
        figures = {Path(p).name: np.frombuffer(Path(p).read_bytes(), dtype=np.uint8) for p in out["files"]}
    data = {"figures": figures, "names": sorted(figures), "notes": list(out["notes"]) or None}
    return Artifact(stage="plot", system=system.name, config=dump_config(config), data=data)


def exports(artifact: Artifact) -> dict[str, bytes]:
    """``figures/<name>`` for every rendered figure."""
    return {f"figures/{name}": np.asarray(blob, dtype=np.uint8).tobytes() for name, blob in artifact.data["figures"].items()}


def beside(config: Mapping[str, Any], inputs: Mapping[str, Artifact], artifact: Artifact, output_dir: Path) -> list[str]:
    """Write the animation (if enabled and drawable) and the run's report beside the artifacts; return their
    names relative to ``output_dir``. Prints the encoding time of each video (not stored anywhere)."""
    settings = AnimationSettings.from_config(config)
    written = []
    system = system_of(inputs["synthesize"])
    if settings.enabled and settings.formats and has_body(system):
        schedule, _ = schedule_and_gains(inputs["gains"])
        for video in animate(sim_results(inputs["simulate"]), schedule, system, settings):
            name = f"figures/{video.name}"
            write_bytes_atomic(video.data, output_dir / name, tmp_dir=output_dir)
            print(f"[plot] {name}: {video.frames} frames, {video.width}×{video.height} px, "
                  f"{len(video.data) / 1e6:.2f} MB, encoded in {video.seconds:.1f} s "
                  f"(frames rendered in {video.render_seconds:.1f} s)", flush=True)
            written.append(name)
    elif settings.enabled:
        print(f"[plot] no animation: system {system.name!r} has no kinematics to draw", flush=True)
    written += [p.name for p in write_report(output_dir)]
    return written

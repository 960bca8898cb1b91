"""Stage ``plot``: the paper's Figs. 6–8 and energy / Lyapunov plots of the simulated runs.

Renders every figure of :func:`collocate.report.plots.plot_runs` (PNG and PDF, timestamp-free) for all runs of
the simulate artifact and stores the files' bytes in ``plot.h5``; they are exported as
``figures/<name>.png|pdf`` beside it, with the plot data as CSV tables (``plots/tip_error.csv``,
``theta_a.csv``, ``inputs.csv``: :mod:`collocate.report.plot_data`, read by dvc's ``plots:``). Units of the
axes: ``plot.units`` (default: the system's ``experiment.units``, else tendon units m / N), each group one
unit or one per coordinate (:func:`collocate.report.units.config_units`).

The figures and the animation's frames are rendered by ``plot.workers`` processes (default ``auto``: one
per usable core, :func:`collocate.core.parallel.resolve_workers`; :mod:`collocate.report.render`), which changes their time, not their bytes: the setting is not stored
(``UNSTORED``) and does not key the folder. After the artifact is written, :func:`beside` (called by the runner) writes what is not kept in HDF5: the
animation ``figures/animation.mp4|gif`` when ``plot.animation.enabled`` and the system can be drawn
(:mod:`collocate.report.animation`; its encoding time is printed), then ``report.md|html`` of the folder
(:mod:`collocate.report.run_report`).
"""

from __future__ import annotations

import tempfile
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Mapping

import numpy as np

from collocate.control.contract import Schedule
from collocate.report.animation import AnimationSettings, animate
from collocate.report.plot_data import plot_tables
from collocate.report.plots import plot_runs
from collocate.report.run_report import write_report
from collocate.report.scene import has_body
from collocate.report.units import config_units
from collocate.artifacts.codec import payload_artifact
from collocate.artifacts.schema import Artifact, dump_config, write_bytes_atomic
from collocate.core.stored import stored
from collocate.core.progress import progress_option
from collocate.core.parallel import AUTO, parse_workers
from collocate.core.settings import setting
from collocate.stages.gains import schedule_and_gains
from collocate.stages.simulate import needs_gains, sim_results
from collocate.stages.views import system_of

NEEDS: tuple[str, ...] = ("synthesize", "gains", "simulate")
SECTIONS: tuple[str, ...] = ("plot",)
#: Settings of ``SECTIONS`` that change how the stage computes, never what: left out of the stored config
#: (so of the cache key and of whether ``plot.h5`` is current), as they are of the folder's key.
UNSTORED: tuple[str, ...] = ("plot.workers",)
Array = np.ndarray


def needs(config: Mapping[str, Any]) -> tuple[str, ...]:
    """``NEEDS``, without ``gains`` when the simulated controller ran without one (an open loop on its own
    inputs: :func:`collocate.stages.simulate.needs_gains`)."""
    return NEEDS if needs_gains(config) else tuple(name for name in NEEDS if name != "gains")


@dataclass(frozen=True)
class PlotPayload:
    """``plot.h5``: the rendered figures' bytes (exported as ``figures/<name>``)."""

    figures: Mapping[str, Array] = stored("the bytes of one figure file (PNG or PDF), by file name")
    names: tuple[str, ...] = stored("the file names, sorted")
    plot_data: Mapping[str, str] = stored("CSV text of the dvc plot tables (tip error, θ_a error, inputs), by file name")
    notes: tuple[str, ...] = stored("figures skipped and why (absent: none)", default=())


def _workers(config: Mapping[str, Any]) -> int | str:
    """``plot.workers``: processes for the figures and the animation's frames (``auto`` or a count)."""
    return setting(config, "plot.workers", parse_workers, AUTO)


def run(config: Mapping[str, Any], inputs: Mapping[str, Artifact]) -> Artifact:
    """Render the figures; return the ``plot`` artifact holding their bytes (writes nothing it keeps)."""
    system = system_of(inputs["synthesize"])
    schedule = schedule_and_gains(inputs["gains"])[0] if "gains" in inputs else Schedule(())
    units = config_units(config, system.coordinates, system.m)
    runs = sim_results(inputs["simulate"])
    with tempfile.TemporaryDirectory() as tmp:
        out = plot_runs(
            runs, schedule, system, tmp,
            window_length=setting(config, "plot.window_length", float, 1.0),
            theta_unit=units.theta, q_unit=units.q, u_unit=units.u,
            progress=progress_option(), workers=_workers(config),
        )
        figures = {Path(p).name: np.frombuffer(Path(p).read_bytes(), dtype=np.uint8) for p in out["files"]}
    payload = PlotPayload(figures, tuple(sorted(figures)), plot_tables(runs, schedule, system), tuple(out["notes"]))
    return payload_artifact("plot", system.name, dump_config(config), payload)


#: Folders this stage owns: files there that the current plot.h5 does not export (a stale figure of another
#: controller) are removed.
OWNED_FOLDERS: tuple[str, ...] = ("figures", "plots")


def exports(artifact: Artifact) -> dict[str, bytes]:
    """``figures/<name>`` for every rendered figure, and ``plots/<table>.csv`` (dvc's plots:
    :mod:`collocate.report.plot_data`) when the artifact holds them."""
    out = {f"figures/{name}": np.asarray(blob, dtype=np.uint8).tobytes() for name, blob in artifact.data["figures"].items()}
    out.update({f"plots/{name}": str(text).encode() for name, text in (artifact.data.get("plot_data") or {}).items()})
    return out


def beside(config: Mapping[str, Any], inputs: Mapping[str, Artifact], artifact: Artifact, output_dir: Path) -> list[str]:
    """Write the animation (if enabled and drawable) and the run's report beside the artifacts; return their
    names relative to ``output_dir``. Prints the encoding time of each video (not stored anywhere)."""
    settings = AnimationSettings.from_config(config)
    written = []
    system = system_of(inputs["synthesize"])
    if settings.enabled and settings.formats and has_body(system):
        schedule = schedule_and_gains(inputs["gains"])[0] if "gains" in inputs else Schedule(())
        for video in animate(sim_results(inputs["simulate"]), schedule, system, settings, workers=_workers(config)):
            name = f"figures/{video.name}"
            write_bytes_atomic(video.data, output_dir / name, tmp_dir=output_dir)
            print(f"[plot] {name}: {video.frames} frames, {video.width}×{video.height} px, "
                  f"{len(video.data) / 1e6:.2f} MB, encoded in {video.seconds:.1f} s "
                  f"(frames rendered in {video.render_seconds:.1f} s)", flush=True)
            written.append(name)
    elif settings.enabled:
        print(f"[plot] no animation: system {system.name!r} has no kinematics to draw", flush=True)
    written += [p.name for p in write_report(output_dir, {**inputs, "plot": artifact})]
    return written

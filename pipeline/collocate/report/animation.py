"""Animations of closed-loop runs: the robot moving under each controller, side by side, as MP4 and GIF.

Every frame draws, per run (one 3-D panel each, titled by the law), the robot at q(t) with
:mod:`collocate.report.scene` (a soft rod as a tapered tube with its tendons; a rigid system's links), the
base frame, the active target's tip (the tip of its equilibrium, a star) and the tip error, with the clock
above. Frames are rendered off-screen (Agg, no pyplot) with a fixed camera and limits, so equal runs give
equal frames. Encoding: ``imageio`` with ``imageio-ffmpeg``'s bundled ffmpeg for H.264 (yuv420p, one
thread, bit-exact flags, no metadata: equal frames give equal bytes, tested) and Pillow for the GIF
(subsampled to ``gif_fps``, at ``gif_scale`` of the size).
"""

from __future__ import annotations

import hashlib
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Mapping, Sequence

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from collocate.control.contract import Schedule
from collocate.core.settings import setting
from collocate.core.system import System
from collocate.core.parallel import resolve_workers, run_shares
from collocate.report.scene import Body, body_at, draw_base_frame, draw_body, is_planar, scene_limits, set_cube
from collocate.report.style import law_title, run_color, style

Array = np.ndarray

#: Bounds of the settings (an oversize one is a configuration error, not an endless render).
MAX_FPS, MAX_SECONDS, MAX_PIXELS = 120, 600.0, 3840


@dataclass(frozen=True)
class AnimationSettings:
    """``plot.animation.*``.

    Attributes
    ----------
    enabled : bool
        Render the animation (default False: videos cost seconds to minutes; ``collocate run`` of the
        default experiment turns them on in ``conf/config.yaml``).
    fps : int
        Frames per second of the MP4.
    duration : float or None
        Length of the video (s); None: real time (the run's horizon).
    gif_fps : int
        Frames per second of the GIF (every fps/gif_fps-th frame).
    width, height : int
        Frame size of the MP4 in pixels (multiples of 16, as H.264 wants).
    gif_scale : float
        Size of the GIF relative to the MP4 (smaller files).
    formats : tuple of str
        Which of ``mp4``, ``gif`` to write.
    """

    enabled: bool = False
    fps: int = 15
    duration: float | None = None
    gif_fps: int = 5
    width: int = 960
    height: int = 480
    gif_scale: float = 0.5
    formats: tuple[str, ...] = ("mp4", "gif")

    @classmethod
    def from_config(cls, config: Mapping[str, Any]) -> "AnimationSettings":
        """Settings from ``plot.animation`` (missing keys: the defaults above)."""
        d = cls()
        duration = setting(config, "plot.animation.duration", float, None, maximum=MAX_SECONDS)
        formats = setting(config, "plot.animation.formats", list, list(d.formats))
        return cls(
            enabled=setting(config, "plot.animation.enabled", bool, d.enabled),
            fps=max(1, setting(config, "plot.animation.fps", int, d.fps, maximum=MAX_FPS)),
            duration=None if duration is None else max(duration, 1e-3),
            gif_fps=max(1, setting(config, "plot.animation.gif_fps", int, d.gif_fps, maximum=MAX_FPS)),
            width=max(16, 16 * round(setting(config, "plot.animation.width", int, d.width, maximum=MAX_PIXELS) / 16)),
            height=max(16, 16 * round(setting(config, "plot.animation.height", int, d.height, maximum=MAX_PIXELS) / 16)),
            gif_scale=min(1.0, max(0.05, setting(config, "plot.animation.gif_scale", float, d.gif_scale))),
            formats=tuple(str(f) for f in formats if str(f) in ("mp4", "gif")),
        )


@dataclass(frozen=True)
class Rendered:
    """One encoded file: its bytes and what it holds (frames, pixels); wall times (s, printed, never stored) of
    its encoding and of rendering the frames (shared by every file of one :func:`animate` call)."""

    name: str
    data: bytes
    frames: int
    width: int
    height: int
    seconds: float
    render_seconds: float

    @property
    def sha256(self) -> str:
        return hashlib.sha256(self.data).hexdigest()


def frame_times(t_end: float, settings: AnimationSettings) -> Array:
    """Simulated times of the frames, (k,): ``fps × duration`` frames spread over [0, t_end]."""
    duration = t_end if settings.duration is None else settings.duration
    count = max(2, int(round(settings.fps * duration)))
    return np.linspace(0.0, t_end, count)


def _sample(r: Any, t: float) -> int:
    """Index of the stored sample at or just before ``t``."""
    return int(np.clip(np.searchsorted(r.t, t, side="right") - 1, 0, len(r.t) - 1))


def _target_tips(schedule: Schedule, system: System) -> list[Array | None]:
    if system.tip_pose is None:
        return [None] * len(schedule.targets)
    return [np.asarray(system.tip_pose(np.asarray(tg.q_d, dtype=float)), dtype=float)[:3, 3] for tg in schedule.targets]


def _bodies(runs: Sequence[tuple[str, Any]], system: System, times: Array) -> list[list[Body]]:
    """bodies[k][f]: run k's robot at frame f (computed once: they also fix the camera's limits)."""
    return [[body_at(system, r.q[_sample(r, t)]) for t in times] for _, r in runs]


def _clear_content(ax: Any) -> None:
    """Remove what a frame drew on ``ax`` (lines, surfaces, markers, labels), keeping the axes, their ticks,
    labels and limits: the next frame draws its own in the same order, as on cleared axes."""
    for artist in [*ax.lines, *ax.collections, *ax.texts]:
        artist.remove()


@dataclass(frozen=True)
class _Scene:
    """What every frame shares: the frames' times (k,), each run's body per frame, the targets' tips and the
    camera's cube (centre (3,), half width in m, planar)."""

    times: Array
    bodies: list[list[Body]]
    tips: list[Array | None]
    centre: Array
    half: float
    planar: bool


def _scene(runs: Sequence[tuple[str, Any]], schedule: Schedule, system: System, settings: AnimationSettings) -> _Scene:
    t_end = min(float(r.t[-1]) for _, r in runs)
    times = frame_times(t_end, settings)
    bodies = _bodies(runs, system, times)
    tips = _target_tips(schedule, system)
    every = [b for row in bodies for b in row]
    centre, half = scene_limits(every, [p for p in tips if p is not None])
    return _Scene(times, bodies, tips, centre, half, is_planar(every))


def _draw_frames(runs: Sequence[tuple[str, Any]], schedule: Schedule, scene: _Scene, settings: AnimationSettings,
                 indices: Sequence[int]) -> list[Array]:
    """RGB frames ``indices`` of ``scene`` (each (height, width, 3) uint8), drawn on one figure in order."""
    frames = []
    with style():
        fig = Figure(figsize=(settings.width / 100, settings.height / 100), dpi=100)
        canvas = FigureCanvasAgg(fig)
        axes = [fig.add_subplot(1, len(runs), k + 1, projection="3d") for k in range(len(runs))]
        fig.subplots_adjust(left=0.0, right=1.0, bottom=0.02, top=0.86, wspace=0.0)
        clock = fig.text(0.5, 0.94, "", ha="center", fontsize=11)
        for ax in axes:  # what every frame shares: kept, not cleared (clearing rebuilt the ticks each frame)
            ax.set_xlabel("x (m)", labelpad=-8)
            ax.set_ylabel("y (m)", labelpad=-8)
            ax.set_zlabel("z (m)", labelpad=-8)
            ax.tick_params(pad=-3)
        for f in indices:
            t = scene.times[f]
            for k, (ax, (label, r)) in enumerate(zip(axes, runs)):
                _clear_content(ax)
                body = scene.bodies[k][f]
                draw_body(ax, body, run_color(k))
                draw_base_frame(ax, 0.2 * scene.half)
                i = int(r.target_index[_sample(r, t)])
                title = law_title(label)
                tip = scene.tips[i] if 0 <= i < len(scene.tips) else None  # i = −1: a run without targets
                if tip is not None:
                    ax.scatter(*([c] for c in tip), marker="*", s=80, color="k", depthshade=False, zorder=5)
                    if body.tip is not None:
                        title += f"\ntip error {1e3 * float(np.linalg.norm(body.tip - tip)):.3g} mm"
                ax.set_title(title)
                set_cube(ax, scene.centre, scene.half, scene.planar)
            clock.set_text(f"t = {t:5.2f} s   (target {i + 1} of {len(schedule.targets)})" if schedule.targets
                           else f"t = {t:5.2f} s   (no targets)")
            canvas.draw()
            frames.append(np.asarray(canvas.buffer_rgba())[..., :3].copy())
    return frames


def render_frames(runs: Sequence[tuple[str, Any]], schedule: Schedule, system: System,
                  settings: AnimationSettings, workers: int | str = 1) -> list[Array]:
    """RGB frames (height, width, 3) uint8 of the runs side by side (see the module docstring).

    ``workers`` processes draw consecutive blocks of frames (this one and forked ones, as the figures:
    :mod:`collocate.report.render`); a frame is drawn from the scene alone, so the frames are those of one
    process (tested).
    """
    scene = _scene(runs, schedule, system, settings)
    blocks = np.array_split(np.arange(scene.times.size), resolve_workers(workers, scene.times.size))
    drawn = run_shares(lambda block: _draw_frames(runs, schedule, scene, settings, block.tolist()), blocks)
    return [frame for frames in drawn for frame in frames]


def encode_mp4(frames: Sequence[Array], fps: int, path: Path) -> None:
    """H.264 MP4 of ``frames`` at ``fps`` (imageio-ffmpeg; deterministic: one thread, bit-exact muxing)."""
    import imageio.v2 as imageio  # optional heavy import: only when an animation is asked for

    params = ["-threads", "1", "-fflags", "+bitexact", "-flags:v", "+bitexact", "-map_metadata", "-1"]
    with imageio.get_writer(path, format="FFMPEG", fps=fps, codec="libx264", pixelformat="yuv420p",
                            macro_block_size=16, ffmpeg_log_level="error", output_params=params) as writer:
        for frame in frames:
            writer.append_data(frame)


def encode_gif(frames: Sequence[Array], fps: int, scale: float, path: Path) -> None:
    """Looping GIF of ``frames`` at ``fps`` scaled by ``scale`` (Pillow, adaptive palette per frame)."""
    from PIL import Image

    images = [Image.fromarray(f) for f in frames]
    if scale != 1.0:
        size = (max(1, round(images[0].width * scale)), max(1, round(images[0].height * scale)))
        images = [im.resize(size, Image.Resampling.LANCZOS) for im in images]
    images[0].save(path, format="GIF", save_all=True, append_images=images[1:], duration=round(1000 / fps), loop=0,
                   optimize=False)


def animate(runs: Sequence[tuple[str, Any]], schedule: Schedule, system: System, settings: AnimationSettings,
            stem: str = "animation", workers: int | str = 1) -> list[Rendered]:
    """Render the frames once (by ``workers`` processes: :func:`render_frames`) and encode them as
    ``stem.<fmt>`` for each of ``settings.formats``.

    Returns the encoded files (bytes in memory: the caller writes them where they belong, atomically).
    """
    start = time.perf_counter()
    frames = render_frames(runs, schedule, system, settings, workers)
    render_time = time.perf_counter() - start
    written = []
    with tempfile.TemporaryDirectory() as tmp:
        for fmt in settings.formats:
            start = time.perf_counter()
            path = Path(tmp) / f"{stem}.{fmt}"
            if fmt == "mp4":
                encode_mp4(frames, settings.fps, path)
                used, (h, w) = len(frames), frames[0].shape[:2]
            else:
                step = max(1, round(settings.fps / settings.gif_fps))
                sub = frames[::step]
                encode_gif(sub, max(1, round(settings.fps / step)), settings.gif_scale, path)
                used = len(sub)
                h, w = (max(1, round(d * settings.gif_scale)) for d in frames[0].shape[:2])
            written.append(Rendered(path.name, path.read_bytes(), used, w, h, time.perf_counter() - start, render_time))
    return written

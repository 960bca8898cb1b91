"""Animations (collocate.report.animation) and the scene they draw (collocate.report.scene): settings, the
rod's tube and tendons, and one small end-to-end case whose MP4 and GIF decode with the frame count and
size asked for, byte-identical when encoded twice."""

from __future__ import annotations

import hashlib
from functools import lru_cache
from pathlib import Path
from types import SimpleNamespace
from typing import Any

import imageio.v2 as imageio
import imageio.v3 as iio
import numpy as np
import pytest

from collocate.control.contract import Schedule
from collocate.core.settings import ConfigError
from collocate.models.registry import build_system
from collocate.report.animation import AnimationSettings, animate, frame_times
from collocate.report.scene import body_at, has_body
from tests.models.test_kinematics import TWO_LINK
from shipped_systems import load


def test_settings_default_off_and_parsed_from_plot_animation() -> None:
    assert AnimationSettings.from_config({}) == AnimationSettings()
    assert not AnimationSettings().enabled
    s = AnimationSettings.from_config({"plot": {"animation": {"enabled": True, "fps": 8, "duration": 1.5,
                                                              "width": 330, "formats": ["gif"]}}})
    assert (s.enabled, s.fps, s.duration, s.width, s.formats) == (True, 8, 1.5, 336, ("gif",))  # 16-px blocks
    assert frame_times(6.0, s).size == 12 and frame_times(6.0, AnimationSettings(fps=10)).size == 60
    with pytest.raises(ConfigError, match="fps"):
        AnimationSettings.from_config({"plot": {"animation": {"fps": 10_000}}})


def test_soft_rod_is_a_tube_following_the_taper_with_the_tendons_on_it() -> None:
    system = load("soft_arm")
    assert has_body(system)
    body = body_at(system, system.reference, points=21)
    np.testing.assert_allclose(body.radius[[0, 10, -1]], [0.02, 0.014, 0.008], rtol=1e-12)  # R(X), 0.4-m rod
    np.testing.assert_allclose(body.backbone[-1], [0.4, 0.0, 0.0], atol=1e-12)  # straight at q* = 0
    assert len(body.tendons) == 8
    # t1 (oblique, angle 0) starts 0.016 m off the axis and ends 0.0112 m off it at X = 0.2; h1 (helical) stays
    # at 0.006 m all along
    t1, h1 = body.tendons[0], body.tendons[6]
    np.testing.assert_allclose(np.linalg.norm(t1[[0, -1], 1:], axis=1), [0.016, 0.0112], rtol=1e-9)
    np.testing.assert_allclose(np.linalg.norm(h1[:, 1:], axis=1), 0.006, rtol=1e-9)


@lru_cache(maxsize=None)
def two_link_runs() -> tuple[Any, Schedule, list[tuple[str, Any]]]:
    """The 2-link chain of the kinematics tests, swinging, as two made-up runs (no simulation needed)."""
    system = build_system(TWO_LINK)
    t = np.linspace(0.0, 2.0, 201)
    schedule = Schedule((SimpleNamespace(t_start=0.0, q_d=np.array([0.5, 0.5])),
                         SimpleNamespace(t_start=1.0, q_d=np.array([1.0, -0.5]))))
    runs = []
    for k in range(2):
        q = np.stack([np.sin((k + 1) * t), 0.5 * np.cos(t)], axis=1)
        runs.append((["p_sati_d", "pd_plus_q"][k], SimpleNamespace(t=t, q=q, target_index=(t >= 1.0).astype(int))))
    return system, schedule, runs


def test_mp4_and_gif_decode_with_the_frames_and_size_asked_for_and_are_deterministic(tmp_path: Path) -> None:
    system, schedule, runs = two_link_runs()
    settings = AnimationSettings(enabled=True, fps=6, duration=1.0, gif_fps=3, width=320, height=160, gif_scale=0.5)
    first = {v.name: v for v in animate(runs, schedule, system, settings)}
    assert sorted(first) == ["animation.gif", "animation.mp4"]
    mp4, gif = first["animation.mp4"], first["animation.gif"]
    (tmp_path / "a.mp4").write_bytes(mp4.data)
    (tmp_path / "a.gif").write_bytes(gif.data)
    reader = imageio.get_reader(tmp_path / "a.mp4", format="FFMPEG")
    try:
        assert reader.count_frames() == mp4.frames == 6
        assert reader.get_data(0).shape == (160, 320, 3) and reader.get_meta_data()["fps"] == 6
        assert reader.get_meta_data()["codec"] == "h264"
        frame = reader.get_data(3)
    finally:
        reader.close()
    assert frame.std() > 5  # something is drawn (not a blank canvas)
    frames = iio.imread(tmp_path / "a.gif", index=None)
    assert frames.shape[:3] == (gif.frames, 80, 160) and gif.frames == 3
    # equal runs give equal bytes: the sha256 may be recorded
    again = {v.name: v.sha256 for v in animate(runs, schedule, system, settings)}
    assert again == {name: hashlib.sha256(v.data).hexdigest() for name, v in first.items()}


def test_frames_drawn_by_two_worker_processes_are_those_of_one_process() -> None:
    from collocate.report.animation import render_frames

    system, schedule, runs = two_link_runs()
    settings = AnimationSettings(enabled=True, fps=5, duration=1.2, width=320, height=160)
    serial = render_frames(runs, schedule, system, settings, workers=1)
    forked = render_frames(runs, schedule, system, settings, workers=2)
    assert len(forked) == len(serial) == 6
    assert all(np.array_equal(a, b) for a, b in zip(serial, forked))

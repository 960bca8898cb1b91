"""The report per run (collocate.report.run_report): written by the plot stage beside the artifacts with the
animation (the one small end-to-end animation case of the suite), self-contained, linking every figure, and
rebuilt byte for byte by ``collocate report PATH`` from the artifacts alone."""

from __future__ import annotations

import base64
import re
from functools import lru_cache
from pathlib import Path

import imageio.v3 as iio
import pytest

from cli_runner import collocate
from collocate.artifacts.schema import read_artifact

ROOT = Path(__file__).resolve().parents[2]


@lru_cache(maxsize=None)
def spring_run(tmp: str) -> tuple[Path, str]:
    """The spring mechanism (kinematics from its YAML) run end to end with a tiny animation."""
    out = Path(tmp) / "spring"
    res = collocate("run", "system=spring_mechanism", f"output_dir={out}", "plot.animation.enabled=true",
                    "plot.animation.fps=4", "plot.animation.duration=1", "plot.animation.width=320",
                    "plot.animation.height=160", "plot.animation.gif_fps=2", cwd=ROOT, timeout=900)
    assert res.returncode == 0, res.stdout + res.stderr
    return out, res.stdout


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, str]:
    return spring_run(str(tmp_path_factory.mktemp("report")))


def test_the_plot_stage_writes_the_animation_and_reports_its_encoding_time(run_dir: tuple[Path, str]) -> None:
    out, stdout = run_dir
    assert re.search(r"\[plot\] figures/animation\.mp4: 4 frames, 320×160 px, .* encoded in [\d.]+ s "
                     r"\(frames rendered in [\d.]+ s\)", stdout)
    frames = iio.imread(out / "figures/animation.gif", index=None)
    assert frames.shape[:3] == (2, 80, 160)
    # the videos are files beside the figures, not part of the artifact
    assert not any("animation" in str(n) for n in read_artifact(out / "plot.h5").data["names"])


def test_report_is_self_contained_and_links_every_figure(run_dir: tuple[Path, str]) -> None:
    out, _ = run_dir
    page = (out / "report.html").read_text(encoding="utf-8")
    md = (out / "report.md").read_text(encoding="utf-8")
    names = [str(n) for n in read_artifact(out / "plot.h5").data["names"]]
    pngs = [n for n in names if n.endswith(".png")]
    assert len(pngs) == 7  # Figs. 6, 7 ×2, 8 ×2, energy, tip error
    for png in pngs:
        assert f'data-file="figures/{png}"' in page and f"](figures/{png})" in md
        embedded = (out / "figures" / png).read_bytes()
        assert base64.b64encode(embedded).decode() in page  # the figure itself, not a link to it
    assert "data:image/gif;base64," in page and 'href="figures/animation.mp4"' in page
    assert "](figures/animation.mp4)" in md and "](figures/animation.gif)" in md
    assert not re.search(r"""(src|href)=["'](https?:)?//""", page)  # nothing from the network
    for needle in ("collocated", "Gain certificate (Cor. 2)", "α (sup of the Schur complement)", "(21)", "(22)",
                   "γ̄", "P-satI-D (24) in y", "PD+ (25) in q", "tip vs q_d (m)", "rank survey"):
        assert needle in md, needle


def test_collocate_report_rebuilds_the_same_files_from_the_artifacts_alone(run_dir: tuple[Path, str]) -> None:
    out, _ = run_dir
    before = {name: (out / name).read_bytes() for name in ("report.md", "report.html")}
    for name in before:
        (out / name).unlink()
    res = collocate("report", str(out / "plot.h5"), cwd=ROOT)
    assert res.returncode == 0, res.stderr
    assert {name: (out / name).read_bytes() for name in before} == before
    empty = out / "empty"
    empty.mkdir()
    res = collocate("report", str(empty), cwd=ROOT)
    assert res.returncode == 2 and "no artifact" in res.stderr

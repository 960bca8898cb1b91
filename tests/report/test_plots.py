"""Figures: files written, sizes and fonts for print, no pyplot state, byte-identical reruns (also in a fresh
interpreter with another hash seed), Fig. 8 skipped without a backbone, sweep lines."""

from __future__ import annotations

import dataclasses
import hashlib
import os
import subprocess
import sys
from functools import lru_cache
from pathlib import Path
from typing import Any

import matplotlib.text
import numpy as np
import pytest

import collocate.report.plots as P
from collocate.control.laws import controllers
from collocate.sim.simulation import simulate
from closed_loops import setup


@lru_cache(maxsize=None)
def runs() -> tuple[Any, Any, Any, list[tuple[str, Any]]]:
    steps = [{"t": 0.0, "theta_a": [0.3]}, {"t": 1.0, "theta_a": [-0.35]}]
    system, syn, report, pd = setup("double_well", steps, {"k_p": 20.0, "k_d": 4.0, "k_i": 10.0}, "pd_plus")
    sat = controllers()["p_sati_d"]({}, system, report.schedule, report.gains)
    out = []
    for label, ctrl in (("PD+", pd), ("P-satI-D", sat)):
        out.append((label, simulate(system, ctrl, report.schedule, "closed_form", syn.y, system.reference,
                                    np.zeros(2), 2.0, {"rtol": 1e-7, "atol": 1e-9, "output_dt": 0.01}, progress=False)))
    return system, syn, report, out


def with_backbone(system: Any) -> Any:
    """double_well with a made-up 3-D 'backbone' (two carts on the x axis, a bar between them) and tip."""

    def backbone(q: np.ndarray) -> np.ndarray:
        s = np.linspace(0.0, 1.0, 5)[:, None]
        a, b = np.array([q[0], 0.0, 0.0]), np.array([q[1], 0.1, 0.05])
        return a + s * (b - a)

    def tip_pose(q: np.ndarray) -> np.ndarray:
        T = np.eye(4)
        T[:3, 3] = backbone(q)[-1]
        return T

    return dataclasses.replace(system, extras={"backbone": backbone}, tip_pose=tip_pose)


def digests(paths: list[Path]) -> dict[str, str]:
    return {p.name: hashlib.sha256(p.read_bytes()).hexdigest() for p in paths}


def test_plot_runs_writes_png_and_pdf_and_skips_fig8_without_backbone(tmp_path: Path) -> None:
    from matplotlib._pylab_helpers import Gcf

    system, _, report, rs = runs()
    out = P.plot_runs(rs, report.schedule, system, tmp_path)
    names = sorted(p.name for p in out["files"])
    assert names == sorted(f"{s}.{e}" for s in ("fig6_inputs", "fig7_coordinates_PD_", "fig7_coordinates_P-satI-D",
                                                  "energy") for e in ("png", "pdf"))
    assert len(out["notes"]) == 3 and all("backbone" in n for n in out["notes"][:2])
    assert "extras" not in out["notes"][0] and "has no backbone curve to draw" in out["notes"][0]  # no internal name
    assert out["notes"][2] == "tip_error skipped: system 'double_well' has no tip_pose"
    for p in out["files"]:
        data = p.read_bytes()
        assert len(data) > 5000
        assert data.startswith(b"\x89PNG\r\n\x1a\n" if p.suffix == ".png" else b"%PDF-")
    assert Gcf.get_num_fig_managers() == 0  # nothing went through pyplot


def test_reruns_are_byte_identical(tmp_path: Path) -> None:
    system, _, report, rs = runs()
    sys_bb = with_backbone(system)
    a = P.plot_runs(rs, report.schedule, sys_bb, tmp_path / "a")["files"]
    b = P.plot_runs(rs, report.schedule, sys_bb, tmp_path / "b")["files"]
    assert any(p.name.startswith("fig8_frames") for p in a)
    assert digests(a) == digests(b)


def test_byte_identical_in_a_fresh_interpreter(tmp_path: Path) -> None:
    """A second process with another PYTHONHASHSEED writes the same bytes (no timestamps, no set order)."""
    system, _, report, rs = runs()
    label, r = rs[0]
    np.savez(tmp_path / "run.npz", t=r.t, u=r.u, target_times=r.target_times)
    script = (
        "import sys, numpy as np, types\n"
        "import collocate.report.plots as P\n"
        "d = np.load(sys.argv[1])\n"
        "r = types.SimpleNamespace(t=d['t'], u=d['u'], target_times=d['target_times'])\n"
        "P.save_figure(P.figure_inputs([('PD+', r)]), sys.argv[2])\n"
    )
    files = []
    for i, seed in enumerate(("1", "12345")):
        stem = tmp_path / f"p{i}" / "fig6"
        env = {**os.environ, "PYTHONHASHSEED": seed, "MPLBACKEND": "Agg"}
        subprocess.run([sys.executable, "-c", script, str(tmp_path / "run.npz"), str(stem)], check=True, env=env)
        files.append([stem.with_suffix(".png"), stem.with_suffix(".pdf")])
    assert [hashlib.sha256(p.read_bytes()).digest() for p in files[0]] == \
        [hashlib.sha256(p.read_bytes()).digest() for p in files[1]]
    # and the same bytes as in this process
    here = P.save_figure(P.figure_inputs([("PD+", r)]), tmp_path / "here" / "fig6")
    assert [p.read_bytes() for p in here] == [p.read_bytes() for p in files[0]]


@pytest.mark.parametrize("which", ["inputs", "coordinates", "frames", "energy", "sweep"])
def test_figures_are_print_sized_with_fonts_of_at_least_8_pt_and_units(which: str) -> None:
    system, _, report, rs = runs()
    if which == "inputs":
        fig = P.figure_inputs(rs)
    elif which == "coordinates":
        fig = P.figure_coordinates(rs[0][1], report.schedule, "PD+")
    elif which == "frames":
        fig = P.figure_frames(rs[0][1], report.schedule, with_backbone(system), "PD+")
    elif which == "energy":
        fig = P.figure_energy(rs)
    else:
        fig = P.figure_sweep([{"controller": "a", "k_p": 1, "e": 1e-3}, {"controller": "a", "k_p": 2, "e": 1e-4}],
                             "k_p", "e", xlabel="$k_P$ (N/m)", ylabel="error (m)")
    w, _ = fig.get_size_inches()
    assert w in (P.COLUMN_WIDTH, P.PAGE_WIDTH)
    texts = [t for t in fig.findobj(matplotlib.text.Text) if t.get_text()]
    assert texts and min(t.get_fontsize() for t in texts) >= 8
    labels = [ax.get_xlabel() for ax in fig.axes] + [ax.get_ylabel() for ax in fig.axes]
    labelled = [lb for lb in labels if lb]
    assert labelled and all("(" in lb and ")" in lb for lb in labelled)  # every axis label carries a unit


def test_energy_figure_shows_the_lyapunov_function_only_for_pd_plus() -> None:
    _, _, _, rs = runs()
    fig = P.figure_energy(rs)
    assert len(fig.axes) == 2
    assert [ln.get_label() for ln in fig.axes[1].get_lines()] == ["PD+"]
    np.testing.assert_array_equal(fig.axes[1].get_lines()[0].get_ydata(), rs[0][1].lyapunov)
    assert len(P.figure_energy(rs[1:]).axes) == 1


def test_fig7_draws_the_targets_dashed_in_each_window() -> None:
    _, _, report, rs = runs()
    fig = P.figure_coordinates(rs[0][1], report.schedule, "PD+", window_length=0.5)
    top = [ax for ax in fig.axes][:2]
    for i, ax in enumerate(top):
        dashed = [ln for ln in ax.get_lines() if ln.get_linestyle() == "--"]
        assert len(dashed) == 1 and dashed[0].get_ydata()[0] == report.schedule.targets[i].theta_ad[0]
        solid = [ln for ln in ax.get_lines() if ln.get_linestyle() == "-"][0]
        t = solid.get_xdata()
        assert t[0] == pytest.approx(float(report.schedule.targets[i].t_start)) and t[-1] <= t[0] + 0.5 + 1e-12


def test_sweep_has_one_sorted_line_per_controller_and_skips_missing_values() -> None:
    rows = [
        {"controller": "p_sati_d", "k_p": 5000, "err": 1e-5}, {"controller": "p_sati_d", "k_p": 1000, "err": 1e-4},
        {"controller": "pd_plus_q", "k_p": 1000, "err": 1e-2}, {"controller": "pd_plus_q", "k_p": 2500, "err": None},
        {"controller": "pd_plus_q", "k_p": 5000, "err": float("nan")},
    ]
    fig = P.figure_sweep(rows, "k_p", "err")
    lines = {ln.get_label(): ln for ln in fig.axes[0].get_lines()}
    assert sorted(lines) == ["p_sati_d", "pd_plus_q"]
    np.testing.assert_array_equal(lines["p_sati_d"].get_xdata(), [1000, 5000])
    np.testing.assert_array_equal(lines["p_sati_d"].get_ydata(), [1e-4, 1e-5])
    assert len(lines["pd_plus_q"].get_xdata()) == 1
    assert fig.axes[0].get_yscale() == "log"



def test_figures_rendered_by_two_worker_processes_have_the_bytes_of_the_serial_rendering(tmp_path: Path) -> None:
    from collocate.core.parallel import can_fork, resolve_workers
    from collocate.report.render import shares

    system, _, report, rs = runs()
    sys_bb = with_backbone(system)
    serial = P.plot_runs(rs, report.schedule, sys_bb, tmp_path / "serial", workers=1)
    forked = P.plot_runs(rs, report.schedule, sys_bb, tmp_path / "forked", workers=2)
    assert [p.name for p in forked["files"]] == [p.name for p in serial["files"]] and forked["notes"] == serial["notes"]
    assert digests(forked["files"]) == digests(serial["files"])
    assert resolve_workers(2, 7) == (2 if can_fork() else 1) and resolve_workers(8, 3) <= 3
    assert resolve_workers("auto", 1) == 1
    jobs = [job for job, _ in P.figure_jobs(rs, report.schedule, sys_bb)]
    parts = shares(jobs, 2)
    assert sorted(i for part in parts for i in part) == list(range(len(jobs))) and all(parts)


def test_png_holds_matplotlibs_own_pixels_at_300_dpi() -> None:
    import io

    from PIL import Image

    from collocate.report.style import DPI, PNG_METADATA, png_bytes, style

    system, _, report, rs = runs()
    for fig in (P.figure_inputs(rs), P.figure_frames(rs[0][1], report.schedule, with_backbone(system), "PD+")):
        ours = Image.open(io.BytesIO(png_bytes(fig)))
        theirs = io.BytesIO()
        with style():
            fig.savefig(theirs, dpi=DPI, format="png", metadata=PNG_METADATA)
        theirs = Image.open(theirs)
        assert ours.mode == "RGB" and ours.size == theirs.size and ours.info["dpi"] == theirs.info["dpi"]
        np.testing.assert_array_equal(np.asarray(ours.convert("RGBA")), np.asarray(theirs.convert("RGBA")))




def test_warm_up_before_forking_changes_no_figures_bytes() -> None:
    import matplotlib

    from collocate.report.render import FigureJob, render_job, warm_up

    _, _, _, rs = runs()
    job = FigureJob("energy", lambda: P.figure_energy(rs))
    rc = dict(matplotlib.rcParams)
    before = render_job(job)
    warm_up()
    assert render_job(job) == before and dict(matplotlib.rcParams) == rc


def test_encode_png_is_lossless_rgb_when_opaque_and_rgba_otherwise() -> None:
    import io

    from PIL import Image

    from collocate.report.style import encode_png

    rgba = np.random.default_rng(0).integers(0, 256, size=(7, 5, 4), dtype=np.uint8)
    for alpha in (rgba[:, :, 3], np.full((7, 5), 255, dtype=np.uint8)):
        img = np.concatenate([rgba[:, :, :3], alpha[:, :, None]], axis=2)
        back = Image.open(io.BytesIO(encode_png(img, 300)))
        assert back.mode == ("RGB" if alpha.min() == 255 else "RGBA") and back.size == (5, 7)
        assert back.info["dpi"] == pytest.approx((300, 300), abs=1e-3)
        np.testing.assert_array_equal(np.asarray(back.convert("RGBA")), img)

"""The PDF writer: the bytes of matplotlib's own ``savefig(format="pdf")`` for tube faces (Fig. 8), for faces
it must leave to matplotlib's loop, and for the line figures."""

from __future__ import annotations

import inspect
import io

import numpy as np
import pytest
from matplotlib.figure import Figure
from mpl_toolkits.mplot3d.art3d import Poly3DCollection

import collocate.report.plots as P
from collocate.report import vector
from collocate.report.scene import Body, draw_body
from collocate.report.style import PDF_METADATA, style


def stock_pdf(fig: Figure) -> bytes:
    out = io.BytesIO()
    fig.savefig(out, format="pdf", metadata=PDF_METADATA)
    return out.getvalue()


def bent_tube(k: int = 30) -> Body:
    """A tapered rod bent in the x–z plane, with one tendon: what Fig. 8 draws for a soft arm."""
    s = np.linspace(0.0, 1.0, k)
    angle = 0.8 * s
    backbone = np.stack([np.sin(angle) / 0.8, np.zeros(k), (1.0 - np.cos(angle)) / 0.8], axis=1) * 0.4
    frames = np.zeros((k, 3, 3))
    frames[:, 0, 0], frames[:, 2, 0] = np.cos(angle), np.sin(angle)  # local x along the centre line
    frames[:, 1, 1] = 1.0
    frames[:, 0, 2], frames[:, 2, 2] = -np.sin(angle), np.cos(angle)
    radius = 0.02 - 0.01 * s
    return Body(backbone, frames, radius, (backbone + radius[:, None] * frames[:, :, 1],), backbone[-1])


def tube_figure(**surface: object) -> Figure:
    """Two axes with a tube each; beside it a plane of 4 × 5 faces, ``plot_surface(**surface)``, or with
    ``faces=colours`` a collection of 20 quadrilaterals with those face colours and no edges."""
    with style():
        fig = Figure(figsize=(3.5, 2.5))
        for c, color in enumerate(("0.55", "#0072B2")):
            ax = fig.add_subplot(1, 2, c + 1, projection="3d")
            draw_body(ax, bent_tube(), color)
            X, Y = np.meshgrid(np.linspace(0, 0.3, 6), np.linspace(0, 0.2, 5))
            Z = 0.05 * X
            if "faces" in surface:
                quads = [np.array([[X[i, j], Y[i, j], Z[i, j]], [X[i, j + 1], Y[i, j + 1], Z[i, j + 1]],
                                   [X[i + 1, j + 1], Y[i + 1, j + 1], Z[i + 1, j + 1]],
                                   [X[i + 1, j], Y[i + 1, j], Z[i + 1, j]]]) for i in range(4) for j in range(5)]
                ax.add_collection3d(Poly3DCollection(quads, facecolors=surface["faces"], edgecolors="none"))
            elif surface:
                ax.plot_surface(X, Y, Z, **surface)
    return fig


def test_tube_faces_are_written_in_the_short_loop_to_the_bytes_of_savefig(monkeypatch: pytest.MonkeyPatch) -> None:
    plain = []
    check = vector._plain_faces
    monkeypatch.setattr(vector, "_plain_faces", lambda *a: plain.append(check(*a)) or plain[-1])
    fig = tube_figure()
    with style():
        ours, theirs = vector.pdf_bytes(fig, PDF_METADATA), stock_pdf(fig)
    assert sum(plain) == 2  # one tube per axes took the short loop
    assert ours == theirs and ours.startswith(b"%PDF-")
    with style():
        assert vector.pdf_bytes(fig, PDF_METADATA) == ours  # and again


@pytest.mark.parametrize("surface, short", [
    ({"color": "C1", "linewidth": 0.5, "edgecolor": "k"}, False),  # stroked edges: matplotlib's loop
    # opaque faces, runs of one colour (grey: the `g` operator), in the short loop
    ({"faces": np.repeat(np.array([[0.1, 0.2, 0.3, 1.0], [0.5, 0.5, 0.5, 1.0], [0.1, 0.2, 0.3, 1.0]]), [7, 6, 7], 0)},
     True),
    ({"color": "C2", "shade": False}, True),  # one colour for every face: written once
    ({"color": "C2", "shade": False, "alpha": 0.0}, False),  # invisible faces: matplotlib's loop (no fill)
])
def test_faces_left_to_matplotlibs_loop_or_in_runs_of_one_colour_give_the_same_bytes(
        surface: dict[str, object], short: bool, monkeypatch: pytest.MonkeyPatch) -> None:
    plain = []
    check = vector._plain_faces
    monkeypatch.setattr(vector, "_plain_faces", lambda *a: plain.append(check(*a)) or plain[-1])
    fig = tube_figure(**surface)
    with style():
        assert vector.pdf_bytes(fig, PDF_METADATA) == stock_pdf(fig)
    assert sum(plain) == 2 + 2 * short  # the tubes, and the other faces where they qualify


def test_line_figures_give_the_bytes_of_savefig() -> None:
    t = np.linspace(0.0, 2.0, 201)
    run = type("Run", (), {"t": t, "u": np.stack([np.sin(t), np.cos(3 * t)], 1), "target_times": np.array([0.0, 1.0]),
                           "energy": t ** 2, "lyapunov": None})()
    for fig in (P.figure_inputs([("p_sati_d", run)]), P.figure_energy([("p_sati_d", run)])):
        with style():
            assert vector.pdf_bytes(fig, PDF_METADATA) == stock_pdf(fig)


def test_the_short_loop_is_used_exactly_where_its_renderer_signature_is() -> None:
    # The short loop follows the renderer that passes hatchcolors to draw_path_collection; a matplotlib without
    # it (the dependency allows older ones) gets savefig's own writer instead of a TypeError in the plot stage.
    from matplotlib.backend_bases import RendererBase

    has = "hatchcolors" in inspect.signature(RendererBase.draw_path_collection).parameters
    assert vector.SHORT_LOOP == has
    fig = Figure(figsize=(2, 2))
    fig.add_subplot().plot([0, 1], [1, 0])
    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(vector, "SHORT_LOOP", False)
        stock = vector.pdf_bytes(fig, PDF_METADATA)
    assert stock == vector.pdf_bytes(fig, PDF_METADATA)  # either writer: the same file

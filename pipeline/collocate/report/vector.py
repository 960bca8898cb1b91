"""The vector PDF of a figure: matplotlib's PDF backend with a shorter loop for many plain filled faces.

Fig. 8's tubes are ``plot_surface`` collections of ≈ 500 quadrilaterals each (≈ 3000 per figure), every face
with its own shade and no edge. matplotlib's PDF renderer cannot reuse one path for them (each face is its
own path), so it falls back to :meth:`matplotlib.backend_bases.RendererBase.draw_path_collection`: per face
a graphics-context copy, a comparison of its nine state groups with the file's and then the face. For such
a collection only the fill colour can change from one face to the next, so :class:`FacetRendererPdf` draws
the first face through that same fallback and then writes, per face, exactly what the fallback writes: the
fill colour when it changed (``rg``/``g`` twice: the fill, then the hatch state that follows a fill, as
:meth:`matplotlib.backends.backend_pdf.GraphicsContextPdf.delta` emits them), the path and its paint operator.
The file's bytes are those of ``savefig(format="pdf")`` (tested on tubes as Fig. 8 draws them, on faces left
to matplotlib's loop and on line figures; the Sec. VII figures are checked by ``benchmarks/bench_plot.py``).
"""

from __future__ import annotations

import inspect
import io
from typing import Any

import numpy as np
from matplotlib.backend_bases import RendererBase
from matplotlib.backends.backend_mixed import MixedModeRenderer
from matplotlib.backends.backend_pdf import FigureCanvasPdf, PdfFile, RendererPdf
from matplotlib.figure import Figure

#: This module as a matplotlib backend (``savefig(..., backend=BACKEND)``): its :class:`FigureCanvas`.
BACKEND = f"module://{__name__}"

#: The short loop follows the renderer it was written and tested against (``draw_path_collection(..., hatchcolors=)``,
#: bytes equal to ``savefig``'s); a matplotlib without that signature (the dependency allows 3.8) gets its own writer.
SHORT_LOOP = "hatchcolors" in inspect.signature(RendererBase.draw_path_collection).parameters


def _plain_faces(gc: Any, paths: Any, all_transforms: Any, offsets: Any, offset_trans: Any, facecolors: Any,
                 edgecolors: Any, linewidths: Any, linestyles: Any, antialiaseds: Any, urls: Any,
                 hatchcolors: Any) -> bool:
    """Whether a collection is many filled faces whose drawing state differs in the fill colour only: no edges,
    no per-face transforms, offsets, line styles, antialiasing, URLs or hatch colours, and one opaque-or-not
    alpha shared by every face (so the PDF's alpha state is the first face's throughout)."""
    fc = np.asarray(facecolors)
    if len(paths) < 2 or len(all_transforms) or len(edgecolors) or gc.get_hatch() is not None \
            or fc.ndim != 2 or fc.shape != (len(paths), 4):
        return False
    if len(offsets) > 1 or any(len(seq) > 1 for seq in (linewidths, linestyles, antialiaseds, urls, hatchcolors)):
        return False
    if len(offsets) and np.any(offset_trans.transform(offsets) != 0.0):
        return False
    return bool(fc[0, 3] > 0.0 and np.all(fc[:, 3] == fc[0, 3]) and all(u is None for u in urls))


class FacetRendererPdf(RendererPdf):
    """matplotlib's PDF renderer; a collection of plain filled faces (:func:`_plain_faces`) is written face by
    face without the fallback's per-face graphics-context work, to the same bytes."""

    def draw_path_collection(self, gc: Any, master_transform: Any, paths: Any, all_transforms: Any, offsets: Any,
                             offset_trans: Any, facecolors: Any, edgecolors: Any, linewidths: Any, linestyles: Any,
                             antialiaseds: Any, urls: Any, offset_position: Any, *, hatchcolors: Any = None) -> None:
        args = (gc, master_transform, paths, all_transforms, offsets, offset_trans, facecolors, edgecolors,
                linewidths, linestyles, antialiaseds, urls, offset_position)
        if not _plain_faces(gc, paths, all_transforms, offsets, offset_trans, facecolors, edgecolors, linewidths,
                            linestyles, antialiaseds, urls, hatchcolors if hatchcolors is not None else []):
            super().draw_path_collection(*args, hatchcolors=hatchcolors)
            return
        fc = np.asarray(facecolors)
        # the first face as the fallback draws it: it sets clip, alpha, line width, ... and the first fill colour
        RendererBase.draw_path_collection(self, gc, master_transform, paths[:1], all_transforms, offsets,
                                          offset_trans, fc[:1], edgecolors, linewidths, linestyles, antialiaseds,
                                          urls, offset_position, hatchcolors=hatchcolors)
        state, out = self.gc, self.file
        paint = state.paint()
        sketch = gc.get_sketch_params()
        for path, rgba in zip(paths[1:], fc[1:]):
            if np.any(state._fillcolor != rgba):
                # GraphicsContextPdf.delta: the new fill colour, then (fill performed) the hatch state's fill colour
                state._fillcolor = rgba
                cmd = state.fillcolor_cmd(rgba)
                out.output(*cmd, *cmd)
            out.writePath(path, master_transform, False, sketch)
            out.output(paint)


class FigureCanvas(FigureCanvasPdf):
    """matplotlib's PDF canvas drawing with :class:`FacetRendererPdf` (for ``savefig(backend=BACKEND)``)."""

    def print_pdf(self, filename: Any, *, bbox_inches_restore: Any = None, metadata: Any = None,
                  **applied: Any) -> None:
        """One page at 72 points per inch, as :meth:`FigureCanvasPdf.print_pdf` writes it (no ``PdfPages``).

        ``applied``: what ``print_figure`` passes every backend outside matplotlib (``dpi``, ``facecolor``,
        ``edgecolor``, ``orientation``) and has already applied to the figure, as the stock PDF canvas ignores it.
        """
        dpi = self.figure.dpi
        self.figure.dpi = 72  # PDF user space: 72 points per inch
        width, height = self.figure.get_size_inches()
        file = PdfFile(filename, metadata=metadata)
        try:
            file.newPage(width, height)
            renderer = MixedModeRenderer(self.figure, width, height, dpi, FacetRendererPdf(file, dpi, height, width),
                                         bbox_inches_restore=bbox_inches_restore)
            self.figure.draw(renderer)
            renderer.finalize()
            file.finalize()
        finally:
            file.close()


def pdf_bytes(fig: Figure, metadata: dict[str, Any]) -> bytes:
    """The vector PDF of ``fig`` with ``metadata`` (the caller's rc context applies)."""
    out = io.BytesIO()
    fig.savefig(out, format="pdf", metadata=metadata, **({"backend": BACKEND} if SHORT_LOOP else {}))
    return out.getvalue()


__all__ = ["BACKEND", "SHORT_LOOP", "FacetRendererPdf", "FigureCanvas", "pdf_bytes"]

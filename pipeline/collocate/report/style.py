"""Look of every figure and animation: fonts, colour-blind-safe palettes, names from the model, laws' titles.

One place decides the colours so that actuator j has the same colour in Fig. 6, Fig. 7 and the animation,
and controller k the same colour in the tip-error, energy and frames figures. Palettes are Paul Tol's
"muted" (nine colours, for actuators and coordinates) and Okabe–Ito (for runs), both distinguishable under
the common colour-vision deficiencies; beyond nine lines the colours repeat with another dash pattern.

Names: a soft model's actuators keep their config names (t1…t6, h1, h2), its coordinates their strain
labels (``act_t1``: a column of Σ⁻¹Φ_a, ``s0_bend_y_P1``: a Legendre column), grouped so that coordinates
of different units never share an axis.
"""

from __future__ import annotations

import io
import re
import struct
import zlib
from pathlib import Path
from typing import Any, Sequence

import matplotlib
import numpy as np
from matplotlib.figure import Figure

from collocate.core.system import System
from collocate.report.vector import pdf_bytes

Array = np.ndarray

#: rcParams used for every figure (8-pt text: legible at column width; DejaVu Sans, which matplotlib ships,
#: so the output does not depend on the fonts of the machine).
STYLE: dict[str, Any] = {
    "font.size": 8, "axes.titlesize": 8, "axes.labelsize": 8, "xtick.labelsize": 8, "ytick.labelsize": 8,
    "legend.fontsize": 8, "figure.titlesize": 8, "lines.linewidth": 1.0, "axes.grid": True, "grid.alpha": 0.3,
    "grid.linewidth": 0.5, "legend.frameon": False, "savefig.bbox": "standard", "svg.hashsalt": "collocate",
    "font.family": "sans-serif", "font.sans-serif": ["DejaVu Sans"], "path.simplify": False,
}
DPI = 300
COLUMN_WIDTH = 3.5
PAGE_WIDTH = 7.0
PNG_METADATA = {"Software": None}
PDF_METADATA = {"CreationDate": None, "ModDate": None, "Producer": None}

#: Paul Tol's muted palette: one colour per actuator / coordinate.
TOL_MUTED: tuple[str, ...] = ("#332288", "#88CCEE", "#44AA99", "#117733", "#999933", "#DDCC77", "#CC6677",
                              "#882255", "#AA4499")
#: Okabe–Ito (without yellow and black): one colour per run (controller).
OKABE_ITO: tuple[str, ...] = ("#0072B2", "#D55E00", "#009E73", "#CC79A7", "#56B4E9", "#E69F00")
DASHES: tuple[str, ...] = ("-", "--", "-.", ":")

#: Display name of each shipped law, with the paper's equation and the coordinates it acts in.
LAW_TITLES: dict[str, str] = {
    "p_sati_d": "P-satI-D (24) in y", "pd_plus": "PD+ (23) in y", "pd_plus_q": "PD+ (25) in q",
    "open_loop": "open loop",
}


def style() -> Any:
    """Context manager applying :data:`STYLE`."""
    return matplotlib.rc_context(STYLE)


def safe_name(label: str) -> str:
    """``label`` with characters other than letters, digits, ``-`` and ``_`` replaced by ``_`` (file names)."""
    return re.sub(r"[^A-Za-z0-9_-]", "_", label)


def law_title(label: str) -> str:
    """The title of a run: the law's name and equation for a shipped law, the label itself otherwise."""
    return LAW_TITLES.get(label, label)


def line_style(j: int) -> tuple[str, str]:
    """(colour, dash) of line j of a group: Tol muted, then the same colours dashed."""
    return TOL_MUTED[j % len(TOL_MUTED)], DASHES[(j // len(TOL_MUTED)) % len(DASHES)]


def run_color(k: int) -> str:
    """Colour of run (controller) k."""
    return OKABE_ITO[k % len(OKABE_ITO)]


#: zlib level of the PNGs' pixel data: 3 is ≈ 30 % faster to deflate than zlib's default 6 (Sec. VII figures, unfiltered
#: RGB: 1.18 MB against 1.06 MB).
PNG_COMPRESS_LEVEL = 3


def _png_chunk(kind: bytes, data: bytes) -> bytes:
    """One PNG chunk: length, type, data, CRC-32 of type and data (PNG spec, sec. 5.3)."""
    return struct.pack(">I", len(data)) + kind + data + struct.pack(">I", zlib.crc32(kind + data))


def encode_png(rgba: Array, dpi: int = DPI) -> bytes:
    """A PNG of the 8-bit image ``rgba`` (h, w, 4), as RGB when every pixel is opaque, else RGBA; ``dpi`` in
    its pHYs chunk (pixels per metre), no time or text chunks.

    Every row has filter type 0 (none) and the data is deflated at :data:`PNG_COMPRESS_LEVEL`. A figure is
    large flat areas and thin lines, which deflate finds as repeats without a filter; Pillow's adaptive
    per-row filter choice took ≈ 60 % of its encoding time and gave larger files (Sec. VII figures, CPU s
    for 4 figures: 0.19 against 0.08; 1.21 MB against 1.18 MB). Lossless: the pixels are the input's. The rows are
    deflated from their own buffer (no copy of the ≈ 6 MB raster: ≈ 2 ms of ≈ 45 ms per Sec. VII figure).
    """
    h, w, _ = rgba.shape
    opaque = bool(rgba[:, :, 3].min() == 255)
    channels = 3 if opaque else 4
    rows = np.zeros((h, 1 + w * channels), dtype=np.uint8)  # column 0: each row's filter type, 0
    rows[:, 1:].reshape(h, w, channels)[...] = rgba[:, :, :channels]
    ihdr = struct.pack(">IIBBBBB", w, h, 8, 2 if opaque else 6, 0, 0, 0)  # 8 bits, RGB | RGBA, no interlace
    ppm = int(dpi / 0.0254 + 0.5)  # pixels per metre, as Pillow and matplotlib write it
    return b"".join((b"\x89PNG\r\n\x1a\n", _png_chunk(b"IHDR", ihdr),
                     _png_chunk(b"pHYs", struct.pack(">IIB", ppm, ppm, 1)),
                     _png_chunk(b"IDAT", zlib.compress(rows, PNG_COMPRESS_LEVEL)), _png_chunk(b"IEND", b"")))


def png_bytes(fig: Figure, dpi: int = DPI) -> bytes:
    """The ``dpi`` Agg raster of ``fig`` as PNG, without timestamps: matplotlib's pixels (its raw RGBA
    buffer), encoded by :func:`encode_png` (RGB when every pixel is opaque: a figure's white background)."""
    raw = io.BytesIO()
    with style():
        fig.savefig(raw, dpi=dpi, format="rgba")
    buf = raw.getbuffer()
    # Agg's canvas is int(size in inches × dpi) pixels each way (matplotlib's RendererAgg)
    width, height = int(fig.get_figwidth() * dpi), int(fig.get_figheight() * dpi)
    if width * height * 4 != len(buf):  # pragma: no cover - a canvas of another size: matplotlib's own PNG
        out = io.BytesIO()
        with style():
            fig.savefig(out, dpi=dpi, format="png", metadata=PNG_METADATA)
        return out.getvalue()
    return encode_png(np.frombuffer(buf, dtype=np.uint8).reshape(height, width, 4), dpi)


def figure_bytes(fig: Figure, dpi: int = DPI) -> tuple[bytes, bytes]:
    """The ``(PNG, PDF)`` bytes of ``fig``: a ``dpi`` raster (:func:`png_bytes`) and a vector PDF, both
    without timestamps (:func:`collocate.report.vector.pdf_bytes`: the bytes of matplotlib's ``savefig``, with
    Fig. 8's thousands of shaded faces written in a shorter loop)."""
    with style():
        pdf = pdf_bytes(fig, PDF_METADATA)
    return png_bytes(fig, dpi), pdf


def save_figure(fig: Figure, stem: str | Path, dpi: int = DPI) -> tuple[Path, Path]:
    """Write ``stem.png`` (``dpi``, Agg) and ``stem.pdf`` (vector) without timestamps; returns both paths."""
    stem = Path(stem)
    stem.parent.mkdir(parents=True, exist_ok=True)
    png, pdf = stem.with_suffix(".png"), stem.with_suffix(".pdf")
    for path, data in zip((png, pdf), figure_bytes(fig, dpi)):
        path.write_bytes(data)
    return png, pdf


def input_names(system: System | None, m: int) -> list[str]:
    """Names of the m inputs: the soft model's actuator names, else u1…um."""
    rod = None if system is None else (system.extras or {}).get("rod")
    if rod is not None:
        names = [str(a.name) for a in rod().actuators]
        if len(names) == m:
            return names
    return [f"u{j + 1}" for j in range(m)]


_ANGULAR = ("torsion", "bend_y", "bend_z")
_LINEAR = ("stretch", "shear_y", "shear_z")


#: A unit for every coordinate of a group (one string), or one per coordinate (:mod:`collocate.report.units`).
UnitSpec = str | Sequence[str]


def per_line(units: UnitSpec, k: int) -> tuple[str, ...]:
    """``units`` as one string per line (a single string, or a one-element list, applies to all k)."""
    if isinstance(units, str):
        return (units,) * k
    out = tuple(str(u) for u in units)
    return out * k if len(out) == 1 and k != 1 else out


def axis_label(symbol: str, units: Sequence[str]) -> str:
    """``symbol (unit)`` when the lines share one unit; with mixed units each line's legend entry names its
    own, so the axis says so."""
    return f"{symbol} ({units[0]})" if len(set(units)) == 1 else f"{symbol} (see legend)"


def line_labels(names: Sequence[str], units: Sequence[str]) -> list[str]:
    """Legend entries: the names alone when the units agree (the axis carries the unit), else ``name (unit)``."""
    if len(set(units)) <= 1:
        return list(names)
    return [f"{name} ({unit})" for name, unit in zip(names, units)]


def coordinate_groups(coordinates: Sequence[str], q_unit: UnitSpec,
                      u_unit: UnitSpec) -> list[tuple[str, tuple[str, ...], list[int]]]:
    """Coordinates split into groups of one kind each: (title, unit of each member, indices).

    A GVS model's coordinates are strain-basis columns (:mod:`collocate.soft.bases`): ``act_<name>`` columns
    of Σ⁻¹Φ_a(X, q*) (ξ = Σ⁻¹Φ_a q, so q has the units of the input, ``u_unit``; the j-th such column the
    unit of input j when one is given per input), and basis columns ``s<k>_<mode>_...`` of an angular strain
    (1/m) or a linear one (dimensionless). Any other coordinate is in its ``q_unit`` (one for all, or one per
    coordinate: the experiment's units, e.g. m and rad of a cart-pole, then labelled per line).
    """
    q_units = per_line(q_unit, len(coordinates))
    n_act = sum(1 for name in coordinates if name.startswith("act_"))
    u_units = per_line(u_unit, n_act) if n_act else ()
    if len(u_units) != n_act:
        u_units = (u_units[0] if u_units else "N",) * n_act
    groups: dict[str, tuple[list[str], list[int]]] = {}
    j_act = 0
    for i, name in enumerate(coordinates):
        mode = next((md for md in _ANGULAR + _LINEAR if f"_{md}_" in f"_{name}_"), None)
        if name.startswith("act_"):
            key, unit = "tendon-derived (Σ⁻¹Φ_a)", u_units[j_act]
            j_act += 1
        elif mode in _ANGULAR:
            key, unit = "angular strain basis (Φ_u)", "1/m"
        elif mode in _LINEAR:
            key, unit = "linear strain basis (Φ_u)", "1"
        else:
            key, unit = "q", q_units[i]
        units, idx = groups.setdefault(key, ([], []))
        units.append(unit)
        idx.append(i)
    return [(key, tuple(units), idx) for key, (units, idx) in groups.items()]


def short_coordinate(name: str) -> str:
    """A legend label of a coordinate: ``act_t1`` → ``t1``, ``s0_bend_y_P1`` → ``bend_y P1``."""
    if name.startswith("act_"):
        return name[4:]
    return re.sub(r"^s\d+_", "", name).replace("_P", " P")

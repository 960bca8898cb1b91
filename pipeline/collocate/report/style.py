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
from pathlib import Path
from typing import Any, Sequence

import matplotlib
import numpy as np
from matplotlib.figure import Figure
from PIL import Image

from collocate.core.system import System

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


#: zlib level of the PNGs: 3 is ≈ 30 % faster to encode than PIL's default 6 and, the opaque figures stored
#: as RGB, still smaller than matplotlib's RGBA at level 6 (Sec. VII figures: 2.06 MB against 2.16 MB).
PNG_COMPRESS_LEVEL = 3


def png_bytes(fig: Figure, dpi: int = DPI) -> bytes:
    """The ``dpi`` Agg raster of ``fig`` as PNG, without timestamps: matplotlib's pixels (its raw RGBA
    buffer), encoded by Pillow as RGB when every pixel is opaque (a figure's white background), else RGBA."""
    raw = io.BytesIO()
    with style():
        fig.savefig(raw, dpi=dpi, format="rgba")
    buf = raw.getvalue()
    # Agg's canvas is int(size in inches × dpi) pixels each way (matplotlib's RendererAgg)
    width, height = int(fig.get_figwidth() * dpi), int(fig.get_figheight() * dpi)
    if width * height * 4 != len(buf):  # pragma: no cover - a canvas of another size: matplotlib's own PNG
        out = io.BytesIO()
        with style():
            fig.savefig(out, dpi=dpi, format="png", metadata=PNG_METADATA)
        return out.getvalue()
    image = Image.frombuffer("RGBA", (width, height), buf, "raw", "RGBA", 0, 1)
    if np.frombuffer(buf, dtype=np.uint8)[3::4].min() == 255:
        image = image.convert("RGB")
    out = io.BytesIO()
    image.save(out, format="png", dpi=(dpi, dpi), compress_level=PNG_COMPRESS_LEVEL)
    return out.getvalue()


def figure_bytes(fig: Figure, dpi: int = DPI) -> tuple[bytes, bytes]:
    """The ``(PNG, PDF)`` bytes of ``fig``: a ``dpi`` raster (:func:`png_bytes`) and a vector PDF, both
    without timestamps."""
    pdf = io.BytesIO()
    with style():
        fig.savefig(pdf, format="pdf", metadata=PDF_METADATA)
    return png_bytes(fig, dpi), pdf.getvalue()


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

"""Lines decimated to what the pixel columns of a figure can show, keeping every extremum (M4 envelope).

A polyline with more points than its figure has pixel columns draws, in each column, one vertical stroke
from the column's lowest to its highest value, joined to its neighbours at the column's first and last
point. Keeping, per column, only those four samples — the first, the last, the minimum and the maximum
(in their original order) — therefore draws the same pixels: every extremum, every step (a jump between
columns joins two kept samples, the last of one column and the first of the next; one inside a column is
that column's vertical stroke) and every saturation plateau (a run of equal values keeps its ends in each
column). The columns are bins of equal width over the line's own x range,
as many as the figure is wide at the resolution it is saved in (the figure's width bounds the axes' width,
so a bin is never wider than a pixel); a line that already has no more than four points per column, or
whose x is not non-decreasing and finite, is returned unchanged. Non-finite values (NaN masks a zero on a
log axis) break the line: a run of them is kept by its ends, so the gaps stay where they were.
"""

from __future__ import annotations

import math

import numpy as np

Array = np.ndarray

#: Samples an M4 column keeps: its first, minimum, maximum and last.
PER_COLUMN = 4


def pixel_columns(width_in: float, dpi: float) -> int:
    """Pixel columns of a figure ``width_in`` inches wide saved at ``dpi`` (an upper bound of an axes')."""
    return max(1, math.ceil(width_in * dpi))


def column_envelope(x: Array, y: Array, columns: int) -> Array:
    """Indices (sorted) of the samples of ``y(x)`` that draw the same pixels in ``columns`` columns.

    Parameters
    ----------
    x : (k,) array
        Abscissae, non-decreasing and finite (else every index is returned).
    y : (k,) array
        Ordinates; non-finite values break the line (kept by the ends of each run of them).
    columns : int
        Pixel columns over [x[0], x[-1]] (:func:`pixel_columns`).

    Returns
    -------
    (k',) int array
        Increasing indices, the first and last sample included; all k when k ≤ 4 · columns.
    """
    x = np.asarray(x, dtype=float)
    y = np.asarray(y, dtype=float)
    k = x.size
    span = float(x[-1] - x[0]) if k else 0.0
    if k <= PER_COLUMN * columns or not np.isfinite(span) or span <= 0.0 or not np.all(np.isfinite(x)) \
            or np.any(np.diff(x) < 0.0):
        return np.arange(k)
    column = np.minimum(((x - x[0]) * (columns / span)).astype(np.int64), columns - 1)
    finite = np.isfinite(y)
    # groups: the samples of one column, split where the line breaks (finite ↔ non-finite)
    change = np.ones(k, dtype=bool)
    change[1:] = (column[1:] != column[:-1]) | (finite[1:] != finite[:-1])
    first = np.flatnonzero(change)
    last = np.append(first[1:], k) - 1
    group = np.cumsum(change) - 1
    # sorted by (group, y), stable: a group's minimum is its first entry, its maximum its last
    order = np.lexsort((np.where(finite, y, 0.0), group))
    keep = np.zeros(k, dtype=bool)
    keep[first] = keep[last] = True
    finite_group = finite[first]
    keep[order[first[finite_group]]] = True
    keep[order[last[finite_group]]] = True
    return np.flatnonzero(keep)


def decimate(x: Array, y: Array, columns: int) -> tuple[Array, Array]:
    """``(x, y)`` reduced to :func:`column_envelope`'s samples (the arrays themselves when nothing is dropped)."""
    idx = column_envelope(x, y, columns)
    if idx.size == np.size(x):
        return x, y
    return np.asarray(x)[idx], np.asarray(y)[idx]


__all__ = ["PER_COLUMN", "column_envelope", "decimate", "pixel_columns"]

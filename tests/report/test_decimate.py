"""Lines decimated to the pixel columns (collocate.report.decimate): property tests that the decimated polyline
draws the same vertical extent in every pixel column (so it stays within a pixel's height of the original
everywhere), keeps the extremes, the ends, steps, plateaus and the gaps of non-finite values; and that the
figures use it on a dense run while short lines are drawn as they are."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp

from collocate.report.decimate import PER_COLUMN, column_envelope, decimate, pixel_columns
from collocate.report.plots import figure_inputs
from collocate.report.style import DPI, PAGE_WIDTH


def columns_of(x: np.ndarray, columns: int) -> np.ndarray:
    """The pixel column of each x, as the decimator bins them (equal widths over [x0, x_end])."""
    return np.minimum(((x - x[0]) * (columns / (x[-1] - x[0]))).astype(int), columns - 1)


@st.composite
def lines(draw: st.DrawFn) -> tuple[np.ndarray, np.ndarray, int]:
    k = draw(st.integers(2, 2500))
    steps = draw(hnp.arrays(float, k - 1, elements=st.floats(1e-3, 1.0)))
    x = np.concatenate([[draw(st.floats(-10.0, 10.0))], steps]).cumsum()
    y = draw(hnp.arrays(float, k, elements=st.floats(-1e6, 1e6)))
    if draw(st.booleans()):  # plateaus and steps, as saturated inputs draw them
        y = np.round(y / 2e5) * 2e5
    return x, y, draw(st.integers(1, 300))


def pixel_rows(y: np.ndarray, rows: int = 1000) -> float:
    """Height of one pixel of an axis holding ``y`` in ``rows`` pixel rows."""
    fin = y[np.isfinite(y)]
    return max(float(np.ptp(fin)) / rows, 1e-300) if fin.size else 1.0


@settings(max_examples=150, deadline=None)
@given(lines())
def test_every_pixel_column_keeps_its_vertical_extent_and_the_polyline_stays_within_it(line) -> None:
    x, y, columns = line
    idx = column_envelope(x, y, columns)
    assert idx[0] == 0 and idx[-1] == x.size - 1 and np.all(np.diff(idx) > 0)  # a subsequence with its ends
    if x.size <= PER_COLUMN * columns:
        assert idx.size == x.size  # nothing to gain: drawn as it is
        return
    col = columns_of(x, columns)
    assert idx.size <= PER_COLUMN * columns
    # each column draws the same stroke: its lowest and highest value, exactly
    for c in np.unique(col):
        orig, kept = y[col == c], y[idx][col[idx] == c]
        assert kept.min() == orig.min() and kept.max() == orig.max()
    # the extremes of the whole line
    assert y[idx].max() == y.max() and y[idx].min() == y.min()
    # the decimated polyline, read at every original abscissa, lies within a pixel of that column's extent
    xd, yd = decimate(x, y, columns)
    at = np.interp(x, xd, yd)
    lo = np.array([y[col == c].min() for c in col])
    hi = np.array([y[col == c].max() for c in col])
    px = pixel_rows(y)
    # between two columns the polyline is the original segment joining them (both its ends are kept)
    assert np.all((at >= np.minimum(lo, np.roll(lo, -1)) - px) & (at <= np.maximum(hi, np.roll(hi, 1)) + px))


@settings(max_examples=100, deadline=None)
@given(lines())
def test_gaps_of_non_finite_values_stay_where_they_were(line) -> None:
    x, y, columns = line
    y = y.copy()
    y[::7] = np.nan  # e.g. a zero tip error masked on a log axis
    idx = column_envelope(x, y, columns)
    finite = np.isfinite(y)
    # every finite run of the original keeps its first and last sample, and no run is joined to another
    edges = np.flatnonzero(np.diff(np.r_[False, finite, False].astype(int)))
    for start, stop in zip(edges[::2], edges[1::2] - 1):
        assert start in idx and stop in idx
        inside = idx[(idx >= start) & (idx <= stop)]
        assert np.all(finite[inside])
    kept = finite[idx]
    assert np.count_nonzero(np.diff(kept.astype(int)) != 0) == np.count_nonzero(np.diff(finite.astype(int)) != 0)


def test_a_short_line_is_returned_as_it_is_and_bad_abscissae_are_not_touched() -> None:
    x = np.linspace(0.0, 6.0, 601)
    y = np.sin(x)
    assert decimate(x, y, 2100)[1] is y
    xs = x[::-1].copy()
    assert column_envelope(xs, np.sin(xs), 10).size == xs.size  # not non-decreasing
    assert pixel_columns(PAGE_WIDTH, DPI) == 2100


def test_fig6_of_a_dense_run_draws_at_most_four_points_per_pixel_column_with_its_peaks() -> None:
    t = np.linspace(0.0, 6.0, 60_001)
    u = np.stack([np.clip(150 * np.sin(7 * t) + 5 * np.sin(911 * t), 0.0, 120.0), 40 * (t > 2.0)], axis=1)
    fig = figure_inputs([("p_sati_d", SimpleNamespace(t=t, u=u, target_times=np.array([0.0, 2.0, 4.0])))])
    lines = [ln for ln in fig.axes[0].get_lines() if len(ln.get_xdata()) > 2]
    assert len(lines) == 2
    for j, ln in enumerate(lines):
        xd, yd = np.asarray(ln.get_xdata()), np.asarray(ln.get_ydata())
        assert xd.size <= PER_COLUMN * pixel_columns(PAGE_WIDTH, DPI) < t.size
        assert (xd[0], xd[-1]) == (t[0], t[-1]) and yd.max() == u[:, j].max() and yd.min() == u[:, j].min()
    # the step at t = 2 s stays a step: 0 up to its pixel column and 40 from it on (one column is 6 s / 2100)
    xd, yd = np.asarray(lines[1].get_xdata()), np.asarray(lines[1].get_ydata())
    width = 6.0 / pixel_columns(PAGE_WIDTH, DPI)
    assert np.all(yd[xd < 2.0 - width] == 0.0) and np.all(yd[xd > 2.0 + width] == 40.0)
    assert xd[yd == 0.0].max() >= 2.0 - width and xd[yd == 40.0].min() <= 2.0 + width

"""The plot data of a simulation as small CSV tables (dvc's ``plots:``, any spreadsheet): one row per output
time, one column per run (controller label), so a dvc plot definition names the controllers as its ``y``.

* ``tip_error.csv``: ‖p_tip(t) − p_tip(eq(θ_ad))‖₂ (m), the tip error against the equilibrium with the
  active target's θ_ad (empty cells for a model without a tip);
* ``theta_a.csv``: ‖θ_a(t) − θ_ad(t)‖₂ (units of θ_a), the error of the actuation coordinates;
* ``inputs.csv``: max_j |u_j(t)| (units of u), the largest input at each time.

Cells are empty after the end of a run that stopped early; numbers have 9 significant digits, so equal runs
give equal bytes.
"""

from __future__ import annotations

from typing import Any, Sequence

import numpy as np

from collocate.control.contract import Schedule
from collocate.core.system import System
from collocate.sim.metrics import tip_errors

Array = np.ndarray

#: The tables :func:`plot_tables` writes, by file name.
TABLES: tuple[str, ...] = ("tip_error.csv", "theta_a.csv", "inputs.csv")


def _cell(v: float) -> str:
    return f"{v:.9g}" if np.isfinite(v) else ""


def _table(t: Array, columns: Sequence[tuple[str, Array | None]]) -> str:
    """CSV text: ``t`` and each column (shorter columns, or None, padded with empty cells)."""
    lines = [",".join(["t", *(name for name, _ in columns)])]
    for i, ti in enumerate(t):
        cells = [_cell(float(ti))]
        for _, col in columns:
            cells.append(_cell(float(col[i])) if col is not None and i < len(col) else "")
        lines.append(",".join(cells))
    return "\n".join(lines) + "\n"


def plot_tables(runs: Sequence[tuple[str, Any]], schedule: Schedule, system: System | None) -> dict[str, str]:
    """The CSV tables of :data:`TABLES` for the runs ``(label, SimResult)`` of one simulation."""
    t = max((np.asarray(r.t, dtype=float) for _, r in runs), key=len)
    tip, theta, inputs = [], [], []
    for label, r in runs:
        errs = tip_errors(r, schedule, system)
        tip.append((label, None if errs is None else errs["equilibrium"]))
        theta.append((label, np.linalg.norm(np.asarray(r.theta_a, float) - np.asarray(r.theta_a_target, float), axis=1)))
        inputs.append((label, np.max(np.abs(np.asarray(r.u, dtype=float)), axis=1)))
    return dict(zip(TABLES, (_table(t, tip), _table(t, theta), _table(t, inputs))))


__all__ = ["TABLES", "plot_tables"]

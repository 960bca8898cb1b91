"""``collocate sweep-report DIR``: the metrics of every job of a sweep in one table and one figure.

A sweep folder (``outputs/multirun``) holds one folder per job, named by its overrides
(``controller.k_p=1000,controller=p_sati_d``), each with ``simulate.h5`` and ``metrics.json``. Every
simulated run of every job becomes a row: the job, the run (controller label), the value of each swept
key, status and the summary metrics: both tip errors (against eq(θ_ad) and against the requested q_d),
and, on the row of the job's selected controller (the one the gains stage certified), the slowest
quasi-static integral rate of (24) over the targets (``slowest_rate``, 1/s, from ``gains.h5``) and the
crossing times per window (``crossing_eq`` / ``crossing_req``: s after each step at which its tip error
falls below the first baseline's for good, against either reference; "—" never within the window).
"""

from __future__ import annotations

import csv
import io
import json
import math
from pathlib import Path
from typing import Any, Mapping, Sequence

import numpy as np
import yaml

from collocate.artifacts.schema import read_artifact
from collocate.report.text import printable

SUMMARY_KEYS = ("tip_error_ss_mean", "theta_error_ss_mean", "tip_error_ss_requested_mean", "u_peak", "t_reached")
#: Columns of the selected controller's row only (None on baselines' rows): see the module docstring.
JOB_KEYS = ("slowest_rate", "crossing_eq", "crossing_req")


def _lookup(config: Mapping[str, Any], dotted: str) -> Any:
    node: Any = config
    for part in dotted.split("."):
        if not isinstance(node, Mapping) or part not in node:
            return None
        node = node[part]
    return node


def _overrides(job: str) -> dict[str, str]:
    """``{key: raw value}`` of a job folder's name ``k1=v1,k2=v2`` (a part without '=' continues the
    previous value: list values contain commas)."""
    out: dict[str, str] = {}
    last = None
    for part in job.split(","):
        if "=" in part:
            last, value = part.split("=", 1)
            out[last] = value
        elif last is not None:
            out[last] += "," + part
    return out


def _slowest_rate(job_dir: Path) -> float | None:
    """min over targets of the slowest quasi-static integral rate (1/s) stored by the job's gains stage;
    None without ``gains.h5`` or rates (not P-satI-D)."""
    path = job_dir / "gains.h5"
    if not path.is_file():
        return None
    rates = read_artifact(path, stage="gains").data.get("integral_rates")
    if rates is None or not np.size(rates) or not np.all(np.isfinite(rates)):
        return None
    return float(np.min(rates))


def _crossing(met: Mapping[str, Any], ref: str) -> str | None:
    """The crossing times (s after each step) against the first baseline, per window joined by "/"
    ("—": not below it by the window's end); None when the run stores none."""
    crossing = met.get("crossing") or {}
    if not crossing:
        return None
    per_window = crossing[sorted(crossing)[0]]
    vals = [per_window[w].get(ref) for w in sorted(per_window)]
    return "/".join("—" if v is None or not math.isfinite(v) else f"{v:.3g}" for v in vals)


def collect(sweep_dir: Path) -> tuple[list[dict[str, Any]], list[str]]:
    """Rows of the report and the swept keys (those whose value differs between jobs), from every job
    folder with a ``simulate.h5``. A swept number is read back from the job's stored config; a config
    group choice (``controller=p_sati_d``) is shown by its option name."""
    rows: list[dict[str, Any]] = []
    seen: dict[str, set[str]] = {}
    for sim in sorted(sweep_dir.glob("*/simulate.h5")):
        job = sim.parent.name
        art = read_artifact(sim, stage="simulate")
        config = yaml.safe_load(art.config) or {}
        params: dict[str, Any] = {}
        for key, raw in _overrides(job).items():
            value = _lookup(config, key)
            params[key] = raw if value is None or isinstance(value, (Mapping, list)) else value
            seen.setdefault(key, set()).add(raw)
        slowest = _slowest_rate(sim.parent)
        for i, label in enumerate(art.data["labels"]):
            met = json.loads(art.data["runs"][label]["metrics_json"])
            row: dict[str, Any] = {"job": job, "run": label, "status": met["status"], **params}
            row.update({k: met["summary"].get(k) for k in SUMMARY_KEYS})
            if i == 0:  # the selected controller: certified by the gains stage, crossing stored on it
                row.update(slowest_rate=slowest, crossing_eq=_crossing(met, "equilibrium"),
                           crossing_req=_crossing(met, "requested"))
            rows.append(row)
    keys = sorted(k for k, values in seen.items() if len(values) > 1)
    return rows, keys


def to_csv(rows: Sequence[Mapping[str, Any]], keys: Sequence[str]) -> str:
    """CSV text of the rows (columns: job, controller, swept keys, status, summary metrics)."""
    columns = ["job", "run", *keys, "status", *SUMMARY_KEYS, *JOB_KEYS]
    buf = io.StringIO()
    writer = csv.DictWriter(buf, fieldnames=columns, extrasaction="ignore", lineterminator="\n")
    writer.writeheader()
    for row in rows:
        writer.writerow({c: row.get(c) for c in columns})
    return buf.getvalue()


def to_table(rows: Sequence[Mapping[str, Any]], keys: Sequence[str]) -> str:
    """Fixed-width text table for stdout (cells from job folders and artifacts escaped by ``printable``)."""
    columns = ["run", *map(printable, keys), "status", "tip_error_ss_mean", "tip_error_ss_requested_mean",
               "theta_error_ss_mean", "u_peak", *JOB_KEYS]

    def cell(v: Any) -> str:
        return f"{v:.3g}" if isinstance(v, float) else ("—" if v is None else printable(v))

    cells = [[cell(r.get(c)) for c in ["run", *keys, *columns[1 + len(keys):]]] for r in rows]
    widths = [max(len(c), *(len(row[i]) for row in cells)) if cells else len(c) for i, c in enumerate(columns)]
    lines = ["  ".join(c.ljust(w) for c, w in zip(columns, widths))]
    lines += ["  ".join(v.ljust(w) for v, w in zip(row, widths)) for row in cells]
    return "\n".join(lines)


def numeric_key(rows: Sequence[Mapping[str, Any]], keys: Sequence[str]) -> str | None:
    """The first swept key whose values are all numbers (the x axis of the sweep plot)."""
    for k in keys:
        values = [r.get(k) for r in rows]
        if values and all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in values):
            return k
    return None

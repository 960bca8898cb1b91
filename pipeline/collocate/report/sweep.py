"""``collocate sweep-report DIR``: the metrics of every job of a sweep in one table and one figure.

A sweep folder (``outputs/multirun``) holds one folder per job, named by its overrides
(``controller.k_p=1000,controller=p_sati_d``), each with ``simulate.h5`` and ``metrics.json``. Every
simulated run of every job becomes a row: the job, the run (controller label), the value of each swept
key, status and the summary metrics: both tip errors (against eq(θ_ad) and against the requested q_d),
and, on the row of the job's selected controller (the one the gains stage certified), the slowest
quasi-static integral rate of (24) over the targets (``slowest_rate``, 1/s, from ``gains.h5``) and the
crossing times per window (``crossing_eq`` / ``crossing_req``: s after each step at which its tip error
falls below the first baseline's for good, against either reference; "—" never within the window).

A folder holds one sweep: every job of a hydra sweep overrides the same keys (its folder name is hydra's
``override_dirname``), so jobs overriding different sets of keys come from different sweeps and are refused
(:class:`SweepError`) instead of being mixed into one table. The plot's default metric is the one the
system kind has: the tip error for soft models, ‖θ̃_a‖ for rigid ones (no tip). Its series are the selected
controller's rows per controller and the baselines' rows as their own series ("<label> (baseline)"): a
baseline does not depend on the selected controller's settings, so it is not tagged with their values.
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

class SweepError(ValueError):
    """A sweep folder that cannot be reported as one sweep, or an axis key it does not have (exit 2)."""


SUMMARY_KEYS = ("tip_error_ss_mean", "theta_error_ss_mean", "tip_error_ss_requested_mean", "u_peak", "t_reached")
#: Columns of the selected controller's row only (None on baselines' rows): see the module docstring.
JOB_KEYS = ("slowest_rate", "crossing_eq", "crossing_req")
#: The metrics the plot can show (``--y``), and the unit of each: a key of the job's axis units or a fixed one.
PLOT_METRICS: Mapping[str, str] = {
    "tip_error_ss_mean": "m", "tip_error_ss_requested_mean": "m", "theta_error_ss_mean": "theta",
    "u_peak": "u", "t_reached": "s", "slowest_rate": "1/s",
}
#: Axis units when the system's ``experiment.units`` and ``plot.units`` name none (those of the plot stage).
DEFAULT_UNITS: Mapping[str, str] = {"theta": "m", "q": "model units", "u": "N"}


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
    sims = sorted(sweep_dir.glob("*/simulate.h5"))
    _refuse_mixed_sweeps(sweep_dir, [sim.parent.name for sim in sims])
    for sim in sims:
        job = sim.parent.name
        art = read_artifact(sim, stage="simulate")
        config = yaml.safe_load(art.config) or {}
        units = _units(config)
        params: dict[str, Any] = {}
        for key, raw in _overrides(job).items():
            value = _lookup(config, key)
            params[key] = raw if value is None or isinstance(value, (Mapping, list)) else value
            seen.setdefault(key, set()).add(raw)
        slowest = _slowest_rate(sim.parent)
        for i, label in enumerate(art.data["labels"]):
            met = json.loads(art.data["runs"][label]["metrics_json"])
            row: dict[str, Any] = {"job": job, "run": label, "status": met["status"], **params,
                                   "baseline": i > 0, "units": units}
            row.update({k: met["summary"].get(k) for k in SUMMARY_KEYS})
            if i == 0:  # the selected controller: certified by the gains stage, crossing stored on it
                row.update(slowest_rate=slowest, crossing_eq=_crossing(met, "equilibrium"),
                           crossing_req=_crossing(met, "requested"))
            rows.append(row)
    keys = sorted(k for k, values in seen.items() if len(values) > 1)
    return rows, keys


def _refuse_mixed_sweeps(sweep_dir: Path, jobs: Sequence[str]) -> None:
    """Raise :class:`SweepError` when the job folders override different sets of keys (several sweeps)."""
    by_keys: dict[tuple[str, ...], list[str]] = {}
    for job in jobs:
        by_keys.setdefault(tuple(sorted(_overrides(job))), []).append(job)
    if len(by_keys) > 1:
        parts = "; ".join(f"{len(js)} job(s) overriding {', '.join(k) or 'nothing'} (e.g. {js[0]})"
                          for k, js in sorted(by_keys.items()))
        raise SweepError(f"{sweep_dir}: holds {len(by_keys)} sweeps: {parts}; report each from its own folder "
                         "(hydra.sweep.dir=DIR gives a sweep its own)")


def _units(config: Mapping[str, Any]) -> dict[str, str]:
    """Axis units of a job: the system's ``experiment.units`` and ``plot.units`` over :data:`DEFAULT_UNITS`."""
    experiment = (config.get("system") or {}).get("experiment") or {}
    plot = config.get("plot") or {}
    merged = {**DEFAULT_UNITS, **(experiment.get("units") or {}), **(plot.get("units") or {})}
    return {k: str(v) for k, v in merged.items()}


def _number(v: Any) -> float | None:
    """``v`` as a finite float, else None (None, NaN, a string, a bool)."""
    if isinstance(v, bool) or not isinstance(v, (int, float)):
        return None
    return float(v) if math.isfinite(v) else None


def metric_unit(rows: Sequence[Mapping[str, Any]], metric: str) -> str:
    """The unit of a :data:`PLOT_METRICS` metric over the rows ("mixed" when the jobs disagree)."""
    unit = PLOT_METRICS[metric]
    found = {str((r.get("units") or DEFAULT_UNITS).get(unit, unit)) if unit in DEFAULT_UNITS else unit for r in rows}
    return found.pop() if len(found) == 1 else "mixed"


def default_metric(rows: Sequence[Mapping[str, Any]]) -> str:
    """The plot's metric for this system kind: the tip error where the runs have a tip (soft models), else
    ‖θ̃_a‖ (rigid systems: no tip)."""
    if any(_number(r.get("tip_error_ss_mean")) is not None for r in rows):
        return "tip_error_ss_mean"
    return "theta_error_ss_mean"


def plot_axes(rows: Sequence[Mapping[str, Any]], keys: Sequence[str], x: str | None,
              y: str | None) -> tuple[str | None, str]:
    """The (x, y) of the sweep plot: the requested ones, checked, or the defaults (:func:`numeric_key`,
    :func:`default_metric`); x is None when no swept key is numeric.

    Raises
    ------
    SweepError
        ``x`` is not a numeric swept key, ``y`` not a metric of :data:`PLOT_METRICS`, or no row has a value of ``y``.
    """
    numeric = [k for k in keys if numeric_key(rows, [k]) == k]
    if x is not None and x not in numeric:
        raise SweepError(f"--x {x}: not a numeric swept key of this sweep; choose one of "
                         f"{', '.join(numeric) or '(none: no swept key is numeric)'}")
    if y is not None and y not in PLOT_METRICS:
        raise SweepError(f"--y {y}: unknown metric; choose one of {', '.join(PLOT_METRICS)}")
    y = y or default_metric(rows)
    if not any(_number(r.get(y)) is not None for r in rows):
        have = [m for m in PLOT_METRICS if any(_number(r.get(m)) is not None for r in rows)]
        raise SweepError(f"--y {y}: no run of this sweep has a value of it; choose one of {', '.join(have) or '—'}")
    return (x if x is not None else (numeric[0] if numeric else None)), y


def plot_rows(rows: Sequence[Mapping[str, Any]], keys: Sequence[str], x: str, y: str) -> list[dict[str, Any]]:
    """The rows of the sweep plot, each with its ``series``: the run label and the other swept keys' values
    for the selected controller; "<label> (baseline)" and the other swept keys that are not the controller's
    (``controller``, ``controller.*``) for a baseline. Repeated points of a series are kept once."""
    out: list[dict[str, Any]] = []
    seen: set[tuple[str, Any, Any]] = set()
    for r in rows:
        others = [k for k in keys if k != x and not (r.get("baseline") and (k == "controller" or k.startswith("controller.")))]
        series = str(r["run"]) + (" (baseline)" if r.get("baseline") else "")
        series += "".join(f", {k}={r.get(k)}" for k in others)
        point = (series, r.get(x), r.get(y))
        if point not in seen:
            seen.add(point)
            out.append({"series": series, x: r.get(x), y: r.get(y)})
    return out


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
    metrics = ["tip_error_ss_mean", "tip_error_ss_requested_mean", "theta_error_ss_mean", "u_peak", *JOB_KEYS]
    columns = ["run", *map(printable, keys), "status", *metrics, "job"]

    def cell(v: Any) -> str:
        return f"{v:.3g}" if isinstance(v, float) else ("—" if v is None else printable(v))

    cells = [[cell(r.get(c)) for c in ["run", *keys, *columns[1 + len(keys):]]] for r in rows]
    # the units row under the header: metrics in m / units of θ_a / of u / 1/s, "crossing" in s after a step
    units = ["(units)", *([""] * (len(keys) + 1)),
             *(printable(metric_unit(rows, m)) if m in PLOT_METRICS else "s" for m in metrics), ""]
    widths = [max(len(c), len(u), *(len(row[i]) for row in cells)) for i, (c, u) in enumerate(zip(columns, units))]
    lines = ["  ".join(c.ljust(w) for c, w in zip(columns, widths)), "  ".join(u.ljust(w) for u, w in zip(units, widths))]
    lines += ["  ".join(v.ljust(w) for v, w in zip(row, widths)) for row in cells]
    return "\n".join(line.rstrip() for line in lines)


def numeric_key(rows: Sequence[Mapping[str, Any]], keys: Sequence[str]) -> str | None:
    """The first swept key whose values are all numbers (the x axis of the sweep plot)."""
    for k in keys:
        values = [r.get(k) for r in rows]
        if values and all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in values):
            return k
    return None

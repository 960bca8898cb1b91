"""``collocate sweep-report DIR``: the metrics of every job of a sweep in one table and one figure.

A sweep folder (``outputs/multirun``) holds one folder per job, named by its overrides
(``controller.k_p=1000,controller=p_sati_d``), each with ``simulate.h5`` and ``metrics.json``. Every
simulated run of every job becomes a row: the job, the run (controller label), the value of each swept
key, status and the summary metrics.
"""

from __future__ import annotations

import csv
import io
import json
from pathlib import Path
from typing import Any, Mapping, Sequence

import yaml

from collocate.artifacts.schema import read_artifact
from collocate.report.text import printable

SUMMARY_KEYS = ("tip_error_ss_mean", "theta_error_ss_mean", "tip_error_ss_requested_mean", "u_peak", "t_reached")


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
        for label in art.data["labels"]:
            met = json.loads(art.data["runs"][label]["metrics_json"])
            row: dict[str, Any] = {"job": job, "run": label, "status": met["status"], **params}
            row.update({k: met["summary"].get(k) for k in SUMMARY_KEYS})
            rows.append(row)
    keys = sorted(k for k, values in seen.items() if len(values) > 1)
    return rows, keys


def to_csv(rows: Sequence[Mapping[str, Any]], keys: Sequence[str]) -> str:
    """CSV text of the rows (columns: job, controller, swept keys, status, summary metrics)."""
    columns = ["job", "run", *keys, "status", *SUMMARY_KEYS]
    buf = io.StringIO()
    writer = csv.DictWriter(buf, fieldnames=columns, extrasaction="ignore", lineterminator="\n")
    writer.writeheader()
    for row in rows:
        writer.writerow({c: row.get(c) for c in columns})
    return buf.getvalue()


def to_table(rows: Sequence[Mapping[str, Any]], keys: Sequence[str]) -> str:
    """Fixed-width text table for stdout (cells from job folders and artifacts escaped by ``printable``)."""
    columns = ["run", *map(printable, keys), "status", "tip_error_ss_mean", "theta_error_ss_mean", "u_peak"]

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

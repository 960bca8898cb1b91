"""Stage ``check``: is the system collocated? (Sec. III, eqs. (3)-(4); Cor. 1 and Thm. 2 partitions.)

Rebuilds the `System` from the model artifact's config, runs
:func:`collocate.theory.integrability.check_system` with the ``check`` settings and stores the verdict per
column (which method decided, failing (j, k) pairs with their residuals), the rank survey of A over the
domain and the column/row selections. Wall-clock timings are printed, never stored (reruns must give
byte-identical files).
"""

from __future__ import annotations

from typing import Any, Mapping

import numpy as np
import yaml

from collocate.theory.fd_symmetry import NumericSymmetryTest
from collocate.theory.integrability import CheckResult, ColumnCheck, FailingPair, check_system
from collocate.theory.rank import RankReport, rank_report
from collocate.artifacts.schema import Artifact
from collocate.core.numeric import validate_fd_step
from collocate.core.settings import ConfigError, choice, setting
from collocate.artifacts.schema import dump_config
from collocate.core.expressions import expression_text
from collocate.stages.model import system_from_config
from collocate.core.system import System

NEEDS: tuple[str, ...] = ("model",)
SECTIONS: tuple[str, ...] = ("check",)
METHODS = ("auto", "symbolic", "numeric")

#: Most samples of the rank survey / finite-difference test (a bound, so 1e9 is a clear error).
MAX_SAMPLES = 100_000


def _column_data(col: Any) -> dict[str, Any]:
    pairs = col.failing_pairs
    data: dict[str, Any] = {
        "integrable": bool(col.integrable),
        "decided_by": col.decided_by,
        "symbolic_status": col.symbolic_status,
        "failing_pairs": np.array([[p.j, p.k] for p in pairs], dtype=np.int64).reshape(-1, 2),
        "failing_values": np.array([p.value for p in pairs], dtype=float),
    }
    residuals = [expression_text(p.residual) if p.residual is not None else "" for p in pairs]
    if residuals:
        data["failing_residuals"] = residuals
    if col.numeric is not None:
        t = col.numeric
        data["numeric"] = {
            "samples": t.samples,
            "step": t.step,
            "max_asymmetry": t.max_asymmetry,
            "relative_asymmetry": t.relative_asymmetry,
            "tolerance": t.tolerance,
            "worst_ratio": t.worst_ratio,
            "worst_pair": np.array(t.worst_pair, dtype=np.int64),
            "worst_point": t.worst_point,
            "pair_ratio": t.pair_ratio,
            "pair_asymmetry": t.pair_asymmetry,
            "symmetric": bool(t.symmetric),
            "decisive": bool(t.decisive),
            "undecided_reason": t.undecided_reason,
        }
    return data


def encode(result: CheckResult) -> dict[str, Any]:
    """The artifact payload of a :class:`~collocate.theory.integrability.CheckResult`."""
    r = result.rank
    return {
        "n": result.n,
        "m": result.m,
        "coordinates": list(result.coordinates),
        "actuation": result.actuation,
        "method": result.method,
        "collocated": bool(result.collocated),
        "reasons": list(result.reasons) or None,
        "columns": {str(c.index): _column_data(c) for c in result.columns},
        "integrable_columns": np.array(result.integrable_columns, dtype=np.int64),
        "selected_columns": np.array(result.selected_columns, dtype=np.int64),
        "other_columns": np.array(result.other_columns, dtype=np.int64),
        "actuated_rows": np.array(result.actuated_rows, dtype=np.int64),
        "unactuated_rows": np.array(result.unactuated_rows, dtype=np.int64),
        "row_selection_point": result.row_selection_point,
        "A_a_condition": result.A_a_condition,
        "A_a_condition_scaled": result.A_a_condition_scaled,
        "A_a_condition_worst": result.A_a_condition_worst,
        "full_rank_reference": bool(result.full_rank_reference),
        "rank": {
            "samples": r.samples,
            "sigma_min": r.sigma_min,
            "sigma_max": r.sigma_max,
            "scaled_ratio": r.scaled_ratio,
            "ranks": np.asarray(r.ranks, dtype=np.int64),
            "rtol": r.rtol,
            "reference_rank": r.reference_rank,
            "reference_sigma_min": r.reference_sigma_min,
            "reference_sigma_max": r.reference_sigma_max,
            "reference_scaled_ratio": r.reference_scaled_ratio,
            "deficient": np.array(r.deficient, dtype=np.int64),
            "min_sigma_min": r.min_sigma_min,
            "argmin_sigma_min": r.argmin_sigma_min,
            "min_scaled_ratio": r.min_scaled_ratio,
            "argmin_scaled_ratio": r.argmin_scaled_ratio,
        },
    }


def _ints(x: Any) -> tuple[int, ...]:
    return tuple(int(i) for i in np.atleast_1d(np.asarray(x, dtype=np.int64)))


def decode(data: Mapping[str, Any], system: str) -> CheckResult:
    """Rebuild the :class:`CheckResult` of a ``check`` artifact's payload (inverse of :func:`encode`).

    Residual expressions of failing pairs stay text in the artifact (``residual`` is None here) and
    wall-clock timings are not stored (zero here); every other field round-trips.
    """
    coords = list(data["coordinates"])
    columns = []
    for key in sorted(data["columns"], key=int):
        c = data["columns"][key]
        pairs = np.asarray(c["failing_pairs"], dtype=np.int64).reshape(-1, 2)
        failing = tuple(
            FailingPair(int(key), int(j), int(k), (coords[j], coords[k]), None, float(v))
            for (j, k), v in zip(pairs.tolist(), np.atleast_1d(c["failing_values"]))
        )
        t = c.get("numeric")
        numeric = None
        if t is not None:
            numeric = NumericSymmetryTest(
                samples=int(t["samples"]), step=np.asarray(t["step"]), max_asymmetry=t["max_asymmetry"],
                relative_asymmetry=t["relative_asymmetry"], tolerance=t["tolerance"], worst_ratio=t["worst_ratio"],
                worst_pair=_ints(t["worst_pair"]), worst_point=np.asarray(t["worst_point"]),  # type: ignore[arg-type]
                pair_ratio=np.asarray(t["pair_ratio"]), pair_asymmetry=np.asarray(t["pair_asymmetry"]), symmetric=bool(t["symmetric"]),
                decisive=bool(t.get("decisive", True)), undecided_reason=str(t.get("undecided_reason", "")),
            )
        columns.append(ColumnCheck(int(key), bool(c["integrable"]), c["decided_by"], c["symbolic_status"], failing, 0.0, numeric))
    r = data["rank"]
    rank = RankReport(
        samples=np.asarray(r["samples"]), sigma_min=np.asarray(r["sigma_min"]), sigma_max=np.asarray(r["sigma_max"]),
        scaled_ratio=np.asarray(r["scaled_ratio"]), ranks=np.asarray(r["ranks"]), rtol=r["rtol"],
        reference_rank=int(r["reference_rank"]), reference_sigma_min=r["reference_sigma_min"],
        reference_sigma_max=r["reference_sigma_max"], reference_scaled_ratio=r["reference_scaled_ratio"],
        deficient=_ints(r["deficient"]), min_sigma_min=r["min_sigma_min"], argmin_sigma_min=np.asarray(r["argmin_sigma_min"]),
        min_scaled_ratio=r["min_scaled_ratio"], argmin_scaled_ratio=np.asarray(r["argmin_scaled_ratio"]),
    )
    return CheckResult(
        system=system, coordinates=tuple(coords), n=int(data["n"]), m=int(data["m"]), actuation=data["actuation"],
        method=data["method"], rank=rank, columns=tuple(columns), integrable_columns=_ints(data["integrable_columns"]),
        selected_columns=_ints(data["selected_columns"]), other_columns=_ints(data["other_columns"]),
        actuated_rows=_ints(data["actuated_rows"]), unactuated_rows=_ints(data["unactuated_rows"]),
        row_selection_point=np.asarray(data["row_selection_point"]), A_a_condition=data["A_a_condition"],
        A_a_condition_scaled=data["A_a_condition_scaled"], A_a_condition_worst=data["A_a_condition_worst"],
        full_rank_reference=bool(data["full_rank_reference"]), collocated=bool(data["collocated"]),
        reasons=tuple(data.get("reasons", [])), seconds=0.0, timings=(),
    )


def check_from_config(config: Mapping[str, Any], system: System) -> CheckResult:
    """Run the integrability check on ``system`` with the ``check`` settings."""
    fd_step = setting(config, "check.fd_step", lambda v: np.asarray(v, dtype=float), None)
    if fd_step is not None:
        try:
            validate_fd_step(fd_step, system.n)
        except ValueError as exc:
            raise ConfigError(f"check.fd_step: {exc} (use null for the default ε^(1/3) × domain width)") from None
    samples = setting(config, "check.samples", int, 64, maximum=MAX_SAMPLES)
    if samples < 1:  # the rank survey and the finite-difference test would check nothing
        raise ConfigError(f"check.samples: needs at least 1 sample of the domain, got {samples}")
    return check_system(
        system,
        method=choice(config, "check.method", METHODS, "auto"),
        samples=samples,
        seed=setting(config, "check.seed", int, 0),
        symbolic_timeout=setting(config, "check.symbolic_timeout", float, 5.0),
        fd_step=fd_step,
    )


def run(config: Mapping[str, Any], inputs: Mapping[str, Artifact]) -> Artifact:
    """Check the model of ``inputs["model"]`` and return the ``check`` artifact (writes nothing)."""
    system = system_from_config(yaml.safe_load(inputs["model"].config))
    result = check_from_config(config, system)
    data = encode(result)
    origin = origin_rank(system, result.rank.rtol)
    if origin is not None:
        data["rank"]["origin"] = origin
    return Artifact(stage="check", system=inputs["model"].system, config=dump_config(config), data=data)


def origin_rank(system: System, rtol: float) -> dict[str, Any] | None:
    """Rank of A at q = 0 when the domain contains it: the straight, stress-free configuration of a
    soft rod, where PCC coordinates lose rank (Ex. 5) — a point random samples never hit."""
    lo, hi = np.asarray(system.domain, dtype=float).T
    zero = np.zeros(system.n)
    if np.allclose(zero, system.reference) or not np.all((lo <= 0.0) & (0.0 <= hi)):
        return None
    try:
        r = rank_report(system, zero[None, :], rtol)
    except (np.linalg.LinAlgError, ValueError, ZeroDivisionError, FloatingPointError):
        return None
    return {"rank": int(r.ranks[0]), "sigma_min": float(r.sigma_min[0]), "scaled_ratio": float(r.scaled_ratio[0])}

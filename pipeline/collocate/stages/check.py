"""Stage ``check``: is the system collocated? (Sec. III, eqs. (3)-(4); Cor. 1 and Thm. 2 partitions.)

Rebuilds the `System` from the model artifact's config, runs
:func:`collocate.theory.integrability.check_system` with the ``check`` settings and stores the verdict per
column (which method decided, failing (j, k) pairs with their residuals), the rank survey of A over the
domain and the column/row selections. Wall-clock timings are printed, never stored (reruns must give
byte-identical files).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Mapping

import numpy as np
import yaml

from collocate.theory.fd_symmetry import NumericSymmetryTest
from collocate.theory.integrability import CheckResult, ColumnCheck, FailingPair, check_system
from collocate.theory.rank import RankReport, rank_report
from collocate.artifacts.codec import from_payload, payload_artifact
from collocate.artifacts.schema import Artifact, dump_config
from collocate.core.numeric import validate_fd_step
from collocate.core.settings import ConfigError, choice, setting
from collocate.core.stored import FLATTEN, stored
from collocate.core.expressions import expression_text
from collocate.stages.model import system_from_config
from collocate.core.system import System

NEEDS: tuple[str, ...] = ("model",)
SECTIONS: tuple[str, ...] = ("check",)
METHODS = ("auto", "symbolic", "numeric")

#: Most samples of the rank survey / finite-difference test (a bound, so 1e9 is a clear error).
MAX_SAMPLES = 100_000

Array = np.ndarray


@dataclass(frozen=True)
class StoredColumn:
    """``columns/<i>``: the verdict of eq. (4) on column i of A (0-based key)."""

    integrable: bool = stored("column i of A is a gradient (eq. (4))")
    decided_by: str = stored("symbolic, numeric or undecided")
    symbolic_status: str = stored("outcome of the symbolic test (proved, counterexample, not attempted, ...)")
    failing_pairs: Array = stored("(k, 2) pairs (j, k) with ∂A_ji/∂q_k ≠ ∂A_ki/∂q_j (0-based)")
    failing_values: Array = stored("(k,) the residual of each failing pair at its witness point")
    failing_residuals: tuple[str, ...] = stored("(k,) each failing pair's residual as text", default=())
    numeric: NumericSymmetryTest | None = stored("the finite-difference test of eq. (4)", default=None)

    @classmethod
    def of(cls, col: ColumnCheck) -> StoredColumn:
        """The stored form of a column check (residual expressions as text)."""
        pairs = col.failing_pairs
        residuals = tuple(expression_text(p.residual) if p.residual is not None else "" for p in pairs)
        return cls(
            bool(col.integrable), col.decided_by, col.symbolic_status,
            np.array([[p.j, p.k] for p in pairs], dtype=np.int64).reshape(-1, 2),
            np.array([p.value for p in pairs], dtype=float), residuals, col.numeric,
        )

    def column(self, index: int, coordinates: tuple[str, ...]) -> ColumnCheck:
        """The :class:`ColumnCheck` (residuals None: they stay text; timings are not stored: zero)."""
        failing = tuple(
            FailingPair(index, int(j), int(k), (coordinates[j], coordinates[k]), None, float(v))
            for (j, k), v in zip(np.asarray(self.failing_pairs, dtype=np.int64).reshape(-1, 2).tolist(),
                                 np.atleast_1d(self.failing_values))
        )
        return ColumnCheck(index, self.integrable, self.decided_by, self.symbolic_status, failing, 0.0, self.numeric)


@dataclass(frozen=True)
class OriginRank:
    """``rank/origin``: A at q = 0 when the domain holds it (a straight soft rod, where PCC loses rank)."""

    rank: int = stored("numerical rank of the equilibrated A at q = 0")
    sigma_min: float = stored("smallest singular value of A at q = 0")
    scaled_ratio: float = stored("σ_min/σ_max of the equilibrated A at q = 0")


@dataclass(frozen=True)
class RankSurvey:
    """``rank/``: the rank of A over the domain (samples 0-based) and at q = 0."""

    report: RankReport = field(metadata={FLATTEN: True})
    origin: OriginRank | None = stored("rank at q = 0 (absent when q = 0 is q* or outside the domain)", default=None)


@dataclass(frozen=True)
class CheckPayload:
    """``check.h5``: is the system collocated (Sec. III, eq. (4); Cor. 1, eq. (9)). Indices are 0-based."""

    n: int = stored("number of coordinates q")
    m: int = stored("number of inputs u")
    coordinates: tuple[str, ...] = stored("(n,) names of q")
    actuation: str = stored("fully, over or under (actuated)")
    method: str = stored("check.method used: auto, symbolic or numeric")
    collocated: bool = stored("every needed column of A is a gradient (eq. (4))")
    columns: Mapping[str, StoredColumn] = stored("one group per column of A, by 0-based index")
    integrable_columns: tuple[int, ...] = stored("columns of A that are gradients (0-based)")
    selected_columns: tuple[int, ...] = stored("columns of A_a (Cor. 1, 0-based)")
    other_columns: tuple[int, ...] = stored("columns of A_o (0-based)")
    actuated_rows: tuple[int, ...] = stored("rows of A_a, eq. (9) (0-based)")
    unactuated_rows: tuple[int, ...] = stored("the other rows, the complementary θ_u of eq. (11) (0-based)")
    row_selection_point: Array = stored("(n,) configuration where the rows were chosen", "model units")
    A_a_condition: float = stored("condition number of A_a there")
    A_a_condition_scaled: float = stored("condition number of the domain-scaled A_a there")
    A_a_condition_worst: float = stored("largest scaled condition number of A_a over the samples")
    full_rank_reference: bool = stored("A has full rank at q*")
    rank: RankSurvey = stored("rank of A over the domain")
    reasons: tuple[str, ...] = stored("why the system is not collocated, when it is not", default=())

    @classmethod
    def of(cls, result: CheckResult, origin: OriginRank | None) -> CheckPayload:
        """The stored form of a check result (wall-clock timings are printed, never stored)."""
        return cls(
            n=result.n, m=result.m, coordinates=result.coordinates, actuation=result.actuation, method=result.method,
            collocated=bool(result.collocated), columns={str(c.index): StoredColumn.of(c) for c in result.columns},
            integrable_columns=result.integrable_columns, selected_columns=result.selected_columns,
            other_columns=result.other_columns, actuated_rows=result.actuated_rows,
            unactuated_rows=result.unactuated_rows, row_selection_point=result.row_selection_point,
            A_a_condition=result.A_a_condition, A_a_condition_scaled=result.A_a_condition_scaled,
            A_a_condition_worst=result.A_a_condition_worst, full_rank_reference=bool(result.full_rank_reference),
            rank=RankSurvey(result.rank, origin), reasons=tuple(result.reasons),
        )

    def result(self, system: str) -> CheckResult:
        """The :class:`CheckResult` (residual expressions stay text here: None; timings zero)."""
        columns = tuple(self.columns[k].column(int(k), self.coordinates) for k in sorted(self.columns, key=int))
        return CheckResult(
            system=system, coordinates=self.coordinates, n=self.n, m=self.m, actuation=self.actuation,
            method=self.method, rank=self.rank.report, columns=columns, integrable_columns=self.integrable_columns,
            selected_columns=self.selected_columns, other_columns=self.other_columns,
            actuated_rows=self.actuated_rows, unactuated_rows=self.unactuated_rows,
            row_selection_point=self.row_selection_point, A_a_condition=self.A_a_condition,
            A_a_condition_scaled=self.A_a_condition_scaled, A_a_condition_worst=self.A_a_condition_worst,
            full_rank_reference=self.full_rank_reference, collocated=self.collocated, reasons=self.reasons,
            seconds=0.0, timings=(),
        )


def check_result(artifact: Artifact) -> CheckResult:
    """The :class:`CheckResult` stored in a ``check`` artifact."""
    return from_payload(CheckPayload, artifact.data).result(artifact.system)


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
    payload = CheckPayload.of(result, origin_rank(system, result.rank.rtol))
    return payload_artifact("check", inputs["model"].system, dump_config(config), payload)


def origin_rank(system: System, rtol: float) -> OriginRank | None:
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
    return OriginRank(int(r.ranks[0]), float(r.sigma_min[0]), float(r.scaled_ratio[0]))

"""Stage ``synthesize``: actuation coordinates y = g(q) and θ = h(q) (Thm 1, Cor 1, Thm 2).

Rebuilds the `System` from the model artifact's config and the check result from the check
artifact, runs :func:`collocate.theory.coordinates.synthesize` with the ``synthesize`` settings, and stores the
expressions as text (when there is a closed form), the method used and every verification residual.
θ_u comes from ``synthesize.theta_u`` (expressions in the config), else the model's own choice
(``SymbolicModel.theta_u``), else the complementary coordinates of eq. (11).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Mapping, Sequence

import numpy as np
import yaml

from collocate.core.deferred import deferred
from collocate.artifacts.codec import payload_artifact
from collocate.artifacts.schema import Artifact, dump_config
from collocate.core.stored import FLATTEN, stored
from collocate.theory.coordinates import NotCollocatedError, Synthesis, synthesize
from collocate.theory.verification import NumericVerification
from collocate.core.expressions import expression_text, parse_expression, symbol
from collocate.core.settings import ConfigError, choice, setting
from collocate.stages.check import check_result
from collocate.stages.model import system_from_config
from collocate.core.system import System

sp = deferred("sympy")  # imported on first use: a soft (GVS) model never needs it (start-up)

NEEDS: tuple[str, ...] = ("model", "check")
SECTIONS: tuple[str, ...] = ("synthesize",)
METHODS = ("auto", "symbolic", "numeric")

#: Bounds of the settings (an oversize value is a clear configuration error, not a MemoryError).
MAX_SAMPLES = 10_000  # verification samples
MAX_NODES = 1_000  # Gauss-Legendre nodes of the homotopy integral

Array = np.ndarray


class NotVerified(RuntimeError):
    """A later stage asked to use coordinates whose synthesis was not verified (exit status 5)."""


def require_verified(artifact: Artifact, stage: str) -> None:
    """Refuse (NotVerified) a ``synthesize`` artifact whose coordinates failed their verification.

    An unverified θ = h(q) (det J_h ≡ 0, J_g ≠ Aᵀ, ...) makes every later quantity meaningless; the
    gains stage used to die in a LinAlgError on it.
    """
    if not bool(artifact.data.get("verified")):
        notes = "; ".join(artifact.data.get("notes") or []) or "see `collocate inspect` of synthesize.h5"
        raise NotVerified(
            f"{stage}: the synthesized coordinates of {artifact.system} are not verified ({notes[:300]}); "
            "fix synthesize.theta_u / the model's actuation_coordinates and rerun `collocate synthesize`"
        )


def _texts(exprs: Sequence[Any] | None) -> tuple[str, ...] | None:
    return None if exprs is None else tuple(expression_text(e) for e in exprs)


def _theta_u_texts(syn: Synthesis) -> tuple[str, ...] | None:
    """θ_u as text: its expressions', or for the complementary θ_u = q_u (eq. (11)) of a model without closed
    forms, which has no symbols, the coordinates' names (the text of those symbols, without sympy)."""
    if syn.theta_u_source == "complementary" and syn.theta_u_expressions is None:
        return tuple(syn.coordinates[k] for k in syn.unactuated_rows)
    return _texts(syn.theta_u_expressions)


@dataclass(frozen=True)
class TextMatrix:
    """A matrix of closed forms as text, row-major, with its shape."""

    entries: tuple[str, ...] = stored("the entries as text, row-major")
    shape: Array = stored("(2,) rows, columns")


@dataclass(frozen=True)
class StoredVerification:
    """``verification/``: the exact checks (absent without a closed form) and the numeric ones."""

    numeric: NumericVerification = field(metadata={FLATTEN: True})
    jacobian_exact: bool | None = stored("J_g − Aᵀ simplified to zero exactly (eq. (3))", default=None)
    power_invariance_exact: bool | None = stored("J_hᵀ (I; 0) − A simplified to zero exactly", default=None)


@dataclass(frozen=True)
class SynthesisPayload:
    """``synthesize.h5``: y = g(q) and θ = h(q) as stored (Thm. 1, Cor. 1, Thm. 2). Indices are 0-based.

    ``theta_expressions`` (h, the first n_a components of y then θ_u) is stored whenever g has a closed
    form; ``y_expressions`` holds every component of y (with the unselected columns when overactuated).
    """

    method: str = stored("how g was obtained: symbolic, quadrature or model")
    actuation: str = stored("fully, over or under (actuated)")
    coordinates: tuple[str, ...] = stored("names of q, (n,)")
    y_columns: tuple[int, ...] = stored("(m_y,) column of A integrated by each component of y (0-based)")
    theta_columns: tuple[int, ...] = stored("(n_a,) the y components in θ (0-based)")
    actuated_rows: tuple[int, ...] = stored("rows of A_a, eq. (9) (0-based)")
    unactuated_rows: tuple[int, ...] = stored("rows giving the complementary θ_u, eq. (11) (0-based)")
    theta_u_source: str = stored("none, complementary (eq. (11)) or user")
    parameters: Mapping[str, float] = stored("the model's parameter values (expressions keep them symbolic)")
    quadrature_nodes: int = stored("Gauss-Legendre nodes of the homotopy integral")
    verified: bool = stored("every numeric check passed (and the exact ones, where attempted)")
    g_at_reference: Array = stored("(m_y,) g(q*)", "units of y")
    verification: StoredVerification = stored("the checks of J_g = Aᵀ and J_h^{-T} A = (I; 0)")
    y_expressions: tuple[str, ...] | None = stored("(m_y,) g(q) as text (closed form only)", default=None)
    theta_expressions: tuple[str, ...] | None = stored("(n,) h(q) = (y_a, θ_u) as text (closed form only)",
                                                       default=None)
    theta_u_expressions: tuple[str, ...] | None = stored("(n − n_a,) θ_u(q) as text", default=None)
    det_J_h: str | None = stored("det J_h(q) as text (closed form, small enough)", default=None)
    det_J_h_zeros: tuple[str, ...] | None = stored("solutions of det J_h = 0, 'lhs = rhs'", default=None)
    A_o_theta: TextMatrix | None = stored("A_a⁻¹ A_o, eq. (8) (overactuated, closed form)", default=None)
    notes: tuple[str, ...] = stored("fallbacks taken and findings", default=())

    @classmethod
    def of(cls, syn: Synthesis, quadrature_nodes: int) -> SynthesisPayload:
        """The stored form of a synthesis: expressions as deterministic text, timings left out."""
        zeros = None
        if syn.det_J_h_zeros is not None:
            zeros = tuple(f"{expression_text(z.lhs)} = {expression_text(z.rhs)}" for z in syn.det_J_h_zeros)
        a_o = None
        if syn.A_o_theta is not None:
            a_o = TextMatrix(_texts(list(syn.A_o_theta)) or (), np.array(syn.A_o_theta.shape, dtype=np.int64))
        return cls(
            method=syn.method, actuation=syn.actuation, coordinates=syn.coordinates, y_columns=syn.y_columns,
            theta_columns=syn.theta_columns, actuated_rows=syn.actuated_rows, unactuated_rows=syn.unactuated_rows,
            theta_u_source=syn.theta_u_source, parameters={str(k): float(v) for k, v in syn.parameters.items()},
            quadrature_nodes=quadrature_nodes, verified=bool(syn.verified), g_at_reference=syn.g_at_reference,
            verification=StoredVerification(syn.verification, syn.jacobian_exact, syn.power_invariance_exact),
            y_expressions=_texts(syn.y_expressions), theta_expressions=_texts(syn.theta_expressions),
            theta_u_expressions=_theta_u_texts(syn),
            det_J_h=None if syn.det_J_h is None else expression_text(syn.det_J_h),
            det_J_h_zeros=zeros or None, A_o_theta=a_o, notes=tuple(syn.notes),
        )


def theta_u_expressions(config: Mapping[str, Any], system: System) -> list[sp.Expr] | None:
    """θ_u: ``synthesize.theta_u`` (expressions, parsed with the whitelist), else the model's own
    (``SymbolicModel.theta_u``, e.g. the ``theta_u`` of a YAML system), else None (eq. (11))."""
    texts = setting(config, "synthesize.theta_u", list, None)
    sym = system.symbolic
    if texts is None:
        return None if sym is None or sym.theta_u is None else list(sym.theta_u)
    names: dict[str, Any] = {c: symbol(c) for c in system.coordinates}
    if sym is not None:
        names = {str(s): s for s in sym.q} | {str(p): p for p in sym.parameters}
    return [parse_expression(str(t), names, f"synthesize.theta_u[{i}]") for i, t in enumerate(texts)]


def run(config: Mapping[str, Any], inputs: Mapping[str, Artifact]) -> Artifact:
    """Synthesize the coordinates of the checked model; return the ``synthesize`` artifact.

    Raises
    ------
    NotCollocatedError
        The check artifact says the system is not collocated (names the failing columns).
    """
    model, check_art = inputs["model"], inputs["check"]
    system = system_from_config(yaml.safe_load(model.config))
    check = check_result(check_art)
    if not check.collocated:
        failing = ", ".join(str(i + 1) for i in check.failing_columns)
        raise NotCollocatedError(
            f"{system.name} is not collocated: column(s) {failing or '—'} of A violate eq. (4); "
            "no actuation coordinates exist (Thm 1/2). See `collocate check` for the failing pairs."
        )
    samples = setting(config, "synthesize.samples", int, 16, maximum=MAX_SAMPLES)
    if samples < 1:  # no sample: J_h's nonsingularity would be unverified, "verified" vacuous
        raise ConfigError(f"synthesize.samples: needs at least 1 verification sample, got {samples}")
    nodes = setting(config, "synthesize.quadrature_nodes", int, 24, maximum=MAX_NODES)
    if nodes < 2:
        raise ConfigError("synthesize.quadrature_nodes: needs at least 2 nodes")
    syn = synthesize(
        system,
        check,
        method=choice(config, "synthesize.method", METHODS, "auto"),
        theta_u=theta_u_expressions(config, system),
        quadrature_nodes=nodes,
        samples=samples,
        seed=setting(config, "synthesize.seed", int, 1),
        symbolic_timeout=setting(config, "synthesize.symbolic_timeout", float, 10.0),
    )
    return payload_artifact("synthesize", system.name, dump_config(config), SynthesisPayload.of(syn, nodes))

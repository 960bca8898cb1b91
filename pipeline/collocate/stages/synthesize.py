"""Stage ``synthesize``: actuation coordinates y = g(q) and θ = h(q) (Thm 1, Cor 1, Thm 2).

Rebuilds the `System` from the model artifact's config and the check result from the check
artifact, runs :func:`collocate.theory.coordinates.synthesize` with the ``synthesize`` settings, and stores the
expressions as text (when there is a closed form), the method used and every verification residual.
θ_u comes from ``synthesize.theta_u`` (expressions in the config), else the model's own choice
(``SymbolicModel.theta_u``), else the complementary coordinates of eq. (11).
"""

from __future__ import annotations

from typing import Any, Mapping, Sequence

import numpy as np
import sympy as sp
import yaml

from collocate.theory.coordinates import NotCollocatedError, Synthesis, synthesize
from collocate.artifacts.schema import Artifact
from collocate.artifacts.schema import dump_config
from collocate.core.expressions import expression_text, parse_expression, symbol
from collocate.core.settings import ConfigError, choice, setting
from collocate.stages.check import decode
from collocate.stages.model import system_from_config
from collocate.core.system import System

NEEDS: tuple[str, ...] = ("model", "check")
SECTIONS: tuple[str, ...] = ("synthesize",)
METHODS = ("auto", "symbolic", "numeric")

#: Bounds of the settings (an oversize value is a clear configuration error, not a MemoryError).
MAX_SAMPLES = 10_000  # verification samples
MAX_NODES = 1_000  # Gauss-Legendre nodes of the homotopy integral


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


def _texts(exprs: Sequence[Any] | None) -> list[str] | None:
    return None if exprs is None else [expression_text(e) for e in exprs]


def encode(syn: Synthesis, quadrature_nodes: int) -> dict[str, Any]:
    """The artifact payload of a :class:`~collocate.theory.coordinates.Synthesis` (timings excluded)."""
    zeros = None
    if syn.det_J_h_zeros is not None:
        zeros = [f"{t[0]} = {t[1]}" for t in (_texts([z.lhs, z.rhs]) for z in syn.det_J_h_zeros)]  # type: ignore[union-attr]
    a_o = None
    if syn.A_o_theta is not None:
        a_o = {"entries": _texts(list(syn.A_o_theta)), "shape": np.array(syn.A_o_theta.shape, dtype=np.int64)}
    return {
        "method": syn.method,
        "actuation": syn.actuation,
        "coordinates": list(syn.coordinates),
        "y_columns": np.array(syn.y_columns, dtype=np.int64),
        "theta_columns": np.array(syn.theta_columns, dtype=np.int64),
        "actuated_rows": np.array(syn.actuated_rows, dtype=np.int64),
        "unactuated_rows": np.array(syn.unactuated_rows, dtype=np.int64),
        "theta_u_source": syn.theta_u_source,
        "parameters": {str(k): float(v) for k, v in syn.parameters.items()},
        "quadrature_nodes": quadrature_nodes,
        "y_expressions": _texts(syn.y_expressions),
        "theta_expressions": _texts(syn.theta_expressions),
        "theta_u_expressions": _texts(syn.theta_u_expressions),
        "det_J_h": _texts([syn.det_J_h])[0] if syn.det_J_h is not None else None,  # type: ignore[index]
        "det_J_h_zeros": zeros or None,
        "A_o_theta": a_o,
        "verified": bool(syn.verified),
        "notes": list(syn.notes) or None,
        "g_at_reference": syn.g_at_reference,
        "verification": {
            "samples": syn.samples,
            "jacobian_exact": syn.jacobian_exact,
            "power_invariance_exact": syn.power_invariance_exact,
            "jacobian_residual": syn.jacobian_residual,
            "jacobian_ratio": syn.jacobian_ratio,
            "analytic_jacobian_residual": syn.analytic_jacobian_residual,
            "power_invariance_residual": syn.power_invariance_residual,
            "min_abs_det": syn.min_abs_det,
            "max_condition": syn.max_condition,
        },
    }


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
    check = decode(check_art.data, model.system)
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
    return Artifact(stage="synthesize", system=system.name, config=dump_config(config), data=encode(syn, nodes))

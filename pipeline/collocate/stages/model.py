"""Stage ``model``: build the `System` from its config and record what defines it.

The artifact holds the resolved config (from which every later stage rebuilds the same `System`), the
coordinates, domain and reference, the closed forms of A, M, U and F as deterministic text when the
model has them, and A(q*), M(q*), ∂U/∂q(q*) evaluated at the reference as a numeric fingerprint.
"""

from __future__ import annotations

from typing import Any, Mapping

import numpy as np

from collocate.artifacts.schema import Artifact
from collocate.artifacts.schema import dump_config
from collocate.core.expressions import expression_text
from collocate.core.numeric import lambda_min
from collocate.core.system import ModelError, System
from collocate.models.registry import build_system

NEEDS: tuple[str, ...] = ()
SECTIONS: tuple[str, ...] = ("system", "actuation")


def system_from_config(config: Mapping[str, Any]) -> System:
    """The `System` a resolved config describes (``system`` and optional ``actuation`` sections)."""
    return build_system(config["system"], config.get("actuation"))


def without_dynamics(model: Artifact) -> str | None:
    """Why a stage that needs M, ∇U and D cannot use this model (it defines only A(q)), or None."""
    if not model.data["has_dynamics"]:
        return "the model defines only A(q) (no mass matrix or potential)"
    return None


def _matrix_text(matrix: Any) -> list[str]:
    return [expression_text(e) for e in matrix]


def run(config: Mapping[str, Any], inputs: Mapping[str, Artifact]) -> Artifact:
    """Build the model and return the ``model`` artifact (writes nothing)."""
    system = system_from_config(config)
    q_ref = np.asarray(system.reference, dtype=float)
    A_ref = np.asarray(system.actuation_matrix(q_ref), dtype=float)
    if A_ref.shape != (system.n, system.m):
        raise ModelError(f"system {system.name!r}: A(q*) has shape {A_ref.shape}, expected ({system.n}, {system.m})")
    data: dict[str, Any] = {
        "name": system.name,
        "description": system.description,
        "coordinates": list(system.coordinates),
        "n": system.n,
        "m": system.m,
        "domain": np.asarray(system.domain, dtype=float),
        "reference": q_ref,
        "has_dynamics": system.dynamics is not None,
        "has_closed_form": system.symbolic is not None,
        "at_reference": {"A": A_ref},
    }
    if system.dynamics is not None:
        dyn = system.dynamics(q_ref, np.zeros(system.n))
        lam = lambda_min(dyn.M)
        if not np.all(np.isfinite(dyn.M)) or lam <= 0.0:
            raise ModelError(
                f"system {system.name!r}: the mass matrix at the reference is not positive definite "
                f"(smallest eigenvalue {lam:.3g})"
            )
        data["at_reference"]["M"] = dyn.M
        data["at_reference"]["bias"] = dyn.bias
    if system.symbolic is not None:
        sym = system.symbolic
        expr: dict[str, Any] = {
            "A": _matrix_text(sym.A),
            "A_shape": np.array(sym.A.shape, dtype=np.int64),
            "parameters": {str(k): float(v) for k, v in sorted(sym.parameters.items(), key=lambda kv: str(kv[0]))},
        }
        if sym.M is not None:
            expr["M"] = _matrix_text(sym.M)
        if sym.U is not None:
            expr["U"] = _matrix_text([sym.U])[0]
        if sym.F is not None:
            expr["F"] = _matrix_text([sym.F])[0]
        data["expressions"] = expr
    return Artifact(stage="model", system=system.name, config=dump_config(config), data=data)

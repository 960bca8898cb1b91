"""Stage ``model``: build the `System` from its config and record what defines it.

The artifact holds the resolved config (from which every later stage rebuilds the same `System`), the
coordinates, domain and reference, the closed forms of A, M, U and F as deterministic text when the
model has them, and A(q*), M(q*), ∂U/∂q(q*) evaluated at the reference as a numeric fingerprint.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Mapping

import numpy as np

from collocate.artifacts.codec import payload_artifact
from collocate.artifacts.schema import Artifact, dump_config
from collocate.core.stored import stored
from collocate.core.expressions import expression_text
from collocate.core.numeric import lambda_min
from collocate.core.system import ModelError, System
from collocate.models.registry import build_system

NEEDS: tuple[str, ...] = ()
SECTIONS: tuple[str, ...] = ("system", "actuation")

Array = np.ndarray


def system_from_config(config: Mapping[str, Any]) -> System:
    """The `System` a resolved config describes (``system`` and optional ``actuation`` sections)."""
    return build_system(config["system"], config.get("actuation"))


def without_dynamics(model: Artifact) -> str | None:
    """Why a stage that needs M, ∇U and D cannot use this model (it defines only A(q)), or None."""
    if not model.data["has_dynamics"]:
        return "the model defines only A(q) (no mass matrix or potential)"
    return None


def _matrix_text(matrix: Any) -> tuple[str, ...]:
    return tuple(expression_text(e) for e in matrix)


@dataclass(frozen=True)
class AtReference:
    """``at_reference/``: the model evaluated at q* (a numeric fingerprint)."""

    A: Array = stored("(n, m) A(q*)")
    M: Array | None = stored("(n, n) M(q*)", default=None)
    bias: Array | None = stored("(n,) bias forces c + ∂U/∂q + ∂F/∂q̇ at (q*, 0)", "N or N m", default=None)


@dataclass(frozen=True)
class ModelExpressions:
    """``expressions/``: the closed forms as deterministic text (symbolic models only)."""

    A: tuple[str, ...] = stored("(n·m,) entries of A(q), row-major")
    A_shape: Array = stored("(2,) n, m")
    parameters: Mapping[str, float] = stored("parameter values, by name")
    M: tuple[str, ...] | None = stored("(n·n,) entries of M(q), row-major", default=None)
    U: str | None = stored("potential energy U(q)", "J", default=None)
    F: str | None = stored("Rayleigh dissipation function F(q, q̇)", "W", default=None)


@dataclass(frozen=True)
class ModelPayload:
    """``model.h5``: what defines the system (the config rebuilds it; these are for people and checks)."""

    name: str = stored("system name")
    description: str = stored("one line about the system")
    coordinates: tuple[str, ...] = stored("(n,) names of q")
    n: int = stored("number of coordinates")
    m: int = stored("number of inputs")
    domain: Array = stored("(n, 2) lower and upper bound of each coordinate", "model units")
    reference: Array = stored("(n,) reference configuration q*", "model units")
    has_dynamics: bool = stored("the model has M, ∇U and D (else only A(q))")
    has_closed_form: bool = stored("the model has closed forms (sympy)")
    at_reference: AtReference = stored("the model at q*")
    expressions: ModelExpressions | None = stored("closed forms as text", default=None)


def run(config: Mapping[str, Any], inputs: Mapping[str, Artifact]) -> Artifact:
    """Build the model and return the ``model`` artifact (writes nothing)."""
    system = system_from_config(config)
    q_ref = np.asarray(system.reference, dtype=float)
    A_ref = np.asarray(system.actuation_matrix(q_ref), dtype=float)
    if A_ref.shape != (system.n, system.m):
        raise ModelError(f"system {system.name!r}: A(q*) has shape {A_ref.shape}, expected ({system.n}, {system.m})")
    payload = ModelPayload(
        name=system.name, description=system.description, coordinates=tuple(system.coordinates), n=system.n,
        m=system.m, domain=np.asarray(system.domain, dtype=float), reference=q_ref,
        has_dynamics=system.dynamics is not None, has_closed_form=system.symbolic is not None,
        at_reference=_at_reference(system, q_ref, A_ref), expressions=_expressions(system),
    )
    return payload_artifact("model", system.name, dump_config(config), payload)


def _at_reference(system: System, q_ref: Array, A_ref: Array) -> AtReference:
    """A, M and the bias forces at q*; M must be positive definite there."""
    if system.dynamics is None:
        return AtReference(A_ref)
    dyn = system.dynamics(q_ref, np.zeros(system.n))
    lam = lambda_min(dyn.M)
    if not np.all(np.isfinite(dyn.M)) or lam <= 0.0:
        raise ModelError(
            f"system {system.name!r}: the mass matrix at the reference is not positive definite "
            f"(smallest eigenvalue {lam:.3g})"
        )
    return AtReference(A_ref, dyn.M, dyn.bias)


def _expressions(system: System) -> ModelExpressions | None:
    """The closed forms of A, M, U and F as text (None for a model without them)."""
    sym = system.symbolic
    if sym is None:
        return None
    return ModelExpressions(
        A=_matrix_text(sym.A), A_shape=np.array(sym.A.shape, dtype=np.int64),
        parameters={str(k): float(v) for k, v in sorted(sym.parameters.items(), key=lambda kv: str(kv[0]))},
        M=None if sym.M is None else _matrix_text(sym.M),
        U=None if sym.U is None else _matrix_text([sym.U])[0],
        F=None if sym.F is None else _matrix_text([sym.F])[0],
    )

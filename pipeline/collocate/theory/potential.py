"""The potential and the input matrix of a `System` as plain arrays (Sec. IV: the θ-potential starts here).

Small helpers shared by the gain certificate (:mod:`collocate.control.certificate`) and the control laws
(:mod:`collocate.control.laws`); moved here from the certificate so that the laws need not import it.
"""

from __future__ import annotations

import numpy as np

from collocate.core.settings import ConfigError
from collocate.core.system import System

Array = np.ndarray


def potential_gradient(system: System, q: Array) -> Array:
    """∇U(q), shape (n,): ``System.potential_gradient``, else the bias of the dynamics at rest.

    At q̇ = 0 the bias c(q, 0) + ∇U(q) + ∂F/∂q̇(q, 0) reduces to ∇U(q) (c is quadratic in q̇ and a
    dissipation function has zero gradient at rest).
    """
    q = np.asarray(q, dtype=float)
    if system.potential_gradient is not None:
        return np.asarray(system.potential_gradient(q), dtype=float).reshape(system.n)
    if system.dynamics is None:
        raise ConfigError(f"system {system.name!r} has neither a potential gradient nor dynamics")
    return np.asarray(system.dynamics(q, np.zeros_like(q)).bias, dtype=float).reshape(system.n)


def actuation_matrix(system: System, q: Array) -> Array:
    """A(q), shape (n, m)."""
    return np.asarray(system.actuation_matrix(np.asarray(q, dtype=float)), dtype=float).reshape(system.n, system.m)

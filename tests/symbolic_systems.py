"""A `System` built directly from a sympy A(q), for the tests of the check and the synthesis."""

from __future__ import annotations

from typing import Mapping, Sequence

import numpy as np
import sympy as sp

from collocate.core.system import SymbolicModel, System


def make_system(
    name: str,
    q: Sequence[sp.Symbol],
    A: sp.Matrix,
    parameters: Mapping[sp.Symbol, float],
    domain: Sequence[Sequence[float]],
    reference: Sequence[float],
    symbolic: bool = True,
) -> System:
    """A System carrying sympy A(q) and a lambdified numpy A (parameters substituted)."""
    A = sp.Matrix(A)
    f = sp.lambdify([list(q)], A.xreplace({k: sp.Float(v) for k, v in parameters.items()}), "numpy")
    n, m = A.shape

    def A_num(x: np.ndarray) -> np.ndarray:
        return np.asarray(f(np.asarray(x, float)), float).reshape(n, m)

    sym = SymbolicModel(
        q=tuple(q), qdot=tuple(sp.Symbol(f"{s}_dot") for s in q), parameters=dict(parameters), A=A
    )
    return System(
        name=name, description=name, coordinates=tuple(str(s) for s in q), n_inputs=m,
        domain=np.asarray(domain, float), reference=np.asarray(reference, float),
        actuation_matrix=A_num, symbolic=sym if symbolic else None,
    )

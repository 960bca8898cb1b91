"""Systems built directly from a sympy A(q), for the tests of the check and the synthesis: ``make_system`` and
one builder per paper example (Exs. 2–5, A(q) as printed), with one set of symbols for every test module.

These carry A(q) only, on the domains and with the parameters the theory tests assert on; the shipped
files of conf/system/ (full models) are built by ``shipped_systems.load``.
"""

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


# The paper's symbols, shared by every test module (sympy symbols are equal by name and assumptions)
r, phi = sp.symbols("r phi")  # Ex. 2: orbit radius and angle
q1, q2 = sp.symbols("q1 q2")  # Ex. 3: joint angles
l1, l2 = sp.symbols("l1 l2", positive=True)
q = sp.Symbol("q")  # Ex. 4: finger joint angle
a, b, R = sp.symbols("a b R", positive=True)
d = sp.Symbol("d", positive=True)  # Ex. 5: tendon distance from the backbone


def satellite(symbolic: bool = True) -> System:
    """Ex. 2: A = [[1, 0], [0, r]] on q = (r, φ); column 2 is not a gradient."""
    return make_system("satellite", (r, phi), sp.Matrix([[1, 0], [0, r]]), {},
                       [[6.6e6, 5.0e7], [-3.1416, 3.1416]], [4.2164e7, 0.0], symbolic)


def spring_mechanism() -> System:
    """Ex. 3: fully actuated, A = [[−l1 s1, l1 c1 + l2 c12], [0, l2 c12]]."""
    A = sp.Matrix([[-l1 * sp.sin(q1), l1 * sp.cos(q1) + l2 * sp.cos(q1 + q2)], [0, l2 * sp.cos(q1 + q2)]])
    return make_system("spring_mechanism", (q1, q2), A, {l1: 0.5, l2: 0.4}, [[0.1, 3.0], [-1.0, 1.0]], [1.0, 0.2])


def tendon_finger() -> System:
    """Ex. 4 (q > 0 branch): overactuated, A = [√(a² + b²) sin(atan(a/b) + q/2), −R]."""
    A = sp.Matrix([[sp.sqrt(a**2 + b**2) * sp.sin(sp.atan(a / b) + q / 2), -R]])
    return make_system("tendon_finger", (q,), A, {a: 0.01, b: 0.02, R: 0.015}, [[0.0, 1.5]], [0.3])


def pcc_symbols(bodies: int) -> tuple[sp.Symbol, ...]:
    """Ex. 5's q = (κ_i, φ_i, δL_i) body by body."""
    return sp.symbols(" ".join(f"kappa{i} phi{i} dL{i}" for i in range(1, bodies + 1)))


def pcc_matrix(qs: Sequence[sp.Symbol]) -> sp.Matrix:
    """Eq. (15), body by body (qs = (κ_i, φ_i, δL_i) per body), 3·bodies × 3."""
    r3 = sp.sqrt(3)
    rows = []
    for i in range(len(qs) // 3):
        k, p = qs[3 * i], qs[3 * i + 1]
        c, s = sp.cos(p), sp.sin(p)
        rows += [
            [-d * c, d * (c / 2 - r3 / 2 * s), d * (c / 2 + r3 / 2 * s)],
            [d * k * s, -d * k * (s / 2 + r3 / 2 * c), -d * k * (s / 2 - r3 / 2 * c)],
            [1, 1, 1],
        ]
    return sp.Matrix(rows)


def pcc(bodies: int = 2) -> System:
    """Ex. 5: the PCC robot's A(q) of eq. (15), d = 0.01 m, underactuated for bodies ≥ 2."""
    qs = pcc_symbols(bodies)
    return make_system(f"pcc{bodies}", qs, pcc_matrix(qs), {d: 0.01},
                       [[-20.0, 20.0], [-np.pi, np.pi], [-0.02, 0.02]] * bodies, [2.0, 0.3, 0.0] * bodies)

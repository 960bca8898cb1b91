"""The position Jacobian of the inverse dynamics, ∂(M q̈ + bias)/∂q (compiled, `kernel_position.py`), and ∂A/∂q of
linear-basis GVS rods (issue 12 item 2), against finite differences of the dynamics at random states; the tangent
operator's closed-form derivatives against the complex step; the derivative kernels unchanged by sharing helpers."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from collocate.soft import kernel_position as KP
from collocate.soft import rod_derivatives as RD
from collocate.soft.kernel_hessian import _tangent
from collocate.soft.lie import tangent_se3
from gvs_helpers import build_system, load, random_q, rod_cfg, tendon

DATA = Path(__file__).resolve().parents[1] / "data"
RTOL = 1e-6  # the brief's bound; measured 4e-11 (Sec. VII arm) and ≤ 5e-12 on the small rods


def _rel(a: np.ndarray, b: np.ndarray) -> float:
    return float(np.max(np.abs(a - b)) / np.max(np.abs(b)))


def _central(f, x: np.ndarray, scale: np.ndarray) -> np.ndarray:  # noqa: ANN001
    """4th-order central differences of f (→ (n,)) in each coordinate, step 1e-4 of the coordinate's scale:
    truncation ~h⁴, round-off ~ε|f|/h, both ≲ 1e-10 relative here."""
    cols = []
    for j in range(x.size):
        h = 1e-4 * scale[j]
        e = np.zeros(x.size)
        e[j] = h
        cols.append((-f(x + 2 * e) + 8 * f(x + e) - 8 * f(x - e) + f(x - 2 * e)) / (12 * h))
    return np.stack(cols, axis=1)


CHAMBER = {"type": "chamber", "area": "1e-5*(1 + X/L)", "span": [0.1, 0.3],
           "routing": {"kind": "helical", "radius": 0.005, "pitch": 0.2}}
HELICAL = {"type": "tendon", "span": [0.05, 0.4], "routing": {"kind": "helical", "radius": 0.006, "pitch": 0.15}}

RODS = {
    "one segment, torsion and bending, no gravity": rod_cfg({"torsion": 0, "bend_y": 1, "bend_z": 0},
                                                            actuators=[tendon(0.006, 40.0)]),
    "one segment, all modes order 2, gravity": rod_cfg({m: 2 for m in ("torsion", "bend_y", "bend_z", "stretch",
                                                                         "shear_y", "shear_z")},
                                                        gravity=(1.0, 2.0, -9.81), actuators=[tendon(0.007, 30.0)],
                                                        gauss=4, viscosity=50.0),
    "two segments, tapered, tendons and a chamber, gravity": rod_cfg(
        {"torsion": 1, "bend_y": 3, "bend_z": 2, "stretch": 0}, gravity=(0.0, 0.0, -9.81), segments=2,
        radius=[0.012, 0.008], actuators=[tendon(0.006, 30.0), HELICAL, CHAMBER], viscosity=100.0),
    "two segments, chambers only, no gravity": rod_cfg({"bend_y": 2, "bend_z": 2, "stretch": 1}, segments=2,
                                                       actuators=[CHAMBER, {**CHAMBER, "span": [0.2, 0.4]}]),
}


def _systems():
    yield from ((k, build_system(cfg)) for k, cfg in RODS.items())
    yield from ((name, load(name)) for name in ("soft_arm", "fluidic_rod"))


@pytest.mark.parametrize("label,system", list(_systems()), ids=lambda v: v if isinstance(v, str) else "")
def test_inverse_dynamics_position_jacobian_matches_central_differences(label: str, system) -> None:  # noqa: ANN001
    rng = np.random.default_rng(5)
    scale = system.domain[:, 1] - system.domain[:, 0]
    for _ in range(3):
        q = random_q(system, rng, 0.6)
        qd = rng.normal(size=system.n) * 0.5 * scale
        qdd = rng.normal(size=system.n) * 5.0 * scale

        def ID(x: np.ndarray) -> np.ndarray:
            d = system.dynamics(x, qd)
            return d.M @ qdd + d.bias

        got = system.inverse_dynamics_jacobian(q, qd, qdd)
        assert _rel(got, _central(ID, q, scale)) <= RTOL, label
        # at rest it is the potential's Hessian (M q̈ and c vanish; ∂bias/∂q = ∇²U)
        np.testing.assert_allclose(system.inverse_dynamics_jacobian(q, 0 * qd, 0 * qdd), system.potential_hessian(q),
                                   rtol=0, atol=1e-9 * np.max(np.abs(system.potential_hessian(q))))


@pytest.mark.parametrize("label,system", list(_systems()), ids=lambda v: v if isinstance(v, str) else "")
def test_actuation_jacobian_matches_central_differences_and_the_input_stiffness(label: str, system) -> None:  # noqa: ANN001
    rng = np.random.default_rng(6)
    scale = system.domain[:, 1] - system.domain[:, 0]
    q = random_q(system, rng, 0.6)
    u = rng.uniform(0.5, 2.0, system.m)
    dA = system.actuation_jacobian(q)
    assert dA.shape == (system.n, system.m, system.n)
    fd = np.stack([_central(lambda x: system.actuation_matrix(x)[:, i], q, scale)  # noqa: B023
                   for i in range(system.m)], axis=1)
    assert _rel(dA, fd) <= RTOL, label
    np.testing.assert_allclose(np.einsum("kij,i->kj", dA, u), system.input_stiffness(q, u), rtol=0,
                               atol=1e-12 * np.max(np.abs(system.input_stiffness(q, u))))


@pytest.mark.parametrize("theta", [0.05, 0.4, 0.9, 2.5])  # both sides of the series / closed-form switches
def test_tangent_operator_derivatives_in_closed_form_match_the_complex_step(theta: float) -> None:
    rng = np.random.default_rng(int(theta * 100))
    w = rng.normal(size=3)
    Om = np.concatenate([theta * w / np.linalg.norm(w), rng.normal(size=3)])
    v = rng.normal(size=6)
    T, dTs, pw = np.empty((6, 6)), np.empty((6, 6, 6)), np.empty((5, 6, 6))
    f0, f1, f2, work, H2 = np.empty(4), np.empty(4), np.empty(4), np.empty((2, 6, 6)), np.empty((6, 6))
    KP._tangent_jet(Om, T, dTs, pw, f0, f1, f2, work)
    np.testing.assert_allclose(T, tangent_se3(Om), rtol=0, atol=1e-14)
    cs = 1e-30
    work_c = [np.empty((6, 6), dtype=complex) for _ in range(5)]

    def T_c(z: np.ndarray) -> np.ndarray:
        _tangent(z, *work_c)
        return work_c[0].copy()

    for a in range(6):
        e = np.zeros(6)
        e[a] = 1.0
        np.testing.assert_allclose(dTs[a], T_c(Om + 1j * cs * e).imag / cs, rtol=0, atol=1e-13)
    # ∂(dT_Ω[v] v)/∂Ω: central differences of the complex-step dT[v] v (truncation ~h², h = 1e-5)
    KP._tangent_curvature(Om, v, pw, f0, f1, f2, H2)
    G = lambda x: T_c(x + 1j * cs * v).imag @ v / cs  # noqa: E731
    h = 1e-5
    fd = np.stack([(G(Om + h * e) - G(Om - h * e)) / (2 * h) for e in np.eye(6)], axis=1)
    np.testing.assert_allclose(H2, fd, rtol=0, atol=1e-8 * np.max(np.abs(fd)))


def test_models_without_a_linear_basis_keep_the_finite_difference_path() -> None:
    pcc = load("pcc_soft")
    assert pcc.inverse_dynamics_jacobian is None and pcc.actuation_jacobian is None
    assert load("spring_mechanism").inverse_dynamics_jacobian is None  # rigid / YAML systems
    with pytest.raises(ValueError, match="linear strain basis"):
        RD.inverse_dynamics_position_jacobian(pcc.extras["rod"](), np.zeros(pcc.n), np.zeros(pcc.n), np.zeros(pcc.n))


@pytest.mark.parametrize("name", ["soft_arm", "uniform_rod", "fluidic_rod"])
def test_shared_forward_pass_leaves_the_kernels_at_round_off(name: str) -> None:
    """The derivative kernels share `_magnus_step` and `_jacobian_step_tangent` (one forward pass, not a fourth
    copy): M, bias, the gravity Hessian and ∂bias/∂q̇ at fixed states are those of the kernels before the sharing
    (commit 679c2a6, stored in tests/data/gvs_kernels_679c2a6.npz) to round-off. Not bit for bit: the file was
    written on one machine and BLAS kernels round differently on other CPUs, and the gravity Hessian is now an
    adjoint (forward–backward) sweep whose sums run in another order (measured: 6e-15 relative)."""
    ref = np.load(DATA / "gvs_kernels_679c2a6.npz")
    system = load(name)
    rod = system.extras["rod"]()
    q, qd = ref[f"{name}_q"], ref[f"{name}_qdot"]
    d = system.dynamics(q, qd)

    def same(a: np.ndarray, b: np.ndarray) -> None:  # round-off of a few dozen operations on the largest entry
        np.testing.assert_allclose(a, b, rtol=0, atol=1e-13 * np.max(np.abs(b)))

    same(d.M, ref[f"{name}_M"])
    same(d.bias, ref[f"{name}_bias"])
    same(RD.potential_hessian(rod, q), ref[f"{name}_H"])
    same(RD.bias_velocity_jacobian(rod, q, qd), ref[f"{name}_V"])

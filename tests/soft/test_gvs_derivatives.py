"""Cross-checks of analytic derivatives against finite differences: A = ±∂L/∂q = J_yᵀ for every routing,
τ_g = −∇U_g, ∂U_K/∂q, body twist and J̇ q̇ of the Magnus recursion, M symmetric positive definite."""

import numpy as np
import pytest
from gvs_helpers import build_system, load_conf, random_q, rod_cfg, tendon


def fd(f, q, direction=None, h=1e-4):
    """4th-order central difference of f along each unit vector (or along ``direction``)."""
    dirs = np.eye(q.size) if direction is None else direction[None, :]
    cols = [(-f(q + 2 * h * e) + 8 * f(q + h * e) - 8 * f(q - h * e) + f(q - 2 * h * e)) / (12 * h) for e in dirs]
    return np.stack(cols, -1) if direction is None else cols[0]


ROUTINGS = {
    "straight": tendon(0.007, 30.0),
    "oblique": {"type": "tendon", "span": [0.0, 0.25], "routing": {"kind": "oblique", "distance_start": 0.009, "distance_end": 0.004, "angle_deg": 100}},
    "helical": {"type": "tendon", "span": [0.05, 0.4], "routing": {"kind": "helical", "radius": 0.006, "pitch": 0.15, "phase_deg": 45}},
    "expression": {"type": "tendon", "routing": {"kind": "expression", "y": "0.006*cos(3*X/L)", "z": "0.004*sin(pi*X/L) - 0.001"}},
    "chamber_helical": {"type": "chamber", "area": "1e-5*(1 + X/L)", "span": [0.1, 0.3], "routing": {"kind": "helical", "radius": 0.005, "pitch": 0.2}},
}
ALL = {m: 2 for m in ("torsion", "bend_y", "bend_z", "stretch", "shear_y", "shear_z")}


def _all_routings_rod():
    cfg = rod_cfg(ALL, gravity=(1.0, 2.0, -9.81), actuators=list(ROUTINGS.values()), radius=[0.012, 0.008], segments=2, gauss=4, viscosity=100.0)
    return build_system(cfg)


@pytest.mark.parametrize("which", ["all_routings", "soft_arm", "pcc_soft"])
def test_actuation_matrix_is_gradient_of_actuation_coordinates(which, soft_arm, pcc_soft):
    s = {"all_routings": _all_routings_rod, "soft_arm": lambda: soft_arm, "pcc_soft": lambda: pcc_soft}[which]()
    rng = np.random.default_rng(7)
    for _ in range(3):
        q = random_q(s, rng)
        A = s.actuation_matrix(q)
        scale = np.abs(s.domain).max(axis=1)
        Jy = fd(lambda x: s.actuation_coordinates(q + scale * x), np.zeros(s.n), h=1e-3) / scale[None, :]
        err = np.abs(A - Jy.T).max() / np.abs(A).max()
        assert err <= 1e-10, err  # measured ~1e-13 (4th-order FD); the issue asks for 1e-7
        _, y = s.dynamics(q, 0 * q)[2:]
        # dynamics may run the compiled kernel: same quadrature, round-off differences only
        np.testing.assert_allclose(y, s.actuation_coordinates(q), rtol=0, atol=1e-15 * max(1.0, np.abs(y).max()))


@pytest.mark.parametrize("which", ["all_routings", "soft_arm", "pcc_soft"])
def test_gravity_force_and_elastic_force_are_potential_gradients(which, soft_arm, pcc_soft):
    s = {"all_routings": _all_routings_rod, "soft_arm": lambda: soft_arm, "pcc_soft": lambda: pcc_soft}[which]()
    rod = s.extras["rod"]()
    rng = np.random.default_rng(11)
    q = random_q(s, rng)
    scale = np.abs(s.domain).max(axis=1)
    grad_fd = fd(lambda x: np.atleast_1d(rod.gravity_potential(q + scale * x)), np.zeros(s.n), h=1e-3)[0] / scale
    tau_g = rod.gravity_force(q)
    assert np.abs(tau_g + grad_fd).max() / np.abs(tau_g).max() <= 1e-10
    dU_fd = fd(lambda x: np.atleast_1d(s.potential(q + scale * x)), np.zeros(s.n), h=1e-3)[0] / scale
    dU = s.potential_gradient(q)
    assert np.abs(dU - dU_fd).max() / np.abs(dU).max() <= 1e-10


@pytest.mark.parametrize("which", ["all_routings", "soft_arm", "pcc_soft"])
def test_twist_and_jdot_qdot_match_finite_differences(which, soft_arm, pcc_soft):
    s = {"all_routings": _all_routings_rod, "soft_arm": lambda: soft_arm, "pcc_soft": lambda: pcc_soft}[which]()
    rod = s.extras["rod"]()
    rng = np.random.default_rng(5)
    q = random_q(s, rng)
    qd = rng.normal(size=s.n) * np.abs(s.domain).max(axis=1)
    kin = rod.kinematics(q, qd)
    gi = rod.gauss_idx
    h = 1e-5
    # η = (g⁻¹ ġ)^∨ along q(t) = q + t q̇
    gdot = fd(lambda x: rod.kinematics(x).g[gi].reshape(-1), q, direction=qd, h=h).reshape(-1, 4, 4)
    etah = np.linalg.inv(kin.g[gi]) @ gdot
    eta = np.concatenate([np.stack([etah[:, 2, 1], etah[:, 0, 2], etah[:, 1, 0]], -1), etah[:, :3, 3]], -1)
    assert np.abs(eta - kin.eta).max() / np.abs(kin.eta).max() <= 1e-8
    np.testing.assert_allclose(kin.eta, np.einsum("gai,i->ga", kin.J, qd), rtol=0, atol=1e-12 * np.abs(kin.eta).max())
    # J̇ q̇ = d/dt J(q + t q̇) q̇ (q̈ = 0 along the line)
    Jdot = fd(lambda x: rod.kinematics(x).J.reshape(-1), q, direction=qd, h=h).reshape(kin.J.shape)
    ref = np.einsum("gai,i->ga", Jdot, qd)
    assert np.abs(kin.Jdot_qdot - ref).max() / np.abs(ref).max() <= 1e-7


@pytest.mark.parametrize("which", ["all_routings", "soft_arm", "pcc_soft"])
def test_mass_matrix_symmetric_positive_definite(which, soft_arm, pcc_soft):
    s = {"all_routings": _all_routings_rod, "soft_arm": lambda: soft_arm, "pcc_soft": lambda: pcc_soft}[which]()
    rng = np.random.default_rng(2)
    for _ in range(4):
        q = random_q(s, rng, 0.9)
        if which == "pcc_soft":
            q[[0, 3]] = np.sign(q[[0, 3]]) * np.maximum(np.abs(q[[0, 3]]), 0.05)  # M is singular at κ_i = 0
        M = s.dynamics(q, np.zeros(s.n)).M
        np.testing.assert_allclose(M, M.T, rtol=0, atol=1e-15 * np.abs(M).max())
        assert np.linalg.eigvalsh(M).min() > 0


def test_coriolis_satisfies_property_one(soft_arm):
    """q̇ᵀ c(q, q̇) = ½ q̇ᵀ Ṁ q̇ (skew-symmetry of Ṁ − 2C along q̇), with Ṁ by finite differences."""
    for s in (soft_arm, _all_routings_rod()):
        rod = s.extras["rod"]()
        rng = np.random.default_rng(9)
        q = random_q(s, rng)
        qd = rng.normal(size=s.n) * np.abs(s.domain).max(axis=1)
        dyn = s.dynamics(q, qd)
        c = dyn.bias - s.potential_gradient(q) - s.damping_matrix(q) @ qd
        Mdot = fd(lambda x: rod.mass_matrix(x).reshape(-1), q, direction=qd, h=1e-5).reshape(s.n, s.n)
        lhs, rhs = qd @ c, 0.5 * qd @ Mdot @ qd
        assert abs(lhs - rhs) <= 1e-7 * abs(rhs)


def test_shipped_soft_arm_dimensions(soft_arm):
    assert (soft_arm.n, soft_arm.m) == (15, 8)
    assert soft_arm.coordinates[:8] == tuple(f"act_{t}" for t in ("t1", "t2", "t3", "t4", "t5", "t6", "h1", "h2"))
    swapped = build_system(load_conf("system", "soft_arm"), load_conf("actuation", "helical_pair"))
    assert (swapped.n, swapped.m) == (15, 2)  # same rod, other inputs
    q = random_q(soft_arm, np.random.default_rng(0))
    np.testing.assert_allclose(swapped.dynamics(q, q).M, soft_arm.dynamics(q, q).M, rtol=0, atol=0)
    np.testing.assert_allclose(swapped.actuation_matrix(q), soft_arm.actuation_matrix(q)[:, 6:], rtol=1e-12, atol=1e-15)


@pytest.mark.parametrize("which", ["all_routings", "pcc_soft"])
def test_jacobian_dot_matrix(which, pcc_soft):
    s = {"all_routings": _all_routings_rod, "pcc_soft": lambda: pcc_soft}[which]()
    rod = s.extras["rod"]()
    rng = np.random.default_rng(12)
    q = random_q(s, rng)
    qd = rng.normal(size=s.n) * np.abs(s.domain).max(axis=1)
    Jdot = rod.jacobian_dot(q, qd)
    ref = fd(lambda x: rod.kinematics(x).J.reshape(-1), q, direction=qd, h=1e-5).reshape(Jdot.shape)
    assert np.abs(Jdot - ref).max() / np.abs(ref).max() <= 1e-7
    kin = rod.kinematics(q, qd)
    np.testing.assert_allclose(np.einsum("gai,i->ga", Jdot, qd), kin.Jdot_qdot, rtol=0, atol=1e-12 * np.abs(kin.Jdot_qdot).max())


def test_actuation_coordinates_are_length_changes(soft_arm, pcc_soft):
    """y = ∓(L(q) − L(q*)) (tendons / chambers), accumulated without cancellation (see Rod.actuation)."""
    for s in (soft_arm, pcc_soft, _all_routings_rod()):
        rod = s.extras["rod"]()
        q = random_q(s, np.random.default_rng(30))
        expected = rod.sign_act * (rod.actuator_lengths(q) - rod.actuator_lengths(s.reference))
        np.testing.assert_allclose(s.actuation_coordinates(q), expected, rtol=0, atol=4e-16 * rod.actuator_lengths(q).max())
        np.testing.assert_allclose(s.actuation_coordinates(s.reference), 0.0, atol=0)

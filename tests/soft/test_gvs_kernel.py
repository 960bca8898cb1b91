"""The compiled kernel (numba) and the numpy path of Rod.dynamics agree to round-off."""

import numpy as np
import pytest
from gvs_helpers import build_rod, build_system, load_conf, random_q, rod_cfg, tendon

from collocate.soft import kernel
from collocate.core.system import ModelError


@pytest.mark.parametrize("name", ["soft_arm", "uniform_rod", "fluidic_rod", "no_actuator"])
def test_backends_agree(name):
    if name == "no_actuator":  # also: gravity off-axis and a rotated, shifted base
        cfg = {**rod_cfg({"torsion": 1, "bend_y": 2, "stretch": 0}, gravity=(0.3, -1, -9.81)), "base": {"position": [0.1, 0, 2], "rpy_deg": [10, -30, 45]}}
    else:
        cfg = load_conf("system", name)
    if not kernel.available():
        pytest.skip("numba is not installed: no compiled kernel to compare (the fallback is tested below)")
    s = build_system(cfg)
    rod = s.extras["rod"]()
    assert rod.backend == "numba" and rod.dynamics_kernel is kernel.dynamics_kernel
    rng = np.random.default_rng(3)
    for _ in range(3):
        q = random_q(s, rng, 0.8)
        qd = rng.normal(size=s.n) * np.abs(s.domain).max(axis=1)
        fast, ref = rod.dynamics(q, qd), rod.dynamics_numpy(q, qd)
        for a, b in zip(fast, ref):
            assert a.shape == b.shape
            np.testing.assert_allclose(a, b, rtol=0, atol=1e-13 * np.abs(b).max(initial=0.0))
        np.testing.assert_array_equal(fast.M, fast.M.T)


def test_without_numba_auto_falls_back_to_numpy_and_numba_is_an_error(monkeypatch):
    """What a machine without numba sees (simulated, so it runs everywhere)."""
    monkeypatch.setattr(kernel, "available", lambda: False)
    cfg = load_conf("system", "uniform_rod")
    assert build_rod(cfg).backend == "numpy"
    with pytest.raises(ModelError, match="numba"):
        build_rod({**cfg, "backend": "numba"})


def test_backend_option_numpy_is_honoured():
    cfg = {**rod_cfg({"bend_y": 1}, actuators=[tendon(0.005, 0.0)]), "backend": "numpy"}
    rod = build_rod(cfg)
    assert rod.backend == "numpy" and rod.dynamics_kernel is None and rod.kernel_args is None


@pytest.mark.parametrize("name", ["soft_arm", "pcc_soft"])
def test_node_poses_and_stacked_poses_equal_the_full_kinematics_bit_for_bit(name, request):
    """The pose-only path (tip, gravity potential, backbone frames of a stored run) computes what the full
    kinematics computes, and a stack of configurations gives each one's poses: same bits, linear or not."""
    system = request.getfixturevalue(name)
    rod = system.extras["rod"]()
    rng = np.random.default_rng(7)
    Q = np.stack([random_q(system, rng) for _ in range(3)])
    X = np.linspace(0.0, rod.L, 9)
    for q in Q:
        assert np.array_equal(rod.node_poses(q), rod.kinematics(q).g)
        assert np.array_equal(rod.tip_pose(q), rod.kinematics(q).g[-1])
    stacked = rod.poses(Q, X)
    assert stacked.shape == (3, 9, 4, 4)
    for q, g in zip(Q, stacked):
        one = rod.poses(q, X)
        assert np.array_equal(g, one)
        assert np.allclose(one[-1], rod.tip_pose(q), rtol=0, atol=1e-12)  # X = L: the tip
    assert np.array_equal(rod.backbone(Q, 9), stacked[..., :3, 3])


@pytest.mark.parametrize("name", ["soft_arm", "pcc_soft"])
def test_stacked_node_poses_tips_and_potentials_equal_one_configuration_at_a_time_bit_for_bit(name, request):
    """What the simulator reads along a stored run (``System.poses_and_potentials``: the node poses of the whole
    stack in one chain) has, row by row, the bits of ``tip_pose`` and ``potential`` of that row alone."""
    system = request.getfixturevalue(name)
    rod = system.extras["rod"]()
    rng = np.random.default_rng(11)
    Q = np.stack([random_q(system, rng) for _ in range(5)])
    nodes = rod.node_poses(Q)
    assert nodes.shape == (5, rod.h.size + 1, 4, 4)
    tips, U = system.poses_and_potentials(Q)
    assert tips.shape == (5, 4, 4) and U.shape == (5,)
    for q, g, tip, u in zip(Q, nodes, tips, U):
        assert np.array_equal(g, rod.node_poses(q))
        assert np.array_equal(tip, system.tip_pose(q))
        assert u.tobytes() == np.float64(system.potential(q)).tobytes()

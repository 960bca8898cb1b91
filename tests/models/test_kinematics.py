"""``kinematics:`` of analytic systems (collocate.models.kinematics): backbone and tip pose from config text."""

from __future__ import annotations

import numpy as np
import pytest

from collocate.core.system import ModelError
from collocate.models.registry import build_system
from shipped_systems import load

TWO_LINK = {
    "name": "two_link",
    "coordinates": ["a1", "a2"],
    "parameters": {"L1": 0.7, "L2": 0.3},
    "kinetic_energy": "(a1_dot**2 + a2_dot**2)/2",
    "actuation_matrix": [["1", "0"], ["0", "1"]],
    "domain": {"a1": ["-pi", "pi"], "a2": ["-pi", "pi"]},
    "kinematics": {
        "points": {
            "base": [0, 0],
            "elbow": ["L1*cos(a1)", "L1*sin(a1)"],
            "tip": ["L1*cos(a1) + L2*cos(a1 + a2)", "L1*sin(a1) + L2*sin(a1 + a2)", "0"],
        },
    },
}


def forward_kinematics(q: np.ndarray, l1: float = 0.7, l2: float = 0.3) -> np.ndarray:
    """Analytic planar 2-link forward kinematics: base, elbow, tip (3, 3), z = 0."""
    elbow = l1 * np.array([np.cos(q[0]), np.sin(q[0]), 0.0])
    return np.array([np.zeros(3), elbow, elbow + l2 * np.array([np.cos(q[0] + q[1]), np.sin(q[0] + q[1]), 0.0])])


def test_two_link_chain_matches_the_analytic_forward_kinematics_at_random_q() -> None:
    system = build_system(TWO_LINK)
    rng = np.random.default_rng(3)
    for q in rng.uniform(-np.pi, np.pi, size=(20, 2)):
        fk = forward_kinematics(q)
        np.testing.assert_allclose(system.extras["backbone"](q), fk, rtol=0, atol=1e-14)
        T = system.tip_pose(q)
        np.testing.assert_allclose(T[:3, 3], fk[-1], rtol=0, atol=1e-14)
        # x along the last link, z the plane's normal, a proper rotation
        np.testing.assert_allclose(T[:3, 0], [np.cos(q.sum()), np.sin(q.sum()), 0.0], atol=1e-14)
        np.testing.assert_allclose(T[:3, 2], [0.0, 0.0, 1.0], atol=1e-14)
        np.testing.assert_allclose(T[:3, :3] @ T[:3, :3].T, np.eye(3), atol=1e-14)
        assert np.linalg.det(T[:3, :3]) == pytest.approx(1.0)


def test_chain_and_tip_select_points_and_parameters_change_the_geometry() -> None:
    spec = dict(TWO_LINK, parameters={"L1": 1.0, "L2": 0.5},
                kinematics={**TWO_LINK["kinematics"], "chain": ["base", "tip"], "tip": "elbow"})
    system = build_system(spec)
    q = np.array([0.3, -0.8])
    fk = forward_kinematics(q, 1.0, 0.5)
    np.testing.assert_allclose(system.extras["backbone"](q), fk[[0, 2]], atol=1e-14)
    np.testing.assert_allclose(system.extras["kinematic_points"](q), fk, atol=1e-14)
    np.testing.assert_allclose(system.tip_pose(q)[:3, 3], fk[1], atol=1e-14)


@pytest.mark.parametrize(
    ("kinematics", "message"),
    [
        ({"points": {}}, "points"),
        ({"points": {"p": ["x9", "0"]}}, "kinematics.points.p.x"),
        ({"points": {"p": ["1"]}}, "a point is"),
        ({"points": {"p": [0, 0]}, "chain": ["p", "nowhere"]}, "not a declared point"),
        ({"points": {"p": [0, 0]}, "tip": "nowhere"}, "not a declared point"),
        ({"points": {"p": [0, 0]}, "links": []}, "unknown key"),
        ({"points": {"p": ["1/(a1 - a1)", 0]}}, "kinematics"),
        ({"points": {"__import__": [0, 0]}}, "point name"),
    ],
)
def test_malformed_kinematics_is_one_model_error_naming_the_field(kinematics: dict, message: str) -> None:
    with pytest.raises(ModelError, match=message):
        build_system(dict(TWO_LINK, kinematics=kinematics))


@pytest.mark.parametrize(
    ("name", "q", "tip"),
    [
        ("spring_mechanism", [0.4, 0.9], lambda q: [0.5 * np.cos(q[0]) + 0.4 * np.cos(q.sum()),
                                                   0.5 * np.sin(q[0]) + 0.4 * np.sin(q.sum()), 0.0]),
        ("cartesian_forces", [0.2, -0.5, 0.7], lambda q: [
            0.5 * np.cos(q[0]) + 0.4 * np.cos(q[:2].sum()) + 0.3 * np.cos(q.sum()),
            0.5 * np.sin(q[0]) + 0.4 * np.sin(q[:2].sum()) + 0.3 * np.sin(q.sum()), 0.0]),
        ("tendon_finger", [0.6], lambda q: [0.05 * np.cos(q[0]), 0.05 * np.sin(q[0]), 0.0]),
    ],
)
def test_shipped_rigid_systems_declare_their_links(name: str, q: list, tip) -> None:
    system = load(name)
    qv = np.array(q)
    np.testing.assert_allclose(system.tip_pose(qv)[:3, 3], tip(qv), atol=1e-14)
    assert system.extras["backbone"](qv).shape[1] == 3


def test_cartesian_forces_kinematics_agree_with_its_force_points() -> None:
    """The declared joints are the points the forces act at (extras['points'] of the factory)."""
    system = load("cartesian_forces")
    qv = np.array([0.3, 0.4, -1.1])
    np.testing.assert_allclose(system.extras["backbone"](qv)[:, :2], system.extras["points"](qv), atol=1e-14)

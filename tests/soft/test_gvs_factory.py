"""The gvs factory and configs: shipped systems build through the registry, routings swap, the sampling
box, extras, bases, and the whitelisted expression parser."""

import numpy as np
import pytest
from gvs_helpers import CONF, build_system, load_conf, rod_cfg

from collocate.soft.bases import BasisContext, build_blocks
from collocate.soft.abscissa import expression_function, parse_expression
from collocate.soft.factory import build_segments
from collocate.core.system import ModelError

SHIPPED = {"soft_arm": (15, 8), "soft_arm_bending_first": (15, 8), "uniform_rod": (10, 3), "pcc_soft": (6, 3), "fluidic_rod": (7, 3)}


@pytest.mark.parametrize("name", sorted(SHIPPED))
def test_shipped_systems_build(name):
    s = build_system(load_conf("system", name))
    assert (s.n, s.m) == SHIPPED[name]
    assert s.domain.shape == (s.n, 2) and np.all(s.domain[:, 0] < s.domain[:, 1])
    q = np.zeros(s.n) if name != "pcc_soft" else np.array([0.3, 0.5, 0.0, 0.2, -1.0, 0.0])
    dyn = s.dynamics(q, np.zeros(s.n))
    assert dyn.M.shape == (s.n, s.n) and dyn.A.shape == (s.n, s.m) and dyn.y.shape == (s.m,)
    np.testing.assert_allclose(s.actuation_coordinates(s.reference), 0.0, atol=1e-15)  # y(q*) = 0
    assert np.linalg.eigvalsh(s.dynamics(s.reference, np.zeros(s.n)).M).min() > 0
    assert s.tip_pose(q).shape == (4, 4) and "tip_pose" not in s.extras  # a field of the contract
    bb = s.extras["backbone"](q)
    assert bb.shape[1] == 3
    np.testing.assert_allclose(bb[-1], s.tip_pose(q)[:3, 3], atol=1e-14)


def test_soft_arm_reads_phi_u_literally_and_keeps_the_bending_first_variant():
    """Issue 8, item 2: the printed Φ_u rows are the first three strain components (torsion, bend_y, bend_z
    with the angular part first): torsion P0–P2, bend_y P0–P2, bend_z P0. The variant differs only there."""
    literal, variant = load_conf("system", "soft_arm"), load_conf("system", "soft_arm_bending_first")
    phi_u = ("s0_torsion_P0", "s0_torsion_P1", "s0_torsion_P2", "s0_bend_y_P0", "s0_bend_y_P1", "s0_bend_y_P2",
             "s0_bend_z_P0")
    assert build_system(literal).coordinates[8:] == phi_u
    assert build_system(variant).coordinates[8:] == ("s0_bend_y_P0", "s0_bend_y_P1", "s0_bend_y_P2",
                                                     "s0_bend_z_P0", "s0_bend_z_P1", "s0_bend_z_P2", "s0_torsion_P0")
    for cfg in (literal, variant):
        del cfg["name"], cfg["description"]
    assert literal.pop("strain")[0] == variant.pop("strain")[0]  # the actuation block
    assert literal == variant  # the copy is kept in step with the default


@pytest.mark.parametrize("routing", sorted(p.stem for p in (CONF / "actuation").glob("*.yaml")))
def test_actuation_group_swaps_routing_of_same_rod(routing):
    base = build_system(load_conf("system", "uniform_rod"))
    s = build_system(load_conf("system", "uniform_rod"), load_conf("actuation", routing))
    assert s.n == base.n and s.m == len(load_conf("actuation", routing)["actuators"])
    q = np.linspace(-0.5, 0.5, s.n)
    np.testing.assert_allclose(s.potential_gradient(q), base.potential_gradient(q), rtol=0, atol=0)


def test_domain_half_widths_follow_the_documented_rule():
    """Straight rod, constant bend_z column: q alone bends by ∫|k| = q L ≤ angle; stretch ≤ strain."""
    cfg = rod_cfg({"bend_z": 0, "stretch": 0})
    cfg["domain"] = {"angle": 0.6, "strain": 0.02}
    s = build_system(cfg)
    np.testing.assert_allclose(s.domain, [[-0.6 / 0.4, 0.6 / 0.4], [-0.02, 0.02]], rtol=1e-12)


def test_base_pose_and_gravity_are_configurable():
    cfg = rod_cfg({"bend_z": 0})
    cfg["base"] = {"position": [1.0, 2.0, 3.0], "rpy_deg": [0.0, 0.0, 90.0]}
    s = build_system(cfg)
    np.testing.assert_allclose(s.tip_pose(np.zeros(1))[:3, 3], [1.0, 2.4, 3.0], atol=1e-15)


def test_piecewise_and_expression_bases():
    segs = build_segments(rod_cfg({"bend_z": 0}, segments=2))
    ctx = BasisContext(segs, 0.4)
    (pc,) = build_blocks([{"kind": "piecewise_constant", "modes": ["bend_y"], "pieces": 2, "segments": [1]}], ctx)
    X = np.array([0.1, 0.25, 0.35])
    np.testing.assert_array_equal(pc.evaluate(X)[:, 1, :], [[0, 0], [1, 0], [0, 1]])
    (ex,) = build_blocks([{"kind": "expression", "columns": [{"bend_y": "6*(X/L)**2 - 6*X/L + 1", "torsion": "sin(pi*X/L)"}]}], ctx)
    v = ex.evaluate(X)[:, :, 0]
    np.testing.assert_allclose(v[:, 1], 6 * (X / 0.4) ** 2 - 6 * X / 0.4 + 1, rtol=0, atol=1e-15)
    np.testing.assert_allclose(v[:, 0], np.sin(np.pi * X / 0.4), rtol=1e-15)
    (lg,) = build_blocks([{"kind": "legendre", "orders": {"stretch": 2}}], ctx)
    assert lg.n == 6  # 3 per segment
    np.testing.assert_allclose(lg.evaluate(np.array([0.05]))[0, 3, :3], [1, -0.5, -0.125])  # P_k(2x−1), x = 1/4


@pytest.mark.parametrize(
    "text", ["__import__('os')", "X.real", "open", "(lambda: 1)()", "X if X else 1", "sin(X, 2)", "[X]", "y*2", "X @ X"]
)
def test_expression_parser_rejects_everything_outside_whitelist(text):
    with pytest.raises(ModelError):
        parse_expression(text)


def test_expression_values_and_derivatives():
    f, df = expression_function("0.01*sin(2*pi*X/L) + X**2/L - sqrt(1 + X)", 0.4)
    X = np.array([0.0, 0.1, 0.33])
    np.testing.assert_allclose(f(X), 0.01 * np.sin(2 * np.pi * X / 0.4) + X**2 / 0.4 - np.sqrt(1 + X), rtol=1e-15)
    np.testing.assert_allclose(df(X), 0.01 * 2 * np.pi / 0.4 * np.cos(2 * np.pi * X / 0.4) + 2 * X / 0.4 - 0.5 / np.sqrt(1 + X), rtol=1e-14)
    c, dc = expression_function("3", 0.4)
    np.testing.assert_array_equal(c(X), [3.0, 3.0, 3.0])
    np.testing.assert_array_equal(dc(X), [0.0, 0.0, 0.0])


def test_config_errors_are_model_errors():
    cfg = rod_cfg({"bend_q": 1})
    with pytest.raises(ModelError, match="unknown strain mode"):
        build_system(cfg)
    cfg = rod_cfg({"bend_y": 1}, actuators=[{"routing": {"kind": "zigzag"}}])
    with pytest.raises(ModelError, match="unknown routing"):
        build_system(cfg)
    cfg = rod_cfg({"bend_y": 1}, actuators=[{"span": [0.3, 0.1]}])
    with pytest.raises(ModelError, match="span"):
        build_system(cfg)


def test_factory_accepts_omegaconf_nodes():
    from omegaconf import OmegaConf

    plain = build_system(load_conf("system", "uniform_rod"), load_conf("actuation", "helical_pair"))
    node = build_system(OmegaConf.create(load_conf("system", "uniform_rod")), OmegaConf.create(load_conf("actuation", "helical_pair")))
    q = np.linspace(-0.3, 0.3, plain.n)
    np.testing.assert_array_equal(node.actuation_matrix(q), plain.actuation_matrix(q))
    assert node.coordinates == plain.coordinates and "helical_pair" in node.description

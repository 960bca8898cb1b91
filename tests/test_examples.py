"""The shipped ``examples/`` config dir, end to end through every stage of ``collocate run``.

Each example is run as a user would (``collocate run --config-dir examples +experiment=NAME``, in a fresh
folder) and its artifacts are read back: honest verdicts (collocated, verified, certified, every run
``success``) and the physics (θ_a at the last target, inputs bounded, the state inside the domain).
"""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pytest
import yaml

from cli_runner import collocate
from omegaconf import OmegaConf

from collocate.artifacts.schema import read_artifact
from collocate.models.registry import build_system
from collocate.core.expressions import parse_number

EXAMPLES_DIR = Path(__file__).resolve().parents[1] / "examples"

#: name → (tolerance on the final |θ_a − θ_ad| (m), bound on the peak |u| (N)), from the physics: the arm's
#: PD+ settles to round-off in each 2-s window and pushes ≤ ≈ 45 N (step) + 10 N (gravity); the cart-pole's
#: pendulum still swings a little after 5 s (sub-mm cart error) and the cart never needs more than k_p·0.5 m.
EXPECTED = {"two_link_arm": (1e-6, 100.0), "cartpole": (2e-3, 6.0)}


def _domain(system: str) -> np.ndarray:
    """(n, 2) bounds of the example's ``domain`` (numbers such as ``-pi`` through the whitelist parser)."""
    cfg = yaml.safe_load((EXAMPLES_DIR / "system" / f"{system}.yaml").read_text())
    return np.array([[parse_number(str(v), f"domain.{c}") for v in cfg["domain"][c]] for c in cfg["coordinates"]], dtype=float)


@pytest.mark.parametrize("system", sorted(EXPECTED))
def test_example_runs_through_every_stage_with_sensible_gains(tmp_path: Path, system: str) -> None:
    res = collocate("run", "--config-dir", str(EXAMPLES_DIR), f"+experiment={system}", cwd=tmp_path, timeout=120)
    assert res.returncode == 0, res.stderr
    folders = sorted(p.parent for p in (tmp_path / "outputs" / system).glob("*/model.h5"))
    assert len(folders) == 1, folders  # one run, one results folder (outputs/<system>/<key>/)
    out = folders[0]
    arts = {s: read_artifact(out / f"{s}.h5", stage=s, system=system)
            for s in ("model", "check", "synthesize", "gains", "simulate", "plot")}
    assert arts["check"].data["collocated"] and arts["synthesize"].data["verified"]
    assert arts["gains"].data["certified"], arts["gains"].data.get("violations")
    assert not arts["gains"].data["kp_auto"]  # the experiment's own, explicit gains
    tol, u_bound = EXPECTED[system]
    domain = _domain(system)
    sim = arts["simulate"].data
    assert sorted(sim["labels"]) == ["pd_plus", "pd_plus_q"]
    for label in sim["labels"]:
        r = sim["runs"][label]
        assert r["status"] == "success", (label, r["message"])
        theta_a, target = np.asarray(r["theta_a"]), np.asarray(r["theta_a_target"])
        assert np.max(np.abs(theta_a[-1] - target[-1])) < tol, label
        assert 0.0 < np.max(np.abs(r["u"])) < u_bound, label
        q = np.asarray(r["q"])
        assert np.all(q >= domain[:, 0]) and np.all(q <= domain[:, 1]), label
    assert "fig6_inputs.png" in arts["plot"].data["names"]
    # their kinematics: a Fig. 8 of the robot per run and the tip error (issue 11: rigid robots are drawn too)
    assert {f"fig8_frames_{label}.png" for label in sim["labels"]} | {"tip_error.png"} <= set(arts["plot"].data["names"])
    assert "[simulate]" in res.stdout and "success" in res.stdout
    # the tables carry the experiment's units (θ_a in m, u in N: experiment.units of the system file)
    assert "|θ̃_a| per window (m)" in res.stdout and re.search(r"holding inputs: u1 \S+ N\b", res.stdout)


def _example_system(name: str):
    cfg = OmegaConf.to_container(OmegaConf.load(EXAMPLES_DIR / "system" / f"{name}.yaml"), resolve=True)
    return build_system(cfg)


def test_the_examples_kinematics_agree_with_their_mechanics() -> None:
    """Two independent declarations of one geometry: the arm's drawn tip is the point its force acts on, the
    declared actuation coordinates g(q) = p(q) (whose Jacobian is Aᵀ, checked by `synthesize`); the cart-pole's
    bob moves with the velocity its kinetic energy assumes, T = (m_c ẋ² + m_p |ṗ_bob|²)/2, at random states."""
    rng = np.random.default_rng(3)
    arm = _example_system("two_link_arm")
    y = arm.actuation_coordinates
    for _ in range(20):
        q = rng.uniform(arm.domain[:, 0], arm.domain[:, 1])
        assert np.allclose(np.asarray(arm.tip_pose(q))[:2, 3], np.asarray(y(q)), atol=1e-12)
    assert len(arm.extras["backbone"](q)) == 3  # base, elbow, tip
    cart = _example_system("cartpole")
    m_c, m_p = 1.0, 0.2
    for _ in range(20):
        q, qd = rng.uniform(cart.domain[:, 0], cart.domain[:, 1]), rng.normal(size=2)
        h = 1e-6
        bob = lambda s: np.asarray(cart.extras["backbone"](q + s * qd))[-1]  # noqa: E731
        v_bob = (bob(h) - bob(-h)) / (2 * h)
        kinetic = 0.5 * qd @ np.asarray(cart.dynamics(q, qd).M) @ qd
        assert np.isclose(kinetic, 0.5 * m_c * qd[0] ** 2 + 0.5 * m_p * v_bob @ v_bob, rtol=1e-7)

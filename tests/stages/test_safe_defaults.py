"""Issue 10, items 1–2: gains derived for the selected system (never another system's), and a simulation
that watches the model's domain. The cart-pole of the issue (tests/data/cartpole_conf) with the soft arm's
Sec. VII gains forced spins its pendulum out of θ ∈ [−1.5, 1.5]: the run stops there, not ``success``, and
the command exits 1; with the defaults it gets gains of its own scale and stays in its domain."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from collocate.artifacts.schema import read_artifact
from collocate.control.gain_spec import parse_gains, resolve_gains_config
from collocate.core.config_files import load_config_file
from collocate.models.registry import build_system
from collocate.sim.watch import StateWatch
from collocate.stages.gains import experiment_gains
from cli_runner import collocate

CONF = Path(__file__).resolve().parents[1] / "data" / "cartpole_conf"
OLD_GAINS = ("controller.k_p=2500", "controller.k_d=10", "controller.k_i=2000")


def _runs(folder: Path) -> dict:
    return read_artifact(folder / "simulate.h5", stage="simulate").data["runs"]


@pytest.fixture(scope="module")
def default_run(tmp_path_factory: pytest.TempPathFactory) -> tuple[object, Path]:
    out = tmp_path_factory.mktemp("cartpole_default")
    return collocate("run", "--config-dir", str(CONF), "system=cartpole", f"output_dir={out}", cwd=out), out


def test_cartpole_with_the_soft_arm_gains_leaves_its_domain_and_fails(tmp_path: Path) -> None:
    res = collocate("simulate", "--config-dir", str(CONF), "system=cartpole", f"output_dir={tmp_path}", *OLD_GAINS,
                    cwd=tmp_path)
    assert res.returncode == 1, res.stdout + res.stderr
    runs = _runs(tmp_path)
    for label in ("p_sati_d", "pd_plus_q"):
        assert runs[label]["status"] == "left_domain"
        assert "theta = " in runs[label]["message"] and "left the model's domain [-1.5, 1.5] at t = " in runs[label]["message"]
        assert np.all(np.abs(np.asarray(runs[label]["q"])[:, 1]) <= 1.5 + 1e-6)  # stored up to where it left
    assert "left_domain" in res.stdout and "theta = " in res.stdout
    gains = read_artifact(tmp_path / "gains.h5", stage="gains").data
    assert json.loads(gains["gain_origin"]) == {"k_p": "override", "k_d": "override", "k_i": "override"}
    # `run` fails too, though its last stage (plot) has no verdict of its own
    res = collocate("run", "--config-dir", str(CONF), "system=cartpole", f"output_dir={tmp_path}", *OLD_GAINS,
                    cwd=tmp_path)
    assert res.returncode == 1, res.stdout + res.stderr


def test_cartpole_defaults_give_its_own_gains_and_stay_in_the_domain(default_run: tuple) -> None:
    res, out = default_run
    assert res.returncode == 0, res.stdout + res.stderr
    gains = read_artifact(out / "gains.h5", stage="gains").data
    assert json.loads(gains["gain_origin"]) == {"k_p": "auto", "k_d": "auto", "k_i": "auto"}
    assert gains["certified"]
    # the actuated loop: m_a = 1 kg (the cart with the pendulum free), w0^2 = 23.5 1/s^2 (the pendulum's mode)
    k_p, k_d, k_i = (float(np.asarray(gains[k])[0, 0]) for k in ("K_P", "K_D", "K_I"))
    assert 1.0 < k_p < 100.0
    assert k_d == pytest.approx(2.0 * np.sqrt(k_p * 1.0), rel=1e-6)  # damping ratio 1
    assert k_i == pytest.approx(0.1 * k_p * np.sqrt(k_p / 1.0), rel=1e-6)  # rate bound at 0.1 ω_a
    assert "gains: K_P = " in res.stdout and "(auto)" in res.stdout
    for label, run in _runs(out).items():
        assert run["status"] == "success", (label, run["message"])
        q, u = np.asarray(run["q"]), np.asarray(run["u"])
        assert np.max(np.abs(q[:, 1])) < 1.0  # well inside θ ∈ [−1.5, 1.5]
        assert np.max(np.abs(u)) < 20.0  # N: k_P × the 0.5 m step, not 2.5 kN
        assert json.loads(run["gain_origin"])["k_p"] == "auto"
        assert abs(float(np.asarray(run["theta_a"])[-1, 0]) - 0.5) < 0.05  # converging to the target


def test_gain_origins_override_experiment_auto() -> None:
    table = {"p_sati_d": {"k_p": 2500.0, "k_d": 10.0, "k_i": 2000.0}}
    cfg, origins = resolve_gains_config({"name": "p_sati_d", "k_p": "auto", "k_d": 3.0, "k_i": "auto"}, table)
    assert origins == {"k_p": "experiment", "k_d": "override", "k_i": "experiment"}
    assert (cfg["k_p"], cfg["k_d"], cfg["k_i"]) == (2500.0, 3.0, 2000.0)
    cfg, origins = resolve_gains_config({"name": "pd_plus", "k_p": "auto", "k_d": "auto"}, table)
    assert origins == {"k_p": "auto", "k_d": "auto"}
    spec = parse_gains(cfg, 2, origins)
    assert spec.K_P is None and spec.K_D is None
    with pytest.raises(Exception, match="experiment.gains.p_sati_d"):
        resolve_gains_config({"name": "p_sati_d", "k_d": "auto"}, {"p_sati_d": {"kp": 1.0}})


def test_the_soft_arm_declares_the_section_vii_gains(config) -> None:
    """`make run` keeps the paper's gains: the arm's own experiment.gains, not a controller default."""
    cfg = config()
    assert cfg["controller"]["k_p"] == "auto" and cfg["baselines"]["pd_plus_q"]["k_p"] == "auto"
    primary, origins = resolve_gains_config(cfg["controller"], experiment_gains(cfg))
    assert (primary["k_p"], primary["k_d"], primary["k_i"]) == (2500.0, 10.0, 2000.0)
    assert set(origins.values()) == {"experiment"}
    base, _ = resolve_gains_config(cfg["baselines"]["pd_plus_q"], experiment_gains(cfg))
    assert (base["k_p"], base["k_d"]) == (2500.0, 10.0)


def test_state_watch_names_the_coordinate_and_soft_rods_watch_their_stretch(config) -> None:
    system = build_system(load_config_file(CONF / "system" / "cartpole.yaml", data=True))
    watch = StateWatch.of(system)
    assert watch.violation(np.array([0.0, 1.4])) is None
    status, why = watch.violation(np.array([0.0, -1.6]))
    assert status == "left_domain" and why.startswith("theta = -1.6 left the model's domain [-1.5, 1.5]")
    rod = build_system(config("system=uniform_rod")["system"])
    assert not rod.watch_domain  # a rod's domain is a sampling box
    rw = StateWatch.of(rod)
    assert rw.domain is None and rw.violation(np.asarray(rod.reference, float)) is None
    # a uniform axial compression by more than the rod's length folds it: the model's validity ends
    stretch = np.array([1.0 if c.endswith("stretch_P0") else 0.0 for c in rod.coordinates])
    assert stretch.any()
    far = np.asarray(rod.reference, float) - 50.0 * stretch
    assert rw.violation(far) == ("invalid", "state outside the model's validity")

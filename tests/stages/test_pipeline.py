"""The staged pipeline through the runner: reuse, recomputation, refusals, reproducibility,
symbolic and numeric paths agreeing on every example."""

from __future__ import annotations

import numpy as np
import pytest

import collocate
from collocate.stages import runner
from collocate.artifacts import schema
from collocate.artifacts.schema import ArtifactError
from collocate.core.numeric import domain_scale
from collocate.theory.coordinate_maps import Coordinates
from collocate.theory.coordinates import NotCollocatedError, synthesize
from collocate.theory.integrability import check_system

EXAMPLES = ["spring_mechanism", "tendon_finger", "cartesian_forces", "pcc", "double_well"]


def test_reruns_are_byte_identical(tmp_path, config):
    cfg = config("system=tendon_finger")
    runner.execute(cfg, "synthesize", tmp_path / "a", force=True)
    runner.execute(cfg, "synthesize", tmp_path / "b", force=True)
    for stage in ("model", "check", "synthesize"):
        a, b = (tmp_path / d / f"{stage}.h5" for d in "ab")
        assert a.read_bytes() == b.read_bytes(), stage


def test_inputs_are_hashed_and_reused_when_current(tmp_path, config):
    cfg = config("system=spring_mechanism")
    first = runner.execute(cfg, "synthesize", tmp_path)
    assert [r.recomputed for r in first] == [True, True, True]
    syn = first[-1].artifact
    assert syn.inputs == {s: schema.file_sha256(tmp_path / f"{s}.h5") for s in ("model", "check")}
    again = runner.execute(cfg, "synthesize", tmp_path)
    assert [r.recomputed for r in again] == [False, False, True]  # the target is always rerun
    changed = runner.execute(config("system=spring_mechanism", "check.samples=8"), "synthesize", tmp_path)
    assert [r.recomputed for r in changed] == [False, True, True]


def test_artifacts_written_by_other_code_are_recomputed(tmp_path, config, monkeypatch):
    """The freshness test includes the code version: same config and inputs, other code → recompute."""
    cfg = config("system=spring_mechanism")
    first = runner.execute(cfg, "check", tmp_path)
    assert first[0].artifact.code_version == schema.code_version() != ""
    assert [r.recomputed for r in runner.execute(cfg, "check", tmp_path)] == [False, True]
    monkeypatch.setattr(schema, "code_version", lambda: "0.0.0+other")
    again = runner.execute(cfg, "check", tmp_path)
    assert [r.recomputed for r in again] == [True, True]
    assert again[0].artifact.code_version == "0.0.0+other"


def test_stale_and_foreign_inputs_are_refused(tmp_path, config):
    cfg = config("system=spring_mechanism")
    runner.execute(cfg, "check", tmp_path)
    # The model is rebuilt with other parameters: check.h5 now records a hash that no longer matches.
    runner.execute(config("system=spring_mechanism", "system.parameters.l1=0.37"), "model", tmp_path)
    with pytest.raises(ArtifactError, match="stale"):
        runner.execute(config("system=spring_mechanism", "system.parameters.l1=0.37"), "synthesize", tmp_path)
    with pytest.raises(ArtifactError, match="describes system 'spring_mechanism'"):
        runner.execute(config("system=satellite"), "check", tmp_path)


@pytest.mark.parametrize("system", EXAMPLES)
def test_symbolic_and_numeric_paths_agree(tmp_path, config, system):
    """Forced through config: symbolic check + closed-form g versus FD check + quadrature g."""
    sym = runner.execute(config(f"system={system}", "check.method=symbolic", "synthesize.method=symbolic"),
                         "synthesize", tmp_path / "sym")
    num = runner.execute(config(f"system={system}", "check.method=numeric", "synthesize.method=numeric"),
                         "synthesize", tmp_path / "num")
    assert sym[1].artifact.data["collocated"] and num[1].artifact.data["collocated"]
    assert all(c["decided_by"] == "numeric" for c in num[1].artifact.data["columns"].values())
    assert num[2].artifact.data["method"] == "quadrature"
    vs, vn = (collocate.open_artifact(r[2].path) for r in (sym, num))
    assert vs.artifact.data["method"] == "symbolic" and vs.artifact.data["verification"]["jacobian_exact"]
    lo, hi = vs.system.domain.T
    q = lo + (hi - lo) * np.random.default_rng(3).uniform(0.2, 0.8, size=(8, vs.system.n))
    scale = max(1.0, float(np.abs(vs.y(q)).max()))
    np.testing.assert_allclose(vn.y(q), vs.y(q), rtol=0, atol=1e-10 * scale)
    np.testing.assert_allclose(vn.h(q), vs.h(q), rtol=0, atol=1e-10 * scale)


def test_no_closed_form_takes_the_quadrature_path_end_to_end(tmp_path, config):
    res = runner.execute(config("system=no_closed_form"), "synthesize", tmp_path)
    data = res[-1].artifact.data
    assert data["method"] == "quadrature" and data["verified"]
    assert any("quadrature" in note for note in data["notes"])
    view = collocate.open_artifact(res[-1].path)
    q = view.system.reference + 0.3
    np.testing.assert_allclose(view.h_inverse(view.h(q)), q, atol=1e-10)


@pytest.mark.parametrize("system", ["soft_arm", "uniform_rod", "pcc_soft", "fluidic_rod"])
def test_soft_models_are_collocated_numerically_and_synthesized(tmp_path, config, system):
    """Sec. VI: thread-like actuators are always collocated; the check can only decide it numerically
    (no closed form of A), the synthesis uses the actuator lengths/volumes with J_y = Aᵀ verified."""
    res = runner.execute(config(f"system={system}"), "synthesize", tmp_path)
    check, syn = res[1].artifact.data, res[2].artifact.data
    assert check["collocated"]
    assert all(c["decided_by"] == "numeric" and c["symbolic_status"] == "unavailable"
               for c in check["columns"].values())
    assert syn["method"] == "model" and syn["verified"]
    assert syn["verification"]["power_invariance_residual"] < 1e-10
    # open_artifact on a soft synthesis: y = actuator lengths/volumes with J_y = Aᵀ, and h⁻¹(h(q)) = q
    view = collocate.open_artifact(res[2].path)
    lo, hi = view.system.domain.T
    q = view.system.reference + 0.1 * (hi - lo) * np.random.default_rng(5).uniform(-1, 1, view.system.n)
    np.testing.assert_allclose(view.y_jacobian(q), view.system.actuation_matrix(q).T, rtol=0, atol=1e-12)
    np.testing.assert_allclose(view.h_inverse(view.h(q)), q, rtol=0, atol=1e-9 * float(np.max(hi - lo)))


def test_numeric_check_still_rejects_the_satellite(tmp_path, config):
    res = runner.execute(config("system=satellite", "check.method=numeric"), "check", tmp_path)
    cols = res[1].artifact.data["columns"]
    assert cols["0"]["integrable"] and not cols["1"]["integrable"]
    np.testing.assert_array_equal(cols["1"]["failing_pairs"], [[0, 1]])


@pytest.mark.parametrize("system", ["pcc", "pcc_soft"])
def test_pcc_rank_loss_at_the_straight_configuration_is_reported(tmp_path, config, system):
    """Ex. 5: rank A = 3 except at the stretched arm (all κ = 0, equal φ): q = 0 is such a point."""
    data = runner.execute(config(f"system={system}"), "check", tmp_path)[1].artifact.data
    assert data["rank"]["reference_rank"] == 3 and data["rank"]["origin"]["rank"] == 2


def test_gains_artifact_round_trips_schedule_and_gains(tmp_path, config):
    from collocate.control.certificate import select_gains
    from collocate.control.gain_spec import parse_gains
    from collocate.control.targets import parse_steps
    from collocate.stages.gains import schedule_and_gains, targets_config

    cfg = config("system=double_well", "controller=pd_plus", "controller.k_d=1.0", "gains.samples=32")
    res = runner.execute(cfg, "gains", tmp_path)
    schedule, gains = schedule_and_gains(res[-1].artifact)
    view = collocate.open_artifact(res[2].path)
    n, m = view.system.n, view.system.m
    direct = select_gains(view.system, view, parse_steps(targets_config(cfg), n, m), parse_gains(cfg["controller"], m),
                          samples=32, seed=0)
    assert len(schedule.targets) == 2
    for a, b in zip(schedule.targets, direct.schedule.targets):
        assert a.t_start == b.t_start and a.kind == b.kind
        for f in ("theta_ad", "theta_ud", "q_d", "u_ff"):
            np.testing.assert_array_equal(getattr(a, f), getattr(b, f))
    np.testing.assert_array_equal(gains.K_P, direct.gains.K_P)
    assert gains.gamma == direct.gains.gamma and res[-1].artifact.data["alpha"] == pytest.approx(4.0, rel=1e-6)


def test_later_stages_rerun_byte_identical_too(tmp_path, config):
    """gains/simulate/plot store no wall times: equal inputs give equal bytes, metrics.json and figures too."""
    cfg = config("system=double_well", "controller=pd_plus", "controller.k_d=1.0", "gains.samples=16",
                 "simulation.t_end=2", "simulation.compare=false")
    runner.execute(cfg, "plot", tmp_path / "a", force=True)
    runner.execute(cfg, "plot", tmp_path / "b", force=True)
    files = sorted(p.relative_to(tmp_path / "a") for p in (tmp_path / "a").rglob("*") if p.is_file())
    assert {"gains.h5", "simulate.h5", "plot.h5", "metrics.json"} <= {str(p) for p in files}
    for rel in files:
        assert (tmp_path / "a" / rel).read_bytes() == (tmp_path / "b" / rel).read_bytes(), rel


def test_strain_basis_order_survives_every_stage(tmp_path, config):
    """A Legendre block's ``orders`` mapping fixes the column order; every stage (which rebuilds the
    system from the stored config) must see torsion-first columns, and the run must equal the same
    basis written as three separate blocks (issue 8, item 1: the stored config used to sort keys)."""
    import yaml

    from collocate.stages.model import system_from_config

    common = ("system=uniform_rod", "system.segments=[{length:0.4,radius:0.01,gauss_points:4}]",
              "targets=[{t:0.0,u:[0.5,0.0,0.0]}]", "simulation.t_end=0.1", "gains.samples=8", "gains.refine=0",
              "controller=pd_plus", "simulation.compare=false", "check.samples=8", "synthesize.samples=4")
    one = config(*common, "system.strain=[{kind:legendre,orders:{torsion:1,bend_y:1,bend_z:0}}]")
    three = config(*common, "system.strain=[{kind:legendre,orders:{torsion:1}},"
                   "{kind:legendre,orders:{bend_y:1}},{kind:legendre,orders:{bend_z:0}}]")
    expected = ["s0_torsion_P0", "s0_torsion_P1", "s0_bend_y_P0", "s0_bend_y_P1", "s0_bend_z_P0"]
    runs = {name: runner.execute(cfg, "simulate", tmp_path / name) for name, cfg in (("one", one), ("three", three))}
    for name, results in runs.items():
        for r in results:
            rebuilt = system_from_config(yaml.safe_load(r.artifact.config))
            assert list(rebuilt.coordinates) == expected, (name, r.stage)
            if "coordinates" in r.artifact.data:
                assert list(r.artifact.data["coordinates"]) == expected, (name, r.stage)
    a, b = (runs[k][-1].artifact.data["runs"] for k in ("one", "three"))
    assert list(a) == list(b) and list(a)
    for label in a:
        assert a[label]["status"] == "success"
        np.testing.assert_allclose(a[label]["q"], b[label]["q"], rtol=0, atol=1e-12)
    # Reordering the mapping is a different config: the artifacts are not reused.
    swapped = config(*common, "system.strain=[{kind:legendre,orders:{bend_y:1,torsion:1,bend_z:0}}]")
    again = runner.execute(swapped, "check", tmp_path / "one")
    assert all(r.recomputed for r in again) and again[1].artifact.data["coordinates"][0] == "s0_bend_y_P0"


@pytest.mark.parametrize("system", ["soft_arm", "soft_arm_bending_first"])
def test_gains_report_how_far_the_printed_q_d_are_from_equilibria(tmp_path, config, system):
    """Issue 8, item 2: per target, the equilibrium residual of the requested q_d, the tip distance to the
    equilibrium with the same θ_ad and the holding tensions, negative ones flagged (bending-first reading:
    t3 at target 1, h1 and h2 at target 3; the literal reading needs none)."""
    from collocate.report.text import summary

    res = runner.execute(config(f"system={system}", "gains.samples=8", "gains.refine=0"), "gains", tmp_path)
    art = res[-1].artifact
    d = art.data
    tip = collocate.open_artifact(res[2].path).system.tip_pose
    expected = [np.linalg.norm(tip(d["q_requested"][i])[:3, 3] - tip(d["q_d"][i])[:3, 3]) for i in range(3)]
    np.testing.assert_allclose(d["tip_distance"], expected, rtol=1e-12)
    assert np.all(d["tip_distance"] > 1e-3) and np.all(d["equilibrium_residual"] > 1e-3)
    assert list(d["input_names"]) == ["t1", "t2", "t3", "t4", "t5", "t6", "h1", "h2"]
    assert set(d["input_kinds"]) == {"tendon"}
    np.testing.assert_array_equal(d["negative_holding"], np.asarray(d["u_ff"]) < 0)
    text = summary(art, res[-1].path)
    if system == "soft_arm":
        assert not np.any(d["negative_holding"]) and "NEGATIVE" not in text
        assert np.all(d["equilibrium_residual"] < 0.004)
    else:
        neg = [[d["input_names"][j] for j in np.nonzero(row)[0]] for row in d["negative_holding"]]
        assert neg == [["t3"], [], ["h1", "h2"]]
        assert "NEGATIVE tendon tension(s): t3" in text and "NEGATIVE tendon tension(s): h1, h2" in text
    # the rate bound: the printed gains cannot decay faster than k_I/(γ k_P) = 0.8 1/s (every κ ≥ 0 here)
    assert d["rate_bound"] == pytest.approx(0.8) and np.all(d["tendon_stiffness"] > 0)
    assert np.all(d["integral_rates"] <= d["rate_bound"]) and "WINDOW TOO SHORT" in text
    np.testing.assert_allclose(np.asarray(d["integral_rates"])[:, 0], -np.asarray(d["sati_abscissa"]), rtol=0.02)


def test_synthesis_view_is_the_one_coordinates_object(tmp_path, config):
    """open_artifact returns the Coordinates that the synthesis builds (build_coordinates): the same class,
    the same scaling (domain widths, 1 where a width is 0) and the same maps, not a second rebuild."""
    res = runner.execute(config("system=cartesian_forces", "synthesize.samples=4"), "synthesize", tmp_path)
    view = collocate.open_artifact(res[-1].path)
    assert isinstance(view, Coordinates) and type(view).h is Coordinates.h  # inherited, not delegated
    assert view.artifact.data["theta_u_source"] == "complementary" and view.system.name == "cartesian_forces"
    syn = synthesize(view.system, check_system(view.system, samples=8), samples=1)
    np.testing.assert_array_equal(view.scale, syn.coords.scale)
    np.testing.assert_array_equal(view.scale, domain_scale(view.system.domain))
    np.testing.assert_array_equal(view.reference, syn.coords.reference)
    lo, hi = view.system.domain.T
    q = lo + (hi - lo) * np.random.default_rng(11).uniform(0.2, 0.8, size=(5, view.system.n))
    np.testing.assert_allclose(view.h(q), syn.coords.h(q), rtol=0, atol=1e-13)
    np.testing.assert_allclose(view.h_jacobian(q), syn.coords.h_jacobian(q), rtol=0, atol=1e-13)
    np.testing.assert_allclose(view.h_inverse(view.h(q), q + 1e-3), q, rtol=0, atol=1e-10)


def test_not_collocated_is_one_error_in_theory_and_stage(tmp_path, config):
    """Ex. 2: the stage and the theory refuse the satellite with the same NotCollocatedError (exit 3)."""
    with pytest.raises(NotCollocatedError, match=r"column\(s\) 2 of A violate eq. \(4\)"):
        runner.execute(config("system=satellite", "check.samples=8"), "synthesize", tmp_path)
    system = collocate.open_artifact(tmp_path / "model.h5").system
    with pytest.raises(NotCollocatedError, match=r"columns \[2\] of A"):
        synthesize(system, check_system(system, samples=8))

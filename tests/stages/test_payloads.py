"""Every stage's payload through the one codec: each dataset described, simulate.h5's names and backbones."""

from __future__ import annotations

import h5py
import numpy as np

from collocate.artifacts.codec import from_payload
from collocate.stages import runner
from collocate.stages.simulate import BACKBONE_POINTS, SimulatePayload, sim_results

RIGID = ("system=double_well", "controller=pd_plus", "controller.k_d=1.0", "gains.samples=16", "gains.refine=0",
         "simulation.t_end=1")
SOFT = ("system=uniform_rod", "system.segments=[{length:0.4,radius:0.01,gauss_points:4}]",
        "system.strain=[{kind:legendre,orders:{torsion:1,bend_y:1,bend_z:0}}]",
        "targets=[{t:0.0,u:[0.5,0.0,0.0]}]", "simulation.t_end=0.1", "gains.samples=8", "gains.refine=0",
        "controller=pd_plus", "simulation.compare=false", "check.samples=8", "synthesize.samples=4")


def _datasets(path) -> dict[str, dict[str, str]]:
    out: dict[str, dict[str, str]] = {}
    with h5py.File(path, "r") as fh:
        fh["data"].visititems(lambda name, item: out.__setitem__(name, dict(item.attrs))
                              if isinstance(item, h5py.Dataset) else None)
    return out


def test_every_dataset_of_every_stage_has_units_and_a_description(tmp_path, config):
    results = runner.execute(config(*RIGID), "plot", tmp_path)
    assert [r.stage for r in results] == ["model", "check", "synthesize", "gains", "simulate", "plot"]
    for r in results:
        datasets = _datasets(r.path)
        assert datasets, r.stage
        for name, attrs in datasets.items():
            assert attrs.get("description") and "units" in attrs, (r.stage, name)
    sim = _datasets(tmp_path / "simulate.h5")
    assert sim["runs/pd_plus/t"]["units"] == "s" and sim["runs/pd_plus/energy"]["units"] == "J"


def test_simulate_stores_names_and_reads_back_through_the_codec(tmp_path, config):
    results = runner.execute(config(*RIGID, "simulation.compare=false"), "simulate", tmp_path)
    art = results[-1].artifact
    payload = from_payload(SimulatePayload, art.data)
    assert payload.coordinate_names == tuple(results[0].artifact.data["coordinates"]) and len(payload.coordinate_names) == 2
    assert payload.input_names == tuple(results[3].artifact.data["input_names"]) and len(payload.input_names) == 1
    assert payload.runs["pd_plus"].backbone is None  # a rigid model has none
    (label, res), = sim_results(art)
    assert label == "pd_plus" and res.status == "success" and res.wall_time == 0.0
    assert res.q.shape[1] == len(payload.coordinate_names) and res.u.shape[1] == len(payload.input_names)


def test_soft_runs_store_backbone_shapes(tmp_path, config):
    results = runner.execute(config(*SOFT), "simulate", tmp_path)
    payload = from_payload(SimulatePayload, results[-1].artifact.data)
    run = payload.runs[payload.labels[0]]
    assert payload.input_names == tuple(results[3].artifact.data["input_names"]) and len(payload.input_names) == 3
    assert run.backbone is not None
    k = len(run.result.t)
    assert run.backbone.index[0] == 0 and run.backbone.index[-1] == k - 1
    assert run.backbone.points.shape == (len(run.backbone.index), BACKBONE_POINTS, 3)
    # the last point of each frame is the stored tip at that sample
    np.testing.assert_allclose(run.backbone.points[:, -1, :], run.result.tip[run.backbone.index], atol=1e-9)
    attrs = _datasets(tmp_path / "simulate.h5")
    assert attrs[f"runs/{payload.labels[0]}/backbone/points"]["units"] == "m"

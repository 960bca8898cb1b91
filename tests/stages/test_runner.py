"""The runner's stage protocol: each stage judges whether it applies from the inputs it declares (``NEEDS``)
and nothing else; the order lives in ``collocate.stages`` and the runner only."""

from __future__ import annotations

from types import MappingProxyType

import pytest

from collocate.artifacts.schema import Artifact
from collocate.core.settings import ConfigError
from collocate.stages import ORDER, runner, stage_module


def model_artifact(has_dynamics: bool) -> Artifact:
    return Artifact(stage="model", system="toy", config="", data={"has_dynamics": has_dynamics})


@pytest.mark.parametrize("has_dynamics", [True, False], ids=["dynamics", "A-only"])
def test_each_stage_judges_only_its_declared_inputs(config, has_dynamics) -> None:
    """Handed exactly its NEEDS (read-only), no stage's ``inapplicable`` reaches for another input (plot used
    to read ``model``, which it does not declare); the stages that need dynamics say so for an A-only model."""
    cfg = config("system=double_well")
    stub = {name: model_artifact(has_dynamics) if name == "model" else Artifact(stage=name, system="toy", config="", data={})
            for name in ORDER}
    reasons = {}
    for stage in ORDER:
        module = stage_module(stage)
        if hasattr(module, "inapplicable"):
            reasons[stage] = module.inapplicable(cfg, MappingProxyType({n: stub[n] for n in module.NEEDS}))
    assert {"gains", "simulate"} <= set(reasons)
    if has_dynamics:
        assert all(why is None for why in reasons.values()), reasons
    else:
        assert "defines only A(q)" in reasons["gains"] and "defines only A(q)" in reasons["simulate"]


def test_the_runner_hands_inapplicable_only_the_declared_inputs(config, tmp_path, monkeypatch) -> None:
    """A stage declaring fewer inputs than the stages before it receives only those."""
    module = stage_module("synthesize")
    seen: list[set[str]] = []

    def spy(cfg, inputs):  # noqa: ANN001, ANN202
        seen.append(set(inputs))
        return "not today"

    monkeypatch.setattr(module, "NEEDS", ("check",))
    monkeypatch.setattr(module, "inapplicable", spy, raising=False)
    results = runner.execute(config("system=double_well"), "synthesize", tmp_path, every=True)
    assert [r.stage for r in results] == ["model", "check"] and seen == [{"check"}]
    with pytest.raises(ConfigError, match="stage 'synthesize' does not apply to system 'double_well': not today"):
        runner.execute(config("system=double_well"), "synthesize", tmp_path)


def test_run_on_an_A_only_model_stops_before_gains(config, tmp_path) -> None:
    results = runner.execute(config("system=pcc"), ORDER[-1], tmp_path, every=True)
    assert [r.stage for r in results] == ["model", "check", "synthesize"]
    with pytest.raises(ConfigError, match="stage 'gains' does not apply .* defines only A"):
        runner.execute(config("system=pcc"), "plot", tmp_path)

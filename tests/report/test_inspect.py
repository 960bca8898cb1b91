"""``collocate inspect`` (issue 10 item 8): binary payloads as size + sha256 unless --include-binary (text and
JSON); the text of gains.h5 / simulate.h5 names the controller, the gains and the targets."""

from __future__ import annotations

import hashlib
import json
from pathlib import Path

import numpy as np
import yaml
from cli_runner import collocate

from collocate.artifacts.schema import Artifact, read_artifact, write_artifact
from collocate.report.text import inspect_dict, inspect_text

PNG = b"\x89PNG\r\n\x1a\n" + bytes(range(256)) * 40


def _plot_artifact(tmp_path: Path) -> Artifact:
    blob = np.frombuffer(PNG, dtype=np.uint8)
    art = Artifact(stage="plot", system="s", config="",
                   data={"figures": {"a.png": blob, "a.pdf": blob[:100]}, "names": ["a.pdf", "a.png"]})
    return read_artifact(write_artifact(art, tmp_path / "plot.h5"))


def test_binary_payloads_are_summarised_unless_asked_for(tmp_path: Path) -> None:
    art = _plot_artifact(tmp_path)
    digest = hashlib.sha256(PNG).hexdigest()
    doc = inspect_dict(art)
    assert doc["data"]["figures"]["a.png"] == {"bytes": len(PNG), "sha256": digest}
    assert doc["data"]["names"] == ["a.pdf", "a.png"]
    assert inspect_dict(art, include_binary=True)["data"]["figures"]["a.png"] == list(PNG)
    text = inspect_text(art)
    assert f"figures/a.png: {len(PNG)} bytes, sha256 {digest}" in text and len(text) < 2000
    assert len(inspect_text(art, include_binary=True)) > len(PNG)


def test_inspect_cli_json_of_a_plot_artifact_is_small(tmp_path: Path) -> None:
    _plot_artifact(tmp_path)
    small = collocate("inspect", "plot.h5", "--json", cwd=tmp_path, timeout=60)
    full = collocate("inspect", "plot.h5", "--json", "--include-binary", cwd=tmp_path, timeout=60)
    assert small.returncode == 0 and full.returncode == 0, small.stderr + full.stderr
    assert json.loads(small.stdout)["data"]["figures"]["a.pdf"]["bytes"] == 100 and len(small.stdout) < 2000
    assert json.loads(full.stdout)["data"]["figures"]["a.pdf"] == list(PNG[:100])


def test_gains_and_simulate_text_show_controller_gains_and_targets(tmp_path: Path) -> None:
    config = {"controller": {"name": "pd_plus", "k_p": "auto", "k_d": 1.0},
              "baselines": {"pd_plus_q": {"name": "pd_plus_q", "k_p": 2500.0, "k_d": 10.0}},
              "targets": None, "system": {"experiment": {"targets": [{"t": 0.0, "theta_a": [0.5]},
                                                                     {"t": 10.0, "q_d": [1.0, 2.0]}]}}}
    sim = Artifact(stage="simulate", system="s", config=yaml.safe_dump(config, sort_keys=False),
                   data={"labels": [], "runs": {}, "t_end": 20.0, "theta_a_mode": "closed_form"})
    text = inspect_text(sim)
    assert "controller: pd_plus (k_p auto, k_d 1)" in text and "baseline pd_plus_q: pd_plus_q (k_p 2.5e+03, k_d 10)" in text
    assert "targets (the system experiment): t = 0 s theta_a [0.5]; t = 10 s q_d [1.0, 2.0]" in text
    from collocate.report import text as report

    gains_lines = report._controller_lines(Artifact(stage="gains", system="s", config=yaml.safe_dump(
        {**config, "targets": [{"t": 0.0, "u": [1.0]}]}, sort_keys=False), data={"K_P": np.eye(1) * 13.6, "K_D": np.eye(1)}))
    assert "  targets: t = 0 s u [1.0]" in gains_lines and "  K_P = [[13.6]]" in gains_lines
    assert not any("baseline" in ln for ln in gains_lines)  # the gains stage certifies the selected controller

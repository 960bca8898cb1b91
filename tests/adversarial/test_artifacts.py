"""Artifacts under attack and faults (issue 7, items 6, 9, 11, 12, 13, 16): tampered, external, huge
and truncated HDF5; interrupted and concurrent stages; write failures; file modes.

Small systems only (double_well, spring_mechanism, satellite); the whole file runs in well under a minute.
"""

from __future__ import annotations

import hashlib
import json
import os
import resource
import subprocess
import sys
import time
from pathlib import Path

import h5py
import numpy as np
import pytest
import yaml

from collocate.stages import runner
from collocate.artifacts import schema
from collocate.artifacts.schema import Artifact, ArtifactError, StorageError
from cli_runner import collocate

BIN = Path(sys.executable).parent
FAST = ("system=double_well", "controller=pd_plus", "controller.k_d=1.0", "gains.samples=16",
        "simulation.t_end=4", "simulation.compare=false")




def _toy(stage: str = "check", **data) -> Artifact:
    return Artifact(stage=stage, system="toy", config="system:\n  name: toy\n",
                    data={"collocated": False, "x": np.arange(4.0), **data})


# ---------------------------------------------------------------- item 9: tampered artifacts (digest)

@pytest.mark.parametrize(
    "edit",
    [
        lambda fh: fh["data/collocated"].write_direct(np.array(True)),
        lambda fh: fh["data/x"].write_direct(np.array([0.0, 1.0, 2.0, 3.5])),
        lambda fh: fh.attrs.__setitem__("system", "other"),
        lambda fh: fh["inputs"].attrs.__setitem__("model", "0" * 64),
        lambda fh: fh.__delitem__("data/x"),
    ],
    ids=["verdict", "array", "system", "inputs", "deleted"],
)
def test_edited_artifact_is_refused_with_the_stage_to_rerun(tmp_path, edit):
    path = schema.write_artifact(_toy(), tmp_path / "check.h5")
    assert schema.read_artifact(path).digest  # a digest is stored and checks out
    with h5py.File(path, "r+") as fh:
        edit(fh)
    with pytest.raises(ArtifactError, match=r"digest mismatch.*rerun `collocate check`"):
        schema.read_artifact(path)


def test_digest_is_deterministic_and_covers_config(tmp_path):
    a = schema.read_artifact(schema.write_artifact(_toy(), tmp_path / "a.h5"))
    b = schema.read_artifact(schema.write_artifact(_toy(), tmp_path / "b.h5"))
    c = schema.read_artifact(schema.write_artifact(
        Artifact(stage="check", system="toy", config="system:\n  name: toy2\n", data=dict(a.data)), tmp_path / "c.h5"))
    assert a.digest == b.digest != c.digest and a.sha256 == b.sha256


def test_flipped_collocated_does_not_let_synthesize_or_gains_run(tmp_path):
    """Satellite (Ex. 2) is not collocated; setting check.h5's `collocated` to True with h5py must not
    let any later stage run: exit 2 and a message naming the stage to rerun."""
    assert collocate("check", "system=satellite", cwd=tmp_path, timeout=120).returncode == 3
    with h5py.File(tmp_path / "outputs/satellite/default/check.h5", "r+") as fh:
        fh["data/collocated"].write_direct(np.array(True))
    for stage in ("synthesize", "gains"):
        res = collocate(stage, "system=satellite", cwd=tmp_path, timeout=120)
        assert res.returncode == 2, res.stdout + res.stderr
        assert res.stderr.strip().splitlines() == [
            f"error: outputs/satellite/default/check.h5: digest mismatch: the file was modified after collocate wrote it; "
            "rerun `collocate check`"
        ]
    assert not (tmp_path / "outputs/satellite/default/synthesize.h5").exists()


# ---------------------------------------------------------------- item 6: links, external/virtual, huge

def _canary(tmp_path: Path) -> Path:
    secret = tmp_path / "secret.txt"
    secret.write_bytes(b"CANARY-root:x:0:0:root:/root:/bin/bash\n")
    return secret


def _add_external_dataset(fh: h5py.File, secret: Path) -> None:
    fh["data"].create_dataset("leak", shape=(secret.stat().st_size,), dtype="u1",
                              external=[(str(secret), 0, secret.stat().st_size)])


def _add_virtual_dataset(fh: h5py.File, secret: Path) -> None:
    layout = h5py.VirtualLayout(shape=(4,), dtype="f8")
    layout[:] = h5py.VirtualSource(str(secret.with_suffix(".h5")), "x", shape=(4,))
    fh["data"].create_virtual_dataset("leak", layout)


@pytest.mark.parametrize(
    "attack, message",
    [
        (lambda fh, s: fh["data"].__setitem__("leak", h5py.ExternalLink(str(s.with_suffix(".h5")), "/x")), "ExternalLink"),
        (lambda fh, s: fh["data"].__setitem__("leak", h5py.SoftLink("/config")), "SoftLink"),
        (lambda fh, s: fh.__setitem__("config_alias", h5py.SoftLink("/config")), "SoftLink"),
        (_add_external_dataset, "outside the file"),
        (_add_virtual_dataset, "outside the file"),
    ],
    ids=["external-link", "soft-link", "root-soft-link", "external-storage", "virtual"],
)
def test_links_and_external_storage_are_refused_by_stages_and_inspect(tmp_path, attack, message):
    secret = _canary(tmp_path)
    with h5py.File(secret.with_suffix(".h5"), "w") as other:  # target of the external link / virtual source
        other["x"] = np.frombuffer(b"CANARY..", dtype="u1").astype("f8")[:4]
    path = schema.write_artifact(_toy(), tmp_path / "check.h5")
    with h5py.File(path, "r+") as fh:
        attack(fh, secret)
    with pytest.raises(ArtifactError, match=message) as err:
        schema.read_artifact(path)
    assert "CANARY" not in str(err.value) and len(str(err.value).splitlines()) == 1
    assert "delete it or rerun `collocate check`" in str(err.value)


def test_inspect_json_does_not_print_an_external_dataset(tmp_path):
    secret = _canary(tmp_path)
    path = schema.write_artifact(_toy(), tmp_path / "check.h5")
    with h5py.File(path, "r+") as fh:
        _add_external_dataset(fh, secret)
    res = collocate("inspect", str(path), "--json", cwd=tmp_path, timeout=120)
    assert res.returncode == 2 and "CANARY" not in res.stdout + res.stderr
    assert "outside the file" in res.stderr and len(res.stderr.strip().splitlines()) == 1


def test_decompression_bomb_is_refused_before_reading(tmp_path):
    """600 M one-byte elements (unwritten chunks of a gzip dataset: a tiny file) would decode to 600 MB."""
    path = schema.write_artifact(_toy(), tmp_path / "check.h5")
    with h5py.File(path, "r+") as fh:
        fh["data"].create_dataset("bomb", shape=(600_000_000,), dtype="u1", chunks=(1 << 20,), compression="gzip")
    assert path.stat().st_size < 1 << 20
    with pytest.raises(ArtifactError, match=r"data/bomb would decode to 600000000 bytes.*bound"):
        schema.read_artifact(path)


def test_oversize_file_and_odd_dtypes_are_refused(tmp_path):
    path = schema.write_artifact(_toy(), tmp_path / "check.h5")
    with h5py.File(path, "r+") as fh:
        fh["data"].create_dataset("ref", data=np.array([fh["data/x"].ref]), dtype=h5py.ref_dtype)
    with pytest.raises(ArtifactError, match="not numbers or text"):
        schema.read_artifact(path)
    big = tmp_path / "model.h5"
    with open(big, "wb") as fh:
        fh.truncate(schema.MAX_ARTIFACT_BYTES + 1)  # sparse: no disk used
    with pytest.raises(ArtifactError, match=r"above the bound.*rerun `collocate model`"):
        schema.read_artifact(big)


# ---------------------------------------------------------------- item 16: corrupt upstream, temps, modes

@pytest.mark.parametrize("damage", ["truncate", "garbage", "empty"])
def test_corrupt_upstream_says_delete_or_rerun(tmp_path, config, damage):
    out = tmp_path / "out"
    runner.execute(config("system=double_well"), "model", out)
    model = out / "model.h5"
    blob = model.read_bytes()
    model.write_bytes({"truncate": blob[: len(blob) // 2], "garbage": b"\x89HDF\r\n" + b"x" * 100, "empty": b""}[damage])
    with pytest.raises(ArtifactError) as err:
        runner.execute(config("system=double_well"), "check", out)
    assert str(err.value) == (f"{model}: corrupt (truncated?), not a readable HDF5 file; delete it or rerun `collocate model`")


def test_temporaries_of_a_killed_stage_are_removed_at_the_next_run(tmp_path, config):
    out = tmp_path / "out"
    out.mkdir()
    leftovers = [out / ".model.h5.tmp-k1ll3d00", out / ".metrics.json.tmp-abcdefgh", out / ".fig6_inputs.png.tmp-x"]
    for p in leftovers:
        p.write_bytes(b"partial")
    keep = out / "notes.txt"
    keep.write_text("mine")
    runner.execute(config("system=double_well"), "model", out)
    assert not any(p.exists() for p in leftovers) and keep.read_text() == "mine"
    assert sorted(p.name for p in out.iterdir()) == [".collocate.lock", "model.h5", "notes.txt"]


def test_temporary_names_are_recognisable(tmp_path, monkeypatch):
    seen = []
    real_replace = os.replace
    monkeypatch.setattr(os, "replace", lambda a, b: (seen.append(Path(a).name), real_replace(a, b)))
    schema.write_artifact(_toy(), tmp_path / "check.h5")
    assert len(seen) == 1 and seen[0].startswith(".check.h5.tmp-")


@pytest.mark.parametrize("umask, mode", [(0o022, 0o644), (0o077, 0o600), (0o002, 0o664), (0o000, 0o666)])
def test_artifacts_and_exports_honour_the_umask(tmp_path, umask, mode):
    old = os.umask(umask)
    try:
        art = schema.write_artifact(_toy(), tmp_path / "check.h5")
        blob = schema.write_bytes_atomic(b"{}\n", tmp_path / "metrics.json")
    finally:
        os.umask(old)
    assert (art.stat().st_mode & 0o777, blob.stat().st_mode & 0o777) == (mode, mode)


# ---------------------------------------------------------------- item 11: provenance under concurrency

def test_recorded_input_hash_is_of_the_bytes_that_were_read(tmp_path, config, monkeypatch):
    """Another process replaces model.h5 (other settings) while `check` computes from the first one:
    check.h5 must record the hash of the model it was computed from, not of the file now on disk."""
    out = tmp_path / "out"
    cfg = config("system=spring_mechanism")
    runner.execute(cfg, "model", out)
    original = hashlib.sha256((out / "model.h5").read_bytes()).hexdigest()
    other = tmp_path / "other"
    runner.execute(config("system=spring_mechanism", "system.parameters.l1=0.7"), "model", other)
    check_module = runner.stage_module("check")
    real_run = check_module.run

    def racing_run(config, inputs):
        os.replace(other / "model.h5", out / "model.h5")  # the race: a concurrent writer's model
        return real_run(config, inputs)

    monkeypatch.setattr(check_module, "run", racing_run)
    results = runner.execute(cfg, "check", out)
    assert results[-1].artifact.inputs == {"model": original}


@pytest.mark.slow  # four full CLI runs taking turns: ≈ 15 s, > 20 s on a loaded machine
def test_four_concurrent_synthesize_runs_record_consistent_provenance(tmp_path):
    """Four `synthesize` runs with different spring constants in one folder: the lock makes them take
    turns, so the surviving model/check/synthesize triple is from one run and its hashes chain."""
    procs = [
        subprocess.Popen([str(BIN / "collocate"), "synthesize", "system=double_well", f"system.parameters.k4={k4}",
                          "output_dir=shared"], cwd=tmp_path, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        for k4 in (8.0, 16.0, 24.0, 32.0)
    ]
    outs = [p.communicate(timeout=120) for p in procs]
    assert [p.returncode for p in procs] == [0, 0, 0, 0], outs
    shared = tmp_path / "shared"
    arts = {s: schema.read_artifact(shared / f"{s}.h5") for s in ("model", "check", "synthesize")}
    assert arts["check"].inputs == {"model": arts["model"].sha256}
    assert arts["synthesize"].inputs == {"model": arts["model"].sha256, "check": arts["check"].sha256}
    systems = {s: yaml.safe_load(a.config)["system"]["parameters"]["k4"] for s, a in arts.items()}
    assert len(set(systems.values())) == 1, systems
    assert not list(shared.glob(".*.tmp-*"))


def test_second_run_waits_for_the_folder_lock(tmp_path, config):
    out = tmp_path / "out"
    with runner.folder_lock(out):
        proc = subprocess.Popen([str(BIN / "collocate"), "model", "system=double_well", f"output_dir={out}"],
                                cwd=tmp_path, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        # Its first line on stderr (after start-up, however long that takes under load) says it waits.
        first = proc.stderr.readline()
        assert first.rstrip("\n") == f"waiting for {out}: another collocate run holds {out / '.collocate.lock'}"
        time.sleep(0.5)
        assert proc.poll() is None and not (out / "model.h5").exists()  # still waiting, nothing written
    stdout, stderr = proc.communicate(timeout=60)
    assert proc.returncode == 0, stderr
    assert (out / "model.h5").is_file()


def test_busy_after_the_timeout(tmp_path, config):
    out = tmp_path / "out"
    messages: list[str] = []
    with runner.folder_lock(out):  # flock conflicts between two open() of one file, even in one process
        with pytest.raises(StorageError, match=r"busy.*try again"):
            with runner.folder_lock(out, timeout=0.2, notify=messages.append):
                pass
        with pytest.raises(StorageError, match="busy"):
            runner.execute(config("system=double_well"), "model", out, lock_timeout=0.1)
    assert messages == [f"waiting for {out}: another collocate run holds {out / '.collocate.lock'}"]
    with runner.folder_lock(out, timeout=0.0):  # released: free again
        pass


def test_lock_of_a_killed_run_does_not_block(tmp_path):
    out = tmp_path / "out"
    out.mkdir()
    code = f"import fcntl, os, time; fd = os.open({str(out / '.collocate.lock')!r}, os.O_RDWR | os.O_CREAT); " \
           "fcntl.flock(fd, fcntl.LOCK_EX); print('locked', flush=True); time.sleep(60)"
    holder = subprocess.Popen([sys.executable, "-c", code], stdout=subprocess.PIPE, text=True)
    try:
        assert holder.stdout.readline().strip() == "locked"
        with pytest.raises(StorageError):
            with runner.folder_lock(out, timeout=0.1, notify=lambda m: None):
                pass
    finally:
        holder.kill()
        holder.wait()
    with runner.folder_lock(out, timeout=1.0):
        pass


# ---------------------------------------------------------------- item 12: simulate.h5 vs metrics.json

def test_metrics_json_carries_the_digest_and_is_rewritten_after_a_kill(tmp_path, config):
    out = tmp_path / "out"
    cfg = config(*FAST)
    runner.execute(cfg, "simulate", out)
    metrics = out / "metrics.json"
    sim = schema.read_artifact(out / "simulate.h5")
    assert json.loads(metrics.read_text())["artifact"] == {"file": "simulate.h5", "digest": sim.digest}
    assert runner.export_status(sim) == {"metrics.json": "current", "metrics_summary.json": "current"}
    # A kill between the two replacements: the new simulate.h5 beside the previous run's metrics.json.
    previous = metrics.read_bytes()
    runner.execute(config(*FAST, "simulation.t_end=3"), "simulate", out)
    metrics.write_bytes(previous)
    sim = schema.read_artifact(out / "simulate.h5")
    assert runner.export_status(sim) == {"metrics.json": "stale", "metrics_summary.json": "current"}
    res = collocate("inspect", str(out / "simulate.h5"), cwd=tmp_path, timeout=120)
    assert res.returncode == 0 and f"warning: {metrics} is stale" in res.stderr
    # The next stage that uses simulate.h5 (here plot, which reuses it) makes the pair consistent again.
    results = runner.execute(config(*FAST, "simulation.t_end=3"), "plot", out)
    assert [r.recomputed for r in results if r.stage == "simulate"] == [False]
    assert json.loads(metrics.read_text())["artifact"]["digest"] == sim.digest
    assert runner.export_status(sim) == {"metrics.json": "current", "metrics_summary.json": "current"}
    # Figures beside plot.h5 are checked the same way.
    plot = schema.read_artifact(out / "plot.h5")
    assert set(runner.export_status(plot).values()) == {"current"}
    (out / "figures/energy.png").write_bytes(b"old figure")
    (out / "figures/fig6_inputs.pdf").unlink()
    status = runner.export_status(plot)
    assert (status["figures/energy.png"], status["figures/fig6_inputs.pdf"]) == ("stale", "missing")
    assert sorted(runner.sync_exports(runner.stage_module("plot"), plot, out)) == [
        "figures/energy.png", "figures/fig6_inputs.pdf"]
    assert set(runner.export_status(plot).values()) == {"current"}
    assert not list(out.glob(".*.tmp-*"))


# ---------------------------------------------------------------- item 13: write failures

def _limit_file_size(limit: int):
    def apply() -> None:
        resource.setrlimit(resource.RLIMIT_FSIZE, (limit, limit))

    return apply


def test_write_past_the_file_size_limit_is_one_error_and_leaves_nothing(tmp_path):
    """`ulimit -f 8` (8 KiB): check.h5 (≈ 30 KB) cannot be written. Exit 1, one line, the previous
    check.h5 intact, no temporary left; twice, since the crash used to happen in half the runs."""
    out = tmp_path / "outputs/double_well/default"
    assert collocate("check", "system=double_well", cwd=tmp_path, timeout=120).returncode == 0
    before = {p.name: p.read_bytes() for p in out.iterdir()}
    for _ in range(2):
        res = collocate("check", "system=double_well", cwd=tmp_path, timeout=120,  # the same folder: rewritten
                        preexec_fn=_limit_file_size(8 * 1024))
        assert res.returncode == 1, res.stdout + res.stderr
        lines = res.stderr.strip().splitlines()
        assert len(lines) == 1 and lines[0] == (
            f"error: outputs/double_well/default/check.h5: could not be written: File too large "
            "(file-size limit, see `ulimit -f`); any previous file is unchanged"
        ), res.stderr
        assert {p.name: p.read_bytes() for p in out.iterdir()} == before


def test_write_failure_in_process_raises_storage_error(tmp_path):
    """In a child process (so the limit does not stay on the test runner): EFBIG, not SIGXFSZ."""
    code = (
        "import resource, numpy as np, sys\n"
        "from collocate.artifacts import schema\n"
        "resource.setrlimit(resource.RLIMIT_FSIZE, (4096, 4096))\n"
        f"target = {str(tmp_path / 'check.h5')!r}\n"
        "try:\n"
        "    schema.write_bytes_atomic(b'x' * 100000, target)\n"
        "except schema.StorageError as exc:\n"
        "    print(exc); sys.exit(7)\n"
    )
    (tmp_path / "check.h5").write_bytes(b"previous")
    res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert res.returncode == 7, res.stderr
    assert "File too large" in res.stdout
    assert sorted(p.name for p in tmp_path.iterdir()) == ["check.h5"] and (tmp_path / "check.h5").read_bytes() == b"previous"


def test_hard_link_cycle_and_missing_digest_are_refused(tmp_path):
    path = schema.write_artifact(_toy(), tmp_path / "check.h5")
    with h5py.File(path, "r+") as fh:
        fh["data/loop"] = fh["data"]  # a hard link back to its parent: an endless tree
    with pytest.raises(ArtifactError, match=r"nested deeper than 32 groups.*rerun `collocate check`"):
        schema.read_artifact(path)
    path = schema.write_artifact(_toy(), tmp_path / "check.h5")
    with h5py.File(path, "r+") as fh:
        del fh.attrs["digest"]
    with pytest.raises(ArtifactError, match=r"no payload digest; rerun `collocate check`"):
        schema.read_artifact(path)


def test_planted_lock_symlink_is_not_followed(tmp_path):
    out = tmp_path / "out"
    out.mkdir()
    victim = tmp_path / "victim"
    (out / ".collocate.lock").symlink_to(victim)
    with pytest.raises(StorageError, match="cannot create the folder lock"):
        with runner.folder_lock(out, timeout=0.1):
            pass
    assert not victim.exists()


def test_unwritable_output_folder_is_one_storage_error(tmp_path):
    blocker = tmp_path / "file"
    blocker.write_text("not a folder")
    with pytest.raises(StorageError, match=r"cannot create the folder lock"):
        with runner.folder_lock(blocker / "out", timeout=0.1):
            pass

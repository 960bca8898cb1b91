"""The one dataclass ↔ payload mapper: round trips, units/description attributes, digest, reruns, versions."""

from __future__ import annotations

import subprocess
from dataclasses import dataclass, field
from typing import Mapping

import h5py
import numpy as np
import pytest

from collocate.artifacts import schema
from collocate.artifacts.codec import encode, from_payload, payload_artifact, to_payload
from collocate.artifacts.schema import ArtifactError
from collocate.core.stored import FLATTEN, NOT_STORED, STACK, stored


@dataclass(frozen=True)
class Row:
    t: float = stored("start", "s")
    x: np.ndarray = stored("(k,) value", "m")
    kind: str = stored("how", default="a")
    extra: np.ndarray | None = stored("(k,) optional", "m", default=None, like="x")
    residual: float | None = stored("optional number", default=None)


@dataclass(frozen=True)
class Rows:
    rows: tuple[Row, ...] = field(metadata={STACK: True})


@dataclass(frozen=True)
class Leaf:
    value: float = stored("a number", "J")
    flag: bool = stored("a flag")


@dataclass(frozen=True)
class Inner:
    count: int = stored("a count")
    ids: tuple[int, ...] = stored("0-based indices")
    leaf: Leaf | None = stored("a nested group", default=None)


@dataclass(frozen=True)
class Payload:
    matrix: np.ndarray = stored("(2, 3) matrix", "N")
    names: tuple[str, ...] = stored("names")
    text: str = stored("some text")
    by_name: Mapping[str, Inner] = stored("groups by name")
    numbers: Mapping[str, float] = stored("numbers by name", "kg")
    schedule: Rows = field(metadata={FLATTEN: True})
    maybe: np.ndarray | None = stored("absent when None", default=None)
    notes: tuple[str, ...] = stored("absent when empty", default=())
    seconds: float = field(default=0.0, metadata=NOT_STORED)


def _payload(**over) -> Payload:
    base = dict(
        matrix=np.arange(6.0).reshape(2, 3), names=("q1", "q2"), text="x**2",
        by_name={"b": Inner(2, (0, 3), Leaf(1.5, True)), "a": Inner(0, (), None)}, numbers={"m": 2.0},
        schedule=Rows((Row(0.0, np.array([1.0, 2.0])), Row(1.0, np.array([3.0, 4.0]), "b", np.array([5.0, 6.0]), 0.5))),
        seconds=12.3,
    )
    base.update(over)
    return Payload(**base)


def _assert_equal(a: Payload, b: Payload) -> None:
    np.testing.assert_array_equal(a.matrix, b.matrix)
    assert (a.names, a.text, a.numbers, a.notes) == (b.names, b.text, b.numbers, b.notes)
    assert a.by_name["b"].leaf == b.by_name["b"].leaf and a.by_name["a"].leaf is None
    assert a.by_name["b"].ids == b.by_name["b"].ids == (0, 3) and a.by_name["a"].ids == ()
    for ra, rb in zip(a.schedule.rows, b.schedule.rows, strict=True):
        assert (ra.t, ra.kind, ra.residual) == (rb.t, rb.kind, rb.residual)
        np.testing.assert_array_equal(ra.x, rb.x)
        assert (ra.extra is None) == (rb.extra is None)


def test_payload_layout_follows_the_type_hints() -> None:
    data = to_payload(_payload())
    assert "seconds" not in data and "maybe" not in data and "notes" not in data  # not stored / None / empty
    assert set(data["by_name"]) == {"a", "b"} and data["by_name"]["b"]["leaf"] == {"value": 1.5, "flag": True}
    # the stacked rows sit flat beside the other fields, along a leading axis; None rows are NaN
    np.testing.assert_array_equal(data["t"], [0.0, 1.0])
    assert data["x"].shape == (2, 2) and list(data["kind"]) == ["a", "b"]
    assert np.isnan(data["extra"][0]).all() and np.isnan(data["residual"][0]) and data["residual"][1] == 0.5


def test_round_trip_through_hdf5(tmp_path) -> None:
    original = _payload()
    path = schema.write_artifact(payload_artifact("check", "toy", "a: 1\n", original), tmp_path / "check.h5")
    back = from_payload(Payload, schema.read_artifact(path).data)
    _assert_equal(back, original)
    assert back.seconds == 0.0  # not stored: the default


def test_units_and_descriptions_are_hdf5_attributes(tmp_path) -> None:
    _, attrs = encode(_payload())
    assert attrs["matrix"] == {"units": "N", "description": "(2, 3) matrix"}
    assert attrs["by_name/b/leaf/value"]["units"] == "J" and attrs["numbers/m"]["units"] == "kg"
    assert attrs["t"]["units"] == "s" and "seconds" not in attrs
    path = schema.write_artifact(payload_artifact("check", "toy", "a: 1\n", _payload()), tmp_path / "check.h5")
    with h5py.File(path, "r") as fh:
        assert fh["data/matrix"].attrs["units"] == "N"
        assert fh["data/by_name/b/ids"].attrs["description"] == "0-based indices"
    assert schema.read_artifact(path).attributes == attrs


def test_the_digest_covers_the_attributes(tmp_path) -> None:
    path = schema.write_artifact(payload_artifact("check", "toy", "a: 1\n", _payload()), tmp_path / "check.h5")
    with h5py.File(path, "r+") as fh:
        fh["data/matrix"].attrs["units"] = "mm"
    with pytest.raises(ArtifactError, match="digest mismatch"):
        schema.read_artifact(path)


def test_written_twice_gives_the_same_bytes(tmp_path) -> None:
    a = schema.write_artifact(payload_artifact("check", "toy", "a: 1\n", _payload()), tmp_path / "a.h5")
    b = schema.write_artifact(payload_artifact("check", "toy", "a: 1\n", _payload(seconds=99.0)), tmp_path / "b.h5")
    assert a.read_bytes() == b.read_bytes()


def test_a_missing_required_key_names_the_rerun() -> None:
    data = to_payload(_payload())
    del data["text"]
    with pytest.raises(ArtifactError, match="no 'text'.*rerun"):
        from_payload(Payload, data)


def test_artifacts_of_the_previous_schema_version_are_refused(tmp_path) -> None:
    path = schema.write_artifact(payload_artifact("check", "toy", "a: 1\n", _payload()), tmp_path / "check.h5")
    with h5py.File(path, "r+") as fh:
        fh.attrs["schema_version"] = np.int64(schema.SCHEMA_VERSION - 1)
    with pytest.raises(ArtifactError, match=r"schema version 2, this collocate reads version 3; rerun `collocate check`"):
        schema.read_artifact(path)


def test_git_revision_has_a_dirty_flag_only_when_the_tree_has_changes() -> None:
    status = subprocess.run(["git", "-C", str(schema.Path(schema.__file__).parent), "status", "--porcelain",
                             "--untracked-files=no"], capture_output=True, text=True, check=False)
    rev = schema.git_revision()
    if status.returncode != 0:
        pytest.skip("the package does not run from a git checkout")
    assert rev.endswith("-dirty") == bool(status.stdout.strip())
    assert schema.git_revision() == rev  # an unchanged tree gives the same string (reruns stay byte-identical)


@pytest.mark.parametrize("rev, status, expected", [("abc\n", "", "abc"), ("abc\n", " M pipeline/x.py\n", "abc-dirty"),
                                                   (None, None, "")])
def test_git_revision_asks_git_for_tracked_changes_only(monkeypatch, rev, status, expected) -> None:
    calls = []

    def fake(*args: str) -> str | None:
        calls.append(args)
        return rev if args[0] == "rev-parse" else status

    monkeypatch.setattr(schema, "_git", fake)
    assert schema.git_revision() == expected
    if rev:  # untracked files (outputs written inside the tree) never make a rerun's provenance dirty
        assert "--untracked-files=no" in calls[-1]


def test_git_that_does_not_answer_is_an_error_not_a_different_revision(monkeypatch) -> None:
    # A slow git on a loaded machine used to give "" (or a clean revision) after 5 s: provenance that
    # depended on the load. Now it is one StorageError and nothing is written.
    import subprocess

    def slow(cmd, **kwargs):
        assert kwargs["timeout"] == schema.GIT_TIMEOUT
        raise subprocess.TimeoutExpired(cmd, kwargs["timeout"])

    monkeypatch.setattr(schema.subprocess, "run", slow)
    with pytest.raises(schema.StorageError, match="did not answer"):
        schema.git_revision()

"""The HDF5 artifact schema: round trip, atomic writes, refusals, byte-identical reruns."""

from __future__ import annotations

import shutil
from pathlib import Path

import h5py
import numpy as np
import pytest

from collocate.artifacts import reader, schema
from collocate.artifacts.schema import Artifact, ArtifactError


def _artifact(**over):
    base = dict(
        stage="check",
        system="toy",
        config="system:\n  name: toy\n",
        data={
            "matrix": np.arange(6.0).reshape(2, 3),
            "flag": True,
            "count": 3,
            "text": "x**2 + sin(y)",
            "names": ["q1", "q2"],
            "nested": {"inner": {"value": 1.5}, "ints": np.array([1, 2], dtype=np.int64)},
            "skipped": None,
        },
        inputs={"model": "ab" * 32},
        package_version="1.2.3",
        git_revision="deadbeef",
    )
    base.update(over)
    return Artifact(**base)


def test_round_trip(tmp_path):
    path = schema.write_artifact(_artifact(), tmp_path / "check.h5")
    art = schema.read_artifact(path, stage="check", system="toy")
    assert art.stage == "check" and art.system == "toy"
    assert art.config == "system:\n  name: toy\n"
    assert art.inputs == {"model": "ab" * 32}
    assert (art.package_version, art.git_revision, art.schema_version) == ("1.2.3", "deadbeef", schema.SCHEMA_VERSION)
    np.testing.assert_array_equal(art.data["matrix"], np.arange(6.0).reshape(2, 3))
    assert art.data["flag"] is True and art.data["count"] == 3
    assert art.data["text"] == "x**2 + sin(y)" and art.data["names"] == ["q1", "q2"]
    assert art.data["nested"]["inner"]["value"] == 1.5
    np.testing.assert_array_equal(art.data["nested"]["ints"], [1, 2])
    assert "skipped" not in art.data


def test_large_config_is_a_dataset_not_an_attribute(tmp_path):
    big = "key: " + "x" * 200_000 + "\n"  # far above HDF5's ~64 KiB attribute limit
    path = schema.write_artifact(_artifact(config=big), tmp_path / "a.h5")
    assert schema.read_artifact(path).config == big


def test_byte_identical_rewrites(tmp_path):
    a = schema.write_artifact(_artifact(), tmp_path / "a.h5")
    b = schema.write_artifact(_artifact(), tmp_path / "b.h5")
    assert a.read_bytes() == b.read_bytes()


def test_interrupted_write_keeps_previous_file(tmp_path, monkeypatch):
    path = schema.write_artifact(_artifact(), tmp_path / "check.h5")
    before = path.read_bytes()

    def crash(*args, **kwargs):
        raise KeyboardInterrupt  # a crash in the middle of writing the payload

    monkeypatch.setattr(schema, "_write_tree", crash)
    with pytest.raises(KeyboardInterrupt):
        schema.write_artifact(_artifact(system="other"), path)
    assert path.read_bytes() == before
    assert [p.name for p in tmp_path.iterdir()] == ["check.h5"]  # no temporary left behind


@pytest.mark.parametrize(
    "mutate, message",
    [
        (lambda fh: fh.attrs.__setitem__("schema", "something-else"), "not a collocate artifact"),
        (lambda fh: fh.attrs.__setitem__("schema_version", 99), "schema version 99"),
    ],
)
def test_wrong_schema_refused(tmp_path, mutate, message):
    path = schema.write_artifact(_artifact(), tmp_path / "check.h5")
    with h5py.File(path, "r+") as fh:
        mutate(fh)
    with pytest.raises(ArtifactError, match=message):
        schema.read_artifact(path)


def test_wrong_stage_system_and_missing_refused(tmp_path):
    path = schema.write_artifact(_artifact(), tmp_path / "check.h5")
    with pytest.raises(ArtifactError, match="expected 'model'"):
        schema.read_artifact(path, stage="model")
    with pytest.raises(ArtifactError, match="describes system 'toy'"):
        schema.read_artifact(path, system="satellite")
    with pytest.raises(ArtifactError, match="no such artifact"):
        schema.read_artifact(tmp_path / "nothing.h5")
    (tmp_path / "garbage.h5").write_bytes(b"not hdf5")
    with pytest.raises(ArtifactError, match="not a readable HDF5"):
        schema.read_artifact(tmp_path / "garbage.h5")


def test_stale_input_refused(tmp_path):
    model = schema.write_artifact(_artifact(stage="model", inputs={}), tmp_path / "model.h5")
    check = schema.write_artifact(_artifact(inputs={"model": schema.file_sha256(model)}), tmp_path / "check.h5")
    upstream = {"model": schema.read_artifact(model)}
    schema.check_fresh(schema.read_artifact(check), upstream)  # fresh: no error
    schema.write_artifact(_artifact(stage="model", inputs={}, data={"changed": 1}), model)
    upstream = {"model": schema.read_artifact(model)}
    with pytest.raises(ArtifactError, match="stale"):
        schema.check_fresh(schema.read_artifact(check), upstream)


def test_source_digest_sees_code_changes_only(tmp_path):
    """code_version's digest: deterministic, independent of the tree's location and of caches and of
    cli/ and conf/; changed by editing, adding or renaming a module."""
    pkg = tmp_path / "a" / "collocate"
    (pkg / "core").mkdir(parents=True)
    (pkg / "__init__.py").write_text("")
    (pkg / "core" / "x.py").write_text("X = 1\n")
    base = schema.source_digest(pkg)
    assert len(base) == 64 and base == schema.source_digest(pkg)
    other = tmp_path / "b" / "collocate"
    shutil.copytree(pkg, other)
    assert schema.source_digest(other) == base
    for ignored in ("__pycache__/x.py", "cli/main.py", "conf/__init__.py", "core/notes.txt"):
        (pkg / ignored).parent.mkdir(parents=True, exist_ok=True)
        (pkg / ignored).write_text("anything")
    assert schema.source_digest(pkg) == base
    (pkg / "core" / "x.py").write_text("X = 2\n")
    edited = schema.source_digest(pkg)
    (pkg / "core" / "x.py").rename(pkg / "core" / "y.py")
    renamed = schema.source_digest(pkg)
    (pkg / "core" / "z.py").write_text("")
    assert len({base, edited, renamed, schema.source_digest(pkg)}) == 4


def test_code_version_is_the_package_version_and_the_installed_sources_digest():
    import collocate

    version, digest = schema.code_version().rsplit("+", 1)
    assert version == collocate.__version__ and digest == schema.source_digest(Path(collocate.__file__).parent)


def test_schema_reexports_the_reader_error_and_bound():
    """Importers of schema keep working: one ArtifactError class, one bound, wherever imported from."""
    assert schema.ArtifactError is reader.ArtifactError
    assert schema.MAX_ARTIFACT_BYTES == reader.MAX_ARTIFACT_BYTES


def _same_tree(a, b) -> None:
    """Equal payload trees: the same keys, and values of the same type and value (arrays: dtype, shape)."""
    assert sorted(a) == sorted(b)
    for key in a:
        x, y = a[key], b[key]
        assert type(x) is type(y), key
        if isinstance(x, dict):
            _same_tree(x, y)
        elif isinstance(x, np.ndarray):
            assert x.dtype == y.dtype and x.shape == y.shape, key
            np.testing.assert_array_equal(x, y)
        else:
            assert x == y, key


def test_encode_artifact_returns_what_a_reader_parses_from_its_bytes(tmp_path):
    """The runner keeps the artifact :func:`encode_artifact` returns instead of re-reading the file it
    wrote: it must be what :func:`read_artifact` parses from those bytes, field by field."""
    described = _artifact(attributes={"matrix": {"units": "m", "description": "a matrix"}}, code_version="1+abc")
    blob, art = schema.encode_artifact(described)
    assert blob == schema.artifact_bytes(described)
    path = schema.write_bytes_atomic(blob, tmp_path / "check.h5")
    read = schema.read_artifact(path)
    for name in ("stage", "system", "config", "inputs", "attributes", "package_version", "git_revision",
                 "code_version", "schema_version", "digest", "sha256"):
        assert getattr(art, name) == getattr(read, name), name
        assert type(getattr(art, name)) is type(getattr(read, name)), name
    _same_tree(art.data, read.data)
    assert art.path is None and read.path == path
    parsed = schema.parse_artifact(blob, path)  # parsing the bytes is reading the file
    assert (parsed.digest, parsed.sha256, parsed.path) == (read.digest, read.sha256, path)
    _same_tree(parsed.data, read.data)


def test_expect_identity_refuses_another_stage_or_system(tmp_path):
    _, art = schema.encode_artifact(_artifact())
    schema.expect_identity(art, tmp_path / "check.h5", "check", "toy")
    with pytest.raises(ArtifactError, match="expected 'model'"):
        schema.expect_identity(art, tmp_path / "check.h5", "model", None)
    with pytest.raises(ArtifactError, match="describes system 'toy'"):
        schema.expect_identity(art, tmp_path / "check.h5", None, "other")

"""The artifact cache as a store: keys, concurrent writers of one key, usage and clearing."""

from __future__ import annotations

import multiprocessing
from pathlib import Path

from collocate.artifacts import schema
from collocate.artifacts.cache import ArtifactCache, cache_key
from cli_runner import collocate


def _artifact_bytes(value: float) -> tuple[str, bytes]:
    art = schema.Artifact(stage="model", system="toy", config=f"system:\n  name: toy\n  x: {value}\n", data={"x": value},
                          code_version="v", git_revision="g")
    return cache_key("model", art.config, {}, "v", "g"), schema.artifact_bytes(art)


def test_the_key_names_every_ingredient():
    base = ("model", "system: {}\n", {"a": "1"}, "v", "g")
    keys = {cache_key(*base), cache_key("check", *base[1:]), cache_key("model", "system: {x: 1}\n", *base[2:]),
            cache_key(*base[:2], {"a": "2"}, "v", "g"), cache_key(*base[:3], "w", "g"), cache_key(*base[:4], "h")}
    assert len(keys) == 6


def _writer(root: str, rounds: int) -> None:
    cache = ArtifactCache(Path(root), notify=lambda m: None)
    key, blob = _artifact_bytes(1.0)
    for _ in range(rounds):
        with cache.locked("model", key):  # writers hold the entry's lock (the runner does)
            if cache.get("model", key) is None:
                assert cache.put("model", key, blob)
            assert cache.put("model", key, blob)  # a second writer of equal bytes: one entry still


def test_concurrent_writers_of_one_key_leave_one_valid_entry(tmp_path):
    ctx = multiprocessing.get_context("fork")
    procs = [ctx.Process(target=_writer, args=(str(tmp_path), 30)) for _ in range(2)]
    for p in procs:
        p.start()
    for p in procs:
        p.join(120)
        assert p.exitcode == 0
    key, blob = _artifact_bytes(1.0)
    cache = ArtifactCache(tmp_path)
    assert sorted(p.name for p in (tmp_path / "model").iterdir()) == [f".{key}.lock", f"{key}.h5"]
    with cache.locked("model", key):
        assert cache.get("model", key) == blob


def test_a_failed_store_is_a_warning(tmp_path):
    messages: list[str] = []
    (tmp_path / "model").write_text("a file where the stage folder should be")
    cache = ArtifactCache(tmp_path, notify=messages.append)
    key, blob = _artifact_bytes(2.0)
    assert not cache.put("model", key, blob)
    assert len(messages) == 1 and messages[0].startswith("warning: not cached:")


def test_usage_and_clear(tmp_path):
    cache = ArtifactCache(tmp_path / "c")
    assert cache.usage() == [] and cache.clear() == (0, 0)
    for value in (1.0, 2.0):
        key, blob = _artifact_bytes(value)
        with cache.locked("model", key):
            cache.put("model", key, blob)
    (usage,) = cache.usage()
    assert usage.stage == "model" and usage.entries == 2 and usage.size > 0
    held, _ = _artifact_bytes(1.0)
    with ArtifactCache(tmp_path / "c").locked("model", held):  # being computed: left alone
        assert cache.clear() == (1, 1)
    assert cache.clear() == (1, 0)
    assert list((tmp_path / "c" / "model").iterdir()) == []


def test_cli_cache_info_and_clear(tmp_path):
    assert collocate("check", "system=double_well", cwd=tmp_path, timeout=120).returncode == 0
    info = collocate("cache", "info", cwd=tmp_path, timeout=60)
    assert info.returncode == 0, info.stderr
    lines = info.stdout.splitlines()
    assert lines[0] == "cache outputs/.cache"
    assert [line.split()[:2] for line in lines[2:]] == [["model", "1"], ["check", "1"], ["total", "2"]]
    cleared = collocate("cache", "clear", cwd=tmp_path, timeout=60)
    assert cleared.returncode == 0 and cleared.stdout.strip() == "removed 2 entries from outputs/.cache"
    assert collocate("cache", "info", cwd=tmp_path, timeout=60).stdout.splitlines()[-1].split()[:2] == ["total", "0"]
    # cache=false: nothing stored
    assert collocate("check", "system=double_well", "cache=false", cwd=tmp_path, timeout=120).returncode == 0
    assert not list((tmp_path / "outputs/.cache").rglob("*.h5"))

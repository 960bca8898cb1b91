"""Packaging: one import namespace (pipeline/ is the source root of collocate), every sub-package listed,
configs shipped."""

from __future__ import annotations

import tomllib
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def test_every_subpackage_is_listed_in_pyproject():
    cfg = tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["setuptools"]
    listed = set(cfg["packages"])
    mapping = cfg["package-dir"]
    found = set()
    for pkg, folder in mapping.items():
        for init in (ROOT / folder).rglob("__init__.py"):
            rel = init.parent.relative_to(ROOT / folder)
            found.add(".".join(p for p in (pkg, *rel.parts) if p))  # pkg "" is the source root pipeline/
    # sub-packages mapped explicitly (collocate.cli, collocate.conf) are found under both roots
    assert found <= listed, f"add to pyproject [tool.setuptools] packages: {sorted(found - listed)}"
    assert listed <= found, f"listed in pyproject but not in the tree: {sorted(listed - found)}"
    assert all(p == "collocate" or p.startswith("collocate.") for p in listed)


def test_console_script_and_module_entry_point():
    import subprocess
    import sys

    out = subprocess.run([sys.executable, "-m", "collocate", "--help"], capture_output=True, text=True, check=True)
    assert "collocate" in out.stdout and "check" in out.stdout


def test_open_artifact_is_the_package_level_api():
    import collocate
    from collocate.stages.views import open_artifact

    assert collocate.open_artifact is open_artifact


def test_configs_are_importable_package_data():
    from importlib.resources import files

    conf = files("collocate.conf")
    assert conf.joinpath("config.yaml").is_file()
    assert any(p.name.endswith(".yaml") for p in conf.joinpath("system").iterdir())


def test_every_config_folder_is_a_listed_package_and_the_license_an_spdx_string():
    """setuptools warns (one 30-line block each) about a data folder that is importable but not listed, and
    about `license` as a table: both are the project's to avoid (issue 10 item 11)."""
    cfg = tomllib.loads((ROOT / "pyproject.toml").read_text())
    listed = set(cfg["tool"]["setuptools"]["packages"])
    for folder in (ROOT / "conf").rglob("*"):
        if folder.is_dir() and folder.name != "__pycache__" and any(folder.glob("*.yaml")):
            name = ".".join(("collocate.conf", *folder.relative_to(ROOT / "conf").parts))
            assert (folder / "__init__.py").is_file() and name in listed, name
    assert isinstance(cfg["project"]["license"], str)
    assert cfg["tool"]["setuptools"]["package-data"] == {"*": ["*.yaml"]}

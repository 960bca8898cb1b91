"""The layered layout (README "Architecture"): import-linter's contracts hold, they catch a violation,
and no module of collocate hides a dependency in a function-level import."""

from __future__ import annotations

import ast
import importlib.util
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from collocate.cli.main import _MODULES

pytest.importorskip("importlinter", reason="import-linter is in the test extra: pip install -e '.[test]'")

ROOT = Path(__file__).resolve().parents[1]
PACKAGE = ROOT / "pipeline" / "collocate"
LINT = Path(sys.executable).with_name("lint-imports")

#: Function-level imports of collocate modules that are kept on purpose (start-up speed, not cycles):
#: (file relative to the repo, imported module). The command line defers its imports through one
#: registry instead (``cli/main.py``'s ``_MODULES``, checked below).
LAZY = {
    ("pipeline/collocate/soft/discretization.py", "collocate.soft"),  # the kernel imports numba (≈ 0.5 s)
    ("pipeline/collocate/soft/rod_derivatives.py", "collocate.soft.kernel_hessian"),  # numba, as discretization's kernel
    ("pipeline/collocate/soft/rod_derivatives.py", "collocate.soft.kernel_velocity"),
    ("pipeline/collocate/soft/rod_derivatives.py", "collocate.soft.kernel_position"),
}


def _lint(cwd: Path, pythonpath: Path | None = None) -> subprocess.CompletedProcess[str]:
    env = dict(os.environ)
    if pythonpath is not None:  # ahead of the editable install's finder
        env["PYTHONPATH"] = str(pythonpath)
    return subprocess.run([str(LINT), "--no-cache", str(ROOT / "pyproject.toml")], cwd=cwd, env=env,
                          capture_output=True, text=True, timeout=120, check=False)


def test_layer_contracts_hold():
    res = _lint(ROOT)
    assert res.returncode == 0, res.stdout + res.stderr
    assert "3 kept, 0 broken" in res.stdout


def test_a_layer_violation_breaks_the_contracts(tmp_path):
    """The same contracts on a copy of the package where core imports a stage module: both the layers and
    the leaf contract break (so the test above can fail)."""
    copy = tmp_path / "collocate"
    shutil.copytree(PACKAGE, copy, ignore=shutil.ignore_patterns("__pycache__"))
    numeric = copy / "core" / "numeric.py"
    numeric.write_text(numeric.read_text() + "\nfrom collocate.stages import views as _upward  # noqa: E402\n")
    res = _lint(tmp_path, pythonpath=tmp_path)
    assert res.returncode == 1, res.stdout + res.stderr
    assert "collocate.core.numeric -> collocate.stages.views" in res.stdout
    assert "0 kept, 3 broken" in res.stdout


def _function_level_imports(path: Path) -> set[str]:
    tree = ast.parse(path.read_text(encoding="utf-8"))
    found: set[str] = set()
    for fn in ast.walk(tree):
        if not isinstance(fn, (ast.FunctionDef, ast.AsyncFunctionDef)):
            continue
        for node in ast.walk(fn):
            if isinstance(node, ast.ImportFrom) and node.module and node.module.startswith("collocate"):
                found.add(node.module)
            elif isinstance(node, ast.Import):
                found.update(a.name for a in node.names if a.name.startswith("collocate"))
    return found


def test_no_function_level_imports_of_collocate_modules():
    """Cycles are not dodged with local imports; the few lazy ones are listed (with why) in LAZY."""
    files = sorted(PACKAGE.rglob("*.py")) + sorted((ROOT / "cli").rglob("*.py"))
    local = {(str(f.relative_to(ROOT)), m) for f in files for m in _function_level_imports(f)}
    assert local == LAZY


def test_only_the_module_entry_point_imports_the_cli():
    """cli/ is outside pipeline/collocate/, so the import graph cannot see it: nothing below may import it."""
    importers = set()
    for f in PACKAGE.rglob("*.py"):
        for node in ast.walk(ast.parse(f.read_text(encoding="utf-8"))):
            names = [node.module or ""] if isinstance(node, ast.ImportFrom) else (
                [a.name for a in node.names] if isinstance(node, ast.Import) else [])
            if any(n.startswith("collocate.cli") for n in names):
                importers.add(str(f.relative_to(PACKAGE)))
    assert importers == {"__main__.py"}


def test_the_cli_registry_of_deferred_imports_names_modules_below_it():
    """cli/main.py loads what a command needs through ``_MODULES`` (start-up): every entry is a module of
    collocate that exists; the cli's own deferred modules (the stage commands, the stage help, the output
    presentation) never import the group back."""
    own = {"collocate.cli.stage_commands", "collocate.cli.help", "collocate.cli.output"}
    for name, module in _MODULES.items():
        assert module.startswith("collocate.") and importlib.util.find_spec(module) is not None, name
        assert not module.startswith("collocate.cli.") or module in own, name
    for module in own:
        tree = ast.parse(Path(importlib.util.find_spec(module).origin).read_text())
        imported = {n.module for n in ast.walk(tree) if isinstance(n, ast.ImportFrom)} | \
                   {a.name for n in ast.walk(tree) if isinstance(n, ast.Import) for a in n.names}
        assert "collocate.cli.main" not in imported, module

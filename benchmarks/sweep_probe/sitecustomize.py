"""Timeline probe of ``benchmarks/bench_sweep.py --timeline`` (a measurement harness, never installed).

Put first on ``PYTHONPATH`` with ``SWEEP_PROBE_LOG=FILE``: every Python process of the sweep (the command,
its job workers, their forks) imports this file at start-up and appends one line per event to FILE:
``<unix time> <pid> <event>``. Events: the process starts and ends (its last atexit hook: what follows is
the interpreter's own teardown), the stage commands are imported, each hydra job starts and ends (in the
launcher's worker), each stage is produced (start; end with whether it was an artifact-cache hit) and
every lock wait longer than 10 ms. Modules are wrapped after they are imported (an import hook), so the
probe adds no import of its own; a tree without one of the wrapped functions simply logs fewer events.
"""

from __future__ import annotations

import atexit
import contextlib
import importlib.abc
import importlib.machinery
import os
import sys
import time

_LOG = os.environ.get("SWEEP_PROBE_LOG")


def event(what: str) -> None:
    """Append ``<time> <pid> <what>`` to the log (opened per event: forks and workers share it)."""
    if _LOG:
        with open(_LOG, "a", encoding="utf-8") as log:
            log.write(f"{time.time():.4f} {os.getpid()} {what}\n")


def _wrap(module: object, name: str, before: str, after: str | None = None, arg: bool = False) -> None:
    original = getattr(module, name, None)
    if original is None:
        return

    def wrapped(*args, **kwargs):
        tag = f" {args[0]}" if arg and args else ""
        event(before + tag)
        try:
            out = original(*args, **kwargs)
        except BaseException:
            event((after or before + "_end") + tag + " raised")
            raise
        extra = f" hit={out[1]}" if name == "_produce" else ""
        event((after or before + "_end") + tag + extra)
        return out

    setattr(module, name, wrapped)


def _wrap_lock(module: object) -> None:
    original = getattr(module, "file_lock", None)
    if original is None:
        return

    @contextlib.contextmanager
    def file_lock(path, *args, **kwargs):
        t0 = time.time()
        with original(path, *args, **kwargs):
            waited = time.time() - t0
            if waited > 0.01:
                event(f"lock_wait {waited:.3f} {path.parent.name}/{path.name[:12]}")
            yield

    module.file_lock = file_lock


def _patch(name: str, module: object) -> None:
    if name == "collocate.stages.runner":
        _wrap(module, "_produce", "stage", arg=True)
    elif name == "collocate.artifacts.locking":
        _wrap_lock(module)
    elif name == "hydra_plugins.hydra_joblib_launcher._core":
        _wrap(module, "execute_job", "job", arg=True)
    elif name == "hydra.core.utils":
        _wrap(module, "run_job", "run_job")
    elif name == "collocate.cli.stage_commands":
        event("imported stage_commands")
        _wrap(module, "_hydra_main", "hydra_main")


_TARGETS = {"collocate.stages.runner", "collocate.artifacts.locking", "hydra_plugins.hydra_joblib_launcher._core",
            "hydra.core.utils", "collocate.cli.stage_commands"}


class _Finder(importlib.abc.MetaPathFinder):
    """Finds nothing itself: wraps the loader of a target module so that it is patched once executed."""

    def find_spec(self, name, path, target=None):
        if name not in _TARGETS:
            return None
        spec = importlib.machinery.PathFinder.find_spec(name, path)
        if spec is None or spec.loader is None or not hasattr(spec.loader, "exec_module"):
            return spec
        execute = spec.loader.exec_module

        def exec_module(module, _execute=execute, _name=name):
            _execute(module)
            _patch(_name, module)

        spec.loader.exec_module = exec_module
        return spec


if _LOG:
    event("process_start " + " ".join(a for a in sys.argv[:3] if a)[:60])
    atexit.register(event, "process_atexit")  # registered first, so run last of the atexit hooks
    sys.meta_path.insert(0, _Finder())

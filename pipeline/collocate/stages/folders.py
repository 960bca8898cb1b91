"""Where a run's results land: ``outputs/<system>/<key>/``, one folder per setting, never shared.

The key is a readable, deterministic string of the command line's overrides that change a setting — the
controller, its gains, a stage's keys, an experiment — sorted, as hydra's ``override_dirname``:
``collocate simulate controller=pd_plus_q`` writes ``outputs/soft_arm/controller=pd_plus_q/``, the default
run ``outputs/soft_arm/default/``. Overrides that only say which system (``system``, ``actuation``: the
``<system>[+<actuation>]`` part) or where (``output_dir``, ``hydra.*``) are left out. The same settings
give the same folder (and replace their own results); different ones never share it. A key is sanitised to
``[A-Za-z0-9_.,=+-]`` (each run of others becomes one ``_``) and, when longer than :data:`KEY_MAX`, cut and given a SHA-256
suffix of the whole. A sweep (``-m``) gets ``outputs/multirun/<sweep key>/`` from the sweep's own
overrides (``conf/config.yaml`` reads it from ``COLLOCATE_SWEEP_KEY``, set by the command line), each job
a subfolder named by its overrides. :func:`list_runs` is ``collocate runs``.
"""

from __future__ import annotations

import hashlib
import re
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Iterable, Mapping, Sequence

from collocate.artifacts import schema
from collocate.core.config_files import folder_name_problem
from collocate.core.settings import ConfigError
from collocate.stages import ORDER

#: The key of a run without setting overrides.
DEFAULT_KEY = "default"
#: Longest key kept as is; longer keys are cut to KEY_CUT characters plus ``-`` and 12 hex digits of SHA-256.
KEY_MAX, KEY_CUT = 80, 60
#: Environment variable carrying the sweep key to ``hydra.sweep.dir`` (conf/config.yaml).
SWEEP_KEY_ENV = "COLLOCATE_SWEEP_KEY"
#: Override keys (and their sub-keys) that say which system or where, not how: not part of a key. The cache
#: settings change where upstream artifacts come from, never their bytes; ``plot.animation`` adds videos
#: beside the same figures (``make run`` turns it on), so it shares the folder of the same settings;
#: ``plot.workers`` and ``simulation.workers`` only say how many processes compute the same figures and runs.
NOT_SETTINGS = ("system", "actuation", "output_dir", "cache", "cache_dir", "plot.animation", "plot.workers",
                "simulation.workers")
_UNSAFE = re.compile(r"[^A-Za-z0-9_.,=+-]+")
_KEY_PATTERN = re.compile(r"[A-Za-z0-9_][A-Za-z0-9_.,=+-]{0,99}")
#: Command-line flags of hydra followed by a value that is not an override.
_VALUE_FLAGS = ("--config-dir", "-cd", "--config-name", "-cn", "--config-path", "-cp", "--experimental-rerun")


def _override_key(override: str) -> str:
    """The key (``a.b`` or ``group``) of one hydra override ``[+|++|~]key[@pkg]=value``."""
    return override.lstrip("+~").split("=", 1)[0].split("@", 1)[0]


def _is_setting(override: str, skip: tuple[str, ...] = NOT_SETTINGS) -> bool:
    key = _override_key(override)
    return not (key in skip or key.startswith(tuple(f"{k}." for k in skip)) or key == "hydra"
                or key.startswith(("hydra.", "hydra/")))


def run_key(overrides: Iterable[str], skip: tuple[str, ...] = NOT_SETTINGS) -> str:
    """The folder key of a run from its hydra overrides (see the module docstring).

    >>> run_key(["system=cartpole", "controller.k_p=2500", "controller=pd_plus"])
    'controller.k_p=2500,controller=pd_plus'
    >>> run_key([])
    'default'
    """
    parts = sorted(o.lstrip("+").replace("~", "del-", 1) if o.startswith("~") else o.lstrip("+")
                   for o in overrides if _is_setting(o, skip))
    if not parts:
        return DEFAULT_KEY
    text = ",".join(parts)
    key = _UNSAFE.sub("_", text).strip(".") or "_"
    key = "_" + key if not (key[0].isalnum() or key[0] == "_") else key
    if len(key) > KEY_MAX or ".." in key:
        key = f"{key[:KEY_CUT].replace('..', '_')}-{hashlib.sha256(text.encode()).hexdigest()[:12]}"
    return key


def command_line_overrides(args: Sequence[str]) -> list[str]:
    """The hydra overrides among a stage command's arguments (flags such as ``-m``, ``--config-dir DIR`` left out)."""
    out: list[str] = []
    skip = False
    for arg in args:
        if skip:
            skip = False
        elif arg in _VALUE_FLAGS:
            skip = True
        elif not arg.startswith("-") and ("=" in arg or arg.startswith("~")):
            out.append(arg)
    return out


def sweep_key(args: Sequence[str]) -> str:
    """The folder key of a sweep from the command line's arguments (the swept lists included):
    ``-m controller.k_p=1000,2500`` → ``controller.k_p=1000,2500``; a swept ``system`` is part of it."""
    return run_key(command_line_overrides(args), skip=("output_dir",))


def default_folder(config: Mapping[str, Any]) -> str:
    """``<system>``, or ``<system>+<actuation>`` when an actuation routing is selected (so routings of
    the same rod do not overwrite each other's artifacts).

    Raises
    ------
    ConfigError
        A name that is missing or could leave the output root (``/abs``, ``..``, ``.``, control
        characters; see :func:`collocate.core.config_files.folder_name_problem`).
    """
    system = config.get("system")
    name = system.get("name") if isinstance(system, Mapping) else None
    problem = folder_name_problem(name)
    if problem:
        raise ConfigError(f"system.name {problem}")
    actuation = config.get("actuation")
    if isinstance(actuation, Mapping) and actuation.get("name"):
        problem = folder_name_problem(actuation["name"])
        if problem:
            raise ConfigError(f"actuation.name {problem}")
        name += f"+{actuation['name']}"
    return str(name)


def output_folder(config: Mapping[str, Any], root: Path, key: str | None = None) -> Path:
    """``root/<default_folder>[/<key>]``, checked to resolve inside ``root`` (a symlinked name cannot leave it).

    ``key`` None gives the system's folder itself (the runs' parent); the command line passes
    :func:`run_key` of its overrides.

    Raises
    ------
    ConfigError
        The folder would lie outside ``root``, or the key is not a plain folder name.
    """
    out = root / default_folder(config)
    if key is not None:
        if _KEY_PATTERN.fullmatch(key) is None or ".." in key:
            raise ConfigError(f"run key {key[:60]!r}: not a plain folder name (see collocate.stages.folders.run_key)")
        out = out / key
    base = root.resolve()
    if not out.resolve().is_relative_to(base):
        raise ConfigError(f"output folder {out} resolves outside {base}; pass output_dir=... to write elsewhere")
    return out


@dataclass(frozen=True)
class RunEntry:
    """One results folder found by :func:`list_runs`.

    Attributes
    ----------
    folder : Path
    system : str
        From the artifacts (``?`` when none could be read).
    key : str
        The folder's name under its system (or the sweep job's path under ``multirun``).
    stages : tuple of str
        Stages whose artifact is present, in pipeline order.
    status : str
        ``ok``; ``not collocated``; ``not verified``; ``<label> <status>`` for stopped simulations; or
        ``refused: <reason>`` for an artifact that cannot be read.
    """

    folder: Path
    system: str
    key: str
    stages: tuple[str, ...]
    status: str


def _status(arts: Mapping[str, schema.Artifact]) -> str:
    """The verdict of a folder's artifacts (the first that is not ok)."""
    if "check" in arts and not arts["check"].data.get("collocated"):
        return "not collocated"
    if "synthesize" in arts and not arts["synthesize"].data.get("verified"):
        return "not verified"
    if "simulate" in arts:
        runs = arts["simulate"].data.get("runs") or {}
        bad = [f"{label} {r['status']}" for label, r in sorted(runs.items()) if r.get("status") != "success"]
        if bad:
            return ", ".join(bad)
    if "gains" in arts and not arts["gains"].data.get("certified"):
        return "ok (gains not certified)"
    return "ok"


def read_entry(folder: Path, root: Path) -> RunEntry | None:
    """The :class:`RunEntry` of ``folder`` (None when it holds no artifact)."""
    present = tuple(s for s in ORDER if (folder / f"{s}.h5").is_file())
    if not present:
        return None
    arts: dict[str, schema.Artifact] = {}
    status = None
    for stage in present:
        try:
            arts[stage] = schema.read_artifact(folder / f"{stage}.h5", stage=stage)
        except schema.ArtifactError as exc:
            status = f"refused: {exc}"
            break
    system = next((a.system for a in arts.values()), "?")
    rel = folder.relative_to(root)
    if rel.parts[0] == "multirun":
        key = rel.as_posix()
    else:
        key = Path(*rel.parts[1:]).as_posix() if len(rel.parts) > 1 else "(legacy: no key)"
    return RunEntry(folder, system, key, present, status or _status(arts))


def list_runs(root: Path) -> list[RunEntry]:
    """Every folder under ``root`` that holds artifacts, sorted by path: ``<system>/<key>``, sweep jobs
    (``multirun/<sweep>/<job>``), folders of ``output_dir=`` runs inside ``root`` and folders of older
    versions (``<system>/`` itself, key ``(legacy: no key)``)."""
    if not root.is_dir():
        return []
    # hidden folders (the artifact cache, outputs/.cache) hold no runs
    folders = sorted({p.parent for p in root.rglob("*.h5") if p.parent.is_relative_to(root)
                      and not any(part.startswith(".") for part in p.parent.relative_to(root).parts)})
    return [e for e in (read_entry(f, root) for f in folders) if e is not None]


__all__ = ["DEFAULT_KEY", "KEY_CUT", "KEY_MAX", "NOT_SETTINGS", "RunEntry", "SWEEP_KEY_ENV", "default_folder",
           "command_line_overrides", "list_runs", "output_folder", "read_entry", "run_key", "sweep_key"]

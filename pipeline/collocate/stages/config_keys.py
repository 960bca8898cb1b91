"""The keys each stage section of the config may hold, checked right after composition, before any model is built.

A typo (``check.sampels=8``, ``simulation.solver.rtl=1e-3``, ``controller.k_pp=1``) would otherwise be
ignored (the stages read settings with defaults) or found only by hydra's struct check, in six lines, or
by a stage after the model was built (minutes for the 3-D soft arm). :func:`check_config` refuses it in
one line naming the allowed keys; values of a simple kind are converted as the stage will convert them
(the same :func:`~collocate.core.settings.setting` and message), so ``check.samples=abc`` fails here too.

The stage sections are described here, one :class:`~collocate.core.settings.Key` per key; a controller's
keys are those its own ``conf/controller/<file>.yaml`` declares (the YAML that selects it), and its values
are parsed by the law's own settings parser (``controller.z0=abc``, ``controller.anti_windup=back`` fail
here), so a new controller is still its law plus its YAML. The ``system`` and ``actuation`` sections are checked by their
builders (each factory names its unknown keys), ``targets`` by the schedule parser.
"""

from __future__ import annotations

from importlib.resources import files
from pathlib import Path
from typing import Any, Mapping

from collocate.control.laws import controllers
from collocate.core.config_files import load_config_file
from collocate.core.parallel import parse_workers
from collocate.core.settings import ConfigError, Key, check_keys, key_problem, unknown_key
from collocate.stages import check, synthesize

#: The keys of ``simulation.solver``: the fields of ``collocate.sim.simulation.SolverSettings``, which parses
#: them (written out so that every command does not import the simulator and scipy's integrators at start-up,
#: ≈ 0.3 s; a test keeps the two equal).
SOLVER_KEYS: tuple[str, ...] = ("method", "rtol", "atol", "max_step", "output_dt", "jacobian", "first_step", "fallback")

#: The stage sections: every key a stage reads, with the conversion it applies.
SECTION_KEYS: Mapping[str, Mapping[str, Key]] = {
    "check": {
        "method": Key(str, check.METHODS), "samples": Key(int), "seed": Key(int),
        "symbolic_timeout": Key(float), "fd_step": Key(),
    },
    "synthesize": {
        "method": Key(str, synthesize.METHODS), "theta_u": Key(), "quadrature_nodes": Key(int),
        "samples": Key(int), "seed": Key(int), "symbolic_timeout": Key(float),
    },
    "gains": {
        "samples": Key(int), "seed": Key(int), "refine": Key(int), "domain": Key(), "strict": Key(bool),
        "settle_tolerance": Key(float),
    },
    "simulation": {
        # theta_a's choices are checked by the simulate stage (importing it here would load the simulator)
        "t_end": Key(float), "q0": Key(), "qdot0": Key(), "theta_a": Key(str), "compare": Key(bool),
        "workers": Key(parse_workers),
        # the simulator parses its solver settings itself (one place for their meaning): names only
        "solver": Key(dict, keys={name: Key() for name in SOLVER_KEYS}),
    },
    "plot": {
        "window_length": Key(float), "units": Key(dict), "workers": Key(parse_workers),
        # the fields of collocate.report.animation.AnimationSettings
        "animation": Key(dict, keys={"enabled": Key(bool), "fps": Key(int), "duration": Key(float),
                                     "gif_fps": Key(int), "width": Key(int), "height": Key(int),
                                     "gif_scale": Key(float), "formats": Key(list)}),
    },
}


def controller_keys() -> Mapping[str, frozenset[str]]:
    """For each shipped controller (``name:`` of a ``conf/controller/*.yaml``), the keys its YAML declares
    (read each time: four small files, and no cache to keep in step with the files)."""
    folder = Path(str(files("collocate.conf"))) / "controller"
    out: dict[str, frozenset[str]] = {}
    for path in sorted(folder.glob("*.yaml")):
        cfg = load_config_file(path, data=False) or {}
        out[str(cfg.get("name", path.stem))] = frozenset(map(str, cfg))
    return out


def _controller_sections(config: Mapping[str, Any]) -> list[tuple[str, Mapping[str, Any]]]:
    """(path, section) of the selected controller and of every baseline."""
    out: list[tuple[str, Mapping[str, Any]]] = []
    if isinstance(config.get("controller"), Mapping):
        out.append(("controller", config["controller"]))
    for label, cfg in (config.get("baselines") or {}).items() if isinstance(config.get("baselines"), Mapping) else ():
        if isinstance(cfg, Mapping):
            out.append((f"baselines.{label}", cfg))
    return out


def check_config(config: Mapping[str, Any]) -> None:
    """Refuse a composed config whose stage or controller sections hold a key no stage reads.

    Raises
    ------
    ConfigError
        One line naming the key and the allowed ones (or a value's conversion error).
    """
    for section, spec in SECTION_KEYS.items():
        check_keys(config, section, spec)
    laws = controllers()
    for path, cfg in _controller_sections(config):
        allowed = controller_keys().get(str(cfg.get("name")))
        if allowed is not None:  # else not a shipped controller: the simulate stage names the registered ones
            for key in cfg:
                if key not in allowed:
                    raise ConfigError(unknown_key(path, str(key), allowed))
        if str(cfg.get("name")) in laws:  # the law's typed settings: a bad value fails here, before any model
            laws[str(cfg.get("name"))].settings(cfg, path)


def override_problem(key: str) -> str | None:
    """Why a dotted command-line key (``check.sampels``) names no setting, or None. A controller key is
    checked against every shipped controller's (which one is selected is known only after composition)."""
    section, _, rest = key.partition(".")
    if section in SECTION_KEYS:
        return key_problem(key, SECTION_KEYS[section])
    if section == "baselines":
        label, _, rest = rest.partition(".")
        section = f"{section}.{label}"
    elif section != "controller":
        return None
    head = rest.split(".", 1)[0]
    known = set().union(*controller_keys().values())
    return unknown_key(section, head, known) if head and head not in known else None

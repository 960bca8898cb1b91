"""Stage ``gains``: targets, gains and the certificate of Corollary 2 (K_P > αI, γ > γ̄, (21)-(22)).

Rebuilds the model and its coordinates from the upstream artifacts, builds the target schedule
(``targets``: steps given as θ_a, inputs u or a configuration q_d; default the system's own
``experiment.targets``), and runs :func:`collocate.control.certificate.select_gains` with the gains of the selected
``controller`` group (both parsed here, :func:`~collocate.control.targets.parse_steps` and
:func:`~collocate.control.gain_spec.parse_gains`). The artifact stores the schedule and gains (the simulator reads them back with
:func:`schedule_and_gains`), α and where it is attained, the margins, conditions (21)/(22), the
linearized spectral abscissae and γ̄, and the violated conditions.
"""

from __future__ import annotations

from typing import Any, Mapping

import numpy as np

from collocate.control.certificate import select_gains
from collocate.control.contract import Gains, Schedule, Target
from collocate.control.gain_spec import parse_gains
from collocate.control.targets import parse_steps
from collocate.artifacts.schema import Artifact
from collocate.core.progress import progress_option
from collocate.core.settings import ConfigError, setting
from collocate.stages.model import without_dynamics
from collocate.stages.synthesize import require_verified
from collocate.stages.views import SynthesisView
from collocate.artifacts.schema import dump_config

NEEDS: tuple[str, ...] = ("model", "check", "synthesize")
SECTIONS: tuple[str, ...] = ("targets", "controller", "gains")

#: Most samples of the certificate (a bound, so 1e9 is a clear error).
MAX_SAMPLES = 100_000


def targets_config(config: Mapping[str, Any]) -> list[Any]:
    """The schedule steps: ``targets`` if set, else the system's ``experiment.targets``."""
    steps = config.get("targets")
    if steps is None:
        steps = ((config.get("system") or {}).get("experiment") or {}).get("targets")
    if not steps:
        name = (config.get("system") or {}).get("name", "?")
        raise ConfigError(
            f"targets: none given and system {name!r} has no experiment.targets; set e.g. "
            "targets='[{t: 0.0, theta_a: [...]}]'"
        )
    return list(steps)


def inapplicable(config: Mapping[str, Any], inputs: Mapping[str, Artifact]) -> str | None:
    """Gains need dynamics (M, ∇U, D: from the ``model`` input) and a target schedule."""
    missing = without_dynamics(inputs["model"])
    if missing:
        return missing
    if config.get("targets") is None and not ((config.get("system") or {}).get("experiment") or {}).get("targets"):
        return "no targets (set `targets` or the system's experiment.targets)"
    return None


def _storable(value: Any) -> Any:
    if isinstance(value, np.ndarray) and value.dtype.kind in "US":
        return [str(v) for v in value.tolist()]
    return value


def run(config: Mapping[str, Any], inputs: Mapping[str, Artifact]) -> Artifact:
    """Select and certify the gains; return the ``gains`` artifact (writes nothing)."""
    require_verified(inputs["synthesize"], "gains")
    samples = setting(config, "gains.samples", int, 256, maximum=MAX_SAMPLES)
    if samples < 1:  # α would be the sup over the targets alone: a vacuous certificate
        raise ConfigError(f"gains.samples: the certificate needs at least 1 domain sample, got {samples}")
    view = SynthesisView.from_artifact(inputs["synthesize"])
    system = view.system
    domain = setting(config, "gains.domain", lambda v: np.asarray(v, dtype=float).reshape(system.n, 2), None)
    tol = setting(config, "gains.settle_tolerance", float, 1e-4)
    if not tol > 0:
        raise ConfigError(f"gains.settle_tolerance: must be > 0 (units of theta_a), got {tol!r}")
    # the config is parsed here, at the edge: the certificate sees typed steps and gains only
    report = select_gains(
        system,
        view,
        parse_steps(targets_config(config), system.n, system.m),
        parse_gains(config.get("controller") or {}, system.m),
        samples=samples,
        seed=setting(config, "gains.seed", int, 0),
        refine=setting(config, "gains.refine", int, None),
        domain=domain,
        settle_tolerance=tol,
        # The schedule's end: the experiment's t_end (part of the system section, which this stage depends
        # on; simulation.* is not, so that solver settings do not invalidate the gains).
        horizon=setting(config, "system.experiment.t_end", float, None),
        progress=progress_option(),
    )
    data = {k: _storable(v) for k, v in report.as_dict().items()}
    data["violations"] = list(report.violations) or None
    data["notes"] = list(report.notes) or None
    data["certified"] = not report.violations
    return Artifact(stage="gains", system=system.name, config=dump_config(config), data=data)


def schedule_and_gains(artifact: Artifact) -> tuple[Schedule, Gains]:
    """The :class:`Schedule` and :class:`Gains` stored in a ``gains`` artifact."""
    d = artifact.data

    def row(key: str, i: int) -> np.ndarray | None:
        r = np.asarray(d[key][i], dtype=float)
        return None if np.all(np.isnan(r)) else r

    targets = tuple(
        Target(
            t_start=float(d["t_start"][i]),
            theta_ad=np.asarray(d["theta_ad"][i], dtype=float),
            theta_ud=np.asarray(d["theta_ud"][i], dtype=float),
            q_d=np.asarray(d["q_d"][i], dtype=float),
            u_ff=np.asarray(d["u_ff"][i], dtype=float),
            kind=str(d["kind"][i]),
            q_requested=row("q_requested", i),
            u_requested=row("u_requested", i),
            equilibrium_residual=float(d["equilibrium_residual"][i]),
        )
        for i in range(len(d["t_start"]))
    )
    gains = Gains(
        K_P=np.asarray(d["K_P"], dtype=float),
        K_D=np.asarray(d["K_D"], dtype=float),
        K_I=np.asarray(d["K_I"], dtype=float),
        gamma=float(d["gamma"]),
        k_P=float(d["k_P"]),
        k_D=float(d["k_D"]),
    )
    return Schedule(targets), gains

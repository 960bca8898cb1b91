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

from dataclasses import dataclass, field
from typing import Any, Mapping

import numpy as np

from collocate.control.certificate import select_gains
from collocate.artifacts.codec import from_payload, payload_artifact
from collocate.control.contract import Gains, Schedule
from collocate.control.gain_report import GainReport
from collocate.core.stored import FLATTEN, stored
from collocate.control.gain_spec import parse_gains, resolve_gains_config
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


def experiment_gains(config: Mapping[str, Any]) -> Any:
    """The system's own gains per controller, ``system.experiment.gains`` (None when it declares none)."""
    return ((config.get("system") or {}).get("experiment") or {}).get("gains")


def inapplicable(config: Mapping[str, Any], inputs: Mapping[str, Artifact]) -> str | None:
    """Gains need dynamics (M, ∇U, D: from the ``model`` input) and a target schedule."""
    missing = without_dynamics(inputs["model"])
    if missing:
        return missing
    if config.get("targets") is None and not ((config.get("system") or {}).get("experiment") or {}).get("targets"):
        return "no targets (set `targets` or the system's experiment.targets)"
    return None


@dataclass(frozen=True)
class GainsPayload:
    """``gains.h5``: the :class:`~collocate.control.gain_report.GainReport`'s fields (targets stacked along
    a leading axis T, 0-based) and whether the certificate holds."""

    report: GainReport = field(metadata={FLATTEN: True})
    certified: bool = stored("no condition of Cor. 2 is violated")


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
    # the config is parsed here, at the edge: the certificate sees typed steps and gains only; `auto` gains
    # take the system's own experiment.gains when it declares them, else are derived for it
    gains_cfg, origins = resolve_gains_config(config.get("controller") or {}, experiment_gains(config))
    report = select_gains(
        system,
        view,
        parse_steps(targets_config(config), system.n, system.m),
        parse_gains(gains_cfg, system.m, origins),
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
    payload = GainsPayload(report, certified=not report.violations)
    return payload_artifact("gains", system.name, dump_config(config), payload)


def schedule_and_gains(artifact: Artifact) -> tuple[Schedule, Gains]:
    """The :class:`Schedule` and :class:`Gains` stored in a ``gains`` artifact."""
    report = from_payload(GainsPayload, artifact.data).report
    return report.schedule, report.gains

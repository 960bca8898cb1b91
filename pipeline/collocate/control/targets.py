"""Target schedules from the config: steps given as θ_a, a configuration q_d or inputs u (Sec. VII, eq. (26)).

The config's steps are parsed once, at the edge (the ``gains`` stage), by :func:`parse_steps` into frozen
:class:`StepSpec` s; the numerics (:func:`make_target`, :func:`build_schedule`,
:func:`collocate.control.certificate.select_gains`) never see a config mapping. Each step becomes one
:class:`~collocate.control.contract.Target` with its equilibrium (:mod:`collocate.theory.equilibria`); :func:`input_kinds` and :func:`tip_distance` say whether a target can be
held by tendons that only pull and how far, at the tip, a requested q_d is from its equilibrium.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Literal, Sequence, get_args

import numpy as np

from collocate.control.contract import Schedule, Target
from collocate.core.settings import ConfigError, config_vector, to_plain
from collocate.core.system import System
from collocate.theory.equilibria import equilibrium_from_inputs, equilibrium_from_theta, range_residual, theta_scale
from collocate.theory.potential import CoordinatesLike, n_actuated

Array = np.ndarray

#: How a schedule step gives its set point: actuation coordinates θ_ad, a configuration q_d or inputs u.
StepKind = Literal["theta_a", "q_d", "u"]
STEP_KINDS: tuple[str, ...] = get_args(StepKind)


def _frozen(a: Array | None) -> Array | None:
    """A read-only float copy (a step is immutable, its arrays too)."""
    if a is None:
        return None
    out = np.array(a, dtype=float)
    out.setflags(write=False)
    return out


@dataclass(frozen=True)
class StepSpec:
    """One schedule step, parsed and checked at the edge (:func:`parse_steps`); the numerics see only these.

    Attributes
    ----------
    t : float
        Start time (s) of the step.
    kind : {"theta_a", "q_d", "u"}
        How the set point is given (see :func:`make_target`).
    value : (m,) array for ``theta_a`` and ``u``, (n,) array for ``q_d``
        θ_ad (units of y), the inputs u (N for tendons) or the configuration q_d.
    q_guess : (n,) array or None
        Start of the step's Newton solve (None: the previous target's q_d, for the first q*).
    """

    t: float
    kind: StepKind
    value: Array
    q_guess: Array | None = None

    def __post_init__(self) -> None:
        if self.kind not in STEP_KINDS:
            raise ConfigError(f"schedule step at t = {self.t}: kind must be one of {', '.join(STEP_KINDS)}, "
                              f"got {self.kind!r}")
        object.__setattr__(self, "t", float(self.t))
        object.__setattr__(self, "value", _frozen(self.value))
        object.__setattr__(self, "q_guess", _frozen(self.q_guess))


def parse_step(step: Any, n: int, m: int) -> StepSpec:
    """One config step ``{t, theta_a | q_d | u [, q_guess]}`` → :class:`StepSpec` (sizes m, n, m; q_guess n).

    Numbers may be numeric strings ("pi/4", the whitelist parser of
    :func:`~collocate.core.settings.config_vector`); other keys are ignored.
    """
    step = to_plain(step)
    keys = [k for k in STEP_KINDS if k in step]
    t = float(step.get("t", 0.0))
    if len(keys) != 1:
        raise ConfigError(f"schedule step at t = {t}: give exactly one of theta_a, q_d, u (got {keys or 'none'})")
    kind = keys[0]
    q_guess = None
    if step.get("q_guess") is not None:
        q_guess = config_vector(step["q_guess"], n, f"schedule step t = {t}: q_guess")
    value = config_vector(step[kind], n if kind == "q_d" else m, f"schedule step t = {t}: {kind}")
    return StepSpec(t=t, kind=kind, value=value, q_guess=q_guess)


def _ordered(steps: Sequence[StepSpec]) -> tuple[StepSpec, ...]:
    """The steps sorted by t; refuses an empty schedule, a first step after t = 0 and two equal start times."""
    if not steps:
        raise ConfigError("schedule: needs at least one step")
    ordered = tuple(sorted(steps, key=lambda s: s.t))
    if ordered[0].t != 0.0:
        raise ConfigError(f"schedule: the first step must start at t = 0, got t = {ordered[0].t}")
    times = [s.t for s in ordered]
    if len(set(times)) != len(times):
        raise ConfigError(f"schedule: two steps start at the same time ({times})")
    return ordered


def parse_steps(cfg_list: Sequence[Any], n: int, m: int) -> tuple[StepSpec, ...]:
    """A config list of steps, e.g. ``[{t: 0.0, theta_a: [...]}, {t: 2.0, q_d: [...]}, {t: 4.0, u: [...]}]``
    → :class:`StepSpec` s sorted by t (each by :func:`parse_step`; the first must start at t = 0, no two at
    the same time). OmegaConf lists are accepted."""
    return _ordered([parse_step(st, n, m) for st in (to_plain(cfg_list) or [])])


def make_target(system: System, coords: CoordinatesLike, step: StepSpec, q_guess: Array | None = None) -> Target:
    """One schedule step → :class:`~collocate.control.contract.Target`.

    - ``theta_a`` (m,): θ_ad directly; q_d from :func:`equilibrium_from_theta`.
    - ``u`` (m,): q_d from the statics ∇U(q) = A(q)u; θ_ad = g(q_d).
    - ``q_d`` (n,): θ_ad = g(q_d); θ_ud, the stored ``q_d`` and u_ff are those of the equilibrium reached for
      that θ_ad (what (23)-(24) converge to), the requested q is kept in ``q_requested`` with its
      ``equilibrium_residual`` (is ∇U(q_d) in range A(q_d)?).

    θ_ud = θ_u(q_d); u_ff is the holding input of the solve (= [∂U_θ/∂θ]_a of :func:`feedforward`). The
    Newton solve starts from ``step.q_guess`` if given, else from ``q_guess`` (default q*).
    """
    if not isinstance(step, StepSpec):  # config text is parsed at the edge (parse_step), never here
        raise TypeError(f"make_target: expected a StepSpec (see parse_step), got {type(step).__name__}")
    t, kind = step.t, step.kind
    n, m, n_a = system.n, system.m, n_actuated(system)
    size = n if kind == "q_d" else m
    if step.value.shape != (size,) or (step.q_guess is not None and step.q_guess.shape != (n,)):
        raise ConfigError(f"schedule step t = {t}: {kind} needs {size} numbers and q_guess {n}, got shapes "
                          f"{step.value.shape} and {None if step.q_guess is None else step.q_guess.shape}")
    if step.q_guess is not None:
        q_guess = step.q_guess
    q_req = u_req = None
    if kind == "theta_a":
        theta_ad = step.value.copy()
        q_d, u_ff = equilibrium_from_theta(system, coords, theta_ad, q_guess)
    elif kind == "u":
        u_req = step.value.copy()
        q_d = equilibrium_from_inputs(system, u_req, q_guess)
        theta_ad = np.asarray(coords.y(q_d), dtype=float)[:m]
        # the given input holds q_d; for m ≤ n it is also [∂U_θ/∂θ]_a (tested), unique
        u_ff = u_req.copy()
    else:
        q_req = step.value.copy()
        theta_ad = np.asarray(coords.y(q_req), dtype=float)[:m]
        q_d, u_ff = equilibrium_from_theta(system, coords, theta_ad, q_req)
    if kind == "theta_a" and m > n:  # the other actuation coordinates follow from q_d: must agree
        y_d = np.asarray(coords.y(q_d), dtype=float)[:m]
        scale = theta_scale(system, coords, q_d)
        if y_d.shape != theta_ad.shape or np.any(np.abs(y_d - theta_ad) > 1e-8 * (np.abs(theta_ad) + np.max(scale))):
            raise ConfigError(f"schedule step t = {t}: theta_a = {theta_ad.tolist()} is not reachable (overactuated: "
                             f"the first {n} components give g(q_d) = {y_d.tolist()})")
    theta_ud = np.asarray(coords.h(q_d), dtype=float)[n_a:]
    residual = range_residual(system, q_req if q_req is not None else q_d)
    return Target(
        t_start=t, theta_ad=theta_ad, theta_ud=theta_ud, q_d=q_d, u_ff=u_ff,
        kind=kind, q_requested=q_req, u_requested=u_req, equilibrium_residual=residual,
    )


def build_schedule(system: System, coords: CoordinatesLike, steps: Sequence[StepSpec]) -> Schedule:
    """Schedule of parsed steps (:func:`parse_steps`), one :func:`make_target` each.

    Steps are sorted by ``t``; the first must start at t = 0. Each step's Newton solve starts from the
    previous target's q_d (the first from q*), unless the step gives ``q_guess``.
    """
    targets: list[Target] = []
    guess: Array | None = None
    for st in _ordered(steps):
        tg = make_target(system, coords, st, guess)
        targets.append(tg)
        guess = tg.q_d
    return Schedule(tuple(targets))


def input_kinds(system: System) -> tuple[tuple[str, ...], tuple[str, ...]]:
    """Names and kinds of the inputs: the actuators of a soft rod (``tendon`` / ``chamber``), else
    ``u1..um`` of kind ``input`` (generalized forces, no sign constraint)."""
    rod_fn = system.extras.get("rod") if system.extras else None
    if rod_fn is None:
        return tuple(f"u{j + 1}" for j in range(system.m)), ("input",) * system.m
    acts = rod_fn().actuators
    return tuple(str(a.name) for a in acts), tuple(str(a.kind) for a in acts)


def tip_distance(system: System, q_a: Array | None, q_b: Array) -> float:
    """‖p_tip(q_a) − p_tip(q_b)‖₂ (m) when the model has a ``tip_pose`` and q_a is given, else NaN."""
    tip = system.tip_pose
    if tip is None or q_a is None:
        return float("nan")
    pa = np.asarray(tip(np.asarray(q_a, dtype=float)), dtype=float)[:3, 3]
    pb = np.asarray(tip(np.asarray(q_b, dtype=float)), dtype=float)[:3, 3]
    return float(np.linalg.norm(pa - pb))

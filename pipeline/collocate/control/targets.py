"""Target schedules from the config: steps given as θ_a, a configuration q_d or inputs u (Sec. VII, eq. (26)).

Each step becomes one :class:`~collocate.control.contract.Target` with its equilibrium
(:mod:`collocate.theory.equilibria`); :func:`input_kinds` and :func:`tip_distance` say whether a target can be
held by tendons that only pull and how far, at the tip, a requested q_d is from its equilibrium.
"""

from __future__ import annotations

from typing import Any, Mapping, Sequence

import numpy as np

from collocate.control.contract import Schedule, Target
from collocate.core.settings import ConfigError, config_vector, to_plain
from collocate.core.system import System
from collocate.theory.equilibria import equilibrium_from_inputs, equilibrium_from_theta, range_residual, theta_scale
from collocate.theory.potential import CoordinatesLike, n_actuated

Array = np.ndarray


def make_target(
    system: System, coords: CoordinatesLike, step: Mapping[str, Any], q_guess: Array | None = None
) -> Target:
    """One schedule step ``{t, theta_a | q_d | u [, q_guess]}`` → :class:`~collocate.control.contract.Target`.

    - ``theta_a`` (m,): θ_ad directly; q_d from :func:`equilibrium_from_theta`.
    - ``u`` (m,): q_d from the statics ∇U(q) = A(q)u; θ_ad = g(q_d).
    - ``q_d`` (n,): θ_ad = g(q_d); θ_ud, the stored ``q_d`` and u_ff are those of the equilibrium reached for
      that θ_ad (what (23)-(24) converge to), the requested q is kept in ``q_requested`` with its
      ``equilibrium_residual`` (is ∇U(q_d) in range A(q_d)?).

    θ_ud = θ_u(q_d); u_ff is the holding input of the solve (= [∂U_θ/∂θ]_a of :func:`feedforward`).
    """
    step = to_plain(step)
    keys = [k for k in ("theta_a", "q_d", "u") if k in step]
    t = float(step.get("t", 0.0))
    if len(keys) != 1:
        raise ConfigError(f"schedule step at t = {t}: give exactly one of theta_a, q_d, u (got {keys or 'none'})")
    kind = keys[0]
    n, m, n_a = system.n, system.m, n_actuated(system)
    if step.get("q_guess") is not None:
        q_guess = config_vector(step["q_guess"], n, f"schedule step t = {t}: q_guess")
    q_req = u_req = None
    if kind == "theta_a":
        theta_ad = config_vector(step["theta_a"], m, f"schedule step t = {t}: theta_a")
        q_d, u_ff = equilibrium_from_theta(system, coords, theta_ad, q_guess)
    elif kind == "u":
        u_req = config_vector(step["u"], m, f"schedule step t = {t}: u")
        q_d = equilibrium_from_inputs(system, u_req, q_guess)
        theta_ad = np.asarray(coords.y(q_d), dtype=float)[:m]
        # the given input holds q_d; for m ≤ n it is also [∂U_θ/∂θ]_a (tested), unique
        u_ff = u_req.copy()
    else:
        q_req = config_vector(step["q_d"], n, f"schedule step t = {t}: q_d")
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


def build_schedule(system: System, coords: CoordinatesLike, steps: Sequence[Mapping[str, Any]]) -> Schedule:
    """Schedule from a config list of steps, e.g.
    ``[{t: 0.0, theta_a: [...]}, {t: 2.0, q_d: [...]}, {t: 4.0, u: [...]}]``.

    Steps are sorted by ``t``; the first must start at t = 0. Each step's Newton solve starts from the
    previous target's q_d (the first from q*), unless the step gives ``q_guess``.
    """
    steps = to_plain(steps)
    if not steps:
        raise ConfigError("schedule: needs at least one step")
    ordered = sorted(steps, key=lambda s: float(s.get("t", 0.0)))
    if float(ordered[0].get("t", 0.0)) != 0.0:
        raise ConfigError(f"schedule: the first step must start at t = 0, got t = {ordered[0].get('t')}")
    times = [float(s.get("t", 0.0)) for s in ordered]
    if len(set(times)) != len(times):
        raise ConfigError(f"schedule: two steps start at the same time ({times})")
    targets: list[Target] = []
    guess: Array | None = None
    for st in ordered:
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

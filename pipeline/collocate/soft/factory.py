"""Factory ``gvs``: a `System` from a hydra ``system`` config (+ optional ``actuation`` config).

Config keys (``system`` group)
------------------------------
factory: gvs
name, description : str
material : {density, young, poisson, viscosity}     defaults for all segments (kg/m³, Pa, -, Pa·s)
segments : list of {length, radius: r | [r_base, r_tip], gauss_points, + any material key to override}
base : {position: [x, y, z], rpy_deg: [roll, pitch, yaw]}   pose of the base frame (extrinsic xyz Euler)
gravity : [gx, gy, gz]                                      m/s², world frame
strain : list of basis blocks (`collocate.soft.bases`), or {map: pcc} for the nonlinear PCC map
actuators : list of actuators (`collocate.soft.routing.build_actuator`): the inputs by default
basis_actuators : list of actuators used by ``kind: actuation`` blocks (default: ``actuators``)
actuator_points : Gauss points per actuator-span piece (default: the segment's gauss_points)
backend : auto | numpy | numba       evaluation of dynamics (auto: compiled kernel when numba is importable)
domain : {angle: rad, strain: -} or {bounds: [[lo, hi], ...]}   sampling box (see `_domain`)
reference : list of n values or null    q* (default 0, the stress-free configuration); y(q*) = 0

``actuation`` group: ``{name, actuators: [...]}`` replaces the system's input actuators, leaving the rod
(and its strain basis) unchanged: ``system=soft_arm actuation=helical_pair``.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import partial

from typing import Any, Mapping

import numpy as np
from scipy.spatial.transform import Rotation

from collocate.soft import rod_derivatives
from collocate.soft.layout import build_segments, gvs_description, plain_config, rod_layout  # noqa: F401 - build_segments re-exported
from collocate.soft.pcc import PCCMap
from collocate.soft.discretization import discretize_rod
from collocate.soft.rod import Rod
from collocate.core.system import ModelError, System
from collocate.models.registry import register

def build_rod(system_cfg: Mapping[str, Any], actuation_cfg: Mapping[str, Any] | None = None) -> Rod:
    """The `Rod` described by the configs (see module docstring): its layout (:func:`rod_layout`)
    discretized at its base pose."""
    cfg = plain_config(system_cfg)
    layout = rod_layout(cfg, actuation_cfg)
    base = cfg.get("base", {}) or {}
    R = Rotation.from_euler("xyz", base.get("rpy_deg", [0.0, 0.0, 0.0]), degrees=True).as_matrix()
    return discretize_rod(
        layout.segments,
        layout.strain,
        layout.inputs,
        gravity=cfg.get("gravity", [0.0, 0.0, -9.81]),
        base_rotation=R,
        base_position=np.asarray(base.get("position", [0.0, 0.0, 0.0]), dtype=float),
        actuator_points=cfg.get("actuator_points"),
        backend=str(cfg.get("backend", "auto")),
        reference=cfg.get("reference"),
    )


def _domain(rod: Rod, spec: Mapping[str, Any]) -> np.ndarray:
    """Sampling box of q.

    ``bounds`` given: used as is. Otherwise a symmetric box whose half-width for coordinate j is the
    largest value at which q_j alone (a) bends the rod by at most ``angle`` rad in total,
    ∫ |k(X)| dX ≤ angle with k the angular part of column j of J_φ(q*), and (b) strains it linearly by at
    most ``strain`` anywhere. PCC: κ_i ∈ ±angle, φ_i ∈ [−π, π], δL_i ∈ ±strain ℓ_i.
    """
    if spec.get("bounds") is not None:
        b = np.asarray(spec["bounds"], dtype=float)
        if b.shape != (rod.n, 2) or np.any(b[:, 0] >= b[:, 1]):
            raise ModelError(f"domain.bounds must be {rod.n} pairs [lo, hi] with lo < hi")
        return b
    angle = float(spec.get("angle", np.pi / 4))
    strain = float(spec.get("strain", 0.05))
    if isinstance(rod.strain, PCCMap):
        half = []
        for s in rod.segments:
            half += [angle, np.pi, strain * s.length]
        half = np.array(half)
    else:
        # a fine midpoint grid, not the Gauss points (a column may vanish at all of them, e.g. P1 at one)
        k = 400
        X = (np.arange(k) + 0.5) * rod.L / k
        Phi = rod.strain.basis(X)  # type: ignore[attr-defined]
        ang = (rod.L / k) * np.sum(np.linalg.norm(Phi[:, :3, :], axis=1), axis=0)
        lin = np.max(np.linalg.norm(Phi[:, 3:, :], axis=1), axis=0)
        with np.errstate(divide="ignore"):
            half = np.minimum(np.where(ang > 0, angle / ang, np.inf), np.where(lin > 0, strain / lin, np.inf))
        if not np.all(np.isfinite(half)):
            raise ModelError("a strain column is identically zero: cannot size the domain")
    return np.stack([-half, half], 1)


@register("gvs")
def gvs_factory(system_cfg: Mapping[str, Any], actuation_cfg: Mapping[str, Any] | None = None) -> System:
    """Build the GVS `System` (soft rods; see module docstring for the config keys)."""
    cfg = plain_config(system_cfg)
    rod = build_rod(cfg, actuation_cfg)
    name = str(cfg.get("name", "gvs"))
    desc = gvs_description(cfg, actuation_cfg)
    return System(
        name=name,
        description=desc,
        coordinates=rod.strain.labels,
        n_inputs=rod.m,
        domain=_domain(rod, cfg.get("domain", {}) or {}),
        reference=np.array(rod.reference),
        actuation_matrix=rod.actuation_matrix,
        actuation_matrices=rod.actuation_matrices,
        dynamics=rod.dynamics,
        potential=rod.potential,
        potential_gradient=rod.potential_gradient,
        # analytic second derivatives exist for linear bases only (rod_derivatives); else FD fallbacks
        potential_hessian=partial(rod_derivatives.potential_hessian, rod) if rod.strain.linear else None,
        potential_derivatives=partial(rod_derivatives.potential_derivatives, rod) if rod.strain.linear else None,
        input_stiffness=partial(rod_derivatives.input_stiffness, rod) if rod.strain.linear else None,
        actuation_derivatives=partial(rod_derivatives.actuation_derivatives, rod) if rod.strain.linear else None,
        bias_velocity_jacobian=partial(rod_derivatives.bias_velocity_jacobian, rod) if rod.strain.linear else None,
        inverse_dynamics_jacobian=(partial(rod_derivatives.inverse_dynamics_position_jacobian, rod)
                                   if rod.strain.linear else None),
        actuation_jacobian=partial(rod_derivatives.actuation_jacobian, rod) if rod.strain.linear else None,
        damping_matrix=rod.damping_matrix,
        actuation_coordinates=rod.actuation_coordinates,
        symbolic=None,
        extras={
            "backbone": rod.backbone,
            "poses": rod.poses,
            "actuator_lengths": rod.actuator_lengths,
            "rod": lambda: rod,
        },
        input_bounds=_input_bounds(rod),
        tip_pose=rod.tip_pose,
        poses_and_potentials=rod.tips_and_potentials,
        valid_state=AxialStretch.of(rod),
        watch_domain=False,  # the domain is a sampling box sized by a bending angle, not where the rod holds
    )


@dataclass(frozen=True)
class AxialStretch:
    """``System.valid_state`` of a rod: the axial stretch ν_x = ξ_4 (1 in the reference, ξ* = (0, 0, 0, 1, 0,
    0)) stays positive at every quadrature point (Magnus and Gauss nodes), i.e. the rod does not fold onto
    itself, where the Cosserat model stops being a rod.

    Attributes
    ----------
    X : (p,) array
        The rod's quadrature points (m).
    stretch_basis : (p, n) array or None
        Row 4 of Φ_ξ(X) for a linear strain basis (ν_x = Φ q + 1); None for a nonlinear map (evaluated).
    rod : Rod
    """

    X: np.ndarray
    stretch_basis: np.ndarray | None
    rod: Rod

    @classmethod
    def of(cls, rod: Rod) -> AxialStretch:
        X = np.concatenate([np.asarray(rod.Z, dtype=float).ravel(), np.asarray(rod.X_gauss, dtype=float)])
        basis = np.asarray(rod.strain.basis(X), dtype=float)[:, 3, :] if rod.strain.linear else None  # type: ignore[attr-defined]
        return cls(X, basis, rod)

    def __call__(self, q: np.ndarray) -> bool:
        if self.stretch_basis is not None:
            nu = self.stretch_basis @ q + float(self.rod.xi_star[3])
        else:
            nu = np.asarray(self.rod.strain.xi(self.X, q), dtype=float)[:, 3]
        return bool(np.all(nu > 0.0))


def _input_bounds(rod: Rod) -> np.ndarray:
    """(m, 2) physical input limits from the actuators' types (tendons [0, ∞), chambers as configured)."""
    b = np.array([a.bounds for a in rod.actuators], dtype=float).reshape(rod.m, 2)
    b.setflags(write=False)
    return b

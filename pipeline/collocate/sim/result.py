"""The result of one closed-loop run (:func:`collocate.sim.simulation.simulate`)."""

from __future__ import annotations

from dataclasses import dataclass, fields
from typing import Any

import numpy as np

Array = np.ndarray

#: Status values of :class:`SimResult`.
STATUSES: tuple[str, ...] = ("success", "nan", "failed", "invalid", "left_domain")


@dataclass(frozen=True)
class SimResult:
    """Outcome of :func:`simulate` (arrays, floats and strings only: storable as HDF5 datasets/attributes).

    k output samples on the uniform grid (fewer when the run stopped early), n coordinates, m inputs,
    n_z integral states, T targets.

    Attributes
    ----------
    t : (k,) array
        Output times (s).
    q, qdot : (k, n) arrays
        Configuration and velocity.
    z : (k, n_z) array
        Controller integral state.
    theta_a : (k, m) array
        Actuation coordinates the controller used (closed form / quadrature / model's y, or the online
        integral of ẏ = Aᵀq̇), units of y.
    theta_a_target : (k, m) array
        θ_ad of the target active at each sample.
    target_index : (k,) int array
        Index of the active target (right-continuous: at a step time the new target).
    u : (k, m) array
        Inputs (N for tendons), recomputed from the stored states by the controller.
    u_lower, u_upper : (m,) arrays or None
        The limits the controller applied (its ``limits``: its own ``u_min``/``u_max`` ∩ the model's input
        bounds), ±inf where none; None when the controller has no ``limits`` attribute.
    saturated : (k, m) int8 array or None
        1 where input j was saturated at sample k: the controller's unclipped output (the same controller
        with its limits removed, at the same state) lies strictly outside [u_lower, u_upper]; None as above.
    tip : (k, 3) array or None
        Tip position (m) from ``System.tip_pose`` (None when the model has none).
    energy : (k,) array
        H = ½ q̇ᵀM(q)q̇ + U(q) (J); NaN when the model has no potential.
    lyapunov : (k,) array or None
        The controller's Lyapunov function along the run, ``controller.lyapunov(meas, z, energy)`` at each
        sample (e.g. for the PD+ (23) V = H − u_ffᵀ(θ_a − θ_ad) + ½ θ̃_aᵀK_P θ̃_a with the active target's
        θ_ad and u_ff; it jumps at target steps); None when the controller has none (no ``lyapunov`` method,
        or it returns None).
    input_power : (k,) array
        q̇ᵀA(q)u (W).
    dissipated_power : (k,) array
        q̇ᵀD(q)q̇ (W) from ``System.damping_matrix`` (NaN without one); Ḣ = input_power − dissipated_power.
    target_times : (T,) array
        Start times of the schedule's targets (s).
    segment_times : (s,) array
        Times (s) where the solver was (re)started: 0 and every input discontinuity inside (0, t_end). Each
        segment is integrated on its own local time origin (see :func:`collocate.sim.segments.run_segment`).
    fallback_times : (f,) array
        Start times (s) of the segments on which ``method`` failed and the fallback solver redid the segment
        (empty when none; the message names them).
    t_reached : float
        Last accepted solver time (s); t_end on success.
    status : {"success", "nan", "failed", "invalid", "left_domain"}
    message : str
    controller : str
        Controller name.
    theta_a_mode : str
    theta_a_source : {"y_fn", "dynamics", "online"}
        Where θ_a came from: ``y_fn(q)``, the model's ``Dynamics.y`` (mode "model" when it agrees with y_fn at
        q0 to 1e-12, or y_fn is None) or the online integral.
    method : str
        Solver.
    steps, nfev, njev, nlu : int
        Accepted steps, right-hand-side evaluations requested by the solver (including scipy's own FD
        Jacobian with ``jacobian: scipy``), Jacobian evaluations, LU decompositions (summed over segments).
    jac_fev : int
        Right-hand-side evaluations inside the hand FD Jacobian (0 with ``jacobian: scipy``).
    dynamics_calls : int
        All ``System.dynamics`` calls made during the integration (solver and Jacobian evaluations, plus
        one initial check), excluding the post-processing.
    restarts : int
        Solver restarts at input discontinuities.
    wall_time : float
        Seconds spent integrating.
    postprocess_time : float
        Seconds spent recomputing the outputs.
    """

    t: Array
    q: Array
    qdot: Array
    z: Array
    theta_a: Array
    theta_a_target: Array
    target_index: Array
    u: Array
    u_lower: Array | None
    u_upper: Array | None
    saturated: Array | None
    tip: Array | None
    energy: Array
    lyapunov: Array | None
    input_power: Array
    dissipated_power: Array
    target_times: Array
    segment_times: Array
    fallback_times: Array
    t_reached: float
    status: str
    message: str
    controller: str
    theta_a_mode: str
    theta_a_source: str
    method: str
    steps: int
    nfev: int
    njev: int
    nlu: int
    jac_fev: int
    dynamics_calls: int
    restarts: int
    wall_time: float
    postprocess_time: float

    @property
    def ok(self) -> bool:
        """The run reached t_end."""
        return self.status == "success"

    def as_dict(self) -> dict[str, Any]:
        """Field name → value (arrays, floats, ints, str); fields that are None are left out."""
        return {f.name: getattr(self, f.name) for f in fields(self) if getattr(self, f.name) is not None}


__all__ = ["STATUSES", "SimResult"]

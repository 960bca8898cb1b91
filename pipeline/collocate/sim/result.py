"""The result of one closed-loop run (:func:`collocate.sim.simulation.simulate`), stored field by field under
``runs/<label>`` of ``simulate.h5`` (:mod:`collocate.artifacts.codec`)."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from collocate.core.stored import NOT_STORED, stored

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
        θ_ad of the target active at each sample (NaN when the schedule has no targets).
    target_index : (k,) int array
        Index of the active target (right-continuous: at a step time the new target); −1 when the schedule
        has no targets (an open loop on its own inputs).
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
        Seconds spent integrating (not stored; 0 when read back from an artifact).
    postprocess_time : float
        Seconds spent recomputing the outputs (not stored; 0 when read back).
    """

    t: Array = stored("(k,) output times", "s")
    q: Array = stored("(k, n) configuration", "model units")
    qdot: Array = stored("(k, n) velocity", "model units/s")
    z: Array = stored("(k, n_z) controller integral state")
    theta_a: Array = stored("(k, m) actuation coordinates the controller used", "units of y")
    theta_a_target: Array = stored("(k, m) θ_ad of the active target", "units of y")
    target_index: Array = stored("(k,) index of the active target (0-based)")
    u: Array = stored("(k, m) inputs, recomputed from the stored states", "input units (N for tendons)")
    u_lower: Array | None = stored("(m,) lower input limits the controller applied (-inf: none)", "input units")
    u_upper: Array | None = stored("(m,) upper input limits the controller applied (inf: none)", "input units")
    saturated: Array | None = stored("(k, m) 1 where an input was saturated")
    tip: Array | None = stored("(k, 3) tip position from System.tip_pose", "m")
    energy: Array = stored("(k,) H = ½ q̇ᵀM q̇ + U (NaN: no potential)", "J")
    lyapunov: Array | None = stored("(k,) the controller's Lyapunov function along the run", "J")
    input_power: Array = stored("(k,) q̇ᵀA(q)u", "W")
    dissipated_power: Array = stored("(k,) q̇ᵀD(q)q̇ (NaN: no damping matrix)", "W")
    target_times: Array = stored("(T,) start times of the targets", "s")
    segment_times: Array = stored("(s,) times where the solver was (re)started", "s")
    fallback_times: Array = stored("(f,) starts of the segments redone by the fallback solver", "s")
    t_reached: float = stored("last accepted solver time", "s")
    status: str = stored("success, nan, failed or invalid")
    message: str = stored("the solver's or the stop condition's message")
    controller: str = stored("controller name")
    theta_a_mode: str = stored("θ_a read by the controller: closed_form, quadrature, model or online")
    theta_a_source: str = stored("where θ_a came from: y_fn, dynamics or online")
    method: str = stored("implicit solver (BDF or Radau)")
    steps: int = stored("accepted solver steps")
    nfev: int = stored("right-hand-side evaluations requested by the solver")
    njev: int = stored("Jacobian evaluations")
    nlu: int = stored("LU decompositions")
    jac_fev: int = stored("right-hand-side evaluations inside the hand FD Jacobian")
    dynamics_calls: int = stored("System.dynamics calls during the integration")
    restarts: int = stored("solver restarts at input discontinuities")
    # machine-dependent: printed, never stored (reruns give byte-identical files)
    wall_time: float = field(default=0.0, metadata=NOT_STORED)
    postprocess_time: float = field(default=0.0, metadata=NOT_STORED)

    @property
    def ok(self) -> bool:
        """The run reached t_end."""
        return self.status == "success"


__all__ = ["STATUSES", "SimResult"]

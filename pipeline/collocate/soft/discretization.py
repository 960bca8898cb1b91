"""Discretizing a GVS rod: the quadrature grids, section fields, basis matrices and actuation points that make
an immutable :class:`~collocate.soft.rod.Rod` (see the module docstring of :mod:`collocate.soft.rod`).

:func:`discretize_rod` is a short pipeline of named steps: checks of the segments → the base pose → the
Gauss/Magnus grid with the section fields and, for a linear basis, Φ, K and D → each actuator's points, weights
and offsets → ξ, τ, ‖τ‖ at q* (the zero of y) → the compiled kernel's arguments → the frozen Rod.
"""

from __future__ import annotations

from typing import Any, Callable, Sequence

import numpy as np

from collocate.core.system import ModelError
from collocate.soft.bases import StrainMap
from collocate.soft.geometry import Segment, gauss_grid, section_field, span_quadrature
from collocate.soft.lie import skew
from collocate.soft.rod import ZANNA, Rod, actuator_tau

Array = np.ndarray


def _frozen(a: Array) -> Array:
    a = np.ascontiguousarray(a)
    a.setflags(write=False)
    return a


def base_pose(base_rotation: Array | None, base_position: Array | None) -> Array:
    """g_0, (4, 4): the base frame w.r.t. the world frame."""
    g0 = np.eye(4)
    if base_rotation is not None:
        g0[:3, :3] = base_rotation
    if base_position is not None:
        g0[:3, 3] = base_position
    return _frozen(g0)


def check_segments(segments: Sequence[Segment]) -> None:
    """Segments in series, contiguous from X = 0, with positive lengths (else ModelError)."""
    x0 = 0.0
    for s in segments:
        if abs(s.start - x0) > 1e-12 or s.length <= 0:
            raise ModelError("segments must be contiguous from X = 0 with positive lengths")
        x0 = s.end


def grid_fields(segments: tuple[Segment, ...], strain: StrainMap, L: float) -> dict[str, Any]:
    """Nodes, Magnus steps and Zanna points, Gauss points and weights, the section fields there and, for a
    linear basis, Φ at the Zanna and Gauss points, K = ∫ΦᵀΣΦ dX, D = ∫ΦᵀΥΦ dX and ξ*."""
    X, gauss_idx, weights = gauss_grid(segments, strain.breakpoints, L)
    h = np.diff(X)
    Z = X[:-1, None] + h[:, None] * ZANNA[None, :]  # (I, 2)
    Xg = X[gauss_idx]
    sigma = section_field(segments, Xg, "stiffness")
    Ms = section_field(segments, Xg, "inertia")
    ups = section_field(segments, Xg, "damping")
    out = dict(X_nodes=X, h=h, Z=Z, gauss_idx=gauss_idx, X_gauss=Xg, w=weights, sigma=sigma, Ms=Ms, ups=ups,
               rhoA=Ms[:, 3])
    if strain.linear:
        basis = strain.basis  # type: ignore[attr-defined]
        PhiG = basis(Xg)
        wS = (weights[:, None] * sigma)[:, :, None] * PhiG
        wU = (weights[:, None] * ups)[:, :, None] * PhiG
        out |= dict(Phi1=basis(Z[:, 0]), Phi2=basis(Z[:, 1]), PhiG=PhiG, K=np.einsum("gai,gaj->ij", PhiG, wS),
                    D=np.einsum("gai,gaj->ij", PhiG, wU),
                    xi_star=np.asarray(strain.xi_star, dtype=float))  # type: ignore[attr-defined]
    return {k: _frozen(np.asarray(v)) for k, v in out.items()}


def actuation_fields(segments: tuple[Segment, ...], strain: StrainMap, actuators: tuple, L: float,
                     points: int | None, reference: Array) -> dict[str, Any]:
    """Each actuator's quadrature points on its span, weights (× area for chambers), signs, offsets d, d' and
    d̃, Φ there (linear bases) and ξ, τ, ‖τ‖ at q* (empty for a rod without actuators)."""
    if not actuators:
        return {}
    m = len(actuators)
    Xa, wa, idx_a = span_quadrature(segments, actuators, L, points)
    W = np.zeros((m, Xa.size))
    W[idx_a, np.arange(Xa.size)] = wa
    d = np.empty((Xa.size, 3))
    dp = np.empty((Xa.size, 3))
    for i, act in enumerate(actuators):
        sel = idx_a == i
        d[sel] = act.d(Xa[sel])
        dp[sel] = act.d_prime(Xa[sel])
    out: dict[str, Any] = dict(X_act=Xa, W_act=W, sign_act=np.array([a.sign for a in actuators]), d_act=d,
                               dp_act=dp, dskew_act=skew(d))
    if strain.linear:
        out["Phi_act"] = strain.basis(Xa)  # type: ignore[attr-defined]
        xi_ref = out["Phi_act"] @ reference + np.asarray(strain.xi_star, dtype=float)  # type: ignore[attr-defined]
    else:
        xi_ref = strain.xi(Xa, reference)
    tau_ref = actuator_tau(xi_ref, dp, out["dskew_act"])
    out |= dict(xi_act_ref=xi_ref, tau_act_ref=tau_ref, nrm_act_ref=np.linalg.norm(tau_ref, axis=1))
    return {k: _frozen(np.asarray(v)) for k, v in out.items()}


def kernel_arrays(strain: StrainMap, fields: dict[str, Any], n: int, m: int) -> tuple | None:
    """The arrays of the compiled kernels (dynamics, gravity Hessian, velocity Jacobian) for a linear basis;
    None for a nonlinear map."""
    if not strain.linear:
        return None
    f = fields
    nodes = f["X_nodes"].size
    is_gauss = np.zeros(nodes, dtype=np.bool_)
    is_gauss[f["gauss_idx"]] = True
    w_node = np.zeros(nodes)
    w_node[f["gauss_idx"]] = f["w"]
    Ms_node = np.zeros((nodes, 6))
    Ms_node[f["gauss_idx"]] = f["Ms"]
    if m:
        act = tuple(f[k] for k in ("Phi_act", "d_act", "dp_act", "W_act", "sign_act", "reference", "tau_act_ref",
                                   "nrm_act_ref"))
    else:
        z3 = np.zeros((0, 3))
        act = (np.zeros((0, 6, n)), z3, z3, np.zeros((0, 0)), np.zeros(0), f["reference"], z3, np.zeros(0))
    args = (f["Phi1"], f["Phi2"], f["h"], is_gauss, w_node, Ms_node, f["g0"], f["gravity"], f["K"], f["D"],
            f["xi_star"], *act)
    return tuple(np.ascontiguousarray(a) for a in args)


def compiled_dynamics() -> Callable[..., tuple]:
    """The compiled dynamics kernel (:func:`collocate.soft.kernel.dynamics_kernel`), for a rod whose
    ``kernel_args`` are set (numba importable: :func:`kernel_args` checked it)."""
    # Local on purpose (start-up speed, not a cycle): the kernel module imports numba (≈ 0.5 s).
    from collocate.soft import kernel

    return kernel.dynamics_kernel


def kernel_args(backend: str, arrays: tuple | None) -> tuple | None:
    """The compiled dynamics kernel's arguments when it is used (a linear basis, numba there, ``backend``
    auto/numba), else None (the numpy path)."""
    # Local on purpose (start-up speed, not a cycle): the kernel module imports numba (≈ 0.5 s).
    from collocate.soft import kernel

    if backend not in ("auto", "numpy", "numba"):
        raise ModelError(f"backend must be auto, numpy or numba, got {backend!r}")
    if backend == "numpy" or arrays is None:
        return None
    if not kernel.available():
        if backend == "numba":
            raise ModelError("backend numba requested but numba is not installed")
        return None
    return arrays


def discretize_rod(
    segments: Sequence[Segment],
    strain: StrainMap,
    actuators: Sequence = (),
    gravity: Sequence[float] = (0.0, 0.0, -9.81),
    base_rotation: Array | None = None,
    base_position: Array | None = None,
    actuator_points: int | None = None,
    backend: str = "auto",
    reference: Array | None = None,
) -> Rod:
    """The immutable :class:`~collocate.soft.rod.Rod` of these parts.

    Parameters
    ----------
    segments : sequence of Segment
        In series, contiguous from X = 0.
    strain : StrainMap
        Linear basis or nonlinear map.
    actuators : sequence of Actuator
        Inputs, in the order of the columns of A.
    gravity : (3,) array
        g_vec in the base frame (m/s²).
    base_rotation, base_position : (3, 3), (3,) arrays
        Pose g_0 of the base frame w.r.t. the world frame.
    actuator_points : int or None
        Gauss points per element piece of each actuator span (default: the segment's gauss_points).
    backend : {"auto", "numpy", "numba"}
        Evaluation of ``dynamics`` for linear bases: the compiled kernel ("auto": when numba is importable)
        or the vectorized numpy path (always for nonlinear maps).
    reference : (n,) array or None
        q* where the actuation coordinates vanish (default: the stress-free q = 0).
    """
    segs, acts = tuple(segments), tuple(actuators)
    check_segments(segs)
    n, m, L = strain.n, len(acts), segs[-1].end
    ref = _frozen(np.zeros(n) if reference is None else np.asarray(reference, dtype=float))
    if ref.shape != (n,):
        raise ModelError(f"reference must have {n} components, got {ref.shape}")
    fields: dict[str, Any] = dict(segments=segs, strain=strain, actuators=acts, L=L, n=n, m=m, reference=ref,
                                  gravity=_frozen(np.asarray(gravity, dtype=float)),
                                  g0=base_pose(base_rotation, base_position))
    fields |= grid_fields(segs, strain, L)
    fields |= actuation_fields(segs, strain, acts, L, actuator_points, ref)
    arrays = kernel_arrays(strain, fields, n, m)
    args = kernel_args(backend, arrays)
    return Rod(**fields, kernel_args=args, kernel_arrays=arrays, backend="numpy" if args is None else "numba",
               dynamics_kernel=None if args is None else compiled_dynamics())


__all__ = ["actuation_fields", "base_pose", "check_segments", "compiled_dynamics", "discretize_rod", "grid_fields",
           "kernel_args",
           "kernel_arrays"]

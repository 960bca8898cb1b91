"""The closed-loop right-hand side: state layout, one dynamics call, one controller call.

The state is x = (q, q̇, z[, y_o]): configuration, velocity, the controller's integral state z
(``controller.n_z`` components, e.g. z = ∫ tanh(θ̃_a) of the P-satI-D (24)) and, in the ``online``
θ_a mode, the actuation coordinates integrated along the motion, ẏ_o = Aᵀ(q) q̇ (as the paper does:
"y has been computed through numerical integration"), so

    q̇ = q̇,   q̈ = M⁻¹(A u − bias),   ż = controller's ż,   ẏ_o = Aᵀ q̇,   u = controller(meas, z).

Each evaluation makes exactly one ``System.dynamics(q, q̇)`` call (M, bias, A and, for thread-like
actuators, y) and one controller call.

Jacobian ∂ẋ/∂x, by the solver setting ``jacobian``:

- ``analytic`` (default, :meth:`ClosedLoop.jacobian_analytic`): the structure of ẋ. With M q̈ = A u − bias,

      ∂q̈/∂q = M⁻¹(∂(A u)/∂q|_u + A ∂u/∂q − ∂(M q̈ + bias)/∂q|_{q̇, q̈}),
      ∂q̈/∂q̇ = M⁻¹(A ∂u/∂q̇ − ∂bias/∂q̇),   ∂q̈/∂z = M⁻¹ A ∂u/∂z,   ∂q̈/∂y_o = M⁻¹ A ∂u/∂θ_a,   ∂ẏ_o/∂q̇ = Aᵀ,

  (one solve with M for all columns), the first from differentiating M(q) q̈ = A(q) u − bias(q, q̇) at fixed
  q̇ and q̈: the model's inverse-dynamics position Jacobian and ∂A/∂q (:class:`PositionDerivatives`, e.g. the
  compiled GVS kernels) with the law's total ∂u/∂q = ∂u/∂q|_direct + ∂u/∂θ_a Aᵀ + ∂u/∂θ̇_a ∂(Aᵀq̇)/∂q +
  ∂u/∂A · ∂A/∂q (θ_a = the model's y, J_y = Aᵀ; online θ_a is a state, ∂ẏ_o/∂q = ∂(Aᵀq̇)/∂q). ∂bias/∂q̇ is the
  model's (``System.bias_velocity_jacobian``; else forward differences of the dynamics in q̇), the controller's
  derivatives its own (:class:`~collocate.control.contract.ControllerDerivatives`; a law without them: central
  differences of the controller alone, no dynamics call: u and ż see q̇ through q̇ and θ̇_a = Aᵀq̇). Without the
  model's position derivatives, with θ_a read through ``y_fn`` or a law without its q and A parts the q columns
  are forward differences of the whole right-hand side. Dynamics calls per Jacobian: 1 (closed-form q columns),
  else n + 1 (+ n without the model's ∂bias/∂q̇: never more than ``fd``), against N + 1.
- ``fd`` (:meth:`ClosedLoop.jacobian`): forward differences of the right-hand side, N + 1 evaluations for N
  state components, with the exact [0 I 0 0] block of q̇; the test oracle of ``analytic``.
- ``scipy``: scipy's own ``num_jac``.

Step h_j = √ε · max(|x_j|, 1). Measurements: ``benchmarks/bench_closed_loop.py`` (fd vs num_jac) and
``benchmarks/bench_jacobian.py`` (analytic vs fd).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable, NamedTuple

import numpy as np

from collocate.control.contract import Controller, ControllerDerivatives, Measurement
from collocate.core.system import Dynamics, System

Array = np.ndarray
_SQRT_EPS = float(np.sqrt(np.finfo(float).eps))
_CBRT_EPS = float(np.cbrt(np.finfo(float).eps))


class Stop(Exception):
    """Raised inside the right-hand side to abort the run (status, message)."""

    def __init__(self, status: str, message: str) -> None:
        super().__init__(message)
        self.status = status


@dataclass(frozen=True)
class ThetaA:
    """How the controller's θ_a is read at a state: the online states, the model's ``Dynamics.y``, or y_fn.

    Attributes
    ----------
    m : int
        Number of actuation coordinates read (the first m of y).
    source : {"y_fn", "dynamics", "online", "none"}
        "online": the states x[i_o:]; "dynamics": ``Dynamics.y`` of the same dynamics call; "y_fn":
        ``y_fn(q)``; "none": no θ_a (an empty vector, for inputs given as a function of (t, q, q̇)).
    y_fn : callable (n,) -> (≥ m,) or None
    model_y : bool
        The online states start at the model's ``Dynamics.y`` (else at y_fn(q0)).
    """

    m: int
    source: str
    y_fn: Callable[[Array], Array] | None = None
    model_y: bool = False

    def initial(self, q0: Array, dyn0: Dynamics) -> Array:
        """Initial online states y_o(0) (m,), empty unless the source is "online"."""
        if self.source != "online":
            return np.zeros(0)
        return np.asarray(dyn0.y, dtype=float).reshape(-1)[: self.m] if self.model_y else self.of_q(q0)

    def of_q(self, q: Array) -> Array:
        """y_fn(q)[:m]."""
        assert self.y_fn is not None
        return np.asarray(self.y_fn(q), dtype=float).reshape(-1)[: self.m]

    def read(self, q: Array, dyn: Dynamics, online: Array) -> Array:
        """θ_a (m,) at q from this evaluation's dynamics or the online states ``online``."""
        if self.source == "online":
            return online
        if self.source == "dynamics" and dyn.y is not None:
            return np.asarray(dyn.y, dtype=float).reshape(-1)[: self.m]
        if self.source == "none":
            return np.zeros(0)
        return self.of_q(q)


class Evaluation(NamedTuple):
    """Everything one right-hand-side evaluation computed at (t, x).

    Attributes
    ----------
    xdot : (N,) array
    u : (m,) array
    theta_a : (m,) array
    A : (n, m) array
    M : (n, n) array
    meas : Measurement
        What the controller saw.
    bias : (n,) array
        c + ∂U/∂q + ∂F/∂q̇ of this evaluation's dynamics call.
    """

    xdot: Array
    u: Array
    theta_a: Array
    A: Array
    M: Array
    meas: Measurement
    bias: Array


class PositionDerivatives(NamedTuple):
    """What the q columns of the analytic Jacobian need from the model (``System.inverse_dynamics_jacobian`` and
    ``System.actuation_jacobian``).

    Attributes
    ----------
    inverse_dynamics : callable (q, q̇, q̈) -> (n, n)
        ∂(M(q) q̈ + bias(q, q̇))/∂q at fixed q̇, q̈.
    actuation : callable q -> (n, m, n)
        ∂A/∂q, entry [k, i, j] = ∂A_ki/∂q_j.
    """

    inverse_dynamics: Callable[[Array, Array, Array], Array]
    actuation: Callable[[Array], Array]

    @classmethod
    def of(cls, system: System) -> PositionDerivatives | None:
        """The system's, or None when it lacks either."""
        idj, aj = system.inverse_dynamics_jacobian, system.actuation_jacobian
        return None if idj is None or aj is None else cls(idj, aj)


class ClosedLoop:
    """ẋ = f(t, x) of the closed loop M q̈ + bias = A u, u = controller(meas, z) (module docstring).

    Parameters
    ----------
    dynamics : callable (q, q̇) -> Dynamics
    controller : Controller
    n, m : int
        Coordinates and inputs.
    theta_a : ThetaA
        How θ_a is read; with source "online" the state carries m extra components ẏ_o = Aᵀq̇.
    bias_velocity_jacobian : callable (q, q̇) -> (n, n), or None
        ∂bias/∂q̇ of the model (``System.bias_velocity_jacobian``) for :meth:`jacobian_analytic`; None: forward
        differences of ``dynamics`` in q̇.
    position : PositionDerivatives or None
        The model's ∂(M q̈ + bias)/∂q and ∂A/∂q for the q columns of :meth:`jacobian_analytic`; None (or a θ_a read
        through ``y_fn``, or a law without q and A derivatives): forward differences of the right-hand side in q.

    Attributes
    ----------
    calls : int
        Right-hand-side (= dynamics) evaluations so far.
    jac_fev : int
        Of those, the ones spent inside :meth:`jacobian`.
    """

    def __init__(self, dynamics: Callable[[Array, Array], Dynamics], controller: Controller, n: int, m: int,
                 theta_a: ThetaA, bias_velocity_jacobian: Callable[[Array, Array], Array] | None = None,
                 position: PositionDerivatives | None = None) -> None:
        self.dynamics, self.controller, self.n, self.m, self.theta_a = dynamics, controller, n, m, theta_a
        self.bias_velocity_jacobian = bias_velocity_jacobian
        # the q columns in closed form need θ_a's own q-derivative: Aᵀ for the model's y (J_y = Aᵀ), none online
        self.position = position if theta_a.source in ("dynamics", "online", "none") else None
        self.n_z = int(getattr(controller, "n_z", 0))
        self.online = theta_a.source == "online"
        self.i_z, self.i_o = 2 * n, 2 * n + self.n_z
        self.size = self.i_o + (m if self.online else 0)
        self.calls = 0
        self.jac_fev = 0

    def z(self, x: Array) -> Array:
        """The controller's integral state in x (or in the rows of a (k, N) array)."""
        return x[..., self.i_z:self.i_o]

    def evaluate(self, t: float, x: Array, t_cap: float = np.inf) -> Evaluation:
        """(ẋ, u, θ_a, A, M, measurement) at (t, x); the controller sees t clamped below ``t_cap`` (the current
        segment's end: its left limit there). Raises :class:`Stop` on non-finite values or a singular M.

        ≈ 4500 calls a run: besides the dynamics call (≈ 55 µs) it is the arithmetic of the module docstring and no
        more (the conversions are no-ops for the arrays the models return; ``bench_closed_loop.py --breakdown``
        prints the split)."""
        self.calls += 1
        n, m, i_z, i_o, n_z = self.n, self.m, self.i_z, self.i_o, self.n_z
        q, qd, z = x[:n], x[n:i_z], x[i_z:i_o]
        dyn = self.dynamics(q, qd)
        A = np.asarray(dyn.A, dtype=float).reshape(n, m)
        theta = self.theta_a.read(q, dyn, x[i_o:])
        thd = A.T @ qd
        meas = Measurement(t if t < t_cap else np.nextafter(t_cap, -np.inf), q, qd, theta, thd, A)
        u, zd = self.controller(meas, z)
        u = np.asarray(u, dtype=float).reshape(m)
        M, bias = np.asarray(dyn.M, dtype=float), np.asarray(dyn.bias, dtype=float)
        rhs = A @ u - bias
        zd = np.asarray(zd, dtype=float).reshape(n_z)
        # count_nonzero(isfinite(a)) == a.size, not isfinite(a).all(): the method's Python wrapper cost 0.4 µs of
        # each check's 1 µs (three checks a call), and no arithmetic on the values (a NaN-producing test would warn)
        if (np.count_nonzero(np.isfinite(rhs)) != n or np.count_nonzero(np.isfinite(M)) != M.size
                or np.count_nonzero(np.isfinite(zd)) != n_z):
            raise Stop("nan", f"non-finite dynamics, input or integral rate at t = {t:.6g}")
        try:
            qdd = np.linalg.solve(M, rhs)
        except np.linalg.LinAlgError as exc:
            raise Stop("failed", f"singular mass matrix at t = {t:.6g}: {exc}") from None
        xdot = np.concatenate((qd, qdd, zd, thd) if self.online else (qd, qdd, zd))
        return Evaluation(xdot, u, theta, A, M, meas, bias)

    def rhs(self, t: float, x: Array, t_cap: float = np.inf) -> Array:
        """ẋ at (t, x)."""
        return self.evaluate(t, x, t_cap).xdot

    def jacobian(self, t: float, x: Array, t_cap: float = np.inf) -> Array:
        """∂ẋ/∂x (N, N) by forward differences, with the exact [0 I 0 0] rows of q̇."""
        N, n = self.size, self.n
        f0 = self.rhs(t, x, t_cap)
        J = np.empty((N, N))
        for j in range(N):
            h = _SQRT_EPS * max(abs(x[j]), 1.0)
            xp = x.copy()
            xp[j] += h
            J[:, j] = (self.rhs(t, xp, t_cap) - f0) / (xp[j] - x[j])
        J[:n, :] = 0.0  # d q / dt = q̇: exact block
        J[:n, n:2 * n] = np.eye(n)
        self.jac_fev += N + 1
        return J

    def jacobian_analytic(self, t: float, x: Array, t_cap: float = np.inf) -> Array:
        """∂ẋ/∂x (N, N) from the structure of ẋ (module docstring): the q̇, z and y_o columns through the model's
        ∂bias/∂q̇ and the controller's derivatives, the q columns in closed form when the model and the law give
        their q-derivatives (:meth:`_position_columns`), else by forward differences; one solve with M."""
        n, N, i_z, i_o = self.n, self.size, self.i_z, self.i_o
        calls0 = self.calls
        ev = self.evaluate(t, x, t_cap)
        J = np.zeros((N, N))
        J[:n, n:2 * n] = np.eye(n)
        q, qd = x[:n], x[n:2 * n]
        A = ev.A
        d = self._law_derivatives(ev, x)
        du, dzd = self._controller_columns(ev, x, d)
        rhs = A @ du
        rhs[:, :n] -= self._bias_velocity(q, qd, ev.bias)
        given = d is not None and all(p is not None for p in (d.du_dq, d.du_dA, d.dzd_dq, d.dzd_dA))
        position = self.position if given else None
        if position is not None:  # q columns: M ∂q̈/∂q = ∂(A u)/∂q|_u + A ∂u/∂q − ∂(M q̈ + bias)/∂q|_{q̈}
            dA = np.asarray(position.actuation(q), dtype=float)
            du_q, dzd_q, dthd = self._position_columns(ev, d, dA)
            rhs = np.hstack([np.einsum("kij,i->kj", dA, ev.u) + A @ du_q
                             - np.asarray(position.inverse_dynamics(q, qd, ev.xdot[n:2 * n]), dtype=float), rhs])
            J[i_z:i_o, :n] = dzd_q
            if self.online:
                J[i_o:, :n] = dthd
        else:
            for j in range(n):  # q moves M, bias, A, y and u: the whole right-hand side
                xp = x.copy()
                xp[j] += _SQRT_EPS * max(abs(x[j]), 1.0)
                J[n:, j] = (self.rhs(t, xp, t_cap)[n:] - ev.xdot[n:]) / (xp[j] - x[j])
        # one solve with all right-hand sides (numpy's LAPACK: scipy.linalg.lu_solve measured 20 ms per call here,
        # its bundled BLAS threads competing on a loaded machine)
        sol = np.linalg.solve(ev.M, rhs)
        if position is not None:
            J[n:2 * n, :n] = sol[:, :n]
        J[n:2 * n, n:] = sol[:, -(N - n):]
        J[i_z:i_o, n:] = dzd
        if self.online:
            J[i_o:, n:2 * n] = A.T
        self.jac_fev += self.calls - calls0
        return J

    def _position_columns(self, ev: Evaluation, d: ControllerDerivatives, dA: Array) -> tuple[Array, Array, Array]:
        """(∂u/∂q, ∂ż/∂q, ∂θ̇_a/∂q), (m, n), (n_z, n), (m, n): the law's direct q and A parts chained with
        ∂θ̇_a/∂q = Σ_k q̇_k ∂A_k·/∂q and ∂θ_a/∂q = Aᵀ for the model's y (J_y = Aᵀ; online θ_a is a state)."""
        qd = ev.meas.qdot
        dthd = np.einsum("k,klj->lj", qd, dA)
        dth = ev.A.T if self.theta_a.source == "dynamics" else None
        out = []
        for dq, dAu, dtheta, dtheta_dot in ((d.du_dq, d.du_dA, d.du_dtheta, d.du_dtheta_dot),
                                            (d.dzd_dq, d.dzd_dA, d.dzd_dtheta, d.dzd_dtheta_dot)):
            total = dq + dtheta_dot @ dthd + np.einsum("ikl,klj->ij", dAu, dA)
            if dth is not None:
                total = total + dtheta @ dth
            out.append(total)
        return out[0], out[1], dthd

    def _bias_velocity(self, q: Array, qd: Array, b0: Array) -> Array:
        """∂bias/∂q̇ (n, n): the model's, else forward differences of the dynamics from the base point's bias b0
        (n calls, counted in ``calls``: with them a Jacobian costs 2n + 1 ≤ N + 1 evaluations, as ``fd``)."""
        if self.bias_velocity_jacobian is not None:
            return np.asarray(self.bias_velocity_jacobian(q, qd), dtype=float)
        out = np.empty((self.n, self.n))
        for j in range(self.n):
            v = qd.copy()
            v[j] += _SQRT_EPS * max(abs(qd[j]), 1.0)
            out[:, j] = (np.asarray(self.dynamics(q, v).bias, dtype=float) - b0) / (v[j] - qd[j])
        self.calls += self.n
        return out

    def _law_derivatives(self, ev: Evaluation, x: Array) -> ControllerDerivatives | None:
        """The law's own derivatives at this evaluation (None: it has none, or not here)."""
        exact = getattr(self.controller, "derivatives", None)
        return None if exact is None else exact(ev.meas, x[self.i_z:self.i_o])

    def _controller_columns(self, ev: Evaluation, x: Array, d: ControllerDerivatives | None) -> tuple[Array, Array]:
        """(∂u/∂x, ∂ż/∂x) over the q̇, z and y_o columns of x, (m, N − n) and (n_z, N − n): the controller's own
        ``derivatives`` when it has them, else central differences of the controller alone (M, A and θ_a from q
        do not change along these columns). Central, step
        ε^{1/3}·max(|x_j|, 1): the controller is cheap, and forward differences would leave errors of √ε·|u|
        relative to derivatives that may be much smaller than u."""
        n, i_z, i_o = self.n, self.i_z, self.i_o
        meas, z0 = ev.meas, x[i_z:i_o]
        if d is not None:  # the law's own derivatives, chained with θ̇_a = Aᵀq̇
            du = [d.du_dqdot + d.du_dtheta_dot @ ev.A.T, d.du_dz] + ([d.du_dtheta] if self.online else [])
            dzd = [d.dzd_dqdot + d.dzd_dtheta_dot @ ev.A.T, d.dzd_dz] + ([d.dzd_dtheta] if self.online else [])
            return np.hstack(du), np.hstack(dzd)
        cols = self.size - n
        du, dzd = np.empty((self.m, cols)), np.empty((self.n_z, cols))
        for c in range(cols):
            j = n + c
            h = _CBRT_EPS * max(abs(x[j]), 1.0)
            out = []
            for step in (h, -h):
                mp, zp = meas, z0
                if j < i_z:  # q̇_k: the controller sees q̇ and θ̇_a = Aᵀq̇
                    k = j - n
                    qd = meas.qdot.copy()
                    qd[k] += step
                    mp = meas._replace(qdot=qd, theta_a_dot=meas.theta_a_dot + step * ev.A[k])
                elif j < i_o:
                    zp = z0.copy()
                    zp[j - i_z] += step
                else:  # online θ_a
                    th = meas.theta_a.copy()
                    th[j - i_o] += step
                    mp = meas._replace(theta_a=th)
                u, zd = self.controller(mp, zp)
                out.append((np.asarray(u, dtype=float).reshape(self.m), np.asarray(zd, dtype=float).reshape(self.n_z)))
            du[:, c] = (out[0][0] - out[1][0]) / (2 * h)
            dzd[:, c] = (out[0][1] - out[1][1]) / (2 * h)
        return du, dzd

__all__ = ["ClosedLoop", "Evaluation", "PositionDerivatives", "Stop", "ThetaA"]

"""Numerical helpers shared by the check, the synthesis and later stages.

Central finite differences with an error estimate (used for the numeric integrability test of eq. (4)
and for verifying J_g = Aᵀ, eq. (3)), Gauss–Legendre quadrature on [0, 1] (numeric homotopy integral
of the passive output), seeded sampling of box domains, and a small helper that runs a function in a
forked worker process under a wall-clock budget (sympy has no timeout of its own).
"""

from __future__ import annotations

import multiprocessing
import time
import warnings
from dataclasses import dataclass
from typing import Any, Callable

import numpy as np

Array = np.ndarray

EPS = float(np.finfo(float).eps)


# --------------------------------------------------------------------------------------------------
# Finite differences
# --------------------------------------------------------------------------------------------------


def default_fd_step(scale: Array | float) -> Array:
    """Step of a central difference balancing truncation and round-off error.

    The central difference D(h) = (f(x + h) − f(x − h)) / (2h) has truncation error h² f‴/6 and
    round-off error ≈ ε |f| / h; their sum is smallest for h ≈ (3ε)^{1/3} · scale, where scale is the
    length over which f changes appreciably (the domain width of that coordinate). We use
    h = ε^{1/3} · scale ≈ 6.1e-6 · scale.

    Parameters
    ----------
    scale : (n,) array or float
        Characteristic length of each coordinate, in the coordinate's units (positive).

    Returns
    -------
    (n,) array
        Step per coordinate, same units as ``scale``.
    """
    scale = np.asarray(scale, dtype=float)
    return np.cbrt(EPS) * np.where(scale > 0.0, scale, 1.0)


#: Smallest step of a central difference, in units of ε · max(|x_k|, scale_k): below ~ε |x_k| the
#: perturbed coordinate x_k ± h rounds back to x_k and every difference is exactly zero, and until
#: ~1e3 ε |x_k| the difference carries fewer than three significant digits (a zero difference would read
#: as a symmetric Jacobian, i.e. as integrable).
FD_STEP_FLOOR = 1e3


def fd_step_floor(magnitude: Array | float, scale: Array | float = 0.0) -> Array:
    """Smallest usable central-difference step per coordinate: FD_STEP_FLOOR · ε · max(|x|, scale).

    Parameters
    ----------
    magnitude : (n,) array or float
        Largest |x_k| at which the difference is taken (units of x_k).
    scale : (n,) array or float
        Characteristic length of each coordinate (0 when unknown), same units.

    Returns
    -------
    (n,) array
        Step floor, same units (0 only when both magnitude and scale are 0).
    """
    return FD_STEP_FLOOR * EPS * np.maximum(np.abs(np.asarray(magnitude, dtype=float)), np.asarray(scale, dtype=float))


def validate_fd_step(step: Array | float, n: int) -> Array:
    """A user-given finite-difference step as an (n,) array; ValueError unless positive and finite.

    A zero, negative, NaN or infinite step makes every difference meaningless (zero, NaN or of the
    wrong sign), which a symmetry test would otherwise read as "symmetric".
    """
    try:
        h = np.broadcast_to(np.asarray(step, dtype=float), (n,)).copy()
    except ValueError:
        raise ValueError(f"finite-difference step must be one number or {n} numbers, got {step!r}") from None
    if not np.all(np.isfinite(h)) or np.any(h <= 0.0):
        raise ValueError(f"finite-difference step must be positive and finite, got {np.asarray(step).tolist()!r}")
    return h


def domain_scale(domain: Array) -> Array:
    """Characteristic length of each coordinate of a box domain: its width (1 where the width is 0).

    Parameters
    ----------
    domain : (n, 2) array
        Lower and upper bounds.

    Returns
    -------
    (n,) array
    """
    domain = np.asarray(domain, dtype=float)
    width = domain[:, 1] - domain[:, 0]
    return np.where(width > 0.0, width, 1.0)


def _evaluate_stack(f: Callable[[Array], Array], X: Array, vectorized: bool) -> Array:
    """f at every row of X, stacked along a new leading axis."""
    if vectorized:
        return np.asarray(f(X), dtype=float)
    return np.stack([np.asarray(f(x), dtype=float) for x in X])


def fd_jacobian(
    f: Callable[[Array], Array],
    x: Array,
    step: Array | float | None = None,
    *,
    scale: Array | float | None = None,
    vectorized: bool = False,
) -> Array:
    """Central finite-difference Jacobian ∂f/∂x, error O(h²).

    Parameters
    ----------
    f : callable (n,) -> array of shape S
        Function to differentiate. With ``vectorized=True`` it must accept a (k, n) stack of points
        and return shape (k,) + S, so all 2n perturbations are evaluated in one call.
    x : (n,) array
        Point.
    step : (n,) array or float, optional
        Step h per coordinate (positive, finite; ValueError otherwise). Default :func:`default_fd_step`
        of ``scale`` (or of max(|x|, 1) when no scale is given). Either is raised to
        :func:`fd_step_floor` of (|x|, scale) so that x ± h differs from x. Truncation error is h² |f‴| / 6, round-off ε |f| / h.
    scale : (n,) array or float, optional
        Characteristic length of each coordinate (e.g. :func:`domain_scale`), used for the default step.
    vectorized : bool
        Whether f accepts stacks of points.

    Returns
    -------
    array of shape S + (n,)
        J[..., k] = ∂f/∂x_k.
    """
    J, _ = fd_jacobian_with_error(f, x, step, scale=scale, vectorized=vectorized, estimate=False)
    return J


def fd_jacobian_with_error(
    f: Callable[[Array], Array],
    x: Array,
    step: Array | float | None = None,
    *,
    scale: Array | float | None = None,
    vectorized: bool = False,
    estimate: bool = True,
) -> tuple[Array, Array | None]:
    """Central finite-difference Jacobian and an elementwise estimate of its error.

    The error estimate combines truncation and round-off: with D(h) the central difference,
    D(h) − D(2h) = −3 c h² + O(h⁴) + (round-off of both), so |D(h) − D(2h)| bounds the truncation
    error of D(h) (which is c h²) by a factor ≈ 3 and also samples its round-off noise; to it we add
    the round-off bound 8 ε max|f(x ± h e_k)| / h_k so that an accidentally exact Richardson
    difference does not give a zero estimate.

    Parameters
    ----------
    f, x, step, scale, vectorized
        As in :func:`fd_jacobian`.
    estimate : bool
        Whether to also evaluate D(2h) and return the error estimate (2n more evaluations).

    Returns
    -------
    J : array of shape S + (n,)
        Central difference D(h).
    err : array of shape S + (n,) or None
        Estimated absolute error of each entry of J (None when ``estimate`` is False).
    """
    x = np.asarray(x, dtype=float)
    n = x.shape[0]
    if step is None:
        if scale is None:
            scale = np.maximum(np.abs(x), 1.0)
        h = default_fd_step(np.broadcast_to(np.asarray(scale, dtype=float), (n,)))
    else:
        h = validate_fd_step(step, n)
    # Never a step that x ± h cannot resolve (see FD_STEP_FLOOR).
    h = np.maximum(h, fd_step_floor(x, 0.0 if scale is None else scale))
    E = np.diag(h)
    multiples = (1.0, 2.0) if estimate else (1.0,)
    X = np.concatenate([np.concatenate([x + c * E, x - c * E]) for c in multiples])
    F = _evaluate_stack(f, X, vectorized)  # (len(multiples) * 2n,) + S
    F = np.moveaxis(F, 0, -1)  # S + (rows,)
    fp1, fm1 = F[..., :n], F[..., n : 2 * n]
    D1 = (fp1 - fm1) / (2.0 * h)
    if not estimate:
        return D1, None
    fp2, fm2 = F[..., 2 * n : 3 * n], F[..., 3 * n :]
    D2 = (fp2 - fm2) / (4.0 * h)
    fmax = np.maximum.reduce([np.abs(fp1), np.abs(fm1), np.abs(fp2), np.abs(fm2)])
    err = np.abs(D1 - D2) + 8.0 * EPS * fmax / h
    return D1, err


# --------------------------------------------------------------------------------------------------
# Quadrature and sampling
# --------------------------------------------------------------------------------------------------


def lambda_min(S: Array) -> float:
    """Smallest eigenvalue of the symmetric part ½(S + Sᵀ) of a square S; +inf for an empty matrix."""
    S = np.asarray(S, dtype=float)
    return float(np.linalg.eigvalsh(0.5 * (S + S.T))[0]) if S.size else np.inf


def lambda_max(S: Array) -> float:
    """Largest eigenvalue of the symmetric part ½(S + Sᵀ) of a square S; −inf for an empty matrix."""
    S = np.asarray(S, dtype=float)
    return float(np.linalg.eigvalsh(0.5 * (S + S.T))[-1]) if S.size else -np.inf


def gauss_legendre_01(k: int) -> tuple[Array, Array]:
    """Gauss–Legendre nodes and weights on [0, 1] (exact for polynomials of degree ≤ 2k − 1).

    Parameters
    ----------
    k : int
        Number of nodes (≥ 1).

    Returns
    -------
    s : (k,) array
        Nodes in (0, 1), increasing.
    w : (k,) array
        Weights, summing to 1.
    """
    if k < 1:
        raise ValueError(f"number of Gauss-Legendre nodes must be >= 1, got {k}")
    t, w = np.polynomial.legendre.leggauss(k)
    return 0.5 * (t + 1.0), 0.5 * w


def sample_box(domain: Array, n_samples: int, seed: int, method: str = "lhs") -> Array:
    """Deterministic samples of a box domain.

    Parameters
    ----------
    domain : (n, 2) array
        Lower and upper bounds per coordinate.
    n_samples : int
        Number of samples N (0 gives an empty (0, n) array).
    seed : int
        Seed of the numpy Generator; the same seed gives the same samples.
    method : {"lhs", "uniform"}
        Latin hypercube (each coordinate's range split in N strata, one sample per stratum, strata
        paired by independent random permutations) or independent uniform draws.

    Returns
    -------
    (N, n) array
        Samples strictly inside the box (with probability one).
    """
    domain = np.asarray(domain, dtype=float)
    lo, hi = domain[:, 0], domain[:, 1]
    n = domain.shape[0]
    rng = np.random.default_rng(seed)
    if method == "lhs":
        strata = np.stack([rng.permutation(n_samples) for _ in range(n)], axis=1)
        u = (strata + rng.random((n_samples, n))) / max(n_samples, 1)
    elif method == "uniform":
        u = rng.random((n_samples, n))
    else:
        raise ValueError(f"unknown sampling method {method!r} (use 'lhs' or 'uniform')")
    return lo + u * (hi - lo)


# --------------------------------------------------------------------------------------------------
# Time budget
# --------------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class TimedCall:
    """Outcome of :func:`call_with_timeout`.

    Attributes
    ----------
    status : {"ok", "timeout", "error"}
    value : Any
        Return value when status is "ok"; the error text when "error"; None on timeout.
    seconds : float
        Wall time spent, including process start-up.
    """

    status: str
    value: Any
    seconds: float


class BudgetExceeded(RuntimeError):
    """A sympy step ran past its wall-clock budget.

    Whether a step finishes in time depends on the machine's load, so the outcome of a budget is never
    stored (reruns must be byte-identical under any load): what is attempted is decided deterministically
    beforehand (a budget of 0 s, or a size limit on the expression), and a step that still runs out
    of time is an error naming the step and the setting that raises its budget.
    """


#: Extra CPU seconds a worker may use beyond its wall-clock budget before the kernel ends it
#: (RLIMIT_CPU): the parent kills it at the budget; this catches a worker whose parent is gone.
WORKER_CPU_MARGIN = 2.0
_PR_SET_PDEATHSIG = 1  # from <linux/prctl.h>


def _die_with_parent() -> None:
    """Make the kernel send SIGKILL to this (forked) process when its parent exits (Linux only).

    prctl(PR_SET_PDEATHSIG) through ctypes (see prctl(2)); elsewhere a no-op, the pipe watchdog of
    :func:`_child` and RLIMIT_CPU still end the worker.
    """
    import ctypes
    import ctypes.util
    import signal
    import sys

    if not sys.platform.startswith("linux"):
        return
    try:
        libc = ctypes.CDLL(ctypes.util.find_library("c") or "libc.so.6", use_errno=True)
        libc.prctl(_PR_SET_PDEATHSIG, int(signal.SIGKILL), 0, 0, 0)
    except (OSError, AttributeError):  # pragma: no cover - no libc / prctl
        pass


def _watch_parent(sentinel: Any) -> None:
    """Portable fallback: exit as soon as the parent's end of ``sentinel`` (a pipe) closes."""
    import os
    import threading

    def wait() -> None:
        try:
            sentinel.recv_bytes()  # blocks; EOF (parent gone or done) raises
        except (EOFError, OSError):
            pass
        os._exit(0)

    threading.Thread(target=wait, daemon=True).start()


def _limit_cpu(seconds: float) -> None:
    """RLIMIT_CPU of the worker: the kernel ends it after ``seconds`` of CPU time whatever happens."""
    try:
        import resource
    except ImportError:  # pragma: no cover - non-POSIX
        return
    limit = max(1, int(np.ceil(seconds)))
    try:
        resource.setrlimit(resource.RLIMIT_CPU, (limit, limit + 1))
    except (ValueError, OSError):  # pragma: no cover - hard limit already lower
        pass


def _child(
    conn: Any, sentinel: Any, sentinel_w: Any, cpu_seconds: float | None, fn: Callable[..., Any], args: tuple[Any, ...]
) -> None:
    _die_with_parent()
    sentinel_w.close()  # the fork copied the parent's write end: only the parent's may keep it open
    _watch_parent(sentinel)
    if cpu_seconds is not None:
        _limit_cpu(cpu_seconds)
    try:
        result = ("ok", fn(*args))
    except BaseException as exc:  # report any failure of the worker to the parent
        result = ("error", f"{type(exc).__name__}: {exc}")
    try:
        conn.send(result)
    except Exception as exc:  # unpicklable result
        conn.send(("error", f"result could not be sent back: {exc}"))
    finally:
        conn.close()


@dataclass
class ForkedCall:
    """A call running in a forked worker (:func:`start_forked`); :meth:`wait` collects it once."""

    process: Any
    conn: Any
    sentinel_w: Any
    started: float

    def wait(self, timeout: float | None = None) -> TimedCall:
        """The worker's :class:`TimedCall` ("timeout" after ``timeout`` s, None: no limit); the worker is
        ended and joined either way."""
        try:
            if self.conn.poll(timeout):
                try:
                    status, value = self.conn.recv()
                except EOFError:
                    status, value = "error", "worker exited without a result"
            else:
                status, value = "timeout", None
        finally:
            if self.process.is_alive():
                self.process.kill()
            self.process.join()
            self.conn.close()
            self.sentinel_w.close()
        return TimedCall(status, value, time.perf_counter() - self.started)


def can_fork() -> bool:
    """Whether :func:`start_forked` has fork to run on (POSIX)."""
    return "fork" in multiprocessing.get_all_start_methods()


def start_forked(fn: Callable[..., Any], args: tuple[Any, ...], cpu_seconds: float | None) -> ForkedCall:
    """Start ``fn(*args)`` in a forked worker that never outlives its parent; return without waiting.

    The worker asks the kernel for SIGKILL when its parent dies (PR_SET_PDEATHSIG on Linux), exits when a
    pipe from the parent reaches EOF (any POSIX system, also after kill -9 of the parent) and, unless
    ``cpu_seconds`` is None, has RLIMIT_CPU = ``cpu_seconds``. Only where :func:`can_fork`.
    """
    t0 = time.perf_counter()
    ctx = multiprocessing.get_context("fork")
    parent, child = ctx.Pipe(duplex=False)
    sentinel_r, sentinel_w = ctx.Pipe(duplex=False)  # never written: its EOF tells the worker we are gone
    with warnings.catch_warnings():
        # The workers run sympy or draw figures (no BLAS threads, no locks held across the fork), so fork's
        # multithreading caveat is moot.
        warnings.simplefilter("ignore", DeprecationWarning)
        proc = ctx.Process(target=_child, args=(child, sentinel_r, sentinel_w, cpu_seconds, fn, args), daemon=True)
        proc.start()
    child.close()
    sentinel_r.close()
    return ForkedCall(proc, parent, sentinel_w, t0)


def call_with_timeout(fn: Callable[..., Any], args: tuple[Any, ...], timeout: float) -> TimedCall:
    """Run ``fn(*args)`` in a forked worker process and give up after ``timeout`` seconds.

    Used for sympy simplification and integration, which cannot be interrupted otherwise. A fork
    shares the parent's imported modules, so start-up costs milliseconds, not a re-import of sympy.
    Where fork is unavailable (Windows) the call runs in-process without a time limit.

    The worker never outlives its stage (:func:`start_forked`) and has RLIMIT_CPU = timeout +
    WORKER_CPU_MARGIN.

    Parameters
    ----------
    fn : callable
        Runs in the forked child (so it need not be picklable); its return value must be picklable.
    args : tuple
        Positional arguments.
    timeout : float
        Wall-clock budget in seconds (≤ 0 returns "timeout" without running).

    Returns
    -------
    TimedCall
    """
    t0 = time.perf_counter()
    if timeout <= 0.0:
        return TimedCall("timeout", None, 0.0)
    if not can_fork():  # pragma: no cover - non-POSIX
        try:
            return TimedCall("ok", fn(*args), time.perf_counter() - t0)
        except Exception as exc:
            return TimedCall("error", f"{type(exc).__name__}: {exc}", time.perf_counter() - t0)
    return start_forked(fn, args, timeout + WORKER_CPU_MARGIN).wait(timeout)


def call_within_budget(fn: Callable[..., Any], args: tuple[Any, ...], budget: float, what: str) -> TimedCall:
    """:func:`call_with_timeout`, but a budget > 0 that runs out raises :class:`BudgetExceeded`.

    A budget of 0 is a deterministic "not attempted" (status "timeout", nothing run); any other
    outcome ("ok", "error") is the same on every run, so it may be stored.

    Parameters
    ----------
    fn, args, budget
        As in :func:`call_with_timeout` (``budget`` in seconds).
    what : str
        The step and the setting that controls its budget, for the error message.
    """
    call = call_with_timeout(fn, args, budget)
    if call.status == "timeout" and budget > 0.0:
        raise BudgetExceeded(
            f"{what} did not finish within {budget:g} s; nothing was stored, since a result that "
            "depends on the machine's load would not be reproducible (raise the budget or choose the numeric method)"
        )
    return call


__all__ = [
    "BudgetExceeded",
    "call_within_budget",
    "can_fork",
    "start_forked",
    "ForkedCall",
    "EPS",
    "FD_STEP_FLOOR",
    "TimedCall",
    "call_with_timeout",
    "default_fd_step",
    "domain_scale",
    "fd_jacobian",
    "fd_jacobian_with_error",
    "fd_step_floor",
    "validate_fd_step",
    "gauss_legendre_01",
    "lambda_max",
    "lambda_min",
    "sample_box",
]

"""Work in forked worker processes: independent tasks with results in task order (the simulate stage's runs:
:func:`run_tasks`), workers that never outlive their parent (:func:`start_forked`: the plot stage's figures and
frames) and a call under a wall-clock budget (:func:`call_with_timeout`: sympy has no timeout of its own).

A task is a callable without arguments; it is run in a child made by ``fork``, so it may close over
anything the parent holds (a model with compiled kernels and lambdas, which do not pickle): only its
result travels back, pickled through a pipe. Results come back in task order whatever finishes first, so
a caller that assembles them gets the same bytes with one worker or several (the tasks' numerics do not
depend on the process they run in). Without ``fork`` (Windows, macOS' default ``spawn`` could not rebuild
the closures), inside a daemonic process or with one worker the tasks run here, one after the other.

``workers`` settings (``simulation.workers``, ``plot.workers``): ``auto`` = min(tasks, usable cores), or a
positive integer. One rule for every stage that forks (the simulate stage's runs, the plot stage's figures
and animation frames).
"""

from __future__ import annotations

import math
import multiprocessing
import os
import sys
import time
import warnings
from dataclasses import dataclass
from typing import Any, Callable, Sequence, TypeVar

from collocate.core.settings import ConfigError

T = TypeVar("T")
S = TypeVar("S")
R = TypeVar("R")

#: The ``workers`` value that lets the caller choose: min(tasks, usable cores).
AUTO = "auto"


def parse_workers(value: Any) -> int | str:
    """A ``workers`` setting: ``"auto"`` or a positive integer (ConfigError, a ValueError, otherwise)."""
    if value == AUTO:
        return AUTO
    if isinstance(value, bool) or not isinstance(value, int) or value < 1:
        raise ConfigError(f"workers must be 'auto' or a positive integer, got {value!r}")
    return value


# what core.settings.setting names in its message: "simulation.workers: expected 'auto' or a positive integer"
parse_workers.__name__ = "'auto' or a positive integer"


def usable_cores() -> int:
    """The cores this process may run on (its CPU affinity where the OS tells it, else the CPU count)."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except (AttributeError, OSError):  # no affinity API (macOS, Windows)
        return max(1, os.cpu_count() or 1)


def resolve_workers(value: int | str, tasks: int) -> int:
    """How many processes to use for ``tasks`` tasks: ``auto`` → min(tasks, usable cores), else the value
    (never more than the tasks); 1 where :func:`can_fork` is false.

    Not the idle cores (cores minus the load average): a user's own previous command leaves a load of ≈ 1
    behind, which made ``auto`` serial on a 2-core machine right after any run. On a machine busy with other
    work, two processes cost ≈ 10 % more than one (measured at a load of 9: plot stage 9.0 vs 8.2 s), on idle
    cores they halve the time; only the speed depends on it, the results are the same (tested)."""
    if not can_fork():
        return 1
    wanted = usable_cores() if value == AUTO else int(value)
    return max(1, min(wanted, tasks))


def can_fork() -> bool:
    """True where worker processes can be forked: ``fork`` exists and
    this process may have children (a daemonic process, e.g. a multiprocessing pool's worker, may not)."""
    return _fork_exists() and not multiprocessing.current_process().daemon


def _task_child(task: Callable[[], Any], conn: Any) -> None:
    """Run ``task`` in the forked child and send ("ok", result) or ("error", exception) to the parent."""
    try:
        out: tuple[str, Any] = ("ok", task())
    except BaseException as exc:  # noqa: BLE001 - handed to the parent, which raises it
        out = ("error", exc)
    try:
        conn.send(out)
    except Exception as exc:  # noqa: BLE001 - an unpicklable result or exception: say what it was
        conn.send(("error", RuntimeError(f"worker result could not be sent back: {type(exc).__name__}: {exc}")))
    finally:
        conn.close()


def run_tasks(tasks: Sequence[Callable[[], T]], workers: int) -> list[T]:
    """``[task() for task in tasks]``, in up to ``workers`` forked processes at a time (see module docstring).

    Raises
    ------
    BaseException
        The first failing task's own exception (in task order), after every started child has ended.
    """
    if workers <= 1 or len(tasks) <= 1 or not can_fork():
        return [task() for task in tasks]
    ctx = multiprocessing.get_context("fork")
    results: list[tuple[str, Any]] = []
    for start in range(0, len(tasks), workers):
        wave = []
        for task in tasks[start:start + workers]:
            recv, send = ctx.Pipe(duplex=False)
            proc = ctx.Process(target=_task_child, args=(task, send), daemon=True)
            proc.start()
            send.close()  # the child holds its own end: EOF here when it dies
            wave.append((proc, recv))
        for proc, recv in wave:  # receive before joining: a large result fills the pipe until it is read
            try:
                results.append(recv.recv())
            except EOFError:
                proc.join()
                results.append(("error", RuntimeError(f"worker process died (exit code {proc.exitcode})")))
            finally:
                recv.close()
                proc.join()
    for status, value in results:
        if status == "error":
            raise value
    return [value for _, value in results]


def run_shares(fn: Callable[[S], R], shares: Sequence[S]) -> list[R]:
    """``[fn(share) for share in shares]``: the first share in this process, every other one in a worker forked
    with :func:`start_forked` (started before this process begins its own, so they run side by side), results
    in share order. The plot stage's figures and animation frames. Where forking is not possible call it with
    one share.

    Raises
    ------
    RuntimeError
        A worker failed (its error text).
    """
    sys.stdout.flush()  # fork copies unflushed output buffers: flushed first, so nothing is printed twice
    sys.stderr.flush()
    forked = [start_forked(fn, (share,), None) for share in shares[1:]]
    out = [fn(shares[0])]
    for call in forked:
        outcome = call.wait(None)
        if outcome.status != "ok":
            raise RuntimeError(f"a worker process failed: {outcome.value}")
        out.append(outcome.value)
    return out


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
    limit = max(1, math.ceil(seconds))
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


def _fork_exists() -> bool:
    """Whether :func:`start_forked` has fork to run on (POSIX), daemonic or not (a budgeted sympy step in a
    daemonic process fails loudly rather than running without its budget)."""
    return "fork" in multiprocessing.get_all_start_methods()


def start_forked(fn: Callable[..., Any], args: tuple[Any, ...], cpu_seconds: float | None) -> ForkedCall:
    """Start ``fn(*args)`` in a forked worker that never outlives its parent; return without waiting.

    The worker asks the kernel for SIGKILL when its parent dies (PR_SET_PDEATHSIG on Linux), exits when a
    pipe from the parent reaches EOF (any POSIX system, also after kill -9 of the parent) and, unless
    ``cpu_seconds`` is None, has RLIMIT_CPU = ``cpu_seconds``. Only where fork exists.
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
    if not _fork_exists():  # pragma: no cover - non-POSIX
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


__all__ = ["AUTO", "BudgetExceeded", "ForkedCall", "TimedCall", "WORKER_CPU_MARGIN", "call_with_timeout", "call_within_budget",
           "can_fork", "parse_workers", "resolve_workers", "run_shares", "run_tasks", "start_forked", "usable_cores"]

"""Independent tasks in forked worker processes, results in task order (the simulate stage's runs).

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

import multiprocessing
import os
from typing import Any, Callable, Sequence, TypeVar

from collocate.core.numeric import can_fork as fork_available
from collocate.core.settings import ConfigError

T = TypeVar("T")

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
    """True where worker processes can be forked: ``fork`` exists (:func:`collocate.core.numeric.can_fork`) and
    this process may have children (a daemonic process, e.g. a multiprocessing pool's worker, may not)."""
    return fork_available() and not multiprocessing.current_process().daemon


def _child(task: Callable[[], Any], conn: Any) -> None:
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
            proc = ctx.Process(target=_child, args=(task, send), daemon=True)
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


__all__ = ["AUTO", "can_fork", "parse_workers", "resolve_workers", "run_tasks", "usable_cores"]

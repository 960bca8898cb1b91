"""core.parallel: forked tasks give their results in task order, failures come back as the task's own
exception, and the ``workers`` setting is 'auto' or a positive integer."""

from __future__ import annotations

import os

import numpy as np
import pytest

import collocate.core.parallel as CP
from collocate.core.parallel import AUTO, can_fork, parse_workers, resolve_workers, run_tasks
from collocate.core.settings import ConfigError

needs_fork = pytest.mark.skipif(not can_fork(), reason="no fork on this platform: tasks run in-process")


@needs_fork
def test_tasks_run_in_other_processes_and_come_back_in_task_order() -> None:
    big = np.arange(300_000, dtype=float)  # closed over, not pickled; its result (2.4 MB) fills the pipe
    tasks = [lambda k=k: (k, os.getpid(), big * k) for k in range(5)]
    out = run_tasks(tasks, 2)
    assert [k for k, _, _ in out] == list(range(5))
    assert all(pid != os.getpid() for _, pid, _ in out)
    assert all(np.array_equal(arr, big * k) for k, _, arr in out)
    assert [k for k, _, _ in run_tasks(tasks, 1)] == list(range(5))  # one worker: here, in order
    assert all(pid == os.getpid() for _, pid, _ in run_tasks(tasks[:2], 1))


@needs_fork
def test_a_failing_task_raises_its_own_exception_in_the_parent() -> None:
    def bad() -> None:
        raise ConfigError("simulation.t_end: must be positive")

    with pytest.raises(ConfigError, match="t_end"):
        run_tasks([lambda: 1, bad, lambda: 3], 2)

    def dies() -> None:
        os._exit(3)

    with pytest.raises(RuntimeError, match="exit code 3"):
        run_tasks([lambda: 1, dies], 2)


def test_workers_setting() -> None:
    assert parse_workers("auto") == AUTO and parse_workers(3) == 3
    for bad in (0, -1, 1.5, "two", True, None):
        with pytest.raises(ConfigError):
            parse_workers(bad)
    assert resolve_workers(AUTO, 1) == 1 and resolve_workers(1, 5) == 1
    assert resolve_workers(8, 3) == (3 if can_fork() else 1)


def test_auto_workers_are_the_usable_cores(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(CP, "usable_cores", lambda: 2)
    monkeypatch.setattr(CP, "can_fork", lambda: True)
    assert resolve_workers(AUTO, 7) == 2 and resolve_workers(AUTO, 1) == 1
    assert resolve_workers(3, 7) == 3  # a number is taken as it is
    monkeypatch.setattr(CP, "can_fork", lambda: False)
    assert resolve_workers(2, 7) == 1  # no fork: here, one after the other


@needs_fork
def test_text_printed_before_the_fork_is_not_printed_again_by_the_workers() -> None:
    """stdout to a pipe is block-buffered: a child that inherited unflushed text would print it again
    (multiprocessing flushes the standard streams before it forks; a bare os.fork would not)."""
    import subprocess
    import sys

    code = ("import sys\nfrom collocate.core.parallel import run_tasks\nprint('before', flush=False)\n"
            "print(run_tasks([lambda: 1, lambda: 2], 2))\n")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120, check=True).stdout
    assert out.splitlines() == ["before", "[1, 2]"]


@needs_fork
def test_inside_a_daemonic_process_the_tasks_run_in_it() -> None:
    """A pool's daemonic worker may not have children: run_tasks runs the tasks there instead of failing."""
    import multiprocessing

    with multiprocessing.get_context("fork").Pool(1) as pool:
        pids = pool.apply(_pids_of_two_tasks)
    assert pids[0] == pids[1] == pids[2]


def _pids_of_two_tasks() -> tuple[int, int, int]:
    a, b = run_tasks([os.getpid, os.getpid], 2)
    return a, b, os.getpid()


@needs_fork
def test_run_shares_runs_the_first_share_here_the_others_forked_in_share_order() -> None:
    from collocate.core.parallel import run_shares

    out = run_shares(lambda share: [(k, os.getpid()) for k in share], [[0, 1], [2], [3, 4]])
    assert [[k for k, _ in part] for part in out] == [[0, 1], [2], [3, 4]]
    assert all(pid == os.getpid() for _, pid in out[0])  # the first share: this process
    assert all(pid != os.getpid() for part in out[1:] for _, pid in part)
    assert run_shares(lambda share: share * 2, [3]) == [6]  # one share: no fork

    def bad(share: int) -> int:
        if share == 2:
            raise ValueError("share two is broken")
        return share

    with pytest.raises(RuntimeError, match="share two is broken"):
        run_shares(bad, [1, 2])

"""The one lock primitive: an exclusive ``fcntl.flock`` on a lock file, waited for with a timeout.

Used for a run's output folder (:func:`folder_lock`, held by the runner from a stage's first read to its
last write) and for one entry of the artifact cache (:mod:`collocate.artifacts.cache`, held while the
entry is looked up, computed and stored, so that concurrent sweep jobs compute it once). The kernel
releases the lock when the process dies (kill -9 included), so a stale lock file never blocks anyone.
"""

from __future__ import annotations

import contextlib
import fcntl
import os
import sys
import time
from pathlib import Path
from typing import Callable, Iterator

from collocate.artifacts.schema import StorageError

LOCK_NAME = ".collocate.lock"
LOCK_TIMEOUT = 600.0  # seconds a run waits for another one in the same folder before failing "busy"
_LOCK_POLL = 0.05  # seconds between attempts (flock has no timeout of its own)


def _stderr_line(message: str) -> None:
    print(message, file=sys.stderr, flush=True)


@contextlib.contextmanager
def file_lock(
    lock_path: Path, timeout: float, notify: Callable[[str], None] | None, waiting: str, busy: str,
    kind: str = "folder",
) -> Iterator[None]:
    """Hold an exclusive ``fcntl.flock`` on ``lock_path`` (created, with its folder) for the ``with`` block.

    Parameters
    ----------
    lock_path : Path
        The lock file; never followed through a symlink.
    timeout : float
        Seconds to keep retrying while another process holds the lock.
    notify : callable or None
        Called once with ``waiting`` when the lock is held elsewhere (default: one line on stderr).
    waiting, busy : str
        The message when starting to wait, and the :class:`StorageError`'s message on timeout.
    kind : str
        What is locked, for the error when the lock file cannot be created ("folder", "cache entry").

    Raises
    ------
    StorageError
        Still busy after ``timeout`` seconds, or the lock file cannot be created.
    """
    try:
        lock_path.parent.mkdir(parents=True, exist_ok=True)
        fd = os.open(lock_path, os.O_RDWR | os.O_CREAT | os.O_CLOEXEC | os.O_NOFOLLOW, 0o666)
    except OSError as exc:
        raise StorageError(f"{lock_path}: cannot create the {kind} lock ({os.strerror(exc.errno or 0)})") from None
    try:
        deadline = time.monotonic() + timeout
        told = False
        while True:
            try:
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
                break
            except BlockingIOError:
                if not told:
                    (notify or _stderr_line)(waiting)
                    told = True
                if time.monotonic() >= deadline:
                    raise StorageError(busy) from None
                time.sleep(_LOCK_POLL)
        yield
    finally:
        os.close(fd)  # closing the descriptor releases the lock


def folder_lock(
    folder: Path, timeout: float = LOCK_TIMEOUT, notify: Callable[[str], None] | None = None
) -> contextlib.AbstractContextManager[None]:
    """:func:`file_lock` on ``<folder>/.collocate.lock``: concurrent runs in one folder take turns.

    Raises
    ------
    StorageError
        Still busy after ``timeout`` seconds ("busy", exit 1), or the lock file cannot be created.
    """
    lock_path = folder / LOCK_NAME
    return file_lock(
        lock_path, timeout, notify,
        waiting=f"waiting for {folder}: another collocate run holds {lock_path}",
        busy=(f"{folder}: busy, another collocate run has held {lock_path} for {timeout:g} s; "
              "try again when it has finished"),
    )
